//! Behaviour cloning with the MLP of the R3M evaluation harness.
//!
//! The network (`FCNetwork` in R3M's `r3meval`): the input (encoder features, then the first
//! `p` proprioception values) goes through BatchNorm1d (momentum 0.1, eps 1e-5, affine), then
//! linear layers of 256 and 256 units with tanh after each, then a linear output layer whose
//! weight and bias are multiplied by 1e-2 at initialisation. Training minimises the MSE to the
//! expert's actions with Adam (lr 1e-3) on minibatches of 32 drawn uniformly with replacement;
//! BatchNorm uses batch statistics (and updates its running statistics) while training and the
//! running statistics when acting, as torch's `train()` / `eval()` modes do. Tensor keys follow
//! the torch module's `state_dict` (`bn.*`, `fc_layers.<i>.*`).
//!
//! mjrl's behaviour cloning can also evaluate the loss on the whole data set, in training mode,
//! before and after each epoch, which would move the BatchNorm running statistics towards the
//! full data's; it does so only with `save_logs` on, which the R3M harness's BC configuration
//! leaves off. [`MlpTrainer::fit`] takes the minibatch steps alone, as the harness does.

use crate::checkpoint::{self, CheckpointKind};
use crate::error::expect_shape;
use crate::nn::{Init, ParamSpec, Params, linear, linear_spec};
use crate::optim::{Adam, AdamParams};
use crate::{PolicyError, Result, Rng};
use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Sizes and hyper-parameters of the MLP policy; the defaults are the R3M harness's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MlpConfig {
    /// Length of the encoder feature vector.
    pub feature_dim: usize,
    /// How many proprioception values (the first ones of the task's proprio vector) follow the features.
    pub proprio_dim: usize,
    /// Length of an action.
    pub action_dim: usize,
    /// Hidden layer widths.
    #[serde(default = "default_hidden")]
    pub hidden: Vec<usize>,
    /// Factor applied to the output layer's initial weight and bias.
    #[serde(default = "default_last_scale")]
    pub last_layer_scale: f32,
    /// BatchNorm momentum (torch's convention: weight of the new batch statistic).
    #[serde(default = "default_momentum")]
    pub bn_momentum: f64,
    /// BatchNorm epsilon.
    #[serde(default = "default_eps")]
    pub bn_eps: f64,
    /// Adam learning rate.
    #[serde(default = "default_lr")]
    pub lr: f64,
    /// Minibatch size.
    #[serde(default = "default_batch")]
    pub batch_size: usize,
    /// The affine map from the network's output to an action, when the network is trained on
    /// standardised actions (none, the R3M harness's: the network outputs actions).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub action_norm: Option<Standardisation>,
}

/// Per-dimension standardisation of row-major values (actions, observations): `(x - offset)
/// / scale` and back. For the MLP's actions: the network learns standardised actions and acts
/// `output * scale + offset`; with actions in mixed units (metres beside radians) a plain MSE
/// is dominated by the dimensions that vary most, standardised each counts by how far it
/// moves in the demonstrations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Standardisation {
    /// Per dimension, the value that standardises to 0.
    pub offset: Vec<f32>,
    /// Per dimension, the size of a standardised 1.
    pub scale: Vec<f32>,
}

/// Variances at or below this leave a dimension unscaled, centred only (a joint that never
/// moves in the demonstrations).
const MIN_VARIANCE: f64 = 1e-12;

impl Standardisation {
    /// The mean and (population) standard deviation of each dimension of `values`
    /// (row-major, `dim` per row).
    pub fn of(values: &[f32], dim: usize) -> Result<Self> {
        if dim == 0 || values.is_empty() || values.len() % dim != 0 {
            return Err(PolicyError::BadInput(format!(
                "standardisation: {} values are not whole rows of {dim}",
                values.len()
            )));
        }
        let n = (values.len() / dim) as f64;
        let mut mean = vec![0.0f64; dim];
        for row in values.chunks(dim) {
            for (m, &x) in mean.iter_mut().zip(row) {
                *m += x as f64 / n;
            }
        }
        let mut var = vec![0.0f64; dim];
        for row in values.chunks(dim) {
            for ((v, m), &x) in var.iter_mut().zip(&mean).zip(row) {
                *v += (x as f64 - m).powi(2) / n;
            }
        }
        Ok(Standardisation {
            offset: mean.iter().map(|&m| m as f32).collect(),
            scale: var
                .iter()
                .map(|v| {
                    if *v > MIN_VARIANCE {
                        v.sqrt() as f32
                    } else {
                        1.0
                    }
                })
                .collect(),
        })
    }

    /// Standardises `values` (rows of this standardisation's width) in place.
    pub fn apply(&self, values: &mut [f32]) {
        for row in values.chunks_mut(self.offset.len().max(1)) {
            for ((x, m), sd) in row.iter_mut().zip(&self.offset).zip(&self.scale) {
                *x = (*x - m) / sd;
            }
        }
    }
}

fn default_hidden() -> Vec<usize> {
    vec![256, 256]
}
fn default_last_scale() -> f32 {
    1e-2
}
fn default_momentum() -> f64 {
    0.1
}
fn default_eps() -> f64 {
    1e-5
}
fn default_lr() -> f64 {
    1e-3
}
fn default_batch() -> usize {
    32
}

impl MlpConfig {
    /// The R3M harness's configuration for these input and output sizes.
    pub fn new(feature_dim: usize, proprio_dim: usize, action_dim: usize) -> Self {
        MlpConfig {
            feature_dim,
            proprio_dim,
            action_dim,
            hidden: default_hidden(),
            last_layer_scale: default_last_scale(),
            bn_momentum: default_momentum(),
            bn_eps: default_eps(),
            lr: default_lr(),
            batch_size: default_batch(),
            action_norm: None,
        }
    }

    /// Length of the network's input (features then proprioception).
    pub fn input_dim(&self) -> usize {
        self.feature_dim + self.proprio_dim
    }

    fn validate(&self) -> Result<()> {
        let bad = |m: &str| Err(PolicyError::BadInput(format!("MLP config: {m}")));
        if self.input_dim() == 0 || self.action_dim == 0 {
            return bad("input and action sizes must be positive");
        }
        if self.hidden.contains(&0) {
            return bad("hidden layer widths must be positive");
        }
        if self.batch_size < 2 {
            return bad("batch_size must be at least 2 (BatchNorm needs a batch variance)");
        }
        if !(0.0..=1.0).contains(&self.bn_momentum) || self.bn_eps < 0.0 {
            return bad("bn_momentum must be in [0, 1] and bn_eps non-negative");
        }
        if let Some(n) = &self.action_norm {
            let sizes = n.offset.len() == self.action_dim && n.scale.len() == self.action_dim;
            if !sizes {
                return bad("action_norm needs one offset and one scale per action dimension");
            }
            if !n.offset.iter().all(|x| x.is_finite())
                || !n.scale.iter().all(|x| *x > 0.0 && x.is_finite())
            {
                return bad(
                    "action_norm's offsets must be finite and its scales finite and positive",
                );
            }
        }
        Ok(())
    }

    fn specs(&self) -> Vec<ParamSpec> {
        let n = self.input_dim();
        let buffer = |name: &str, c| ParamSpec {
            name: name.into(),
            shape: vec![n],
            init: Init::Const(c),
            trainable: false,
        };
        let mut s = vec![
            ParamSpec {
                name: "bn.weight".into(),
                shape: vec![n],
                init: Init::Const(1.0),
                trainable: true,
            },
            ParamSpec {
                name: "bn.bias".into(),
                shape: vec![n],
                init: Init::Const(0.0),
                trainable: true,
            },
            buffer("bn.running_mean", 0.0),
            buffer("bn.running_var", 1.0),
        ];
        let mut sizes = vec![n];
        sizes.extend(&self.hidden);
        sizes.push(self.action_dim);
        let last = sizes.len() - 2;
        for i in 0..sizes.len() - 1 {
            linear_spec(&mut s, &format!("fc_layers.{i}"), sizes[i], sizes[i + 1]);
            if i == last {
                let k = s.len();
                for p in &mut s[k - 2..] {
                    if let Init::Uniform(b) = p.init {
                        p.init = Init::ScaledUniform(b, self.last_layer_scale);
                    }
                }
            }
        }
        s
    }
}

/// The MLP behaviour-cloning policy.
#[derive(Debug, Clone)]
pub struct MlpPolicy {
    cfg: MlpConfig,
    params: Params,
    device: Device,
    /// The config's `action_norm` as `[1, action_dim]` scale and offset tensors, made once
    /// rather than at every action.
    action_map: Option<(Tensor, Tensor)>,
}

/// The tensors of `cfg`'s action map on `device`.
fn action_map(cfg: &MlpConfig, device: &Device) -> Result<Option<(Tensor, Tensor)>> {
    cfg.action_norm
        .as_ref()
        .map(|n| {
            let d = n.scale.len();
            Ok((
                Tensor::from_slice(&n.scale, (1, d), device)?,
                Tensor::from_slice(&n.offset, (1, d), device)?,
            ))
        })
        .transpose()
}

impl MlpPolicy {
    /// A freshly initialised policy; the same `seed` gives the same weights.
    pub fn new(cfg: MlpConfig, seed: u64, device: &Device) -> Result<Self> {
        cfg.validate()?;
        let params = Params::init(cfg.specs(), &mut Rng::new(seed), device)?;
        Ok(MlpPolicy {
            action_map: action_map(&cfg, device)?,
            cfg,
            params,
            device: device.clone(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &MlpConfig {
        &self.cfg
    }

    /// The weights.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The network input for a batch: `features` `[B, feature_dim]` followed by the first
    /// `proprio_dim` columns of `proprio` `[B, P]` (`P >= proprio_dim`, the task's proprio vector).
    pub fn input(&self, features: &Tensor, proprio: &Tensor) -> Result<Tensor> {
        let b = features.dim(0)?;
        expect_shape(features, &[b, self.cfg.feature_dim], "features")?;
        if self.cfg.proprio_dim == 0 {
            return Ok(features.to_dtype(candle_core::DType::F32)?);
        }
        if proprio.rank() != 2 || proprio.dim(0)? != b || proprio.dim(1)? < self.cfg.proprio_dim {
            return Err(PolicyError::BadInput(format!(
                "proprio has shape {:?}, expected [{b}, >= {}]",
                proprio.dims(),
                self.cfg.proprio_dim
            )));
        }
        let p = proprio.narrow(1, 0, self.cfg.proprio_dim)?;
        Ok(Tensor::cat(&[features, &p], 1)?.to_dtype(candle_core::DType::F32)?)
    }

    /// The network on an input batch `[B, input_dim]`. With `train`, BatchNorm normalises by the
    /// batch's statistics and updates its running statistics; otherwise it uses the running ones.
    pub fn forward(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let n = self.cfg.input_dim();
        expect_shape(x, &[x.dim(0)?, n], "MLP input")?;
        let w = self.params.get("bn.weight");
        let b = self.params.get("bn.bias");
        let (mean, var) = if train {
            let rows = x.dim(0)?;
            if rows < 2 {
                return Err(PolicyError::BadInput(
                    "training needs a batch of at least 2".into(),
                ));
            }
            let mean = x.mean_keepdim(0)?;
            let var = x.broadcast_sub(&mean)?.sqr()?.mean_keepdim(0)?;
            // Running statistics as torch keeps them: the variance's unbiased estimate.
            let m = self.cfg.bn_momentum;
            let rm = self.params.var("bn.running_mean");
            let rv = self.params.var("bn.running_var");
            let unbiased = (var.detach().squeeze(0)? * (rows as f64 / (rows as f64 - 1.0)))?;
            rm.set(&((rm.as_tensor() * (1.0 - m))? + (mean.detach().squeeze(0)? * m)?)?)?;
            rv.set(&((rv.as_tensor() * (1.0 - m))? + (unbiased * m)?)?)?;
            (mean, var)
        } else {
            (
                self.params.get("bn.running_mean").unsqueeze(0)?,
                self.params.get("bn.running_var").unsqueeze(0)?,
            )
        };
        let mut h = x
            .broadcast_sub(&mean)?
            .broadcast_div(&(var + self.cfg.bn_eps)?.sqrt()?)?
            .broadcast_mul(&w)?
            .broadcast_add(&b)?;
        let layers = self.cfg.hidden.len() + 1;
        for i in 0..layers {
            h = linear(
                &h,
                &self.params.get(&format!("fc_layers.{i}.weight")),
                &self.params.get(&format!("fc_layers.{i}.bias")),
            )?;
            if i + 1 < layers {
                h = h.tanh()?;
            }
        }
        Ok(h)
    }

    /// Actions `[B, action_dim]` for a batch of observations (evaluation mode): the network's
    /// output, mapped back through the config's `action_norm` when it has one.
    pub fn act_batch(&self, features: &Tensor, proprio: &Tensor) -> Result<Tensor> {
        let out = self.forward(&self.input(features, proprio)?, false)?;
        match &self.action_map {
            None => Ok(out),
            Some((scale, offset)) => Ok(out.broadcast_mul(scale)?.broadcast_add(offset)?),
        }
    }

    /// The action for one observation: `features` (`feature_dim` values) and the task's
    /// proprio vector (at least `proprio_dim` values).
    pub fn act(&self, features: &[f32], proprio: &[f32]) -> Result<Vec<f32>> {
        let f = Tensor::from_slice(features, (1, features.len()), &self.device)?;
        let p = Tensor::from_slice(proprio, (1, proprio.len()), &self.device)?;
        Ok(self.act_batch(&f, &p)?.squeeze(0)?.to_vec1()?)
    }

    /// Saves the policy as a checkpoint directory.
    pub fn save(&self, dir: &Path) -> Result<()> {
        checkpoint::save(dir, CheckpointKind::Mlp, &self.cfg, &self.params)
    }

    /// Loads a checkpoint directory written by [`MlpPolicy::save`].
    pub fn load(dir: &Path, device: &Device) -> Result<Self> {
        let cfg: MlpConfig = checkpoint::read_config(dir, CheckpointKind::Mlp)?;
        cfg.validate()?;
        let (tensors, origin) = checkpoint::read_weights(dir, device)?;
        let params = Params::from_tensors(cfg.specs(), tensors, &origin)?;
        Ok(MlpPolicy {
            action_map: action_map(&cfg, device)?,
            cfg,
            params,
            device: device.clone(),
        })
    }
}

/// Demonstration data for behaviour cloning: per sample, its features, the task's proprio
/// vector and the expert's action, each row-major.
#[derive(Debug, Clone)]
pub struct BcDataset {
    inputs: Tensor,
    actions: Tensor,
}

impl BcDataset {
    /// Builds the network inputs (features then the first `proprio_dim` proprio values) of
    /// `n = actions.len() / action_dim` samples; every length must agree with `cfg`.
    pub fn new(
        cfg: &MlpConfig,
        features: &[f32],
        proprio: &[f32],
        proprio_len: usize,
        actions: &[f32],
        device: &Device,
    ) -> Result<Self> {
        cfg.validate()?;
        let n = actions.len() / cfg.action_dim.max(1);
        let check = |what: &str, got: usize, per: usize| {
            if got != n * per || n == 0 {
                Err(PolicyError::BadInput(format!(
                    "{what}: {got} values for {n} samples of {per} (actions hold {} values of {} per sample)",
                    actions.len(),
                    cfg.action_dim
                )))
            } else {
                Ok(())
            }
        };
        check("actions", actions.len(), cfg.action_dim)?;
        check("features", features.len(), cfg.feature_dim)?;
        check("proprio", proprio.len(), proprio_len)?;
        if proprio_len < cfg.proprio_dim {
            return Err(PolicyError::BadInput(format!(
                "proprio rows hold {proprio_len} values, fewer than the policy's proprio_dim {}",
                cfg.proprio_dim
            )));
        }
        let f = Tensor::from_slice(features, (n, cfg.feature_dim), device)?;
        let p =
            Tensor::from_slice(proprio, (n, proprio_len), device)?.narrow(1, 0, cfg.proprio_dim)?;
        let inputs = Tensor::cat(&[&f, &p], 1)?.contiguous()?;
        // The network learns actions in its own units (see `MlpConfig::action_norm`).
        let actions = match &cfg.action_norm {
            None => Tensor::from_slice(actions, (n, cfg.action_dim), device)?,
            Some(norm) => {
                let mut a = actions.to_vec();
                norm.apply(&mut a);
                Tensor::from_vec(a, (n, cfg.action_dim), device)?
            }
        };
        Ok(BcDataset { inputs, actions })
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.inputs.dim(0).unwrap_or(0)
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Inputs `[N, input_dim]` and actions `[N, action_dim]` of all samples.
    pub fn tensors(&self) -> (&Tensor, &Tensor) {
        (&self.inputs, &self.actions)
    }

    /// The minibatch of rows `idx`.
    pub fn batch(&self, idx: &[usize]) -> Result<(Tensor, Tensor)> {
        let i = Tensor::from_vec(
            idx.iter().map(|&i| i as u32).collect(),
            idx.len(),
            self.inputs.device(),
        )?;
        Ok((
            self.inputs.index_select(&i, 0)?,
            self.actions.index_select(&i, 0)?,
        ))
    }
}

/// Trains an [`MlpPolicy`] by behaviour cloning.
#[derive(Debug)]
pub struct MlpTrainer {
    policy: MlpPolicy,
    opt: Adam,
    rng: Rng,
    steps: usize,
}

impl MlpTrainer {
    /// A trainer for `policy` with Adam at the config's learning rate; `seed` drives minibatch sampling.
    pub fn new(policy: MlpPolicy, seed: u64) -> Result<Self> {
        let opt = Adam::new(&policy.params, Self::adam(&policy.cfg))?;
        Ok(MlpTrainer {
            policy,
            opt,
            rng: Rng::new(seed),
            steps: 0,
        })
    }

    fn adam(cfg: &MlpConfig) -> AdamParams {
        AdamParams {
            lr: cfg.lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
        }
    }

    /// Saves the policy and the trainer's state (Adam moments, step count, generator) into the
    /// checkpoint directory `dir`, so that [`MlpTrainer::load_state`] continues the run exactly.
    pub fn save_state(&self, dir: &Path) -> Result<()> {
        self.policy.save(dir)?;
        checkpoint::save_trainer(dir, &self.opt, self.steps, &self.rng, &())
    }

    /// Continues a run saved by [`MlpTrainer::save_state`].
    pub fn load_state(dir: &Path, device: &Device) -> Result<Self> {
        let policy = MlpPolicy::load(dir, device)?;
        let mut opt = Adam::new(&policy.params, Self::adam(&policy.cfg))?;
        let (steps, rng, ()) = checkpoint::load_trainer(dir, &mut opt, device)?;
        Ok(MlpTrainer {
            policy,
            opt,
            rng,
            steps,
        })
    }

    /// The policy being trained.
    pub fn policy(&self) -> &MlpPolicy {
        &self.policy
    }

    /// Gradient steps taken so far.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Ends training and returns the policy.
    pub fn into_policy(self) -> MlpPolicy {
        self.policy
    }

    /// One Adam step on a minibatch of inputs `[B, input_dim]` and actions `[B, action_dim]`;
    /// returns the minibatch's MSE before the step.
    pub fn train_step(&mut self, inputs: &Tensor, actions: &Tensor) -> Result<f32> {
        expect_shape(
            actions,
            &[inputs.dim(0)?, self.policy.cfg.action_dim],
            "actions",
        )?;
        let pred = self.policy.forward(inputs, true)?;
        let loss = candle_nn::loss::mse(&pred, actions)?;
        self.opt.backward_step(&loss)?;
        self.steps += 1;
        Ok(loss.to_scalar::<f32>()?)
    }

    /// `steps` gradient steps on minibatches of the config's size drawn with replacement from
    /// `data` (as the R3M harness draws them); returns each step's loss.
    pub fn fit(&mut self, data: &BcDataset, steps: usize) -> Result<Vec<f32>> {
        let mut losses = Vec::with_capacity(steps);
        for _ in 0..steps {
            let idx = self.rng.indices(self.policy.cfg.batch_size, data.len());
            let (x, y) = data.batch(&idx)?;
            losses.push(self.train_step(&x, &y)?);
        }
        Ok(losses)
    }

    /// The MSE of the policy on all of `data` in evaluation mode (running BatchNorm statistics).
    pub fn eval_loss(&self, data: &BcDataset) -> Result<f32> {
        let (x, y) = data.tensors();
        let pred = self.policy.forward(x, false)?;
        Ok(candle_nn::loss::mse(&pred, y)?.to_scalar::<f32>()?)
    }
}
