//! The policy a run trains, behind one face: the MLP of the R3M harness, or the DiT diffusion
//! policy (observation windows, action chunks executed at the control rate). Each trains on
//! [`Samples`], saves and restores its whole training state, and acts on a batch of rollouts.

use std::collections::VecDeque;
use std::path::Path;

use dexforge_policies::{
    Device, DitConfig, DitPolicy, DitTrainConfig, DitTrainer, MlpConfig, MlpPolicy, MlpTrainer,
    ObsWindow, Rng, RngState, Standardisation, Tensor, mlp::BcDataset,
};

use crate::EvalError;
use crate::demos::Samples;
use crate::spec::{ActionScaling, DitSpec, EvalSpec, PolicyKind};

/// A policy being trained.
pub enum Trainer {
    /// Behaviour cloning with the MLP.
    Mlp {
        /// The trainer (weights, Adam, minibatch generator).
        trainer: MlpTrainer,
        /// Its samples as tensors.
        data: BcDataset,
        /// Where the model and its samples live.
        device: Device,
    },
    /// The DiT diffusion policy.
    Dit {
        /// The trainer (weights, Adam with its schedule, noise and dropout generator).
        trainer: DitTrainer,
        /// Its samples, observations normalised.
        data: DitData,
        /// Draws the minibatches.
        sampler: Rng,
        /// Samples per minibatch.
        batch: usize,
        /// Actions of each chunk executed before the next inference.
        execute: usize,
        /// Where the model lives (its inputs are built there).
        device: Device,
    },
}

/// The DiT's training samples: observations (features then proprioception) standardised by
/// their mean and deviation over the demonstrations, actions as they are (in [-1, 1]).
pub struct DitData {
    obs: Vec<f32>,
    actions: Vec<f32>,
    /// Per sample, the first and one-past-last sample of its episode.
    bounds: Vec<(usize, usize)>,
    obs_dim: usize,
    action_dim: usize,
    norm: Standardisation,
}

impl DitData {
    fn new(s: &Samples) -> Result<DitData, EvalError> {
        let n = s.len();
        let d = s.dim + s.proprio_dim;
        let mut obs = Vec::with_capacity(n * d);
        for i in 0..n {
            obs.extend_from_slice(&s.features[i * s.dim..(i + 1) * s.dim]);
            obs.extend_from_slice(&s.proprio[i * s.proprio_dim..(i + 1) * s.proprio_dim]);
        }
        // A constant input (a joint that never moves in the demonstrations) is centred only.
        let norm = Standardisation::of(&obs, d)?;
        norm.apply(&mut obs);
        let mut bounds = Vec::with_capacity(n);
        let mut start = 0;
        for &end in &s.episode_ends {
            bounds.extend(std::iter::repeat_n((start, end), end - start));
            start = end;
        }
        Ok(DitData {
            obs,
            actions: s.actions.clone(),
            bounds,
            obs_dim: d,
            action_dim: s.action_dim,
            norm,
        })
    }

    /// Observation windows `[B, window, obs_dim]` and action chunks `[B, chunk, action_dim]`
    /// of samples `idx`: the window ends at the sample, the chunk starts there; both are
    /// padded at the episode's ends with its first observation and its last action, as
    /// Diffusion Policy pads.
    fn batch(
        &self,
        idx: &[usize],
        window: usize,
        chunk: usize,
        device: &Device,
    ) -> Result<(Tensor, Tensor), EvalError> {
        let (d, a) = (self.obs_dim, self.action_dim);
        let mut o = Vec::with_capacity(idx.len() * window * d);
        let mut act = Vec::with_capacity(idx.len() * chunk * a);
        for &i in idx {
            let (start, end) = self.bounds[i];
            for k in 0..window {
                let j = (i + k + 1).saturating_sub(window).max(start);
                o.extend_from_slice(&self.obs[j * d..(j + 1) * d]);
            }
            for k in 0..chunk {
                let j = (i + k).min(end - 1);
                act.extend_from_slice(&self.actions[j * a..(j + 1) * a]);
            }
        }
        Ok((
            Tensor::from_vec(o, (idx.len(), window, d), device)?,
            Tensor::from_vec(act, (idx.len(), chunk, a), device)?,
        ))
    }

    /// Standardises an observation (features then proprioception) as the training data were.
    fn normalise(&self, features: &[f32], proprio: &[f32]) -> Vec<f32> {
        let mut o: Vec<f32> = features.iter().chain(proprio).copied().collect();
        self.norm.apply(&mut o);
        o
    }
}

fn dit_config(d: &DitSpec, obs_dim: usize, action_dim: usize) -> DitConfig {
    let mut c = DitConfig::new(obs_dim, action_dim);
    c.obs_window = d.obs_window;
    c.chunk = d.chunk;
    c.hidden = d.hidden;
    c.heads = d.heads;
    c.blocks = d.blocks;
    c.ff = d.ff;
    c.dropout = d.dropout;
    c
}

fn dit_train_config(spec: &EvalSpec) -> DitTrainConfig {
    DitTrainConfig {
        lr: spec.dit.lr,
        warmup_steps: spec.dit.warmup_steps,
        total_steps: spec.train_steps,
        ..DitTrainConfig::default()
    }
}

/// The minibatch generator's state, saved beside the DiT trainer's.
const SAMPLER: &str = "sampler.json";

impl Trainer {
    /// A fresh policy for `task`'s `samples`, initialised and sampled from `seed`.
    pub fn new(
        spec: &EvalSpec,
        task: &str,
        samples: &Samples,
        seed: u64,
    ) -> Result<Trainer, EvalError> {
        let device = spec.candle_device()?;
        match spec.policy {
            PolicyKind::Mlp => {
                let mut cfg = MlpConfig::new(samples.dim, samples.proprio_dim, samples.action_dim);
                if spec.mlp_actions_for(task) == ActionScaling::Standard {
                    cfg.action_norm =
                        Some(Standardisation::of(&samples.actions, samples.action_dim)?);
                }
                let data = bc_data(&cfg, samples, &device)?;
                let trainer = MlpTrainer::new(MlpPolicy::new(cfg, seed, &device)?, seed)?;
                Ok(Trainer::Mlp {
                    trainer,
                    data,
                    device,
                })
            }
            PolicyKind::Dit => {
                let data = DitData::new(samples)?;
                let cfg = dit_config(&spec.dit, data.obs_dim, data.action_dim);
                let policy = DitPolicy::new(cfg, seed, &device)?;
                Ok(Trainer::Dit {
                    trainer: DitTrainer::new(policy, dit_train_config(spec), seed)?,
                    data,
                    // Its own stream, so minibatch order does not shift with the noise draws.
                    sampler: Rng::new(seed ^ 0x5a3d_1e9b),
                    batch: spec.dit.batch_size,
                    execute: spec.dit.execute.unwrap_or(spec.dit.chunk),
                    device,
                })
            }
        }
    }

    /// The training state saved by [`Trainer::save`] in `dir`.
    pub fn load(spec: &EvalSpec, samples: &Samples, dir: &Path) -> Result<Trainer, EvalError> {
        let device = spec.candle_device()?;
        match spec.policy {
            PolicyKind::Mlp => {
                let trainer = MlpTrainer::load_state(dir, &device)?;
                let data = bc_data(trainer.policy().config(), samples, &device)?;
                Ok(Trainer::Mlp {
                    trainer,
                    data,
                    device,
                })
            }
            PolicyKind::Dit => {
                let p = dir.join(SAMPLER);
                let text = dexforge_io::read_to_string(&p, dexforge_io::METADATA)
                    .map_err(|e| EvalError::io(&p, e))?;
                let state: RngState =
                    serde_json::from_str(&text).map_err(|e| EvalError::io(&p, e))?;
                let sampler = Rng::from_state(&state)
                    .ok_or_else(|| EvalError::io(&p, "not a generator state"))?;
                Ok(Trainer::Dit {
                    trainer: DitTrainer::load_state(dir, &device)?,
                    data: DitData::new(samples)?,
                    sampler,
                    batch: spec.dit.batch_size,
                    execute: spec.dit.execute.unwrap_or(spec.dit.chunk),
                    device,
                })
            }
        }
    }

    /// Gradient steps taken.
    pub fn steps(&self) -> usize {
        match self {
            Trainer::Mlp { trainer, .. } => trainer.steps(),
            Trainer::Dit { trainer, .. } => trainer.steps(),
        }
    }

    /// `n` more gradient steps; each step's loss.
    pub fn fit(&mut self, n: usize) -> Result<Vec<f32>, EvalError> {
        match self {
            Trainer::Mlp { trainer, data, .. } => Ok(trainer.fit(data, n)?),
            Trainer::Dit {
                trainer,
                data,
                sampler,
                batch,
                device,
                ..
            } => {
                let cfg = trainer.policy().config().clone();
                let mut losses = Vec::with_capacity(n);
                for _ in 0..n {
                    let idx = sampler.indices(*batch, data.bounds.len());
                    let (o, a) = data.batch(&idx, cfg.obs_window, cfg.chunk, device)?;
                    losses.push(trainer.train_step(&o, &a)?);
                }
                Ok(losses)
            }
        }
    }

    /// Saves the whole training state into `dir`.
    pub fn save(&self, dir: &Path) -> Result<(), EvalError> {
        match self {
            Trainer::Mlp { trainer, .. } => Ok(trainer.save_state(dir)?),
            Trainer::Dit {
                trainer, sampler, ..
            } => {
                trainer.save_state(dir)?;
                let p = dir.join(SAMPLER);
                let text = serde_json::to_string(&sampler.state())
                    .map_err(|e| EvalError::Invalid(e.to_string()))?;
                std::fs::write(&p, text).map_err(|e| EvalError::io(&p, e))
            }
        }
    }

    /// What acts in one evaluation of `n` rollouts: fresh observation windows and action
    /// queues, diffusion noise drawn from `seed`.
    pub fn actor(&self, n: usize, seed: u64) -> Actor<'_> {
        match self {
            Trainer::Mlp {
                trainer, device, ..
            } => Actor::Mlp {
                policy: trainer.policy(),
                device: device.clone(),
            },
            Trainer::Dit {
                trainer,
                data,
                execute,
                device,
                ..
            } => {
                let cfg = trainer.policy().config();
                Actor::Dit {
                    policy: trainer.policy(),
                    data,
                    windows: vec![ObsWindow::new(cfg.obs_window, cfg.obs_dim); n],
                    queues: vec![VecDeque::new(); n],
                    rng: Rng::new(seed ^ 0xd1f5_eed5),
                    execute: (*execute).clamp(1, cfg.chunk),
                    device: device.clone(),
                }
            }
        }
    }
}

fn bc_data(cfg: &MlpConfig, s: &Samples, device: &Device) -> Result<BcDataset, EvalError> {
    Ok(BcDataset::new(
        cfg,
        &s.features,
        &s.proprio,
        s.proprio_dim,
        &s.actions,
        device,
    )?)
}

/// A trained policy acting on the rollouts of one evaluation.
pub enum Actor<'a> {
    /// One action per observation.
    Mlp {
        /// The policy.
        policy: &'a MlpPolicy,
        /// Where it lives.
        device: Device,
    },
    /// A chunk of actions per inference, executed one per control step.
    Dit {
        /// The policy.
        policy: &'a DitPolicy,
        /// Its normalisation.
        data: &'a DitData,
        /// Per rollout, its last observations.
        windows: Vec<ObsWindow>,
        /// Per rollout, the actions of its chunk not executed yet.
        queues: Vec<VecDeque<Vec<f32>>>,
        /// Diffusion noise.
        rng: Rng,
        /// Actions of a chunk executed before the next inference.
        execute: usize,
        /// Where the policy lives.
        device: Device,
    },
}

impl Actor<'_> {
    /// The actions (`live.len() x action_dim`) of the rollouts `live` (indices into the
    /// evaluation's batch), given their features and proprioception, row-major.
    pub fn act(
        &mut self,
        live: &[usize],
        features: &[f32],
        proprio: &[f32],
    ) -> Result<Vec<f32>, EvalError> {
        let k = live.len().max(1);
        match self {
            Actor::Mlp { policy, device } => {
                let f = Tensor::from_slice(features, (live.len(), features.len() / k), device)?;
                let p = Tensor::from_slice(proprio, (live.len(), proprio.len() / k), device)?;
                Ok(policy.act_batch(&f, &p)?.flatten_all()?.to_vec1::<f32>()?)
            }
            Actor::Dit {
                policy,
                data,
                windows,
                queues,
                rng,
                execute,
                device,
            } => {
                let (fd, pd) = (features.len() / k, proprio.len() / k);
                for (r, &i) in live.iter().enumerate() {
                    let o = data.normalise(
                        &features[r * fd..(r + 1) * fd],
                        &proprio[r * pd..(r + 1) * pd],
                    );
                    windows[i].push(&o)?;
                }
                // The rollouts whose chunk is used up infer together, in one batch.
                let need: Vec<usize> = live
                    .iter()
                    .copied()
                    .filter(|&i| queues[i].is_empty())
                    .collect();
                if !need.is_empty() {
                    let obs: Vec<Tensor> = need
                        .iter()
                        .map(|&i| windows[i].tensor(device))
                        .collect::<Result<_, _>>()?;
                    let chunks = policy
                        .act_chunk(&Tensor::cat(&obs, 0)?, rng)?
                        .to_vec3::<f32>()?;
                    for (&i, chunk) in need.iter().zip(chunks) {
                        queues[i].extend(chunk.into_iter().take(*execute));
                    }
                }
                let mut out = Vec::new();
                for &i in live {
                    out.extend(queues[i].pop_front().unwrap_or_default());
                }
                Ok(out)
            }
        }
    }
}
