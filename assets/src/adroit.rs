//! The Adroit hand as a self-contained [`Mjcf`] model, parsed from the gymnasium-robotics
//! assets: the forearm-mounted 24-DoF hand, its meshes, materials, default classes, contact
//! pairs, tendons, sensors and actuators.

use crate::adroit_dir;
use dexforge_mjcf::{Mjcf, Result};

/// Wraps the include-only hand fragment into a model of its own, rooted at body `wrist`; the
/// caller attaches it where the forearm ends (0.396 m along the forearm body's z axis in the
/// DAPG scenes, which the wrist body's own `pos` already carries).
const WRAPPER: &str = r#"<mujoco model="adroit_hand">
  <include file="adroit_assets.xml"/>
  <worldbody>
    <include file="adroit_model.xml"/>
  </worldbody>
</mujoco>
"#;

/// Parses the Adroit hand. Element origins point into the gymnasium-robotics files.
pub fn hand_model() -> Result<Mjcf> {
    let dir = adroit_dir().map_err(|e| dexforge_mjcf::Error::NotFound(e.to_string()))?;
    Mjcf::from_xml(WRAPPER, dir.join("adroit_hand_wrapper.xml"))
}

#[cfg(test)]
mod tests {
    use dexforge_mjcf::{Kind, ModelSummary};

    #[test]
    fn the_hand_compiles_alone_with_24_actuated_joints() {
        let hand = super::hand_model().unwrap();
        let model = hand.compile().unwrap();
        let s = ModelSummary::of(&model);
        assert_eq!((s.nq, s.nu), (24, 24));
        for tip in [
            "S_fftip", "S_mftip", "S_rftip", "S_lftip", "S_thtip", "S_grasp",
        ] {
            assert!(hand.find(Kind::Site, tip).is_some(), "{tip}");
        }
    }

    #[test]
    fn attaching_with_a_prefix_scopes_every_name() {
        let hand = super::hand_model().unwrap();
        let mut scene = dexforge_mjcf::Mjcf::new("scene");
        scene.worldbody().add(dexforge_mjcf::Body::new("mount"));
        scene.attach(&hand, "left", Some("mount")).unwrap();
        scene.attach(&hand, "right", None).unwrap();
        let model = scene.compile().unwrap();
        assert_eq!(ModelSummary::of(&model).nu, 48);
        assert!(scene.find(Kind::Joint, "left/WRJ1").is_some());
        assert!(
            scene.find(Kind::Position, "right/A_FFJ3").is_some()
                || scene.find(Kind::General, "right/A_FFJ3").is_some()
        );
    }
}
