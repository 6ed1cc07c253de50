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
            println!(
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
            println!(
                "{}: {} episodes, {} steps, episode ends {:?}",
                path.display(),
                d.episodes(),
                d.len(),
                d.episode_ends()
            );
            for (name, tail, dtype) in d.arrays() {
                println!("  data/{name}: per step {tail:?} {dtype}");
            }
        }
    }
    Ok(())
}
