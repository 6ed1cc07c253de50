//! [`Batch`]: N environments of one task stepped in parallel on all cores.
//!
//! All environments share one compiled model; each has its own `MjData` and scene parameters.
//! Each stepping thread (the caller and the `crate::pool` workers) owns a physics copy of
//! the model into which it writes the parameters of the environment it is about to step (see
//! [`crate::episode`]), so results do not depend on how environments are spread over threads.
//! Every environment runs the same episode core as [`crate::Env`].

use crate::EnvError;
use crate::episode::{
    ActionAt, EnvState, Seeding, Shared, Slot, StepInfo, check_action, check_horizon, check_noise,
    check_seeding,
};
use crate::pool::Pool;
use crate::task::{RewardKind, TaskSpec};
use dexforge_mjcf::mujoco_rs::prelude::MjModel;
use std::sync::{Arc, Mutex};

/// The outputs of one batched step, as contiguous arrays (env-major).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BatchStep {
    /// Observations, `n * obs_dim`.
    pub obs: Vec<f64>,
    /// Rewards, `n` (0 for an environment that was not stepped).
    pub reward: Vec<f64>,
    /// Per-step goal, `n`.
    pub goal_achieved: Vec<bool>,
    /// Episode ended early (divergence or abort), `n`.
    pub terminated: Vec<bool>,
    /// Episode reached the horizon, `n`.
    pub truncated: Vec<bool>,
    /// Episode success so far by the task's rule, `n`.
    pub success: Vec<bool>,
    /// Everything each environment's step reported (sub-conditions, divergence), `n`.
    pub info: Vec<StepInfo>,
}

/// N environments of one task. A batch is `Send`: it can be stepped from any thread.
pub struct Batch {
    shared: Arc<Shared>,
    slots: Vec<Slot>,
    physics: Vec<MjModel>,
    pool: Pool,
}

impl Batch {
    /// `n` environments of task `name`, stepped on `threads` threads (default: all cores).
    pub fn new(name: &str, n: usize, threads: Option<usize>) -> Result<Self, EnvError> {
        if n == 0 {
            return Err(EnvError::BadSetting {
                setting: "a batch's environment count",
                must: "at least 1",
                got: n.to_string(),
            });
        }
        let shared = Arc::new(Shared::of(crate::registry::get(name)?)?);
        let threads = threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |p| p.get()))
            .clamp(1, n);
        let mut physics: Vec<MjModel> = (0..threads).map(|_| shared.physics_copy()).collect();
        let mut first = Slot::new(&shared);
        // Each environment holds one MjData: its buffer, and the part of its arena a step
        // touches (the rest is reserved, never resident), measured on the reset pose with
        // room for more contacts.
        first.forward(&shared, &mut physics[0]);
        let per_env = {
            let d = first.data.ffi();
            (d.nbuffer + 4 * d.maxuse_arena) as u64 + (64 << 10)
        };
        crate::memory::check(
            &format!("a batch of {n} '{name}' environments"),
            per_env.saturating_mul(n as u64),
        )?;
        let slots = std::iter::once(first)
            .chain((1..n).map(|_| Slot::new(&shared)))
            .collect();
        let mut b = Batch {
            shared,
            slots,
            physics,
            pool: Pool::new(threads - 1),
        };
        b.reset(0);
        Ok(b)
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// Always false: a batch has at least one environment.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The task's numbers.
    pub fn spec(&self) -> &'static TaskSpec {
        self.shared.spec()
    }

    /// The box each action dimension lies in (see [`crate::Env::action_bounds`]).
    pub fn action_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.shared.task.action_bounds(self.spec().action_dim)
    }

    /// The compiled model every environment shares.
    pub fn model(&self) -> &MjModel {
        &self.shared.model
    }

    /// The simulation data of environment `i`.
    pub fn data(&self, i: usize) -> Result<&crate::task::Data, EnvError> {
        Ok(&self.slots[self.index(i)?].data)
    }

    /// The seed environment `i` gets from batch seed `seed`: `seed + i` (wrapping), as
    /// Gymnasium's vector environments seed theirs; [`crate::Env::reset`] with it reproduces
    /// that environment alone. (Neighbouring seeds give unrelated streams: the generator
    /// scrambles its seed.)
    pub fn env_seed(seed: u64, i: usize) -> u64 {
        seed.wrapping_add(i as u64)
    }

    /// Resets every environment; environment `i` draws from [`Batch::env_seed`]`(seed, i)`.
    /// Returns the observations (`n * obs_dim`).
    pub fn reset(&mut self, seed: u64) -> Vec<f64> {
        for (i, slot) in self.slots.iter_mut().enumerate() {
            slot.reset_seeded(&self.shared, &mut self.physics[0], Self::env_seed(seed, i));
        }
        self.observations()
    }

    /// `i` if the batch has an environment `i`.
    fn index(&self, i: usize) -> Result<usize, EnvError> {
        if i < self.slots.len() {
            Ok(i)
        } else {
            Err(EnvError::NoSuchEnv {
                index: i,
                len: self.slots.len(),
            })
        }
    }

    /// Resets environment `i` with its own `seed` (as [`crate::Env::reset`] would).
    pub fn reset_env(&mut self, i: usize, seed: u64) -> Result<(), EnvError> {
        let i = self.index(i)?;
        self.slots[i].reset_seeded(&self.shared, &mut self.physics[0], seed);
        Ok(())
    }

    /// The step info of environment `i`'s state as it is, without stepping: after a reset,
    /// the conditions at reset (as [`crate::Env::info`]).
    pub fn info(&self, i: usize) -> Result<crate::StepInfo, EnvError> {
        Ok(self.slots[self.index(i)?].info_now(&self.shared))
    }

    /// The episode state of environment `i` (see [`EnvState`]).
    pub fn get_state(&self, i: usize) -> Result<EnvState, EnvError> {
        Ok(self.slots[self.index(i)?].get_state(&self.shared))
    }

    /// Restores an episode state in environment `i`; its episode counters restart.
    pub fn set_state(&mut self, i: usize, state: &EnvState) -> Result<(), EnvError> {
        let i = self.index(i)?;
        self.slots[i].set_state(&self.shared, &mut self.physics[0], state, Some(i))
    }

    /// Adds Gaussian action noise of standard deviation `sigma` in every environment (see
    /// [`crate::Env::set_action_noise`]).
    pub fn set_action_noise(&mut self, sigma: f64) -> Result<(), EnvError> {
        check_noise(sigma)?;
        self.slots.iter_mut().for_each(|s| s.noise_sigma = sigma);
        Ok(())
    }

    /// Truncates every environment's episodes after `horizon` control steps (see
    /// [`crate::Env::set_horizon`]).
    pub fn set_horizon(&mut self, horizon: usize) -> Result<(), EnvError> {
        check_horizon(horizon)?;
        self.slots.iter_mut().for_each(|s| s.horizon = horizon);
        Ok(())
    }

    /// Chooses how every environment's seeded resets draw (see [`crate::Env::set_seeding`]);
    /// environment `i` of a reset with `s` is still seeded [`Batch::env_seed`]`(s, i)`.
    pub fn set_seeding(&mut self, seeding: Seeding) -> Result<(), EnvError> {
        check_seeding(&self.shared, seeding, crate::reference::tasks)?;
        self.slots.iter_mut().for_each(|s| s.seeding = seeding);
        Ok(())
    }

    /// Chooses the reward every environment's steps return (see [`crate::Env::set_reward`]).
    pub fn set_reward(&mut self, kind: RewardKind) {
        self.slots.iter_mut().for_each(|s| s.reward = kind);
    }

    /// The observation of environment `i`.
    pub fn observation(&self, i: usize) -> Result<&[f64], EnvError> {
        Ok(&self.slots[self.index(i)?].obs)
    }

    /// The last action environment `i` applied (see [`crate::Env::last_action`]).
    pub fn last_action(&self, i: usize) -> Result<&[f64], EnvError> {
        Ok(&self.slots[self.index(i)?].applied)
    }

    /// Renders environment `i` from a named camera, with `renderer` (created or replaced to
    /// fit the size and preset). The renderer stays outside the batch because it holds a GL
    /// context bound to one thread, while a batch may move between threads.
    pub fn render(
        &mut self,
        renderer: &mut Option<crate::render::Renderer>,
        i: usize,
        camera: &str,
        width: usize,
        height: usize,
        options: crate::RenderOptions,
    ) -> Result<crate::Image, EnvError> {
        let i = self.index(i)?;
        crate::render::render_with(
            renderer,
            &self.shared,
            &mut self.slots[i].data,
            camera,
            width,
            height,
            options,
        )
    }

    /// All observations, `n * obs_dim`.
    pub fn observations(&self) -> Vec<f64> {
        self.slots
            .iter()
            .flat_map(|s| s.obs.iter().copied())
            .collect()
    }

    /// Steps every environment with its action (`actions` is `n * action_dim`, env-major).
    pub fn step(&mut self, actions: &[f64]) -> Result<BatchStep, EnvError> {
        self.step_masked(actions, None)
    }

    /// Like [`Batch::step`], but environments whose `active` entry is false are not stepped
    /// (their action is ignored and their outputs describe their current state); used for
    /// autoreset, where an environment that just reset must not also step.
    pub fn step_masked(
        &mut self,
        actions: &[f64],
        active: Option<&[bool]>,
    ) -> Result<BatchStep, EnvError> {
        let spec = self.spec();
        let all = vec![true; self.slots.len()];
        let active = active.unwrap_or(&all);
        if active.len() != self.slots.len() {
            return Err(EnvError::MaskLen {
                task: spec.name,
                got: active.len(),
                envs: self.slots.len(),
            });
        }
        let a = spec.action_dim;
        if actions.len() != a * self.slots.len() {
            return Err(EnvError::ActionLen {
                task: spec.name,
                at: ActionAt::Batch {
                    envs: self.slots.len(),
                },
                got: actions.len(),
                expected: a * self.slots.len(),
            });
        }
        for (i, chunk) in actions.chunks(a).enumerate() {
            if active[i] {
                check_action(spec, chunk, ActionAt::Env(i))?;
            }
        }
        // Each thread steps its own contiguous block of environments, so an environment's data
        // stays in one core's cache from step to step; a thread whose block is done takes from
        // the back of the block with the most left. Their costs differ (contacts), and in an
        // evaluation the ones still running are unevenly spread, so fixed shares alone would
        // leave one thread waiting for the other. Each thread writes the environment's own
        // parameters into its physics copy before stepping it, so which thread steps which
        // environment does not change any result.
        let shared = &self.shared;
        let threads = self.physics.len();
        let items: Vec<Mutex<Option<_>>> = self
            .slots
            .iter_mut()
            .zip(actions.chunks(a))
            .zip(active)
            .map(|x| Mutex::new(Some(x)))
            .collect();
        let blocks = Mutex::new(Blocks::new(items.len(), threads));
        let step_queued = |thread: usize, model: &mut MjModel| {
            let mut done = Vec::new();
            loop {
                // Nothing panics while these locks are held, so they are never poisoned.
                let next = blocks
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .take(thread);
                let Some(i) = next else {
                    return done;
                };
                let item = items[i].lock().unwrap_or_else(|e| e.into_inner()).take();
                let Some(((slot, act), on)) = item else {
                    continue;
                };
                let info = if *on {
                    slot.step(shared, model, act)
                } else {
                    slot.idle_info(shared)
                };
                done.push((i, info));
            }
        };
        let (first, rest) = self
            .physics
            .split_first_mut()
            .expect("a batch has at least one thread");
        let mut outs: Vec<Vec<(usize, StepInfo)>> = (0..rest.len()).map(|_| Vec::new()).collect();
        let mut mine = Vec::new();
        let jobs: Vec<Box<dyn FnOnce() + Send + '_>> = rest
            .iter_mut()
            .zip(outs.iter_mut())
            .enumerate()
            .map(|(t, (model, out))| {
                let step_queued = &step_queued;
                Box::new(move || *out = step_queued(t + 1, model)) as Box<dyn FnOnce() + Send + '_>
            })
            .collect();
        // The calling thread steps the first block.
        self.pool.run(jobs, || mine = step_queued(0, first));
        let mut infos: Vec<Option<StepInfo>> = vec![None; self.slots.len()];
        for (i, info) in std::iter::once(mine).chain(outs).flatten() {
            infos[i] = Some(info);
        }
        let infos: Vec<StepInfo> = infos
            .into_iter()
            .map(|i| i.expect("the queue hands out every environment once"))
            .collect();
        Ok(BatchStep {
            obs: self.observations(),
            reward: infos.iter().map(|i| i.reward).collect(),
            goal_achieved: infos.iter().map(|i| i.goal_achieved).collect(),
            terminated: infos.iter().map(|i| i.terminated).collect(),
            truncated: infos.iter().map(|i| i.truncated).collect(),
            success: infos.iter().map(|i| i.success).collect(),
            info: infos,
        })
    }
}

/// Which environment each thread steps next: thread `t` walks its own contiguous block of the
/// `n` environments from the front, then takes from the back of the block with the most left.
#[derive(Debug)]
struct Blocks {
    /// Per thread, the next environment of its block and the end of the block.
    cursors: Vec<(usize, usize)>,
}

impl Blocks {
    fn new(n: usize, threads: usize) -> Blocks {
        let threads = threads.max(1);
        let cursors = (0..threads)
            .map(|t| (t * n / threads, (t + 1) * n / threads))
            .collect();
        Blocks { cursors }
    }

    fn take(&mut self, thread: usize) -> Option<usize> {
        match self.cursors.get_mut(thread) {
            Some((next, end)) if *next < *end => {
                *next += 1;
                Some(*next - 1)
            }
            _ => {
                let (_, end) = self
                    .cursors
                    .iter_mut()
                    .filter(|(n, e)| n < e)
                    .max_by_key(|(n, e)| *e - *n)?;
                *end -= 1;
                Some(*end)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Blocks;

    /// Every environment is handed out once; a thread walks its own block first, then takes
    /// from the back of the fullest other block.
    #[test]
    fn blocks_hand_out_every_environment_once_own_block_first() {
        for (n, threads) in [(50, 2), (7, 3), (2, 4), (0, 2), (9, 1)] {
            let mut b = Blocks::new(n, threads);
            let mut seen = vec![0; n];
            let mut t = 0;
            while let Some(i) = b.take(t % threads) {
                seen[i] += 1;
                t += 1;
            }
            assert!(seen.iter().all(|&c| c == 1), "{n} over {threads}: {seen:?}");
        }
        let mut b = Blocks::new(10, 2);
        assert_eq!(
            [b.take(0), b.take(1), b.take(1)],
            [Some(0), Some(5), Some(6)]
        );
        for _ in 0..3 {
            b.take(1);
        }
        // Thread 1's block (5-9) is done: it takes from the back of thread 0's.
        assert_eq!(b.take(1), Some(4));
        assert_eq!(b.take(0), Some(1));
    }
}
