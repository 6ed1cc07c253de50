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

/// Every task that has an expert, with its constructor.
pub const EXPERTS: &[(&str, MakeExpert)] = &[
    ("door", door::make),
    ("hammer", hammer::make),
    ("pen", pen::make),
    ("relocate", relocate::make),
    ("orca-bottle", orca_bottle::make),
    ("orca-pan", orca_pan::make),
    ("orca-pan-distractor", orca_pan::make),
    ("orca-sponge", orca_sponge::make),
    ("orca-sponge-unseen", orca_sponge::make),
    ("pan", pan::make),
    ("brush", brush::make),
    ("drill", drill::make),
    ("iron", iron::make),
];

/// The expert of task `name`, if it has one.
pub fn expert_for(name: &str, env: &Env) -> Option<Result<Box<dyn Expert>, EnvError>> {
    EXPERTS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, make)| make(env))
}
