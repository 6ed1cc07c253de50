//! Expert demonstrations for dexforge tasks.
//!
//! An [`Expert`] drives a task only through its action interface: normalised actions in
//! [-1, 1], with the task's own action noise on. It may read any privileged simulator state
//! (object poses, sites) from the environment, and a planner may simulate futures on its own
//! scratch environment restored from the episode state, but it never edits the scene, welds,
//! teleports or changes contacts: it faces the same scene and rules as a policy.
//!
//! Each task's expert lives in `experts/<task>.rs`; [`expert_for`] finds it by task name.

#![warn(missing_docs)]

pub mod experts;
pub mod stats;

pub use experts::{EXPERTS, expert_for};

use dexforge_envs::{Env, EnvError};

/// A controller that solves a task from privileged state.
pub trait Expert: Send {
    /// Called right after every reset, before the first action of the episode.
    fn reset(&mut self, env: &Env) -> Result<(), EnvError>;
    /// The next normalised action (length `env.spec().action_dim`).
    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError>;
}

/// The outcome of one expert episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Episode {
    /// The reset seed.
    pub seed: u64,
    /// The actions as applied (after the task's action noise and clipping), one per step.
    pub actions: Vec<Vec<f64>>,
    /// Control steps taken.
    pub steps: usize,
    /// Steps on which the per-step goal held.
    pub goal_steps: usize,
    /// Episode success by the task's rule.
    pub success: bool,
}

/// Runs `expert` in `env` from the reset of `seed` until the episode rule is satisfied, the
/// episode terminates, or the horizon is reached.
pub fn run_episode(env: &mut Env, expert: &mut dyn Expert, seed: u64) -> Result<Episode, EnvError> {
    env.reset(seed);
    expert.reset(env)?;
    let mut actions = Vec::new();
    loop {
        let a = expert.act(env)?;
        let step = env.step(&a)?;
        actions.push(env.last_action().to_vec());
        let info = step.info;
        if info.success || info.terminated || info.truncated {
            return Ok(Episode {
                seed,
                actions,
                steps: info.steps,
                goal_steps: info.goal_steps,
                success: info.success,
            });
        }
    }
}
