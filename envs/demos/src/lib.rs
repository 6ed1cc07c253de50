//! Expert demonstrations for dexforge tasks.
//!
//! An [`Expert`] drives a task only through its action interface: normalised actions in
//! [-1, 1], with the task's own action noise on. It may read any privileged simulator state
//! (object poses, sites) from the environment, and a planner may simulate futures on its own
//! scratch environment restored from the episode state, but it never edits the scene, welds,
//! teleports or changes contacts: it faces the same scene and rules as a policy.
//!
//! Each task's expert lives in `experts/<task>.rs`; [`expert_for`] finds it by task name. A
//! task without one, any task file, is planned by [`mpc`]: model predictive control by the
//! predictive sampler of [`planner`] on the cost the task file gives.
//!
//! Around the experts: [`generate`] stores successful expert episodes in a dataset, through the
//! one frame layout of [`frames`] (shared with `dexforge record`); [`stored`] reads an episode
//! back and replays it; [`dapg`] imports the DAPG human demonstrations, read by the restricted
//! pickle reader of `dexforge_datasets::pickle`; [`dapg_policy`] runs the DAPG expert policies, whose rollouts
//! are the published protocol's demonstrations of the four DAPG tasks.

#![warn(missing_docs)]

pub mod command;
pub mod dapg;
pub mod dapg_policy;
mod episode;
mod error;
mod expert;
mod experts;
pub mod frames;
pub mod generate;
pub mod mpc;
pub mod planner;
pub mod record;
pub mod stored;
pub mod teleop;

pub use episode::{
    Episode, Observer, Stats, run_episode, run_episode_observed, run_episode_until, run_to_success,
    success_stats,
};
pub use error::Error;
pub use expert::Expert;
pub use experts::{EXPERTS, ExpertEntry, MakeExpert, entry_for, expert_for, expert_tasks};
