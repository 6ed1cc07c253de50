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

/// One task's expert, and the defaults its task's demonstrations and learners take from it:
/// the one record per task that the evaluation's defaults read.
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
    /// How many of this expert's plain episodes (`demos.source = "expert"`) the task trains
    /// on by default, where not the harness's 25 (None).
    pub episodes: Option<usize>,
    /// Whether the protocol's MLP learns this task's actions standardised (each dimension by
    /// its mean and spread over the demonstrations) unless a spec says: true where the
    /// learners from state reached more with it (BENCHMARKS.md).
    pub standard_actions: bool,
}

/// A task's entry with the plain defaults: the expert's own episodes, the harness's 25 of
/// them, raw actions.
const fn entry(task: &'static str, make: MakeExpert) -> ExpertEntry {
    ExpertEntry {
        task,
        make,
        dart: false,
        episodes: None,
        standard_actions: false,
    }
}

impl ExpertEntry {
    /// The same entry with DART's episodes as the default demonstrations.
    const fn dart(self) -> Self {
        ExpertEntry { dart: true, ..self }
    }

    /// The same entry training on `n` plain episodes by default.
    const fn episodes(self, n: usize) -> Self {
        ExpertEntry {
            episodes: Some(n),
            ..self
        }
    }

    /// The same entry with standardised actions as the MLP's default.
    const fn standard_actions(self) -> Self {
        ExpertEntry {
            standard_actions: true,
            ..self
        }
    }
}

/// Every task that has an expert.
pub const EXPERTS: &[ExpertEntry] = &[
    entry("door", door::make),
    entry("hammer", hammer::make),
    entry("pen", pen::make),
    entry("relocate", relocate::make),
    // The bottle's learners did better on DART's episodes; the pan expert fails most episodes
    // with noise in its commands, and the sponge's learners did no better on DART's episodes
    // at noise 0.005 (BENCHMARKS.md).
    entry("orca-bottle", orca_bottle::make).dart(),
    // The pan's learners from state reached more on 100 plain episodes with standardised
    // actions than on 25 raw (one policy seed, BENCHMARKS.md); the distractor variant shares
    // the expert and takes the same defaults by analogy, unmeasured.
    entry("orca-pan", orca_pan::make)
        .episodes(100)
        .standard_actions(),
    entry("orca-pan-distractor", orca_pan::make)
        .episodes(100)
        .standard_actions(),
    // The sponge's learners from state did better on 50 plain episodes than on 25, and with
    // standardised actions: its actions mix metres, a quaternion and radians, and raw-trained
    // policies trip the twin's safety aborts. The unseen sponge shares the expert and takes
    // the same defaults by analogy; they were not measured on it.
    entry("orca-sponge", orca_sponge::make)
        .episodes(50)
        .standard_actions(),
    entry("orca-sponge-unseen", orca_sponge::make)
        .episodes(50)
        .standard_actions(),
    entry("pan", pan::make).dart(),
    entry("brush", brush::make).dart(),
    entry("drill", drill::make).dart(),
    entry("iron", iron::make).dart().standard_actions(),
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
