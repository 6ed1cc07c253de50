//! `dexforge replay`: a recorded episode replayed, its outcome as one JSON line.

use clap::Args;
use dexforge::envs::Env;
use std::path::PathBuf;

use super::{CliError, s};

/// Arguments of `dexforge replay`.
#[derive(Args)]
pub struct ReplayArgs {
    /// Task name.
    pub task: String,
    /// The demo file.
    pub demo: PathBuf,
}

/// Replays the demo and prints the outcome.
pub fn run(args: ReplayArgs) -> Result<(), CliError> {
    let ReplayArgs { task, demo } = args;
    let mut env = Env::new(&task).map_err(s)?;
    let d = dexforge::envs::replay::read_demo(&demo).map_err(s)?;
    let result = dexforge::envs::replay::replay(&mut env, &d)
        .map_err(|e| CliError::at(demo.display(), e))?;
    println!("{}", serde_json::to_string(&result).map_err(s)?);
    Ok(())
}
