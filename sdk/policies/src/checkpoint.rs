//! Checkpoints: a directory holding `model.safetensors` (the weights, by key) and `config.json`
//! (`{"kind": "mlp" | "dit", "format": 1, "config": {...}}`).
//!
//! Loading refuses a weights file whose tensors do not match the configuration (each missing,
//! extra or misshapen tensor is named) and a configuration of another kind of policy.

use crate::nn::Params;
use crate::{PolicyError, Result};
use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize, de::DeserializeOwned};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// The weights file inside a checkpoint directory.
pub const WEIGHTS_FILE: &str = "model.safetensors";
/// The configuration file inside a checkpoint directory.
pub const CONFIG_FILE: &str = "config.json";
const FORMAT: u32 = 1;

/// Which policy a checkpoint holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CheckpointKind {
    /// [`crate::MlpPolicy`].
    Mlp,
    /// [`crate::DitPolicy`].
    Dit,
}

#[derive(Serialize, Deserialize)]
struct Header<C> {
    kind: CheckpointKind,
    format: u32,
    config: C,
}

#[derive(Deserialize)]
struct KindOnly {
    kind: CheckpointKind,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> PolicyError + '_ {
    move |source| PolicyError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes `params` and `config` into the directory `dir` (created if needed).
pub fn save<C: Serialize>(
    dir: &Path,
    kind: CheckpointKind,
    config: &C,
    params: &Params,
) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let cfg_path = dir.join(CONFIG_FILE);
    let header = Header {
        kind,
        format: FORMAT,
        config,
    };
    let text = serde_json::to_string_pretty(&header).map_err(|e| PolicyError::Config {
        path: cfg_path.clone(),
        msg: e.to_string(),
    })?;
    std::fs::write(&cfg_path, text).map_err(io(&cfg_path))?;
    let w_path = dir.join(WEIGHTS_FILE);
    let tensors: std::collections::HashMap<String, Tensor> = params.tensors().into_iter().collect();
    candle_core::safetensors::save(&tensors, &w_path).map_err(|e| PolicyError::Weights {
        path: w_path,
        msg: e.to_string(),
    })
}

fn read_text(dir: &Path) -> Result<(PathBuf, String)> {
    let path = dir.join(CONFIG_FILE);
    let text = dexforge_io::read_to_string(&path, dexforge_io::METADATA).map_err(io(&path))?;
    Ok((path, text))
}

/// Which policy the checkpoint in `dir` holds (a runner uses this to pick the loader).
pub fn kind(dir: &Path) -> Result<CheckpointKind> {
    let (path, text) = read_text(dir)?;
    let k: KindOnly = serde_json::from_str(&text).map_err(|e| PolicyError::Config {
        path,
        msg: format!("no policy kind: {e}"),
    })?;
    Ok(k.kind)
}

/// Reads the configuration of a `want` checkpoint from `dir`.
pub fn read_config<C: DeserializeOwned>(dir: &Path, want: CheckpointKind) -> Result<C> {
    let (path, text) = read_text(dir)?;
    let found = kind(dir)?;
    if found != want {
        return Err(PolicyError::Config {
            path,
            msg: format!("holds a {found:?} policy, not a {want:?} policy"),
        });
    }
    let h: Header<C> = serde_json::from_str(&text).map_err(|e| PolicyError::Config {
        path: path.clone(),
        msg: e.to_string(),
    })?;
    if h.format != FORMAT {
        return Err(PolicyError::Config {
            path,
            msg: format!(
                "checkpoint format {} is not the supported format {FORMAT}",
                h.format
            ),
        });
    }
    Ok(h.config)
}

/// The tensors of the safetensors file at `path`, read within [`dexforge_io::CHECKPOINT`].
fn load_tensors(path: &Path, device: &Device) -> Result<HashMap<String, Tensor>> {
    let weights = |msg: String| PolicyError::Weights {
        path: path.to_path_buf(),
        msg,
    };
    let bytes =
        dexforge_io::read(path, dexforge_io::CHECKPOINT).map_err(|e| weights(e.to_string()))?;
    candle_core::safetensors::load_buffer(&bytes, device).map_err(|e| weights(e.to_string()))
}

/// Reads the weights of the checkpoint in `dir`; also returns the file's path for error messages.
pub fn read_weights(dir: &Path, device: &Device) -> Result<(BTreeMap<String, Tensor>, String)> {
    let path = dir.join(WEIGHTS_FILE);
    let map = load_tensors(&path, device)?;
    Ok((map.into_iter().collect(), path.display().to_string()))
}

/// The optimizer moments inside a trainer checkpoint directory.
pub const TRAINER_WEIGHTS_FILE: &str = "trainer.safetensors";
/// The trainer's position (steps, generator, settings) inside a trainer checkpoint directory.
pub const TRAINER_FILE: &str = "trainer.json";

#[derive(Serialize, Deserialize)]
struct TrainerHeader<T> {
    steps: usize,
    rng: crate::rng::RngState,
    train: T,
}

/// Writes a trainer's state next to its policy's checkpoint in `dir`: the Adam moments, the
/// step count, the generator's position and the training settings `train`.
pub(crate) fn save_trainer<T: Serialize>(
    dir: &Path,
    adam: &crate::optim::Adam,
    steps: usize,
    rng: &crate::Rng,
    train: &T,
) -> Result<()> {
    let w_path = dir.join(TRAINER_WEIGHTS_FILE);
    let tensors: std::collections::HashMap<String, Tensor> = adam.state().into_iter().collect();
    candle_core::safetensors::save(&tensors, &w_path).map_err(|e| PolicyError::Weights {
        path: w_path,
        msg: e.to_string(),
    })?;
    let path = dir.join(TRAINER_FILE);
    let h = TrainerHeader {
        steps,
        rng: rng.state(),
        train,
    };
    let text = serde_json::to_string_pretty(&h).map_err(|e| PolicyError::Config {
        path: path.clone(),
        msg: e.to_string(),
    })?;
    std::fs::write(&path, text).map_err(io(&path))
}

/// Reads a trainer state written by [`save_trainer`]: restores `adam` and returns the step
/// count, the generator and the training settings.
pub(crate) fn load_trainer<T: DeserializeOwned>(
    dir: &Path,
    adam: &mut crate::optim::Adam,
    device: &Device,
) -> Result<(usize, crate::Rng, T)> {
    let path = dir.join(TRAINER_FILE);
    let text = dexforge_io::read_to_string(&path, dexforge_io::METADATA).map_err(io(&path))?;
    let h: TrainerHeader<T> = serde_json::from_str(&text).map_err(|e| PolicyError::Config {
        path: path.clone(),
        msg: e.to_string(),
    })?;
    let rng = crate::Rng::from_state(&h.rng).ok_or_else(|| PolicyError::Config {
        path: path.clone(),
        msg: "malformed generator state 'rng'".into(),
    })?;
    let w_path = dir.join(TRAINER_WEIGHTS_FILE);
    let map = load_tensors(&w_path, device)?;
    adam.restore(
        map.into_iter().collect(),
        h.steps,
        &w_path.display().to_string(),
    )?;
    Ok((h.steps, rng, h.train))
}
