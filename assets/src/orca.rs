//! The ORCA v1 right hand as a self-contained [`Mjcf`] model, parsed from the `orca-sim` wheel
//! (`orca_sim/models/mjcf/orcahand_right.mjcf` with the compiler settings, default classes and
//! materials of `orca_sim/assets/mjcf/options.xml`; meshes from orcahand_description, MIT).
//! The model is rooted at body `right_tower` (the wrist tower holding the servos); its 17
//! hinge joints each have a position actuator `<joint>_actuator`.

use crate::MissingAsset;
use dexforge_mjcf::{Kind, Mjcf, Result};
use std::path::PathBuf;

/// The `orca-sim` release the hand comes from.
pub const ORCA_SIM_VERSION: &str = "0.1.0";

/// The hand's 17 joints, in the order of its actuators.
pub const JOINTS: [&str; 17] = [
    "right_wrist",
    "right_thumb_mcp",
    "right_thumb_abd",
    "right_thumb_pip",
    "right_thumb_dip",
    "right_index_abd",
    "right_index_mcp",
    "right_index_pip",
    "right_middle_abd",
    "right_middle_mcp",
    "right_middle_pip",
    "right_ring_abd",
    "right_ring_mcp",
    "right_ring_pip",
    "right_pinky_abd",
    "right_pinky_mcp",
    "right_pinky_pip",
];

/// The distal bodies of thumb, index, middle, ring and pinky (where fingertip sites go).
pub const TIP_BODIES: [&str; 5] = [
    "right_thumb_dp",
    "right_index_ip",
    "right_middle_ip",
    "right_ring_ip",
    "right_pinky_ip",
];

/// Fingertip sites (the Adroit tasks' names) with their bodies and positions in the body
/// frames: the pad's far end of each distal link, measured on the collision meshes.
pub const TIPS: [(&str, &str, [f64; 3]); 5] = [
    ("S_thtip", "right_thumb_dp", [0.0024, -0.0009, 0.0287]),
    ("S_fftip", "right_index_ip", [-0.0062, 0.0025, 0.04]),
    ("S_mftip", "right_middle_ip", [-0.0067, -0.0003, 0.0408]),
    ("S_rftip", "right_ring_ip", [-0.0067, -0.0023, 0.0404]),
    ("S_lftip", "right_pinky_ip", [-0.0057, -0.0048, 0.0396]),
];

/// Palm-centre site (`S_grasp`) position in the palm body's frame: 1 cm in front of the palm's
/// surface.
pub const PALM_CENTRE: [f64; 3] = [0.0, 0.035, 0.0];

/// Adds the palm-centre site `S_grasp` and the fingertip sites [`TIPS`] to a model holding the
/// hand, whose bodies are named `{prefix}/{body}` (`prefix` empty: the hand's own names). The
/// sites keep their unprefixed names.
pub fn add_sites(m: &mut Mjcf, prefix: &str) -> Result<()> {
    use dexforge_mjcf::Site;
    let body = |m: &mut Mjcf, name: &str, site: Site| {
        let full = if prefix.is_empty() {
            name.to_string()
        } else {
            format!("{prefix}/{name}")
        };
        m.find_mut(Kind::Body, &full)
            .ok_or_else(|| dexforge_mjcf::Error::NotFound(format!("{full} in the ORCA hand")))?
            .push(site)
            .map(|_| ())
    };
    body(
        m,
        "right_palm",
        Site::new("S_grasp").pos(PALM_CENTRE).size(&[0.008]),
    )?;
    for (site, b, pos) in TIPS {
        body(m, b, Site::new(site).pos(pos).size(&[0.005]))?;
    }
    Ok(())
}

/// The `orca_sim` folder of the unpacked wheel.
pub fn orca_dir() -> std::result::Result<PathBuf, MissingAsset> {
    let dir = crate::cache_dir()
        .join(format!("orca-sim-{ORCA_SIM_VERSION}"))
        .join("orca_sim");
    if dir.join("models/mjcf/orcahand_right.mjcf").is_file() {
        Ok(dir)
    } else {
        Err(MissingAsset {
            what: "the ORCA hand assets".into(),
            path: dir,
        })
    }
}

/// The wheel's own scene file minus its floor and lights: options, then the hand (the
/// options' meshdir `assets` is relative to the `orca_sim` folder).
const WRAPPER: &str = r#"<mujoco model="orcahand_right">
  <include file="assets/mjcf/options.xml"/>
  <include file="models/mjcf/orcahand_right.mjcf"/>
</mujoco>
"#;

/// Parses the ORCA right hand. Element origins point into the `orca-sim` files.
///
/// The files write orientations as Euler angles in the fixed-axis sequence `XYZ` (URDF's
/// roll-pitch-yaw); the loader rewrites every one as a quaternion and drops the `eulerseq`
/// setting, so the hand attaches into models that use MuJoCo's default sequence (the Panda).
pub fn hand_model() -> Result<Mjcf> {
    let dir = orca_dir().map_err(|e| dexforge_mjcf::Error::NotFound(e.to_string()))?;
    let mut m = Mjcf::from_xml(WRAPPER, dir.join("orcahand_right_wrapper.xml"))?.flattened()?;
    let mut bad = None;
    m.root_mut().visit_mut(&mut |e| {
        if let Some(v) = e.get_reals("euler") {
            if v.len() == 3 {
                e.remove("euler");
                if let Err(err) = e.set("quat", fixed_xyz_quat([v[0], v[1], v[2]])) {
                    bad.get_or_insert(err);
                }
            }
        }
    });
    if let Some(err) = bad {
        return Err(err);
    }
    m.section(Kind::Compiler).remove("eulerseq");
    Ok(m)
}

/// The quaternion of Euler angles in MuJoCo's `XYZ` sequence: rotations about the fixed x,
/// then y, then z axes, R = Rz Ry Rx (URDF's roll-pitch-yaw).
fn fixed_xyz_quat(e: [f64; 3]) -> [f64; 4] {
    use dexforge_mjcf::math;
    math::mat_to_quat(&math::rpy_to_mat(e))
}

#[cfg(test)]
mod tests {
    use dexforge_mjcf::{Kind, ModelSummary};

    #[test]
    fn the_hand_compiles_alone_with_17_actuated_joints() {
        let hand = super::hand_model().unwrap();
        let model = hand.compile().unwrap();
        let s = ModelSummary::of(&model);
        assert_eq!((s.nq, s.nu), (17, 17));
        for (i, j) in super::JOINTS.iter().enumerate() {
            assert!(hand.find(Kind::Joint, j).is_some(), "{j}");
            let a = model
                .name_to_id(
                    dexforge_mjcf::mujoco_rs::prelude::MjtObjBase::mjOBJ_ACTUATOR,
                    &format!("{j}_actuator"),
                )
                .unwrap();
            assert_eq!(a, i, "{j}");
        }
        // The quaternions the loader wrote give MuJoCo's own reading of the XYZ Euler angles.
        let dir = super::orca_dir().unwrap();
        let original = dexforge_mjcf::Mjcf::from_xml(super::WRAPPER, dir.join("w.xml"))
            .unwrap()
            .compile()
            .unwrap();
        assert_eq!(model.body_quat().len(), original.body_quat().len());
        // q and -q are the same rotation.
        let same = |a: &[f64; 4], b: &[f64; 4]| {
            (a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>().abs() - 1.0).abs() < 1e-9
        };
        for (a, b) in model.body_quat().iter().zip(original.body_quat()) {
            assert!(same(a, b), "{a:?} vs {b:?}");
        }
        for (a, b) in model.body_iquat().iter().zip(original.body_iquat()) {
            assert!(same(a, b), "{a:?} vs {b:?}");
        }
        assert!(
            hand.get_section(Kind::Compiler)
                .unwrap()
                .get("eulerseq")
                .is_none()
        );
        // About 1.12 kg in all (the reference facts).
        let mass: f64 = model.body_mass().iter().sum();
        assert!((mass - 1.12).abs() < 0.05, "{mass}");
    }
}
