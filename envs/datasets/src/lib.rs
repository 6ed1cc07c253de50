//! Demonstration datasets.
//!
//! - [`schema`]: the one declaration of a dataset's features (key, dtype, per-step shape,
//!   component names), shared by the writer, the store and the exporter; every frame appended
//!   is checked against it.
//! - [`store`]: datasets in Diffusion Policy's zarr replay-buffer layout (`data/<key>`,
//!   `meta/episode_ends`), zarr v2 or v3, append-only and safe against a recording killed
//!   mid-episode.
//! - [`embeddings`]: cached image features of the camera frames, per encoder, camera and
//!   augmented copy, kept in the dataset (`embeddings/`) and resumable.
//! - [`lerobot`]: export of a dataset to LeRobot's v3.0 layout (parquet, JSON, optional MP4
//!   video), with LeRobot's per-episode statistics ([`stats`]); [`video`] runs ffmpeg.
//! - [`pickle`]: a restricted reader of Python pickles (the DAPG demonstrations and expert
//!   policies) that never runs code.
//!
//! ```
//! use dexforge_datasets::{Dataset, Dtype, EpisodeBuffer, Feature, Schema, Value};
//! let dir = std::env::temp_dir().join(format!("dexforge-doc-{}.zarr", std::process::id()));
//! let schema = Schema::new([Feature::new("action", Dtype::Float64, &[2])]).unwrap();
//! let mut episode = EpisodeBuffer::new(&schema);
//! episode.add_frame(&[("action", Value::F64(&[0.1, -0.2]))]).unwrap();
//! let mut d = Dataset::open(&dir).unwrap();
//! d.append(&episode).unwrap();
//! assert_eq!((d.episodes(), d.len()), (1, 1));
//! # std::fs::remove_dir_all(&dir).unwrap();
//! ```

#![warn(missing_docs)]

pub mod embeddings;
mod error;
pub mod lerobot;
pub mod lockfile;
pub mod pickle;
pub mod schema;
pub mod stats;
pub mod store;
pub mod video;

pub use embeddings::{EmbeddingSpec, Embeddings};
pub use error::{
    DatasetError, DtypeError, ExportError, FrameError, NotStorable, SchemaError, UnknownChoice,
    VideoError,
};
pub use schema::{Column, Dtype, EpisodeBuffer, Feature, Reals, Schema, Value};
pub use store::{Dataset, ZarrFormat};
