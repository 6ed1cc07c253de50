//! A sampling-based planner (predictive sampling): at every control step it rolls out a few
//! perturbed copies of its current action plan on its own scratch environment of the same
//! task, restored to the real environment's exact state, and keeps the cheapest.
//!
//! The plan is a sequence of knots, each held for `knot_steps` control steps; samples
//! perturb every knot with Gaussian noise in normalised action units. The real environment
//! is only read (its state is copied), never stepped or edited.

use dexforge_envs::rng::Rng;
use dexforge_envs::{Env, EnvError};

/// Planner settings.
#[derive(Clone, Debug, PartialEq)]
pub struct PlannerConfig {
    /// Rollouts per control step, the unperturbed plan included.
    pub samples: usize,
    /// Knots of the plan.
    pub knots: usize,
    /// Control steps each knot is held for (the horizon is `knots * knot_steps`).
    pub knot_steps: usize,
    /// Standard deviation of the knot perturbations (normalised action units).
    pub sigma: f64,
    /// Seed of the perturbation stream (the planner is deterministic given it).
    pub seed: u64,
}

/// The running cost of a rollout state after a step, given the action of the step before
/// (the state's own action is `Env::last_action`); lower is better.
pub type Cost<'a> = &'a dyn Fn(&Env, &[f64]) -> f64;

/// The normalised action that holds every actuated joint where it is in `env`'s state (each
/// actuator's target at its joint's position, clipped to its range): a plan's starting point.
pub fn holding(env: &Env) -> Vec<f64> {
    let m = env.model();
    let q = env.data().qpos();
    (0..m.actuator_ctrlrange().len())
        .map(|a| {
            let j = m.actuator_trnid()[a][0] as usize;
            let r = m.actuator_ctrlrange()[a];
            let v = q[m.jnt_qposadr()[j] as usize];
            ((v - 0.5 * (r[0] + r[1])) / (0.5 * (r[1] - r[0]))).clamp(-1.0, 1.0)
        })
        .collect()
}

/// The planner's scratch environment, restored from the real one's state before each plan.
struct Scratch(Env);

/// Predictive sampling over a task's own simulator.
pub struct Planner {
    scratch: Scratch,
    config: PlannerConfig,
    plan: Vec<Vec<f64>>,
    /// Steps taken since the first knot began.
    offset: usize,
    rng: Rng,
}

impl Planner {
    /// A planner for `env`'s task, with its own scratch environment.
    pub fn new(env: &Env, config: PlannerConfig) -> Result<Self, EnvError> {
        let mut scratch = Env::new(env.spec().name)?;
        // Futures are planned without the task's exploration noise.
        scratch.set_action_noise(0.0)?;
        Ok(Planner {
            scratch: Scratch(scratch),
            rng: Rng::new(config.seed),
            plan: Vec::new(),
            offset: 0,
            config,
        })
    }

    /// Starts a new episode with every knot at `action`.
    pub fn reset(&mut self, action: &[f64], seed: u64) {
        self.plan = vec![action.to_vec(); self.config.knots];
        self.offset = 0;
        self.rng = Rng::new(Rng::derive(self.config.seed, seed));
    }

    /// The plan's current knots.
    pub fn plan(&self) -> &[Vec<f64>] {
        &self.plan
    }

    /// Replans from `env`'s current state under `cost` and returns the next action.
    /// `bias` (if given) is blended into every perturbed sample's knots: the caller's
    /// scripted guess of a good action.
    pub fn act(
        &mut self,
        env: &Env,
        cost: Cost,
        bias: Option<&[f64]>,
    ) -> Result<Vec<f64>, EnvError> {
        self.replan(env, cost, bias)?;
        Ok(self.advance())
    }

    /// Replans from `env`'s current state under `cost` (see [`Planner::act`]), keeping the
    /// cheapest of the samples (the current plan among them) as the plan.
    pub fn replan(&mut self, env: &Env, cost: Cost, bias: Option<&[f64]>) -> Result<(), EnvError> {
        let state = env.get_state();
        // The action before a rollout's first step: the one the real episode applied last
        // (none yet at its start: the plan's own first action).
        let before = if env.info().steps > 0 {
            env.last_action().to_vec()
        } else {
            self.plan.first().cloned().unwrap_or_default()
        };
        let c = &self.config;
        let mut best = (f64::INFINITY, self.plan.clone());
        for s in 0..c.samples {
            let mut knots = self.plan.clone();
            if s > 0 {
                for k in &mut knots {
                    for (i, a) in k.iter_mut().enumerate() {
                        let centre = bias.map_or(*a, |b| 0.5 * (*a + b[i]));
                        *a = (centre + c.sigma * self.rng.normal()).clamp(-1.0, 1.0);
                    }
                }
            }
            self.scratch.0.set_state(&state)?;
            let mut total = 0.0;
            let mut previous = before.clone();
            'roll: for (ki, k) in knots.iter().enumerate() {
                let hold = if ki == 0 {
                    c.knot_steps - self.offset
                } else {
                    c.knot_steps
                };
                for _ in 0..hold {
                    let step = self.scratch.0.step(k)?;
                    total += cost(&self.scratch.0, &previous);
                    if step.info.terminated {
                        total += 1e6;
                        break 'roll;
                    }
                    previous.clone_from(k);
                }
            }
            if total < best.0 {
                best = (total, knots);
            }
        }
        self.plan = best.1;
        Ok(())
    }

    /// The plan's next action, the plan moving on by one control step.
    pub fn advance(&mut self) -> Vec<f64> {
        let c = &self.config;
        let action = self.plan[0].clone();
        self.offset += 1;
        if self.offset >= c.knot_steps {
            // The first knot is spent: shift, repeating the last knot at the end.
            self.plan.remove(0);
            let last = self.plan.last().cloned().unwrap_or_else(|| action.clone());
            self.plan.push(last);
            self.offset = 0;
        }
        action
    }
}
