//! A DiT diffusion policy: from a window of observations (features then proprioception), a
//! chunk of actions by DDIM denoising with epsilon prediction.
//!
//! Architecture (the same in `scripts/gen_policy_fixtures.py`, which checks it against torch):
//! - Observation encoder: each of the `obs_window` observations is projected to `hidden` and
//!   given a learned position embedding, then `blocks` pre-norm self-attention blocks (LayerNorm,
//!   `heads`-head attention, residual; LayerNorm, feed-forward `hidden -> ff -> hidden` with GELU,
//!   residual). The mean over tokens of block `i`'s output conditions decoder block `i`.
//! - Diffusion timestep: sinusoidal embedding of `time_dim` (cos then sin), then
//!   `Linear - SiLU - Linear` to `hidden`.
//! - Decoder: the noisy action chunk projected to `hidden` plus a learned position embedding,
//!   then `blocks` DiT blocks. Block `i` takes `c = SiLU(timestep embedding + observation
//!   condition i)`; `c` gives shift/scale (adaLN) for a LayerNorm without affine before the
//!   self-attention and before the feed-forward, and two gates (zero at initialisation, so each
//!   block starts as the identity) that scale the two residual branches.
//! - Output: adaLN-modulated LayerNorm (conditioned on the timestep and the last observation
//!   condition), then a linear layer to `action_dim`: the predicted noise.
//!
//! Dropout (`dropout`) acts after the attention output, inside and after the feed-forward while
//! training; its masks come from the trainer's seeded generator. Actions are expected in
//! `[-1, 1]` (dexforge's normalised actions), as `clip_sample` assumes.

use crate::checkpoint::{self, CheckpointKind};
use crate::ddim::DdimScheduler;
pub use crate::dit_config::DitConfig;
use crate::error::expect_shape;
use crate::lr::cosine_with_warmup;
use crate::nn::{Params, layer_norm, linear, softmax};
use crate::optim::{Adam, AdamParams};
use crate::{PolicyError, Result, Rng};
use candle_core::{D, Device, Tensor};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The DiT policy: the denoiser network and its DDIM schedule.
#[derive(Debug, Clone)]
pub struct DitPolicy {
    cfg: DitConfig,
    params: Params,
    sched: DdimScheduler,
    device: Device,
}

/// Dropout in training mode: the generator for masks and the probability.
struct Drop<'a> {
    rng: &'a mut Rng,
    p: f32,
}

fn dropout(x: Tensor, drop: &mut Option<Drop<'_>>) -> Result<Tensor> {
    match drop {
        Some(d) if d.p > 0.0 => {
            let mask = d.rng.dropout_mask(x.dims(), d.p, x.device())?;
            Ok((x * mask)?)
        }
        _ => Ok(x),
    }
}

fn modulate(x: &Tensor, shift: &Tensor, scale: &Tensor) -> Result<Tensor> {
    Ok(x.broadcast_mul(&(scale.unsqueeze(1)? + 1.0)?)?
        .broadcast_add(&shift.unsqueeze(1)?)?)
}

impl DitPolicy {
    /// A freshly initialised policy; the same `seed` gives the same weights.
    pub fn new(cfg: DitConfig, seed: u64, device: &Device) -> Result<Self> {
        cfg.validate()?;
        let sched = DdimScheduler::new(cfg.ddim.clone())?;
        let params = Params::init(cfg.specs(), &mut Rng::new(seed), device)?;
        Ok(DitPolicy {
            cfg,
            params,
            sched,
            device: device.clone(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DitConfig {
        &self.cfg
    }

    /// The weights.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The diffusion schedule.
    pub fn scheduler(&self) -> &DdimScheduler {
        &self.sched
    }

    /// The device the weights live on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    fn lin(&self, x: &Tensor, name: &str) -> Result<Tensor> {
        linear(
            x,
            &self.params.get(&format!("{name}.weight")),
            &self.params.get(&format!("{name}.bias")),
        )
    }

    fn attention(&self, x: &Tensor, p: &str, train: bool) -> Result<Tensor> {
        let (b, t, d) = x.dims3()?;
        let h = self.cfg.heads;
        let hd = d / h;
        let qkv = self
            .lin(x, &format!("{p}.attn.qkv"))?
            .reshape((b, t, 3, h, hd))?
            .permute((2, 0, 3, 1, 4))?;
        let q = qkv.get(0)?.contiguous()?;
        let k = qkv.get(1)?.contiguous()?;
        let v = qkv.get(2)?.contiguous()?;
        let att = (q.matmul(&k.t()?)? * (1.0 / (hd as f64).sqrt()))?;
        let att = softmax(&att, train)?;
        let y = att.matmul(&v)?.transpose(1, 2)?.reshape((b, t, d))?;
        self.lin(&y, &format!("{p}.attn.out"))
    }

    fn feed_forward(&self, x: &Tensor, p: &str, drop: &mut Option<Drop<'_>>) -> Result<Tensor> {
        let h = self.lin(x, &format!("{p}.ff.fc1"))?.gelu_erf()?;
        let h = dropout(h, drop)?;
        self.lin(&h, &format!("{p}.ff.fc2"))
    }

    fn encode_inner(&self, obs: &Tensor, drop: &mut Option<Drop<'_>>) -> Result<Vec<Tensor>> {
        let b = obs.dim(0)?;
        expect_shape(
            obs,
            &[b, self.cfg.obs_window, self.cfg.obs_dim],
            "observation window",
        )?;
        let train = drop.is_some();
        let mut x = self
            .lin(obs, "obs_proj")?
            .broadcast_add(&self.params.get("obs_pos"))?;
        let mut conds = Vec::with_capacity(self.cfg.blocks);
        for i in 0..self.cfg.blocks {
            let p = format!("enc.{i}");
            let ln = |x: &Tensor, n: &str| {
                let w = self.params.get(&format!("{p}.{n}.weight"));
                let bb = self.params.get(&format!("{p}.{n}.bias"));
                layer_norm(x, Some((&w, &bb)), train)
            };
            let a = self.attention(&ln(&x, "ln1")?, &p, train)?;
            x = (x + dropout(a, drop)?)?;
            let f = self.feed_forward(&ln(&x, "ln2")?, &p, drop)?;
            x = (x + dropout(f, drop)?)?;
            conds.push(x.mean(1)?);
        }
        Ok(conds)
    }

    /// Encodes a batch of observation windows `[B, obs_window, obs_dim]` (evaluation mode) into
    /// the per-block conditions the decoder uses; computed once per chunk and reused by every
    /// denoising step.
    pub fn encode(&self, obs: &Tensor) -> Result<Vec<Tensor>> {
        self.encode_inner(obs, &mut None)
    }

    /// The timestep embedding `[B, hidden]` of diffusion timesteps `t`.
    fn time_embed(&self, t: &[usize]) -> Result<Tensor> {
        let v = crate::fused::time_features(t, self.cfg.time_dim);
        let e = Tensor::from_vec(v, (t.len(), self.cfg.time_dim), &self.device)?;
        let h = candle_nn::ops::silu(&self.lin(&e, "time.fc1")?)?;
        self.lin(&h, "time.fc2")
    }

    fn decode_inner(
        &self,
        x: &Tensor,
        t: &[usize],
        conds: &[Tensor],
        drop: &mut Option<Drop<'_>>,
    ) -> Result<Tensor> {
        let b = x.dim(0)?;
        expect_shape(
            x,
            &[b, self.cfg.chunk, self.cfg.action_dim],
            "noisy action chunk",
        )?;
        if t.len() != b || conds.len() != self.cfg.blocks {
            return Err(PolicyError::BadInput(format!(
                "denoiser: {} timesteps and {} conditions for a batch of {b} and {} blocks",
                t.len(),
                conds.len(),
                self.cfg.blocks
            )));
        }
        let train = drop.is_some();
        let temb = self.time_embed(t)?;
        let mut h = self
            .lin(x, "act_proj")?
            .broadcast_add(&self.params.get("act_pos"))?;
        for (i, cond) in conds.iter().enumerate() {
            let p = format!("dec.{i}");
            let c = candle_nn::ops::silu(&(&temb + cond)?)?;
            let m = self.lin(&c, &format!("{p}.mod"))?.chunk(4, D::Minus1)?;
            let g = self.lin(&c, &format!("{p}.gate"))?.chunk(2, D::Minus1)?;
            let a = self.attention(
                &modulate(&layer_norm(&h, None, train)?, &m[0], &m[1])?,
                &p,
                train,
            )?;
            h = (&h + dropout(a, drop)?.broadcast_mul(&g[0].unsqueeze(1)?)?)?;
            let f = self.feed_forward(
                &modulate(&layer_norm(&h, None, train)?, &m[2], &m[3])?,
                &p,
                drop,
            )?;
            h = (&h + dropout(f, drop)?.broadcast_mul(&g[1].unsqueeze(1)?)?)?;
        }
        let last = conds.last().expect("blocks > 0");
        let c = candle_nn::ops::silu(&(&temb + last)?)?;
        let m = self.lin(&c, "final.mod")?.chunk(2, D::Minus1)?;
        let h = modulate(&layer_norm(&h, None, train)?, &m[0], &m[1])?;
        self.lin(&h, "final.out")
    }

    /// The predicted noise `[B, chunk, action_dim]` for noisy chunks `x` at timesteps `t`, given
    /// conditions from [`DitPolicy::encode`] (evaluation mode).
    pub fn denoise(&self, x: &Tensor, t: &[usize], conds: &[Tensor]) -> Result<Tensor> {
        self.decode_inner(x, t, conds, &mut None)
    }

    /// One full denoiser pass (encode, then predict the noise), in evaluation mode.
    pub fn forward(&self, obs: &Tensor, x: &Tensor, t: &[usize]) -> Result<Tensor> {
        let conds = self.encode(obs)?;
        self.denoise(x, t, &conds)
    }

    /// DDIM sampling from the given initial noise `[B, chunk, action_dim]`: the action chunks
    /// `[B, chunk, action_dim]` for observation windows `obs` `[B, obs_window, obs_dim]`.
    pub fn sample(&self, obs: &Tensor, noise: &Tensor) -> Result<Tensor> {
        let conds = self.encode(obs)?;
        let b = obs.dim(0)?;
        expect_shape(
            noise,
            &[b, self.cfg.chunk, self.cfg.action_dim],
            "initial noise",
        )?;
        let mut x = noise.clone();
        for &t in self.sched.timesteps() {
            let eps = self.denoise(&x, &vec![t; b], &conds)?;
            x = self.sched.step(&eps, t, &x)?.0;
        }
        Ok(x)
    }

    /// Action chunks for a batch of observation windows, with initial noise drawn from `rng`.
    pub fn act_chunk(&self, obs: &Tensor, rng: &mut Rng) -> Result<Tensor> {
        let b = obs.dim(0)?;
        let noise = rng.normal_tensor(&[b, self.cfg.chunk, self.cfg.action_dim], &self.device)?;
        self.sample(obs, &noise)
    }

    /// Saves the policy as a checkpoint directory.
    pub fn save(&self, dir: &Path) -> Result<()> {
        checkpoint::save(dir, CheckpointKind::Dit, &self.cfg, &self.params)
    }

    /// Loads a checkpoint directory written by [`DitPolicy::save`] (or by the torch twin in
    /// `scripts/gen_policy_fixtures.py`, which uses the same keys).
    pub fn load(dir: &Path, device: &Device) -> Result<Self> {
        let cfg: DitConfig = checkpoint::read_config(dir, CheckpointKind::Dit)?;
        let (tensors, origin) = checkpoint::read_weights(dir, device)?;
        Self::from_tensors(cfg, tensors.into_iter().collect(), &origin, device)
    }

    /// A policy with the given weights (keys as [`DitPolicy::save`] writes them); `origin` names
    /// their source in errors.
    pub fn from_tensors(
        cfg: DitConfig,
        tensors: std::collections::BTreeMap<String, Tensor>,
        origin: &str,
        device: &Device,
    ) -> Result<Self> {
        cfg.validate()?;
        let sched = DdimScheduler::new(cfg.ddim.clone())?;
        let params = Params::from_tensors(cfg.specs(), tensors, origin)?;
        Ok(DitPolicy {
            cfg,
            params,
            sched,
            device: device.clone(),
        })
    }
}

/// Optimisation settings of the DiT policy: Adam with a linear warm-up and cosine decay.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DitTrainConfig {
    /// Peak learning rate.
    pub lr: f64,
    /// Warm-up steps.
    pub warmup_steps: usize,
    /// Steps of the whole run (where the cosine reaches zero).
    pub total_steps: usize,
    /// Adam's beta1.
    pub beta1: f64,
    /// Adam's beta2.
    pub beta2: f64,
    /// Decoupled weight decay (0: plain Adam).
    pub weight_decay: f64,
}

impl Default for DitTrainConfig {
    fn default() -> Self {
        DitTrainConfig {
            lr: 1e-4,
            warmup_steps: 1000,
            total_steps: 35_000,
            beta1: 0.9,
            beta2: 0.999,
            weight_decay: 0.0,
        }
    }
}

/// Trains a [`DitPolicy`] by denoising: each step noises the expert chunks at random timesteps
/// and regresses the noise (MSE).
#[derive(Debug)]
pub struct DitTrainer {
    policy: DitPolicy,
    cfg: DitTrainConfig,
    opt: Adam,
    rng: Rng,
    steps: usize,
}

impl DitTrainer {
    /// A trainer for `policy`; `seed` drives timesteps, noise and dropout.
    pub fn new(policy: DitPolicy, cfg: DitTrainConfig, seed: u64) -> Result<Self> {
        Self::prepare(&policy.device);
        let opt = Adam::new(&policy.params, Self::adam(&cfg))?;
        Ok(DitTrainer {
            policy,
            cfg,
            opt,
            rng: Rng::new(seed),
            steps: 0,
        })
    }

    /// On the CPU, keeps freed memory in the process: a step allocates and frees the same
    /// activations every time ([`dexforge_kernels::retain_freed_memory`]).
    fn prepare(device: &Device) {
        if crate::fused::on_cpu(device) {
            dexforge_kernels::retain_freed_memory();
        }
    }

    fn adam(cfg: &DitTrainConfig) -> AdamParams {
        AdamParams {
            lr: cfg.lr * cosine_with_warmup(0, cfg.warmup_steps, cfg.total_steps),
            beta1: cfg.beta1,
            beta2: cfg.beta2,
            eps: 1e-8,
            weight_decay: cfg.weight_decay,
        }
    }

    /// Saves the policy and the trainer's state (Adam moments, step count, generator, settings)
    /// into the checkpoint directory `dir`, so that [`DitTrainer::load_state`] continues exactly.
    pub fn save_state(&self, dir: &Path) -> Result<()> {
        self.policy.save(dir)?;
        checkpoint::save_trainer(dir, &self.opt, self.steps, &self.rng, &self.cfg)
    }

    /// Continues a run saved by [`DitTrainer::save_state`].
    pub fn load_state(dir: &Path, device: &Device) -> Result<Self> {
        Self::prepare(device);
        let policy = DitPolicy::load(dir, device)?;
        let mut opt = Adam::new(&policy.params, Self::adam(&DitTrainConfig::default()))?;
        let (steps, rng, cfg): (usize, Rng, DitTrainConfig) =
            checkpoint::load_trainer(dir, &mut opt, device)?;
        opt.params = Self::adam(&cfg);
        Ok(DitTrainer {
            policy,
            cfg,
            opt,
            rng,
            steps,
        })
    }

    /// The policy being trained.
    pub fn policy(&self) -> &DitPolicy {
        &self.policy
    }

    /// Gradient steps taken so far.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Ends training and returns the policy.
    pub fn into_policy(self) -> DitPolicy {
        self.policy
    }

    /// The learning rate of the next step.
    pub fn learning_rate(&self) -> f64 {
        self.cfg.lr * cosine_with_warmup(self.steps, self.cfg.warmup_steps, self.cfg.total_steps)
    }

    /// One optimizer step on observation windows `[B, obs_window, obs_dim]` and expert action
    /// chunks `[B, chunk, action_dim]`; returns the minibatch's noise-prediction MSE.
    pub fn train_step(&mut self, obs: &Tensor, actions: &Tensor) -> Result<f32> {
        let c = &self.policy.cfg;
        let b = obs.dim(0)?;
        expect_shape(actions, &[b, c.chunk, c.action_dim], "action chunks")?;
        expect_shape(obs, &[b, c.obs_window, c.obs_dim], "observation window")?;
        let t = self.rng.indices(b, c.ddim.num_train_timesteps);
        let noise = self
            .rng
            .normal_tensor(&[b, c.chunk, c.action_dim], &self.policy.device)?;
        let noisy = self.policy.sched.add_noise(actions, &noise, &t)?;
        let p = c.dropout;
        self.opt.params.lr = self.learning_rate();
        if crate::fused::on_cpu(&self.policy.device) && obs.dtype() == candle_core::DType::F32 {
            let (loss, grads) = crate::dit_cpu::loss_and_grads(
                c,
                &self.policy.params,
                (obs, &noisy, &noise),
                &t,
                &mut self.rng,
                p,
            )?;
            self.opt.step_with(&grads)?;
            self.steps += 1;
            return Ok(loss);
        }
        let mut drop = Some(Drop {
            rng: &mut self.rng,
            p,
        });
        let conds = self.policy.encode_inner(obs, &mut drop)?;
        let pred = self.policy.decode_inner(&noisy, &t, &conds, &mut drop)?;
        let loss = candle_nn::loss::mse(&pred, &noise)?;
        self.opt.backward_step(&loss)?;
        self.steps += 1;
        Ok(loss.to_scalar::<f32>()?)
    }
}

/// The last `window` observations of an episode, oldest first, as the policy's input; at the
/// start of an episode the first observation fills the whole window (as Diffusion Policy pads).
#[derive(Debug, Clone)]
pub struct ObsWindow {
    window: usize,
    obs_dim: usize,
    rows: std::collections::VecDeque<Vec<f32>>,
}

impl ObsWindow {
    /// An empty window of `window` observations of `obs_dim` values.
    pub fn new(window: usize, obs_dim: usize) -> Self {
        ObsWindow {
            window,
            obs_dim,
            rows: Default::default(),
        }
    }

    /// Forgets the episode.
    pub fn reset(&mut self) {
        self.rows.clear();
    }

    /// Appends the newest observation.
    pub fn push(&mut self, obs: &[f32]) -> Result<()> {
        if obs.len() != self.obs_dim {
            return Err(PolicyError::BadInput(format!(
                "observation has {} values, expected {}",
                obs.len(),
                self.obs_dim
            )));
        }
        if self.rows.is_empty() {
            self.rows
                .extend(std::iter::repeat_n(obs.to_vec(), self.window));
        } else {
            self.rows.pop_front();
            self.rows.push_back(obs.to_vec());
        }
        Ok(())
    }

    /// The window as a `[1, window, obs_dim]` tensor.
    pub fn tensor(&self, device: &Device) -> Result<Tensor> {
        if self.rows.is_empty() {
            return Err(PolicyError::BadInput(
                "observation window is empty (push an observation first)".into(),
            ));
        }
        let v: Vec<f32> = self.rows.iter().flatten().copied().collect();
        Ok(Tensor::from_vec(v, (1, self.window, self.obs_dim), device)?)
    }
}

#[cfg(test)]
#[path = "../tests/unit/dit_cpu.rs"]
mod cpu_step_tests;
