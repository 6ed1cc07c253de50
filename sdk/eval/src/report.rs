//! The results of an evaluation: per run, the best success rate over its evaluations; per
//! task and encoder, the mean and spread of that over views and seeds, laid out as the paper's
//! simulation table (tasks as columns, encoders as rows); every evaluation as CSV and JSON; and
//! a learning-curve PNG per task.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use crate::EvalError;
use crate::evaluation::Evaluation;
use crate::spec::{EvalSpec, RunKey};

/// One run's result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunResult {
    /// The run.
    #[serde(flatten)]
    pub key: RunKey,
    /// The best success rate over its evaluations.
    pub best: f64,
    /// The gradient step of the first evaluation that reached it.
    pub best_step: usize,
    /// Evaluations logged.
    pub evaluations: usize,
    /// Whether every evaluation of the spec is logged.
    pub complete: bool,
}

/// One cell of the table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Cell {
    /// The task (column).
    pub task: String,
    /// The encoder's label (row).
    pub encoder: String,
    /// Mean over the runs (views x seeds) of their best success rates.
    pub mean: f64,
    /// Their standard deviation (population; 0 for one run).
    pub std: f64,
    /// Runs with at least one evaluation.
    pub runs: usize,
    /// Runs the spec asks for.
    pub runs_planned: usize,
}

/// Everything an evaluation produced.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    /// Tasks, in the spec's order.
    pub tasks: Vec<String>,
    /// Encoder labels, in the spec's order.
    pub encoders: Vec<String>,
    /// Per run.
    pub runs: Vec<RunResult>,
    /// Per task and encoder.
    pub cells: Vec<Cell>,
    /// Per task, in the spec's order: the demonstrator's own success.
    pub demonstrators: Vec<DemonstratorSuccess>,
    /// Every evaluation.
    pub evaluations: Vec<Evaluation>,
}

impl Report {
    /// The report of the evaluations logged so far for `spec`.
    pub fn new(spec: &EvalSpec, log: &[Evaluation]) -> Report {
        let planned = spec.runs();
        let n_evals = spec.eval_steps().len();
        let mut by_run: BTreeMap<RunKey, Vec<&Evaluation>> = BTreeMap::new();
        for e in log {
            by_run.entry(e.key()).or_default().push(e);
        }
        let mut runs = Vec::new();
        for key in &planned {
            let Some(evals) = by_run.get(key) else {
                continue;
            };
            let mut best = (f64::NEG_INFINITY, 0);
            let mut sorted = evals.clone();
            sorted.sort_by_key(|e| e.step);
            for e in &sorted {
                if e.success_rate > best.0 {
                    best = (e.success_rate, e.step);
                }
            }
            runs.push(RunResult {
                key: key.clone(),
                best: best.0,
                best_step: best.1,
                evaluations: sorted.len(),
                complete: sorted.len() >= n_evals,
            });
        }
        let encoders: Vec<String> = spec
            .encoders
            .iter()
            .map(|e| e.label().to_string())
            .collect();
        let mut cells = Vec::new();
        for task in &spec.tasks {
            for enc in &encoders {
                let bests: Vec<f64> = runs
                    .iter()
                    .filter(|r| &r.key.task == task && &r.key.encoder == enc)
                    .map(|r| r.best)
                    .collect();
                let n = bests.len();
                let mean = bests.iter().sum::<f64>() / n.max(1) as f64;
                let var = bests.iter().map(|b| (b - mean).powi(2)).sum::<f64>() / n.max(1) as f64;
                cells.push(Cell {
                    task: task.clone(),
                    encoder: enc.clone(),
                    mean,
                    std: var.sqrt(),
                    runs: n,
                    runs_planned: planned
                        .iter()
                        .filter(|k| &k.task == task && &k.encoder == enc)
                        .count(),
                });
            }
        }
        let mut evaluations = log.to_vec();
        evaluations.sort_by(|a, b| (a.key(), a.step).cmp(&(b.key(), b.step)));
        // A task's runs train on one set of demonstrations: any evaluation that knows its
        // demonstrator's tally gives it (one resumed from an older log may not).
        let demonstrators = spec
            .tasks
            .iter()
            .map(|task| {
                let d = evaluations
                    .iter()
                    .filter(|e| &e.task == task)
                    .find_map(|e| e.demonstrator);
                DemonstratorSuccess {
                    task: task.clone(),
                    attempts: d.map(|d| d.attempts),
                    successes: d.map(|d| d.successes),
                    success_rate: d.map(|d| d.success_rate()),
                }
            })
            .collect();
        Report {
            tasks: spec.tasks.clone(),
            encoders,
            runs,
            cells,
            demonstrators,
            evaluations,
        }
    }

    /// The demonstrator's success on `task`.
    pub fn demonstrator(&self, task: &str) -> Option<&DemonstratorSuccess> {
        self.demonstrators.iter().find(|d| d.task == task)
    }

    /// The cell of `task` and `encoder`.
    pub fn cell(&self, task: &str, encoder: &str) -> Option<&Cell> {
        self.cells
            .iter()
            .find(|c| c.task == task && c.encoder == encoder)
    }

    /// The paper-style markdown table: success rate in percent, mean ± standard deviation over
    /// views and seeds, tasks as columns plus their average, encoders as rows. A cell whose runs
    /// are not all done says how many are.
    pub fn table(&self) -> String {
        let mut s = String::from("| Encoder |");
        for t in &self.tasks {
            s += &format!(" {} |", crate::spec::task_name(t));
        }
        s += " Average |\n|---|";
        s += &"---|".repeat(self.tasks.len() + 1);
        s.push('\n');
        for enc in &self.encoders {
            s += &format!("| {enc} |");
            let mut means = Vec::new();
            for t in &self.tasks {
                match self.cell(t, enc) {
                    Some(c) if c.runs > 0 => {
                        means.push(c.mean);
                        let partial = if c.runs < c.runs_planned {
                            format!(" ({}/{} runs)", c.runs, c.runs_planned)
                        } else {
                            String::new()
                        };
                        s += &format!(" {:.1} ± {:.1}{partial} |", 100.0 * c.mean, 100.0 * c.std);
                    }
                    _ => s += " - |",
                }
            }
            if means.len() == self.tasks.len() {
                s += &format!(
                    " {:.1} |\n",
                    100.0 * means.iter().sum::<f64>() / means.len() as f64
                );
            } else {
                s += " - |\n";
            }
        }
        s += &self.caption();
        s
    }

    /// The table's caption: the metric, what the ± is, and n.
    fn caption(&self) -> String {
        // A value when every item agrees, else its range.
        fn one_or_range(mut v: Vec<usize>) -> String {
            v.sort_unstable();
            v.dedup();
            match (v.first(), v.last()) {
                (Some(a), Some(b)) if a == b => a.to_string(),
                (Some(a), Some(b)) => format!("{a}-{b}"),
                _ => "0".into(),
            }
        }
        let rollouts = one_or_range(self.evaluations.iter().map(|e| e.rollouts).collect());
        let evals = one_or_range(self.runs.iter().map(|r| r.evaluations).collect());
        let n = one_or_range(
            self.cells
                .iter()
                .filter(|c| c.runs > 0)
                .map(|c| c.runs)
                .collect(),
        );
        let demonstrators: Vec<String> = self
            .demonstrators
            .iter()
            .map(|d| match (d.success_rate, d.attempts, d.successes) {
                (Some(r), Some(a), Some(k)) => format!(
                    "{} {:.1} ({k} of {a} attempts)",
                    crate::spec::task_name(&d.task),
                    100.0 * r
                ),
                _ => format!("{} unknown", crate::spec::task_name(&d.task)),
            })
            .collect();
        format!(
            "\nSuccess rate (%): each run's best of its {evals} evaluations of {rollouts} \
             rollouts; mean ± standard deviation over a cell's n = {n} runs (policy seeds x \
             camera views); Average: the mean of the row's cells. The demonstrator's own \
             success (%) while making the demonstrations: {} (unknown: no tally was kept with \
             them, as for imported human demonstrations).\n",
            demonstrators.join(", ")
        )
    }

    /// Every evaluation as CSV (one row each, a header first).
    pub fn csv(&self) -> String {
        let mut s = String::from(
            "task,encoder,view,seed,step,successes,rollouts,success_rate,train_loss,mean_steps,render,encoder_id,seconds,demonstrator_attempts,demonstrator_successes,demonstrator_success_rate\n",
        );
        for e in &self.evaluations {
            // Unknown: empty fields.
            let (da, ds, dr) = e.demonstrator.map_or_else(Default::default, |d| {
                (
                    d.attempts.to_string(),
                    d.successes.to_string(),
                    d.success_rate().to_string(),
                )
            });
            s += &format!(
                "{},{},{},{},{},{},{},{},{},{},{},{},{:.3},{da},{ds},{dr}\n",
                csv_field(&e.task),
                csv_field(&e.encoder),
                csv_field(&e.view),
                e.seed,
                e.step,
                e.successes,
                e.rollouts,
                e.success_rate,
                e.train_loss,
                e.mean_steps,
                csv_field(&e.render),
                csv_field(&e.encoder_id),
                e.seconds
            );
        }
        s
    }

    /// Writes `table.md`, `results.csv`, `results.json` and `curves/<task>.png` into `out`.
    pub fn write(&self, out: &Path) -> Result<(), EvalError> {
        let put = |name: &str, text: String| {
            let p = out.join(name);
            std::fs::write(&p, text).map_err(|e| EvalError::io(&p, e))
        };
        put("table.md", self.table())?;
        put("results.csv", self.csv())?;
        put(
            "results.json",
            serde_json::to_string_pretty(self).map_err(|e| EvalError::Invalid(e.to_string()))?,
        )?;
        let curves = out.join("curves");
        std::fs::create_dir_all(&curves).map_err(|e| EvalError::io(&curves, e))?;
        for task in &self.tasks {
            let p = curves.join(format!("{}.png", crate::spec::task_name(task)));
            plot::learning_curves(&self.curves(task), self.demonstrator(task), task, &p)?;
        }
        Ok(())
    }

    /// Per encoder, the success rate over the runs of `task` at each evaluation step: mean,
    /// spread and count.
    pub fn curves(&self, task: &str) -> Vec<(String, Vec<CurvePoint>)> {
        self.encoders
            .iter()
            .map(|enc| {
                let mut at: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
                for e in self
                    .evaluations
                    .iter()
                    .filter(|e| e.task == task && &e.encoder == enc)
                {
                    at.entry(e.step).or_default().push(e.success_rate);
                }
                let pts = at
                    .into_iter()
                    .map(|(step, rates)| {
                        let n = rates.len();
                        let mean = rates.iter().sum::<f64>() / n as f64;
                        let var = rates.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n as f64;
                        CurvePoint {
                            step,
                            mean,
                            std: var.sqrt(),
                            n,
                        }
                    })
                    .collect();
                (enc.clone(), pts)
            })
            .collect()
    }
}

/// A CSV field, quoted when it holds a comma, a quote or a line break.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

pub mod plot;
mod series;

pub use series::{CurvePoint, DemonstratorSuccess};
