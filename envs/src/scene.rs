//! Scene parts shared by every task: light and ground, the table (top surface at z = 0),
//! the forearm carrying the arm joints, and the Adroit hand attached to it.

use dexforge_mjcf::{Body, Geom, Inertial, Joint, Kind, Light, Mjcf, Result, Value};

/// One joint of the forearm's base ("ARTx" slides, "ARRx" hinges), in the forearm's frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ArmJoint {
    pub name: &'static str,
    pub slide: bool,
    pub axis: [f64; 3],
    pub range: [f64; 2],
}

impl ArmJoint {
    /// A slide joint along `axis`.
    pub(crate) const fn slide(name: &'static str, axis: [f64; 3], range: [f64; 2]) -> Self {
        ArmJoint {
            name,
            slide: true,
            axis,
            range,
        }
    }
    /// A hinge joint about `axis`.
    pub(crate) const fn hinge(name: &'static str, axis: [f64; 3], range: [f64; 2]) -> Self {
        ArmJoint {
            name,
            slide: false,
            axis,
            range,
        }
    }
}

/// The DAPG scenes' light and ground plane.
pub(crate) fn add_light_and_ground(m: &mut Mjcf) {
    m.worldbody().add(
        Light::new([-1.0, -1.0, 4.0], [1.0, 1.0, -4.0])
            .directional(false)
            .diffuse([0.7, 0.7, 0.7])
            .specular([0.03, 0.03, 0.03]),
    );
    m.worldbody().add(
        Geom::plane([1.5, 1.5, 0.25])
            .name("ground")
            .pos([0.0, 0.0, -1.0])
            .contype(1)
            .conaffinity(0)
            .material("groundplane"),
    );
}

/// The DAPG table: a 0.9 m square top whose surface is z = 0, and four legs that do not
/// collide.
pub(crate) fn table() -> Body {
    let mut table = Body::new("table").add(
        Geom::cuboid([0.45, 0.45, 0.025])
            .pos([0.0, 0.0, -0.025])
            .material("tablecube"),
    );
    for (x, y) in [(0.4, 0.4), (-0.4, 0.4), (0.4, -0.4), (-0.4, -0.4)] {
        table = table.add(
            Geom::cylinder(0.04, 0.5)
                .pos([x, y, -0.501])
                .quat([0.0, 1.0, 0.0, 0.0])
                .contype(0)
                .conaffinity(0),
        );
    }
    table
}

/// The forearm body of the DAPG scenes at `pos`/`euler`, with the arm joints (damping 20).
pub(crate) fn forearm(pos: [f64; 3], euler: [f64; 3], arm: &[ArmJoint]) -> Body {
    let mut forearm = Body::new("forearm").pos(pos).euler(euler).add(
        Inertial::new([0.001, -0.002, 0.29], 4.0)
            .quat([0.982037, -0.0160006, 0.0, -0.188007])
            .diaginertia([0.01, 0.01, 0.0075]),
    );
    for j in arm {
        let joint = if j.slide {
            Joint::slide(j.name)
        } else {
            Joint::hinge(j.name)
        };
        forearm = forearm.add(
            joint
                .pos([0.0; 3])
                .axis(j.axis)
                .range(j.range)
                .damping(20.0),
        );
    }
    forearm
        .add(
            Geom::mesh("forearm_simple")
                .name("V_forearm")
                .class("D_Vizual")
                .pos([0.0, -0.01, 0.181])
                .euler([0.0, 0.0, -1.57]),
        )
        .add(
            Geom::capsule(0.05, 0.033)
                .name("C_forearm1")
                .class("DC_Hand")
                .pos([0.0, 0.0, 0.29])
                .rgba([0.4, 0.5, 0.6, 0.1]),
        )
}

/// Attaches the Adroit hand (from the gymnasium-robotics assets) inside body `forearm`,
/// sharing the scene's namespace (no prefix), as the reference XMLs include it.
pub(crate) fn attach_hand(m: &mut Mjcf) -> Result<()> {
    let hand = dexforge_assets::adroit::hand_model()?;
    m.attach(&hand, "", Some("forearm"))?;
    Ok(())
}

/// Wrist actuator gains the reference environments set at run time (baked into the MJCF).
pub(crate) const WRIST_GAIN: f64 = 10.0;
/// Finger actuator gains the reference environments set at run time (baked into the MJCF).
pub(crate) const FINGER_GAIN: f64 = 1.0;

/// Writes the reference run-time gain overrides into the hand's actuators, so the MJCF file
/// alone is the benchmark model.
pub(crate) fn bake_hand_gains(m: &mut Mjcf) -> Result<()> {
    let names: Vec<String> = m
        .find_all(Kind::General)
        .iter()
        .filter_map(|a| a.name().map(str::to_string))
        .collect();
    let hand = ["WRJ", "FFJ", "MFJ", "RFJ", "LFJ", "THJ"];
    for name in names {
        let Some(joint) = name.strip_prefix("A_") else {
            continue;
        };
        let Some(group) = hand.iter().find(|h| joint.starts_with(**h)) else {
            continue;
        };
        let k = if *group == "WRJ" {
            WRIST_GAIN
        } else {
            FINGER_GAIN
        };
        let a = m.find_mut(Kind::General, &name).expect("listed above");
        a.set("biastype", "affine")?;
        a.set("gainprm", Value::from([k, 0.0, 0.0]))?;
        a.set("biasprm", Value::from([0.0, -k, 0.0]))?;
    }
    Ok(())
}
