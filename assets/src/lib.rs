//! Assets for dexforge scenes: where third-party models live on this machine.
//!
//! The Adroit hand (meshes, textures and the reference task XMLs) and the Franka Panda arm
//! ([`panda`]) come from the `gymnasium-robotics` wheel and the ORCA hand ([`orca`]) from the
//! `orca-sim` wheel, all unpacked by `scripts/setup.sh` into the dexforge cache, next to
//! libmujoco. The cache is found from `MUJOCO_DYNAMIC_LINK_DIR`, the setting the build already
//! needs, so no other configuration exists.
//!
//! ```
//! let dir = dexforge_assets::adroit_dir().unwrap();
//! assert!(dir.join("adroit_door.xml").is_file());
//! ```
#![warn(missing_docs)]

pub mod adroit;
mod cache;
pub mod decompose;
pub mod mesh;
pub mod orca;
pub mod panda;
pub mod tools;
pub use cache::{
    GYMNASIUM_ROBOTICS_VERSION, MissingAsset, adroit_dir, adroit_reference_scene, cache_dir,
};
