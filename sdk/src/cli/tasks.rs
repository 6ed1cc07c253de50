//! `dexforge tasks`: every registered task with its sizes, horizon, success rule and cameras.

use clap::Args;

use super::{CliError, s};

/// Arguments of `dexforge tasks`.
#[derive(Args)]
pub struct TasksArgs {
    /// Print every registry record as JSON (family, dims, horizon, noise, success rule,
    /// cameras, reference id): the values Python's `dexforge.spec(name)` returns.
    #[arg(long)]
    pub json: bool,
}

/// Prints the task table (or the registry records as JSON).
pub fn run(args: TasksArgs) -> Result<(), CliError> {
    if args.json {
        let specs: Vec<_> = dexforge::envs::registry::entries()
            .iter()
            .map(|e| &e.spec)
            .collect();
        println!("{}", serde_json::to_string_pretty(&specs).map_err(s)?);
        return Ok(());
    }
    println!(
        "{:<10} {:>6} {:>5} {:>7} {:>7} {:>8}  cameras",
        "task", "action", "obs", "proprio", "horizon", "success"
    );
    for name in dexforge::envs::task_names() {
        let t = dexforge::envs::spec(name).expect("listed");
        println!(
            "{:<10} {:>6} {:>5} {:>7} {:>7} {:>8}  {}",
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
