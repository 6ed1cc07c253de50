//! `dexforge demos`: expert demonstrations of a task generated into a dataset.

use clap::Args;
use std::path::PathBuf;

use super::{CliError, s};

/// Arguments of `dexforge demos`.
#[derive(Args)]
pub struct DemosArgs {
    /// Task name (one with an expert), or a task file (.toml).
    pub task: String,
    /// Successful episodes to store.
    #[arg(long, default_value_t = 25)]
    pub n: usize,
    /// The dataset (created when missing; episodes are appended).
    #[arg(long)]
    pub out: PathBuf,
    /// Cameras to record, comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub cameras: Vec<String>,
    /// Image size (square), pixels.
    #[arg(long, default_value_t = 224)]
    pub size: usize,
    /// Seed of attempt 0; attempt k resets with seed S + k.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Also store the failed attempts (flagged as failures).
    #[arg(long)]
    pub keep_failed: bool,
    /// Worker threads (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Give up after this many attempts (default: 20 n).
    #[arg(long)]
    pub max_attempts: Option<usize>,
    /// Also write the episodes stored by this run, one after another, as an MP4 video (H.264 unless
    /// --codec av1, at the control rate; ffmpeg) of the first camera's frames.
    #[arg(long)]
    pub video: Option<PathBuf>,
    /// The video's codec: h264 (plays everywhere) or av1 (LeRobot's).
    #[arg(long, default_value_t = dexforge::datasets::video::Codec::H264)]
    pub codec: dexforge::datasets::video::Codec,
    /// Who acts: the task's scripted expert (episodes cut at the success step, the task's
    /// action noise on), or a DAPG expert policy (whole horizons, its mean action, noise off,
    /// as the R3M harness collects them).
    #[arg(long, value_enum, default_value_t = Source::Expert)]
    pub source: Source,
    /// Plan the episodes instead of running the task's expert: `mpc`, sampling-based model
    /// predictive control on copies of the simulation, minimising the task file's cost (its
    /// `[cost]` table, or the one its conditions give); any task file, expert or not. Planning
    /// runs on the --threads workers, one attempt each: the same seed gives the same episodes
    /// whatever their number.
    #[arg(long, value_enum)]
    pub planner: Option<Planner>,
    /// The DAPG policy pickle (mjrl's `MLP`, as hand_dapg ships them) for `--source
    /// dapg-policy`; default: the one shipped for the task (door, hammer, pen, relocate).
    #[arg(long)]
    pub policy: Option<PathBuf>,
    #[command(flatten)]
    pub store: super::dataset::StoreArgs,
}

/// Who generates the demonstrations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Source {
    /// The task's scripted expert.
    Expert,
    /// A DAPG expert policy.
    DapgPolicy,
}

/// A planner that makes demonstrations of any task file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Planner {
    /// Predictive sampling (`dexforge_demos::mpc`).
    Mpc,
}

/// Generates the demonstrations, with a progress bar, and prints the tally.
pub fn run(args: DemosArgs) -> Result<(), CliError> {
    use dexforge::demos::generate::{Options, generate};
    let task = super::task::resolve(&args.task)?;
    let task = task.as_str();
    if args.policy.is_some() && args.source != Source::DapgPolicy {
        return Err(CliError::at("--policy", "is for --source dapg-policy"));
    }
    if args.planner.is_some() && args.source != Source::Expert {
        return Err(CliError::at(
            "--planner",
            "plans instead of an expert: leave --source out",
        ));
    }
    let mut opts = Options::new(args.n);
    let policy = match args.source {
        Source::Expert => None,
        Source::DapgPolicy => {
            use dexforge::demos::dapg_policy::{DapgPolicy, rollout_options};
            opts = rollout_options(args.n);
            let p = match &args.policy {
                Some(path) => DapgPolicy::load(path),
                None => DapgPolicy::shipped(task),
            };
            Some(std::sync::Arc::new(p.map_err(s)?))
        }
    };
    let policy_expert;
    let mpc = dexforge::demos::mpc::MpcConfig::default();
    let planned = move |env: &dexforge::envs::Env| dexforge::demos::mpc::make(env, &mpc);
    let make: &dexforge::demos::generate::ExpertFactory = if args.planner.is_some() {
        opts.source = dexforge::demos::mpc::SOURCE.into();
        &planned
    } else if let Some(p) = policy {
        policy_expert = move |_: &dexforge::envs::Env| -> Result<
            Box<dyn dexforge::demos::Expert>,
            dexforge::envs::EnvError,
        > {
            Ok(Box::new(dexforge::demos::dapg_policy::PolicyExpert::new(
                p.clone(),
            )))
        };
        &policy_expert
    } else if let Some(e) = dexforge::demos::entry_for(task) {
        &e.make
    } else {
        let known = dexforge::demos::expert_tasks();
        return Err(CliError::at(
            format!("task '{task}'"),
            format!(
                "has no expert (tasks with experts: {}); plan its demonstrations with --planner mpc",
                if known.is_empty() {
                    "none yet".to_string()
                } else {
                    known.join(", ")
                }
            ),
        ));
    };
    opts.seed = args.seed;
    opts.cameras = args.cameras;
    opts.size = args.size;
    opts.keep_failed = args.keep_failed;
    opts.threads = args.threads.unwrap_or(opts.threads);
    opts.max_attempts = args.max_attempts.unwrap_or(opts.max_attempts);
    opts.reals = args.store.dtype;
    opts.zarr_format = args.store.zarr_format;
    let video_camera = match (&args.video, opts.cameras.first()) {
        (Some(v), None) => {
            return Err(CliError::at(
                v.display(),
                "a video needs frames: pass --cameras",
            ));
        }
        (_, cam) => cam.cloned(),
    };
    let before = dexforge::datasets::Dataset::open_existing(&args.out)
        .map(|d| d.episodes())
        .unwrap_or(0);
    let bar = super::progress::bar(args.n as u64, task, "episodes");
    let start = std::time::Instant::now();
    let result = generate(task, make, &args.out, &opts, &mut |t| {
        bar.set_position(t.successes as u64);
        bar.set_message(format!(
            "({} attempts, {:.0} % success)",
            t.attempts,
            100.0 * t.success_rate()
        ));
    });
    bar.finish_and_clear();
    let t = result.map_err(s)?;
    // Kept with the episodes, so that `eval` trained on them reports the expert's success.
    dexforge::eval::demos::add_tally(&args.out, before, &t).map_err(s)?;
    let secs = start.elapsed().as_secs_f64();
    say!(
        "{}: {} episodes of {task} stored ({} steps) from {} attempts: {} successes, success rate {:.1} %; {:.2} s, {:.3} attempts/s on {} threads",
        args.out.display(),
        t.stored,
        t.steps,
        t.attempts,
        t.successes,
        100.0 * t.success_rate(),
        secs,
        t.attempts as f64 / secs,
        opts.threads
    );
    if let (Some(v), Some(cam)) = (&args.video, video_camera) {
        let frames = super::video::episodes_video(&args.out, &cam, before, v, args.codec)?;
        say!("wrote {} ({frames} frames of camera {cam})", v.display());
    }
    Ok(())
}
