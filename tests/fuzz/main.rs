//! A mutation harness for every file reader of dexforge: seeded mutations of real files (the
//! Adroit models, their meshes, the benchmark hand motion, the shipped retargeting config,
//! the Allegro URDFs when `shared/` is beside the repository, and files in each format the
//! project writes) fed to each reader in-process. A case fails the run when the reader
//! panics, takes longer than the case limit, or accepts a file and returns a non-finite
//! number or a broken consistency; a refusal is the expected outcome.
//!
//! ```text
//! fuzz_readers [--seconds S] [--seed N] [--case-seconds T]
//! ```
//!
//! Prints one line per reader with its counts by outcome, and every failing case with the
//! seed that reproduces it (the mutated file is kept under the corpus folder).

mod mutate;
mod readers;

use dexforge_envs::rng::Rng;
use readers::{Reader, Verdict};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Counts of one reader's cases by outcome.
#[derive(Default)]
struct Counts {
    refused: usize,
    refused_unlocated: usize,
    accepted: usize,
    panicked: usize,
    non_finite: usize,
    wrong: usize,
    /// Time spent in the reader, over all its cases.
    seconds: f64,
}

struct Job {
    run: fn(&Path) -> Verdict,
    file: PathBuf,
}

fn arg(args: &[String], name: &str, default: u64) -> Result<u64, String> {
    match args.iter().position(|a| a == name) {
        None => Ok(default),
        Some(i) => args
            .get(i + 1)
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| format!("{name} needs a whole number")),
    }
}

fn main() -> std::process::ExitCode {
    match run() {
        Ok(true) => std::process::ExitCode::SUCCESS,
        Ok(false) => std::process::ExitCode::FAILURE,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// One case in this many is not a mutation but a link to `/dev/zero` in the file's place.
const DEV_ZERO_ONE_IN: u64 = 64;

/// Puts the case at `target`: the mutated bytes, or a link to `/dev/zero` (a file without
/// end). A link left by an earlier case is removed first (writing through it would write
/// to the device).
fn put(target: &Path, mutated: &[u8], zero: bool) -> std::io::Result<()> {
    match std::fs::remove_file(target) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(e),
        _ => {}
    }
    if zero {
        std::os::unix::fs::symlink("/dev/zero", target)
    } else {
        std::fs::write(target, mutated)
    }
}

/// Writes case `case` of `reader` and returns the path the reader is to read.
fn write_case(reader: &Reader, root: &Path, rng: &mut Rng, case: u64) -> Result<PathBuf, String> {
    let io = |p: &Path, e: std::io::Error| format!("{}: {e}", p.display());
    let seed = &reader.seeds[(rng.next_u64() % reader.seeds.len() as u64) as usize];
    let bytes = std::fs::read(seed).map_err(|e| io(seed, e))?;
    let mutated = mutate::mutate(&bytes, rng);
    let zero = rng.next_u64() % DEV_ZERO_ONE_IN == 0;
    match &reader.store {
        // A store is copied whole and one of its files replaced.
        Some(store) => {
            let copy = root.join("case.zarr");
            let _ = std::fs::remove_dir_all(&copy);
            copy_tree(store, &copy).map_err(|e| io(&copy, e))?;
            let target = copy.join(seed.strip_prefix(store).expect("inside the store"));
            put(&target, &mutated, zero).map_err(|e| io(&target, e))?;
            Ok(copy)
        }
        None => {
            let ext = seed
                .extension()
                .map_or(String::new(), |e| e.to_string_lossy().to_string());
            let name = format!("fuzz_case_{}.{ext}", case % 2);
            let target = seed.with_file_name(name);
            put(&target, &mutated, zero).map_err(|e| io(&target, e))?;
            Ok(target)
        }
    }
}

fn copy_tree(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        if e.file_type()?.is_dir() {
            copy_tree(&e.path(), &to.join(e.file_name()))?;
        } else {
            std::fs::copy(e.path(), to.join(e.file_name()))?;
        }
    }
    Ok(())
}

fn run() -> Result<bool, String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seconds = arg(&args, "--seconds", 60)?;
    let seed = arg(&args, "--seed", 1)?;
    let case_seconds = arg(&args, "--case-seconds", 20)?;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/fuzz-readers");
    let readers = readers::corpus(&root)?;
    // Panics are outcomes here; their messages are collected, not printed.
    std::panic::set_hook(Box::new(|_| {}));
    // One worker thread runs the cases (a panic is caught inside it); the main thread keeps
    // the time limit, so a case that hangs is reported and ends the run.
    let (jobs, job_rx) = mpsc::channel::<Job>();
    let (done_tx, done) = mpsc::channel::<Result<Verdict, String>>();
    std::thread::Builder::new()
        .stack_size(8 << 20)
        .spawn(move || {
            for job in job_rx {
                let out = std::panic::catch_unwind(|| (job.run)(&job.file)).map_err(|p| {
                    p.downcast_ref::<String>()
                        .cloned()
                        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                        .unwrap_or_default()
                });
                if done_tx.send(out).is_err() {
                    break;
                }
            }
        })
        .map_err(|e| e.to_string())?;
    let start = Instant::now();
    let mut counts: BTreeMap<&str, Counts> = BTreeMap::new();
    let mut failures = Vec::new();
    // Refusals that do not name the file (reported, not failed: the message is still clear).
    let mut unlocated = Vec::new();
    let mut case = 0u64;
    while start.elapsed() < Duration::from_secs(seconds) {
        let reader = &readers[(case % readers.len() as u64) as usize];
        let case_seed = Rng::derive(seed, case);
        let mut rng = Rng::new(case_seed);
        let file = write_case(reader, &root, &mut rng, case)?;
        jobs.send(Job {
            run: reader.run,
            file: file.clone(),
        })
        .map_err(|e| e.to_string())?;
        let c = counts.entry(reader.name).or_default();
        let before = failures.len();
        let what = |m: &str| {
            format!(
                "{}: case {case} (--seed {seed}): {m} [{}]",
                reader.name,
                file.display()
            )
        };
        let asked = Instant::now();
        let answer = done.recv_timeout(Duration::from_secs(case_seconds));
        c.seconds += asked.elapsed().as_secs_f64();
        match answer {
            Err(_) => {
                failures.push(what(&format!("no answer within {case_seconds} s")));
                report(&counts, &failures, case + 1, start);
                return Ok(false);
            }
            Ok(Err(panic)) => {
                c.panicked += 1;
                failures.push(what(&format!("panicked: {panic}")));
            }
            Ok(Ok(Err(message))) => {
                let name = file
                    .file_name()
                    .map_or(String::new(), |n| n.to_string_lossy().to_string());
                if message.contains(&name) {
                    c.refused += 1;
                } else {
                    c.refused_unlocated += 1;
                    if unlocated.len() < 10 {
                        unlocated.push(what(&message));
                    }
                }
            }
            Ok(Ok(Ok(accepted))) => {
                if let Some(x) = accepted.values.iter().find(|x| !x.is_finite()) {
                    c.non_finite += 1;
                    failures.push(what(&format!("accepted, with the value {x}")));
                } else if let Some(w) = accepted.wrong {
                    c.wrong += 1;
                    failures.push(what(&format!("accepted, with {w}")));
                } else {
                    c.accepted += 1;
                }
            }
        }
        if failures.len() > before && failures.len() <= 20 && file.is_file() {
            // The failing file is kept for a rerun.
            let _ = std::fs::copy(&file, root.join(format!("failure_{case}")));
        }
        case += 1;
    }
    report(&counts, &failures, case, start);
    for u in &unlocated {
        println!("NO FILE {u}");
    }
    Ok(failures.is_empty())
}

fn report(counts: &BTreeMap<&str, Counts>, failures: &[String], cases: u64, start: Instant) {
    println!(
        "{cases} cases in {:.0} s\n{:<18} {:>8} {:>10} {:>8} {:>8} {:>10} {:>6} {:>8}",
        start.elapsed().as_secs_f64(),
        "reader",
        "refused",
        "no file",
        "accepted",
        "panicked",
        "non-finite",
        "wrong",
        "seconds"
    );
    for (name, c) in counts {
        println!(
            "{name:<18} {:>8} {:>10} {:>8} {:>8} {:>10} {:>6} {:>8.1}",
            c.refused,
            c.refused_unlocated,
            c.accepted,
            c.panicked,
            c.non_finite,
            c.wrong,
            c.seconds
        );
    }
    for f in failures.iter().take(50) {
        println!("FAIL {f}");
    }
}
