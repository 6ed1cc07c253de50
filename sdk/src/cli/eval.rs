//! `dexforge eval`: the scoring protocol (train, evaluate, report) from a spec file.

use clap::{Args, Subcommand};
use std::path::PathBuf;

use dexforge::eval::{EvalSpec, Event, Report, runner::read_log};

use super::{CliError, s};

/// Arguments of `dexforge eval`.
#[derive(Args)]
pub struct EvalArgs {
    #[command(subcommand)]
    command: EvalCommand,
}

#[derive(Subcommand)]
enum EvalCommand {
    /// Run (or resume) every run of a spec: train, evaluate every `eval_every` steps, and
    /// write evaluations.jsonl, results.csv, results.json, table.md and curves/TASK.png.
    ///
    /// The spec is a TOML file: `tasks` and `[[encoders]]` are required, every other key
    /// defaults to the published protocol. Every key, its default and its meaning:
    /// docs/reference/eval-spec.md; examples: examples/eval/*.toml.
    Run {
        /// The spec (TOML; every key but `tasks` and `encoders` defaults to the published
        /// protocol; docs/reference/eval-spec.md lists them).
        spec: PathBuf,
        /// Output folder (default: out/eval/<spec's file stem>). Running again on the same
        /// folder resumes where the last run stopped.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Rewrite the report of an output folder from its log and print the table.
    Report {
        /// The output folder of `dexforge eval run`.
        dir: PathBuf,
    },
}

/// Runs the subcommand.
pub fn run(args: EvalArgs) -> Result<(), CliError> {
    match args.command {
        EvalCommand::Run { spec, out } => run_spec(spec, out),
        EvalCommand::Report { dir } => {
            let path = dir.join("spec.toml");
            let spec = EvalSpec::from_file(&path).map_err(s)?;
            let report = Report::new(&spec, &read_log(&dir.join("evaluations.jsonl")).map_err(s)?);
            report.write(&dir).map_err(s)?;
            print!("{}", report.table());
            Ok(())
        }
    }
}

fn run_spec(path: PathBuf, out: Option<PathBuf>) -> Result<(), CliError> {
    let spec = EvalSpec::from_file(&path).map_err(s)?;
    let out = out.unwrap_or_else(|| {
        let stem = path
            .file_stem()
            .map_or("spec".into(), |s| s.to_string_lossy().to_string());
        PathBuf::from("out/eval").join(stem)
    });
    if let Some(e) = spec.encoders.iter().find(|e| e.python.is_some()) {
        return run_in_python(&path, &out, e.label());
    }
    let per_run = spec.eval_steps().len() as u64;
    let total = spec.runs().len() as u64 * per_run;
    // One bar over every evaluation of the grid; a second one while a task's demonstrations
    // are generated or embedded.
    let bar = super::progress::bar(total, "eval", "evaluations");
    let mut prep: Option<(String, indicatif::ProgressBar)> = None;
    let mut current = String::new();
    let start = std::time::Instant::now();
    let report = dexforge::eval::run(&spec, &out, &mut |event| match event {
        Event::Prepare { what, done, total } => {
            let label = format!("{current}: {what}");
            if prep.as_ref().map(|(l, _)| l) != Some(&label) {
                // The work before (the demonstrations, before their features) has ended.
                if let Some((_, b)) = prep.take() {
                    b.finish_and_clear();
                }
                prep = Some((
                    label.clone(),
                    super::progress::bar(total as u64, &label, "episodes"),
                ));
            }
            if let Some((_, b)) = &prep {
                b.set_position(done as u64);
                // Training follows: an unfinished bar would keep logging this line through it.
                if done >= total {
                    b.finish_and_clear();
                }
            }
        }
        Event::RunStart {
            key,
            index,
            runs,
            from_step,
        } => {
            if let Some((_, b)) = prep.take() {
                b.finish_and_clear();
            }
            current = key.to_string();
            let logged = spec
                .eval_steps()
                .iter()
                .filter(|&&k| k <= from_step)
                .count() as u64;
            bar.set_position(index as u64 * per_run + logged);
            bar.reset_eta();
            bar.set_message(format!("run {}/{runs}: {key}", index + 1));
        }
        Event::Evaluated { eval, best } => {
            bar.inc(1);
            bar.set_message(format!(
                "{current}: step {} success {:.0} % (best {:.0} %)",
                eval.step,
                100.0 * eval.success_rate,
                100.0 * best
            ));
        }
    });
    if let Some((_, b)) = prep.take() {
        b.finish_and_clear();
    }
    bar.finish_and_clear();
    let report = report.map_err(s)?;
    print!("{}", report.table());
    say!(
        "{}: {} evaluations of {} runs in {:.1} s (table.md, results.csv, results.json, curves/)",
        out.display(),
        report.evaluations.len(),
        report.runs.len(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Hands a spec with Python encoders to `python -m dexforge eval run`, which builds them:
/// the interpreter `DEXFORGE_PYTHON` names, or `python3`, with the dexforge package installed.
fn run_in_python(
    spec: &std::path::Path,
    out: &std::path::Path,
    label: &str,
) -> Result<(), CliError> {
    let python = std::env::var_os("DEXFORGE_PYTHON").unwrap_or_else(|| "python3".into());
    let shown = python.to_string_lossy().to_string();
    let status = std::process::Command::new(&python)
        .args(["-m", "dexforge", "eval", "run"])
        .arg(spec)
        .arg("--out")
        .arg(out)
        .status()
        .map_err(|e| {
            CliError::from(format!(
                "encoder '{label}' is a Python encoder, built by `{shown} -m dexforge eval run`, and `{shown}` could not be started ({e}); set DEXFORGE_PYTHON to an interpreter with the dexforge package (pip install ./sdk/python)"
            ))
        })?;
    if status.success() {
        Ok(())
    } else {
        Err(CliError::from(format!(
            "`{shown} -m dexforge eval run {}` failed ({status}); it builds the Python encoder '{label}' (DEXFORGE_PYTHON chooses the interpreter)",
            spec.display()
        )))
    }
}
