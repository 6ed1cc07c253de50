//! The twin's robot: the Franka Emika Panda (gripper removed) with the ORCA v1 right hand on
//! its flange, joined by dexforge's own [`Mjcf::attach`], plus the sites and the wrist camera
//! the tasks and the controller read.
//!
//! Names: the arm keeps its file's names (`robot:panda0_joint1` ..., actuators
//! `panda0_joint1` ...); the hand is attached with the prefix `HAND_PREFIX`, so its joints
//! are `orca/right_wrist` ... and its actuators `orca/right_wrist_actuator` ... Sites follow
//! the Adroit tasks' conventions: `S_grasp` (palm centre), `S_thtip`, `S_fftip` (index),
//! `S_mftip`, `S_rftip`, `S_lftip` (little finger), plus `S_flange` (the end effector the
//! pose action commands) and `S_wrist_cam` (the wrist camera's mount).

use dexforge_assets::{orca, panda};
use dexforge_mjcf::math::Pose;
use dexforge_mjcf::{Camera, Kind, Mjcf, Result, Site, Value};

/// Prefix of every name of the attached hand.
pub(crate) const HAND_PREFIX: &str = "orca";

/// Where the arm's base stands (world): behind the table's near edge, on the table top.
pub(crate) const BASE_POS: [f64; 3] = [-0.55, 0.0, 0.0];

/// DESIGN: the mount transform, flange frame to the hand model's frame. The hand model's
/// origin is the bottom of its wrist tower, whose centre lies 0.0805 m along the model's x; the
/// offset centres the tower on the flange axis. The hand's fingers point along the flange's
/// z axis (away from the arm) and its palm faces the flange's +y axis (rotation identity).
pub(crate) const MOUNT_POS: [f64; 3] = [-0.0805, 0.0, 0.0];
/// DESIGN: the mount rotation (w, x, y, z), flange frame to hand frame; see [`MOUNT_POS`].
pub(crate) const MOUNT_QUAT: [f64; 4] = [1.0, 0.0, 0.0, 0.0];

/// The hand's mount: the transform from the flange frame (site `S_flange`) to the hand
/// model's frame, its wrist tower centred on the flange axis, the fingers along the flange's
/// z axis and the palm facing its +y axis.
pub fn mount() -> Pose {
    Pose::from_quat(MOUNT_POS, MOUNT_QUAT)
}

/// The arm's home joint positions (rad): the flange 0.5 m above the table top, pointing
/// down, the palm centre 0.24 m above the table, palm facing world -y (this chain's joint 6 and 7 zeros differ from the
/// datasheet's by the rotations its file writes into links 6 and 7).
pub(crate) const ARM_HOME: [f64; 7] = [0.0, -0.3, 0.0, -2.2, 0.0, 0.33, 0.0];

/// DESIGN: the wrist camera in the flange frame: below the hand (on its palm side, +y, 0.075 m
/// off the flange axis, 0.15 m down, where the wrist tower ends), looking along the fingers.
pub(crate) const WRIST_CAM_POS: [f64; 3] = [0.0, 0.075, 0.15];
/// DESIGN: the wrist camera's tilt (rad) from the flange axis towards the fingers: 25 degrees.
pub(crate) const WRIST_CAM_TILT: f64 = 25.0 * std::f64::consts::PI / 180.0;
/// Vertical field of view of both cameras (degrees): the OAK-D's colour camera, about 55.
pub(crate) const FOVY: f64 = 55.0;

/// The prefixed name of one of the hand's elements ([`orca::JOINTS`], bodies).
pub fn hand_joint(j: &str) -> String {
    format!("{HAND_PREFIX}/{j}")
}

/// Adds the arm and hand to `m`: the arm's base at `BASE_POS`, the hand on the flange,
/// every robot body gravity-compensated (the Panda's controller compensates gravity and
/// the hand's load, as on the real robot; the hand's factor is an option, see
/// [`set_hand_gravcomp`]), sites and the `wrist` camera.
pub fn add_robot(m: &mut Mjcf) -> Result<()> {
    let arm = panda::arm_model()?;
    m.attach(&arm, "", None)?
        .set("pos", Value::Reals(BASE_POS.to_vec()))?;
    let hand = orca::hand_model()?;
    let frame = m.attach(&hand, HAND_PREFIX, Some("flange"))?;
    frame.set("pos", Value::Reals(MOUNT_POS.to_vec()))?;
    frame.set("quat", Value::Reals(MOUNT_QUAT.to_vec()))?;
    // The hand's collision meshes are drawn fully transparent (material `invisible`) in
    // group 1, which cameras draw by default; group 3 hides them, as the Panda's are, so
    // frames do not pay for 30 invisible meshes. Physics does not read groups.
    let class = format!("{HAND_PREFIX}/collision");
    let mut hidden = false;
    m.section(Kind::Default).visit_mut(&mut |e| {
        if e.kind() == Kind::Default && e.get_str("class") == Some(class.as_str()) {
            for g in e
                .children_mut()
                .iter_mut()
                .filter(|g| g.kind() == Kind::Geom)
            {
                hidden = g.set("group", 3).is_ok();
            }
        }
    });
    if !hidden {
        return Err(dexforge_mjcf::Error::NotFound(format!(
            "default class {class} with a geom"
        )));
    }
    // Sites go on after attaching, so their names stay unprefixed (the Adroit names).
    orca::add_sites(m, HAND_PREFIX)?;
    // The arm's position servos never command past the joints' ranges.
    for (a, j) in panda::ACTUATORS.iter().zip(panda::JOINTS) {
        let range = m
            .find(Kind::Joint, j)
            .and_then(|e| e.get_reals("range"))
            .ok_or_else(|| dexforge_mjcf::Error::NotFound(format!("range of {j}")))?;
        m.find_mut(Kind::Position, a)
            .ok_or_else(|| dexforge_mjcf::Error::NotFound(format!("actuator {a}")))?
            .set("ctrlrange", Value::Reals(range))?;
    }
    // The wrist camera looks along the flange's +z (MuJoCo cameras look along their -z):
    // camera x = flange x, camera y (image up) = flange -y tilted, so it views along
    // (0, -sin, cos): the fingers' direction tilted towards the flange axis.
    let tilt = WRIST_CAM_TILT;
    let up = [0.0, -tilt.cos(), -tilt.sin()];
    let flange = m
        .find_mut(Kind::Body, "flange")
        .expect("the arm has a flange");
    flange.push(Site::new("S_flange").size(&[0.006]))?;
    flange.push(Site::new("S_wrist_cam").pos(WRIST_CAM_POS).size(&[0.006]))?;
    flange.push(
        Camera::new("wrist")
            .pos(WRIST_CAM_POS)
            .xyaxes([1.0, 0.0, 0.0, up[0], up[1], up[2]])
            .fovy(FOVY),
    )?;
    let bodies: Vec<String> = m
        .find(Kind::Body, "panda0_link0")
        .map(|b| {
            std::iter::once(b)
                .chain(b.find_all(Kind::Body))
                .filter_map(|b| b.name().map(str::to_string))
                .collect()
        })
        .unwrap_or_default();
    for b in bodies {
        m.find_mut(Kind::Body, &b)
            .expect("listed")
            .set("gravcomp", Value::Real(1.0))?;
    }
    Ok(())
}

/// Sets the gravity compensation (MuJoCo `gravcomp`, the fraction of each body's weight taken
/// off it) of every body of the attached hand, from its root `orca/right_tower` down; see
/// [`super::control::ControlConfig::hand_gravcomp`]. A non-finite factor is refused (as
/// every MJCF number is).
pub fn set_hand_gravcomp(m: &mut Mjcf, factor: f64) -> Result<()> {
    let root = hand_joint("right_tower");
    let bodies: Vec<String> = m
        .find(Kind::Body, &root)
        .map(|b| {
            std::iter::once(b)
                .chain(b.find_all(Kind::Body))
                .filter_map(|b| b.name().map(str::to_string))
                .collect()
        })
        .ok_or_else(|| dexforge_mjcf::Error::NotFound(format!("body {root}")))?;
    for b in bodies {
        m.find_mut(Kind::Body, &b)
            .ok_or_else(|| dexforge_mjcf::Error::NotFound(format!("body {b}")))?
            .set("gravcomp", Value::Real(factor))?;
    }
    Ok(())
}
