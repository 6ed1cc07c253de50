//! `dexforge.eval`: the scoring protocol from Python. `eval_run` runs a spec (its TOML file or
//! its fields as JSON) into an output folder; `eval_rollouts` scores any Python policy (a
//! callable from features and proprioception to actions, for example a user's torch module)
//! in the same batched rollouts the protocol uses.

use dexforge_eval::features::FeatureSource;
use dexforge_eval::rollout::Rollouts;
use dexforge_eval::spec::{EncoderEntry, Look, RenderSpec};
use dexforge_eval::{EvalError, EvalSpec};

use crate::encoders::PyFnEncoder;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

fn err(e: EvalError) -> PyErr {
    match e {
        EvalError::Spec { .. } => PyValueError::new_err(e.to_string()),
        _ => PyRuntimeError::new_err(e.to_string()),
    }
}

/// Runs (or resumes) a spec into `out` and returns the report as JSON. `spec` is a TOML file's
/// path, or, with `is_json`, the spec's fields as a JSON object. `encoders` gives the spec's
/// external encoders (`python` or `supplied` entries) by label: `(callable, id)`, the id
/// `None` for the callable's `id` attribute.
#[pyfunction]
#[pyo3(signature = (spec, out, is_json=false, encoders=None))]
fn eval_run(
    py: Python<'_>,
    spec: &str,
    out: std::path::PathBuf,
    is_json: bool,
    encoders: Option<std::collections::BTreeMap<String, (Bound<'_, PyAny>, Option<String>)>>,
) -> PyResult<String> {
    let spec = if is_json {
        let s: EvalSpec =
            serde_json::from_str(spec).map_err(|e| PyValueError::new_err(format!("spec: {e}")))?;
        s.check().map_err(err)?;
        s
    } else {
        EvalSpec::from_file(spec.as_ref()).map_err(err)?
    };
    let mut supplied = dexforge_eval::Supplied::new();
    for (label, (f, id)) in encoders.unwrap_or_default() {
        let Some(entry) = spec.encoder(&label) else {
            return Err(PyValueError::new_err(format!(
                "encoders: the spec has no encoder labelled '{label}'"
            )));
        };
        let id = id.or_else(|| entry.id.clone());
        let enc = PyFnEncoder::new(&f, id, Some(spec.render.size))
            .map_err(|e| PyValueError::new_err(format!("encoder '{label}': {e}")))?;
        supplied.insert(label, std::sync::Arc::new(enc));
    }
    let report = py
        .detach(|| dexforge_eval::run_with(&spec, &out, &supplied, &mut |_| {}))
        .map_err(err)?;
    to_json(&report)
}

/// Parses a spec given as JSON (a ValueError naming the mistake).
fn spec_from_json(spec: &str) -> PyResult<EvalSpec> {
    let s: EvalSpec =
        serde_json::from_str(spec).map_err(|e| PyValueError::new_err(format!("spec: {e}")))?;
    s.check().map_err(err)?;
    Ok(s)
}

fn to_json(v: &impl serde::Serialize) -> PyResult<String> {
    serde_json::to_string(v).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// Checks a spec given as JSON (a ValueError naming the mistake), before anything is built.
#[pyfunction]
fn eval_check(spec: &str) -> PyResult<()> {
    spec_from_json(spec).map(|_| ())
}

/// A spec file's fields as JSON, relative paths taken from the file's folder (as `eval_run`
/// reads a file).
#[pyfunction]
fn eval_spec_file(path: std::path::PathBuf) -> PyResult<String> {
    to_json(&EvalSpec::from_file(&path).map_err(err)?)
}

/// A sweep's first step: generates every task's demonstrations into `out/demos/` and returns
/// the spec (JSON) with them named in `demos.prepared`, then one spec per run (JSON list).
#[pyfunction]
fn eval_prepare(
    py: Python<'_>,
    spec: &str,
    out: std::path::PathBuf,
) -> PyResult<(String, Vec<String>)> {
    let spec = spec_from_json(spec)?;
    let shared = py
        .detach(|| dexforge_eval::prepare(&spec, &out, &mut |_| {}))
        .map_err(err)?;
    let parts = shared
        .split()
        .iter()
        .map(|(_, one)| to_json(one))
        .collect::<PyResult<_>>()?;
    Ok((to_json(&shared)?, parts))
}

/// A sweep's last step: the evaluations of the runs' output folders `parts`, put together as
/// one evaluation of `spec` in `out`; returns the report as JSON.
#[pyfunction]
fn eval_merge(
    spec: &str,
    out: std::path::PathBuf,
    parts: Vec<std::path::PathBuf>,
) -> PyResult<String> {
    let spec = spec_from_json(spec)?;
    to_json(&dexforge_eval::merge(&spec, &out, &parts).map_err(err)?)
}

/// Scores `policy` on `task`: `rollouts` episodes together, rollout i from the reset of seed
/// `eval_seed + i`. `policy(features, proprio)` gets float32 arrays (k, dim) and (k, proprio)
/// for the k rollouts still running and returns (k, action_dim) actions. The features are the
/// observation after its proprioceptive part (`encoder=None`), a native encoder's, given as
/// `(name, weights, heads)`, or a Python callable's (`uint8 (N, H, W, 3)` frames in, `(N, D)`
/// out, its id `encoder_id` or its `id` attribute) of the `view` frame. Returns (success per
/// rollout, steps per rollout).
#[pyfunction]
#[pyo3(signature = (task, policy, rollouts=50, eval_seed=1_000_000, encoder=None, view=None, size=256, quality="reference", horizon=None, action_noise=None, encoder_id=None))]
#[allow(clippy::too_many_arguments)]
fn eval_rollouts(
    py: Python<'_>,
    task: &str,
    policy: Bound<'_, PyAny>,
    rollouts: usize,
    eval_seed: u64,
    encoder: Option<Bound<'_, PyAny>>,
    view: Option<String>,
    size: usize,
    quality: &str,
    horizon: Option<usize>,
    action_noise: Option<f64>,
    encoder_id: Option<String>,
) -> PyResult<(Vec<bool>, Vec<usize>)> {
    let spec = dexforge_envs::spec(task).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let source =
        match encoder {
            None => FeatureSource::State {
                dim: spec.obs_dim - spec.proprio_dim,
            },
            Some(e) if e.is_callable() => FeatureSource::Pixels(std::sync::Arc::new(
                PyFnEncoder::new(&e, encoder_id, Some(size))?,
            )),
            Some(e) => {
                let (name, weights, heads): (String, std::path::PathBuf, Option<usize>) =
                    e.extract().map_err(|_| {
                        PyValueError::new_err(
                            "encoder must be None, a callable or a (name, weights, heads) tuple",
                        )
                    })?;
                let entry = EncoderEntry::native(&name, Some(weights), heads);
                FeatureSource::load(&entry, spec.obs_dim, &dexforge_policies::Device::Cpu)
                    .map_err(err)?
            }
        };
    let view = match (&source, view) {
        (FeatureSource::Pixels(_), None) => {
            return Err(PyValueError::new_err(
                "an image encoder needs a `view` (a camera of the task)",
            ));
        }
        (_, v) => v.unwrap_or_default(),
    };
    let render = RenderSpec {
        quality: match quality {
            "reference" => Look::Reference,
            "fast" => Look::Fast,
            q => {
                return Err(PyValueError::new_err(format!(
                    "unknown quality '{q}'; use 'reference' or 'fast'"
                )));
            }
        },
        size,
    };
    let mut envs = Rollouts::with(task, rollouts, horizon, action_noise).map_err(err)?;
    let (dim, p, a) = (source.dim(), spec.proprio_dim, spec.action_dim);
    let outcome = envs
        .run_with(
            &source,
            &view,
            &render,
            eval_seed,
            &mut |live, features, proprio| {
                let k = live.len();
                let call = || -> PyResult<Vec<f32>> {
                    let f = Array2::from_shape_vec((k, dim), features.to_vec())
                        .map_err(|e| PyValueError::new_err(e.to_string()))?
                        .into_pyarray(py);
                    let pr = Array2::from_shape_vec((k, p), proprio.to_vec())
                        .map_err(|e| PyValueError::new_err(e.to_string()))?
                        .into_pyarray(py);
                    let out = policy.call1((f, pr))?;
                    let np = py.import("numpy")?;
                    let arr = np.call_method1("ascontiguousarray", (out, "float32"))?;
                    let arr: PyReadonlyArray2<'_, f32> = arr.extract().map_err(|_| {
                        PyValueError::new_err(format!(
                            "the policy must return a ({k}, {a}) array of actions"
                        ))
                    })?;
                    if arr.shape() != [k, a] {
                        let got = arr.shape();
                        return Err(PyValueError::new_err(format!(
                            "the policy returned shape ({}, {}), expected ({k}, {a})",
                            got[0], got[1]
                        )));
                    }
                    Ok(arr.as_slice()?.to_vec())
                };
                call().map_err(|e| EvalError::Invalid(format!("policy: {e}")))
            },
        )
        .map_err(err)?;
    Ok((outcome.success, outcome.steps))
}

/// Adds the functions to the native module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(eval_run, m)?)?;
    m.add_function(wrap_pyfunction!(eval_rollouts, m)?)?;
    m.add_function(wrap_pyfunction!(eval_prepare, m)?)?;
    m.add_function(wrap_pyfunction!(eval_spec_file, m)?)?;
    m.add_function(wrap_pyfunction!(eval_check, m)?)?;
    m.add_function(wrap_pyfunction!(eval_merge, m)?)?;
    Ok(())
}
