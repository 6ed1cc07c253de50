//! Frozen visual encoders for dexforge: the backbones the visual-pretraining comparison uses
//! (DINO / MAPLE / VC-1 / HRP ViT-B/16 in the timm layout, DINOv2 ViT-B/14, CLIP ViT-B/16,
//! R3M's ResNet-50), on candle, each with its reference preprocessing reproduced exactly.
//!
//! ```no_run
//! use dexforge_encoders::{Encoder, EncoderSpec, Frames};
//! let enc = EncoderSpec::named("r3m-resnet50")?.load("r3m_50.pt", &candle_core::Device::Cpu)?;
//! let pixels = vec![0u8; 2 * 120 * 160 * 3]; // two 120x160 RGB frames, top row first
//! let feats = enc.encode(Frames::new(&pixels, 2, 120, 160)?)?; // 2 x 2048, row-major
//! assert_eq!(feats.len(), 2 * enc.dim());
//! # Ok::<(), dexforge_encoders::Error>(())
//! ```
//!
//! [`embed::embed_dataset`] caches any encoder's features of a dataset's camera frames in the
//! dataset, per camera and augmented copy ([`augment`]).
#![warn(missing_docs)]

pub mod augment;
pub mod checkpoint;
pub mod embed;
mod encoder;
mod error;
mod native;
pub mod preprocess;
pub mod resample;
pub mod resnet;
pub mod vit;

/// The candle version the encoders run on (for `Device` and `Tensor`).
pub use candle_core;
pub use checkpoint::Checkpoint;
pub use encoder::{Encoder, Frames};
pub use error::Error;
pub use native::{Arch, ENCODER_NAMES, EncoderSpec, NativeEncoder};
pub use preprocess::Preprocess;
#[doc(hidden)]
pub use vit::vit_linear_matmul;
