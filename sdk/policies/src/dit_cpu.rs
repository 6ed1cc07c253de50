//! One training step of the DiT on the CPU with its backward pass written out: the forward
//! pass keeps what the backward pass needs, and the backward pass writes each weight's
//! gradient once, into its own buffer.
//!
//! Through candle's autograd the same step spent most of its time outside the matrix
//! products: every op allocated its output, every gradient was added into a zeroed buffer,
//! and candle's element-wise kernels run on one thread (BENCHMARKS.md, "DiT training step").
//! The layers are [`crate::fused`]'s. The step is the same as [`crate::DitPolicy`]'s
//! differentiable forward pass, op for op and with its dropout masks drawn in the same order
//! from the same generator; `tests/dit_cpu.rs` checks the loss and every gradient against
//! candle's autograd.

use crate::dit_config::DitConfig;
use crate::fused::{self as f, linear, linear_bwd};
use crate::nn::Params;
use crate::{PolicyError, Result, Rng};
use candle_core::{Layout, Storage, Tensor};
use std::collections::HashMap;
use std::sync::RwLockReadGuard;

/// The weights of a policy as float slices, read-locked for the step.
struct Weights<'a> {
    map: HashMap<&'a str, &'a [f32]>,
}

impl Weights<'_> {
    fn get(&self, name: &str) -> &[f32] {
        // Every name asked for comes from the spec list the weights were checked against.
        self.map[name]
    }
}

/// The floats of a read-locked tensor, which must be a contiguous `f32` CPU tensor.
fn floats<'a>(g: &'a (RwLockReadGuard<'_, Storage>, &Layout)) -> Result<&'a [f32]> {
    let (a, b) = g.1.contiguous_offsets().ok_or_else(|| {
        PolicyError::BadInput("DiT training step: a tensor is not contiguous".into())
    })?;
    match &*g.0 {
        Storage::Cpu(c) => Ok(&c.as_slice::<f32>()?[a..b]),
        _ => Err(PolicyError::BadInput(
            "DiT training step: a tensor is not on the CPU".into(),
        )),
    }
}

/// How a branch's output `(k, stream, output)` joins the residual stream.
type Residual<'a> = dyn Fn(usize, &mut [f32], &[f32]) + 'a;

/// Gradients by parameter name.
type Grads = HashMap<String, Vec<f32>>;

/// The backward pass of the linear layer `name` (`rows x inp -> out`): its weight and bias
/// gradients go into `grads`; returns the input's gradient when `want_dx`.
fn lin_bwd(
    wt: &Weights,
    grads: &mut Grads,
    name: &str,
    (rows, inp, out): (usize, usize, usize),
    (dy, x): (&[f32], &[f32]),
    want_dx: bool,
) -> Option<Vec<f32>> {
    let (mut dw, mut db) = (vec![0f32; out * inp], vec![0f32; out]);
    let w = wt.get(&format!("{name}.weight"));
    let dx = linear_bwd(dy, x, w, (rows, inp, out), (&mut dw, &mut db), want_dx);
    grads.insert(format!("{name}.weight"), dw);
    grads.insert(format!("{name}.bias"), db);
    dx
}

/// What one encoder or decoder block's forward pass keeps for its backward pass.
#[derive(Default)]
struct Block {
    /// LayerNorm outputs and inverse deviations before attention and before the feed-forward.
    n1: Vec<f32>,
    inv1: Vec<f32>,
    n2: Vec<f32>,
    inv2: Vec<f32>,
    /// The inputs of the attention and feed-forward branches (after the affine or adaLN step).
    u1: Vec<f32>,
    u2: Vec<f32>,
    qkv: Vec<f32>,
    y: Vec<f32>,
    /// The attention branch's output after dropout (what the gate multiplies).
    a: Vec<f32>,
    /// The feed-forward's hidden layer before GELU, and after GELU and dropout.
    h1: Vec<f32>,
    g: Vec<f32>,
    /// The feed-forward branch's output after dropout.
    fo: Vec<f32>,
    masks: [Vec<f32>; 3],
    /// Decoder only: the conditioning input before SiLU, after it, and the modulation rows
    /// (shift 1, scale 1, shift 2, scale 2, gate 1, gate 2; `[B, D]` each).
    cin: Vec<f32>,
    c: Vec<f32>,
    rows: [Vec<f32>; 6],
}

/// Columns `k * d .. (k + 1) * d` of each row of a `[b, n * d]` matrix, as `[b, d]`.
fn column_block(m: &[f32], b: usize, n: usize, d: usize, k: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(b * d);
    for r in 0..b {
        out.extend_from_slice(&m[r * n * d + k * d..r * n * d + (k + 1) * d]);
    }
    out
}

/// The `[b, n * d]` matrix whose column block `k` is `parts[k]` (`[b, d]` each).
fn join_columns(parts: &[&[f32]], b: usize, d: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(b * d * parts.len());
    for r in 0..b {
        for p in parts {
            out.extend_from_slice(&p[r * d..(r + 1) * d]);
        }
    }
    out
}

/// The dropout multiplier for `n` values (empty: no dropout).
fn mask(rng: &mut Rng, n: usize, p: f32) -> Vec<f32> {
    if p > 0.0 {
        rng.dropout_values(n, p)
    } else {
        Vec::new()
    }
}

fn apply(x: &mut [f32], m: &[f32]) {
    if !m.is_empty() {
        f::mul_in_place(x, m);
    }
}

/// The loss and the gradient of every parameter (by name) of one denoising step: predict
/// `noise` from `noisy` `[B, chunk, action_dim]` at timesteps `t` given observation windows
/// `obs` `[B, obs_window, obs_dim]`, MSE; dropout masks drawn from `rng` with probability `p`.
pub fn loss_and_grads(
    cfg: &DitConfig,
    params: &Params,
    (obs, noisy, noise): (&Tensor, &Tensor, &Tensor),
    t: &[usize],
    rng: &mut Rng,
    p: f32,
) -> Result<(f32, HashMap<String, Vec<f32>>)> {
    let tensors: Vec<(String, Tensor)> = params
        .specs()
        .iter()
        .map(|s| (s.name.clone(), params.get(&s.name)))
        .collect();
    let inputs = [obs.contiguous()?, noisy.contiguous()?, noise.contiguous()?];
    let guards: Vec<_> = tensors
        .iter()
        .map(|(_, t)| t.storage_and_layout())
        .collect();
    let in_guards: Vec<_> = inputs.iter().map(|t| t.storage_and_layout()).collect();
    let mut map = HashMap::new();
    for ((name, _), g) in tensors.iter().zip(&guards) {
        map.insert(name.as_str(), floats(g)?);
    }
    let w = Weights { map };
    let (obs, noisy, noise) = (
        floats(&in_guards[0])?,
        floats(&in_guards[1])?,
        floats(&in_guards[2])?,
    );
    Ok(Step::new(cfg, t.len()).run(&w, (obs, noisy, noise), t, rng, p))
}

/// The sizes of one step.
struct Step {
    b: usize,
    w: usize,
    c: usize,
    d: usize,
    h: usize,
    ff: usize,
    blocks: usize,
    obs: usize,
    act: usize,
    td: usize,
}

impl Step {
    fn new(cfg: &DitConfig, b: usize) -> Step {
        Step {
            b,
            w: cfg.obs_window,
            c: cfg.chunk,
            d: cfg.hidden,
            h: cfg.heads,
            ff: cfg.ff,
            blocks: cfg.blocks,
            obs: cfg.obs_dim,
            act: cfg.action_dim,
            td: cfg.time_dim,
        }
    }

    /// One block's attention then feed-forward branch on `x` (`rows` tokens, `t` per batch
    /// element), forward. `pre` gives each branch's input from its LayerNorm output (the
    /// encoder's affine step or the decoder's modulation); `post` adds a branch's output into
    /// the residual stream (plainly, or through the decoder's gate).
    #[allow(clippy::too_many_arguments)]
    fn block_fwd(
        &self,
        wt: &Weights,
        p: &str,
        x: &mut [f32],
        t: usize,
        blk: &mut Block,
        rng: &mut Rng,
        drop_p: f32,
        pre: &dyn Fn(usize, &[f32]) -> Vec<f32>,
        post: &Residual,
    ) {
        let (d, ff, hd) = (self.d, self.ff, self.d / self.h);
        let rows = x.len() / d;
        let nb = rows / t;
        let (n1, inv1) = f::layer_norm(x, d);
        let u1 = pre(0, &n1);
        let qkv = linear(
            &u1,
            wt.get(&format!("{p}.attn.qkv.weight")),
            wt.get(&format!("{p}.attn.qkv.bias")),
            (rows, d, 3 * d),
        );
        let y = f::attention(&qkv, (nb, t, self.h, hd));
        let mut a = linear(
            &y,
            wt.get(&format!("{p}.attn.out.weight")),
            wt.get(&format!("{p}.attn.out.bias")),
            (rows, d, d),
        );
        let m0 = mask(rng, rows * d, drop_p);
        apply(&mut a, &m0);
        post(0, x, &a);
        let (n2, inv2) = f::layer_norm(x, d);
        let u2 = pre(1, &n2);
        let h1 = linear(
            &u2,
            wt.get(&format!("{p}.ff.fc1.weight")),
            wt.get(&format!("{p}.ff.fc1.bias")),
            (rows, d, ff),
        );
        let mut g = h1.clone();
        dexforge_kernels::bias_gelu_in_place(&mut g, None);
        let m1 = mask(rng, rows * ff, drop_p);
        apply(&mut g, &m1);
        let mut fo = linear(
            &g,
            wt.get(&format!("{p}.ff.fc2.weight")),
            wt.get(&format!("{p}.ff.fc2.bias")),
            (rows, ff, d),
        );
        let m2 = mask(rng, rows * d, drop_p);
        apply(&mut fo, &m2);
        post(1, x, &fo);
        blk.n1 = n1;
        blk.inv1 = inv1;
        blk.n2 = n2;
        blk.inv2 = inv2;
        blk.u1 = u1;
        blk.u2 = u2;
        blk.qkv = qkv;
        blk.y = y;
        blk.a = a;
        blk.h1 = h1;
        blk.g = g;
        blk.fo = fo;
        blk.masks = [m0, m1, m2];
    }

    /// The backward pass of [`Step::block_fwd`]: `dx` (the gradient of the block's output)
    /// becomes that of its input. `post_bwd(k, dx)` gives the gradient of branch `k`'s output
    /// from the residual stream's; `pre_bwd(k, du, dx)` adds the gradient of the branch input
    /// into the LayerNorm output's, which it returns.
    #[allow(clippy::too_many_arguments)]
    fn block_bwd(
        &self,
        wt: &Weights,
        p: &str,
        dx: &mut [f32],
        t: usize,
        blk: &Block,
        grads: &mut Grads,
        post_bwd: &mut dyn FnMut(usize, &[f32]) -> Vec<f32>,
        pre_bwd: &mut dyn FnMut(usize, &[f32]) -> Vec<f32>,
    ) {
        let (d, ff, hd) = (self.d, self.ff, self.d / self.h);
        let rows = dx.len() / d;
        let nb = rows / t;
        // Feed-forward branch.
        let mut dfo = post_bwd(1, dx);
        apply(&mut dfo, &blk.masks[2]);
        let mut put = |name: &str, out: usize, inp: usize, dy: &[f32], x: &[f32], want: bool| {
            lin_bwd(wt, grads, name, (rows, inp, out), (dy, x), want)
        };
        let mut dg = put(&format!("{p}.ff.fc2"), d, ff, &dfo, &blk.g, true).expect("asked");
        apply(&mut dg, &blk.masks[1]);
        dexforge_kernels::gelu_grad_in_place(&mut dg, &blk.h1);
        let du2 = put(&format!("{p}.ff.fc1"), ff, d, &dg, &blk.u2, true).expect("asked");
        let dn2 = pre_bwd(1, &du2);
        f::layer_norm_bwd(&dn2, &blk.n2, &blk.inv2, d, dx);
        // Attention branch.
        let mut da = post_bwd(0, dx);
        apply(&mut da, &blk.masks[0]);
        let dy = put(&format!("{p}.attn.out"), d, d, &da, &blk.y, true).expect("asked");
        let dqkv = f::attention_bwd(&dy, &blk.qkv, (nb, t, self.h, hd));
        let du1 = put(&format!("{p}.attn.qkv"), 3 * d, d, &dqkv, &blk.u1, true).expect("asked");
        let dn1 = pre_bwd(0, &du1);
        f::layer_norm_bwd(&dn1, &blk.n1, &blk.inv1, d, dx);
    }

    fn run(
        &self,
        wt: &Weights,
        (obs, noisy, noise): (&[f32], &[f32], &[f32]),
        t: &[usize],
        rng: &mut Rng,
        p: f32,
    ) -> (f32, Grads) {
        let Step {
            b,
            w,
            c,
            d,
            blocks,
            obs: od,
            act,
            td,
            ..
        } = *self;
        let mut grads = Grads::new();
        // Encoder, forward.
        let mut x = linear(
            obs,
            wt.get("obs_proj.weight"),
            wt.get("obs_proj.bias"),
            (b * w, od, d),
        );
        let pos = wt.get("obs_pos");
        x.chunks_exact_mut(w * d)
            .for_each(|r| f::add_in_place(r, pos));
        let mut enc: Vec<Block> = (0..blocks).map(|_| Block::default()).collect();
        let mut conds = Vec::with_capacity(blocks);
        for (i, blk) in enc.iter_mut().enumerate() {
            let pfx = format!("enc.{i}");
            let ln = [
                wt.get(&format!("{pfx}.ln1.weight")),
                wt.get(&format!("{pfx}.ln2.weight")),
            ];
            let lb = [
                wt.get(&format!("{pfx}.ln1.bias")),
                wt.get(&format!("{pfx}.ln2.bias")),
            ];
            let pre = |k: usize, n: &[f32]| {
                let mut u = n.to_vec();
                for r in u.chunks_exact_mut(d) {
                    for j in 0..d {
                        r[j] = r[j] * ln[k][j] + lb[k][j];
                    }
                }
                u
            };
            let post = |_: usize, x: &mut [f32], a: &[f32]| f::add_in_place(x, a);
            self.block_fwd(wt, &pfx, &mut x, w, blk, rng, p, &pre, &post);
            // The block's condition: the mean over its tokens.
            let mut cond = vec![0f32; b * d];
            for (cr, xr) in cond.chunks_exact_mut(d).zip(x.chunks_exact(w * d)) {
                for tok in xr.chunks_exact(d) {
                    f::add_in_place(cr, tok);
                }
                cr.iter_mut().for_each(|v| *v /= w as f32);
            }
            conds.push(cond);
        }
        // Timestep embedding.
        let e = f::time_features(t, td);
        let t1 = linear(
            &e,
            wt.get("time.fc1.weight"),
            wt.get("time.fc1.bias"),
            (b, td, d),
        );
        let s1 = f::silu(&t1);
        let temb = linear(
            &s1,
            wt.get("time.fc2.weight"),
            wt.get("time.fc2.bias"),
            (b, d, d),
        );
        // Decoder, forward.
        let mut h = linear(
            noisy,
            wt.get("act_proj.weight"),
            wt.get("act_proj.bias"),
            (b * c, act, d),
        );
        let apos = wt.get("act_pos");
        h.chunks_exact_mut(c * d)
            .for_each(|r| f::add_in_place(r, apos));
        let mut dec: Vec<Block> = (0..blocks).map(|_| Block::default()).collect();
        for (i, blk) in dec.iter_mut().enumerate() {
            let pfx = format!("dec.{i}");
            let mut cin = temb.clone();
            f::add_in_place(&mut cin, &conds[i]);
            let cc = f::silu(&cin);
            let m = linear(
                &cc,
                wt.get(&format!("{pfx}.mod.weight")),
                wt.get(&format!("{pfx}.mod.bias")),
                (b, d, 4 * d),
            );
            let g = linear(
                &cc,
                wt.get(&format!("{pfx}.gate.weight")),
                wt.get(&format!("{pfx}.gate.bias")),
                (b, d, 2 * d),
            );
            let rows = [
                column_block(&m, b, 4, d, 0),
                column_block(&m, b, 4, d, 1),
                column_block(&m, b, 4, d, 2),
                column_block(&m, b, 4, d, 3),
                column_block(&g, b, 2, d, 0),
                column_block(&g, b, 2, d, 1),
            ];
            let pre = |k: usize, n: &[f32]| f::modulate(n, &rows[2 * k], &rows[2 * k + 1], (c, d));
            let post =
                |k: usize, x: &mut [f32], a: &[f32]| f::gated_add(x, a, &rows[4 + k], (c, d));
            self.block_fwd(wt, &pfx, &mut h, c, blk, rng, p, &pre, &post);
            blk.cin = cin;
            blk.c = cc;
            blk.rows = rows;
        }
        // Final layer and loss.
        let mut fin = temb.clone();
        f::add_in_place(&mut fin, &conds[blocks - 1]);
        let fc = f::silu(&fin);
        let fm = linear(
            &fc,
            wt.get("final.mod.weight"),
            wt.get("final.mod.bias"),
            (b, d, 2 * d),
        );
        let (fsh, fsc) = (column_block(&fm, b, 2, d, 0), column_block(&fm, b, 2, d, 1));
        let (fnorm, finv) = f::layer_norm(&h, d);
        let fu = f::modulate(&fnorm, &fsh, &fsc, (c, d));
        let out = linear(
            &fu,
            wt.get("final.out.weight"),
            wt.get("final.out.bias"),
            (b * c, d, act),
        );
        let n = out.len() as f32;
        let diff: Vec<f32> = out.iter().zip(noise).map(|(o, e)| o - e).collect();
        let loss = diff.iter().map(|v| v * v).sum::<f32>() / n;

        // Backward: the final layer.
        let dout: Vec<f32> = diff.iter().map(|v| 2.0 * v / n).collect();
        let put = |grads: &mut Grads,
                   name: &str,
                   dims: (usize, usize, usize),
                   dy: &[f32],
                   x: &[f32],
                   want: bool| lin_bwd(wt, grads, name, dims, (dy, x), want);
        let du = put(&mut grads, "final.out", (b * c, d, act), &dout, &fu, true).expect("asked");
        let (dn, dsh, dsc) = f::modulate_bwd(&du, &fnorm, &fsc, (c, d));
        let mut dh = vec![0f32; h.len()];
        f::layer_norm_bwd(&dn, &fnorm, &finv, d, &mut dh);
        let dfm = join_columns(&[&dsh, &dsc], b, d);
        let dfc = put(&mut grads, "final.mod", (b, d, 2 * d), &dfm, &fc, true).expect("asked");
        let dfin = f::silu_bwd(&dfc, &fin);
        let mut dtemb = dfin.clone();
        let mut dconds: Vec<Vec<f32>> = (0..blocks).map(|_| vec![0f32; b * d]).collect();
        f::add_in_place(&mut dconds[blocks - 1], &dfin);
        // The decoder's blocks.
        for (i, blk) in dec.iter().enumerate().rev() {
            let pfx = format!("dec.{i}");
            let mut drows: [Vec<f32>; 6] = Default::default();
            {
                let rows = &blk.rows;
                let branch = [&blk.a, &blk.fo];
                let mut post_bwd = |k: usize, dx: &[f32]| {
                    let (da, dg) = f::gated_add_bwd(dx, branch[k], &rows[4 + k], (c, d));
                    drows[4 + k] = dg;
                    da
                };
                let mut dmod: [Vec<f32>; 4] = Default::default();
                let norms = [&blk.n1, &blk.n2];
                let mut pre_bwd = |k: usize, du: &[f32]| {
                    let (dn, dsh, dsc) = f::modulate_bwd(du, norms[k], &rows[2 * k + 1], (c, d));
                    dmod[2 * k] = dsh;
                    dmod[2 * k + 1] = dsc;
                    dn
                };
                self.block_bwd(
                    wt,
                    &pfx,
                    &mut dh,
                    c,
                    blk,
                    &mut grads,
                    &mut post_bwd,
                    &mut pre_bwd,
                );
                for (k, v) in dmod.into_iter().enumerate() {
                    drows[k] = v;
                }
            }
            let dm = join_columns(&[&drows[0], &drows[1], &drows[2], &drows[3]], b, d);
            let dg = join_columns(&[&drows[4], &drows[5]], b, d);
            let mut dcc = put(
                &mut grads,
                &format!("{pfx}.mod"),
                (b, d, 4 * d),
                &dm,
                &blk.c,
                true,
            )
            .expect("asked");
            let dcg = put(
                &mut grads,
                &format!("{pfx}.gate"),
                (b, d, 2 * d),
                &dg,
                &blk.c,
                true,
            )
            .expect("asked");
            f::add_in_place(&mut dcc, &dcg);
            let dcin = f::silu_bwd(&dcc, &blk.cin);
            f::add_in_place(&mut dtemb, &dcin);
            f::add_in_place(&mut dconds[i], &dcin);
        }
        // Action projection and position embedding.
        let mut dapos = vec![0f32; c * d];
        dh.chunks_exact(c * d)
            .for_each(|r| f::add_in_place(&mut dapos, r));
        grads.insert("act_pos".into(), dapos);
        put(&mut grads, "act_proj", (b * c, act, d), &dh, noisy, false);
        // Timestep embedding.
        let ds1 = put(&mut grads, "time.fc2", (b, d, d), &dtemb, &s1, true).expect("asked");
        let dt1 = f::silu_bwd(&ds1, &t1);
        put(&mut grads, "time.fc1", (b, td, d), &dt1, &e, false);
        // The encoder's blocks, each condition's gradient entering after its block.
        let mut dx = vec![0f32; b * w * d];
        for (i, blk) in enc.iter().enumerate().rev() {
            let pfx = format!("enc.{i}");
            for (dr, dcr) in dx.chunks_exact_mut(w * d).zip(dconds[i].chunks_exact(d)) {
                for tok in dr.chunks_exact_mut(d) {
                    tok.iter_mut()
                        .zip(dcr)
                        .for_each(|(g, c)| *g += c / w as f32);
                }
            }
            let ln = [
                wt.get(&format!("{pfx}.ln1.weight")),
                wt.get(&format!("{pfx}.ln2.weight")),
            ];
            let norms = [&blk.n1, &blk.n2];
            let mut dln: [(Vec<f32>, Vec<f32>); 2] = Default::default();
            {
                let mut post_bwd = |_: usize, dx: &[f32]| dx.to_vec();
                let mut pre_bwd = |k: usize, du: &[f32]| {
                    // u = n w + b: dw = sum over rows of du n, db = sum of du, dn = du w.
                    let (mut dw, mut db) = (vec![0f32; d], vec![0f32; d]);
                    let mut dn = du.to_vec();
                    for (r, nr) in dn.chunks_exact_mut(d).zip(norms[k].chunks_exact(d)) {
                        for j in 0..d {
                            dw[j] += r[j] * nr[j];
                            db[j] += r[j];
                            r[j] *= ln[k][j];
                        }
                    }
                    dln[k] = (dw, db);
                    dn
                };
                self.block_bwd(
                    wt,
                    &pfx,
                    &mut dx,
                    w,
                    blk,
                    &mut grads,
                    &mut post_bwd,
                    &mut pre_bwd,
                );
            }
            for (k, (dw, db)) in dln.into_iter().enumerate() {
                grads.insert(format!("{pfx}.ln{}.weight", k + 1), dw);
                grads.insert(format!("{pfx}.ln{}.bias", k + 1), db);
            }
        }
        let mut dopos = vec![0f32; w * d];
        dx.chunks_exact(w * d)
            .for_each(|r| f::add_in_place(&mut dopos, r));
        grads.insert("obs_pos".into(), dopos);
        put(&mut grads, "obs_proj", (b * w, od, d), &dx, obs, false);
        (loss, grads)
    }
}
