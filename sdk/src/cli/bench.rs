//! `dexforge bench`: speed measurements, with the reference implementation run side by side
//! in the same invocation when a Python interpreter with it is given (`--python`).
//!
//! Every figure is the median of `--rounds` timed rounds, after one warm-up round.

use super::CliError;
use clap::{Args, Subcommand};
use dexforge::envs::rng::Rng;
use dexforge::envs::{Batch, Env, Quality, RenderOptions};
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

/// Speed measurements.
#[derive(Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    what: What,
    /// Python interpreter with the reference packages (mujoco, gymnasium-robotics); when
    /// given, the reference is measured in the same run.
    #[arg(long, global = true)]
    python: Option<PathBuf>,
    /// Timed rounds; the median is reported.
    #[arg(long, global = true, default_value_t = 5)]
    rounds: usize,
}

#[derive(Subcommand)]
enum What {
    /// One environment, no pixels: control steps/s of dexforge, of 5 raw mj_step calls on
    /// the same model (the floor), and of gymnasium-robotics' env.step.
    Step {
        /// Control steps per round.
        #[arg(long, default_value_t = 1000)]
        steps: usize,
    },
    /// Batched, no pixels: aggregate control steps/s of a dexforge Batch and of gymnasium's
    /// AsyncVectorEnv over the reference environment, for each N.
    Batch {
        /// Task.
        #[arg(long, default_value = "door")]
        task: String,
        /// Batch sizes.
        #[arg(long, value_delimiter = ',', default_value = "2,8,32")]
        n: Vec<usize>,
        /// Batched steps per round.
        #[arg(long, default_value_t = 100)]
        steps: usize,
    },
    /// One protocol evaluation of a state policy (the protocol's MLP, freshly initialised):
    /// seconds of `dexforge eval`'s batched rollouts, of the same environment steps as raw
    /// mj_step calls on as many threads (the floor), and, with --python (gymnasium-robotics
    /// and torch), of the R3M harness's serial loop over one environment; rounds alternate.
    Eval {
        /// Task.
        #[arg(long, default_value = "relocate")]
        task: String,
        /// Rollouts per evaluation.
        #[arg(long, default_value_t = 50)]
        rollouts: usize,
        /// Control steps per rollout (its horizon).
        #[arg(long, default_value_t = 200)]
        steps: usize,
        /// Seed of the policy's initial weights.
        #[arg(long, default_value_t = 0)]
        policy_seed: u64,
    },
    /// Retargeting: ms per frame of dexforge's vector retargeting of a keypoint sequence onto
    /// a URDF hand with a dex-retargeting config; writes the joint trajectory (.npy) and the
    /// joint names (.json beside it) for the side-by-side comparison (scripts/bench_retarget.py).
    Retarget {
        /// The robot hand (URDF).
        #[arg(long)]
        urdf: PathBuf,
        /// The retargeting config (dex-retargeting YAML schema).
        #[arg(long)]
        config: PathBuf,
        /// The keypoint sequence (.npy, frames x 21 x 3).
        #[arg(long)]
        input: PathBuf,
        /// Where to write the trajectory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Pixels: 224x224 RGB frames/s from one camera with both presets, and Python
    /// mujoco.Renderer on the reference XML with its own settings.
    Render {
        /// Task.
        #[arg(long, default_value = "door")]
        task: String,
        /// Camera (one the reference XML has too, so both render the same view).
        #[arg(long, default_value = "fixed")]
        camera: String,
        /// Frames per round.
        #[arg(long, default_value_t = 100)]
        frames: usize,
    },
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Median rate (units per second) of `f`, which does `units` units of work per call.
fn rate(
    rounds: usize,
    units: usize,
    mut f: impl FnMut() -> Result<(), CliError>,
) -> Result<f64, CliError> {
    f()?; // warm-up
    let mut rates = Vec::new();
    for _ in 0..rounds.max(1) {
        let t = Instant::now();
        f()?;
        rates.push(units as f64 / t.elapsed().as_secs_f64());
    }
    Ok(median(rates))
}

/// Median rates of `f` and `g`, timed in alternating rounds so that machine noise (these
/// are shared machines) affects both alike.
fn rates_interleaved(
    rounds: usize,
    units: usize,
    mut f: impl FnMut() -> Result<(), CliError>,
    mut g: impl FnMut() -> Result<(), CliError>,
) -> Result<(f64, f64), CliError> {
    f()?;
    g()?;
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for _ in 0..rounds.max(1) {
        let t = Instant::now();
        f()?;
        a.push(units as f64 / t.elapsed().as_secs_f64());
        let t = Instant::now();
        g()?;
        b.push(units as f64 / t.elapsed().as_secs_f64());
    }
    Ok((median(a), median(b)))
}

/// Runs the reference benchmark script and returns its median rate.
fn reference(python: &Option<PathBuf>, args: &[String]) -> Result<Option<f64>, String> {
    let Some(py) = python else { return Ok(None) };
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scripts/bench_reference.py");
    let out = Command::new(py)
        .arg(&script)
        .args(args)
        .output()
        .map_err(|e| format!("{}: {e}", py.display()))?;
    if !out.status.success() {
        return Err(format!(
            "reference benchmark failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    text.trim()
        .parse::<f64>()
        .map(Some)
        .map_err(|_| format!("reference benchmark printed '{}'", text.trim()))
}

fn actions(n: usize, dim: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|_| (0..dim).map(|_| rng.uniform(-1.0, 1.0)).collect())
        .collect()
}

fn cell(x: Option<f64>) -> String {
    x.map_or("-".into(), |v| format!("{v:.0}"))
}

pub fn run(args: BenchArgs) -> Result<(), CliError> {
    let s = |e: dexforge::envs::EnvError| e.to_string();
    let rounds = args.rounds;
    match args.what {
        What::Step { steps } => {
            say!(
                "| task | dexforge Env::step /s | 5 x mj_step floor /s | dexforge / floor | gymnasium-robotics env.step /s | dexforge / reference |"
            );
            say!("|---|---|---|---|---|---|");
            for task in dexforge::envs::task_names() {
                let mut env = Env::new(task).map_err(s)?;
                let spec = env.spec();
                let acts = actions(steps, spec.action_dim, 1);
                // Both sides replay the same episodes: reset (seed 0) every `horizon` steps.
                // The floor is the same scene (seed 0's layout compiled in) driven with the same
                // controls written directly, 5 raw mj_step calls per control step.
                let model = dexforge::envs::scene_for_seed(task, 0)
                    .map_err(s)?
                    .compile()
                    .map_err(|e| e.to_string())?;
                let ctrl: Vec<Vec<f64>> = acts
                    .iter()
                    .map(|a| {
                        a.iter()
                            .zip(model.actuator_ctrlrange())
                            .map(|(x, r)| {
                                0.5 * (r[0] + r[1]) + x.clamp(-1.0, 1.0) * 0.5 * (r[1] - r[0])
                            })
                            .collect()
                    })
                    .collect();
                let mut data = model.make_data();
                let (ours, floor) = rates_interleaved(
                    rounds,
                    steps,
                    || {
                        for (i, a) in acts.iter().enumerate() {
                            if i % spec.horizon == 0 {
                                env.reset(0);
                            }
                            env.step(a).map_err(s)?;
                        }
                        Ok(())
                    },
                    || {
                        for (i, c) in ctrl.iter().enumerate() {
                            if i % spec.horizon == 0 {
                                data.reset();
                                data.forward();
                            }
                            data.ctrl_mut().copy_from_slice(c);
                            for _ in 0..spec.frame_skip {
                                data.step();
                            }
                        }
                        Ok(())
                    },
                )?;
                // Only the DAPG tasks have a gymnasium-robotics counterpart.
                let has_reference = spec.reference.is_some();
                let python = if has_reference {
                    args.python.clone()
                } else {
                    None
                };
                let r = reference(
                    &python,
                    &[
                        "step".into(),
                        task.into(),
                        steps.to_string(),
                        rounds.to_string(),
                    ],
                )?;
                say!(
                    "| {task} | {ours:.0} | {floor:.0} | {:.3} | {} | {} |",
                    ours / floor,
                    cell(r),
                    r.map_or("-".into(), |r| format!("{:.2}x", ours / r))
                );
            }
        }
        What::Batch { task, n, steps } => {
            let mut env = Env::new(&task).map_err(s)?;
            let spec = env.spec();
            let acts = actions(steps, spec.action_dim, 2);
            let single = rate(rounds, steps, || {
                env.reset(0);
                for a in &acts {
                    env.step(a).map_err(s)?;
                }
                Ok(())
            })?;
            say!("task {task}; dexforge single Env::step: {single:.0} steps/s");
            say!(
                "| N | dexforge Batch steps/s (all cores) | same batch on 1 thread | speedup | vs single Env | AsyncVectorEnv steps/s | dexforge / AsyncVectorEnv |"
            );
            say!("|---|---|---|---|---|---|---|");
            for n in n {
                let flat: Vec<Vec<f64>> = actions(steps, spec.action_dim * n, 3);
                // The same N environments (same seeds, same actions) on all cores and on one.
                let mut all = Batch::new(&task, n, None).map_err(s)?;
                let mut one = Batch::new(&task, n, Some(1)).map_err(s)?;
                let run = |batch: &mut Batch| -> Result<(), CliError> {
                    batch.reset(0);
                    for a in &flat {
                        batch.step(a).map_err(s)?;
                    }
                    Ok(())
                };
                let (ours, one) =
                    rates_interleaved(rounds, steps * n, || run(&mut all), || run(&mut one))?;
                let r = reference(
                    &args.python,
                    &[
                        "vector".into(),
                        task.clone(),
                        n.to_string(),
                        steps.to_string(),
                        rounds.to_string(),
                    ],
                )?;
                say!(
                    "| {n} | {ours:.0} | {one:.0} | {:.2}x | {:.2}x | {} | {} |",
                    ours / one,
                    ours / single,
                    cell(r),
                    r.map_or("-".into(), |r| format!("{:.2}x", ours / r))
                );
            }
        }
        What::Eval {
            task,
            rollouts,
            steps,
            policy_seed,
        } => super::bench_eval::run(super::bench_eval::EvalBench {
            task,
            rollouts,
            steps,
            policy_seed,
            rounds,
            python: args.python,
        })?,
        What::Retarget {
            urdf,
            config,
            input,
            out,
        } => {
            use dexforge::retarget::{keypoints, vector::VectorRetargeter};
            let (mut kin, c) =
                dexforge::retarget::hand::load_hand(&urdf.display().to_string(), Some(&config))
                    .map_err(|e| e.to_string())?;
            if let Some(names) = &c.target_joints {
                kin.freeze_except(names).map_err(|e| e.to_string())?;
            }
            let names: Vec<String> = kin.joints.iter().map(|j| j.name.clone()).collect();
            let frames = keypoints::read(&input).map_err(|e| e.to_string())?;
            let mut r = VectorRetargeter::new(kin, c.vector).map_err(|e| e.to_string())?;
            let (mut times, mut traj, mut loss) = (Vec::new(), Vec::new(), 0.0);
            for f in &frames {
                let t = Instant::now();
                let (q, report) = r.retarget(f).map_err(|e| e.to_string())?;
                times.push(t.elapsed().as_secs_f64() * 1e3);
                traj.extend(q);
                loss += report.loss / frames.len() as f64;
            }
            std::fs::write(
                &out,
                keypoints::npy_f64(&traj, &[frames.len(), names.len()]),
            )
            .map_err(|e| e.to_string())?;
            let names_file = out.with_extension("json");
            std::fs::write(
                &names_file,
                serde_json::to_string(&names).map_err(|e| e.to_string())?,
            )
            .map_err(|e| e.to_string())?;
            let (mean, p95) = super::retarget::mean_p95(&mut times);
            say!(
                "{{\"frames\": {}, \"ms_mean\": {mean:.4}, \"ms_p95\": {p95:.4}, \"loss_mean\": {loss:.6e}}}",
                frames.len()
            );
        }
        What::Render {
            task,
            camera,
            frames,
        } => {
            let mut env = Env::new(&task).map_err(s)?;
            env.reset(0);
            // Both presets' frames, warm-up rounds included; the bar moves once per round,
            // outside the timed frame loop.
            let total = 2 * (1 + rounds.max(1)) * frames;
            let bar = super::progress::bar(total as u64, "render", "frames");
            let mut measure = |quality| {
                let opts = RenderOptions {
                    quality,
                    depth: false,
                };
                rate(rounds, frames, || {
                    for _ in 0..frames {
                        env.render(&camera, 224, 224, opts).map_err(s)?;
                    }
                    bar.inc(frames as u64);
                    Ok(())
                })
            };
            let fast = measure(Quality::Fast)?;
            let look = measure(Quality::Reference)?;
            bar.finish_and_clear();
            let r = reference(
                &args.python,
                &[
                    "render".into(),
                    task.clone(),
                    camera.clone(),
                    frames.to_string(),
                    rounds.to_string(),
                ],
            )?;
            say!("| renderer (224x224, task {task}, camera {camera}) | frames/s |");
            say!("|---|---|");
            say!("| dexforge, fast preset | {fast:.0} |");
            say!("| dexforge, reference-look preset | {look:.0} |");
            say!("| Python mujoco.Renderer, XML settings | {} |", cell(r));
        }
    }
    Ok(())
}
