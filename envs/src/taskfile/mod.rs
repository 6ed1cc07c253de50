//! Tasks described in a TOML file instead of Rust: the robot, the objects and their
//! randomisation, extra sites, cameras, the observation, the reward and the success rule
//! composed from predicates over named sites, geoms and bodies. A file becomes an ordinary
//! registry entry, so a task file works wherever a task name does (`Env`, `Batch`, rendering,
//! replay, recording, demonstrations, the CLI, Python): every lookup of a name ending in
//! `.toml` loads the file (once per process) through [`crate::registry::load_file`].
//!
//! The four tool tasks (pan, brush, drill, iron) are shipped as task files
//! (`envs/tasks/*.toml`), loaded through the same path as a user's file. The reference of
//! every key is `docs/task-files.md`; `dexforge task new` writes a commented starting file and
//! `dexforge task check` ([`check`]) proves a file describes a workable task.
//!
//! Errors name the file, the line, the column and the key (`cup.toml:31:5: condition
//! 'on_saucer': distance.a: the scene has no site 'cup_botom'; ...`).

pub mod check;
mod compile;
mod format;
mod logic;
mod objects;
mod predicates;
mod shipped;
mod source;
pub mod template;

pub use crate::error::TaskFileError;
pub use compile::compile;
pub use shipped::is_path;
pub(crate) use shipped::shipped;
pub(crate) use shipped::{entry_from_str, shipped_name};
pub use source::{ALLOW_ASSETS_VAR, allow_assets_under, parse_toml};
