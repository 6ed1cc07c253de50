//! `dexforge replay`: a recorded episode replayed, its outcome as one JSON line.

use clap::Args;
use dexforge::envs::Env;
use std::path::PathBuf;

use super::{CliError, s};

/// Arguments of `dexforge replay`.
#[derive(Args)]
pub struct ReplayArgs {
    /// Task name, or a task file (.toml).
    pub task: String,
    /// The demo file (JSON), or a dataset (.zarr folder) with --episode.
    pub demo: PathBuf,
    /// The episode of the dataset to replay (from 0).
    #[arg(long)]
    pub episode: Option<usize>,
}

/// Replays the demo and prints the outcome.
pub fn run(args: ReplayArgs) -> Result<(), CliError> {
    let ReplayArgs {
        task,
        demo,
        episode,
    } = args;
    let task = super::task::resolve(&task)?;
    let mut env = Env::new(&task).map_err(s)?;
    if demo.is_dir() {
        let k = episode.ok_or_else(|| {
            CliError::at(
                demo.display(),
                "is a dataset: say which episode with --episode K",
            )
        })?;
        let stored = dexforge::demos::stored::read_episode(&demo, &task, k).map_err(s)?;
        let result = dexforge::demos::stored::replay_episode(&mut env, &stored)
            .map_err(|e| CliError::at(format!("{}: episode {k}", demo.display()), e))?;
        let mut line = serde_json::to_value(&result).map_err(s)?;
        line["episode"] = k.into();
        line["stored"] = serde_json::json!({
            "steps": stored.meta.steps,
            "goal_achieved_steps": stored.meta.goal_steps,
            "success": stored.meta.success,
        });
        line["reproduced"] = (result.success == stored.meta.success
            && result.goal_achieved_steps == stored.meta.goal_steps
            && result.steps == stored.meta.steps)
            .into();
        say!("{line}");
        return Ok(());
    }
    if episode.is_some() {
        return Err(CliError::at(
            demo.display(),
            "--episode is for a dataset (.zarr folder), not a demo file",
        ));
    }
    let d = dexforge::envs::replay::read_demo(&demo).map_err(s)?;
    let result = dexforge::envs::replay::replay(&mut env, &d)
        .map_err(|e| CliError::at(demo.display(), e))?;
    say!("{}", serde_json::to_string(&result).map_err(s)?);
    Ok(())
}
