//! The DiT's layers on row-major float slices, each forward pass with its backward pass, for
//! the CPU training step ([`crate::dit_cpu`]).
//!
//! Each layer is one pass (or one GEMM) over its rows, in parallel where it is more than a few
//! rows: a linear layer is one product forward and two backward (gemm's AVX-512 kernels or
//! OpenBLAS, [`Kernels::ByCpu`]); LayerNorm, the adaLN modulation, the gated residual and GELU
//! are one pass each; attention reads q, k and v where the projection wrote them. Gradients
//! of weights are written, not added: in the DiT every weight is used once per step.

use dexforge_kernels::{Kernels, Stored, gemm_into, lane_sum};
use rayon::prelude::*;

/// The sinusoidal embedding `[t.len(), time_dim]` of diffusion timesteps (cos then sin).
pub fn time_features(t: &[usize], time_dim: usize) -> Vec<f32> {
    let half = time_dim / 2;
    let mut v = Vec::with_capacity(t.len() * time_dim);
    for &ti in t {
        let f = |k: usize| (ti as f32) * (-(10000f32.ln()) * k as f32 / half as f32).exp();
        v.extend((0..half).map(|k| f(k).cos()));
        v.extend((0..half).map(|k| f(k).sin()));
    }
    v
}

/// True for the CPU, where the DiT trains through [`crate::dit_cpu`].
pub fn on_cpu(device: &candle_core::Device) -> bool {
    matches!(device, candle_core::Device::Cpu)
}

/// Rows per parallel task of the element-wise passes.
const ROWS: usize = 16;

/// `x @ w^T + b` for `rows` rows of `inp` values; `w` is `[out, inp]` (torch's `nn.Linear`).
pub fn linear(
    x: &[f32],
    w: &[f32],
    b: &[f32],
    (rows, inp, out): (usize, usize, usize),
) -> Vec<f32> {
    // The bias first, then the product added to it (torch's addmm).
    let mut y: Vec<f32> = Vec::with_capacity(rows * out);
    for _ in 0..rows {
        y.extend_from_slice(b);
    }
    gemm_into(
        &mut y,
        (x, Stored::AsIs),
        (w, Stored::Transposed),
        (rows, inp, out),
        true,
        Kernels::ByCpu,
    );
    y
}

/// The backward pass of [`linear`]: writes `dw = dy^T x` and `db` (the column sums of `dy`),
/// and returns `dx = dy w` when `want_dx`.
pub fn linear_bwd(
    dy: &[f32],
    x: &[f32],
    w: &[f32],
    (rows, inp, out): (usize, usize, usize),
    (dw, db): (&mut [f32], &mut [f32]),
    want_dx: bool,
) -> Option<Vec<f32>> {
    gemm_into(
        dw,
        (dy, Stored::Transposed),
        (x, Stored::AsIs),
        (out, rows, inp),
        false,
        Kernels::ByCpu,
    );
    db.fill(0.0);
    for r in dy.chunks_exact(out) {
        db.iter_mut().zip(r).for_each(|(s, v)| *s += v);
    }
    want_dx.then(|| {
        let mut dx = vec![0f32; rows * inp];
        gemm_into(
            &mut dx,
            (dy, Stored::AsIs),
            (w, Stored::AsIs),
            (rows, out, inp),
            false,
            Kernels::ByCpu,
        );
        dx
    })
}

/// LayerNorm without an affine part over rows of `d` (eps 1e-5, torch's default): the
/// normalised rows and each row's `1 / sqrt(var + eps)`.
pub fn layer_norm(x: &[f32], d: usize) -> (Vec<f32>, Vec<f32>) {
    let mut y = vec![0f32; x.len()];
    let mut inv = vec![0f32; x.len() / d];
    y.par_chunks_mut(d * ROWS)
        .zip(x.par_chunks(d * ROWS))
        .zip(inv.par_chunks_mut(ROWS))
        .for_each(|((y, x), inv)| {
            for ((y, r), inv) in y.chunks_exact_mut(d).zip(x.chunks_exact(d)).zip(inv) {
                let n = d as f32;
                let mean = lane_sum(r.iter().copied()) / n;
                let var = lane_sum(r.iter().map(|v| (v - mean) * (v - mean))) / n;
                *inv = 1.0 / (var + 1e-5).sqrt();
                y.iter_mut()
                    .zip(r)
                    .for_each(|(y, &v)| *y = (v - mean) * *inv);
            }
        });
    (y, inv)
}

/// The backward pass of [`layer_norm`] from `dxhat`, added into `dx`:
/// `dx += inv (dxhat - mean(dxhat) - xhat mean(dxhat xhat))`.
pub fn layer_norm_bwd(dxhat: &[f32], xhat: &[f32], inv: &[f32], d: usize, dx: &mut [f32]) {
    dx.par_chunks_mut(d * ROWS)
        .zip(dxhat.par_chunks(d * ROWS).zip(xhat.par_chunks(d * ROWS)))
        .zip(inv.par_chunks(ROWS))
        .for_each(|((dx, (g, xh)), inv)| {
            for (((dx, g), xh), &inv) in dx
                .chunks_exact_mut(d)
                .zip(g.chunks_exact(d))
                .zip(xh.chunks_exact(d))
                .zip(inv)
            {
                let n = d as f32;
                let mg = lane_sum(g.iter().copied()) / n;
                let mgx = lane_sum(g.iter().zip(xh).map(|(g, x)| g * x)) / n;
                for ((o, &g), &xh) in dx.iter_mut().zip(g).zip(xh) {
                    *o += inv * (g - mg - xh * mgx);
                }
            }
        });
}

/// `x (1 + scale) + shift` with `x` `[B, T, D]` and `shift`, `scale` `[B, D]`.
pub fn modulate(x: &[f32], shift: &[f32], scale: &[f32], (t, d): (usize, usize)) -> Vec<f32> {
    let mut y = vec![0f32; x.len()];
    y.par_chunks_mut(t * d)
        .zip(x.par_chunks(t * d))
        .zip(shift.par_chunks(d).zip(scale.par_chunks(d)))
        .for_each(|((y, x), (sh, sc))| {
            for (y, x) in y.chunks_exact_mut(d).zip(x.chunks_exact(d)) {
                for j in 0..d {
                    y[j] = x[j] * (sc[j] + 1.0) + sh[j];
                }
            }
        });
    y
}

/// The backward pass of [`modulate`]: `(dx, dshift, dscale)`.
pub fn modulate_bwd(
    dy: &[f32],
    x: &[f32],
    scale: &[f32],
    (t, d): (usize, usize),
) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
    let mut dx = vec![0f32; x.len()];
    let b = x.len() / (t * d);
    let (mut dsh, mut dsc) = (vec![0f32; b * d], vec![0f32; b * d]);
    dx.par_chunks_mut(t * d)
        .zip(dy.par_chunks(t * d).zip(x.par_chunks(t * d)))
        .zip(scale.par_chunks(d))
        .zip(dsh.par_chunks_mut(d).zip(dsc.par_chunks_mut(d)))
        .for_each(|(((dx, (dy, x)), sc), (dsh, dsc))| {
            for ((dx, dy), x) in dx
                .chunks_exact_mut(d)
                .zip(dy.chunks_exact(d))
                .zip(x.chunks_exact(d))
            {
                for j in 0..d {
                    dx[j] = dy[j] * (sc[j] + 1.0);
                    dsh[j] += dy[j];
                    dsc[j] += dy[j] * x[j];
                }
            }
        });
    (dx, dsh, dsc)
}

/// `h += a gate` in place, `h`, `a` `[B, T, D]`, `gate` `[B, D]`.
pub fn gated_add(h: &mut [f32], a: &[f32], gate: &[f32], (t, d): (usize, usize)) {
    h.par_chunks_mut(t * d)
        .zip(a.par_chunks(t * d))
        .zip(gate.par_chunks(d))
        .for_each(|((h, a), g)| {
            for (h, a) in h.chunks_exact_mut(d).zip(a.chunks_exact(d)) {
                for j in 0..d {
                    h[j] += a[j] * g[j];
                }
            }
        });
}

/// The backward pass of [`gated_add`] for `a` and `gate`: `(da, dgate)`.
pub fn gated_add_bwd(
    dy: &[f32],
    a: &[f32],
    gate: &[f32],
    (t, d): (usize, usize),
) -> (Vec<f32>, Vec<f32>) {
    let mut da = vec![0f32; a.len()];
    let mut dg = vec![0f32; gate.len()];
    da.par_chunks_mut(t * d)
        .zip(dy.par_chunks(t * d).zip(a.par_chunks(t * d)))
        .zip(gate.par_chunks(d).zip(dg.par_chunks_mut(d)))
        .for_each(|((da, (dy, a)), (g, dg))| {
            for ((da, dy), a) in da
                .chunks_exact_mut(d)
                .zip(dy.chunks_exact(d))
                .zip(a.chunks_exact(d))
            {
                for j in 0..d {
                    da[j] = dy[j] * g[j];
                    dg[j] += dy[j] * a[j];
                }
            }
        });
    (da, dg)
}

/// `x * mask` in place (dropout with a multiplier of 0 or `1 / (1 - p)` per value).
pub fn mul_in_place(x: &mut [f32], mask: &[f32]) {
    x.par_chunks_mut(1 << 14)
        .zip(mask.par_chunks(1 << 14))
        .for_each(|(x, m)| x.iter_mut().zip(m).for_each(|(x, m)| *x *= m));
}

/// `x += y` in place.
pub fn add_in_place(x: &mut [f32], y: &[f32]) {
    x.par_chunks_mut(1 << 14)
        .zip(y.par_chunks(1 << 14))
        .for_each(|(x, y)| x.iter_mut().zip(y).for_each(|(x, y)| *x += y));
}

/// SiLU, `x / (1 + e^-x)` (candle's formula).
pub fn silu(x: &[f32]) -> Vec<f32> {
    x.iter().map(|&v| v / (1.0 + (-v).exp())).collect()
}

/// The backward pass of [`silu`]: `dy sigma(x) (1 + x (1 - sigma(x)))`.
pub fn silu_bwd(dy: &[f32], x: &[f32]) -> Vec<f32> {
    dy.iter()
        .zip(x)
        .map(|(&g, &v)| {
            let s = 1.0 / (1.0 + (-v).exp());
            g * s * (1.0 + v * (1.0 - s))
        })
        .collect()
}

/// Multi-head self-attention `softmax(q k^T / sqrt(hd)) v` from a qkv projection's output
/// `[B, T, 3 D]` (laid out `(B, T, 3, heads, hd)`), into `[B, T, D]`, heads side by side.
pub fn attention(qkv: &[f32], (b, t, heads, hd): (usize, usize, usize, usize)) -> Vec<f32> {
    let mut y = vec![0f32; b * t * heads * hd];
    dexforge_kernels::attention_into(qkv, (b, t, heads, hd), &mut y);
    y
}

/// `softmax(q k^T scale)` of one head: `q`, `k` hold `t` rows `stride` apart, `hd` values each.
fn head_probs(q: &[f32], k: &[f32], t: usize, hd: usize, stride: usize, scale: f32) -> Vec<f32> {
    let mut p = vec![0f32; t * t];
    for i in 0..t {
        let qi = &q[i * stride..i * stride + hd];
        for j in 0..t {
            let kj = &k[j * stride..j * stride + hd];
            p[i * t + j] = qi.iter().zip(kj).map(|(a, b)| a * b).sum::<f32>() * scale;
        }
    }
    dexforge_kernels::softmax_rows_in_place(&mut p, t);
    p
}

/// The backward pass of [`attention`]: the gradient of `qkv` (the probabilities recomputed
/// per head: at the DiT's 2 and 10 tokens they are cheaper to redo than to keep).
pub fn attention_bwd(
    dy: &[f32],
    qkv: &[f32],
    (b, t, h, hd): (usize, usize, usize, usize),
) -> Vec<f32> {
    let c = h * hd;
    let scale = (hd as f32).powf(-0.5);
    // One task per (batch element, head); each returns its dq, dk, dv (t x hd each).
    let per: Vec<_> = (0..b * h)
        .into_par_iter()
        .map(|task| {
            let (n, head) = (task / h, task % h);
            let base = n * t * 3 * c + head * hd;
            let (q, k, v) = (&qkv[base..], &qkv[base + c..], &qkv[base + 2 * c..]);
            let g = &dy[n * t * c + head * hd..];
            let p = head_probs(q, k, t, hd, 3 * c, scale);
            let (mut dq, mut dk, mut dv) =
                (vec![0f32; t * hd], vec![0f32; t * hd], vec![0f32; t * hd]);
            // dv = p^T dy; dp = dy v^T; ds = p (dp - rowsum(dp p)) scale.
            let mut ds = vec![0f32; t * t];
            for i in 0..t {
                let gi = &g[i * c..i * c + hd];
                for j in 0..t {
                    let pij = p[i * t + j];
                    let vj = &v[j * 3 * c..j * 3 * c + hd];
                    dv[j * hd..(j + 1) * hd]
                        .iter_mut()
                        .zip(gi)
                        .for_each(|(d, g)| *d += pij * g);
                    ds[i * t + j] = gi.iter().zip(vj).map(|(a, b)| a * b).sum();
                }
                let dot: f32 = (0..t).map(|j| ds[i * t + j] * p[i * t + j]).sum();
                for j in 0..t {
                    ds[i * t + j] = p[i * t + j] * (ds[i * t + j] - dot) * scale;
                }
            }
            // dq = ds k; dk = ds^T q.
            for i in 0..t {
                let qi = &q[i * 3 * c..i * 3 * c + hd];
                for j in 0..t {
                    let s = ds[i * t + j];
                    let kj = &k[j * 3 * c..j * 3 * c + hd];
                    dq[i * hd..(i + 1) * hd]
                        .iter_mut()
                        .zip(kj)
                        .for_each(|(d, k)| *d += s * k);
                    dk[j * hd..(j + 1) * hd]
                        .iter_mut()
                        .zip(qi)
                        .for_each(|(d, q)| *d += s * q);
                }
            }
            (dq, dk, dv)
        })
        .collect();
    let mut dqkv = vec![0f32; b * t * 3 * c];
    for (task, (dq, dk, dv)) in per.into_iter().enumerate() {
        let (n, head) = (task / h, task % h);
        for i in 0..t {
            let at = (n * t + i) * 3 * c + head * hd;
            let src = i * hd..(i + 1) * hd;
            dqkv[at..at + hd].copy_from_slice(&dq[src.clone()]);
            dqkv[at + c..at + c + hd].copy_from_slice(&dk[src.clone()]);
            dqkv[at + 2 * c..at + 2 * c + hd].copy_from_slice(&dv[src]);
        }
    }
    dqkv
}
