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
mod cpu;
pub mod embed;
pub mod preprocess;
pub mod resample;
pub mod resnet;
pub mod vit;

use std::path::{Path, PathBuf};

use candle_core::{Device, Tensor};

/// The candle version the encoders run on (for `Device` and `Tensor`).
pub use candle_core;
pub use checkpoint::Checkpoint;
pub use preprocess::Preprocess;
use resample::Filter;
use resnet::ResNet;
use vit::{Activation, PosResize, Vit, VitConfig, VitFeature, VitLayout};

/// `dst = lhs (m x k) x rhs (k x n)`, row-major, on the kernels the ViT's linear layers use on
/// the CPU: for the throughput benchmark's GEMM figure, not a supported interface.
#[doc(hidden)]
pub fn vit_linear_matmul(dst: &mut [f32], lhs: &[f32], rhs: &[f32], mkn: (usize, usize, usize)) {
    cpu::matmul_into(dst, lhs, rhs, mkn, false, cpu::Kernels::PreferBlas);
}

/// Everything that can go wrong loading or running an encoder.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file cannot be read as a checkpoint, or does not hold what the encoder needs.
    #[error("checkpoint {path}: {msg}")]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// A tensor the model needs is not in the file.
    #[error("checkpoint {path}: missing tensor `{key}`")]
    Missing {
        /// The file.
        path: PathBuf,
        /// Full key in the file.
        key: String,
    },
    /// Tensors under the model's prefix that the model does not use.
    #[error("checkpoint {path}: unexpected tensors (key shape): {}", keys.join(", "))]
    Extra {
        /// The file.
        path: PathBuf,
        /// `key [shape]` of each.
        keys: Vec<String>,
    },
    /// A tensor whose shape differs from the model's.
    #[error(
        "checkpoint {path}: tensor `{key}` has shape {found:?}, the model expects {expected:?}"
    )]
    Shape {
        /// The file.
        path: PathBuf,
        /// Full key in the file.
        key: String,
        /// Shape the model needs.
        expected: Vec<usize>,
        /// Shape in the file.
        found: Vec<usize>,
    },
    /// A tensor whose shape does not fit the architecture at all.
    #[error("checkpoint {path}: tensor `{key}` has shape {found:?}, the model expects {expected}")]
    Layout {
        /// The file.
        path: PathBuf,
        /// Full key in the file.
        key: String,
        /// Shape the model needs, in words.
        expected: String,
        /// Shape in the file.
        found: Vec<usize>,
    },
    /// Bad frames or options.
    #[error("{0}")]
    Input(String),
    /// An error inside candle.
    #[error("tensor backend: {0}")]
    Backend(String),
    /// A dataset could not be read, or its feature cache written.
    #[error(transparent)]
    Dataset(#[from] dexforge_datasets::DatasetError),
}

pub(crate) fn cerr(e: candle_core::Error) -> Error {
    Error::Backend(e.to_string())
}

/// A batch of RGB frames as dexforge renders and stores them: `n x height x width x 3` bytes,
/// row-major, top row first.
#[derive(Clone, Copy, Debug)]
pub struct Frames<'a> {
    data: &'a [u8],
    n: usize,
    height: usize,
    width: usize,
}

impl<'a> Frames<'a> {
    /// Wraps `data`, checking that it holds exactly `n x height x width x 3` bytes.
    pub fn new(data: &'a [u8], n: usize, height: usize, width: usize) -> Result<Self, Error> {
        if height == 0 || width == 0 {
            return Err(Error::Input(format!("frames of {height}x{width} pixels")));
        }
        let want = n
            .checked_mul(height * width * 3)
            .ok_or_else(|| Error::Input("frame batch too large".into()))?;
        if data.len() != want {
            return Err(Error::Input(format!(
                "{} bytes given for {n} frames of {height}x{width}x3 ({want} bytes)",
                data.len()
            )));
        }
        Ok(Self {
            data,
            n,
            height,
            width,
        })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the batch is empty.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Frame height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Frame width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Frame `i`'s bytes.
    pub fn frame(&self, i: usize) -> &'a [u8] {
        let s = self.height * self.width * 3;
        &self.data[i * s..(i + 1) * s]
    }
}

/// A frozen image encoder: RGB frames in, one feature row per frame out.
pub trait Encoder {
    /// Feature width D.
    fn dim(&self) -> usize;
    /// Stable description of encoder, weights (hash) and preprocessing, for keying caches: two
    /// encoders with the same id give the same features for the same frames.
    fn id(&self) -> &str;
    /// Features of `frames`, `n x dim` row-major.
    fn encode(&self, frames: Frames<'_>) -> Result<Vec<f32>, Error>;
}

/// The network behind a [`NativeEncoder`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Arch {
    /// A ViT with its configuration and the feature it returns.
    Vit(VitConfig, VitFeature),
    /// A torchvision-layout bottleneck ResNet (pooled output).
    ResNet,
}

/// How to build an encoder: architecture, preprocessing and where its tensors sit in a file.
#[derive(Clone, Debug)]
pub struct EncoderSpec {
    /// Name, first part of the id.
    pub name: String,
    /// Network and feature.
    pub arch: Arch,
    /// Preprocessing.
    pub preprocess: Preprocess,
    /// Key prefix of the model in the file; `None` searches the layout's usual prefixes.
    pub prefix: Option<String>,
    /// Frames per forward pass (bounds memory).
    pub batch: usize,
}

/// Names accepted by [`EncoderSpec::named`].
pub const ENCODER_NAMES: [&str; 7] = [
    "dino-vitb16",
    "dino-vitb16-mean",
    "maple-vitb16",
    "maple-vitb16-released",
    "dinov2-vitb14",
    "clip-vitb16",
    "r3m-resnet50",
];

fn imagenet(resize: usize, filter: Filter, crop: Option<usize>) -> Preprocess {
    Preprocess {
        vflip: false,
        square_pad: false,
        resize: Some((resize, filter)),
        center_crop: crop,
        r3m_roundtrip: false,
        mean: preprocess::IMAGENET_MEAN,
        std: preprocess::IMAGENET_STD,
    }
}

impl EncoderSpec {
    /// The published encoders, each with its reference preprocessing:
    /// * `dino-vitb16` (class token), `dino-vitb16-mean` (mean of patch tokens): DINO / VC-1 / HRP
    ///   ViT-B/16, fed as the R3M-style evaluation harness feeds every encoder: PIL bilinear resize
    ///   256, centre crop 224, ImageNet normalisation;
    /// * `maple-vitb16`: MAPLE's descriptor (class token's keys in block 11, 768-d) after MAPLE's
    ///   transform (square pad, PIL bilinear resize 224, ImageNet); `maple-vitb16-released` is what
    ///   the released `maple.py` returns (element 0 of every token's per-head key, 197 x 12);
    /// * `dinov2-vitb14`: class token at 224 (PIL bicubic resize 256, crop 224, ImageNet), the
    ///   position embedding resized as the DINOv2 hub model does;
    /// * `clip-vitb16`: projected class token (OpenAI weights: QuickGELU), PIL bicubic resize 224,
    ///   crop 224, CLIP's constants;
    /// * `r3m-resnet50`: R3M's harness (PIL bilinear resize 256, crop 224, `ToTensor`, x255) and
    ///   R3M's own `/255` and ImageNet normalisation, 2048-d.
    pub fn named(name: &str) -> Result<Self, Error> {
        let timm = |feature| {
            Arch::Vit(
                VitConfig {
                    layout: VitLayout::Timm,
                    heads: 12,
                    eps: 1e-6,
                    activation: Activation::Gelu,
                    pos_resize: PosResize::Dinov2,
                },
                feature,
            )
        };
        let (arch, preprocess) = match name {
            "dino-vitb16" => (
                timm(VitFeature::Cls),
                imagenet(256, Filter::Bilinear, Some(224)),
            ),
            "dino-vitb16-mean" => (
                timm(VitFeature::MeanPatch),
                imagenet(256, Filter::Bilinear, Some(224)),
            ),
            "maple-vitb16" | "maple-vitb16-released" => {
                let f = if name == "maple-vitb16" {
                    VitFeature::ClsKey(11)
                } else {
                    VitFeature::KeyFirstElems(11)
                };
                (
                    timm(f),
                    Preprocess {
                        square_pad: true,
                        ..imagenet(224, Filter::Bilinear, None)
                    },
                )
            }
            "dinov2-vitb14" => (
                timm(VitFeature::Cls),
                imagenet(256, Filter::Bicubic, Some(224)),
            ),
            "clip-vitb16" => (
                Arch::Vit(
                    VitConfig {
                        layout: VitLayout::Clip,
                        heads: 12,
                        eps: 1e-5,
                        activation: Activation::QuickGelu,
                        pos_resize: PosResize::None,
                    },
                    VitFeature::Cls,
                ),
                Preprocess {
                    mean: preprocess::CLIP_MEAN,
                    std: preprocess::CLIP_STD,
                    ..imagenet(224, Filter::Bicubic, Some(224))
                },
            ),
            "r3m-resnet50" => (
                Arch::ResNet,
                Preprocess {
                    r3m_roundtrip: true,
                    ..imagenet(256, Filter::Bilinear, Some(224))
                },
            ),
            _ => {
                return Err(Error::Input(format!(
                    "unknown encoder `{name}` (known: {})",
                    ENCODER_NAMES.join(", ")
                )));
            }
        };
        Ok(Self {
            name: name.to_string(),
            arch,
            preprocess,
            prefix: None,
            batch: 32,
        })
    }

    /// Overrides the attention head count (for a checkpoint of another width).
    pub fn with_heads(mut self, heads: usize) -> Self {
        if let Arch::Vit(cfg, _) = &mut self.arch {
            cfg.heads = heads;
        }
        self
    }

    /// Overrides how a ViT resizes its position embedding.
    pub fn with_pos_resize(mut self, pos_resize: PosResize) -> Self {
        if let Arch::Vit(cfg, _) = &mut self.arch {
            cfg.pos_resize = pos_resize;
        }
        self
    }

    /// Overrides the ViT feature.
    pub fn with_feature(mut self, feature: VitFeature) -> Self {
        if let Arch::Vit(_, f) = &mut self.arch {
            *f = feature;
        }
        self
    }

    /// Loads the weights from `path` (safetensors or a PyTorch state dict) onto `device`.
    pub fn load(&self, path: impl AsRef<Path>, device: &Device) -> Result<NativeEncoder, Error> {
        let ckpt = Checkpoint::load(path)?;
        self.load_checkpoint(&ckpt, device)
    }

    /// Builds the encoder from an already-read checkpoint.
    pub fn load_checkpoint(
        &self,
        ckpt: &Checkpoint,
        device: &Device,
    ) -> Result<NativeEncoder, Error> {
        if self.batch == 0 {
            return Err(Error::Input("batch size 0".into()));
        }
        let explicit = self.prefix.as_deref();
        let (net, feature_name) = match self.arch {
            Arch::Vit(cfg, feature) => {
                let (probe, cands): (&str, &[&str]) = match cfg.layout {
                    VitLayout::Timm => (
                        "patch_embed.proj.weight",
                        &[
                            "",
                            "module.",
                            "backbone.",
                            "teacher.backbone.",
                            "module.backbone.",
                            "encoder.extractor.",
                            "model.",
                        ],
                    ),
                    VitLayout::Clip => ("conv1.weight", &["visual.", "module.visual.", ""]),
                };
                let prefix = ckpt.resolve_prefix(probe, cands, explicit)?;
                let vit = Vit::load(ckpt.params(&prefix, device), cfg, device)?;
                vit.check_feature(feature)?;
                // Everything the checkpoint does not fix goes into the id.
                let pos = format!("{:?}", cfg.pos_resize).to_lowercase();
                (
                    Net::Vit(vit, feature),
                    format!("{feature}:h{}:{:?}:pos-{pos}", cfg.heads, cfg.activation)
                        .to_lowercase(),
                )
            }
            Arch::ResNet => {
                let prefix = ckpt.resolve_prefix(
                    "layer1.0.conv1.weight",
                    &["module.convnet.", "convnet.", "", "module."],
                    explicit,
                )?;
                (
                    Net::ResNet(ResNet::load(ckpt.params(&prefix, device), device)?),
                    "pool".to_string(),
                )
            }
        };
        let (oh, ow) = self.preprocess.output_size(224, 224)?;
        let dim = match &net {
            Net::Vit(v, f) => v.feature_dim(*f, oh, ow),
            Net::ResNet(r) => r.out_dim(),
        };
        let id = format!(
            "{}:{}|sha256:{}|{}",
            self.name,
            feature_name,
            ckpt.sha256(),
            self.preprocess.id()
        );
        Ok(NativeEncoder {
            net,
            preprocess: self.preprocess.clone(),
            device: device.clone(),
            batch: self.batch,
            dim,
            id,
        })
    }
}

enum Net {
    Vit(Vit, VitFeature),
    ResNet(ResNet),
}

/// An encoder running on candle.
pub struct NativeEncoder {
    net: Net,
    preprocess: Preprocess,
    device: Device,
    batch: usize,
    dim: usize,
    id: String,
}

impl NativeEncoder {
    /// Runs the network on images already preprocessed, `(n, 3, h, w)` float32 on any device.
    pub fn forward(&self, images: &Tensor) -> Result<Tensor, Error> {
        let images = images.to_device(&self.device).map_err(cerr)?;
        match &self.net {
            Net::Vit(v, f) => v.forward(&images, *f),
            Net::ResNet(r) => r.forward(&images),
        }
    }

    /// The preprocessing this encoder applies.
    pub fn preprocess(&self) -> &Preprocess {
        &self.preprocess
    }
}

impl Encoder for NativeEncoder {
    fn dim(&self) -> usize {
        self.dim
    }

    fn id(&self) -> &str {
        &self.id
    }

    fn encode(&self, frames: Frames<'_>) -> Result<Vec<f32>, Error> {
        let (oh, ow) = self
            .preprocess
            .output_size(frames.height(), frames.width())?;
        let mut out = Vec::with_capacity(frames.len() * self.dim);
        let mut start = 0;
        while start < frames.len() {
            let n = self.batch.min(frames.len() - start);
            let mut px = Vec::with_capacity(n * 3 * oh * ow);
            for i in start..start + n {
                self.preprocess
                    .apply(frames.frame(i), frames.height(), frames.width(), &mut px)?;
            }
            let images = Tensor::from_vec(px, (n, 3, oh, ow), &Device::Cpu).map_err(cerr)?;
            let f = self.forward(&images)?;
            let d = f.dims().get(1).copied().unwrap_or(0);
            if d != self.dim {
                return Err(Error::Input(format!(
                    "{oh}x{ow} preprocessed frames give {d} features, this encoder reports {}",
                    self.dim
                )));
            }
            let v: Vec<f32> = f
                .to_device(&Device::Cpu)
                .and_then(|t| t.flatten_all())
                .and_then(|t| t.to_vec1())
                .map_err(cerr)?;
            out.extend_from_slice(&v);
            start += n;
        }
        Ok(out)
    }
}
