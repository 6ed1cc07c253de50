//! dexforge's scoring protocol: for each task x encoder x camera view x policy seed of an
//! [`EvalSpec`], train a policy on demonstrations from frozen encoder features plus
//! proprioception, evaluate it every `eval_every` gradient steps with `rollouts` batched
//! rollouts, take the best success rate over evaluations and average over views and seeds.
//!
//! ```no_run
//! use dexforge_eval::{EvalSpec, run};
//! let spec = EvalSpec::from_file("quick.toml".as_ref())?;
//! let report = run(&spec, "out/quick".as_ref(), &mut |_event| {})?;
//! println!("{}", report.table());
//! # Ok::<(), dexforge_eval::EvalError>(())
//! ```
//!
//! The pieces, one file each: [`spec`] (the grid and the protocol's numbers, defaults as
//! published), [`demos`] (the demonstrations and their features, cached), [`features`] (what
//! the policy sees), [`policy`] (the MLP or the DiT behind one face), [`rollout`] (one batched
//! evaluation), [`runner`] (the resumable loop) and
//! [`report`] (the table, the CSV/JSON and the learning curves).
#![warn(missing_docs)]

#[cfg(feature = "cuda")]
pub mod cuda;
pub mod demos;
mod error;
mod evaluation;
pub mod features;
pub mod policy;
pub mod report;
pub mod rollout;
pub mod runner;
pub mod spec;

pub use error::{CudaError, EvalError, LibraryNotLoaded};
pub use evaluation::Evaluation;
pub use features::Supplied;
pub use report::Report;
pub use runner::{Event, merge, prepare, run, run_with};
pub use spec::{ActionScaling, EncoderEntry, EvalSpec, RunKey};
