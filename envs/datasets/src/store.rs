//! Demonstration datasets in Diffusion Policy's replay-buffer layout, as a zarr v2 or v3
//! store read and written through the `zarrs` crate: `data/<key>` holds all episodes
//! concatenated on axis 0, `meta/episode_ends` the cumulative episode ends (int64). Stores
//! written by zarr-python 2 (Diffusion Policy's `ReplayBuffer`) or zarr-python 3 (whose default
//! is zarr v3) open with any numeric dtype, any chunking and the Blosc, zstd and gzip codecs.
//! A new store is zarr v2 unless asked for v3 ([`ZarrFormat`]; Diffusion Policy pins zarr 2);
//! an existing store keeps its format. Arrays created here are Blosc-lz4 compressed in v2
//! (the `ReplayBuffer` default) and zstd compressed in v3 (zarr-python 3's default), images
//! one step per chunk.
//!
//! A store with consolidated metadata (zarr's `consolidate_metadata`: `.zmetadata` in v2,
//! `consolidated_metadata` in a v3 root `zarr.json`) is read, but never written: an append
//! would leave the consolidated copy describing the old shapes, which zarr readers trust.
//!
//! Opening checks the whole store (groups, every array's metadata and codecs, the episode
//! ends against the arrays' lengths) and refuses, with the reason, a store it cannot interpret,
//! before anything is written. Appending writes the new episode's chunks, then each array's
//! metadata (`.zarray` or `zarr.json`: the new shape), then `meta/episode_ends`, every file
//! through a temporary file and a rename. A recording killed before the last step leaves the store describing the episodes
//! completed before it: the next open ignores data past the last episode end, and the next
//! append overwrites it. The one chunk an episode shares with its predecessor is rewritten
//! whole (decoded, extended, re-encoded) and replaced in one rename, so the earlier episode's
//! values in it are never at risk.
//!
//! Stores created here write every chunk, fill values included (zarr omits chunks of fill
//! values by default), and say so in their root attributes ([`EVERY_CHUNK_STORED`]): in such a
//! store a committed chunk that is missing is a lost file, refused on opening with the array
//! and chunk named. In other stores (Diffusion Policy's `ReplayBuffer`) a missing data chunk
//! reads as the fill value, as zarr defines it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use zarrs::array::{Array, ArrayMetadata, DataType};
use zarrs::array_subset::ArraySubset;
use zarrs::filesystem::FilesystemStore;
use zarrs::storage::byte_range::ByteRangeIterator;
use zarrs::storage::{
    Bytes, MaybeBytesIterator, OffsetBytesIterator, ReadableStorageTraits, StorageError, StoreKey,
    StorePrefix, WritableStorageTraits,
};

use crate::error::{DatasetError, UnknownChoice, err};
use crate::schema::Column;
use crate::schema::{Dtype, EpisodeBuffer, Feature, Schema};

/// Steps per chunk of the non-image arrays this store creates.
pub const CHUNK: usize = 256;

/// Episode ends per chunk of `meta/episode_ends` in stores created here.
const ENDS_CHUNK: usize = 1024;

/// The zarr format of a store: chosen when a store is created, kept by every append.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ZarrFormat {
    /// zarr v2 (`.zgroup`, `.zarray`, `.zattrs`): what Diffusion Policy's `ReplayBuffer` reads
    /// (it pins zarr-python 2); the default for new stores.
    #[default]
    V2,
    /// zarr v3 (`zarr.json`): zarr-python 3's default format.
    V3,
}

impl ZarrFormat {
    /// The format's number, as `zarr_format` gives it.
    pub fn number(self) -> u8 {
        match self {
            ZarrFormat::V2 => 2,
            ZarrFormat::V3 => 3,
        }
    }

    /// The file that marks a group of this format.
    fn group_file(self) -> &'static str {
        match self {
            ZarrFormat::V2 => ".zgroup",
            ZarrFormat::V3 => "zarr.json",
        }
    }

    /// The file that holds an array's metadata in this format.
    fn array_file(self) -> &'static str {
        match self {
            ZarrFormat::V2 => ".zarray",
            ZarrFormat::V3 => "zarr.json",
        }
    }

    /// The format of the store whose root group is at `path`, if it has one.
    fn of_store(path: &Path) -> Option<ZarrFormat> {
        [ZarrFormat::V2, ZarrFormat::V3]
            .into_iter()
            .find(|f| path.join(f.group_file()).is_file())
    }
}

impl std::str::FromStr for ZarrFormat {
    type Err = UnknownChoice;
    fn from_str(s: &str) -> Result<Self, UnknownChoice> {
        match s {
            "2" => Ok(ZarrFormat::V2),
            "3" => Ok(ZarrFormat::V3),
            _ => Err(UnknownChoice {
                what: "zarr format",
                got: s.to_string(),
                choices: "2 or 3",
            }),
        }
    }
}

impl std::fmt::Display for ZarrFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.number())
    }
}

/// The root attribute that says the store holds every chunk of its committed steps.
pub const EVERY_CHUNK_STORED: &str = "dexforge_every_chunk_stored";

/// Codec options that write every chunk, fill values included.
fn every_chunk() -> zarrs::array::codec::CodecOptions {
    zarrs::array::codec::CodecOptionsBuilder::new()
        .store_empty_chunks(true)
        .build()
}

/// The lock file inside a store.
const LOCK: &str = ".dexforge-lock";

/// The most values one step of an array may hold (a 4K RGB image holds 25 million).
const MAX_STEP_VALUES: u64 = 1 << 26;

/// How long a writer waits for another one's append before giving up (by default; see
/// [`Dataset::set_lock_wait`]).
pub const LOCK_WAIT: std::time::Duration = std::time::Duration::from_secs(60);

/// Takes the store's exclusive lock (released when the file is dropped), writing who holds it
/// into the lock file (see [`crate::lockfile`]): appends from several processes follow one
/// another instead of both writing "episode N", and a writer that waits too long is told who
/// holds the store.
fn lock(store: &Path, wait: std::time::Duration) -> Result<std::fs::File, DatasetError> {
    let p = store.join(LOCK);
    crate::lockfile::take(&p, wait).map_err(|e| match e {
        crate::lockfile::LockError::Busy(holder) => DatasetError::Busy {
            path: store.to_path_buf(),
            holder,
            waited_s: wait.as_secs_f64(),
        },
        crate::lockfile::LockError::Io(e) => err(&p, e),
    })
}

/// Writes `bytes` to `path` through a temporary file and a rename.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), std::io::Error> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".dexforge-tmp");
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}

/// Removes the temporary files an interrupted write left anywhere under `dir`.
fn remove_tmp(dir: &Path) {
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let path = e.path();
        if path.is_dir() {
            remove_tmp(&path);
        } else if e.file_name().to_string_lossy().ends_with(".dexforge-tmp") {
            let _ = std::fs::remove_file(path);
        }
    }
}

/// The filesystem store with every write replacing its file in one rename, so that a killed
/// process leaves each chunk and metadata file either as it was or as it was to become.
pub(crate) struct AtomicStore {
    fs: FilesystemStore,
}

impl ReadableStorageTraits for AtomicStore {
    fn get_partial_many<'a>(
        &'a self,
        key: &StoreKey,
        byte_ranges: ByteRangeIterator<'a>,
    ) -> Result<MaybeBytesIterator<'a>, StorageError> {
        // A chunk file that is a device (a link to /dev/zero) or past the limit on chunks is
        // refused before zarrs reads it.
        let path = self.fs.key_to_fspath(key);
        match dexforge_io::open(&path, dexforge_io::CHUNK) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(StorageError::Other(format!("{}: {e}", path.display())));
            }
            _ => {}
        }
        self.fs.get_partial_many(key, byte_ranges)
    }
    fn size_key(&self, key: &StoreKey) -> Result<Option<u64>, StorageError> {
        self.fs.size_key(key)
    }
    fn supports_get_partial(&self) -> bool {
        self.fs.supports_get_partial()
    }
}

impl WritableStorageTraits for AtomicStore {
    fn set(&self, key: &StoreKey, value: Bytes) -> Result<(), StorageError> {
        Ok(write_atomic(&self.fs.key_to_fspath(key), &value)?)
    }
    fn set_partial_many(
        &self,
        key: &StoreKey,
        _offset_values: OffsetBytesIterator,
    ) -> Result<(), StorageError> {
        Err(StorageError::Other(format!(
            "{key}: partial writes would not be atomic"
        )))
    }
    fn erase(&self, key: &StoreKey) -> Result<(), StorageError> {
        self.fs.erase(key)
    }
    fn erase_prefix(&self, prefix: &StorePrefix) -> Result<(), StorageError> {
        self.fs.erase_prefix(prefix)
    }
    fn supports_set_partial(&self) -> bool {
        false
    }
}

/// An open dataset.
pub struct Dataset {
    pub(crate) root: PathBuf,
    pub(crate) store: Arc<AtomicStore>,
    arrays: BTreeMap<String, (Array<AtomicStore>, Dtype)>,
    ends: Array<AtomicStore>,
    schema: Schema,
    episode_ends: Vec<i64>,
    /// The store says it holds every committed chunk ([`EVERY_CHUNK_STORED`]).
    every_chunk: bool,
    lock_wait: std::time::Duration,
    /// The store's zarr format (its root group's).
    format: ZarrFormat,
    /// The store has consolidated metadata, which writes would leave stale.
    consolidated: bool,
}

fn dtype_of(dt: &DataType) -> Option<Dtype> {
    Some(match dt {
        DataType::Bool => Dtype::Bool,
        DataType::Int8 => Dtype::Int8,
        DataType::Int16 => Dtype::Int16,
        DataType::Int32 => Dtype::Int32,
        DataType::Int64 => Dtype::Int64,
        DataType::UInt8 => Dtype::Uint8,
        DataType::UInt16 => Dtype::Uint16,
        DataType::UInt32 => Dtype::Uint32,
        DataType::UInt64 => Dtype::Uint64,
        DataType::Float32 => Dtype::Float32,
        DataType::Float64 => Dtype::Float64,
        _ => return None,
    })
}

/// Zarr v2 metadata of a new array (Blosc lz4, level 5, no shuffle: `ReplayBuffer`'s default
/// compressor), or of an uncompressed one.
pub(crate) fn new_metadata(
    shape: &[usize],
    chunks: &[usize],
    dtype: Dtype,
    compress: bool,
) -> serde_json::Value {
    let fill = match dtype {
        Dtype::Bool => serde_json::json!(0),
        Dtype::Float32 | Dtype::Float64 => serde_json::json!(0.0),
        _ => serde_json::json!(0),
    };
    let compressor = compress.then(|| {
        serde_json::json!({"id": "blosc", "cname": "lz4", "clevel": 5, "shuffle": 0, "blocksize": 0})
    });
    serde_json::json!({
        "zarr_format": 2,
        "shape": shape,
        "chunks": chunks,
        "dtype": dtype.zarr(),
        "compressor": compressor,
        "fill_value": fill,
        "order": "C",
        "filters": null,
        "dimension_separator": ".",
    })
}

/// Metadata of a new array in `format`: [`new_metadata`] in v2; in v3 the codecs zarr-python 3
/// gives a new array (little-endian bytes, then zstd level 0 when compressed).
pub(crate) fn new_metadata_in(
    format: ZarrFormat,
    shape: &[usize],
    chunks: &[usize],
    dtype: Dtype,
    compress: bool,
) -> serde_json::Value {
    if format == ZarrFormat::V2 {
        return new_metadata(shape, chunks, dtype, compress);
    }
    let fill = match dtype {
        Dtype::Bool => serde_json::json!(false),
        Dtype::Float32 | Dtype::Float64 => serde_json::json!(0.0),
        _ => serde_json::json!(0),
    };
    let mut codecs =
        vec![serde_json::json!({"name": "bytes", "configuration": {"endian": "little"}})];
    if compress {
        codecs.push(
            serde_json::json!({"name": "zstd", "configuration": {"level": 0, "checksum": false}}),
        );
    }
    serde_json::json!({
        "zarr_format": 3,
        "node_type": "array",
        "shape": shape,
        "data_type": dtype.name(),
        "chunk_grid": {"name": "regular", "configuration": {"chunk_shape": chunks}},
        "chunk_key_encoding": {"name": "default", "configuration": {"separator": "/"}},
        "fill_value": fill,
        "codecs": codecs,
        "attributes": {},
    })
}

pub(crate) fn subset(start: usize, end: usize, tail: &[usize]) -> ArraySubset {
    // The steps on axis 0, every value of the other axes.
    let ranges: Vec<std::ops::Range<u64>> = std::iter::once(start as u64..end as u64)
        .chain(tail.iter().map(|&n| 0..n as u64))
        .collect();
    ArraySubset::new_with_ranges(&ranges)
}

impl Dataset {
    /// Opens the dataset at `path`; an error if there is none (nothing is created).
    pub fn open_existing(path: &Path) -> Result<Dataset, DatasetError> {
        if ZarrFormat::of_store(path).is_none() {
            return Err(err(path, "not a dataset (no .zgroup or zarr.json)"));
        }
        Self::open(path)
    }

    /// Opens the dataset at `path`, creating an empty zarr v2 one if there is none (a missing
    /// or empty folder). Anything else that is not a readable replay buffer is refused
    /// untouched.
    pub fn open(path: &Path) -> Result<Dataset, DatasetError> {
        Self::open_or_create(path, ZarrFormat::V2)
    }

    /// [`Dataset::open`], creating a store of `format` if there is none; an existing store is
    /// opened in its own format whatever `format` says.
    pub fn open_or_create(path: &Path, format: ZarrFormat) -> Result<Dataset, DatasetError> {
        let empty = || match std::fs::read_dir(path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(true),
            Err(e) => Err(err(path, e)),
            Ok(entries) => Ok(entries
                .flatten()
                .all(|e| e.file_name() == std::ffi::OsStr::new(LOCK))),
        };
        let not_a_store = || err(path, "not a dataset (no .zgroup or zarr.json)");
        // A folder holding a lock file but no root group is a store another process is
        // creating (the root group is written last).
        if !empty()? && ZarrFormat::of_store(path).is_none() && !path.join(LOCK).is_file() {
            return Err(not_a_store());
        }
        // Two processes creating one store make it once (an existing store is read as it is,
        // without a lock file added).
        let mut fresh = false;
        let _lock = match ZarrFormat::of_store(path) {
            Some(_) => None,
            None => {
                std::fs::create_dir_all(path).map_err(|e| err(path, e))?;
                let held = lock(path, LOCK_WAIT)?;
                // The other process may have made it while this one waited.
                if ZarrFormat::of_store(path).is_none() {
                    if !empty()? {
                        return Err(not_a_store());
                    }
                    fresh = true;
                }
                Some(held)
            }
        };
        let format = match ZarrFormat::of_store(path) {
            Some(found) => found,
            None => format,
        };
        let fs = FilesystemStore::new(path).map_err(|e| err(path, e))?;
        let store = Arc::new(AtomicStore { fs });
        let ends_path = path.join("meta").join("episode_ends");
        let group = |g: &str, attrs: serde_json::Value| {
            let f = path.join(g).join(format.group_file());
            let text = match format {
                ZarrFormat::V2 => serde_json::json!({ "zarr_format": 2 }),
                ZarrFormat::V3 => serde_json::json!({
                    "zarr_format": 3, "node_type": "group", "attributes": attrs
                }),
            };
            write_atomic(&f, text.to_string().as_bytes()).map_err(|e| err(&f, e))
        };
        let ends = if fresh {
            for g in ["data", "meta"] {
                group(g, serde_json::json!({}))?;
            }
            let attrs = serde_json::json!({ EVERY_CHUNK_STORED: true });
            if format == ZarrFormat::V2 {
                let f = path.join(".zattrs");
                write_atomic(&f, attrs.to_string().as_bytes()).map_err(|e| err(&f, e))?;
            }
            let meta = new_metadata_in(format, &[0], &[ENDS_CHUNK], Dtype::Int64, false);
            let ends = Self::create_array(&store, &ends_path, "/meta/episode_ends", meta)?;
            // Last: a root group says the store is whole (in v3 it holds the attributes).
            group("", attrs)?;
            ends
        } else {
            for g in ["", "data", "meta"] {
                Self::check_group(&path.join(g), format)?;
            }
            if Self::format_of_array(&ends_path) != Some(format) {
                return Err(err(
                    &ends_path,
                    format!(
                        "no zarr v{format} array ({}), as the store's root group is v{format}",
                        format.array_file()
                    ),
                ));
            }
            Self::open_array(&store, &ends_path, "/meta/episode_ends")?
        };
        if ends.data_type() != &DataType::Int64 || ends.shape().len() != 1 {
            return Err(err(
                &ends_path,
                format!(
                    "episode_ends must be 1-D int64, it is {:?} of shape {:?}",
                    ends.data_type(),
                    ends.shape()
                ),
            ));
        }
        Self::check_chunks(&store, &ends, &ends_path, ends.shape()[0] as usize)?;
        let episode_ends: Vec<i64> = ends
            .retrieve_array_subset_elements(&ArraySubset::new_with_shape(ends.shape().to_vec()))
            .map_err(|e| err(&ends_path, e))?;
        if let Some(i) = (0..episode_ends.len())
            .find(|&i| episode_ends[i] < if i == 0 { 0 } else { episode_ends[i - 1] })
        {
            return Err(err(
                &ends_path,
                format!(
                    "episode end {i} ({}) is before the one it follows",
                    episode_ends[i]
                ),
            ));
        }
        let mut d = Dataset {
            root: path.to_path_buf(),
            store,
            arrays: BTreeMap::new(),
            ends,
            schema: Schema::default(),
            episode_ends,
            every_chunk: false,
            lock_wait: LOCK_WAIT,
            format,
            consolidated: false,
        };
        d.consolidated = match format {
            ZarrFormat::V2 => path.join(".zmetadata").exists(),
            ZarrFormat::V3 => !d.root_group()?["consolidated_metadata"].is_null(),
        };
        d.every_chunk = d.attrs()?[EVERY_CHUNK_STORED] == true;
        d.open_arrays()?;
        d.schema = d.stored_schema()?;
        Ok(d)
    }

    fn check_group(dir: &Path, format: ZarrFormat) -> Result<(), DatasetError> {
        let f = dir.join(format.group_file());
        let text =
            dexforge_io::read_to_string(&f, dexforge_io::METADATA).map_err(|e| err(&f, e))?;
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| err(&f, e))?;
        if v["zarr_format"] != format.number() {
            return Err(err(
                &f,
                format!("zarr_format {} (expected {format})", v["zarr_format"]),
            ));
        }
        if format == ZarrFormat::V3 && v["node_type"] != "group" {
            return Err(err(
                &f,
                format!("node_type {} (expected \"group\")", v["node_type"]),
            ));
        }
        Ok(())
    }

    /// The format of the array whose metadata is in `dir`, if it has any.
    fn format_of_array(dir: &Path) -> Option<ZarrFormat> {
        if dir.join(".zarray").is_file() {
            return Some(ZarrFormat::V2);
        }
        let text = dexforge_io::read_to_string(&dir.join("zarr.json"), dexforge_io::METADATA);
        let v: serde_json::Value = serde_json::from_str(&text.ok()?).ok()?;
        (v["node_type"] == "array").then_some(ZarrFormat::V3)
    }

    /// Creates the array `key` in `dir` from metadata of either format ([`new_metadata_in`])
    /// and stores its metadata.
    pub(crate) fn create_array(
        store: &Arc<AtomicStore>,
        dir: &Path,
        key: &str,
        meta: serde_json::Value,
    ) -> Result<Array<AtomicStore>, DatasetError> {
        let meta = if meta["zarr_format"] == 3 {
            ArrayMetadata::V3(serde_json::from_value(meta).map_err(|e| err(dir, e))?)
        } else {
            ArrayMetadata::V2(serde_json::from_value(meta).map_err(|e| err(dir, e))?)
        };
        let a = Array::new_with_metadata(store.clone(), key, meta).map_err(|e| err(dir, e))?;
        a.store_metadata().map_err(|e| err(dir, e))?;
        Ok(a)
    }

    /// Opens the zarr v2 or v3 array in `dir` (store key `key`). zarr-python 2 writes a
    /// boolean array's fill value as `false`, which the zarr library reads in v2 only as the
    /// number 0; the value is the same, and the file is not rewritten unless an episode is
    /// appended.
    pub(crate) fn open_array(
        store: &Arc<AtomicStore>,
        dir: &Path,
        key: &str,
    ) -> Result<Array<AtomicStore>, DatasetError> {
        let format = Self::format_of_array(dir).unwrap_or(ZarrFormat::V2);
        let f = dir.join(format.array_file());
        let text =
            dexforge_io::read_to_string(&f, dexforge_io::METADATA).map_err(|e| err(&f, e))?;
        let mut v: serde_json::Value = serde_json::from_str(&text).map_err(|e| err(&f, e))?;
        let meta = match format {
            ZarrFormat::V2 => {
                if let Some(b) = v["fill_value"].as_bool() {
                    v["fill_value"] = serde_json::json!(b as u8);
                }
                ArrayMetadata::V2(serde_json::from_value(v).map_err(|e| err(&f, e))?)
            }
            ZarrFormat::V3 => ArrayMetadata::V3(serde_json::from_value(v).map_err(|e| err(&f, e))?),
        };
        Array::new_with_metadata(store.clone(), key, meta).map_err(|e| err(dir, e))
    }

    /// Opens every array under `data/`, checking that each can be decoded and covers the
    /// committed steps.
    fn open_arrays(&mut self) -> Result<(), DatasetError> {
        let data = self.root.join("data");
        let mut names = Vec::new();
        for entry in std::fs::read_dir(&data).map_err(|e| err(&data, e))? {
            let entry = entry.map_err(|e| err(&data, e))?;
            let name = entry.file_name().to_string_lossy().to_string();
            let found = Self::format_of_array(&entry.path());
            if found == Some(self.format) {
                names.push(name);
            } else if entry.path().is_dir() {
                let what = match found {
                    Some(other) => format!("a zarr v{other} array"),
                    None => format!("no {}", self.format.array_file()),
                };
                return Err(err(
                    &entry.path(),
                    format!("not a zarr v{} array ({what})", self.format),
                ));
            }
        }
        for name in names {
            let dir = data.join(&name);
            let a = Self::open_array(&self.store, &dir, &format!("/data/{name}"))?;
            let dtype = dtype_of(a.data_type()).ok_or_else(|| {
                err(
                    &dir,
                    format!("dtype {:?} is not a numeric dtype", a.data_type()),
                )
            })?;
            let shape = a.shape();
            if shape.is_empty() || (shape[0] as usize) < self.len() {
                return Err(err(
                    &dir,
                    format!(
                        "shape {shape:?} holds fewer steps than meta/episode_ends says ({})",
                        self.len()
                    ),
                ));
            }
            let per_step = shape[1..].iter().try_fold(1u64, |n, &d| n.checked_mul(d));
            if per_step.is_none_or(|n| n > MAX_STEP_VALUES) {
                return Err(err(
                    &dir,
                    format!("shape {shape:?}: more than {MAX_STEP_VALUES} values per step"),
                ));
            }
            if self.every_chunk {
                Self::check_chunks(&self.store, &a, &dir, self.len())?;
            }
            self.arrays.insert(name, (a, dtype));
        }
        Ok(())
    }

    /// Refuses an array whose chunks for its first `steps` entries are not all stored: a
    /// missing chunk would read as the fill value (episode ends of zero), and a shape far past
    /// the stored chunks would be allocated before anything is read. (Used for the episode
    /// ends, which are never all zero, and for every array of a store that holds every chunk;
    /// elsewhere a data chunk of fill values is legitimately absent.)
    fn check_chunks(
        store: &AtomicStore,
        a: &Array<AtomicStore>,
        dir: &Path,
        steps: usize,
    ) -> Result<(), DatasetError> {
        let dims = a.dimensionality();
        let chunk = a
            .chunk_shape(&vec![0; dims])
            .map_err(|e| err(dir, e))?
            .first()
            .map_or(1, |n| n.get() as usize);
        let needed = steps.div_ceil(chunk);
        // v3 keeps chunks under `c/` (one entry per first index), v2 beside its metadata.
        let stored = std::fs::read_dir(dir).map_or(0, |d| d.count())
            + std::fs::read_dir(dir.join("c")).map_or(0, |d| d.count());
        if needed > stored {
            return Err(err(
                dir,
                format!("{steps} entries need {needed} chunks, the folder holds {stored} files"),
            ));
        }
        for i in 0..needed {
            let mut at = vec![0u64; dims];
            at[0] = i as u64;
            let key = a.chunk_key(&at);
            if !store.fs.key_to_fspath(&key).is_file() {
                return Err(err(
                    dir,
                    format!("chunk '{key}' of the committed entries is missing"),
                ));
            }
        }
        Ok(())
    }

    fn tail(a: &Array<AtomicStore>) -> Vec<usize> {
        a.shape()[1..].iter().map(|&n| n as usize).collect()
    }

    /// The schema kept in the attributes when it describes the arrays (it adds the component
    /// names), else the one the arrays' metadata gives.
    fn stored_schema(&self) -> Result<Schema, DatasetError> {
        let from_arrays = Schema::new(
            self.arrays
                .iter()
                .map(|(k, (a, dtype))| Feature::new(k, *dtype, &Self::tail(a))),
        )
        .map_err(|e| e.at(&self.root))?;
        let attrs = self.attrs()?;
        if attrs["features"].is_null() {
            return Ok(from_arrays);
        }
        let p = self.attrs_file();
        let stored = Schema::from_json(&attrs["features"]).map_err(|e| e.at(&p))?;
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

    /// The store's zarr format.
    pub fn format(&self) -> ZarrFormat {
        self.format
    }

    /// The v3 root group's metadata (`zarr.json`).
    fn root_group(&self) -> Result<serde_json::Value, DatasetError> {
        let p = self.root.join("zarr.json");
        let text =
            dexforge_io::read_to_string(&p, dexforge_io::METADATA).map_err(|e| err(&p, e))?;
        serde_json::from_str(&text).map_err(|e| err(&p, e))
    }

    /// The file that holds the root attributes.
    fn attrs_file(&self) -> PathBuf {
        self.root.join(match self.format {
            ZarrFormat::V2 => ".zattrs",
            ZarrFormat::V3 => "zarr.json",
        })
    }

    /// The store's root attributes (`.zattrs` in v2, `attributes` of the root `zarr.json` in
    /// v3; `dexforge record` keeps the task and fps there), an empty object when there are
    /// none.
    pub fn attrs(&self) -> Result<serde_json::Value, DatasetError> {
        if self.format == ZarrFormat::V3 {
            let attrs = self.root_group()?["attributes"].clone();
            return Ok(if attrs.is_null() {
                serde_json::json!({})
            } else {
                attrs
            });
        }
        let p = self.root.join(".zattrs");
        match dexforge_io::read_to_string(&p, dexforge_io::METADATA) {
            Ok(text) => serde_json::from_str(&text).map_err(|e| err(&p, e)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(serde_json::json!({})),
            Err(e) => Err(err(&p, e)),
        }
    }

    /// Refuses to write a store with consolidated metadata (see the module documentation).
    fn check_writable(&self) -> Result<(), DatasetError> {
        if self.consolidated {
            let what = match self.format {
                ZarrFormat::V2 => ".zmetadata",
                ZarrFormat::V3 => "consolidated_metadata in zarr.json",
            };
            return Err(err(
                &self.root,
                format!(
                    "the store has consolidated metadata ({what}), which writing would leave \
                     stale; remove it to append here"
                ),
            ));
        }
        Ok(())
    }

    /// Replaces the store's root attributes (keeping [`EVERY_CHUNK_STORED`] where the store
    /// has it: it describes the chunks, not the caller's data).
    pub fn set_attrs(&self, attrs: &serde_json::Value) -> Result<(), DatasetError> {
        self.check_writable()?;
        let p = self.attrs_file();
        let mut attrs = attrs.clone();
        if self.every_chunk
            && let Some(map) = attrs.as_object_mut()
        {
            map.insert(EVERY_CHUNK_STORED.into(), true.into());
        }
        let text = match self.format {
            ZarrFormat::V2 => attrs.to_string(),
            ZarrFormat::V3 => {
                // The rest of the group's metadata is kept as it is.
                let mut group = self.root_group()?;
                group["attributes"] = attrs;
                group.to_string()
            }
        };
        write_atomic(&p, text.as_bytes()).map_err(|e| err(&p, e))
    }

    /// Reads one array (every complete episode) back as a column; reals of any dtype come
    /// back as float64 (int64 and uint64 beyond 2^53 round).
    pub fn read(&self, name: &str) -> Result<Column, DatasetError> {
        self.read_steps(name, 0, self.len())
    }

    /// Reads steps `a..b` of one array.
    pub fn read_steps(&self, name: &str, a: usize, b: usize) -> Result<Column, DatasetError> {
        let dir = self.root.join("data").join(name);
        let (arr, dtype) = self
            .arrays
            .get(name)
            .ok_or_else(|| err(&dir, "no such array"))?;
        if a > b || b > self.len() {
            return Err(err(
                &dir,
                format!("steps {a}..{b} are outside the {} committed", self.len()),
            ));
        }
        let tail = Self::tail(arr);
        let sub = subset(a, b, &tail);
        let e = |e: zarrs::array::ArrayError| err(&dir, e);
        fn real<T: zarrs::array::ElementOwned + Copy>(
            arr: &Array<AtomicStore>,
            sub: &ArraySubset,
            f: impl Fn(T) -> f64,
        ) -> Result<Vec<f64>, zarrs::array::ArrayError> {
            Ok(arr
                .retrieve_array_subset_elements::<T>(sub)?
                .into_iter()
                .map(f)
                .collect())
        }
        let data = match dtype {
            Dtype::Uint8 => {
                let data = arr.retrieve_array_subset_elements::<u8>(&sub).map_err(e)?;
                return Ok(Column::U8 { tail, data });
            }
            Dtype::Bool => real::<bool>(arr, &sub, |x| x as u8 as f64),
            Dtype::Int8 => real::<i8>(arr, &sub, f64::from),
            Dtype::Int16 => real::<i16>(arr, &sub, f64::from),
            Dtype::Int32 => real::<i32>(arr, &sub, f64::from),
            Dtype::Int64 => real::<i64>(arr, &sub, |x| x as f64),
            Dtype::Uint16 => real::<u16>(arr, &sub, f64::from),
            Dtype::Uint32 => real::<u32>(arr, &sub, f64::from),
            Dtype::Uint64 => real::<u64>(arr, &sub, |x| x as f64),
            Dtype::Float32 => real::<f32>(arr, &sub, f64::from),
            Dtype::Float64 => real::<f64>(arr, &sub, |x| x),
        }
        .map_err(e)?;
        Ok(Column::F64 { tail, data })
    }

    /// Array names with their per-step shapes and zarr dtypes.
    pub fn arrays(&self) -> Vec<(String, Vec<usize>, String)> {
        self.arrays
            .iter()
            .map(|(k, (a, dtype))| (k.clone(), Self::tail(a), dtype.zarr().to_string()))
            .collect()
    }

    /// Writes the chunks of an episode, without committing it (what a killed recording leaves).
    #[doc(hidden)]
    pub fn write_chunks(
        &mut self,
        columns: &BTreeMap<String, Column>,
    ) -> Result<usize, DatasetError> {
        self.check_writable()?;
        // Before the first episode the columns declare the features.
        if self.arrays.is_empty() && self.schema.is_empty() {
            self.schema = Schema::new(
                columns
                    .iter()
                    .map(|(k, c)| Feature::new(k, c.dtype(), c.tail())),
            )
            .map_err(|e| e.at(&self.root))?;
        }
        let steps = self
            .schema
            .check_columns(columns)
            .map_err(|e| e.at(&self.root))?;
        let start = self.len();
        // Every value is checked against its dtype before anything is written.
        for (name, col) in columns {
            if let Column::F64 { data, .. } = col {
                let dtype = self.schema.get(name).expect("checked").dtype;
                for (i, &x) in data.iter().enumerate() {
                    dtype.check(x).map_err(|source| DatasetError::BadValue {
                        path: self.root.join("data").join(name),
                        step: start + i / col.step_len(),
                        index: i % col.step_len(),
                        source,
                    })?;
                }
            }
        }
        for (name, col) in columns {
            let dir = self.root.join("data").join(name);
            if !self.arrays.contains_key(name) {
                let f = self.schema.get(name).expect("checked");
                let image = f.dtype == Dtype::Uint8 && f.shape.len() == 3;
                let mut shape = vec![0];
                shape.extend(&f.shape);
                let mut chunks = vec![if image { 1 } else { CHUNK }];
                chunks.extend(&f.shape);
                let meta = new_metadata_in(self.format, &shape, &chunks, f.dtype, true);
                let a = Self::create_array(&self.store, &dir, &format!("/data/{name}"), meta)?;
                self.arrays.insert(name.clone(), (a, f.dtype));
            }
            let (arr, dtype) = self.arrays.get_mut(name).expect("created above");
            let mut shape = vec![(start + steps) as u64];
            shape.extend(arr.shape()[1..].iter());
            arr.set_shape(shape).map_err(|e| err(&dir, e))?;
            let sub = subset(start, start + steps, col.tail());
            let e = |e: zarrs::array::ArrayError| err(&dir, e);
            let opt = every_chunk();
            match (col, *dtype) {
                (Column::U8 { data, .. }, _) => {
                    arr.store_array_subset_elements_opt(&sub, data, &opt)
                }
                (Column::F64 { data, .. }, d) => {
                    fn cast<T: zarrs::array::Element>(
                        arr: &Array<AtomicStore>,
                        sub: &ArraySubset,
                        data: &[f64],
                        f: impl Fn(f64) -> T,
                    ) -> Result<(), zarrs::array::ArrayError> {
                        let v: Vec<T> = data.iter().map(|&x| f(x)).collect();
                        arr.store_array_subset_elements_opt(sub, &v, &every_chunk())
                    }
                    match d {
                        Dtype::Bool => cast(arr, &sub, data, |x| x != 0.0),
                        Dtype::Int8 => cast(arr, &sub, data, |x| x as i8),
                        Dtype::Int16 => cast(arr, &sub, data, |x| x as i16),
                        Dtype::Int32 => cast(arr, &sub, data, |x| x as i32),
                        Dtype::Int64 => cast(arr, &sub, data, |x| x as i64),
                        Dtype::Uint8 => cast(arr, &sub, data, |x| x as u8),
                        Dtype::Uint16 => cast(arr, &sub, data, |x| x as u16),
                        Dtype::Uint32 => cast(arr, &sub, data, |x| x as u32),
                        Dtype::Uint64 => cast(arr, &sub, data, |x| x as u64),
                        Dtype::Float32 => cast(arr, &sub, data, |x| x as f32),
                        Dtype::Float64 => arr.store_array_subset_elements_opt(&sub, data, &opt),
                    }
                }
            }
            .map_err(e)?;
        }
        Ok(steps)
    }

    /// Appends one episode (every column with the same number of steps) and commits it.
    ///
    /// The append holds the store's lock, and first takes in what other processes committed
    /// since this one opened the store.
    pub fn append_episode(
        &mut self,
        columns: &BTreeMap<String, Column>,
    ) -> Result<(), DatasetError> {
        let _lock = lock(&self.root, self.lock_wait)?;
        self.catch_up()?;
        self.append_locked(columns)
    }

    /// How long an append waits for another writer's lock before it gives up, naming the
    /// holder ([`LOCK_WAIT`] unless set).
    pub fn set_lock_wait(&mut self, wait: std::time::Duration) {
        self.lock_wait = wait;
    }

    /// Re-reads the store when another process committed episodes since it was opened.
    fn catch_up(&mut self) -> Result<(), DatasetError> {
        let mut now = Self::open_existing(&self.root)?;
        if now.episode_ends != self.episode_ends {
            now.lock_wait = self.lock_wait;
            *self = now;
        }
        Ok(())
    }

    fn append_locked(&mut self, columns: &BTreeMap<String, Column>) -> Result<(), DatasetError> {
        let committed = self.len();
        let steps = match self.write_chunks(columns) {
            Ok(steps) => steps,
            Err(e) => {
                // What the failed episode wrote past the committed steps is removed, so that a
                // full disk does not stay full (the committed data is untouched).
                self.discard_after(committed);
                return Err(e);
            }
        };
        let total = self.len() + steps;
        for (name, (arr, _)) in &self.arrays {
            let dir = self.root.join("data").join(name);
            arr.store_metadata().map_err(|e| err(&dir, e))?;
        }
        let dir = self.root.join("meta").join("episode_ends");
        let n = self.episode_ends.len();
        self.ends
            .set_shape(vec![n as u64 + 1])
            .map_err(|e| err(&dir, e))?;
        self.ends
            .store_array_subset_elements_opt(
                &subset(n, n + 1, &[]),
                &[total as i64],
                &every_chunk(),
            )
            .map_err(|e| err(&dir, e))?;
        self.ends.store_metadata().map_err(|e| err(&dir, e))?;
        self.episode_ends.push(total as i64);
        Ok(())
    }

    /// Removes the chunk files (and interrupted temporary files) of every array that lie
    /// wholly past step `committed`, and gives the arrays back their committed length.
    fn discard_after(&mut self, committed: usize) {
        for (name, (arr, _)) in &mut self.arrays {
            let chunk = arr
                .chunk_shape(&vec![0; arr.dimensionality()])
                .ok()
                .and_then(|c| c.first().map(|n| n.get() as usize))
                .unwrap_or(1)
                .max(1);
            let keep = committed.div_ceil(chunk);
            let dir = self.root.join("data").join(name);
            // v2 names chunks `i.j` beside the metadata; v3 `c/i/j` (or `c.i.j`).
            let index = |file: &str| {
                let file = file.strip_prefix("c.").unwrap_or(file);
                file.split('.').next().and_then(|i| i.parse::<usize>().ok())
            };
            for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
                let file = e.file_name().to_string_lossy().to_string();
                if file == "c" && e.path().is_dir() {
                    remove_tmp(&e.path());
                    for c in std::fs::read_dir(e.path()).into_iter().flatten().flatten() {
                        let file = c.file_name().to_string_lossy().to_string();
                        if index(&file).is_some_and(|i| i >= keep) {
                            let _ = std::fs::remove_dir_all(c.path());
                            let _ = std::fs::remove_file(c.path());
                        }
                    }
                    continue;
                }
                let stale =
                    file.ends_with(".dexforge-tmp") || index(&file).is_some_and(|i| i >= keep);
                if stale {
                    let _ = std::fs::remove_file(e.path());
                }
            }
            let mut shape = arr.shape().to_vec();
            if let Some(s0) = shape.first_mut() {
                *s0 = committed as u64;
            }
            let _ = arr.set_shape(shape);
        }
    }

    /// Appends an episode recorded against a schema and commits it. The first episode sets
    /// the dataset's schema (kept in the attributes with its names); later ones must have the
    /// dataset's keys and shapes (their reals are stored in the dataset's dtypes) and, where
    /// both name their components, the same names.
    pub fn append(&mut self, episode: &EpisodeBuffer) -> Result<(), DatasetError> {
        self.append_updating(episode, |_, _| {})
    }

    /// Changes the store's root attributes under its lock: `update` gets them as they are
    /// on disk now, so that what other writers committed meanwhile is kept.
    pub fn update_attrs(
        &self,
        update: impl FnOnce(&mut serde_json::Value),
    ) -> Result<(), DatasetError> {
        let _lock = lock(&self.root, self.lock_wait)?;
        let mut attrs = self.object_attrs()?;
        update(&mut attrs);
        self.set_attrs(&attrs)
    }

    /// The root attributes, refused unless they are a JSON object (the only kind a caller
    /// can add keys to).
    fn object_attrs(&self) -> Result<serde_json::Value, DatasetError> {
        let attrs = self.attrs()?;
        if !attrs.is_object() {
            return Err(err(
                &self.attrs_file(),
                "the attributes are not a JSON object",
            ));
        }
        Ok(attrs)
    }

    /// [`Dataset::append`], with the root attributes changed by `update` in the same hold of
    /// the store's lock, before the episode is committed. `update` gets the attributes as
    /// they are on disk now and the number of episodes committed before this one (other
    /// processes' included): per-episode entries kept in the attributes stay with their
    /// episodes when several processes append to one store.
    pub fn append_updating(
        &mut self,
        episode: &EpisodeBuffer,
        update: impl FnOnce(&mut serde_json::Value, usize),
    ) -> Result<(), DatasetError> {
        let _lock = lock(&self.root, self.lock_wait)?;
        self.catch_up()?;
        let new = episode.schema();
        if self.schema.is_empty() {
            let mut attrs = self.attrs()?;
            attrs["features"] = new.to_json();
            self.set_attrs(&attrs)?;
            self.schema = new.clone();
        } else {
            let keys = |s: &Schema| s.features().map(|f| f.key.clone()).collect::<Vec<_>>();
            let differing: Vec<String> = new
                .features()
                .filter(|f| !self.schema.fits(f))
                .map(|f| f.key.clone())
                .collect();
            if !self.schema.accepts(new) {
                return Err(err(
                    &self.root,
                    format!(
                        "the episode's features {:?} differ from the dataset's {:?} (in {})",
                        keys(new),
                        keys(&self.schema),
                        if differing.is_empty() {
                            "the keys".to_string()
                        } else {
                            differing.join(", ")
                        }
                    ),
                ));
            }
        }
        let mut attrs = self.object_attrs()?;
        let before = attrs.clone();
        update(&mut attrs, self.episodes());
        if attrs != before {
            self.set_attrs(&attrs)?;
        }
        self.append_locked(episode.columns())
    }
}
