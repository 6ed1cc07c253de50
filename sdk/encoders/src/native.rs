//! The encoders dexforge knows by name ([`ENCODER_NAMES`]), each an [`EncoderSpec`]: its
//! architecture, its reference's preprocessing and checkpoint layout; and [`NativeEncoder`],
//! one loaded with its weights and run on candle.

use crate::checkpoint::Checkpoint;
use crate::error::cerr;
use crate::preprocess::{self, Preprocess};
use crate::resample::Filter;
use crate::resnet::ResNet;
use crate::vit::{Activation, PosResize, Vit, VitConfig, VitFeature, VitLayout};
use crate::{Encoder, Error, Frames};
use candle_core::{Device, Tensor};
use std::path::Path;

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
