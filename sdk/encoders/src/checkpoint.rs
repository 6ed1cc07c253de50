//! Checkpoint files: safetensors and PyTorch `.pt`/`.pth` state dicts, with key-prefix handling
//! and a strict taker that refuses missing, extra or misshapen tensors.

use std::collections::{BTreeSet, HashMap};
use std::io::Read;
use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor};
use sha2::{Digest, Sha256};

use crate::Error;

/// Nested entries that PyTorch training code wraps a state dict in (R3M saves `{"r3m": ...}`,
/// MAPLE `{"model": ...}`, DINO's full checkpoints `{"teacher": ...}`), tried in this order when
/// the file's top level holds no tensors.
const NESTED_KEYS: [&str; 5] = ["state_dict", "model", "r3m", "teacher", "module"];

/// The largest magnitude a weight may have: trained networks' weights and statistics are
/// many orders below it, and a product of two values near it overflows f32.
pub const MAX_WEIGHT: f32 = 1e18;

/// All tensors of one checkpoint file, by their key in the file.
pub struct Checkpoint {
    path: PathBuf,
    tensors: HashMap<String, Tensor>,
    sha256: String,
}

impl Checkpoint {
    /// Reads a checkpoint: `.safetensors` through candle's safetensors reader, anything else
    /// (`.pt`, `.pth`, `.bin`) as a PyTorch zip pickle through candle's pickle reader. A pickle
    /// whose top level has no tensors is searched one level down under the usual wrapper keys.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, Error> {
        let path = path.as_ref().to_path_buf();
        let sha256;
        let ckpt_err = |msg: String| Error::Checkpoint {
            path: path.clone(),
            msg,
        };
        let is_safetensors = path.extension().and_then(|e| e.to_str()) == Some("safetensors");
        let tensors: HashMap<String, Tensor> = if is_safetensors {
            // Read once, within the limit on checkpoints, for the hash and the tensors.
            let bytes = dexforge_io::read(&path, dexforge_io::CHECKPOINT)
                .map_err(|e| ckpt_err(format!("cannot read: {e}")))?;
            sha256 = hex(&Sha256::digest(&bytes));
            candle_core::safetensors::load_buffer(&bytes, &Device::Cpu)
                .map_err(|e| ckpt_err(format!("not a readable safetensors file: {e}")))?
        } else {
            sha256 = file_sha256(&path).map_err(|e| ckpt_err(format!("cannot read: {e}")))?;
            let mut found = candle_core::pickle::read_all_with_key(&path, None)
                .map_err(|e| ckpt_err(format!("not a readable PyTorch checkpoint: {e}")))?;
            for key in NESTED_KEYS {
                if !found.is_empty() {
                    break;
                }
                // A missing wrapper key is an error from candle: that just means "try the next".
                found =
                    candle_core::pickle::read_all_with_key(&path, Some(key)).unwrap_or_default();
            }
            found.into_iter().collect()
        };
        if tensors.is_empty() {
            return Err(ckpt_err(format!(
                "holds no tensors (looked at the top level and under {NESTED_KEYS:?})"
            )));
        }
        Ok(Self {
            path,
            tensors,
            sha256,
        })
    }

    /// The file this checkpoint came from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// SHA-256 of the file's bytes (hex), the weights part of an encoder's id.
    pub fn sha256(&self) -> &str {
        &self.sha256
    }

    /// Every key in the file.
    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.tensors.keys().map(String::as_str)
    }

    /// Picks the prefix under which this file stores a model whose state dict contains `probe`
    /// (a key every layout of that model has, e.g. `"conv1.weight"`): the first of `candidates`
    /// for which `prefix + probe` exists. `explicit` overrides the search.
    pub fn resolve_prefix(
        &self,
        probe: &str,
        candidates: &[&str],
        explicit: Option<&str>,
    ) -> Result<String, Error> {
        if let Some(p) = explicit {
            if self.tensors.contains_key(&format!("{p}{probe}")) {
                return Ok(p.to_string());
            }
            return Err(Error::Checkpoint {
                path: self.path.clone(),
                msg: format!("no tensor `{p}{probe}`: the prefix `{p}` does not fit this file"),
            });
        }
        for p in candidates {
            if self.tensors.contains_key(&format!("{p}{probe}")) {
                return Ok(p.to_string());
            }
        }
        let mut sample: Vec<&str> = self.keys().collect();
        sample.sort();
        sample.truncate(5);
        Err(Error::Checkpoint {
            path: self.path.clone(),
            msg: format!(
                "no `{probe}` under any known prefix {candidates:?} (first keys: {sample:?})"
            ),
        })
    }

    /// A strict taker for the tensors under `prefix`.
    pub fn params<'a>(&'a self, prefix: &str, device: &Device) -> Params<'a> {
        Params {
            ckpt: self,
            prefix: prefix.to_string(),
            device: device.clone(),
            taken: BTreeSet::new(),
        }
    }
}

/// Takes a model's tensors out of a [`Checkpoint`] one key at a time, checking each shape, and at
/// [`Params::finish`] refuses any tensor under the prefix that the model did not take.
pub struct Params<'a> {
    ckpt: &'a Checkpoint,
    prefix: String,
    device: Device,
    taken: BTreeSet<String>,
}

impl Params<'_> {
    /// The tensor at `prefix + key`, as f32 on the model's device, with exactly `shape`.
    pub fn get(&mut self, key: &str, shape: &[usize]) -> Result<Tensor, Error> {
        let t = self.get_any(key)?;
        if t.dims() != shape {
            return Err(Error::Shape {
                path: self.ckpt.path.clone(),
                key: format!("{}{key}", self.prefix),
                expected: shape.to_vec(),
                found: t.dims().to_vec(),
            });
        }
        Ok(t)
    }

    /// The tensor at `prefix + key` whatever its shape (for a shape the caller derives from it).
    pub fn get_any(&mut self, key: &str) -> Result<Tensor, Error> {
        let full = format!("{}{key}", self.prefix);
        let t = self.ckpt.tensors.get(&full).ok_or_else(|| Error::Missing {
            path: self.ckpt.path.clone(),
            key: full.clone(),
        })?;
        self.taken.insert(full.clone());
        let bad = |msg: String| Error::Checkpoint {
            path: self.ckpt.path.clone(),
            msg: format!("`{full}`: {msg}"),
        };
        let t = t.to_dtype(DType::F32).map_err(|e| bad(e.to_string()))?;
        // A weight that is not finite, or so large that the first product overflows, gives
        // features of NaN that would show only as a policy's NaN actions after training.
        let values = t
            .flatten_all()
            .and_then(|v| v.to_vec1::<f32>())
            .map_err(|e| bad(e.to_string()))?;
        if let Some((i, v)) = values
            .iter()
            .enumerate()
            .find(|(_, v)| !(v.abs() <= MAX_WEIGHT))
        {
            return Err(bad(format!(
                "value {v} at index {i} is not a usable weight (not finite, or past {MAX_WEIGHT:e})"
            )));
        }
        t.to_device(&self.device).map_err(|e| bad(e.to_string()))
    }

    /// A shape error for `prefix + key`, with the expected shape described in words.
    pub fn shape_error(&self, key: &str, expected: &str, found: &[usize]) -> Error {
        Error::Layout {
            path: self.ckpt.path.clone(),
            key: format!("{}{key}", self.prefix),
            expected: expected.to_string(),
            found: found.to_vec(),
        }
    }

    /// A missing-tensor error for `prefix + key`.
    pub fn missing(&self, key: &str) -> Error {
        Error::Missing {
            path: self.ckpt.path.clone(),
            key: format!("{}{key}", self.prefix),
        }
    }

    /// Whether `prefix + key` exists (for optional parts such as a projection).
    pub fn has(&self, key: &str) -> bool {
        self.ckpt
            .tensors
            .contains_key(&format!("{}{key}", self.prefix))
    }

    /// Marks every tensor under the prefix whose remaining key satisfies `ignore` as known and
    /// unused (a classifier head, BatchNorm's `num_batches_tracked`), then refuses any other
    /// tensor under the prefix that was not taken.
    pub fn finish(self, ignore: impl Fn(&str) -> bool) -> Result<(), Error> {
        let mut extra: Vec<String> = self
            .ckpt
            .tensors
            .iter()
            .filter_map(|(k, t)| {
                let rest = k.strip_prefix(self.prefix.as_str())?;
                (!self.taken.contains(k) && !ignore(rest)).then(|| format!("{k} {:?}", t.dims()))
            })
            .collect();
        if extra.is_empty() {
            return Ok(());
        }
        extra.sort();
        Err(Error::Extra {
            path: self.ckpt.path.clone(),
            keys: extra,
        })
    }
}

fn file_sha256(path: &Path) -> std::io::Result<String> {
    let mut f = dexforge_io::reader(path, dexforge_io::CHECKPOINT)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(hex(&h.finalize()))
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
