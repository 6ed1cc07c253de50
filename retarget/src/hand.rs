//! Loading a robot hand to retarget onto: the shipped Adroit hand, a URDF or an MJCF file,
//! with the retargeting config that goes with it.

use std::path::Path;

use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase;

use crate::config::{self, Config};
use crate::kinematics::Kinematics;

/// Why a hand could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum HandError {
    /// The hand's model does not parse or compile (the error names the file).
    #[error(transparent)]
    Model(Box<dexforge_mjcf::Error>),
    /// The retargeting config is unusable (the error names the file).
    #[error(transparent)]
    Config(#[from] config::ConfigError),
    /// Anything else about the hand `what`.
    #[error("{what}: {message}")]
    Hand {
        /// The hand or file it concerns.
        what: String,
        /// What went wrong.
        message: String,
    },
}

impl From<dexforge_mjcf::Error> for HandError {
    fn from(e: dexforge_mjcf::Error) -> HandError {
        HandError::Model(Box::new(e))
    }
}

fn err(what: &str, e: impl std::fmt::Display) -> HandError {
    HandError::Hand {
        what: what.to_string(),
        message: e.to_string(),
    }
}

/// The robot hand `hand` (`adroit`, `orca`, `PATH.urdf` or `PATH.xml`, an MJCF file whose
/// first body is the hand's root) and its retargeting config: `config` when given, else the
/// shipped one for adroit and orca (other hands need one).
pub fn load_hand(hand: &str, config: Option<&Path>) -> Result<(Kinematics, Config), HandError> {
    let kin = if hand == "adroit" {
        let model = dexforge_assets::adroit::hand_model().and_then(|m| m.compile())?;
        Kinematics::from_mujoco(&model, "wrist").map_err(|e| err(hand, e))?
    } else if hand == "orca" {
        orca_hand()?
    } else if hand.ends_with(".urdf") {
        let text =
            dexforge_io::read_to_string(hand, dexforge_io::URDF).map_err(|e| err(hand, e))?;
        let robot = urdf_rs::read_from_string(&text).map_err(|e| err(hand, e))?;
        Kinematics::from_urdf(&robot).map_err(|e| err(hand, e))?
    } else if hand.ends_with(".xml") {
        let model = dexforge_mjcf::Mjcf::from_file(hand).and_then(|m| m.compile())?;
        let root = model
            .id_to_name(MjtObjBase::mjOBJ_BODY, 1)
            .unwrap_or("")
            .to_string();
        Kinematics::from_mujoco(&model, &root).map_err(|e| err(hand, e))?
    } else {
        return Err(err(
            &format!("--hand '{hand}'"),
            "use adroit, orca, a .urdf or a .xml (MJCF) file",
        ));
    };
    let config = match (config, hand) {
        (Some(c), _) => config::read(c)?,
        (None, "adroit") => config::adroit()?,
        (None, "orca") => config::orca()?,
        (None, _) => return Err(err(hand, "give --config CFG.yml for this hand")),
    };
    config.check_names(&kin)?;
    Ok((kin, config))
}

/// The ORCA v1 right hand with the twin's palm and fingertip sites, rooted at its wrist tower
/// (`right_tower`): the hand of the `orca-*` tasks, under its own (unprefixed) names.
pub fn orca_hand() -> Result<Kinematics, HandError> {
    let mut m = dexforge_assets::orca::hand_model()?;
    dexforge_assets::orca::add_sites(&mut m, "")?;
    let model = m.compile()?;
    Kinematics::from_mujoco(&model, "right_tower").map_err(|e| err("orca", e))
}
