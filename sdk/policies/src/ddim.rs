//! The DDIM noise schedule and sampler, numerically as diffusers' `DDIMScheduler` computes them
//! (float32 tensors, float64 beta construction, `eta = 0`), configured as Diffusion Policy
//! configures it: 100 training steps, `squaredcos_cap_v2` betas, `clip_sample` (range 1),
//! `set_alpha_to_one`, `steps_offset` 0, "leading" timestep spacing, epsilon prediction.

use crate::{PolicyError, Result};
use candle_core::Tensor;
use serde::{Deserialize, Serialize};

/// DDIM scheduler settings (the names are diffusers').
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DdimConfig {
    /// Diffusion steps of the training process.
    pub num_train_timesteps: usize,
    /// Denoising steps when sampling.
    pub num_inference_steps: usize,
    /// Clamp the predicted clean sample to `[-clip_sample_range, clip_sample_range]`.
    pub clip_sample: bool,
    /// Clamp bound for `clip_sample`.
    pub clip_sample_range: f32,
    /// The last step's "previous" cumulative alpha is 1 (else the first training step's).
    pub set_alpha_to_one: bool,
    /// Added to every inference timestep.
    pub steps_offset: usize,
}

impl Default for DdimConfig {
    fn default() -> Self {
        DdimConfig {
            num_train_timesteps: 100,
            num_inference_steps: 8,
            clip_sample: true,
            clip_sample_range: 1.0,
            set_alpha_to_one: true,
            steps_offset: 0,
        }
    }
}

/// The schedule: betas, cumulative alphas and the inference timesteps.
#[derive(Debug, Clone)]
pub struct DdimScheduler {
    cfg: DdimConfig,
    betas: Vec<f32>,
    alphas_cumprod: Vec<f32>,
    final_alpha_cumprod: f32,
    timesteps: Vec<usize>,
}

/// `squaredcos_cap_v2` betas (Nichol and Dhariwal's cosine schedule, capped at 0.999), built in
/// float64 and stored as float32 as diffusers does.
pub fn squaredcos_cap_v2(n: usize) -> Vec<f32> {
    let alpha_bar = |t: f64| {
        ((t + 0.008) / 1.008 * std::f64::consts::PI / 2.0)
            .cos()
            .powi(2)
    };
    (0..n)
        .map(|i| {
            let (t1, t2) = (i as f64 / n as f64, (i + 1) as f64 / n as f64);
            (1.0 - alpha_bar(t2) / alpha_bar(t1)).min(0.999) as f32
        })
        .collect()
}

impl DdimScheduler {
    /// The schedule for `cfg`.
    pub fn new(cfg: DdimConfig) -> Result<Self> {
        let (n, k) = (cfg.num_train_timesteps, cfg.num_inference_steps);
        if n == 0 || k == 0 || k > n {
            return Err(PolicyError::BadInput(format!(
                "DDIM: need 0 < num_inference_steps ({k}) <= num_train_timesteps ({n})"
            )));
        }
        let betas = squaredcos_cap_v2(n);
        // torch's CPU cumprod of float32 accumulates in float64 and rounds each output.
        let mut acc = 1.0f64;
        let alphas_cumprod: Vec<f32> = betas
            .iter()
            .map(|b| {
                acc *= (1.0f32 - b) as f64;
                acc as f32
            })
            .collect();
        let final_alpha_cumprod = if cfg.set_alpha_to_one {
            1.0
        } else {
            alphas_cumprod[0]
        };
        // "leading" spacing.
        let ratio = n / k;
        let timesteps: Vec<usize> = (0..k).rev().map(|i| i * ratio + cfg.steps_offset).collect();
        if timesteps[0] >= n {
            return Err(PolicyError::BadInput(format!(
                "DDIM: steps_offset {} puts timestep {} past the {n} training steps",
                cfg.steps_offset, timesteps[0]
            )));
        }
        Ok(DdimScheduler {
            cfg,
            betas,
            alphas_cumprod,
            final_alpha_cumprod,
            timesteps,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &DdimConfig {
        &self.cfg
    }

    /// Betas of the training process.
    pub fn betas(&self) -> &[f32] {
        &self.betas
    }

    /// Cumulative products of `1 - beta`.
    pub fn alphas_cumprod(&self) -> &[f32] {
        &self.alphas_cumprod
    }

    /// The inference timesteps, from noisiest to cleanest.
    pub fn timesteps(&self) -> &[usize] {
        &self.timesteps
    }

    /// Forward diffusion: `sqrt(abar_t) * x0 + sqrt(1 - abar_t) * noise`, with `t` one training
    /// timestep per batch row (the first dimension of `x0`).
    pub fn add_noise(&self, x0: &Tensor, noise: &Tensor, t: &[usize]) -> Result<Tensor> {
        let b = x0.dim(0)?;
        if t.len() != b || t.iter().any(|&t| t >= self.cfg.num_train_timesteps) {
            return Err(PolicyError::BadInput(format!(
                "add_noise: need {b} timesteps below {}, got {t:?}",
                self.cfg.num_train_timesteps
            )));
        }
        let mut shape = vec![1usize; x0.rank()];
        shape[0] = b;
        let a: Vec<f32> = t.iter().map(|&t| self.alphas_cumprod[t].sqrt()).collect();
        let s: Vec<f32> = t
            .iter()
            .map(|&t| (1.0 - self.alphas_cumprod[t]).sqrt())
            .collect();
        let a = Tensor::from_vec(a, shape.as_slice(), x0.device())?;
        let s = Tensor::from_vec(s, shape.as_slice(), x0.device())?;
        Ok((x0.broadcast_mul(&a)? + noise.broadcast_mul(&s)?)?)
    }

    /// One deterministic DDIM step (`eta = 0`) from timestep `t` given the predicted noise `eps`;
    /// returns the previous sample and the predicted clean sample.
    pub fn step(&self, eps: &Tensor, t: usize, sample: &Tensor) -> Result<(Tensor, Tensor)> {
        if t >= self.cfg.num_train_timesteps {
            return Err(PolicyError::BadInput(format!(
                "DDIM step: timestep {t} out of range"
            )));
        }
        let prev = t as i64 - (self.cfg.num_train_timesteps / self.cfg.num_inference_steps) as i64;
        let a_t = self.alphas_cumprod[t];
        let a_prev = if prev >= 0 {
            self.alphas_cumprod[prev as usize]
        } else {
            self.final_alpha_cumprod
        };
        let beta_t = 1.0 - a_t;
        // Scalars rounded to float32 exactly where diffusers' 0-d float32 tensors round them.
        let x0 = ((sample - (eps * beta_t.sqrt() as f64)?)? / a_t.sqrt() as f64)?;
        let x0 = if self.cfg.clip_sample {
            let r = self.cfg.clip_sample_range;
            x0.clamp(-r, r)?
        } else {
            x0
        };
        let dir = (eps * (1.0 - a_prev).sqrt() as f64)?;
        let prev_sample = ((&x0 * a_prev.sqrt() as f64)? + dir)?;
        Ok((prev_sample, x0))
    }
}
