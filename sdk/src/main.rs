//! The `dexforge` command line: parses the arguments and runs the subcommand (see `cli`).

mod cli;

use clap::Parser;
use std::process::ExitCode;

/// dexforge: scenes, environments and tools for dexterous manipulation on MuJoCo.
#[derive(Parser)]
#[command(name = "dexforge", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: cli::Command,
}

fn main() -> ExitCode {
    // A reader that stops early (`dexforge ... | head -1`) ends the program quietly, as it
    // ends other Unix tools, instead of making the next println panic. SAFETY: the first
    // thing the program does, before any thread exists; SIG_DFL is a valid disposition.
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    match cli::run(Cli::parse().command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
