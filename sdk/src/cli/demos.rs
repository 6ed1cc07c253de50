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
    /// Also write the episodes stored by this run, one after another, as an MP4 video (AV1,
    /// at the control rate; ffmpeg) of the first camera's frames.
    #[arg(long)]
    pub video: Option<PathBuf>,
}

/// Generates the demonstrations, with a progress bar, and prints the tally.
pub fn run(args: DemosArgs) -> Result<(), CliError> {
    use dexforge::demos::generate::{Options, generate};
    let task = super::task::resolve(&args.task)?;
    let task = task.as_str();
    let Some((_, make)) = dexforge::demos::EXPERTS.iter().find(|(n, _)| *n == task) else {
        let known: Vec<&str> = dexforge::demos::EXPERTS.iter().map(|(n, _)| *n).collect();
        return Err(CliError::at(
            format!("task '{task}'"),
            format!(
                "has no expert; tasks with experts: {}",
                if known.is_empty() {
                    "none yet".to_string()
                } else {
                    known.join(", ")
                }
            ),
        ));
    };
    let mut opts = Options::new(args.n);
    opts.seed = args.seed;
    opts.cameras = args.cameras;
    opts.size = args.size;
    opts.keep_failed = args.keep_failed;
    opts.threads = args.threads.unwrap_or(opts.threads);
    opts.max_attempts = args.max_attempts.unwrap_or(opts.max_attempts);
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
        let frames = super::video::episodes_video(&args.out, &cam, before, v)?;
        say!("wrote {} ({frames} frames of camera {cam})", v.display());
    }
    Ok(())
}
