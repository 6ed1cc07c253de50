//! `dexforge dataset`: a dataset inspected, or exported to LeRobot's layout.

use clap::{Args, Subcommand};
use std::path::PathBuf;

use super::{CliError, s};

#[derive(Subcommand)]
/// Dataset subcommands.
pub enum DatasetCmd {
    /// Episodes, steps and arrays of a dataset.
    Info {
        /// The dataset folder (.zarr).
        path: PathBuf,
    },
    /// Export to LeRobot's v3.0 layout (parquet data and episode tables, JSON metadata).
    Export {
        /// The dataset folder (.zarr).
        path: PathBuf,
        /// The LeRobot dataset folder to create.
        #[arg(long)]
        lerobot: PathBuf,
        /// Instruction text for the episodes (default: the recorded task's name).
        #[arg(long)]
        task: Option<String>,
        /// Steps per second (default: the recorded control rate).
        #[arg(long)]
        fps: Option<f64>,
    },
    /// Import the DAPG human demonstrations (a `hand_dapg` pickle: episodes of `actions` and
    /// `init_state_dict`), replaying each from its initial state (actions clipped as the task
    /// clips them, noise off) to re-render its images. The pickle is read by a restricted
    /// reader that runs no code: numpy arrays, lists, dicts, tuples, strings and scalars only.
    ImportDapg {
        /// The pickle (`door-v0_demos.pickle`).
        pickle: PathBuf,
        /// The task the demonstrations are of.
        #[arg(long)]
        task: String,
        /// The dataset (created when missing; episodes are appended).
        #[arg(long)]
        out: PathBuf,
        /// Cameras to render, comma-separated.
        #[arg(long, value_delimiter = ',')]
        cameras: Vec<String>,
        /// Image size (square), pixels.
        #[arg(long, default_value_t = 224)]
        size: usize,
        /// Import only the first N episodes.
        #[arg(long)]
        limit: Option<usize>,
    },
}

/// Arguments of `dexforge dataset`.
#[derive(Args)]
pub struct DatasetArgs {
    #[command(subcommand)]
    pub what: DatasetCmd,
}

/// Runs the dataset subcommand.
pub fn run(args: DatasetArgs) -> Result<(), CliError> {
    match args.what {
        DatasetCmd::Export {
            path,
            lerobot,
            task,
            fps,
        } => {
            let d = dexforge::datasets::store::Dataset::open_existing(&path).map_err(s)?;
            let attrs = d.attrs().map_err(s)?;
            let opts = dexforge::datasets::lerobot::LeRobotOptions {
                fps: fps
                    .or(attrs["fps"].as_f64())
                    .ok_or_else(|| format!("{}: no recorded fps; pass --fps", path.display()))?,
                task: task
                    .or(attrs["task"].as_str().map(String::from))
                    .ok_or_else(|| format!("{}: no recorded task; pass --task", path.display()))?,
                robot_type: attrs["robot"].as_str().unwrap_or("unknown").to_string(),
            };
            let r = dexforge::datasets::lerobot::export(&d, &lerobot, &opts).map_err(s)?;
            say!(
                "{}: {} episodes, {} frames in {} data file(s); features {}",
                lerobot.display(),
                r.episodes,
                r.frames,
                r.data_files,
                r.features.join(", ")
            );
        }
        DatasetCmd::Info { path } => {
            let d = dexforge::datasets::store::Dataset::open_existing(&path).map_err(s)?;
            say!(
                "{}: {} episodes, {} steps, episode ends {:?}",
                path.display(),
                d.episodes(),
                d.len(),
                d.episode_ends()
            );
            for (name, tail, dtype) in d.arrays() {
                say!("  data/{name}: per step {tail:?} {dtype}");
            }
            let meta = dexforge::demos::frames::episode_meta(&d, &path).map_err(s)?;
            let ok = meta.iter().flatten().filter(|m| m.success).count();
            if meta.iter().any(Option::is_some) {
                say!("  episodes: {ok} successful of {}", meta.len());
            }
            for (k, m) in meta.iter().enumerate() {
                let Some(m) = m else {
                    say!("  episode {k}: (no per-episode entry)");
                    continue;
                };
                let from = match (m.seed, m.source_index) {
                    (Some(seed), _) => format!("seed {seed}"),
                    (None, Some(i)) => format!("source episode {i}"),
                    (None, None) => "no seed".into(),
                };
                let horizon = match (m.success_in_horizon, m.goal_steps_in_horizon) {
                    (Some(ok), Some(g)) => {
                        format!(", within the horizon: success {ok}, goal on {g}")
                    }
                    _ => String::new(),
                };
                say!(
                    "  episode {k}: {} {from}, {} steps, goal on {}, success {}{horizon}",
                    m.source,
                    m.steps,
                    m.goal_steps,
                    m.success
                );
            }
        }
        DatasetCmd::ImportDapg {
            pickle,
            task,
            out,
            cameras,
            size,
            limit,
        } => {
            let view = (cameras.as_slice(), size);
            let r =
                dexforge::demos::dapg::import(&pickle, &task, &out, view, limit, &mut |k, m| {
                    note!(
                        "episode {k}: {} steps, goal on {}, success {}",
                        m.steps,
                        m.goal_steps,
                        m.success
                    )
                })
                .map_err(s)?;
            say!(
                "{}: {} episodes of {task} imported from {} ({} steps); {} succeed within the task's horizon, {} over all their steps",
                out.display(),
                r.episodes,
                pickle.display(),
                r.steps,
                r.successes_in_horizon,
                r.successes
            );
        }
    }
    Ok(())
}
