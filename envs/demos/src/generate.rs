//! Demonstration datasets from an expert: seeded episodes run in parallel, the successful
//! ones stored until enough are, in the layout of [`crate::frames`].
//!
//! Attempt `k` resets with seed [`attempt_seed`]`(seed, k)` and a fresh expert. Attempts run
//! on worker threads (one environment each), but they are judged and stored strictly in the
//! order of `k`: the dataset holds the first `n` successful attempts (and, with `keep_failed`,
//! the failed attempts before the last of them), whatever the threads' timing. The same seed
//! gives the same dataset.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Condvar, Mutex, mpsc};

use dexforge_datasets::{EpisodeBuffer, Reals, ZarrFormat};
use dexforge_envs::{Batch, Env, EnvError};

use crate::frames::{EpisodeMeta, FrameWriter, commit, open_for, reals_of};
use crate::{Error, Expert, run_episode_until};

/// Makes an expert for an environment of its task.
pub type ExpertFactory = dyn Fn(&Env) -> Result<Box<dyn Expert>, EnvError> + Sync;

/// What to generate.
#[derive(Clone, Debug)]
pub struct Options {
    /// Successful episodes to store.
    pub n: usize,
    /// The seed of attempt 0 (see [`attempt_seed`]).
    pub seed: u64,
    /// Cameras whose images every step stores.
    pub cameras: Vec<String>,
    /// Image size (square), pixels.
    pub size: usize,
    /// Also store failed attempts (flagged `success: false`).
    pub keep_failed: bool,
    /// Worker threads (each with its own environment).
    pub threads: usize,
    /// Attempts after which generation gives up short of `n` successes.
    pub max_attempts: usize,
    /// Run every episode to its horizon instead of stopping at the success step.
    pub whole_episodes: bool,
    /// The action noise (normalised units) to run with; `None`: the task's own.
    pub action_noise: Option<f64>,
    /// What the episodes' metadata names as their source (`expert`, `dapg-policy`).
    pub source: String,
    /// The dtype of the stored reals (a dataset that exists keeps its own; see
    /// [`crate::frames`]).
    pub reals: Reals,
    /// The zarr format of a new dataset.
    pub zarr_format: ZarrFormat,
}

impl Options {
    /// `n` episodes from seed 0, no cameras, every core, up to `20 n` attempts, each stopped
    /// at its success step, with the task's own action noise; source `expert`; float32 reals in
    /// a zarr v2 dataset.
    pub fn new(n: usize) -> Options {
        Options {
            n,
            seed: 0,
            cameras: Vec::new(),
            size: 84,
            keep_failed: false,
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            max_attempts: 20 * n.max(1),
            whole_episodes: false,
            action_noise: None,
            source: "expert".into(),
            reals: Reals::Float32,
            zarr_format: ZarrFormat::V2,
        }
    }
}

/// The reset seed of attempt `k`: `seed + k`, the seeds a [`Batch`] of environments gets.
pub fn attempt_seed(seed: u64, k: usize) -> u64 {
    Batch::env_seed(seed, k)
}

/// Counts so far, in attempt order.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Tally {
    /// Attempts judged.
    pub attempts: usize,
    /// Successful ones.
    pub successes: usize,
    /// Episodes appended to the dataset.
    pub stored: usize,
    /// Steps appended.
    pub steps: usize,
}

impl Tally {
    /// Successes per attempt (0 before the first attempt).
    pub fn success_rate(&self) -> f64 {
        self.successes as f64 / self.attempts.max(1) as f64
    }
}

/// One finished attempt.
struct Done {
    frames: EpisodeBuffer,
    meta: EpisodeMeta,
}

/// Runs attempt `k` in `env`.
fn attempt(env: &mut Env, make: &ExpertFactory, opts: &Options, k: usize) -> Result<Done, Error> {
    let seed = attempt_seed(opts.seed, k);
    let mut writer = FrameWriter::new(env, &opts.cameras, opts.size, opts.reals)?;
    env.reset(seed);
    let init_state = env.get_state();
    let mut expert = make(env)?;
    let ep = run_episode_until(
        env,
        expert.as_mut(),
        seed,
        &mut writer,
        !opts.whole_episodes,
    )?;
    Ok(Done {
        frames: writer.into_episode(),
        meta: EpisodeMeta {
            source: opts.source.clone(),
            seed: Some(seed),
            source_index: None,
            init_state,
            steps: ep.steps,
            goal_steps: ep.goal_steps,
            success: ep.success,
            goal_steps_in_horizon: None,
            success_in_horizon: None,
        },
    })
}

/// Which attempt a worker takes next, and how far ahead of the judged ones it may run.
struct Queue {
    next: usize,
    judged: usize,
    stop: bool,
}

/// The queue, whether or not a worker panicked while holding it (its counters stay whole).
fn lock(q: &Mutex<Queue>) -> std::sync::MutexGuard<'_, Queue> {
    q.lock().unwrap_or_else(|p| p.into_inner())
}

/// Generates demonstrations of `task` with experts from `make` into the dataset at `out`
/// (created when missing; episodes are appended, each committed whole). `progress` sees the
/// tally after every judged attempt. An error when `max_attempts` attempts give fewer than `n`
/// successes (what was stored stays).
pub fn generate(
    task: &str,
    make: &ExpertFactory,
    out: &Path,
    opts: &Options,
    progress: &mut dyn FnMut(&Tally),
) -> Result<Tally, Error> {
    let env = Env::new(task)?;
    let writer = FrameWriter::new(&env, &opts.cameras, opts.size, opts.reals)?;
    let mut dataset = open_for(out, &env, writer.schema(), opts.zarr_format)?;
    drop(env);
    // Episodes appended to a dataset are recorded in its dtype.
    let opts = &Options {
        reals: reals_of(&dataset, opts.reals),
        ..opts.clone()
    };
    let threads = opts.threads.max(1);
    // Finished attempts wait in memory until all before them are judged: bounded.
    let window = 2 * threads;
    let queue = (
        Mutex::new(Queue {
            next: 0,
            judged: 0,
            stop: opts.n == 0,
        }),
        Condvar::new(),
    );
    let (tx, rx) = mpsc::channel::<(usize, Result<Done, Error>)>();
    let mut tally = Tally::default();
    let result = std::thread::scope(|scope| -> Result<(), Error> {
        for _ in 0..threads {
            let (tx, queue) = (tx.clone(), &queue);
            scope.spawn(move || {
                let made = Env::new(task).and_then(|mut e| {
                    if let Some(sigma) = opts.action_noise {
                        e.set_action_noise(sigma)?;
                    }
                    Ok(e)
                });
                let mut env = match made {
                    Ok(e) => e,
                    Err(e) => {
                        let _ = tx.send((usize::MAX, Err(e.into())));
                        return;
                    }
                };
                loop {
                    let k = {
                        let mut q = lock(&queue.0);
                        while !q.stop
                            && (q.next >= q.judged + window || q.next >= opts.max_attempts)
                        {
                            q = queue.1.wait(q).unwrap_or_else(|p| p.into_inner());
                        }
                        if q.stop {
                            return;
                        }
                        q.next += 1;
                        q.next - 1
                    };
                    if tx.send((k, attempt(&mut env, make, opts, k))).is_err() {
                        return;
                    }
                }
            });
        }
        drop(tx);
        let stop = |queue: &(Mutex<Queue>, Condvar)| {
            lock(&queue.0).stop = true;
            queue.1.notify_all();
        };
        let mut pending = BTreeMap::new();
        let outcome = (|| {
            while tally.successes < opts.n && tally.attempts < opts.max_attempts {
                let Ok((k, done)) = rx.recv() else {
                    return Err(Error::Invalid("every worker stopped".into()));
                };
                pending.insert(k, done);
                while let Some(done) = pending.remove(&tally.attempts) {
                    let k = tally.attempts;
                    let done = done.map_err(|e| {
                        Error::Invalid(format!(
                            "{task}: attempt {k} (seed {}): {e}",
                            attempt_seed(opts.seed, k)
                        ))
                    })?;
                    tally.attempts += 1;
                    if done.meta.success {
                        tally.successes += 1;
                    }
                    if done.meta.success || opts.keep_failed {
                        commit(&mut dataset, &done.frames, &done.meta)?;
                        tally.stored += 1;
                        tally.steps += done.meta.steps;
                    }
                    {
                        lock(&queue.0).judged = tally.attempts;
                        queue.1.notify_all();
                    }
                    progress(&tally);
                    if tally.successes == opts.n || tally.attempts == opts.max_attempts {
                        break;
                    }
                }
                // A worker that could not start reports with index usize::MAX.
                if let Some(Err(_)) = pending.get(&usize::MAX) {
                    let Some(Err(e)) = pending.remove(&usize::MAX) else {
                        unreachable!("checked above")
                    };
                    return Err(e);
                }
            }
            Ok(())
        })();
        stop(&queue);
        outcome
    });
    result?;
    if tally.successes < opts.n {
        return Err(Error::Invalid(format!(
            "{task}: {} successes in {} attempts (success rate {:.0} %), {} wanted; {} episodes stored in {}",
            tally.successes,
            tally.attempts,
            100.0 * tally.success_rate(),
            opts.n,
            tally.stored,
            out.display()
        )));
    }
    Ok(tally)
}
