//! dexforge environments on the real MuJoCo.
//!
//! - The four DAPG Adroit tasks, built with dexforge's MJCF builder: [`dapg`]. Each task's
//!   success rule lives in its module (`dapg::door`, `dapg::hammer`, ...), with its thresholds
//!   as named constants. The tool tasks (pan, brush, drill, iron) are task files
//!   (`envs/tasks/*.toml`, read by [`taskfile`]), their success rules in the files; the
//!   digital twin's tasks are in [`twin`].
//! - [`registry`]: every task by name, and tasks added by other code.
//! - [`Env`]: reset / step / state / render for one environment; [`Batch`]: N environments
//!   stepped in parallel; [`replay`]: run a recorded action sequence.
//! - [`reference`](mod@reference): the unmodified gymnasium-robotics scenes, as a baseline.
//!
//! ```no_run
//! use dexforge_envs::{Env, RenderOptions};
//! let mut env = Env::new("relocate").unwrap();
//! env.reset(1);
//! for _ in 0..10 {
//!     let step = env.step(&vec![0.1; env.spec().action_dim]).unwrap();
//!     assert_eq!(step.obs.len(), 39);
//! }
//! let frame = env.render("top", 224, 224, RenderOptions::default()).unwrap();
//! frame.save_png("relocate.png").unwrap();
//! ```

#![warn(missing_docs)]

mod batch;
mod builtins;
pub mod dapg;
mod env;
mod episode;
mod error;
mod memory;
pub mod names;
mod pool;
pub mod reference;
pub mod registry;
pub mod render;
pub mod replay;
pub mod rng;
mod scene;
pub mod servo;
pub mod task;
pub mod taskfile;
mod tool_scene;
pub mod twin;

// The tool tasks' Rust references, tested against the shipped task files (`tests/taskfiles.rs`):
// test code in a tests folder, compiled into the crate because it uses crate-private scene
// helpers, and only with the feature the tests crate turns on.
#[cfg(feature = "tool-references")]
#[doc(hidden)]
#[path = "../tests/tool_references/mod.rs"]
pub mod tool_references;

pub use batch::{Batch, BatchStep};
pub use env::{Env, EnvState, Step};
pub use episode::{Seeding, StepInfo};
pub use error::{ActionAt, EnvError, GlProbeError, RenderError, StateProblem, TaskFileError};
pub use registry::{scene, scene_for_seed, spec, task_names};
pub use render::{Image, Quality, RenderOptions};
pub use task::{Condition, Family, RewardKind, SuccessRule, TaskEntry, TaskSpec};

/// Re-export of dexforge's math vocabulary (rotation conversions, poses, solves).
pub use dexforge_mjcf::math;
