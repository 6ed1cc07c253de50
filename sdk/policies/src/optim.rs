//! Adam with decoupled weight decay, whose moment estimates can be saved and restored.
//!
//! The update is candle's `AdamW` step (bias-corrected moments, `eps` added to the root of the
//! second moment), which is torch's `Adam` when the weight decay is 0. It is written here
//! because candle's `AdamW` keeps its moments private, so a training run could not be
//! checkpointed and resumed exactly.

use crate::nn::Params;
use crate::{PolicyError, Result};
use candle_core::backprop::GradStore;
use candle_core::{Tensor, Var};
use std::collections::BTreeMap;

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
        for ((theta, m), v) in self.vars.iter().zip(&self.m).zip(&self.v) {
            let Some(g) = grads.get(theta) else { continue };
            let next_m = ((m.as_tensor() * beta1)? + (g * (1.0 - beta1))?)?;
            let next_v = ((v.as_tensor() * beta2)? + (g.sqr()? * (1.0 - beta2))?)?;
            let adjusted = ((&next_m * scale_m)? / ((&next_v * scale_v)?.sqrt()? + eps)?)?;
            let next = ((theta.as_tensor() * (1.0 - lr * weight_decay))? - (adjusted * lr)?)?;
            m.set(&next_m)?;
            v.set(&next_v)?;
            theta.set(&next)?;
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
