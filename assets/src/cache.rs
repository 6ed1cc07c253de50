//! Where the third-party models live: the dexforge cache next to libmujoco, and the Adroit
//! assets unpacked into it.

use std::path::PathBuf;

/// The `gymnasium-robotics` release the Adroit assets come from.
pub const GYMNASIUM_ROBOTICS_VERSION: &str = "1.4.2";

/// An asset that is not where the set-up script puts it.
#[derive(Debug, thiserror::Error)]
#[error("{what} not found at {}; run scripts/setup.sh (it fetches the pinned wheels)", path.display())]
pub struct MissingAsset {
    /// What was looked for.
    pub what: String,
    /// Where.
    pub path: PathBuf,
}

/// The dexforge cache directory (holds libmujoco and unpacked third-party assets).
pub fn cache_dir() -> PathBuf {
    PathBuf::from(env!("DEXFORGE_CACHE_DIR"))
}

/// The Adroit asset folder (`adroit_*.xml`, `resources/meshes`, `resources/textures`).
pub fn adroit_dir() -> Result<PathBuf, MissingAsset> {
    let dir = cache_dir()
        .join(format!("gymnasium-robotics-{GYMNASIUM_ROBOTICS_VERSION}"))
        .join("adroit_hand");
    if dir.join("adroit_model.xml").is_file() {
        Ok(dir)
    } else {
        Err(MissingAsset {
            what: "the Adroit hand assets".into(),
            path: dir,
        })
    }
}

/// A scene file of the gymnasium-robotics Adroit assets (`adroit_door.xml`; the task
/// registry names each DAPG task's reference scene).
pub fn adroit_reference_scene(file: &str) -> Result<PathBuf, MissingAsset> {
    let path = adroit_dir()?.join(file);
    if path.is_file() {
        Ok(path)
    } else {
        Err(MissingAsset {
            what: format!("reference scene '{file}'"),
            path,
        })
    }
}
