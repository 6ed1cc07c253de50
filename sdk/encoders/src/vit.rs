//! Vision transformers in two public layouts:
//! * timm / DINO / DINOv2 (`cls_token`, `pos_embed`, `patch_embed.proj`, `blocks.N.{norm1, attn.qkv,
//!   attn.proj, ls1.gamma, norm2, mlp.fc1, mlp.fc2, ls2.gamma}`, `norm`), with optional layer scale;
//! * CLIP's image tower as OpenAI and open_clip save it (`class_embedding`, `positional_embedding`,
//!   `conv1`, `ln_pre`, `transformer.resblocks.N.{ln_1, attn.in_proj_*, attn.out_proj, ln_2,
//!   mlp.c_fc, mlp.c_proj}`, `ln_post`, `proj`).
//!
//! Both share one block implementation. Widths, depth, patch size and MLP width come from the
//! checkpoint's shapes; the head count and norm epsilon are the architecture's, given by the caller.
//! Written here rather than taken from candle-transformers because its `vit` and `clip` models use
//! the Hugging Face key layout and none exposes the per-block attention keys MAPLE's descriptor
//! needs.

use candle_core::{Device, Tensor};
use candle_nn::ops::{layer_norm, softmax_last_dim};

use crate::Error;
use crate::checkpoint::Params;
use crate::error::cerr;
use crate::resample::{Interp, interpolate_f32};
use dexforge_kernels::{
    Kernels, attention_into, bias_gelu_in_place, layer_norm_rows, matmul_into, with_f32,
};

/// Which checkpoint layout (and so which forward details) a [`Vit`] follows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VitLayout {
    /// timm / DINO / DINOv2 keys; final `norm` over all tokens.
    Timm,
    /// OpenAI / open_clip `visual.` keys; `ln_pre`, `ln_post` on the class token, `proj`.
    Clip,
}

/// MLP activation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Activation {
    /// `nn.GELU()` (erf form): timm, DINO, DINOv2, open_clip's own models.
    Gelu,
    /// `x * sigmoid(1.702 x)`: OpenAI's CLIP weights.
    QuickGelu,
}

/// How the position embedding is resized when the token grid differs from the checkpoint's.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PosResize {
    /// Refuse a grid other than the checkpoint's.
    None,
    /// timm `resample_abs_pos_embed`: bicubic, antialias, to the new grid size.
    Timm,
    /// The DINOv2 hub model: bicubic without antialias, scale factor `(grid + 0.1) / old_grid`.
    Dinov2,
}

/// The architecture facts a checkpoint's shapes do not carry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VitConfig {
    /// Key layout.
    pub layout: VitLayout,
    /// Attention heads.
    pub heads: usize,
    /// LayerNorm epsilon (1e-6 timm/DINO/DINOv2, 1e-5 CLIP).
    pub eps: f64,
    /// MLP activation.
    pub activation: Activation,
    /// Position-embedding resizing.
    pub pos_resize: PosResize,
}

/// What a [`Vit`] returns per image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VitFeature {
    /// Class token of the last layer after the final norm (CLIP: after `ln_post` and `proj`).
    Cls,
    /// Mean of the patch tokens of the last layer after the final norm.
    MeanPatch,
    /// The class token's attention key in block `b` (0-based), all heads, `dim` values in the
    /// order of the qkv projection's output (head-major): MAPLE's descriptor with `b = 11`.
    ClsKey(usize),
    /// What MAPLE's released `maple.py` computes from block `b`'s keys: element 0 of each head's
    /// key for every token, `tokens x heads` values (token-major).
    KeyFirstElems(usize),
}

impl std::str::FromStr for VitFeature {
    type Err = Error;

    /// `cls`, `mean`, `clskey:B`, `keyfirst:B` (B a 0-based block index).
    fn from_str(s: &str) -> Result<Self, Error> {
        let block = |b: &str| {
            b.parse::<usize>()
                .map_err(|_| Error::Input(format!("bad block index `{b}` in feature `{s}`")))
        };
        match s.split_once(':') {
            None if s == "cls" => Ok(Self::Cls),
            None if s == "mean" => Ok(Self::MeanPatch),
            Some(("clskey", b)) => Ok(Self::ClsKey(block(b)?)),
            Some(("keyfirst", b)) => Ok(Self::KeyFirstElems(block(b)?)),
            _ => Err(Error::Input(format!(
                "unknown ViT feature `{s}` (cls, mean, clskey:B, keyfirst:B)"
            ))),
        }
    }
}

impl std::fmt::Display for VitFeature {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Cls => write!(f, "cls"),
            Self::MeanPatch => write!(f, "mean"),
            Self::ClsKey(b) => write!(f, "clskey:{b}"),
            Self::KeyFirstElems(b) => write!(f, "keyfirst:{b}"),
        }
    }
}

impl std::str::FromStr for PosResize {
    type Err = Error;

    /// `none`, `timm`, `dinov2`.
    fn from_str(s: &str) -> Result<Self, Error> {
        match s {
            "none" => Ok(Self::None),
            "timm" => Ok(Self::Timm),
            "dinov2" => Ok(Self::Dinov2),
            _ => Err(Error::Input(format!(
                "unknown position-embedding resize `{s}` (none, timm, dinov2)"
            ))),
        }
    }
}

struct Linear {
    wt: Tensor,
    b: Option<Tensor>,
}

impl Linear {
    fn new(w: Tensor, b: Option<Tensor>) -> Result<Self, Error> {
        // Stored transposed and contiguous: one plain (M,K)x(K,N) GEMM per call.
        Ok(Self {
            wt: w.t().and_then(|t| t.contiguous()).map_err(cerr)?,
            b,
        })
    }

    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        self.forward_act(x, false)
    }

    /// The layer then, with `gelu`, torch's GELU. On the CPU one GEMM accumulates onto the bias
    /// (as torch's `addmm`) and the GELU is one parallel pass; elsewhere candle's ops.
    fn forward_act(&self, x: &Tensor, gelu: bool) -> candle_core::Result<Tensor> {
        let dims = x.dims().to_vec();
        let k = dims[dims.len() - 1];
        let m = x.elem_count() / k;
        let n = self.wt.dim(1)?;
        let mut out = dims;
        *out.last_mut().unwrap() = n;
        let x = x.contiguous()?;
        if let Some(y) = self.forward_cpu(&x, (m, k, n), gelu) {
            return Tensor::from_vec(y, out, x.device());
        }
        let y = x.reshape((m, k))?.matmul(&self.wt)?;
        let y = match &self.b {
            Some(b) => y.broadcast_add(b)?,
            None => y,
        };
        let y = if gelu { y.gelu_erf()? } else { y };
        y.reshape(out)
    }

    /// The bias's floats (`Some(None)` for a layer without one); `None` off the CPU.
    fn host_bias(&self) -> Option<Option<Vec<f32>>> {
        host(&self.b)
    }

    /// `forward_act` on the floats of a contiguous CPU `x`; `None` where `x` is not one.
    fn forward_cpu(&self, x: &Tensor, mkn: (usize, usize, usize), gelu: bool) -> Option<Vec<f32>> {
        let (m, _, n) = mkn;
        if !x.device().is_cpu() {
            return None;
        }
        let bias = self.host_bias()?;
        // Zeroed lazily by the allocator, so the first writes (in parallel) pay for the pages.
        let mut y = vec![0f32; m * n];
        // Without a GELU the product accumulates onto its bias (as torch's addmm); with one,
        // the GELU's pass adds it.
        let onto_bias = !gelu && bias.is_some();
        if onto_bias {
            fill_rows(&mut y, bias.as_deref(), n);
        }
        with_f32(x, |xs| {
            with_f32(&self.wt, |w| {
                matmul_into(&mut y, xs, w, mkn, onto_bias, Kernels::PreferBlas)
            })
        })
        .flatten()?;
        if gelu {
            bias_gelu_in_place(&mut y, bias.as_deref());
        }
        Some(y)
    }
}

struct Norm {
    w: Tensor,
    b: Tensor,
    eps: f32,
}

impl Norm {
    fn load(p: &mut Params, key: &str, dim: usize, eps: f64) -> Result<Self, Error> {
        Ok(Self {
            w: p.get(&format!("{key}.weight"), &[dim])?,
            b: p.get(&format!("{key}.bias"), &[dim])?,
            eps: eps as f32,
        })
    }

    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        layer_norm(&x.contiguous()?, &self.w, &self.b, self.eps)
    }

    /// The same on host rows: `out` (resized to `x`'s length) gets each row of `x` normalised.
    fn host_into(&self, x: &[f32], out: &mut Vec<f32>) -> Option<()> {
        let (w, b) = (
            with_f32(&self.w, <[f32]>::to_vec)?,
            with_f32(&self.b, <[f32]>::to_vec)?,
        );
        out.resize(x.len(), 0.0);
        layer_norm_rows(x, out, &w, &b, self.eps);
        Some(())
    }
}

struct Block {
    norm1: Norm,
    qkv: Linear,
    proj: Linear,
    ls1: Option<Tensor>,
    norm2: Norm,
    fc1: Linear,
    fc2: Linear,
    ls2: Option<Tensor>,
}

impl Block {
    /// `fc2(act(fc1(x)))` on candle tensors (on the CPU, `forward_host` runs the exact-GELU
    /// models' MLPs).
    fn mlp(&self, x: &Tensor, act: Activation) -> candle_core::Result<Tensor> {
        let hdn = match act {
            Activation::Gelu => self.fc1.forward_act(x, true)?,
            Activation::QuickGelu => {
                let hdn = self.fc1.forward(x)?;
                (&hdn * candle_nn::ops::sigmoid(&(&hdn * 1.702)?)?)?
            }
        };
        self.fc2.forward(&hdn)
    }

    /// The heads' attention outputs `(n, t, c)` (before `proj`) for a contiguous CPU `x`;
    /// `None` where `x` is not such a tensor.
    fn attention_cpu(&self, x: &Tensor, heads: usize) -> Option<Vec<f32>> {
        if !x.device().is_cpu() {
            return None;
        }
        let (n, t, c) = x.dims3().ok()?;
        let mut out = vec![0f32; n * t * c];
        with_f32(x, |xs| {
            self.heads_into(xs, (n, t, c), heads, &mut out, &mut Vec::new())
        })??;
        Some(out)
    }

    /// The heads' attention outputs of `xs` `(n, t, c)` into `out`, two images at a time: each
    /// pair's qkv projection goes to `buf`, still in cache when the attention reads it, so the
    /// whole projection (three times the width) is never allocated.
    fn heads_into(
        &self,
        xs: &[f32],
        (n, t, c): (usize, usize, usize),
        heads: usize,
        out: &mut [f32],
        buf: &mut Vec<f32>,
    ) -> Option<()> {
        const IMAGES: usize = 2;
        let w = self.qkv.wt.dim(1).ok()?;
        let bias = self.qkv.host_bias()?;
        buf.resize(IMAGES.min(n) * t * w, 0.0);
        with_f32(&self.qkv.wt, |wq| {
            for i0 in (0..n).step_by(IMAGES) {
                let rows = IMAGES.min(n - i0) * t;
                let buf = &mut buf[..rows * w];
                fill_rows(buf, bias.as_deref(), w);
                let x_rows = &xs[i0 * t * c..i0 * t * c + rows * c];
                matmul_into(
                    buf,
                    x_rows,
                    wq,
                    (rows, c, w),
                    bias.is_some(),
                    Kernels::PreferBlas,
                );
                let o = &mut out[i0 * t * c..i0 * t * c + rows * c];
                attention_into(buf, (rows / t, t, heads, c / heads), o);
            }
        })
    }

    /// The exact-GELU MLP of `xs` (rows `c` wide) into `out`, 256 rows at a time: the hidden
    /// layer (four times the width) lives in `h` one block at a time, still in cache for its
    /// GELU and the second product.
    fn mlp_into(&self, xs: &[f32], c: usize, out: &mut [f32], h: &mut Vec<f32>) -> Option<()> {
        const ROWS: usize = 256;
        let m = xs.len() / c;
        let hidden = self.fc1.wt.dim(1).ok()?;
        let (b1, b2) = (self.fc1.host_bias()?, self.fc2.host_bias()?);
        fill_rows(out, b2.as_deref(), c);
        h.resize(ROWS.min(m) * hidden, 0.0);
        with_f32(&self.fc1.wt, |w1| {
            with_f32(&self.fc2.wt, |w2| {
                for r0 in (0..m).step_by(ROWS) {
                    let rows = ROWS.min(m - r0);
                    let h = &mut h[..rows * hidden];
                    let x_rows = &xs[r0 * c..(r0 + rows) * c];
                    matmul_into(h, x_rows, w1, (rows, c, hidden), false, Kernels::PreferBlas);
                    bias_gelu_in_place(h, b1.as_deref());
                    let y = &mut out[r0 * c..(r0 + rows) * c];
                    matmul_into(
                        y,
                        h,
                        w2,
                        (rows, hidden, c),
                        b2.is_some(),
                        Kernels::PreferBlas,
                    );
                }
            })
        })
        .flatten()
    }

    /// The whole block on host buffers, `x` `(n, t, c)` updated in place:
    /// `x += ls1 * proj(attn(norm1 x))`, then `x += ls2 * mlp(norm2 x)`, with the exact GELU.
    fn forward_host(
        &self,
        x: &mut [f32],
        ntc: (usize, usize, usize),
        heads: usize,
        s: &mut Scratch,
    ) -> Option<()> {
        let c = ntc.2;
        self.norm1.host_into(x, &mut s.normed)?;
        self.heads_into(&s.normed, ntc, heads, &mut s.heads, &mut s.qkv)?;
        let bias = self.proj.host_bias()?;
        fill_rows(&mut s.y, bias.as_deref(), c);
        with_f32(&self.proj.wt, |w| {
            matmul_into(
                &mut s.y,
                &s.heads,
                w,
                (x.len() / c, c, c),
                bias.is_some(),
                Kernels::PreferBlas,
            )
        })?;
        add_scaled_rows(x, &s.y, host(&self.ls1)?.as_deref());
        self.norm2.host_into(x, &mut s.normed)?;
        self.mlp_into(&s.normed, c, &mut s.y, &mut s.hidden)?;
        add_scaled_rows(x, &s.y, host(&self.ls2)?.as_deref());
        Some(())
    }
}

/// The buffers a CPU forward reuses from block to block, so that no block allocates (the
/// allocator hands maps this size out as fresh pages, and faulting them in cost about a tenth
/// of a ViT-B/16 forward).
struct Scratch {
    normed: Vec<f32>,
    heads: Vec<f32>,
    y: Vec<f32>,
    qkv: Vec<f32>,
    hidden: Vec<f32>,
}

/// `dst`'s rows (`c` wide) set to `bias`, or zeros, in parallel.
fn fill_rows(dst: &mut [f32], bias: Option<&[f32]>, c: usize) {
    use rayon::prelude::*;
    match bias {
        Some(b) => dst.par_chunks_mut(c).for_each(|r| r.copy_from_slice(b)),
        None => dst.par_iter_mut().for_each(|v| *v = 0.0),
    }
}

/// `x += gamma * y` per row (`gamma` one value per channel; 1 without one), in parallel.
fn add_scaled_rows(x: &mut [f32], y: &[f32], gamma: Option<&[f32]>) {
    use rayon::prelude::*;
    match gamma {
        Some(g) => x
            .par_chunks_mut(g.len())
            .zip(y.par_chunks(g.len()))
            .for_each(|(xr, yr)| {
                for ((a, b), g) in xr.iter_mut().zip(yr).zip(g) {
                    *a += g * b;
                }
            }),
        None => x
            .par_iter_mut()
            .zip(y.par_iter())
            .for_each(|(a, b)| *a += b),
    }
}

/// An optional small CPU tensor's floats (`Some(None)` when absent); `None` off the CPU.
fn host(t: &Option<Tensor>) -> Option<Option<Vec<f32>>> {
    match t {
        Some(t) => with_f32(t, <[f32]>::to_vec).map(Some),
        None => Some(None),
    }
}

fn linear(p: &mut Params, key: &str, out: usize, inp: usize, bias: bool) -> Result<Linear, Error> {
    let w = p.get(&format!("{key}.weight"), &[out, inp])?;
    let b = if bias {
        Some(p.get(&format!("{key}.bias"), &[out])?)
    } else {
        None
    };
    Linear::new(w, b)
}

/// A vision transformer loaded from a checkpoint.
pub struct Vit {
    cfg: VitConfig,
    dim: usize,
    patch: usize,
    grid: usize,
    patch_w: Tensor,
    patch_b: Option<Tensor>,
    cls: Tensor,
    pos: Tensor,
    pre_norm: Option<Norm>,
    blocks: Vec<Block>,
    norm: Norm,
    proj: Option<Tensor>,
    device: Device,
}

impl Vit {
    /// Loads from the tensors under `p`'s prefix, refusing any missing, extra or misshapen one.
    pub fn load(mut p: Params, cfg: VitConfig, device: &Device) -> Result<Self, Error> {
        let clip = cfg.layout == VitLayout::Clip;
        let (k_patch, k_cls, k_pos) = if clip {
            ("conv1.weight", "class_embedding", "positional_embedding")
        } else {
            ("patch_embed.proj.weight", "cls_token", "pos_embed")
        };
        let patch_w = p.get_any(k_patch)?;
        let pd = patch_w.dims().to_vec();
        if pd.len() != 4 || pd[1] != 3 || pd[2] != pd[3] {
            return Err(p.shape_error(k_patch, "[dim, 3, patch, patch]", &pd));
        }
        let (dim, patch) = (pd[0], pd[2]);
        if dim % cfg.heads != 0 {
            return Err(p.shape_error(
                k_patch,
                &format!("a width divisible by {} heads", cfg.heads),
                &pd,
            ));
        }
        let patch_b = if clip {
            None
        } else {
            Some(p.get("patch_embed.proj.bias", &[dim])?)
        };
        let cls = if clip {
            p.get(k_cls, &[dim])?
        } else {
            p.get(k_cls, &[1, 1, dim])?
        };
        let pos = p.get_any(k_pos)?;
        let tokens = if clip {
            pos.dims().first().copied()
        } else {
            pos.dims().get(1).copied()
        }
        .unwrap_or(0);
        let grid = ((tokens.max(1) - 1) as f64).sqrt().round() as usize;
        let want_pos: Vec<usize> = if clip {
            vec![grid * grid + 1, dim]
        } else {
            vec![1, grid * grid + 1, dim]
        };
        if pos.dims() != want_pos.as_slice() || grid == 0 {
            return Err(p.shape_error(k_pos, &format!("{want_pos:?}"), pos.dims()));
        }
        let pos = pos.reshape((grid * grid + 1, dim)).map_err(cerr)?;
        let pre_norm = if clip {
            Some(Norm::load(&mut p, "ln_pre", dim, cfg.eps)?)
        } else {
            None
        };
        let bkey = |i: usize| {
            if clip {
                format!("transformer.resblocks.{i}")
            } else {
                format!("blocks.{i}")
            }
        };
        let mut blocks = Vec::new();
        while p.has(&format!(
            "{}.{}",
            bkey(blocks.len()),
            if clip { "ln_1.weight" } else { "norm1.weight" }
        )) {
            let b = bkey(blocks.len());
            let fc1k = if clip {
                format!("{b}.mlp.c_fc.weight")
            } else {
                format!("{b}.mlp.fc1.weight")
            };
            let hidden = p.get_any(&fc1k)?.dims().first().copied().unwrap_or(0);
            let block = if clip {
                let in_w = p.get(&format!("{b}.attn.in_proj_weight"), &[3 * dim, dim])?;
                let in_b = p.get(&format!("{b}.attn.in_proj_bias"), &[3 * dim])?;
                Block {
                    norm1: Norm::load(&mut p, &format!("{b}.ln_1"), dim, cfg.eps)?,
                    qkv: Linear::new(in_w, Some(in_b))?,
                    proj: linear(&mut p, &format!("{b}.attn.out_proj"), dim, dim, true)?,
                    ls1: None,
                    norm2: Norm::load(&mut p, &format!("{b}.ln_2"), dim, cfg.eps)?,
                    fc1: linear(&mut p, &format!("{b}.mlp.c_fc"), hidden, dim, true)?,
                    fc2: linear(&mut p, &format!("{b}.mlp.c_proj"), dim, hidden, true)?,
                    ls2: None,
                }
            } else {
                let ls = |p: &mut Params, k: &str| -> Result<Option<Tensor>, Error> {
                    let key = format!("{b}.{k}.gamma");
                    if p.has(&key) {
                        Ok(Some(p.get(&key, &[dim])?))
                    } else {
                        Ok(None)
                    }
                };
                Block {
                    norm1: Norm::load(&mut p, &format!("{b}.norm1"), dim, cfg.eps)?,
                    qkv: linear(&mut p, &format!("{b}.attn.qkv"), 3 * dim, dim, true)?,
                    proj: linear(&mut p, &format!("{b}.attn.proj"), dim, dim, true)?,
                    ls1: ls(&mut p, "ls1")?,
                    norm2: Norm::load(&mut p, &format!("{b}.norm2"), dim, cfg.eps)?,
                    fc1: linear(&mut p, &format!("{b}.mlp.fc1"), hidden, dim, true)?,
                    fc2: linear(&mut p, &format!("{b}.mlp.fc2"), dim, hidden, true)?,
                    ls2: ls(&mut p, "ls2")?,
                }
            };
            blocks.push(block);
        }
        if blocks.is_empty() {
            return Err(p.missing(&format!(
                "{}.{}",
                bkey(0),
                if clip { "ln_1.weight" } else { "norm1.weight" }
            )));
        }
        let norm = Norm::load(&mut p, if clip { "ln_post" } else { "norm" }, dim, cfg.eps)?;
        let proj = if clip && p.has("proj") {
            let pr = p.get_any("proj")?;
            if pr.dims().len() != 2 || pr.dims()[0] != dim {
                return Err(p.shape_error("proj", &format!("[{dim}, embed]"), pr.dims()));
            }
            Some(pr)
        } else {
            None
        };
        // Keys a timm/DINO/DINOv2/MAE (VC-1) file carries that a frozen backbone does not use:
        // the masking token, a classifier head, MAE's decoder.
        let ignored = |k: &str| {
            k == "mask_token"
                || k.starts_with("decoder")
                || k.starts_with("head.")
                || k.starts_with("fc_norm.")
                || k == "register_tokens"
        };
        p.finish(ignored)?;
        let to_dev = |t: Tensor| t.to_device(device).map_err(cerr);
        Ok(Self {
            cfg,
            dim,
            patch,
            grid,
            patch_w: to_dev(patch_w)?,
            patch_b,
            cls: cls.reshape((1, 1, dim)).map_err(cerr)?,
            pos,
            pre_norm,
            blocks,
            norm,
            proj,
            device: device.clone(),
        })
    }

    /// Width of the tokens.
    pub fn width(&self) -> usize {
        self.dim
    }

    /// Number of blocks.
    pub fn depth(&self) -> usize {
        self.blocks.len()
    }

    /// Patch size in pixels.
    pub fn patch(&self) -> usize {
        self.patch
    }

    /// Output width of `feature` for a `h x w` input.
    pub fn feature_dim(&self, feature: VitFeature, h: usize, w: usize) -> usize {
        match feature {
            VitFeature::Cls => self.proj.as_ref().map_or(self.dim, |p| p.dims()[1]),
            VitFeature::MeanPatch | VitFeature::ClsKey(_) => self.dim,
            VitFeature::KeyFirstElems(_) => {
                ((h / self.patch) * (w / self.patch) + 1) * self.cfg.heads
            }
        }
    }

    /// Checks that `feature` can be computed by this model.
    pub fn check_feature(&self, feature: VitFeature) -> Result<(), Error> {
        match feature {
            VitFeature::ClsKey(b) | VitFeature::KeyFirstElems(b) if b >= self.blocks.len() => Err(Error::Input(format!(
                "block {b} requested but the model has {} blocks",
                self.blocks.len()
            ))),
            VitFeature::MeanPatch if self.cfg.layout == VitLayout::Clip => {
                Err(Error::Input("mean-of-patches is not a CLIP feature (CLIP's output is its projected class token)".into()))
            }
            _ => Ok(()),
        }
    }

    /// The position embedding for a `gh x gw` token grid, `(1 + gh*gw, dim)`.
    fn pos_embed(&self, gh: usize, gw: usize) -> Result<Tensor, Error> {
        if gh == self.grid && gw == self.grid {
            return self.pos.to_device(&self.device).map_err(cerr);
        }
        let mode = match self.cfg.pos_resize {
            PosResize::None => {
                return Err(Error::Input(format!(
                    "a {gh}x{gw} token grid needs the {g}x{g} position embedding resized, which this encoder does not do",
                    g = self.grid
                )));
            }
            PosResize::Timm => Interp::BicubicAntialias,
            PosResize::Dinov2 => Interp::BicubicScale((gw as f64 + 0.1) / self.grid as f64),
        };
        if let PosResize::Dinov2 = self.cfg.pos_resize {
            // The hub model computes its output size from the scale factor; require it to land.
            let n = (self.grid as f64 * ((gw as f64 + 0.1) / self.grid as f64)).floor() as usize;
            if n != gw || gh != gw {
                return Err(Error::Input(format!(
                    "DINOv2's position-embedding resize needs a square grid, got {gh}x{gw}"
                )));
            }
        }
        let g = self.grid;
        let patches = self
            .pos
            .narrow(0, 1, g * g)
            .and_then(|t| t.t())
            .and_then(|t| t.contiguous())
            .map_err(cerr)?;
        let src: Vec<f32> = patches
            .flatten_all()
            .and_then(|t| t.to_vec1())
            .map_err(cerr)?;
        let out = interpolate_f32(&src, self.dim, g, g, gh, gw, mode);
        let out = Tensor::from_vec(out, (self.dim, gh * gw), &Device::Cpu)
            .and_then(|t| t.t())
            .map_err(cerr)?;
        let cls = self.pos.narrow(0, 0, 1).map_err(cerr)?;
        Tensor::cat(&[&cls, &out], 0)
            .and_then(|t| t.to_device(&self.device))
            .map_err(cerr)
    }

    /// Runs images `(n, 3, h, w)` (already normalised) and returns `(n, feature_dim)`.
    pub fn forward(&self, images: &Tensor, feature: VitFeature) -> Result<Tensor, Error> {
        self.check_feature(feature)?;
        let (n, _, h, w) = images.dims4().map_err(cerr)?;
        let (gh, gw) = (h / self.patch, w / self.patch);
        let pos = self.pos_embed(gh, gw)?;
        let run = || -> candle_core::Result<Tensor> {
            let mut x = images.conv2d(&self.patch_w, 0, self.patch, 1, 1)?;
            if let Some(b) = &self.patch_b {
                x = x.broadcast_add(&b.reshape((1, self.dim, 1, 1))?)?;
            }
            let x = x.flatten_from(2)?.transpose(1, 2)?;
            let cls = self.cls.broadcast_as((n, 1, self.dim))?;
            let mut x = Tensor::cat(&[&cls, &x], 1)?.broadcast_add(&pos.unsqueeze(0)?)?;
            if let Some(ln) = &self.pre_norm {
                x = ln.forward(&x)?;
            }
            // The blocks before the one that gives the keys (all of them for the other
            // features) run on host buffers where they can.
            let host_blocks = match feature {
                VitFeature::ClsKey(k) | VitFeature::KeyFirstElems(k) => k,
                _ => self.blocks.len(),
            };
            let done = match self.blocks_host(&x, host_blocks)? {
                Some(xs) => {
                    x = Tensor::from_vec(xs, x.dims(), x.device())?;
                    host_blocks
                }
                None => 0,
            };
            for (i, b) in self.blocks.iter().enumerate().skip(done) {
                let keys_here = matches!(feature, VitFeature::ClsKey(k) | VitFeature::KeyFirstElems(k) if k == i);
                let (attn, keys) = self.attention(b, &b.norm1.forward(&x)?, keys_here)?;
                if let Some(k) = keys {
                    return self.key_feature(&k, feature);
                }
                x = (x + scale(attn, &b.ls1)?)?;
                let n2 = b.norm2.forward(&x)?;
                x = (x + scale(b.mlp(&n2, self.cfg.activation)?, &b.ls2)?)?;
            }
            match feature {
                VitFeature::MeanPatch => self.norm.forward(&x)?.narrow(1, 1, gh * gw)?.mean(1),
                _ => {
                    let c = self.norm.forward(&x.narrow(1, 0, 1)?.squeeze(1)?)?;
                    match &self.proj {
                        Some(p) => c.matmul(p),
                        None => Ok(c),
                    }
                }
            }
        };
        run().map_err(cerr)
    }

    /// The first `count` blocks on host buffers, for a CPU model with the exact GELU; `None` for
    /// any other (candle's ops run those).
    fn blocks_host(&self, x: &Tensor, count: usize) -> candle_core::Result<Option<Vec<f32>>> {
        if self.cfg.activation != Activation::Gelu || !x.device().is_cpu() || count == 0 {
            return Ok(None);
        }
        let (n, t, c) = x.dims3()?;
        let Some(mut xs) = with_f32(&x.contiguous()?, <[f32]>::to_vec) else {
            return Ok(None);
        };
        let mut s = Scratch {
            normed: Vec::new(),
            heads: vec![0f32; xs.len()],
            y: vec![0f32; xs.len()],
            qkv: Vec::new(),
            hidden: Vec::new(),
        };
        for b in &self.blocks[..count] {
            if b.forward_host(&mut xs, (n, t, c), self.cfg.heads, &mut s)
                .is_none()
            {
                return Ok(None);
            }
        }
        Ok(Some(xs))
    }

    /// Multi-head self-attention; with `want_keys`, returns the keys `(n, heads, tokens, hd)` instead.
    fn attention(
        &self,
        b: &Block,
        x: &Tensor,
        want_keys: bool,
    ) -> candle_core::Result<(Tensor, Option<Tensor>)> {
        let (n, t, c) = x.dims3()?;
        let h = self.cfg.heads;
        let hd = c / h;
        let x = x.contiguous()?;
        if !want_keys && let Some(y) = b.attention_cpu(&x, h) {
            let y = Tensor::from_vec(y, (n, t, c), x.device())?;
            return Ok((b.proj.forward(&y)?, None));
        }
        let qkv = b.qkv.forward(&x)?;
        let qkv = qkv.reshape((n, t, 3, h, hd))?.permute((2, 0, 3, 1, 4))?;
        let k = qkv.get(1)?;
        if want_keys {
            return Ok((k.clone(), Some(k)));
        }
        let q = (qkv.get(0)?.contiguous()? * (hd as f64).powf(-0.5))?;
        let v = qkv.get(2)?.contiguous()?;
        let att = softmax_last_dim(&q.matmul(&k.t()?.contiguous()?)?)?;
        let y = att.matmul(&v)?.transpose(1, 2)?.reshape((n, t, c))?;
        Ok((b.proj.forward(&y)?, None))
    }

    fn key_feature(&self, k: &Tensor, feature: VitFeature) -> candle_core::Result<Tensor> {
        let (n, h, t, hd) = k.dims4()?;
        match feature {
            // (n, heads, 1, hd) -> (n, heads*hd): head-major, as the qkv output lays them out.
            VitFeature::ClsKey(_) => k.narrow(2, 0, 1)?.contiguous()?.reshape((n, h * hd)),
            // maple.py: k.permute(0, 2, 3, 1)[..., 0, :] -> (n, tokens, heads) -> flatten.
            _ => k
                .narrow(3, 0, 1)?
                .squeeze(3)?
                .transpose(1, 2)?
                .contiguous()?
                .reshape((n, t * h)),
        }
    }
}

fn scale(x: Tensor, gamma: &Option<Tensor>) -> candle_core::Result<Tensor> {
    match gamma {
        Some(g) => x.broadcast_mul(g),
        None => Ok(x),
    }
}

/// `dst = lhs (m x k) x rhs (k x n)`, row-major, on the kernels the ViT's linear layers use on
/// the CPU: for the throughput benchmark's GEMM figure, not a supported interface.
#[doc(hidden)]
pub fn vit_linear_matmul(dst: &mut [f32], lhs: &[f32], rhs: &[f32], mkn: (usize, usize, usize)) {
    dexforge_kernels::matmul_into(
        dst,
        lhs,
        rhs,
        mkn,
        false,
        dexforge_kernels::Kernels::PreferBlas,
    );
}
