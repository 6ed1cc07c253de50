//! The protocol loop. Runs go in the order of [`EvalSpec::runs`]; each trains from its seed
//! and is evaluated at every [`EvalSpec::eval_steps`] step.
//!
//! Crash safety and resumption: after each evaluation the trainer's whole state (weights, Adam
//! moments, minibatch generator, step count) is saved as `runs/<run>/step-<k>/`, then the
//! evaluation is appended to `evaluations.jsonl` and flushed to disk, and only then is the
//! previous checkpoint removed. A run started again on the same output folder reads the log,
//! skips what it holds, and continues every unfinished run from the checkpoint of its last
//! logged evaluation. Training, sampling and rollouts are deterministic, so the results equal
//! those of a run never interrupted (all but the recorded wall times).

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use dexforge_demos::stored::StoredEpisode;

use crate::EvalError;
use crate::demos::{self, CacheKey, Samples};
use crate::evaluation::Evaluation;
use crate::features::{FeatureSource, Supplied};
use crate::policy::Trainer;
use crate::report::Report;
use crate::rollout::Rollouts;
use crate::spec::{EvalSpec, Look, RunKey};
use dexforge_policies::Device;

/// What the loop reports as it goes (for progress bars).
#[derive(Debug)]
pub enum Event<'a> {
    /// Preparing a task's data: `what` (generating demonstrations, embedding frames), `done`
    /// of `total` episodes.
    Prepare {
        /// What is being prepared.
        what: &'a str,
        /// Episodes done.
        done: usize,
        /// Episodes in all.
        total: usize,
    },
    /// A run starts (or resumes at `from_step`).
    RunStart {
        /// The run.
        key: &'a RunKey,
        /// Its position in the grid, from 0.
        index: usize,
        /// Runs in the grid.
        runs: usize,
        /// Gradient steps already taken (0 for a fresh run).
        from_step: usize,
    },
    /// An evaluation finished and was logged.
    Evaluated {
        /// The evaluation.
        eval: &'a Evaluation,
        /// The run's best success rate so far.
        best: f64,
    },
}

/// Runs `spec` into the output folder `out` (created when missing; an existing one must hold
/// the same spec, and its finished evaluations are kept) and writes the report there.
pub fn run(
    spec: &EvalSpec,
    out: &Path,
    progress: &mut dyn FnMut(Event<'_>),
) -> Result<Report, EvalError> {
    run_with(spec, out, &Supplied::new(), progress)
}

/// As [`run`], with the encoders of the spec's external entries (`python` factories and
/// `supplied` ones) given by label: any [`dexforge_encoders::Encoder`], such as a Python
/// callable the bindings wrap. Each evaluation records the encoder's id, and a run resumes
/// only with an encoder of the id it was trained with.
pub fn run_with(
    spec: &EvalSpec,
    out: &Path,
    supplied: &Supplied,
    progress: &mut dyn FnMut(Event<'_>),
) -> Result<Report, EvalError> {
    spec.check()?;
    // Every weights file opens before anything is generated (minutes of demonstrations
    // and their features come first, a missing checkpoint would be found only after them).
    for e in spec
        .encoders
        .iter()
        .filter(|e| !e.is_state() && !e.is_external())
    {
        if let Some(w) = &e.weights {
            let ok = std::fs::File::open(w)
                .and_then(|f| f.metadata())
                .and_then(|m| {
                    m.is_file()
                        .then_some(())
                        .ok_or_else(|| std::io::Error::other("not a file"))
                });
            ok.map_err(|err| EvalError::io(w, format!("encoder '{}': weights: {err}", e.label())))?;
        }
    }
    // And every dataset or pickle `demos.paths` (or `prepare`) names is there.
    for (key, named) in [
        ("paths", &spec.demos.paths),
        ("prepared", &spec.demos.prepared),
    ] {
        for (task, path) in named {
            std::fs::metadata(path).map_err(|err| {
                EvalError::io(path, format!("demos.{key} for task '{task}': {err}"))
            })?;
        }
    }
    // Every external encoder is at hand before anything is generated (loading one only
    // looks it up).
    for e in spec.encoders.iter().filter(|e| e.is_external()) {
        FeatureSource::load_with(e, 0, &Device::Cpu, supplied)?;
        if let (Some(want), Some(enc)) = (&e.id, supplied.get(e.label())) {
            if enc.id() != want {
                return Err(EvalError::Invalid(format!(
                    "encoder '{}': the spec gives id '{want}', the encoder's is '{}'",
                    e.label(),
                    enc.id()
                )));
            }
        }
    }
    std::fs::create_dir_all(out).map_err(|e| EvalError::io(out, e))?;
    claim(out, spec)?;
    let _held = hold(out)?;
    let log_path = out.join("evaluations.jsonl");
    let mut log = read_log(&log_path)?;
    // A folder's evaluations of an external encoder were made with one id: another encoder
    // under the same label would be reported as if it had made them.
    for (label, enc) in supplied {
        if let Some(e) = log
            .iter()
            .find(|e| &e.encoder == label && e.encoder_id != enc.id())
        {
            return Err(EvalError::Invalid(format!(
                "{}: the evaluations of encoder '{label}' were made with encoder id '{}', this encoder's id is '{}'; use another output folder for another encoder",
                log_path.display(),
                e.encoder_id,
                enc.id()
            )));
        }
    }
    let runs = spec.runs();
    let mut pixel_encoders: BTreeMap<String, FeatureSource> = BTreeMap::new();
    let mut episodes: BTreeMap<String, (PathBuf, Vec<StoredEpisode>)> = BTreeMap::new();
    let mut demonstrators: BTreeMap<String, Option<demos::Demonstrator>> = BTreeMap::new();
    let mut samples: Option<(PathBuf, Samples)> = None;
    let mut rollouts: Option<(String, Rollouts)> = None;
    for (index, key) in runs.iter().enumerate() {
        let from_step = log
            .iter()
            .filter(|e| e.key() == *key)
            .map(|e| e.step)
            .max()
            .unwrap_or(0);
        if from_step >= spec.train_steps {
            continue;
        }
        progress(Event::RunStart {
            key,
            index,
            runs: runs.len(),
            from_step,
        });
        let task_spec = dexforge_envs::spec(&key.task)?;
        let entry = spec
            .encoder(&key.encoder)
            .ok_or_else(|| EvalError::Invalid(format!("no encoder labelled '{}'", key.encoder)))?;
        let state_source;
        let source = if entry.is_state() {
            state_source = FeatureSource::State {
                dim: task_spec.obs_dim - task_spec.proprio_dim,
            };
            &state_source
        } else {
            if !pixel_encoders.contains_key(&key.encoder) {
                let s = FeatureSource::load_with(
                    entry,
                    task_spec.obs_dim,
                    &spec.candle_device()?,
                    supplied,
                )?;
                pixel_encoders.insert(key.encoder.clone(), s);
            }
            &pixel_encoders[&key.encoder]
        };
        if !episodes.contains_key(&key.task) {
            let got = demos::episodes(spec, &key.task, out, &mut |done, total| {
                progress(Event::Prepare {
                    what: "demonstrations",
                    done,
                    total,
                })
            })?;
            // Read back from the dataset, fresh or found made: the same either way.
            demonstrators.insert(key.task.clone(), demos::demonstrator(&got.0)?);
            episodes.insert(key.task.clone(), got);
        }
        // A run resumes only with the encoder it was trained with.
        if let Some(e) = log
            .iter()
            .find(|e| e.key() == *key && e.encoder_id != source.id())
        {
            return Err(EvalError::Invalid(format!(
                "{key}: its logged evaluations were made with encoder id '{}', this encoder's id is '{}'; use another output folder for another encoder",
                e.encoder_id,
                source.id()
            )));
        }
        let (_, eps) = &episodes[&key.task];
        let sdir = out.join("features").join(key.samples_dir());
        if samples.as_ref().map(|(d, _)| d) != Some(&sdir) {
            let labels = spec.demos.for_task(&key.task).labels;
            let cache_key = CacheKey {
                encoder: source.id(),
                view: key.view.clone(),
                render: spec.render.clone(),
                demos: demos::fingerprint(eps),
                labels,
            };
            let s = demos::cached(&sdir, &cache_key, || {
                demos::samples(
                    &key.task,
                    eps,
                    source,
                    &key.view,
                    &spec.render,
                    labels,
                    &mut |done, total| {
                        progress(Event::Prepare {
                            what: "demonstration features",
                            done,
                            total,
                        })
                    },
                )
            })?;
            samples = Some((sdir, s));
        }
        let data = &samples.as_ref().map(|(_, s)| s).expect("set above");
        if rollouts.as_ref().map(|(t, _)| t) != Some(&key.task) {
            // One batch of environments at a time: the last task's goes first.
            drop(rollouts.take());
            rollouts = Some((key.task.clone(), Rollouts::new(spec, &key.task)?));
        }
        let envs = &mut rollouts.as_mut().expect("set above").1;
        let run_dir = out.join("runs").join(key.dir());
        let mut trainer = if from_step == 0 {
            Trainer::new(spec, &key.task, data, key.seed)?
        } else {
            Trainer::load(spec, data, &checkpoint(&run_dir, from_step))?
        };
        let mut best = log
            .iter()
            .filter(|e| e.key() == *key)
            .map(|e| e.success_rate)
            .fold(0.0, f64::max);
        let steps = spec.eval_steps();
        for (k, step) in steps
            .into_iter()
            .enumerate()
            .filter(|&(_, s)| s > from_step)
        {
            let t0 = Instant::now();
            let before = trainer.steps();
            let losses = trainer.fit(step - before)?;
            save_checkpoint(&trainer, &run_dir, step)?;
            let base = spec.eval_base(k);
            let mut actor = trainer.actor(spec.rollouts, base);
            let outcome =
                envs.run_with(source, &key.view, &spec.render, base, &mut |live, f, p| {
                    actor.act(live, f, p)
                })?;
            let eval = Evaluation {
                task: key.task.clone(),
                encoder: key.encoder.clone(),
                view: key.view.clone(),
                seed: key.seed,
                step,
                successes: outcome.successes(),
                rollouts: outcome.success.len(),
                success_rate: outcome.success_rate(),
                train_loss: losses.iter().map(|&l| l as f64).sum::<f64>()
                    / losses.len().max(1) as f64,
                mean_steps: outcome.steps.iter().sum::<usize>() as f64
                    / outcome.steps.len().max(1) as f64,
                render: if source.needs_frames() {
                    match spec.render.quality {
                        Look::Reference => "reference".into(),
                        Look::Fast => "fast".into(),
                    }
                } else {
                    "-".into()
                },
                encoder_id: source.id(),
                demos: demos::sources(eps),
                demonstrator: demonstrators[&key.task],
                seconds: t0.elapsed().as_secs_f64(),
            };
            append_log(&log_path, &eval)?;
            if before > 0 {
                let old = checkpoint(&run_dir, before);
                std::fs::remove_dir_all(&old).map_err(|e| EvalError::io(&old, e))?;
            }
            best = best.max(eval.success_rate);
            progress(Event::Evaluated { eval: &eval, best });
            log.push(eval);
        }
        // A finished run needs no checkpoint to resume from.
        let last = checkpoint(&run_dir, spec.train_steps);
        std::fs::remove_dir_all(&last).map_err(|e| EvalError::io(&last, e))?;
    }
    let report = Report::new(spec, &log);
    report.write(out)?;
    Ok(report)
}

/// Generates (or finds) every task's demonstrations into `out/demos/` and returns the spec
/// with each task's dataset named in `demos.prepared`: what the runs of a sweep share, so that
/// separate workers train on the same episodes without generating them again.
pub fn prepare(
    spec: &EvalSpec,
    out: &Path,
    progress: &mut dyn FnMut(Event<'_>),
) -> Result<EvalSpec, EvalError> {
    spec.check()?;
    let mut shared = spec.clone();
    for task in &spec.tasks {
        let (path, _) = demos::episodes(spec, task, out, &mut |done, total| {
            progress(Event::Prepare {
                what: "demonstrations",
                done,
                total,
            })
        })?;
        shared.demos.prepared.insert(task.clone(), path);
    }
    Ok(shared)
}

/// Puts together the evaluations of a sweep's runs (the output folders of the specs of
/// [`EvalSpec::split`]) as one evaluation of `spec` in `out`, and writes its report there.
pub fn merge(spec: &EvalSpec, out: &Path, parts: &[PathBuf]) -> Result<Report, EvalError> {
    std::fs::create_dir_all(out).map_err(|e| EvalError::io(out, e))?;
    claim(out, spec)?;
    let mut all = Vec::new();
    for part in parts {
        all.extend(read_log(&part.join("evaluations.jsonl"))?);
    }
    let planned: std::collections::BTreeSet<RunKey> = spec.runs().into_iter().collect();
    if let Some(e) = all.iter().find(|e| !planned.contains(&e.key())) {
        return Err(EvalError::Invalid(format!(
            "{}: holds run {}, which is not in the spec",
            out.display(),
            e.key()
        )));
    }
    all.sort_by(|a, b| (a.key(), a.step).cmp(&(b.key(), b.step)));
    let log_path = out.join("evaluations.jsonl");
    let text: String = all
        .iter()
        .map(|e| serde_json::to_string(e).map(|l| l + "\n"))
        .collect::<Result<_, _>>()
        .map_err(|e| EvalError::Invalid(e.to_string()))?;
    std::fs::write(&log_path, text).map_err(|e| EvalError::io(&log_path, e))?;
    let report = Report::new(spec, &all);
    report.write(out)?;
    Ok(report)
}

/// The checkpoint folder of a run after `step` gradient steps.
fn checkpoint(run_dir: &Path, step: usize) -> PathBuf {
    run_dir.join(format!("step-{step}"))
}

/// Saves the trainer as a whole checkpoint: written under a temporary name, then renamed.
fn save_checkpoint(trainer: &Trainer, run_dir: &Path, step: usize) -> Result<(), EvalError> {
    let dir = checkpoint(run_dir, step);
    let tmp = run_dir.join(format!("step-{step}.partial"));
    for d in [&tmp, &dir] {
        if d.exists() {
            std::fs::remove_dir_all(d).map_err(|e| EvalError::io(d, e))?;
        }
    }
    std::fs::create_dir_all(&tmp).map_err(|e| EvalError::io(&tmp, e))?;
    trainer.save(&tmp)?;
    std::fs::rename(&tmp, &dir).map_err(|e| EvalError::io(&dir, e))
}

/// Writes the spec into a new output folder, or checks that an existing one ran the same
/// spec (resuming another spec's runs would mix results).
fn claim(out: &Path, spec: &EvalSpec) -> Result<(), EvalError> {
    let path = out.join("spec.toml");
    let text = spec.to_toml();
    match dexforge_io::read_to_string(&path, dexforge_io::EVAL_SPEC) {
        // Compared as specs, not text: a folder written before a field with a default
        // existed (the same runs) still resumes.
        Ok(old) if old == text || toml::from_str::<EvalSpec>(&old).is_ok_and(|o| &o == spec) => {
            Ok(())
        }
        Ok(_) => Err(EvalError::Invalid(format!(
            "{}: this output folder holds the runs of another spec; choose a new output folder (or delete it to start over)",
            path.display()
        ))),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            std::fs::write(&path, text).map_err(|e| EvalError::io(&path, e))
        }
        Err(e) => Err(EvalError::io(&path, e)),
    }
}

/// The lock file of an output folder that a run holds.
pub const LOCK_FILE: &str = ".dexforge-eval-lock";

/// Takes the output folder's lock for the run (held until the file is dropped): a second
/// run on the folder would train the same runs again and append to the same log. A lock
/// left by a process that died is the operating system's no more, and is taken over.
fn hold(out: &Path) -> Result<std::fs::File, EvalError> {
    use dexforge_datasets::lockfile::{LockError, take};
    let path = out.join(LOCK_FILE);
    take(&path, std::time::Duration::ZERO).map_err(|e| match e {
        LockError::Busy(holder) => EvalError::Invalid(format!(
            "{}: this output folder is in use by {holder}; wait for that run to finish (it resumes nothing that this one would not), or choose another output folder",
            out.display()
        )),
        LockError::Io(e) => EvalError::io(&path, e),
    })
}

/// The evaluations logged so far. A last line cut short (the run was killed while writing
/// it) is dropped from the file; any other unreadable line is an error naming it.
pub fn read_log(path: &Path) -> Result<Vec<Evaluation>, EvalError> {
    let text = match dexforge_io::read_to_string(path, dexforge_io::METADATA) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(EvalError::io(path, e)),
    };
    let mut out = Vec::new();
    let complete = text.ends_with('\n');
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        match serde_json::from_str::<Evaluation>(line) {
            Ok(e) => out.push(e),
            Err(_) if i + 1 == lines.len() && !complete => {
                let kept: String = lines[..i].iter().map(|l| format!("{l}\n")).collect();
                std::fs::write(path, kept).map_err(|e| EvalError::io(path, e))?;
            }
            Err(e) => {
                return Err(EvalError::Invalid(format!(
                    "{}:{}: not an evaluation record: {e}",
                    path.display(),
                    i + 1
                )));
            }
        }
    }
    Ok(out)
}

/// Appends one evaluation to the log and flushes it to disk.
fn append_log(path: &Path, eval: &Evaluation) -> Result<(), EvalError> {
    let line = serde_json::to_string(eval).map_err(|e| EvalError::Invalid(e.to_string()))?;
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| EvalError::io(path, e))?;
    f.write_all(format!("{line}\n").as_bytes())
        .and_then(|_| f.sync_all())
        .map_err(|e| EvalError::io(path, e))
}
