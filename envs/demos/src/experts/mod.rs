//! One expert per task, found by name.

mod dapg_common;
pub mod door;
pub mod orca_sponge;
pub mod pen;
pub mod relocate;

use crate::Expert;
use dexforge_envs::{Env, EnvError};

/// Makes the expert of a task for an environment of that task.
pub type MakeExpert = fn(&Env) -> Result<Box<dyn Expert>, EnvError>;

/// Every task that has an expert, with its constructor.
pub const EXPERTS: &[(&str, MakeExpert)] = &[
    ("door", door::make),
    ("pen", pen::make),
    ("relocate", relocate::make),
    ("orca-sponge", orca_sponge::OrcaSponge::boxed),
    ("orca-sponge-unseen", orca_sponge::OrcaSponge::boxed),
];

/// The expert of task `name`, if it has one.
pub fn expert_for(name: &str, env: &Env) -> Option<Result<Box<dyn Expert>, EnvError>> {
    EXPERTS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, make)| make(env))
}
