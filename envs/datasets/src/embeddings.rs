//! Cached image features of a dataset's camera frames, kept inside the dataset beside the
//! replay buffer's own groups (which readers of `data/` and `meta/` never look at):
//!
//! ```text
//! embeddings/<camera>/<key>/      float32 (copies, steps, dim), chunks (1, 256, dim), Blosc
//! embeddings/<camera>/<key>/.zattrs  encoder id, copies, seed, augmentation, progress
//! ```
//!
//! `<key>` is the first 16 hex digits of the SHA-256 of everything that decides the features
//! ([`EmbeddingSpec`]: the encoder's id, which names its weights' hash and its preprocessing,
//! the number of copies, the seed and the augmentation), so features of another encoder, other
//! weights or other options land in another folder and a stale cache is never read. Copy 0
//! holds the features of the frames as stored, copies 1.. those of augmented frames.
//!
//! Episodes are written one at a time and the progress (`episodes_done`, and the episode ends
//! they cover) is committed in the attributes after each, through a rename, so an interrupted
//! run resumes at the first episode not committed. A cache whose committed episode ends are not
//! those of the dataset (a dataset replaced under the same path) is discarded and rebuilt.

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};
use zarrs::array::Array;
use zarrs::array_subset::ArraySubset;

use crate::error::{DatasetError, err};
use crate::schema::Dtype;
use crate::store::{AtomicStore, CHUNK, Dataset, new_metadata, write_atomic};

/// Everything that decides a cache's features.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EmbeddingSpec {
    /// The encoder's id (name, weights hash, preprocessing).
    pub encoder: String,
    /// The camera whose frames (`data/img_<camera>`) are encoded.
    pub camera: String,
    /// Copies per frame: 1 (the frames as stored) plus the augmented ones.
    pub copies: usize,
    /// Seed of the augmentations.
    pub seed: u64,
    /// Description of the augmentation (its parameters), empty without one.
    pub augmentation: String,
}

impl EmbeddingSpec {
    /// The cache's folder name: 16 hex digits of the SHA-256 of the spec.
    pub fn key(&self) -> String {
        let text = format!(
            "encoder={}\ncopies={}\nseed={}\naugmentation={}",
            self.encoder, self.copies, self.seed, self.augmentation
        );
        let digest = Sha256::digest(text.as_bytes());
        digest[..8].iter().map(|b| format!("{b:02x}")).collect()
    }

    fn attrs(&self) -> serde_json::Value {
        serde_json::json!({
            "encoder": self.encoder,
            "camera": self.camera,
            "copies": self.copies,
            "seed": self.seed,
            "augmentation": self.augmentation,
        })
    }
}

/// One camera's cached features for one [`EmbeddingSpec`].
pub struct Embeddings {
    dir: PathBuf,
    key: String,
    spec: EmbeddingSpec,
    array: Option<Array<AtomicStore>>,
    /// Episode ends covered by the committed episodes.
    ends: Vec<i64>,
    restarted: bool,
}

/// A cache as listed by [`Dataset::embedding_caches`].
#[derive(Clone, Debug, PartialEq)]
pub struct CacheInfo {
    /// The cache's folder.
    pub path: PathBuf,
    /// What decides its features.
    pub spec: EmbeddingSpec,
    /// Feature width.
    pub dim: usize,
    /// Episodes whose features are complete.
    pub episodes_done: usize,
}

fn read_attrs(dir: &Path) -> Result<Option<serde_json::Value>, DatasetError> {
    let p = dir.join(".zattrs");
    match dexforge_io::read_to_string(&p, dexforge_io::METADATA) {
        Ok(t) => serde_json::from_str(&t).map(Some).map_err(|e| err(&p, e)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(err(&p, e)),
    }
}

fn spec_of(dir: &Path, a: &serde_json::Value) -> Result<EmbeddingSpec, DatasetError> {
    let p = dir.join(".zattrs");
    let s = |k: &str| {
        a[k].as_str()
            .map(String::from)
            .ok_or_else(|| err(&p, format!("no string '{k}'")))
    };
    let u = |k: &str| {
        a[k].as_u64()
            .ok_or_else(|| err(&p, format!("no whole number '{k}'")))
    };
    Ok(EmbeddingSpec {
        encoder: s("encoder")?,
        camera: s("camera")?,
        copies: u("copies")? as usize,
        seed: u("seed")?,
        augmentation: s("augmentation")?,
    })
}

fn ends_of(a: &serde_json::Value) -> Vec<i64> {
    a["episode_ends"]
        .as_array()
        .map(|v| v.iter().filter_map(|x| x.as_i64()).collect())
        .unwrap_or_default()
}

impl Dataset {
    /// Opens the cache of `spec`'s features, or prepares a new one (nothing is written before
    /// the first episode). The camera must be one the dataset holds frames of.
    pub fn embeddings(&self, spec: &EmbeddingSpec) -> Result<Embeddings, DatasetError> {
        // The cache's arrays and their progress attributes are written in v2's files.
        if self.format() != crate::ZarrFormat::V2 {
            return Err(err(
                &self.root,
                "image embeddings are kept in zarr v2 stores only; this store is zarr v3",
            ));
        }
        let image = format!("img_{}", spec.camera);
        match self.schema().get(&image) {
            Some(f) if f.dtype == Dtype::Uint8 && f.shape.len() == 3 && f.shape[2] == 3 => {}
            _ => {
                let cams: Vec<String> = self
                    .schema()
                    .features()
                    .filter_map(|f| f.key.strip_prefix("img_").map(String::from))
                    .collect();
                return Err(err(
                    &self.root,
                    format!(
                        "no frames of camera '{}' (data/{image}); the dataset has cameras [{}]",
                        spec.camera,
                        cams.join(", ")
                    ),
                ));
            }
        }
        if spec.copies == 0 {
            return Err(err(
                &self.root,
                "an embedding cache needs at least one copy",
            ));
        }
        let key = spec.key();
        let dir = self.root.join("embeddings").join(&spec.camera).join(&key);
        let mut e = Embeddings {
            dir: dir.clone(),
            key: format!("/embeddings/{}/{key}", spec.camera),
            spec: spec.clone(),
            array: None,
            ends: Vec::new(),
            restarted: false,
        };
        let Some(attrs) = read_attrs(&dir)? else {
            return Ok(e);
        };
        let stored = spec_of(&dir, &attrs)?;
        if &stored != spec {
            return Err(err(
                &dir,
                format!("holds the features of {stored:?}, not of {spec:?}"),
            ));
        }
        let ends = ends_of(&attrs);
        if self.episode_ends().starts_with(&ends) {
            let a = Dataset::open_array(&self.store, &dir, &e.key)?;
            e.array = Some(a);
            e.ends = ends;
        } else {
            // The dataset is not the one these features were computed from: the folder is
            // replaced when the first episode is written.
            e.restarted = true;
        }
        Ok(e)
    }

    /// Every embedding cache the dataset holds.
    pub fn embedding_caches(&self) -> Result<Vec<CacheInfo>, DatasetError> {
        let root = self.root.join("embeddings");
        let mut out = Vec::new();
        let Ok(cams) = std::fs::read_dir(&root) else {
            return Ok(out);
        };
        let mut dirs = Vec::new();
        for cam in cams {
            let cam = cam.map_err(|e| err(&root, e))?.path();
            let Ok(keys) = std::fs::read_dir(&cam) else {
                continue;
            };
            for k in keys {
                let k = k.map_err(|e| err(&cam, e))?.path();
                if k.join(".zarray").is_file() {
                    dirs.push(k);
                }
            }
        }
        dirs.sort();
        for dir in dirs {
            let Some(attrs) = read_attrs(&dir)? else {
                continue;
            };
            let p = dir.join(".zarray");
            let text =
                dexforge_io::read_to_string(&p, dexforge_io::METADATA).map_err(|e| err(&p, e))?;
            let meta: serde_json::Value = serde_json::from_str(&text).map_err(|e| err(&p, e))?;
            out.push(CacheInfo {
                spec: spec_of(&dir, &attrs)?,
                dim: meta["shape"][2].as_u64().unwrap_or(0) as usize,
                episodes_done: ends_of(&attrs).len(),
                path: dir,
            });
        }
        Ok(out)
    }
}

impl Embeddings {
    /// Episodes whose features are committed; the next one to write.
    pub fn episodes_done(&self) -> usize {
        self.ends.len()
    }

    /// Steps whose features are committed.
    pub fn steps_done(&self) -> usize {
        self.ends.last().copied().unwrap_or(0) as usize
    }

    /// True when a cache of this spec was found computed from other episodes (it is replaced
    /// when the first episode is written).
    pub fn restarted(&self) -> bool {
        self.restarted
    }

    /// Feature width, once known (after the first episode).
    pub fn dim(&self) -> Option<usize> {
        self.array.as_ref().map(|a| a.shape()[2] as usize)
    }

    /// The cache's folder.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// What decides the features.
    pub fn spec(&self) -> &EmbeddingSpec {
        &self.spec
    }

    /// Writes and commits the features of the next episode of `ds` ([`Self::episodes_done`]):
    /// `features` holds `copies x steps x dim` values, copy-major.
    pub fn write_episode(
        &mut self,
        ds: &Dataset,
        features: &[f32],
        dim: usize,
    ) -> Result<(), DatasetError> {
        let ep = self.episodes_done();
        let Some(&end) = ds.episode_ends().get(ep) else {
            return Err(err(
                &self.dir,
                format!(
                    "the dataset has no episode {ep} ({} episodes)",
                    ds.episodes()
                ),
            ));
        };
        let start = self.steps_done();
        let steps = end as usize - start;
        let copies = self.spec.copies;
        if dim == 0 || features.len() != copies * steps * dim {
            return Err(err(
                &self.dir,
                format!(
                    "episode {ep}: {} feature values given, expected {copies} copies x {steps} steps x {dim}",
                    features.len()
                ),
            ));
        }
        if let Some(d) = self.dim().filter(|&d| d != dim) {
            return Err(err(
                &self.dir,
                format!("episode {ep}: features of width {dim}, the cache holds width {d}"),
            ));
        }
        if self.array.is_none() {
            if self.restarted && self.dir.exists() {
                std::fs::remove_dir_all(&self.dir).map_err(|x| err(&self.dir, x))?;
            }
            for g in [
                self.dir.parent().expect("camera"),
                &ds.root.join("embeddings"),
            ] {
                let f = g.join(".zgroup");
                if !f.is_file() {
                    write_atomic(&f, b"{\n    \"zarr_format\": 2\n}").map_err(|e| err(&f, e))?;
                }
            }
            let meta = new_metadata(&[copies, 0, dim], &[1, CHUNK, dim], Dtype::Float32, true);
            self.array = Some(Dataset::create_array(
                &ds.store, &self.dir, &self.key, meta,
            )?);
        }
        let a = self.array.as_mut().expect("created above");
        let dir = &self.dir;
        let e = |x: Box<dyn std::error::Error + Send + Sync>| DatasetError::Episode {
            path: dir.clone(),
            episode: ep,
            source: x,
        };
        let shape = (a.shape()[1] as usize).max(end as usize);
        a.set_shape(vec![copies as u64, shape as u64, dim as u64])
            .map_err(|x| e(x.into()))?;
        let sub = ArraySubset::new_with_ranges(&[
            0..copies as u64,
            start as u64..end as u64,
            0..dim as u64,
        ]);
        a.store_array_subset_elements(&sub, features)
            .map_err(|x| e(x.into()))?;
        a.store_metadata().map_err(|x| e(x.into()))?;
        self.ends.push(end);
        let mut attrs = self.spec.attrs();
        attrs["episode_ends"] = serde_json::json!(self.ends);
        attrs["episodes_done"] = serde_json::json!(self.ends.len());
        let p = self.dir.join(".zattrs");
        write_atomic(&p, attrs.to_string().as_bytes()).map_err(|x| err(&p, x))
    }

    /// The committed features of copy `copy`, steps `a..b`: `(b - a) x dim` values.
    pub fn read(&self, copy: usize, a: usize, b: usize) -> Result<Vec<f32>, DatasetError> {
        let Some(arr) = &self.array else {
            return Err(err(&self.dir, "no features computed yet"));
        };
        if copy >= self.spec.copies || a > b || b > self.steps_done() {
            return Err(err(
                &self.dir,
                format!(
                    "copy {copy}, steps {a}..{b} are outside the {} copies x {} steps computed",
                    self.spec.copies,
                    self.steps_done()
                ),
            ));
        }
        let dim = arr.shape()[2];
        let sub = ArraySubset::new_with_ranges(&[
            copy as u64..copy as u64 + 1,
            a as u64..b as u64,
            0..dim,
        ]);
        arr.retrieve_array_subset_elements(&sub)
            .map_err(|e| err(&self.dir, e))
    }
}
