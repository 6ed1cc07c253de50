//! Adam with decoupled weight decay, whose moment estimates can be saved and restored.
//!
//! The update is candle's `AdamW` step (bias-corrected moments, `eps` added to the root of the
//! second moment), which is torch's `Adam` when the weight decay is 0. It is written here
//! because candle's `AdamW` keeps its moments private, so a training run could not be
//! checkpointed and resumed exactly.
//!
//! On the CPU the step runs in place, one pass per tensor (the moments, then the weights), with
//! the same float operations in the same order as candle's composition, so both give the same
//! bits; the composition allocated a dozen tensors of every parameter's size per step, which
//! was a fifth of a DiT training step.

use crate::nn::Params;
use crate::{PolicyError, Result};
use candle_core::backprop::GradStore;
use candle_core::{CpuStorage, InplaceOp1, InplaceOp3, Layout, Tensor, Var};
use rayon::prelude::*;
use std::collections::{BTreeMap, HashMap};

/// A parameter's gradient, as candle's autograd or a hand-written backward pass gives it.
enum Grad<'g> {
    Tensor(Tensor),
    Floats(&'g [f32]),
}

/// One parameter's step as candle ops (other devices than the CPU).
fn step_composed(
    (theta, m, v): (&Var, &Var, &Var),
    g: &Tensor,
    (beta1, beta2): (f64, f64),
    u: &Update,
) -> Result<()> {
    let next_m = ((m.as_tensor() * beta1)? + (g * (1.0 - beta1))?)?;
    let next_v = ((v.as_tensor() * beta2)? + (g.sqr()? * (1.0 - beta2))?)?;
    let adjusted = ((&next_m * u.scale_m)? / ((&next_v * u.scale_v)?.sqrt()? + u.eps)?)?;
    let next = ((theta.as_tensor() * u.decay)? - (adjusted * u.lr)?)?;
    m.set(&next_m)?;
    v.set(&next_v)?;
    theta.set(&next)?;
    Ok(())
}

/// The CPU step of one parameter: both moments, then the weights, in place.
fn step_in_place(
    (theta, m, v): (&Var, &Var, &Var),
    g: &[f32],
    (beta1, beta2): (f64, f64),
    update: &Update,
) -> Result<()> {
    m.inplace_op1(&Moment {
        beta: beta1,
        square: false,
        g,
    })?;
    v.inplace_op1(&Moment {
        beta: beta2,
        square: true,
        g,
    })?;
    theta.inplace_op3(m.as_tensor(), v.as_tensor(), update)?;
    Ok(())
}

/// Adam's hyper-parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamParams {
    /// Learning rate.
    pub lr: f64,
    /// First-moment decay.
    pub beta1: f64,
    /// Second-moment decay.
    pub beta2: f64,
    /// Added to the root of the second moment.
    pub eps: f64,
    /// Decoupled weight decay.
    pub weight_decay: f64,
}

/// The optimizer: one pair of moment estimates per trainable parameter.
#[derive(Debug)]
pub struct Adam {
    names: Vec<String>,
    vars: Vec<Var>,
    m: Vec<Var>,
    v: Vec<Var>,
    t: usize,
    /// Hyper-parameters (the learning rate may change between steps).
    pub params: AdamParams,
}

impl Adam {
    /// An optimizer for the trainable parameters of `p`.
    pub fn new(p: &Params, params: AdamParams) -> Result<Self> {
        let names: Vec<String> = p
            .specs()
            .iter()
            .filter(|s| s.trainable)
            .map(|s| s.name.clone())
            .collect();
        let vars: Vec<Var> = names.iter().map(|n| p.var(n).clone()).collect();
        let zeros = |v: &Var| Var::zeros(v.shape(), v.dtype(), v.device());
        let m = vars.iter().map(zeros).collect::<candle_core::Result<_>>()?;
        let v = vars.iter().map(zeros).collect::<candle_core::Result<_>>()?;
        Ok(Adam {
            names,
            vars,
            m,
            v,
            t: 0,
            params,
        })
    }

    /// Backpropagates `loss` and takes one step.
    pub fn backward_step(&mut self, loss: &Tensor) -> Result<()> {
        let grads = loss.backward()?;
        self.step(&grads)
    }

    /// One step with the given gradients.
    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        self.step_by(|theta, _| grads.get(theta).cloned().map(Grad::Tensor))
    }

    /// One step with gradients given as floats by parameter name (those of a CPU training
    /// step written out by hand, the crate's `dit_cpu` module); a parameter without one is left as is.
    pub fn step_with(&mut self, grads: &HashMap<String, Vec<f32>>) -> Result<()> {
        self.step_by(|_, name| grads.get(name).map(|g| Grad::Floats(g)))
    }

    fn step_by<'g>(&mut self, grad: impl Fn(&Var, &str) -> Option<Grad<'g>>) -> Result<()> {
        self.t += 1;
        let AdamParams {
            lr,
            beta1,
            beta2,
            eps,
            weight_decay,
        } = self.params;
        let scale_m = 1.0 / (1.0 - beta1.powi(self.t as i32));
        let scale_v = 1.0 / (1.0 - beta2.powi(self.t as i32));
        let update = Update {
            scale_m,
            scale_v,
            eps,
            lr,
            decay: 1.0 - lr * weight_decay,
        };
        for (((theta, m), v), name) in self.vars.iter().zip(&self.m).zip(&self.v).zip(&self.names) {
            let Some(g) = grad(theta, name) else { continue };
            let on_cpu = matches!(theta.device(), candle_core::Device::Cpu)
                && theta.dtype() == candle_core::DType::F32;
            let g = match g {
                Grad::Floats(g) if on_cpu => {
                    step_in_place((theta, m, v), g, (beta1, beta2), &update)?;
                    continue;
                }
                Grad::Floats(g) => Tensor::from_slice(g, theta.shape(), theta.device())?,
                Grad::Tensor(g) if on_cpu => {
                    let g = g.contiguous()?;
                    dexforge_kernels::with_f32(&g, |g| {
                        step_in_place((theta, m, v), g, (beta1, beta2), &update)
                    })
                    .ok_or_else(|| PolicyError::BadInput("Adam: gradient is not f32".into()))??;
                    continue;
                }
                Grad::Tensor(g) => g,
            };
            step_composed((theta, m, v), &g, (beta1, beta2), &update)?;
        }
        Ok(())
    }

    /// Steps taken.
    pub fn step_count(&self) -> usize {
        self.t
    }

    /// The moment estimates by key (`m.<param>`, `v.<param>`).
    pub fn state(&self) -> BTreeMap<String, Tensor> {
        let mut s = BTreeMap::new();
        for (i, n) in self.names.iter().enumerate() {
            s.insert(format!("m.{n}"), self.m[i].as_tensor().clone());
            s.insert(format!("v.{n}"), self.v[i].as_tensor().clone());
        }
        s
    }

    /// Restores moments saved by [`Adam::state`] after `steps` steps; `origin` names the file in errors.
    pub fn restore(
        &mut self,
        mut state: BTreeMap<String, Tensor>,
        steps: usize,
        origin: &str,
    ) -> Result<()> {
        let mut problems = Vec::new();
        for (i, n) in self.names.iter().enumerate() {
            for (kind, store) in [("m", &self.m[i]), ("v", &self.v[i])] {
                let key = format!("{kind}.{n}");
                match state.remove(&key) {
                    Some(t) if t.dims() == store.dims() => store.set(&t)?,
                    Some(t) => problems.push(format!(
                        "tensor '{key}' has shape {:?}, expected {:?}",
                        t.dims(),
                        store.dims()
                    )),
                    None => problems.push(format!("missing tensor '{key}'")),
                }
            }
        }
        problems.extend(state.keys().map(|k| format!("unexpected tensor '{k}'")));
        if !problems.is_empty() {
            return Err(PolicyError::Weights {
                path: origin.into(),
                msg: problems.join("; "),
            });
        }
        self.t = steps;
        Ok(())
    }
}

/// The floats of a contiguous `f32` CPU storage, mutable.
fn floats_mut<'a>(s: &'a mut CpuStorage, l: &Layout) -> candle_core::Result<&'a mut [f32]> {
    let (a, b) = l
        .contiguous_offsets()
        .ok_or_else(|| candle_core::Error::Msg("Adam: state is not contiguous".into()))?;
    match s {
        CpuStorage::F32(v) => Ok(&mut v[a..b]),
        _ => candle_core::bail!("Adam: state is not f32"),
    }
}

fn floats<'a>(s: &'a CpuStorage, l: &Layout) -> candle_core::Result<&'a [f32]> {
    let (a, b) = l
        .contiguous_offsets()
        .ok_or_else(|| candle_core::Error::Msg("Adam: gradient is not contiguous".into()))?;
    Ok(&s.as_slice::<f32>()?[a..b])
}

/// A moment estimate updated in place from the gradient: `m beta + g (1 - beta)` (of `g^2`
/// for the second moment), each product rounded as candle's `affine` rounds it.
struct Moment<'g> {
    beta: f64,
    square: bool,
    g: &'g [f32],
}

/// Values per parallel task of the in-place updates.
const CHUNK: usize = 1 << 15;

impl InplaceOp1 for Moment<'_> {
    fn name(&self) -> &'static str {
        "adam-moment"
    }

    fn cpu_fwd(&self, sm: &mut CpuStorage, lm: &Layout) -> candle_core::Result<()> {
        let (beta, rest) = (self.beta as f32, (1.0 - self.beta) as f32);
        let (m, g) = (floats_mut(sm, lm)?, self.g);
        if m.len() != g.len() {
            candle_core::bail!("Adam: {} moments for {} gradients", m.len(), g.len());
        }
        let square = self.square;
        m.par_chunks_mut(CHUNK)
            .zip(g.par_chunks(CHUNK))
            .for_each(|(m, g)| {
                for (m, &g) in m.iter_mut().zip(g) {
                    let g = if square { g * g } else { g };
                    *m = (*m * beta + 0.0) + (g * rest + 0.0);
                }
            });
        Ok(())
    }
}

/// The weights' update from the new moments, in place, rounded as candle's composition rounds.
struct Update {
    scale_m: f64,
    scale_v: f64,
    eps: f64,
    lr: f64,
    decay: f64,
}

impl InplaceOp3 for Update {
    fn name(&self) -> &'static str {
        "adam-update"
    }

    fn cpu_fwd(
        &self,
        st: &mut CpuStorage,
        lt: &Layout,
        sm: &CpuStorage,
        lm: &Layout,
        sv: &CpuStorage,
        lv: &Layout,
    ) -> candle_core::Result<()> {
        let (sm_, sv_, eps, lr, decay) = (
            self.scale_m as f32,
            self.scale_v as f32,
            self.eps as f32,
            self.lr as f32,
            self.decay as f32,
        );
        let (theta, m, v) = (floats_mut(st, lt)?, floats(sm, lm)?, floats(sv, lv)?);
        if m.len() != theta.len() || v.len() != theta.len() {
            candle_core::bail!("Adam: moments do not match {} weights", theta.len());
        }
        theta
            .par_chunks_mut(CHUNK)
            .zip(m.par_chunks(CHUNK).zip(v.par_chunks(CHUNK)))
            .for_each(|(theta, (m, v))| {
                for ((t, &m), &v) in theta.iter_mut().zip(m).zip(v) {
                    let adjusted = (m * sm_ + 0.0) / (((v * sv_ + 0.0).sqrt()) * 1.0 + eps);
                    *t = (*t * decay + 0.0) - (adjusted * lr + 0.0);
                }
            });
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    /// The in-place CPU step gives the very bits of the candle composition it replaces (so
    /// runs trained before it came are reproduced exactly), with and without weight decay.
    #[test]
    fn the_in_place_step_equals_the_composition_bit_for_bit() -> Result<()> {
        let dev = Device::Cpu;
        let mut r = crate::Rng::new(4);
        let n = 100_003;
        for decay in [0.0, 0.01] {
            let init = r.normal(n);
            let make = || Var::from_vec(init.clone(), n, &dev);
            let (a, am, av) = (
                make()?,
                Var::zeros(n, candle_core::DType::F32, &dev)?,
                Var::zeros(n, candle_core::DType::F32, &dev)?,
            );
            let (b, bm, bv) = (
                make()?,
                Var::zeros(n, candle_core::DType::F32, &dev)?,
                Var::zeros(n, candle_core::DType::F32, &dev)?,
            );
            for step in 1..=5 {
                let g = Tensor::from_vec(r.normal(n), n, &dev)?;
                let u = Update {
                    scale_m: 1.0 / (1.0 - 0.9f64.powi(step)),
                    scale_v: 1.0 / (1.0 - 0.999f64.powi(step)),
                    eps: 1e-8,
                    lr: 1e-3,
                    decay: 1.0 - 1e-3 * decay,
                };
                step_composed((&a, &am, &av), &g, (0.9, 0.999), &u)?;
                let gv: Vec<f32> = g.to_vec1()?;
                step_in_place((&b, &bm, &bv), &gv, (0.9, 0.999), &u)?;
            }
            for (x, y) in [(&a, &b), (&am, &bm), (&av, &bv)] {
                let (x, y): (Vec<f32>, Vec<f32>) = (x.to_vec1()?, y.to_vec1()?);
                assert!(x.iter().zip(&y).all(|(p, q)| p.to_bits() == q.to_bits()));
            }
        }
        Ok(())
    }
}
