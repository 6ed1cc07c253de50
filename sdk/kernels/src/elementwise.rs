//! Element-wise and row kernels on float slices: GELU, softmax rows, LayerNorm rows, the
//! attention of a qkv projection, and zero-copy access to a tensor's floats.

use candle_core::{Storage, Tensor};
use wide::f32x8;

/// Multi-head self-attention straight from a qkv projection's output, one task per image and
/// head: `qkv` is `(n, t, 3, heads, hd)` row-major (timm's and CLIP's layout) and `out`,
/// `(n, t, heads * hd)`, receives `softmax(q k^T / sqrt(hd)) v` per head. The strided products read q,
/// k and v where the projection wrote them, so the five copies of a head-split attention (q, k
/// transposed, v, the output transpose and its reshape) never happen.
pub fn attention_into(
    qkv: &[f32],
    (n, t, heads, hd): (usize, usize, usize, usize),
    out: &mut [f32],
) {
    use rayon::prelude::*;
    let c = heads * hd;
    assert_eq!(qkv.len(), n * t * 3 * c);
    assert_eq!(out.len(), n * t * c);
    let dst = SharedOut(out.as_mut_ptr());
    let scale = (hd as f32).powf(-0.5);
    (0..n * heads).into_par_iter().for_each_init(
        || vec![0f32; t * t],
        |scores, task| {
            let (img, head) = (task / heads, task % heads);
            let base = img * t * 3 * c + head * hd;
            let (q, k, v) = (&qkv[base..], &qkv[base + c..], &qkv[base + 2 * c..]);
            // SAFETY (both products): every matrix lies inside its slice at the strides given
            // (q, k, v: t rows 3c apart, hd contiguous values each; scores: t x t), and each task
            // writes only its own image's rows in its own head's hd columns of `out`, so no two
            // tasks touch the same element.
            unsafe {
                gemm::gemm(
                    t,
                    t,
                    hd,
                    scores.as_mut_ptr(),
                    1,
                    t as isize,
                    false,
                    q.as_ptr(),
                    1,
                    3 * c as isize,
                    // k^T: hd x t, moving down a column steps along one key.
                    k.as_ptr(),
                    3 * c as isize,
                    1,
                    0.0,
                    scale,
                    false,
                    false,
                    false,
                    gemm::Parallelism::None,
                );
            }
            softmax_rows_in_place(scores, t);
            let dst = dst.ptr();
            unsafe {
                gemm::gemm(
                    t,
                    hd,
                    t,
                    dst.add(img * t * c + head * hd),
                    1,
                    c as isize,
                    false,
                    scores.as_ptr(),
                    1,
                    t as isize,
                    v.as_ptr(),
                    1,
                    3 * c as isize,
                    0.0,
                    1.0,
                    false,
                    false,
                    false,
                    gemm::Parallelism::None,
                );
            }
        },
    );
}

/// LayerNorm of each row of `x` (rows `w.len()` wide) into `out`, as torch computes it: the
/// mean, then the biased variance about it, `(x - mean) / sqrt(var + eps) * w + b`.
pub fn layer_norm_rows(x: &[f32], out: &mut [f32], w: &[f32], b: &[f32], eps: f32) {
    use rayon::prelude::*;
    let c = w.len();
    assert!(x.len() == out.len() && b.len() == c && x.len() % c == 0);
    out.par_chunks_mut(c)
        .zip(x.par_chunks(c))
        .for_each(|(o, r)| {
            let mean = lane_sum(r.iter().copied()) / c as f32;
            let var = lane_sum(r.iter().map(|v| (v - mean) * (v - mean))) / c as f32;
            let inv = 1.0 / (var + eps).sqrt();
            for (((o, &v), &w), &b) in o.iter_mut().zip(r).zip(w).zip(b) {
                *o = (v - mean) * inv * w + b;
            }
        });
}

/// A sum in eight running partial sums, then those eight: shorter chains of rounding than one
/// running sum.
pub fn lane_sum(values: impl Iterator<Item = f32>) -> f32 {
    let mut acc = [0f32; 8];
    for (i, v) in values.enumerate() {
        acc[i % 8] += v;
    }
    acc.iter().sum()
}

/// The attention output's base pointer, handed to the tasks that each write their own block.
#[derive(Clone, Copy)]
struct SharedOut(*mut f32);
// SAFETY: the tasks write disjoint elements (see `attention`), and `out` outlives them all.
unsafe impl Send for SharedOut {}
unsafe impl Sync for SharedOut {}

impl SharedOut {
    // A method, so that closures capture the wrapper (Send + Sync), not its raw field.
    fn ptr(self) -> *mut f32 {
        self.0
    }
}

/// Runs `f` on the floats of a contiguous `f32` CPU tensor, without copying them; `None` for
/// any other tensor (another device or dtype, or strided).
pub fn with_f32<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> R) -> Option<R> {
    let (storage, layout) = t.storage_and_layout();
    let (start, end) = layout.contiguous_offsets()?;
    match &*storage {
        Storage::Cpu(cpu) => cpu.as_slice::<f32>().ok().map(|s| f(&s[start..end])),
        _ => None,
    }
}

/// torch's GELU, `0.5 x (1 + erf(x / sqrt 2))`, in place and in parallel, eight lanes at a time,
/// after adding `bias` to every row (rows are `bias.len()` long) where one is given.
///
/// erf is Abramowitz & Stegun's 7.1.26 (absolute error below 1.5e-7, the size of float32's own
/// rounding near 1) with a vectorised exp: libm's scalar `erff` made the GELU about a
/// seventh of a ViT-B/16 forward, this about a twentieth. On the negative side `1 + erf` is the
/// formula's `poly(t) exp(-a^2)` itself, so no cancellation. Adding the bias here rather than
/// before the product saves the pass that filled the output with it.
pub fn bias_gelu_in_place(xs: &mut [f32], bias: Option<&[f32]>) {
    use rayon::prelude::*;
    const CHUNK: usize = 1 << 14;
    let row = bias.map_or(CHUNK, <[f32]>::len).max(1);
    xs.par_chunks_mut((CHUNK / row).max(1) * row)
        .for_each(|c| c.chunks_mut(row).for_each(|r| gelu_row(r, bias)));
}

/// The GELU's backward pass in place: `dy[i] *= gelu'(x[i])`, where `gelu'(x) = (1 + erf(x /
/// sqrt 2)) / 2 + x phi(x)` with the same erf as [`bias_gelu_in_place`] and `phi` the standard
/// normal density (whose `exp(-x^2 / 2)` is the erf's own `exp(-a^2)`), in parallel.
pub fn gelu_grad_in_place(dy: &mut [f32], x: &[f32]) {
    use rayon::prelude::*;
    assert_eq!(dy.len(), x.len());
    const CHUNK: usize = 1 << 14;
    dy.par_chunks_mut(CHUNK)
        .zip(x.par_chunks(CHUNK))
        .for_each(|(d, x)| gelu_grad_row(d, x));
}

fn gelu_grad_row(d: &mut [f32], x: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    if avx2_fma() {
        // SAFETY: the CPU has both features the function is compiled for (checked just above).
        return unsafe { avx2::gelu_grad_row(d, x) };
    }
    d.iter_mut()
        .zip(x)
        .for_each(|(d, &x)| *d *= gelu_grad_lane(x));
}

/// One value's GELU derivative (see [`gelu_grad_in_place`]).
#[inline(always)]
fn gelu_grad_lane(x: f32) -> f32 {
    const INV_SQRT_2PI: f32 = 0.398_942_3;
    let (one_plus_erf, e) = one_plus_erf_lane(x);
    0.5 * one_plus_erf + x * e * INV_SQRT_2PI
}

const GELU_P: f32 = 0.327_591_1;
const GELU_A: [f32; 5] = [
    0.254_829_6,
    -0.284_496_72,
    1.421_413_7,
    -1.453_152,
    1.061_405_4,
];

/// True where the CPU has AVX2 and FMA, which the element-wise kernels then use: they run
/// about 2.5x faster than on the SSE2 baseline this crate is compiled for.
fn avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("fma");
    #[allow(unreachable_code)]
    false
}

/// `r[i] = gelu(r[i] + bias[i])` (no bias: `gelu(r[i])`) on the best kernel this CPU has.
fn gelu_row(r: &mut [f32], bias: Option<&[f32]>) {
    #[cfg(target_arch = "x86_64")]
    if avx2_fma() {
        // SAFETY: the CPU has both features the function is compiled for (checked just above).
        return unsafe { avx2::gelu_row(r, bias) };
    }
    gelu_row_sse2(r, bias);
}

/// `gelu_row` on `wide`'s eight lanes, for any x86-64 CPU.
fn gelu_row_sse2(r: &mut [f32], bias: Option<&[f32]>) {
    let gelu8 = |x: f32x8| {
        let z = x * f32x8::splat(std::f32::consts::FRAC_1_SQRT_2);
        let a = z.abs();
        let t = f32x8::ONE / a.mul_add(f32x8::splat(GELU_P), f32x8::ONE);
        let mut poly = f32x8::splat(GELU_A[4]);
        for &c in GELU_A[..4].iter().rev() {
            poly = poly.mul_add(t, f32x8::splat(c));
        }
        let q = poly * t * exp_nonpositive(-(a * a));
        // 1 + erf(z): q below zero, 2 - q above.
        let one_plus_erf = z.simd_lt(f32x8::ZERO).select(q, f32x8::splat(2.0) - q);
        f32x8::splat(0.5) * x * one_plus_erf
    };
    match bias {
        Some(b) => map8(r, Some(b), |x, b| gelu8(x + b)),
        None => map8(r, None, |x, _| gelu8(x)),
    }
}

/// One value's GELU, the same formula as `gelu_row_sse2`'s lanes; inlined into the AVX2 loops,
/// where the compiler vectorises it (a plain call would run `mul_add` in software).
#[inline(always)]
fn gelu_lane(x: f32) -> f32 {
    0.5 * x * one_plus_erf_lane(x).0
}

/// `1 + erf(x / sqrt 2)` of one value, and the `exp(-x^2 / 2)` it was computed with.
#[inline(always)]
fn one_plus_erf_lane(x: f32) -> (f32, f32) {
    let z = x * std::f32::consts::FRAC_1_SQRT_2;
    let a = z.abs();
    let t = 1.0 / a.mul_add(GELU_P, 1.0);
    let mut poly = GELU_A[4];
    for &c in GELU_A[..4].iter().rev() {
        poly = poly.mul_add(t, c);
    }
    let e = exp_lane(-(a * a));
    let q = poly * t * e;
    (if z < 0.0 { q } else { 2.0 - q }, e)
}

/// e^x for x <= 0, one value, as `exp_nonpositive` computes each lane.
#[inline(always)]
fn exp_lane(x: f32) -> f32 {
    const ROUND: f32 = 12_582_912.0;
    let x = x.max(-87.0);
    let r = x.mul_add(std::f32::consts::LOG2_E, ROUND) - ROUND;
    let f = (-r).mul_add(0.693_359_4, x);
    let f = (-r).mul_add(-2.121_944_4e-4, f);
    let mut p = 1.0f32 / 5040.0;
    for c in [1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5] {
        p = p.mul_add(f, c);
    }
    let e_f = p.mul_add(f * f, f) + 1.0;
    e_f * f32::from_bits((r + (127.0 + 8_388_608.0)).to_bits() << 23)
}

/// The element-wise kernels compiled for AVX2 and FMA; callers check `avx2_fma()` first.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{exp_lane, gelu_grad_lane, gelu_lane};

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn gelu_grad_row(d: &mut [f32], x: &[f32]) {
        d.iter_mut()
            .zip(x)
            .for_each(|(d, &x)| *d *= gelu_grad_lane(x));
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn gelu_row(r: &mut [f32], bias: Option<&[f32]>) {
        match bias {
            Some(b) => r
                .iter_mut()
                .zip(b)
                .for_each(|(x, b)| *x = gelu_lane(*x + b)),
            None => r.iter_mut().for_each(|x| *x = gelu_lane(*x)),
        }
    }

    #[target_feature(enable = "avx2,fma")]
    pub(super) fn softmax_row(row: &mut [f32]) {
        let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        row.iter_mut().for_each(|s| *s = exp_lane(*s - max));
        let inv = 1.0 / super::lane_sum(row.iter().copied());
        row.iter_mut().for_each(|s| *s *= inv);
    }
}

/// `xs[i] = f(xs[i], add[i])` eight lanes at a time (`add` zero where not given); the tail is
/// padded with zeros, whose results are dropped.
fn map8(xs: &mut [f32], add: Option<&[f32]>, f: impl Fn(f32x8, f32x8) -> f32x8) {
    let load = |s: &[f32]| {
        let mut a = [0f32; 8];
        a[..s.len()].copy_from_slice(s);
        f32x8::new(a)
    };
    for (i, v) in xs.chunks_mut(8).enumerate() {
        let b = add.map_or(f32x8::ZERO, |b| load(&b[i * 8..i * 8 + v.len()]));
        let y = f(load(v), b).to_array();
        v.copy_from_slice(&y[..v.len()]);
    }
}

/// Each row of `scores` (rows `t` long) replaced by its softmax, exp eight lanes at a time:
/// the subtracted row maximum keeps every exponent at or below zero, as candle's and torch's do.
pub fn softmax_rows_in_place(scores: &mut [f32], t: usize) {
    #[cfg(target_arch = "x86_64")]
    if avx2_fma() {
        for row in scores.chunks_exact_mut(t) {
            // SAFETY: the CPU has both features the function is compiled for (checked above).
            unsafe { avx2::softmax_row(row) };
        }
        return;
    }
    scores.chunks_exact_mut(t).for_each(softmax_row_sse2);
}

/// One row's softmax on `wide`'s eight lanes, for any x86-64 CPU.
fn softmax_row_sse2(row: &mut [f32]) {
    let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut lanes = row.chunks_exact_mut(8);
    let mut acc = f32x8::ZERO;
    for v in &mut lanes {
        let x: [f32; 8] = (&*v).try_into().expect("eight lanes");
        let e = exp_nonpositive(f32x8::from(x) - f32x8::splat(max));
        acc += e;
        v.copy_from_slice(&e.to_array());
    }
    let mut sum = acc.reduce_add();
    for s in lanes.into_remainder() {
        *s = (*s - max).exp();
        sum += *s;
    }
    let inv = 1.0 / sum;
    row.iter_mut().for_each(|s| *s *= inv);
}

/// e^x for x <= 0, eight lanes: within 1e-7 relative down to -87 (below it, and for NaN,
/// e^-87 = 1.6e-38; both callers multiply it by a factor that carries a NaN through).
///
/// `wide`'s own `exp` rounds with `round_ties_even`, which without SSE4.1 (the baseline x86-64
/// target this crate is built for) runs lane by lane; it made the attention's softmax cost
/// more than its two products. Here adding 1.5 * 2^23 does the rounding, and the power of two
/// is built from the rounded value's bits, both plain SSE2 operations.
#[inline(always)]
fn exp_nonpositive(x: f32x8) -> f32x8 {
    use bytemuck::cast;
    use wide::i32x8;
    const ROUND: f32 = 12_582_912.0;
    let x = x.max(f32x8::splat(-87.0));
    let r = x.mul_add(f32x8::splat(std::f32::consts::LOG2_E), f32x8::splat(ROUND))
        - f32x8::splat(ROUND);
    // x - r ln 2, with ln 2 split in two so that the product loses nothing.
    let f = r.mul_neg_add(f32x8::splat(0.693_359_4), x);
    let f = r.mul_neg_add(f32x8::splat(-2.121_944_4e-4), f);
    let mut p = f32x8::splat(1.0 / 5040.0);
    for c in [1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5] {
        p = p.mul_add(f, f32x8::splat(c));
    }
    let e_f = p.mul_add(f * f, f) + f32x8::ONE;
    // 2^r: r + 127 + 2^23 holds r + 127 in its low mantissa bits; shifted, they are the exponent.
    let two_r: f32x8 = cast(cast::<_, i32x8>(r + f32x8::splat(127.0 + 8_388_608.0)) << 23);
    e_f * two_r
}

#[cfg(test)]
mod tests {
    /// The GELU's backward kernel against candle's autograd through its exact-erf GELU, over
    /// the range where the derivative is neither 0 nor 1 in float32, with a random upstream
    /// gradient: within 1e-5 of the largest gradient.
    #[test]
    fn gelu_grad_matches_candles_backward() -> candle_core::Result<()> {
        use candle_core::{Device, Tensor, Var};
        let n = 60_001;
        let xs: Vec<f32> = (0..n).map(|i| -9.0 + i as f32 * 3e-4).collect();
        let dy: Vec<f32> = (0..n)
            .map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0)
            .collect();
        let x = Var::from_vec(xs.clone(), n, &Device::Cpu)?;
        let up = Tensor::from_vec(dy.clone(), n, &Device::Cpu)?;
        let grads = (x.as_tensor().gelu_erf()? * &up)?.sum_all()?.backward()?;
        let reference: Vec<f32> = grads.get(&x).expect("a gradient").to_vec1()?;
        let mut ours = dy;
        super::gelu_grad_in_place(&mut ours, &xs);
        let scale = reference.iter().fold(0f32, |m, v| m.max(v.abs()));
        let worst = ours
            .iter()
            .zip(&reference)
            .fold(0f32, |m, (a, b)| m.max((a - b).abs()));
        assert!(
            worst / scale < 1e-5,
            "largest difference {worst:e} of {scale}"
        );
        Ok(())
    }

    /// Both GELU kernels (the one this CPU dispatches to, and the SSE2 one) against the erf of
    /// the platform's libm, over the range where GELU is neither 0 nor x in float32, every lane
    /// position and the tail included, with and without a bias.
    #[test]
    fn gelu_matches_the_exact_erf_form() {
        let xs: Vec<f32> = (0..200_003).map(|i| -12.0 + i as f32 * 1.2e-4).collect();
        let bias: Vec<f32> = (0..200_003).map(|i| (i % 5) as f32 * 0.25 - 0.5).collect();
        type Kernel = fn(&mut [f32], Option<&[f32]>);
        let kernels: [(&str, Kernel); 2] = [
            ("dispatched", super::gelu_row),
            ("sse2", super::gelu_row_sse2),
        ];
        for (name, kernel) in kernels {
            for b in [None, Some(&bias[..])] {
                let mut ys = xs.clone();
                kernel(&mut ys, b);
                let worst = (0..xs.len())
                    .map(|i| {
                        let x = xs[i] as f64 + b.map_or(0.0, |b| b[i] as f64);
                        let exact = 0.5 * x * (1.0 + libm::erf(x / std::f64::consts::SQRT_2));
                        (ys[i] as f64 - exact).abs()
                    })
                    .fold(0.0, f64::max);
                assert!(worst < 1e-6, "{name}: worst abs error {worst:e}");
            }
            let mut nan = [f32::NAN, 1.0];
            kernel(&mut nan, None);
            assert!(
                nan[0].is_nan() && (nan[1] - 0.841_344_7).abs() < 1e-6,
                "{name}: {nan:?}"
            );
        }
        let mut whole = xs.clone();
        super::bias_gelu_in_place(&mut whole, None);
        let mut rowwise = xs.clone();
        super::gelu_row(&mut rowwise, None);
        assert_eq!(whole, rowwise);
    }

    /// Both softmax kernels give rows that sum to 1 and agree with a softmax in f64, on rows of
    /// the attention's length (197: 24 lanes of 8 and a tail of 5).
    #[test]
    fn softmax_kernels_match_f64() {
        let t = 197;
        let scores: Vec<f32> = (0..t * 9)
            .map(|i| ((i * 7919) % 1000) as f32 / 40.0 - 12.0)
            .collect();
        let mut dispatched = scores.clone();
        super::softmax_rows_in_place(&mut dispatched, t);
        let mut sse2 = scores.clone();
        sse2.chunks_exact_mut(t).for_each(super::softmax_row_sse2);
        for (name, got) in [("dispatched", &dispatched), ("sse2", &sse2)] {
            for (row, out) in scores.chunks(t).zip(got.chunks(t)) {
                let max = row.iter().fold(f64::NEG_INFINITY, |m, &v| m.max(v as f64));
                let sum: f64 = row.iter().map(|&v| (v as f64 - max).exp()).sum();
                for (&v, &o) in row.iter().zip(out) {
                    let want = (v as f64 - max).exp() / sum;
                    assert!(
                        (o as f64 - want).abs() < 1e-7 + 1e-6 * want,
                        "{name}: {o} vs {want}"
                    );
                }
            }
        }
    }

    /// The per-value exp (the AVX2 kernels' lanes) against libm's, as the test below does for
    /// the SSE2 lanes.
    #[test]
    fn exp_lane_matches_libm() {
        let worst = (0..=100_000)
            .map(|i| -87.0 * i as f32 / 100_000.0)
            .map(|x| (super::exp_lane(x) as f64 / (x as f64).exp() - 1.0).abs())
            .fold(0.0, f64::max);
        assert!(worst < 2e-7, "worst relative error {worst:e}");
        assert_eq!(super::exp_lane(0.0), 1.0);
    }

    /// The vectorised exp against libm's, relative, over the whole range it serves.
    #[test]
    fn exp_nonpositive_matches_libm() {
        use wide::f32x8;
        let xs: Vec<f32> = (0..=100_000)
            .map(|i| -87.0 * i as f32 / 100_000.0)
            .collect();
        let worst = xs
            .chunks(8)
            .flat_map(|c| {
                let mut a = [0f32; 8];
                a[..c.len()].copy_from_slice(c);
                let y = super::exp_nonpositive(f32x8::from(a)).to_array();
                (0..c.len()).map(move |i| ((y[i] as f64) / (a[i] as f64).exp() - 1.0).abs())
            })
            .fold(0.0, f64::max);
        assert!(worst < 2e-7, "worst relative error {worst:e}");
        assert_eq!(super::exp_nonpositive(f32x8::ZERO).to_array(), [1.0; 8]);
    }

    /// The host LayerNorm against the same formula in f64, on rows of a ViT's width whose mean
    /// is large against their spread: there a one-pass variance (E[x^2] - mean^2, candle-nn's
    /// CPU LayerNorm) is off by 1e-3, the two-pass one torch uses is not.
    #[test]
    fn layer_norm_rows_is_two_pass_exact() {
        let (rows, c) = (37, 768);
        let mut seed = 1u64;
        let mut uniform = move || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5
        };
        let xs: Vec<f32> = (0..rows * c).map(|_| 30.0 + 4.0 * uniform()).collect();
        let w: Vec<f32> = (0..c).map(|_| 1.0 + 0.4 * uniform()).collect();
        let b: Vec<f32> = (0..c).map(|_| 0.4 * uniform()).collect();
        let mut got = vec![0f32; rows * c];
        super::layer_norm_rows(&xs, &mut got, &w, &b, 1e-6);
        let mut worst = 0f64;
        for (r, o) in xs.chunks(c).zip(got.chunks(c)) {
            let mean = r.iter().map(|&v| v as f64).sum::<f64>() / c as f64;
            let var = r.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / c as f64;
            for i in 0..c {
                let want = (r[i] as f64 - mean) / (var + 1e-6).sqrt() * w[i] as f64 + b[i] as f64;
                worst = worst.max((o[i] as f64 - want).abs());
            }
        }
        assert!(worst < 2e-5, "layer norm off by {worst:e}");
    }

    /// The strided per-head attention equals the head-split one of candle's ops (the CUDA path).
    #[test]
    fn attention_equals_candles_head_split_ops() -> candle_core::Result<()> {
        use candle_core::{Device, Tensor};
        let (n, t, h, hd) = (2, 7, 3, 4);
        let qkv = Tensor::randn(0f32, 1.0, (n, t, 3 * h * hd), &Device::Cpu)?;
        let mut fast = vec![0f32; n * t * h * hd];
        super::attention_into(&qkv.flatten_all()?.to_vec1()?, (n, t, h, hd), &mut fast);
        let parts = qkv.reshape((n, t, 3, h, hd))?.permute((2, 0, 3, 1, 4))?;
        let q = (parts.get(0)?.contiguous()? * (hd as f64).powf(-0.5))?;
        let k = parts.get(1)?.contiguous()?;
        let v = parts.get(2)?.contiguous()?;
        let att = candle_nn::ops::softmax_last_dim(&q.matmul(&k.t()?.contiguous()?)?)?;
        let want: Vec<f32> = att.matmul(&v)?.transpose(1, 2)?.flatten_all()?.to_vec1()?;
        assert_eq!(fast.len(), want.len());
        let worst = fast
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        assert!(worst < 1e-6, "attention off by {worst}");
        Ok(())
    }
}
