//! `dexforge bench eval`: one protocol evaluation of a state policy against its two
//! references, in alternating rounds of one run: the physics floor (the same environment
//! steps as raw `mj_step` calls on as many threads) and the serial Python loop of the R3M
//! harness (one gymnasium-robotics environment and a torch MLP of the same shape).

use dexforge::envs::task::Data;
use dexforge::envs::{Batch, TaskSpec};
use dexforge::eval::features::FeatureSource;
use dexforge::eval::policy::Actor;
use dexforge::eval::rollout::{Outcome, Rollouts};
use dexforge::eval::spec::RenderSpec;
use dexforge::mjcf::mujoco_rs::prelude::{MjData, MjModel};
use dexforge_policies::Device;
use dexforge_policies::mlp::{MlpConfig, MlpPolicy};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// The first evaluation seed of the protocol: rollout `i` resets with seed 1,000,000 + i.
const EVAL_SEED: u64 = 1_000_000;

/// What one run measures.
pub struct EvalBench {
    /// Task.
    pub task: String,
    /// Rollouts per evaluation.
    pub rollouts: usize,
    /// Horizon of each rollout (control steps).
    pub steps: usize,
    /// Seed of the freshly initialised MLP.
    pub policy_seed: u64,
    /// Timed rounds (after one warm-up round of each side).
    pub rounds: usize,
    /// Interpreter with gymnasium-robotics and torch for the serial reference loop.
    pub python: Option<PathBuf>,
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The controls a policy's normalised action sets, as [`dexforge::envs::Env::step`] maps it
/// (no action noise: the floor replays what the policy asked for).
fn controls(model: &MjModel, action: &[f32]) -> Vec<f64> {
    action
        .iter()
        .zip(model.actuator_ctrlrange())
        .map(|(&x, r)| 0.5 * (r[0] + r[1]) + (x as f64).clamp(-1.0, 1.0) * 0.5 * (r[1] - r[0]))
        .collect()
}

/// The floor's environments: per rollout its seed's scene compiled in, a fresh `MjData`, and
/// the controls of every step it ran in the recorded evaluation.
struct Floor {
    envs: Vec<(Data, Vec<Vec<f64>>)>,
    frame_skip: usize,
    threads: usize,
}

impl Floor {
    fn new(spec: &TaskSpec, actions: &[Vec<Vec<f32>>], threads: usize) -> Result<Floor, String> {
        let mut envs = Vec::new();
        for (i, acts) in actions.iter().enumerate() {
            let model = dexforge::envs::scene_for_seed(spec.name, Batch::env_seed(EVAL_SEED, i))
                .map_err(err)?
                .compile()
                .map_err(err)?;
            let ctrl = acts.iter().map(|a| controls(&model, a)).collect();
            envs.push((MjData::new(Arc::new(model)), ctrl));
        }
        Ok(Floor {
            envs,
            frame_skip: spec.frame_skip,
            threads,
        })
    }

    /// Every rollout from its reset pose through its controls, `frame_skip` raw `mj_step`
    /// calls per control step; the threads take whole rollouts from a shared queue, so the
    /// floor gets the best spread of the work there is.
    fn run(&mut self) {
        let skip = self.frame_skip;
        let queue = Mutex::new(self.envs.iter_mut());
        std::thread::scope(|s| {
            for _ in 0..self.threads {
                s.spawn(|| {
                    loop {
                        let next = queue.lock().unwrap_or_else(|e| e.into_inner()).next();
                        let Some((data, ctrl)) = next else { return };
                        data.reset();
                        data.forward();
                        for c in ctrl.iter() {
                            data.ctrl_mut().copy_from_slice(c);
                            for _ in 0..skip {
                                data.step();
                            }
                        }
                    }
                });
            }
        });
    }
}

/// The serial reference loop, a Python process that runs one evaluation per request.
struct Reference {
    child: Child,
    input: Option<ChildStdin>,
    output: BufReader<ChildStdout>,
}

impl Reference {
    fn start(python: &Path, b: &EvalBench, proprio_dim: usize) -> Result<Reference, String> {
        let script =
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scripts/bench_reference.py");
        let mut child = Command::new(python)
            .arg(&script)
            .args([
                "eval".to_string(),
                b.task.clone(),
                b.rollouts.to_string(),
                b.steps.to_string(),
                proprio_dim.to_string(),
                b.policy_seed.to_string(),
            ])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .map_err(|e| format!("{}: {e}", python.display()))?;
        let input = child
            .stdin
            .take()
            .ok_or("the reference process has no stdin")?;
        let output = BufReader::new(
            child
                .stdout
                .take()
                .ok_or("the reference process has no stdout")?,
        );
        Ok(Reference {
            child,
            input: Some(input),
            output,
        })
    }

    /// One evaluation: its seconds and its control steps.
    fn round(&mut self) -> Result<(f64, usize), String> {
        let input = self.input.as_mut().ok_or("the reference loop was closed")?;
        writeln!(input, "run")
            .and_then(|_| input.flush())
            .map_err(|e| format!("the reference loop stopped: {e}"))?;
        let mut line = String::new();
        self.output
            .read_line(&mut line)
            .map_err(|e| format!("the reference loop: {e}"))?;
        let mut parts = line.split_whitespace();
        match (
            parts.next().and_then(|s| s.parse().ok()),
            parts.next().and_then(|s| s.parse().ok()),
        ) {
            (Some(secs), Some(steps)) => Ok((secs, steps)),
            _ => Err(format!(
                "the reference loop printed '{}' (its errors are above)",
                line.trim()
            )),
        }
    }
}

impl Drop for Reference {
    fn drop(&mut self) {
        // Closing its stdin ends the loop; then it is waited for, so no process is left.
        drop(self.input.take());
        let _ = self.child.wait();
    }
}

/// One evaluation on the dexforge side; with `record`, each rollout's actions are kept.
fn evaluate(
    envs: &mut Rollouts,
    source: &FeatureSource,
    policy: &MlpPolicy,
    mut record: Option<&mut Vec<Vec<Vec<f32>>>>,
) -> Result<Outcome, String> {
    let mut actor = Actor::Mlp {
        policy,
        device: Device::Cpu,
    };
    let render = RenderSpec::default();
    envs.run_with(source, "-", &render, EVAL_SEED, &mut |live, f, p| {
        let acts = actor.act(live, f, p)?;
        if let Some(rec) = record.as_deref_mut() {
            let a = acts.len() / live.len().max(1);
            for (row, &i) in acts.chunks(a).zip(live) {
                rec[i].push(row.to_vec());
            }
        }
        Ok(acts)
    })
    .map_err(err)
}

/// Runs the benchmark and prints its table.
pub fn run(b: EvalBench) -> Result<(), super::CliError> {
    let spec = dexforge::envs::spec(&b.task).map_err(err)?;
    let (p, a) = (spec.proprio_dim, spec.action_dim);
    // The batch's own choice: a thread per core, at most one per rollout.
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, b.rollouts.max(1));
    // The protocol's MLP on the state encoder's input (the observation after its
    // proprioceptive part, then the proprioception), freshly initialised: its small last
    // layer keeps the hand near its reset pose, so no rollout succeeds early and every one
    // runs the horizon on both sides.
    let cfg = MlpConfig::new(spec.obs_dim - p, p, a);
    let policy = MlpPolicy::new(cfg, b.policy_seed, &Device::Cpu).map_err(err)?;
    let source = FeatureSource::State {
        dim: spec.obs_dim - p,
    };
    let mut envs = Rollouts::with(&b.task, b.rollouts, Some(b.steps), None).map_err(err)?;
    let mut actions = vec![Vec::new(); b.rollouts];
    let first = evaluate(&mut envs, &source, &policy, Some(&mut actions))?;
    let steps: usize = first.steps.iter().sum();
    let mut floor = Floor::new(spec, &actions, threads)?;
    floor.run();
    let mut reference = match (&b.python, spec.reference.is_some()) {
        (Some(py), true) => Some(Reference::start(py, &b, p)?),
        _ => None,
    };
    if let Some(r) = reference.as_mut() {
        r.round()?;
    }
    let load = || {
        std::fs::read_to_string("/proc/loadavg")
            .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
            .unwrap_or_else(|_| "-".into())
    };
    let load_before = load();
    let (mut ours, mut phys, mut serial) = (Vec::new(), Vec::new(), Vec::new());
    let mut ref_steps = 0;
    for _ in 0..b.rounds.max(1) {
        let t = Instant::now();
        let out = evaluate(&mut envs, &source, &policy, None)?;
        ours.push(t.elapsed().as_secs_f64());
        if out != first {
            return Err(format!(
                "{}: the same evaluation gave other outcomes in another round",
                b.task
            )
            .into());
        }
        let t = Instant::now();
        floor.run();
        phys.push(t.elapsed().as_secs_f64());
        if let Some(r) = reference.as_mut() {
            let (secs, n) = r.round()?;
            serial.push(secs);
            ref_steps = n;
        }
    }
    drop(reference);
    let (ours, phys) = (median(ours), median(phys));
    say!(
        "task {}, {} rollouts x {} steps ({steps} control steps, {} x mj_step each), {threads} threads, state MLP seed {}; load average {load_before} before, {} after; median of {} rounds",
        b.task,
        b.rollouts,
        b.steps,
        spec.frame_skip,
        b.policy_seed,
        load(),
        b.rounds.max(1)
    );
    say!(
        "| dexforge eval (batched) s | physics floor ({threads} threads) s | dexforge / floor | serial reference loop s | dexforge / serial |"
    );
    say!("|---|---|---|---|---|");
    let (cell, ratio) = if serial.is_empty() {
        ("-".to_string(), "-".to_string())
    } else {
        let s = median(serial);
        // Per control step, should the two loops have run different numbers of steps.
        let r = (s / ref_steps as f64) / (ours / steps as f64);
        (format!("{s:.3} ({ref_steps} steps)"), format!("{r:.2}x"))
    };
    say!(
        "| {ours:.3} | {phys:.3} | {:.2} | {cell} | {ratio} |",
        phys / ours
    );
    Ok(())
}
