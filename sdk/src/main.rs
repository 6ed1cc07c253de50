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
    use std::io::Write;
    // What is still buffered must reach standard output for the command to have succeeded.
    let done = cli::run(Cli::parse().command).and_then(|()| {
        std::io::stdout()
            .flush()
            .map_err(|e| cli::CliError::at("standard output", e))
    });
    match done {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // With standard error gone too, the exit status is all that is left to say it.
            let _ = writeln!(std::io::stderr(), "error: {e}");
            ExitCode::FAILURE
        }
    }
}
