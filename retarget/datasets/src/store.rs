//! Demonstration datasets in Diffusion Policy's replay-buffer layout, as a zarr (v2) store:
//! `data/<key>` holds all episodes concatenated on axis 0, `meta/episode_ends` the cumulative
//! episode ends (int64). Python `zarr.open(path)` reads it.
//!
//! Appending writes the new episode's chunks, then each array's `.zarray` (new shape), then
//! `meta/episode_ends`, every file through a temporary file and a rename. A recording killed
//! before the last step leaves the store describing the episodes completed before it: the
//! next open ignores data past the last episode end, and the next append overwrites it. Only
//! the one chunk an episode shares with its predecessor is rewritten on append (chunks of
//! `CHUNK` steps; images are chunked one step at a time, so never).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::schema::{Dtype, EpisodeBuffer, Feature, Schema};

/// Steps per chunk of non-image arrays.
pub const CHUNK: usize = 256;

/// One column of an episode: `steps x tail` values.
#[derive(Clone, Debug, PartialEq)]
pub enum Column {
    /// Real values (stored as float64).
    F64 {
        /// Shape of one step.
        tail: Vec<usize>,
        /// Values, step-major.
        data: Vec<f64>,
    },
    /// Bytes (images, stored as uint8).
    U8 {
        /// Shape of one step.
        tail: Vec<usize>,
        /// Values, step-major.
        data: Vec<u8>,
    },
}

impl Column {
    /// Shape of one step.
    pub fn tail(&self) -> &[usize] {
        match self {
            Column::F64 { tail, .. } | Column::U8 { tail, .. } => tail,
        }
    }
    fn step_len(&self) -> usize {
        self.tail().iter().product::<usize>().max(1)
    }
    /// Number of steps held.
    pub fn steps(&self) -> usize {
        let n = match self {
            Column::F64 { data, .. } => data.len(),
            Column::U8 { data, .. } => data.len(),
        };
        n / self.step_len()
    }
    /// Element type.
    pub fn dtype(&self) -> Dtype {
        match self {
            Column::F64 { .. } => Dtype::Float64,
            Column::U8 { .. } => Dtype::Uint8,
        }
    }
    fn item(&self) -> usize {
        match self {
            Column::F64 { .. } => 8,
            Column::U8 { .. } => 1,
        }
    }
    /// Bytes of steps `a..b`.
    fn bytes(&self, a: usize, b: usize) -> Vec<u8> {
        let s = self.step_len();
        match self {
            Column::F64 { data, .. } => data[a * s..b * s]
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect(),
            Column::U8 { data, .. } => data[a * s..b * s].to_vec(),
        }
    }
}

/// Why a dataset could not be read or written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct DatasetError {
    /// The file or folder.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

#[derive(Clone, Debug, PartialEq)]
struct ArrayInfo {
    tail: Vec<usize>,
    dtype: String,
    chunk: usize,
    item: usize,
}

/// An open dataset.
pub struct Dataset {
    root: PathBuf,
    arrays: BTreeMap<String, ArrayInfo>,
    schema: Schema,
    episode_ends: Vec<i64>,
}

fn err(path: &Path, e: impl std::fmt::Display) -> DatasetError {
    DatasetError {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Writes `bytes` to `path` through a temporary file and a rename.
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), DatasetError> {
    let tmp = path.with_extension("dexforge-tmp");
    std::fs::write(&tmp, bytes).map_err(|e| err(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| err(path, e))
}

fn zarray(shape: &[usize], chunks: &[usize], dtype: &str) -> String {
    let fill = if dtype == "|u1" || dtype == "<i8" {
        "0"
    } else {
        "0.0"
    };
    let list = |v: &[usize]| {
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    format!(
        "{{\"chunks\": [{}], \"compressor\": null, \"dimension_separator\": \".\", \"dtype\": \"{dtype}\", \"fill_value\": {fill}, \"filters\": null, \"order\": \"C\", \"shape\": [{}], \"zarr_format\": 2}}",
        list(chunks),
        list(shape)
    )
}

impl Dataset {
    /// Opens the dataset at `path`; an error if there is none (nothing is created).
    pub fn open_existing(path: &Path) -> Result<Dataset, DatasetError> {
        if !path.join(".zgroup").is_file() {
            return Err(err(path, "not a dataset (no .zgroup)"));
        }
        Self::open(path)
    }

    /// Opens the dataset at `path`, creating an empty one if there is none.
    pub fn open(path: &Path) -> Result<Dataset, DatasetError> {
        let mut d = Dataset {
            root: path.to_path_buf(),
            arrays: BTreeMap::new(),
            schema: Schema::default(),
            episode_ends: Vec::new(),
        };
        if !path.join(".zgroup").is_file() {
            for g in ["", "data", "meta"] {
                let dir = path.join(g);
                std::fs::create_dir_all(&dir).map_err(|e| err(&dir, e))?;
                write_atomic(&dir.join(".zgroup"), b"{\"zarr_format\": 2}")?;
            }
            d.write_episode_ends()?;
            return Ok(d);
        }
        let ends = path.join("meta").join("episode_ends");
        let meta = Self::read_meta(&ends)?;
        let n = meta.0[0];
        if n > 0 {
            let bytes = std::fs::read(ends.join("0")).map_err(|e| err(&ends, e))?;
            d.episode_ends = bytes
                .chunks(8)
                .take(n)
                .map(|c| i64::from_le_bytes(c.try_into().expect("8")))
                .collect();
        }
        let data = path.join("data");
        for entry in std::fs::read_dir(&data).map_err(|e| err(&data, e))? {
            let entry = entry.map_err(|e| err(&data, e))?;
            if entry.path().join(".zarray").is_file() {
                let (shape, chunks, dtype) = Self::read_meta(&entry.path())?;
                let item = if dtype == "|u1" { 1 } else { 8 };
                let name = entry.file_name().to_string_lossy().to_string();
                d.arrays.insert(
                    name,
                    ArrayInfo {
                        tail: shape[1..].to_vec(),
                        dtype,
                        chunk: chunks[0],
                        item,
                    },
                );
            }
        }
        d.schema = d.stored_schema()?;
        Ok(d)
    }

    /// The schema kept in the attributes when it describes the arrays (it adds the component
    /// names), else the one the arrays' metadata gives.
    fn stored_schema(&self) -> Result<Schema, DatasetError> {
        let from_arrays = Schema::new(self.arrays.iter().map(|(k, a)| {
            let dtype = if a.item == 1 {
                Dtype::Uint8
            } else {
                Dtype::Float64
            };
            Feature::new(k, dtype, &a.tail)
        }))
        .map_err(|e| err(&self.root, e.message))?;
        let attrs = self.attrs()?;
        if attrs["features"].is_null() {
            return Ok(from_arrays);
        }
        let p = self.root.join(".zattrs");
        let stored = Schema::from_json(&attrs["features"]).map_err(|e| err(&p, e.message))?;
        let plain = |s: &Schema| {
            s.features()
                .map(|f| (f.key.clone(), f.dtype, f.shape.clone()))
                .collect::<Vec<_>>()
        };
        if !from_arrays.is_empty() && plain(&stored) != plain(&from_arrays) {
            return Err(err(
                &p,
                format!(
                    "'features' {:?} do not describe the arrays {:?}",
                    plain(&stored),
                    plain(&from_arrays)
                ),
            ));
        }
        Ok(stored)
    }

    /// The dataset's features (empty before the first episode).
    pub fn schema(&self) -> &Schema {
        &self.schema
    }

    /// Appends an episode recorded against a schema and commits it. The first episode sets
    /// the dataset's schema (kept in the attributes with its names); later ones must match it.
    pub fn append(&mut self, episode: &EpisodeBuffer) -> Result<(), DatasetError> {
        let new = episode.schema();
        if self.schema.is_empty() {
            let mut attrs = self.attrs()?;
            attrs["features"] = new.to_json();
            self.set_attrs(&attrs)?;
            self.schema = new.clone();
        } else if new != &self.schema {
            let names = |s: &Schema| s.features().map(|f| f.key.clone()).collect::<Vec<_>>();
            let differing: Vec<String> = new
                .features()
                .filter(|f| self.schema.get(&f.key) != Some(*f))
                .map(|f| f.key.clone())
                .collect();
            return Err(err(
                &self.root,
                format!(
                    "the episode's features {:?} differ from the dataset's {:?} (in {})",
                    names(new),
                    names(&self.schema),
                    if differing.is_empty() {
                        "the keys".to_string()
                    } else {
                        differing.join(", ")
                    }
                ),
            ));
        }
        self.append_episode(episode.columns())
    }

    fn read_meta(dir: &Path) -> Result<(Vec<usize>, Vec<usize>, String), DatasetError> {
        let p = dir.join(".zarray");
        let text = std::fs::read_to_string(&p).map_err(|e| err(&p, e))?;
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| err(&p, e))?;
        let list = |k: &str| -> Result<Vec<usize>, DatasetError> {
            v[k].as_array()
                .ok_or_else(|| err(&p, format!("no '{k}'")))?
                .iter()
                .map(|x| {
                    x.as_u64()
                        .map(|x| x as usize)
                        .ok_or_else(|| err(&p, format!("bad '{k}'")))
                })
                .collect()
        };
        Ok((
            list("shape")?,
            list("chunks")?,
            v["dtype"].as_str().unwrap_or("").to_string(),
        ))
    }

    /// Number of complete episodes.
    pub fn episodes(&self) -> usize {
        self.episode_ends.len()
    }

    /// Total steps of the complete episodes.
    pub fn len(&self) -> usize {
        self.episode_ends.last().copied().unwrap_or(0) as usize
    }

    /// True when the dataset holds no episode.
    pub fn is_empty(&self) -> bool {
        self.episode_ends.is_empty()
    }

    /// The cumulative episode ends.
    pub fn episode_ends(&self) -> &[i64] {
        &self.episode_ends
    }

    /// The store's root attributes (`.zattrs`; `dexforge record` keeps the task and fps there),
    /// an empty object when there are none.
    pub fn attrs(&self) -> Result<serde_json::Value, DatasetError> {
        let p = self.root.join(".zattrs");
        match std::fs::read_to_string(&p) {
            Ok(text) => serde_json::from_str(&text).map_err(|e| err(&p, e)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(serde_json::json!({})),
            Err(e) => Err(err(&p, e)),
        }
    }

    /// Replaces the store's root attributes.
    pub fn set_attrs(&self, attrs: &serde_json::Value) -> Result<(), DatasetError> {
        write_atomic(&self.root.join(".zattrs"), attrs.to_string().as_bytes())
    }

    /// Reads one array (every complete episode) back as a column.
    pub fn read(&self, name: &str) -> Result<Column, DatasetError> {
        let dir = self.root.join("data").join(name);
        let info = self
            .arrays
            .get(name)
            .ok_or_else(|| err(&dir, "no such array"))?;
        let step = info.tail.iter().product::<usize>().max(1) * info.item;
        let suffix: String = info.tail.iter().map(|_| ".0").collect();
        let mut bytes = Vec::with_capacity(self.len() * step);
        for c in 0..self.len().div_ceil(info.chunk) {
            let file = dir.join(format!("{c}{suffix}"));
            let chunk = std::fs::read(&file).map_err(|e| err(&file, e))?;
            if chunk.len() < info.chunk * step {
                return Err(err(
                    &file,
                    format!(
                        "chunk has {} bytes, expected {}",
                        chunk.len(),
                        info.chunk * step
                    ),
                ));
            }
            bytes.extend_from_slice(&chunk);
        }
        bytes.truncate(self.len() * step);
        let tail = info.tail.clone();
        Ok(if info.item == 1 {
            Column::U8 { tail, data: bytes }
        } else {
            let data = bytes
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                .collect();
            Column::F64 { tail, data }
        })
    }

    /// Array names with their per-step shapes and dtypes.
    pub fn arrays(&self) -> Vec<(String, Vec<usize>, String)> {
        self.arrays
            .iter()
            .map(|(k, a)| (k.clone(), a.tail.clone(), a.dtype.clone()))
            .collect()
    }

    /// Writes the chunks of an episode, without committing it (what a killed recording leaves).
    #[doc(hidden)]
    pub fn write_chunks(
        &mut self,
        columns: &BTreeMap<String, Column>,
    ) -> Result<usize, DatasetError> {
        // Before the first episode the columns declare the features.
        if self.arrays.is_empty() && self.schema.is_empty() {
            self.schema = Schema::new(
                columns
                    .iter()
                    .map(|(k, c)| Feature::new(k, c.dtype(), c.tail())),
            )
            .map_err(|e| err(&self.root, e.message))?;
        }
        let steps = self
            .schema
            .check_columns(columns)
            .map_err(|e| err(&self.root, e.message))?;
        let start = self.len();
        for (name, col) in columns {
            let chunk = if col.dtype() == Dtype::Uint8 {
                1
            } else {
                CHUNK
            };
            let info = self
                .arrays
                .entry(name.clone())
                .or_insert_with(|| ArrayInfo {
                    tail: col.tail().to_vec(),
                    dtype: col.dtype().zarr().into(),
                    chunk,
                    item: col.item(),
                })
                .clone();
            let dir = self.root.join("data").join(name);
            std::fs::create_dir_all(&dir).map_err(|e| err(&dir, e))?;
            let step_bytes = col.step_len() * info.item;
            let suffix: String = info.tail.iter().map(|_| ".0").collect();
            let (first, last) = (start / info.chunk, (start + steps - 1) / info.chunk);
            for c in first..=last {
                let file = dir.join(format!("{c}{suffix}"));
                let c0 = c * info.chunk;
                // Keep what earlier episodes put in this chunk.
                let mut bytes = if c0 < start {
                    std::fs::read(&file).unwrap_or_default()
                } else {
                    Vec::new()
                };
                bytes.resize((start.max(c0) - c0) * step_bytes, 0);
                let (a, b) = (
                    start.max(c0) - start,
                    ((c + 1) * info.chunk).min(start + steps) - start,
                );
                bytes.extend(col.bytes(a, b));
                bytes.resize(info.chunk * step_bytes, 0);
                write_atomic(&file, &bytes)?;
            }
        }
        Ok(steps)
    }

    fn write_episode_ends(&self) -> Result<(), DatasetError> {
        let dir = self.root.join("meta").join("episode_ends");
        std::fs::create_dir_all(&dir).map_err(|e| err(&dir, e))?;
        let n = self.episode_ends.len();
        let cap = n.max(1).next_power_of_two().max(1024);
        let mut bytes: Vec<u8> = self
            .episode_ends
            .iter()
            .flat_map(|e| e.to_le_bytes())
            .collect();
        bytes.resize(cap * 8, 0);
        write_atomic(&dir.join("0"), &bytes)?;
        write_atomic(&dir.join(".zarray"), zarray(&[n], &[cap], "<i8").as_bytes())
    }

    /// Appends one episode (every column with the same number of steps) and commits it.
    pub fn append_episode(
        &mut self,
        columns: &BTreeMap<String, Column>,
    ) -> Result<(), DatasetError> {
        let steps = self.write_chunks(columns)?;
        let total = self.len() + steps;
        for (name, info) in &self.arrays {
            let mut shape = vec![total];
            shape.extend(&info.tail);
            let mut chunks = vec![info.chunk];
            chunks.extend(&info.tail);
            let dir = self.root.join("data").join(name);
            write_atomic(
                &dir.join(".zarray"),
                zarray(&shape, &chunks, &info.dtype).as_bytes(),
            )?;
        }
        self.episode_ends.push(total as i64);
        self.write_episode_ends()
    }
}
