//! Attach the Adroit hand (parsed from the gymnasium-robotics assets) into a scene built in
//! code, with a name prefix, and compile the result.
//!
//! `cargo run --release -p dexforge-examples --example attach_hand`

use dexforge::mjcf::{Body, Geom, Kind, Mjcf, ModelSummary};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let hand = dexforge::assets::adroit::hand_model()?;
    let mut scene = Mjcf::new("table_with_hand");
    scene
        .worldbody()
        .add(Body::new("table").add(Geom::cuboid([0.45, 0.45, 0.025]).pos([0.0, 0.0, -0.025])));
    // The DAPG scenes' mount, as their XML writes it.
    #[allow(clippy::approx_constant)]
    let mount = Body::new("mount")
        .pos([0.0, -0.7, 0.2])
        .euler([-1.57, 0.0, 3.14]);
    scene.worldbody().add(mount);
    scene.attach(&hand, "hand", Some("mount"))?;
    let model = scene.compile()?;
    println!("compiled: {}", ModelSummary::of(&model));
    let tips = scene
        .find_all(Kind::Site)
        .iter()
        .filter_map(|s| s.name())
        .filter(|n| n.ends_with("tip"))
        .count();
    println!("fingertip sites (prefixed 'hand/'): {tips}");
    Ok(())
}
