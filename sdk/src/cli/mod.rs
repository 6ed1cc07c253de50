//! The subcommands of the `dexforge` command line, one module each ([`command`]: the list and
//! the dispatch), and their one error type ([`CliError`]).

/// Prints one line to standard output, returning a [`CliError`] from the enclosing function
/// when standard output cannot be written (full disk, closed pipe) instead of panicking as
/// `println!` does.
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::cli::write_line(&mut std::io::stdout().lock(), format_args!($($arg)*))
            .map_err(|e| $crate::cli::CliError::at("standard output", e))?
    };
}

/// Prints one progress line to standard error; a failure to write it is ignored, since there
/// is nowhere left to report it.
macro_rules! note {
    ($($arg:tt)*) => {
        {
            let _ = $crate::cli::write_line(&mut std::io::stderr().lock(), format_args!($($arg)*));
        }
    };
}

pub mod asset;
pub mod bench;
pub mod bench_eval;
pub mod command;
pub mod contact_sheet;
pub mod dataset;
pub mod decompose;
pub mod demo;
pub mod demos;
mod error;
pub mod eval;
pub mod live;
pub mod model;
mod output;
pub mod progress;
pub mod record;
pub mod render;
pub mod replay;
pub mod retarget;
pub mod scene;
pub mod task;
pub mod tasks;
pub mod teleop;
pub mod video;
pub mod view;

pub use command::{Command, run};
pub use error::{CliError, s};
pub use output::write_line;
