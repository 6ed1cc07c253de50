//! Success statistics of a task's expert: `expert_stats TASK [--seeds N] [--first S]
//! [--noise SIGMA]` runs seeds S..S+N (default 0..100) on one core, with the task's own action
//! noise or SIGMA in its place, and prints success rate, mean episode length and
//! episodes per second.

use std::io::Write;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: expert_stats TASK [--seeds N] [--first S] [--noise SIGMA]";
    let Some(task) = args.first() else {
        eprintln!("{usage}");
        return ExitCode::FAILURE;
    };
    let (mut n, mut first, mut noise) = (100u64, 0u64, None);
    let mut it = args[1..].iter();
    while let Some(flag) = it.next() {
        let value = it.next();
        let count = value.map(|v| v.parse::<u64>());
        match (flag.as_str(), count) {
            ("--seeds", Some(Ok(v))) => n = v,
            ("--first", Some(Ok(v))) => first = v,
            ("--noise", _) if value.and_then(|v| v.parse::<f64>().ok()).is_some() => {
                noise = value.and_then(|v| v.parse::<f64>().ok());
            }
            _ => {
                eprintln!("bad argument '{flag}'; {usage}");
                return ExitCode::FAILURE;
            }
        }
    }
    match dexforge_demos::success_stats(task, first..first + n, noise) {
        Ok(s) => {
            // A closed stdout (piped into `head`) ends the program quietly, not in a panic.
            let mut out = std::io::stdout();
            let _ = writeln!(
                out,
                "task {}: {}/{} successes ({:.1} %), mean episode length {:.1} steps, {:.2} episodes/s on one core",
                s.task,
                s.successes,
                s.episodes,
                100.0 * s.success_rate,
                s.mean_steps,
                s.episodes_per_second
            );
            if !s.failed_seeds.is_empty() {
                let _ = writeln!(out, "failed seeds: {:?}", s.failed_seeds);
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("expert_stats: {e}");
            ExitCode::FAILURE
        }
    }
}
