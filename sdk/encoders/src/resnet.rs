//! ResNet with torchvision's bottleneck layout (`conv1`, `bn1`, `layer{1..4}.N.{conv1..3, bn1..3,
//! downsample.0, downsample.1}`), as R3M wraps it. Block counts and widths come from the
//! checkpoint; BatchNorm runs in eval mode as a per-channel affine after each convolution.
//!
//! On the CPU the network runs on feature maps kept channels-last (NHWC), each convolution one
//! GEMM over blocks of output pixels (the pixels' patches gathered as rows, a 1x1 convolution
//! reading the maps in place) with BatchNorm, the residual add and ReLU applied in one pass over
//! its output. candle's CPU `conv2d` converts NCHW to NHWC, gathers and multiplies in 512-pixel
//! tiles and scatters back on every call, then each of BatchNorm, ReLU and the add is a further
//! pass; this path ran ResNet-50 at batch 32 several times faster (BENCHMARKS.md). Other devices
//! run the candle ops.

use candle_core::{Device, Tensor};
use rayon::prelude::*;

use crate::Error;
use crate::checkpoint::Params;
use crate::error::cerr;
use dexforge_kernels::{Kernels, matmul_into};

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
    /// The CPU path's copies: the weights as a `(k * k * cin, cout)` matrix whose rows run over
    /// `(kh, kw, cin)`, matching a gathered patch, and the affine per channel.
    wk: Vec<f32>,
    a_host: Vec<f32>,
    b_host: Vec<f32>,
    k: usize,
    cin: usize,
}

/// A batch of feature maps, channels last: `data[((i * h + y) * w + x) * c + ch]`.
struct Maps {
    n: usize,
    h: usize,
    w: usize,
    c: usize,
    data: Vec<f32>,
}

/// Upper bound on one block's gathered patches (floats): keeps the scratch a few MiB whatever the
/// batch, while each block's GEMM stays large enough to run at full rate.
const BLOCK_FLOATS: usize = 1 << 21;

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
        let host = |t: &Tensor| {
            t.flatten_all()
                .and_then(|t| t.to_vec1::<f32>())
                .map_err(cerr)
        };
        let k = d[2];
        // [cout, cin, kh, kw] -> rows (kh, kw, cin), columns cout.
        let wk = host(&w.permute((2, 3, 1, 0)).map_err(cerr)?)?;
        Ok(Self {
            a_host: host(&a)?,
            b_host: host(&b)?,
            w,
            a,
            b,
            stride,
            pad: k / 2,
            wk,
            k,
            cin,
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

    /// The convolution, BatchNorm, then `skip` added and ReLU where asked, in torch's order.
    fn forward_cpu(&self, x: &Maps, skip: Option<&Maps>, relu: bool, pool: &mut Pool) -> Maps {
        let (k, s, p, cin, cout) = (self.k, self.stride, self.pad, self.cin, self.out());
        let oh = (x.h + 2 * p - k) / s + 1;
        let ow = (x.w + 2 * p - k) / s + 1;
        let rows_total = x.n * oh * ow;
        let kk = k * k * cin;
        let mut out = pool.take(rows_total * cout);
        let in_place = k == 1 && s == 1;
        let block = (BLOCK_FLOATS / kk).clamp(1, rows_total.max(1));
        let mut col = if in_place {
            Vec::new()
        } else {
            pool.take(block * kk)
        };
        for r0 in (0..rows_total).step_by(block) {
            let rows = block.min(rows_total - r0);
            let lhs: &[f32] = if in_place {
                &x.data[r0 * cin..(r0 + rows) * cin]
            } else {
                // Each output pixel's k x k x cin patch as one row; outside the map is zero.
                col[..rows * kk]
                    .par_chunks_mut(kk)
                    .enumerate()
                    .for_each(|(i, row)| {
                        let r = r0 + i;
                        let (img, oy, ox) = (r / (oh * ow), (r / ow) % oh, r % ow);
                        for kh in 0..k {
                            for kw in 0..k {
                                let dst = &mut row[(kh * k + kw) * cin..(kh * k + kw + 1) * cin];
                                let iy = (oy * s + kh) as isize - p as isize;
                                let ix = (ox * s + kw) as isize - p as isize;
                                if iy < 0 || ix < 0 || iy >= x.h as isize || ix >= x.w as isize {
                                    dst.fill(0.0);
                                } else {
                                    let at = ((img * x.h + iy as usize) * x.w + ix as usize) * cin;
                                    dst.copy_from_slice(&x.data[at..at + cin]);
                                }
                            }
                        }
                    });
                &col[..rows * kk]
            };
            matmul_into(
                &mut out[r0 * cout..(r0 + rows) * cout],
                lhs,
                &self.wk,
                (rows, kk, cout),
                false,
                Kernels::Gemm,
            );
        }
        pool.give(col);
        let (a, b) = (&self.a_host, &self.b_host);
        out.par_chunks_mut(cout).enumerate().for_each(|(r, row)| {
            let sk = skip.map(|m| &m.data[r * cout..(r + 1) * cout]);
            for (c, v) in row.iter_mut().enumerate() {
                let mut y = *v * a[c] + b[c];
                if let Some(sk) = sk {
                    y += sk[c];
                }
                if relu {
                    y = y.max(0.0);
                }
                *v = y;
            }
        });
        Maps {
            n: x.n,
            h: oh,
            w: ow,
            c: cout,
            data: out,
        }
    }
}

/// Feature-map buffers handed back for reuse within one forward: ResNet-50's largest maps are
/// 100 MB at batch 32, and a fresh allocation of that size is fresh pages from the kernel, whose
/// faults and zeroing took about a tenth of the forward.
#[derive(Default)]
struct Pool(Vec<Vec<f32>>);

impl Pool {
    /// A buffer of `len` zeros, reusing the smallest returned one that is large enough.
    fn take(&mut self, len: usize) -> Vec<f32> {
        let fit = (0..self.0.len())
            .filter(|&i| self.0[i].capacity() >= len)
            .min_by_key(|&i| self.0[i].capacity());
        let mut v = fit.map_or_else(Vec::new, |i| self.0.swap_remove(i));
        v.clear();
        v.resize(len, 0.0);
        v
    }

    fn give(&mut self, v: Vec<f32>) {
        self.0.push(v);
    }
}

/// MaxPool(3, stride 2, padding 1) over the valid pixels of each window, as torch pads with -inf.
fn max_pool_cpu(x: &Maps) -> Maps {
    let (oh, ow, c) = ((x.h + 2 - 3) / 2 + 1, (x.w + 2 - 3) / 2 + 1, x.c);
    let mut out = vec![f32::NEG_INFINITY; x.n * oh * ow * c];
    out.par_chunks_mut(c).enumerate().for_each(|(r, dst)| {
        let (img, oy, ox) = (r / (oh * ow), (r / ow) % oh, r % ow);
        for iy in (oy * 2).saturating_sub(1)..(oy * 2 + 2).min(x.h) {
            for ix in (ox * 2).saturating_sub(1)..(ox * 2 + 2).min(x.w) {
                let at = ((img * x.h + iy) * x.w + ix) * c;
                for (d, v) in dst.iter_mut().zip(&x.data[at..at + c]) {
                    *d = d.max(*v);
                }
            }
        }
    });
    Maps {
        n: x.n,
        h: oh,
        w: ow,
        c,
        data: out,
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
                // The host copies serve only the CPU path.
                wk: if device.is_cpu() { c.wk } else { Vec::new() },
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
        if x.device().is_cpu() {
            return self.forward_cpu(x);
        }
        self.forward_ops(x)
    }

    /// The network on candle's ops (what other devices run).
    fn forward_ops(&self, x: &Tensor) -> Result<Tensor, Error> {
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

    fn forward_cpu(&self, x: &Tensor) -> Result<Tensor, Error> {
        let (n, c, h, w) = x.dims4().map_err(cerr)?;
        let data = x
            .permute((0, 2, 3, 1))
            .and_then(|t| t.flatten_all())
            .and_then(|t| t.to_vec1::<f32>())
            .map_err(cerr)?;
        let x = Maps { n, h, w, c, data };
        let mut pool = Pool::default();
        let stem = self.stem.forward_cpu(&x, None, true, &mut pool);
        let mut x = max_pool_cpu(&stem);
        pool.give(stem.data);
        for b in &self.blocks {
            let y1 = b.c1.forward_cpu(&x, None, true, &mut pool);
            let y2 = b.c2.forward_cpu(&y1, None, true, &mut pool);
            pool.give(y1.data);
            let down = b
                .down
                .as_ref()
                .map(|d| d.forward_cpu(&x, None, false, &mut pool));
            let next =
                b.c3.forward_cpu(&y2, Some(down.as_ref().unwrap_or(&x)), true, &mut pool);
            pool.give(y2.data);
            pool.give(std::mem::replace(&mut x, next).data);
            if let Some(d) = down {
                pool.give(d.data);
            }
        }
        // Mean over each image's pixels, per channel (torch's adaptive average pool to 1x1).
        let hw = x.h * x.w;
        let mut pooled = vec![0f32; x.n * x.c];
        for (img, dst) in pooled.chunks_mut(x.c).enumerate() {
            for px in x.data[img * hw * x.c..(img + 1) * hw * x.c].chunks(x.c) {
                for (d, v) in dst.iter_mut().zip(px) {
                    *d += v;
                }
            }
            for d in dst.iter_mut() {
                *d /= hw as f32;
            }
        }
        Tensor::from_vec(pooled, (x.n, x.c), &Device::Cpu).map_err(cerr)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checkpoint::Checkpoint;

    #[test]
    fn the_channels_last_cpu_path_equals_candles_ops() {
        // The small R3M-layout checkpoint of the parity fixtures (a 5-block bottleneck ResNet).
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/r3m.pt");
        let ckpt = Checkpoint::load(path).unwrap();
        let net = ResNet::load(ckpt.params("module.convnet.", &Device::Cpu), &Device::Cpu).unwrap();
        // Odd sizes exercise the padding and the stride-2 edges of every stage.
        let x = Tensor::randn(0f32, 1.0, (3, 3, 45, 37), &Device::Cpu).unwrap();
        let fast = net.forward_cpu(&x).unwrap();
        let ops = net.forward_ops(&x).unwrap();
        assert_eq!(fast.dims(), &[3, net.out_dim()]);
        let max_abs = |t: &Tensor| -> f32 {
            let m = t.abs().and_then(|a| a.max_all());
            m.and_then(|m| m.to_scalar::<f32>()).unwrap()
        };
        let (diff, size) = (max_abs(&(fast - &ops).unwrap()), max_abs(&ops));
        assert!(size > 1e-2, "features are not trivially small");
        assert!(diff < 1e-5, "max abs difference {diff}");
    }
}
