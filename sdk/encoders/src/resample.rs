//! Resamplers written to reproduce the reference transforms bit for bit.
//!
//! * [`resize_u8`]: Pillow's `Image.resize` on an 8-bit RGB image (what torchvision's `Resize`
//!   does to a PIL image, as the R3M harness, MAPLE, DINO and CLIP all apply it): separable
//!   convolution, horizontal pass first, antialiased (the kernel is stretched by the scale when
//!   shrinking), 22-bit fixed-point coefficients and a rounding to `u8` after each pass.
//!   General image crates (`image`, `fast_image_resize`) use other coefficient precisions and a
//!   single rounding, so they differ from Pillow by up to one grey level per pass, which after
//!   ImageNet normalisation is ~0.017, far above the 1e-4 the features must agree to.
//! * [`interpolate_f32`]: `torch.nn.functional.interpolate(mode="bicubic", align_corners=False)`
//!   on float data, with and without `antialias`, for position-embedding resizing.

/// Resampling filter of [`resize_u8`] (Pillow's names).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Filter {
    /// `Image.BILINEAR` (torchvision's default `InterpolationMode.BILINEAR`).
    Bilinear,
    /// `Image.BICUBIC`, Keys' cubic with a = -0.5 (CLIP's and DINOv2's transforms).
    Bicubic,
}

impl Filter {
    fn support(self) -> f64 {
        match self {
            Filter::Bilinear => 1.0,
            Filter::Bicubic => 2.0,
        }
    }

    fn eval(self, x: f64) -> f64 {
        let x = x.abs();
        match self {
            Filter::Bilinear => (1.0 - x).max(0.0),
            Filter::Bicubic => keys_cubic(x, -0.5),
        }
    }
}

fn keys_cubic(x: f64, a: f64) -> f64 {
    let x = x.abs();
    if x < 1.0 {
        ((a + 2.0) * x - (a + 3.0)) * x * x + 1.0
    } else if x < 2.0 {
        (((x - 5.0) * x + 8.0) * x - 4.0) * a
    } else {
        0.0
    }
}

/// For each output sample: first input index, and the normalised weights of the inputs from there.
struct Taps {
    start: Vec<usize>,
    weights: Vec<Vec<f64>>,
}

/// Pillow's `precompute_coeffs` and torch's `_compute_indices_min_size_weights_aa` (they agree):
/// centre `(i + 0.5) * scale`, support stretched by the scale when shrinking, bounds rounded by
/// truncating `x + 0.5`, weights normalised to sum 1.
fn antialias_taps(in_size: usize, out_size: usize, support: f64, f: impl Fn(f64) -> f64) -> Taps {
    let scale = in_size as f64 / out_size as f64;
    let filterscale = scale.max(1.0);
    let support = support * filterscale;
    let inv = 1.0 / filterscale;
    let mut start = Vec::with_capacity(out_size);
    let mut weights = Vec::with_capacity(out_size);
    for i in 0..out_size {
        let center = (i as f64 + 0.5) * scale;
        // `as i64` truncates toward zero like the C casts; negatives clamp to 0 either way.
        let xmin = ((center - support + 0.5) as i64).max(0) as usize;
        let xmax = ((center + support + 0.5) as i64).min(in_size as i64) as usize;
        let mut w: Vec<f64> = (xmin..xmax)
            .map(|x| f((x as f64 - center + 0.5) * inv))
            .collect();
        let total: f64 = w.iter().sum();
        if total != 0.0 {
            w.iter_mut().for_each(|v| *v /= total);
        }
        start.push(xmin);
        weights.push(w);
    }
    Taps { start, weights }
}

const PRECISION_BITS: u32 = 32 - 8 - 2;

/// Pillow's `normalize_coeffs_8bpc`: round half away from zero to 22-bit fixed point.
fn fixed(taps: &Taps) -> Vec<Vec<i64>> {
    let one = (1u64 << PRECISION_BITS) as f64;
    taps.weights
        .iter()
        .map(|w| {
            w.iter()
                .map(|&v| {
                    if v < 0.0 {
                        (-0.5 + v * one) as i64
                    } else {
                        (0.5 + v * one) as i64
                    }
                })
                .collect()
        })
        .collect()
}

fn clip8(acc: i64) -> u8 {
    (acc >> PRECISION_BITS).clamp(0, 255) as u8
}

/// Resizes an RGB `u8` image (`h x w x 3`, row-major, top row first) to `out_h x out_w` exactly as
/// Pillow 8-bit `Image.resize(.., filter)` does. A pass whose size does not change is skipped, as
/// in Pillow.
pub fn resize_u8(
    src: &[u8],
    h: usize,
    w: usize,
    out_h: usize,
    out_w: usize,
    filter: Filter,
) -> Vec<u8> {
    debug_assert_eq!(src.len(), h * w * 3);
    let half = 1i64 << (PRECISION_BITS - 1);
    let mut cur = src.to_vec();
    let mut cur_w = w;
    if out_w != w {
        let taps = antialias_taps(w, out_w, filter.support(), |x| filter.eval(x));
        let k = fixed(&taps);
        let mut out = vec![0u8; h * out_w * 3];
        for y in 0..h {
            let row = &cur[y * w * 3..(y + 1) * w * 3];
            for (xo, (s, kk)) in taps.start.iter().zip(&k).enumerate() {
                for c in 0..3 {
                    let mut acc = half;
                    for (j, &kv) in kk.iter().enumerate() {
                        acc += row[(s + j) * 3 + c] as i64 * kv;
                    }
                    out[(y * out_w + xo) * 3 + c] = clip8(acc);
                }
            }
        }
        cur = out;
        cur_w = out_w;
    }
    if out_h != h {
        let taps = antialias_taps(h, out_h, filter.support(), |x| filter.eval(x));
        let k = fixed(&taps);
        let mut out = vec![0u8; out_h * cur_w * 3];
        for (yo, (s, kk)) in taps.start.iter().zip(&k).enumerate() {
            for x in 0..cur_w * 3 {
                let mut acc = half;
                for (j, &kv) in kk.iter().enumerate() {
                    acc += cur[(s + j) * cur_w * 3 + x] as i64 * kv;
                }
                out[yo * cur_w * 3 + x] = clip8(acc);
            }
        }
        cur = out;
    }
    cur
}

/// How [`interpolate_f32`] maps output to input samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Interp {
    /// `mode="bicubic", antialias=True` with an output size (timm's `resample_abs_pos_embed`):
    /// Keys' cubic a = -0.5, stretched when shrinking.
    BicubicAntialias,
    /// `mode="bicubic", antialias=False` with a scale factor (the DINOv2 hub model's
    /// `interpolate_pos_encoding`): cubic convolution a = -0.75 over 4 taps, borders replicated,
    /// source position `(i + 0.5) / scale - 0.5`.
    BicubicScale(f64),
}

fn cubic_taps(in_size: usize, out_size: usize, scale_factor: f64) -> Taps {
    const A: f64 = -0.75;
    let inv = 1.0 / scale_factor;
    let mut start = Vec::with_capacity(out_size);
    let mut weights = Vec::with_capacity(out_size);
    for i in 0..out_size {
        let real = inv * (i as f64 + 0.5) - 0.5;
        let idx = (real.floor() as i64).min(in_size as i64 - 1);
        let t = (real - idx as f64).clamp(0.0, 1.0);
        let c = [
            keys_cubic(t + 1.0, A),
            keys_cubic(t, A),
            keys_cubic(1.0 - t, A),
            keys_cubic(2.0 - t, A),
        ];
        // Replicated borders: fold the clamped taps onto the samples they read.
        let mut w = vec![0.0; in_size];
        for (j, cj) in c.iter().enumerate() {
            let k = (idx - 1 + j as i64).clamp(0, in_size as i64 - 1) as usize;
            w[k] += cj;
        }
        let first = w.iter().position(|&v| v != 0.0).unwrap_or(0);
        let last = w.iter().rposition(|&v| v != 0.0).unwrap_or(0);
        start.push(first);
        weights.push(w[first..=last].to_vec());
    }
    Taps { start, weights }
}

/// Resizes `c` float planes of `h x w` (plane-major) to `out_h x out_w`, separably, as
/// `torch.nn.functional.interpolate` does for `mode`.
pub fn interpolate_f32(
    src: &[f32],
    c: usize,
    h: usize,
    w: usize,
    out_h: usize,
    out_w: usize,
    mode: Interp,
) -> Vec<f32> {
    let taps = |n_in: usize, n_out: usize| match mode {
        Interp::BicubicAntialias => antialias_taps(n_in, n_out, 2.0, |x| keys_cubic(x, -0.5)),
        Interp::BicubicScale(s) => cubic_taps(n_in, n_out, s),
    };
    let tx = taps(w, out_w);
    let ty = taps(h, out_h);
    let mut out = vec![0f32; c * out_h * out_w];
    let mut tmp = vec![0f64; h * out_w];
    for p in 0..c {
        let plane = &src[p * h * w..(p + 1) * h * w];
        for y in 0..h {
            for (xo, (s, wt)) in tx.start.iter().zip(&tx.weights).enumerate() {
                tmp[y * out_w + xo] = wt
                    .iter()
                    .enumerate()
                    .map(|(j, &k)| plane[y * w + s + j] as f64 * k)
                    .sum();
            }
        }
        for (yo, (s, wt)) in ty.start.iter().zip(&ty.weights).enumerate() {
            for xo in 0..out_w {
                let v: f64 = wt
                    .iter()
                    .enumerate()
                    .map(|(j, &k)| tmp[(s + j) * out_w + xo] * k)
                    .sum();
                out[(p * out_h + yo) * out_w + xo] = v as f32;
            }
        }
    }
    out
}
