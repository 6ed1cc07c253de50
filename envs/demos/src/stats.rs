//! Success statistics of an expert over many seeds.

use crate::{expert_for, run_episode};
use dexforge_envs::{Env, EnvError};

/// How an expert did over a set of seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct Stats {
    /// The task.
    pub task: String,
    /// Episodes run, one per seed.
    pub episodes: usize,
    /// Episodes that met the task's episode rule.
    pub successes: usize,
    /// `successes / episodes`.
    pub success_rate: f64,
    /// Mean control steps per episode (an episode stops at the step its rule is met).
    pub mean_steps: f64,
    /// Episodes per second of wall time, on the calling thread (one core).
    pub episodes_per_second: f64,
    /// Seeds whose episode failed.
    pub failed_seeds: Vec<u64>,
}

/// Runs the expert of `task` from the reset of every seed in `seeds`, with the task's own
/// action noise, on the calling thread.
pub fn success_stats(task: &str, seeds: impl IntoIterator<Item = u64>) -> Result<Stats, EnvError> {
    let mut env = Env::new(task)?;
    let mut expert = expert_for(task, &env)
        .ok_or_else(|| EnvError::UnknownTask(format!("{task} (it has no expert)")))??;
    let start = std::time::Instant::now();
    let (mut episodes, mut successes, mut steps) = (0usize, 0usize, 0usize);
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
    let secs = start.elapsed().as_secs_f64().max(1e-9);
    let n = episodes.max(1) as f64;
    Ok(Stats {
        task: task.to_string(),
        episodes,
        successes,
        success_rate: successes as f64 / n,
        mean_steps: steps as f64 / n,
        episodes_per_second: episodes as f64 / secs,
        failed_seeds,
    })
}
