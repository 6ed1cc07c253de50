//! ResNet with torchvision's bottleneck layout (`conv1`, `bn1`, `layer{1..4}.N.{conv1..3, bn1..3,
//! downsample.0, downsample.1}`), as R3M wraps it. Block counts and widths come from the
//! checkpoint; BatchNorm runs in eval mode as a per-channel affine after each convolution.

use candle_core::{Device, Tensor};

use crate::checkpoint::Params;
use crate::{Error, cerr};

/// torchvision's BatchNorm epsilon.
const BN_EPS: f64 = 1e-5;

struct ConvBn {
    w: Tensor,
    /// BatchNorm as the per-channel affine `y * a + b` after the convolution (as torch's eval
    /// kernel computes it; folding `a` into the weights moves the full-size features by ~1e-4).
    a: Tensor,
    b: Tensor,
    stride: usize,
    pad: usize,
}

impl ConvBn {
    fn load(
        p: &mut Params,
        conv: &str,
        bn: &str,
        cin: usize,
        stride: usize,
    ) -> Result<Self, Error> {
        let w = p.get_any(&format!("{conv}.weight"))?;
        let d = w.dims().to_vec();
        if d.len() != 4 || d[1] != cin || d[2] != d[3] {
            return Err(p.shape_error(
                &format!("{conv}.weight"),
                &format!("[out, {cin}, k, k]"),
                &d,
            ));
        }
        let cout = d[0];
        let g = p.get(&format!("{bn}.weight"), &[cout])?;
        let beta = p.get(&format!("{bn}.bias"), &[cout])?;
        let mean = p.get(&format!("{bn}.running_mean"), &[cout])?;
        let var = p.get(&format!("{bn}.running_var"), &[cout])?;
        let affine = || -> candle_core::Result<(Tensor, Tensor)> {
            let a = (g / (var + BN_EPS)?.sqrt()?)?;
            let b = (beta - (mean * &a)?)?;
            Ok((a.reshape((1, cout, 1, 1))?, b.reshape((1, cout, 1, 1))?))
        };
        let (a, b) = affine().map_err(cerr)?;
        Ok(Self {
            w,
            a,
            b,
            stride,
            pad: d[2] / 2,
        })
    }

    fn out(&self) -> usize {
        self.w.dims()[0]
    }

    fn forward(&self, x: &Tensor, relu: bool) -> candle_core::Result<Tensor> {
        let y = x
            .conv2d(&self.w, self.pad, self.stride, 1, 1)?
            .broadcast_mul(&self.a)?
            .broadcast_add(&self.b)?;
        if relu { y.relu() } else { Ok(y) }
    }
}

struct Bottleneck {
    c1: ConvBn,
    c2: ConvBn,
    c3: ConvBn,
    down: Option<ConvBn>,
}

/// A torchvision-layout bottleneck ResNet (ResNet-50 and its smaller or deeper siblings).
pub struct ResNet {
    stem: ConvBn,
    blocks: Vec<Bottleneck>,
    out_dim: usize,
}

impl ResNet {
    /// Loads from the tensors under `p`'s prefix; `fc.*` (absent in R3M, torchvision's classifier
    /// otherwise) and BatchNorm's `num_batches_tracked` are the only tensors left unused.
    pub fn load(mut p: Params, device: &Device) -> Result<Self, Error> {
        let stem = ConvBn::load(&mut p, "conv1", "bn1", 3, 2)?;
        let mut cin = stem.out();
        let mut blocks = Vec::new();
        for layer in 1..=4 {
            let mut i = 0;
            while p.has(&format!("layer{layer}.{i}.conv1.weight")) {
                let k = format!("layer{layer}.{i}");
                // torchvision v1.5: the stride sits on the 3x3 conv of a stage's first block.
                let stride = if layer > 1 && i == 0 { 2 } else { 1 };
                let c1 = ConvBn::load(&mut p, &format!("{k}.conv1"), &format!("{k}.bn1"), cin, 1)?;
                let c2 = ConvBn::load(
                    &mut p,
                    &format!("{k}.conv2"),
                    &format!("{k}.bn2"),
                    c1.out(),
                    stride,
                )?;
                let c3 = ConvBn::load(
                    &mut p,
                    &format!("{k}.conv3"),
                    &format!("{k}.bn3"),
                    c2.out(),
                    1,
                )?;
                let down = if p.has(&format!("{k}.downsample.0.weight")) {
                    Some(ConvBn::load(
                        &mut p,
                        &format!("{k}.downsample.0"),
                        &format!("{k}.downsample.1"),
                        cin,
                        stride,
                    )?)
                } else if stride != 1 || cin != c3.out() {
                    return Err(p.missing(&format!("{k}.downsample.0.weight")));
                } else {
                    None
                };
                cin = c3.out();
                blocks.push(Bottleneck { c1, c2, c3, down });
                i += 1;
            }
            if i == 0 {
                return Err(p.missing(&format!("layer{layer}.0.conv1.weight")));
            }
        }
        p.finish(|k| k.starts_with("fc.") || k.ends_with("num_batches_tracked"))?;
        let mv = |c: ConvBn| -> Result<ConvBn, Error> {
            Ok(ConvBn {
                w: c.w.to_device(device).map_err(cerr)?,
                a: c.a.to_device(device).map_err(cerr)?,
                b: c.b.to_device(device).map_err(cerr)?,
                ..c
            })
        };
        let stem = mv(stem)?;
        let blocks = blocks
            .into_iter()
            .map(|b| {
                Ok(Bottleneck {
                    c1: mv(b.c1)?,
                    c2: mv(b.c2)?,
                    c3: mv(b.c3)?,
                    down: b.down.map(mv).transpose()?,
                })
            })
            .collect::<Result<Vec<_>, Error>>()?;
        Ok(Self {
            stem,
            blocks,
            out_dim: cin,
        })
    }

    /// Width of the pooled feature (2048 for ResNet-50).
    pub fn out_dim(&self) -> usize {
        self.out_dim
    }

    /// Images `(n, 3, h, w)`, already normalised, to pooled features `(n, out_dim)`.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor, Error> {
        let run = || -> candle_core::Result<Tensor> {
            let x = self.stem.forward(x, true)?;
            // MaxPool(3, 2, padding 1): inputs are post-ReLU (>= 0), so zero padding equals -inf's.
            let mut x = x
                .pad_with_zeros(2, 1, 1)?
                .pad_with_zeros(3, 1, 1)?
                .max_pool2d_with_stride(3, 2)?;
            for b in &self.blocks {
                let y = b.c1.forward(&x, true)?;
                let y = b.c2.forward(&y, true)?;
                let y = b.c3.forward(&y, false)?;
                let skip = match &b.down {
                    Some(d) => d.forward(&x, false)?,
                    None => x.clone(),
                };
                x = (y + skip)?.relu()?;
            }
            x.mean((2, 3))
        };
        run().map_err(cerr)
    }
}
