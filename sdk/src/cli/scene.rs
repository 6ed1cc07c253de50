//! `dexforge scene`: a task's scene written as a standalone folder.

use clap::Args;
use std::path::{Path, PathBuf};

use super::{CliError, s};

/// Arguments of `dexforge scene`.
#[derive(Args)]
pub struct SceneArgs {
    /// Task name (see `dexforge tasks`), or a task file (.toml).
    pub task: String,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Write the reset randomisation of this seed into the scene (default: nominal layout).
    #[arg(long)]
    pub seed: Option<u64>,
}

/// Writes the scene and says where.
pub fn run(args: SceneArgs) -> Result<(), CliError> {
    let path = write_scene(&args.task, &args.out, args.seed)?;
    say!("wrote {}", path.display());
    Ok(())
}

/// Writes `task`'s scene (seeded when `seed` is given) as OUT/TASK.xml with its files.
pub fn write_scene(task: &str, out: &Path, seed: Option<u64>) -> Result<PathBuf, CliError> {
    let task = super::task::resolve(task)?;
    let task = task.as_str();
    let m = match seed {
        Some(seed) => dexforge::envs::scene_for_seed(task, seed),
        None => dexforge::envs::scene(task),
    }
    .map_err(s)?;
    let path = out.join(format!("{task}.xml"));
    m.save_with_assets(&path).map_err(s)?;
    Ok(path)
}
