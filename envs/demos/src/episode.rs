//! Running an expert through episodes: one episode ([`run_episode`] and its observed and
//! stopping variants), attempts until one succeeds ([`run_to_success`]), and an expert's
//! success over many seeds ([`success_stats`]).

use crate::Expert;
use crate::experts::{expert_for, expert_tasks};
use dexforge_envs::{Env, EnvError, StepInfo};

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

/// Sees every step of an episode: the state before the action, then the step's outcome
/// (a recorder writes its frames from these).
pub trait Observer {
    /// What goes wrong while observing (an environment error must fit in it).
    type Error: From<EnvError>;
    /// Called before each action, on the state the action is chosen from.
    fn before_step(&mut self, env: &mut Env) -> Result<(), Self::Error>;
    /// Called after each step (`env.last_action()` is the action as applied).
    fn after_step(&mut self, env: &Env, info: &StepInfo) -> Result<(), Self::Error>;
}

/// Observes nothing.
impl Observer for () {
    type Error = EnvError;
    fn before_step(&mut self, _env: &mut Env) -> Result<(), EnvError> {
        Ok(())
    }
    fn after_step(&mut self, _env: &Env, _info: &StepInfo) -> Result<(), EnvError> {
        Ok(())
    }
}

/// Runs `expert` in `env` from the reset of `seed` until the episode rule is satisfied, the
/// episode terminates, or the horizon is reached.
pub fn run_episode(env: &mut Env, expert: &mut dyn Expert, seed: u64) -> Result<Episode, EnvError> {
    run_episode_observed(env, expert, seed, &mut ())
}

/// [`run_episode`], with `observer` shown every step.
pub fn run_episode_observed<O: Observer>(
    env: &mut Env,
    expert: &mut dyn Expert,
    seed: u64,
    observer: &mut O,
) -> Result<Episode, O::Error> {
    run_episode_until(env, expert, seed, observer, true)
}

/// [`run_episode_observed`]; with `stop_at_success` false the episode runs on past success to
/// its horizon (or termination), as the R3M harness's demonstration paths do.
pub fn run_episode_until<O: Observer>(
    env: &mut Env,
    expert: &mut dyn Expert,
    seed: u64,
    observer: &mut O,
    stop_at_success: bool,
) -> Result<Episode, O::Error> {
    env.reset(seed);
    expert.reset(env)?;
    let mut actions = Vec::new();
    loop {
        observer.before_step(env)?;
        let a = expert.act(env)?;
        let step = env.step(&a)?;
        actions.push(env.last_action().to_vec());
        let info = step.info;
        observer.after_step(env, &info)?;
        if (stop_at_success && info.success) || info.terminated || info.truncated {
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

/// The expert of `env`'s task, or an error naming the tasks that have one.
fn expert_of(env: &Env) -> Result<Box<dyn Expert>, EnvError> {
    let task = env.spec().name;
    expert_for(task, env).ok_or_else(|| EnvError::NoExpert {
        task: task.to_string(),
        known: expert_tasks(),
    })?
}

/// Runs the expert of `env`'s task from each of `seeds` in turn until an episode succeeds,
/// and leaves `env` at that episode's success step (the state in which the task's goal
/// holds for the deciding time). None if no seed's episode succeeded.
pub fn run_to_success(
    env: &mut Env,
    seeds: impl IntoIterator<Item = u64>,
) -> Result<Option<Episode>, EnvError> {
    let mut expert = expert_of(env)?;
    for seed in seeds {
        let ep = run_episode(env, expert.as_mut(), seed)?;
        if ep.success {
            return Ok(Some(ep));
        }
    }
    Ok(None)
}

/// Success statistics of a task's expert over a set of seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct Stats {
    /// The task.
    pub task: String,
    /// Episodes run (one per seed).
    pub episodes: usize,
    /// Episodes that met the task's episode rule.
    pub successes: usize,
    /// `successes / episodes`.
    pub success_rate: f64,
    /// Mean control steps per episode (an episode ends at its success step).
    pub mean_steps: f64,
    /// Episodes per second of wall time on one core (this function runs on one thread).
    pub episodes_per_second: f64,
    /// The seeds whose episode failed.
    pub failed_seeds: Vec<u64>,
}

/// Runs the expert of `task` once from each seed's reset, on the calling thread, with the
/// task's own action noise or, if given, `noise` (standard deviation, normalised units).
pub fn success_stats(
    task: &str,
    seeds: impl IntoIterator<Item = u64>,
    noise: Option<f64>,
) -> Result<Stats, EnvError> {
    let mut env = Env::new(task)?;
    if let Some(sigma) = noise {
        env.set_action_noise(sigma)?;
    }
    let mut expert = expert_of(&env)?;
    let start = std::time::Instant::now();
    let (mut episodes, mut successes, mut steps) = (0, 0, 0);
    let mut failed_seeds = Vec::new();
    for seed in seeds {
        let ep = run_episode(&mut env, expert.as_mut(), seed)?;
        episodes += 1;
        steps += ep.steps;
        if ep.success {
            successes += 1;
        } else {
            failed_seeds.push(seed);
        }
    }
    let secs = start.elapsed().as_secs_f64();
    let n = episodes.max(1) as f64;
    Ok(Stats {
        task: task.to_string(),
        episodes,
        successes,
        success_rate: successes as f64 / n,
        mean_steps: steps as f64 / n,
        episodes_per_second: episodes as f64 / secs.max(1e-9),
        failed_seeds,
    })
}
