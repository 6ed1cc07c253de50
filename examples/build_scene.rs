//! Author a small scene with the builder API, compile it with MuJoCo, step it and save it.
//!
//! `cargo run --release -p dexforge-examples --example build_scene -- /tmp/scene.xml`

use dexforge::mjcf::{
    Actuator, Body, Camera, Freejoint, Geom, Joint, Light, Mjcf, ModelSummary, Site,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut m = Mjcf::new("block_and_finger");
    m.worldbody()
        .add(Light::new([0.0, 0.0, 2.0], [0.0, 0.0, -1.0]));
    m.worldbody()
        .add(Geom::plane([1.0, 1.0, 0.05]).name("floor"));
    m.worldbody().add(Camera::new("top").pos([0.0, 0.0, 1.5]));
    m.worldbody().add(
        Body::new("block")
            .pos([0.0, 0.0, 0.05])
            .add(Freejoint::new("block_free"))
            .add(
                Geom::cuboid([0.03, 0.03, 0.03])
                    .mass(0.1)
                    .rgba([0.8, 0.3, 0.2, 1.0]),
            )
            .add(Site::new("block_top").pos([0.0, 0.0, 0.03])),
    );
    m.worldbody().add(
        Body::new("finger")
            .pos([-0.2, 0.0, 0.05])
            .add(
                Joint::slide("push")
                    .axis([1.0, 0.0, 0.0])
                    .range([0.0, 0.3])
                    .damping(5.0),
            )
            .add(Geom::capsule(0.01, 0.05).euler([0.0, std::f64::consts::FRAC_PI_2, 0.0])),
    );
    m.actuator()
        .add(Actuator::position("push", "push", 50.0).ctrlrange([0.0, 0.3]));

    let model = m.compile()?;
    println!("compiled: {}", ModelSummary::of(&model));
    let mut data = model.make_data();
    data.ctrl_mut()[0] = 0.3;
    for _ in 0..1000 {
        data.step();
    }
    println!("block x after 2 s of pushing: {:.3} m", data.qpos()[0]);

    if let Some(out) = std::env::args().nth(1) {
        m.save(&out)?;
        println!("wrote {out}");
    }
    Ok(())
}
