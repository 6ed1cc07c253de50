//! The Franka Emika Panda arm as a self-contained [`Mjcf`] model, parsed from the
//! gymnasium-robotics `kitchen_franka/franka_assets` files (modified from vikashplus/franka,
//! Apache-2.0), with the Franka gripper removed: the hand and finger geoms, the two finger
//! bodies, their actuators, their meshes and the gripper's `end_effector` site. What remains
//! is the 7-joint arm with its seven position actuators, ending in body `panda0_link7`; a
//! body `flange` (the tool flange, [`FLANGE_OFFSET`] along link 7's z axis, rotated like the
//! Franka hand was) is added for mounting a tool.

use crate::MissingAsset;
use dexforge_mjcf::{Body, Element, Kind, Mjcf, Result};
use std::path::PathBuf;

/// The arm's seven joints, base to wrist.
pub const JOINTS: [&str; 7] = [
    "robot:panda0_joint1",
    "robot:panda0_joint2",
    "robot:panda0_joint3",
    "robot:panda0_joint4",
    "robot:panda0_joint5",
    "robot:panda0_joint6",
    "robot:panda0_joint7",
];

/// The arm's seven position actuators, in joint order.
pub const ACTUATORS: [&str; 7] = [
    "panda0_joint1",
    "panda0_joint2",
    "panda0_joint3",
    "panda0_joint4",
    "panda0_joint5",
    "panda0_joint6",
    "panda0_joint7",
];

/// Joint velocity limits (rad/s), from the comments in the actuator file (the Franka
/// datasheet's values, j7 as written there).
pub const VELOCITY_LIMITS: [f64; 7] = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.9671];

/// Distance (m) from link 7's origin to the tool flange along its z axis: where the Franka
/// hand's geoms sat in the original file.
pub const FLANGE_OFFSET: f64 = 0.107;

/// Orientation of the flange relative to link 7: the Franka hand's own rotation in the
/// original file (-45 degrees about z), so a mounted tool sits as the gripper did.
pub const FLANGE_QUAT: [f64; 4] = [0.92388, 0.0, 0.0, -0.382683];

/// The `kitchen_franka` folder of the gymnasium-robotics assets (holds `franka_assets/`).
pub fn panda_dir() -> std::result::Result<PathBuf, MissingAsset> {
    let dir = crate::cache_dir()
        .join(format!(
            "gymnasium-robotics-{}",
            crate::GYMNASIUM_ROBOTICS_VERSION
        ))
        .join("kitchen_franka");
    if dir.join("franka_assets/chain.xml").is_file() {
        Ok(dir)
    } else {
        Err(MissingAsset {
            what: "the Franka Panda assets".into(),
            path: dir,
        })
    }
}

/// Wraps the include-only fragments into a model of their own (the meshdir in
/// `assets.xml` is relative to the `kitchen_franka` folder).
const WRAPPER: &str = r#"<mujoco model="panda">
  <include file="franka_assets/assets.xml"/>
  <worldbody>
    <include file="franka_assets/chain.xml"/>
  </worldbody>
  <include file="franka_assets/actuator.xml"/>
</mujoco>
"#;

/// Parses the Panda and removes its gripper. Element origins point into the
/// gymnasium-robotics files.
pub fn arm_model() -> Result<Mjcf> {
    let dir = panda_dir().map_err(|e| dexforge_mjcf::Error::NotFound(e.to_string()))?;
    let mut m = Mjcf::from_xml(WRAPPER, dir.join("panda_wrapper.xml"))?.flattened()?;
    let gripper_mesh = |e: &Element| {
        e.get_str("mesh")
            .or_else(|| e.name())
            .is_some_and(|n| n.starts_with("hand_") || n.starts_with("finger_"))
    };
    // The gripper's meshes, hand geoms, finger bodies and site.
    m.section(Kind::Asset)
        .children_mut()
        .retain(|e| !(e.kind() == Kind::Mesh && gripper_mesh(e)));
    let link7 = m
        .find_mut(Kind::Body, "panda0_link7")
        .ok_or_else(|| dexforge_mjcf::Error::NotFound("panda0_link7 in the Panda chain".into()))?;
    link7.children_mut().retain(|e| match e.kind() {
        Kind::Geom => !gripper_mesh(e),
        Kind::Body => !e.name().is_some_and(|n| n.contains("finger")),
        Kind::Site => e.name() != Some("end_effector"),
        _ => true,
    });
    link7.push(
        Body::new("flange")
            .pos([0.0, 0.0, FLANGE_OFFSET])
            .quat(FLANGE_QUAT),
    )?;
    // The finger actuators.
    m.section(Kind::Actuator)
        .children_mut()
        .retain(|e| !e.get_str("joint").is_some_and(|j| j.contains("finger")));
    Ok(m)
}

#[cfg(test)]
mod tests {
    use dexforge_mjcf::{Kind, ModelSummary};

    #[test]
    fn the_arm_compiles_with_seven_joints_and_no_gripper() {
        let arm = super::arm_model().unwrap();
        let model = arm.compile().unwrap();
        let s = ModelSummary::of(&model);
        assert_eq!((s.nq, s.nv, s.nu), (7, 7, 7));
        for j in super::JOINTS {
            assert!(arm.find(Kind::Joint, j).is_some(), "{j}");
        }
        assert!(arm.find(Kind::Body, "panda0_leftfinger").is_none());
        assert!(arm.find(Kind::Site, "end_effector").is_none());
        assert!(arm.find(Kind::Body, "flange").is_some());
        assert!(arm.find(Kind::Mesh, "hand_viz").is_none());
    }
}
