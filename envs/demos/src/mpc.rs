//! Demonstrations of any task that has a planning cost (every task file:
//! [`dexforge_envs::Env::planning_cost`], derived from its conditions or named in its
//! `[cost]` table) by model predictive control: the predictive sampler of [`crate::planner`]
//! replans from the real state every [`MpcConfig::replan_every`] control steps, on its own
//! scratch copy of the task, and the episode follows the plan in between.
//!
//! The expert is deterministic given the episode's start (its sample stream is derived from
//! the initial state), and plans on the thread it is called from: `dexforge demos --planner
//! mpc` runs one attempt per worker thread ([`crate::generate`]), so the same seed gives the
//! same episodes whatever the number of threads.

use crate::Expert;
use crate::planner::{Planner, PlannerConfig, holding};
use dexforge_envs::rng::Rng;
use dexforge_envs::{Env, EnvError};

/// What the episodes' metadata names as their source.
pub const SOURCE: &str = "mpc";

/// Settings of the MPC demonstrator: plain data.
#[derive(Clone, Debug, PartialEq)]
pub struct MpcConfig {
    /// The sampler: rollouts per replan, knots, steps per knot, perturbation, seed.
    pub planner: PlannerConfig,
    /// Control steps between replans (1: every step); the plan is followed in between.
    pub replan_every: usize,
}

impl Default for MpcConfig {
    /// 16 rollouts of 4 knots of 8 control steps (a 0.32 s horizon at 10 ms a step),
    /// perturbed by 0.2 (normalised units), replanned every 2 steps.
    fn default() -> Self {
        MpcConfig {
            planner: PlannerConfig {
                samples: 16,
                knots: 4,
                knot_steps: 8,
                sigma: 0.2,
                seed: 24,
            },
            replan_every: 2,
        }
    }
}

/// The MPC demonstrator of one environment's task.
struct Mpc {
    planner: Planner,
    replan_every: usize,
    /// Control steps taken in this episode.
    steps: usize,
}

/// Makes the MPC demonstrator for `env`'s task; an error for a task without a planning cost.
pub fn make(env: &Env, config: &MpcConfig) -> Result<Box<dyn Expert>, EnvError> {
    if env.planning_cost(env.last_action()).is_none() {
        return Err(EnvError::NoPlanningCost {
            task: env.spec().name,
        });
    }
    if config.replan_every == 0
        || config.planner.samples == 0
        || config.planner.knots == 0
        || config.planner.knot_steps == 0
    {
        return Err(EnvError::BadSetting {
            setting: "each of the MPC settings' samples, knots, steps per knot and steps between replans",
            must: "at least 1",
            got: format!("{config:?}"),
        });
    }
    Ok(Box::new(Mpc {
        planner: Planner::new(env, config.planner.clone())?,
        replan_every: config.replan_every,
        steps: 0,
    }))
}

/// The cost the planner minimises: the task's own.
fn cost(env: &Env, previous: &[f64]) -> f64 {
    env.planning_cost(previous).unwrap_or(0.0)
}

/// A sample stream for an episode, from its start (joints and randomised scene): the same
/// start, the same stream.
fn stream(env: &Env) -> u64 {
    let s = env.get_state();
    s.qpos
        .iter()
        .chain(&s.qvel)
        .chain(s.scene.values().flatten())
        .fold(0x6d70_63u64, |h, x| Rng::derive(h, x.to_bits()))
}

impl Expert for Mpc {
    fn reset(&mut self, env: &Env) -> Result<(), EnvError> {
        self.planner.reset(&holding(env), stream(env));
        self.steps = 0;
        Ok(())
    }

    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError> {
        if self.steps % self.replan_every == 0 {
            self.planner.replan(env, &cost, None)?;
        }
        self.steps += 1;
        Ok(self.planner.advance())
    }
}
