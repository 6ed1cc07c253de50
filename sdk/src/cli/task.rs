//! `dexforge task new|check`: authoring tasks as task files, and the one rule by which every
//! command that takes a task accepts a task file in its place ([`resolve`]).

use clap::{Args, Subcommand};
use dexforge::envs::taskfile::{self, check::CheckOptions};
use std::path::PathBuf;

use super::{CliError, s};

/// Arguments of `dexforge task`.
#[derive(Args)]
pub struct TaskArgs {
    /// What to do.
    #[command(subcommand)]
    pub command: TaskCommand,
}

/// The `task` subcommands.
#[derive(Subcommand)]
pub enum TaskCommand {
    /// Write a commented starting task file (a cup to put on a saucer), NAME.toml by default.
    New {
        /// The task's registry name (letters, digits, '-', '_').
        name: String,
        /// Where to write it (default: NAME.toml); an existing file is never overwritten.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Check a task file over a set of seeds: objects settle, the goal is false at reset,
    /// each condition can be made true (from the file's [[check.goal]] configurations) and
    /// false, the hand reaches the points its conditions name; report the step cost against
    /// relocate and write a contact sheet of the cameras. Exit status 1 with the reasons
    /// when a check fails.
    Check {
        /// The task file (or the name of a shipped task file: pan, brush, drill, iron).
        file: String,
        /// Seeds 0..N (default: the file's [check] seeds, else 3).
        #[arg(long)]
        seeds: Option<u64>,
        /// Contact sheet PNG (default: FILE with .sheet.png in place of .toml).
        #[arg(long)]
        sheet: Option<PathBuf>,
        /// Control steps timed against relocate (0: no timing).
        #[arg(long, default_value_t = 200)]
        cost_steps: usize,
    },
}

/// The registered name of a task argument: a task name as it is, a task file (a path ending
/// in `.toml`) loaded and registered first.
pub fn resolve(task: &str) -> Result<String, CliError> {
    Ok(dexforge::envs::registry::get(task)
        .map_err(s)?
        .spec
        .name
        .to_string())
}

/// Runs a `task` subcommand.
pub fn run(args: TaskArgs) -> Result<(), CliError> {
    match args.command {
        TaskCommand::New { name, out } => {
            let ident = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_';
            if name.is_empty() || !name.chars().all(ident) {
                return Err(CliError::at(
                    format!("task name '{name}'"),
                    "must be non-empty ASCII letters, digits, '-' or '_'",
                ));
            }
            let out = out.unwrap_or_else(|| PathBuf::from(format!("{name}.toml")));
            if out.exists() {
                return Err(CliError::at(
                    out.display(),
                    "already exists; not overwritten (give --out another file)",
                ));
            }
            std::fs::write(&out, taskfile::template::starting_file(&name))
                .map_err(|e| CliError::at(out.display(), e))?;
            say!(
                "wrote {} (task '{name}'); next: dexforge task check {}",
                out.display(),
                out.display()
            );
            Ok(())
        }
        TaskCommand::Check {
            file,
            seeds,
            sheet,
            cost_steps,
        } => {
            let sheet = sheet.unwrap_or_else(|| {
                let stem = file.strip_suffix(".toml").unwrap_or(&file);
                PathBuf::from(format!("{stem}.sheet.png"))
            });
            let options = CheckOptions {
                seeds,
                sheet: Some(sheet),
                cost_steps,
            };
            let report = taskfile::check::check_task(&file, &options).map_err(s)?;
            say!("task check {file} (task '{}')", report.task);
            for l in &report.lines {
                say!("  {l}");
            }
            if report.failures.is_empty() {
                say!("passed");
                Ok(())
            } else {
                Err(CliError::at(
                    format!("task check {file}"),
                    format!(
                        "{} check(s) failed:\n  {}",
                        report.failures.len(),
                        report.failures.join("\n  ")
                    ),
                ))
            }
        }
    }
}
