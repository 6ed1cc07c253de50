//! The `dexforge` command line.

use clap::{Parser, Subcommand};
use dexforge::mjcf::{Mjcf, ModelSummary};
use std::path::PathBuf;
use std::process::ExitCode;

/// dexforge: scenes, environments and tools for dexterous manipulation on MuJoCo.
#[derive(Parser)]
#[command(name = "dexforge", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Parse an MJCF file, compile it with MuJoCo and print its sizes on one line.
    ///
    /// Exits 0 when the model compiles, 1 with the error (file, line, element) otherwise.
    Validate {
        /// The MJCF file to check.
        file: PathBuf,
    },
    /// Parse an MJCF file and write it back through dexforge's deterministic writer.
    ///
    /// Asset paths are rewritten so that OUT loads from its own location.
    Fmt {
        /// The MJCF file to read.
        file: PathBuf,
        /// Where to write the formatted model.
        #[arg(long)]
        out: PathBuf,
    },
    /// The main job: load, compile and step the Adroit reference scenes; print a table.
    Demo {
        /// Physics steps per scene.
        #[arg(long, default_value_t = 2000)]
        steps: usize,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli.command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}

fn run(command: Command) -> Result<(), String> {
    match command {
        Command::Validate { file } => {
            let model = Mjcf::from_file(&file)
                .and_then(|m| m.compile())
                .map_err(|e| e.to_string())?;
            println!("{}: {}", file.display(), ModelSummary::of(&model));
            Ok(())
        }
        Command::Fmt { file, out } => {
            let m = Mjcf::from_file(&file).map_err(|e| e.to_string())?;
            m.save(&out).map_err(|e| e.to_string())?;
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Demo { steps } => demo(steps),
    }
}

fn demo(steps: usize) -> Result<(), String> {
    println!(
        "dexforge {} on MuJoCo {}",
        env!("CARGO_PKG_VERSION"),
        dexforge::mjcf::mujoco_version()
    );
    println!(
        "{:<10} {:>4} {:>4} {:>4} {:>6} {:>6} {:>7} {:>9} {:>11}",
        "task", "nq", "nv", "nu", "nbody", "ngeom", "steps", "sim s", "steps/s"
    );
    for (task, _) in dexforge::assets::ADROIT_REFERENCE_SCENES {
        let s = dexforge::envs::reference::step(task, steps).map_err(|e| e.to_string())?;
        println!(
            "{:<10} {:>4} {:>4} {:>4} {:>6} {:>6} {:>7} {:>9.3} {:>11.0}",
            s.task,
            s.summary.nq,
            s.summary.nv,
            s.summary.nu,
            s.summary.nbody,
            s.summary.ngeom,
            s.steps,
            s.sim_time,
            s.steps as f64 / s.wall_seconds.max(1e-9)
        );
    }
    Ok(())
}
