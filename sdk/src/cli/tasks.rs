//! `dexforge tasks`: every registered task with its sizes, horizon, success rule and cameras,
//! or (`--json`) every registry record in full.

use super::{CliError, s};

/// Arguments of `dexforge tasks`.
#[derive(clap::Args)]
pub struct TasksArgs {
    /// Print every registry record as JSON (family, dims, horizon, noise, success rule,
    /// cameras, reference id): the values Python's `dexforge.spec(name)` returns.
    #[arg(long)]
    pub json: bool,
}

/// Prints the task table, or the records as JSON.
pub fn run(args: TasksArgs) -> Result<(), CliError> {
    let entries = dexforge::envs::registry::entries();
    if args.json {
        let specs: Vec<_> = entries.iter().map(|e| &e.spec).collect();
        say!("{}", serde_json::to_string_pretty(&specs).map_err(s)?);
        return Ok(());
    }
    say!(
        "{:<20} {:>6} {:>5} {:>7} {:>7} {:>8}  cameras",
        "task",
        "action",
        "obs",
        "proprio",
        "horizon",
        "success"
    );
    for t in entries.iter().map(|e| &e.spec) {
        say!(
            "{:<20} {:>6} {:>5} {:>7} {:>7} {:>8}  {}",
            t.name,
            t.action_dim,
            t.obs_dim,
            t.proprio_dim,
            t.horizon,
            t.success.to_string(),
            t.cameras.join(",")
        );
    }
    Ok(())
}
