//! One expert per task, found by name. Each expert's phases and tuning numbers are private to
//! its module: a user reaches an expert only through [`expert_for`] and the [`crate::Expert`]
//! trait.

mod brush;
mod dapg_common;
mod door;
mod drill;
mod hammer;
mod iron;
mod orca_bottle;
mod orca_common;
mod orca_pan;
mod orca_sponge;
mod pan;
mod pen;
mod relocate;
mod tool_common;

use crate::Expert;
use dexforge_envs::{Env, EnvError};

/// Makes the expert of a task for an environment of that task.
pub type MakeExpert = fn(&Env) -> Result<Box<dyn Expert>, EnvError>;

/// One task's expert.
#[derive(Clone, Copy, Debug)]
pub struct ExpertEntry {
    /// The task's name.
    pub task: &'static str,
    /// Makes the expert.
    pub make: MakeExpert,
    /// Whether the task's default demonstrations for behaviour cloning are this expert's
    /// made DART's way (noise in the executed action, the expert's own action as the label):
    /// true where the expert recovers from that noise and the protocol's MLP learnt more
    /// from such episodes than from the plain ones (BENCHMARKS.md, the DART section).
    pub dart: bool,
}

const fn entry(task: &'static str, make: MakeExpert, dart: bool) -> ExpertEntry {
    ExpertEntry { task, make, dart }
}

/// Every task that has an expert.
pub const EXPERTS: &[ExpertEntry] = &[
    entry("door", door::make, false),
    entry("hammer", hammer::make, false),
    entry("pen", pen::make, false),
    entry("relocate", relocate::make, false),
    // The bottle's learners did better on DART's episodes; the pan expert, steering a swinging
    // pan, fails almost every episode with noise in its commands, and the sponge's learners
    // did no better on DART's episodes at noise 0.005 (BENCHMARKS.md).
    entry("orca-bottle", orca_bottle::make, true),
    entry("orca-pan", orca_pan::make, false),
    entry("orca-pan-distractor", orca_pan::make, false),
    entry("orca-sponge", orca_sponge::make, false),
    entry("orca-sponge-unseen", orca_sponge::make, false),
    entry("pan", pan::make, true),
    entry("brush", brush::make, true),
    entry("drill", drill::make, true),
    entry("iron", iron::make, true),
];

/// The entry of task `name`, if it has an expert.
pub fn entry_for(name: &str) -> Option<&'static ExpertEntry> {
    EXPERTS.iter().find(|e| e.task == name)
}

/// The expert of task `name`, if it has one.
pub fn expert_for(name: &str, env: &Env) -> Option<Result<Box<dyn Expert>, EnvError>> {
    entry_for(name).map(|e| (e.make)(env))
}

/// The names of the tasks that have an expert.
pub fn expert_tasks() -> Vec<&'static str> {
    EXPERTS.iter().map(|e| e.task).collect()
}
