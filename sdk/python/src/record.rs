//! `dexforge._native.record_*`: what `dexforge record` does to a finished hand recording before
//! replaying it (resampling to the control rate, the joint targets' range check) and the twin's
//! wrist-to-flange mapping, for Python.

use dexforge_demos::command::{FlangeMap, hand_for};
use dexforge_demos::record::{Trajectory, check_targets};
use dexforge_envs::Env;
use dexforge_retarget::kinematics::Pose;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

fn err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Rows of a 2-D array.
fn rows(a: &PyReadonlyArray2<'_, f64>) -> Vec<Vec<f64>> {
    a.as_array()
        .rows()
        .into_iter()
        .map(|r| r.to_vec())
        .collect()
}

/// Wrist poses from an (n, 7) array of (x, y, z, qw, qx, qy, qz).
fn poses(a: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<Pose>> {
    if a.shape()[1] != 7 {
        return Err(err(format!(
            "wrist poses must be rows of 7 values (x, y, z, qw, qx, qy, qz), got {}",
            a.shape()[1]
        )));
    }
    let flat: Vec<f64> = rows(a).into_iter().flatten().collect();
    dexforge_retarget::wrist::poses_from_rows(&flat).map_err(err)
}

fn array<'py>(
    py: Python<'py>,
    rows: Vec<Vec<f64>>,
    width: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let n = rows.len();
    let a =
        Array2::from_shape_vec((n, width), rows.into_iter().flatten().collect()).map_err(err)?;
    Ok(a.into_pyarray(py))
}

/// An environment of `task` reset with `seed`, as `dexforge record` makes it.
fn env_at(task: &str, seed: u64) -> PyResult<Env> {
    let mut env = Env::new(task).map_err(err)?;
    env.set_action_noise(0.0).map_err(err)?;
    env.reset(seed);
    Ok(env)
}

/// The hand joints of `task` as `dexforge record` takes a trajectory's columns: (name, lower,
/// upper) per column, ranges in radians.
#[pyfunction]
fn record_hand(task: &str) -> PyResult<Vec<(String, f64, f64)>> {
    let env = Env::new(task).map_err(err)?;
    let (hand, _) = hand_for(&env).map_err(err)?;
    Ok(hand
        .joints
        .iter()
        .map(|j| (j.name.clone(), j.range[0], j.range[1]))
        .collect())
}

/// `joints` (n, j) and optional `wrists` (n, 7) resampled from `fps` to `rate` frames per
/// second, as `dexforge record --fps` does.
#[pyfunction]
#[pyo3(signature = (joints, fps, rate, wrists=None))]
fn record_resample<'py>(
    py: Python<'py>,
    joints: PyReadonlyArray2<'py, f64>,
    fps: f64,
    rate: f64,
    wrists: Option<PyReadonlyArray2<'py, f64>>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Option<Bound<'py, PyArray2<f64>>>)> {
    let width = joints.shape()[1];
    let wrists = wrists.as_ref().map(poses).transpose()?;
    let t = Trajectory::new(rows(&joints), wrists)
        .and_then(|t| t.resample(fps, rate))
        .map_err(err)?;
    let w = match &t.wrists {
        Some(w) => {
            let flat = dexforge_retarget::wrist::pose_rows(w);
            Some(array(py, flat.chunks(7).map(<[f64]>::to_vec).collect(), 7)?)
        }
        None => None,
    };
    Ok((array(py, t.joints, width)?, w))
}

/// The note on `joints` (n, j, the columns of [`record_hand`]) outside their ranges, or None;
/// a ValueError for one far outside (degrees given, or another hand's joints).
#[pyfunction]
fn record_check_targets(task: &str, joints: PyReadonlyArray2<'_, f64>) -> PyResult<Option<String>> {
    let env = Env::new(task).map_err(err)?;
    let (hand, _) = hand_for(&env).map_err(err)?;
    let names: Vec<String> = hand.joints.iter().map(|j| j.name.clone()).collect();
    let ranges: Vec<[f64; 2]> = hand.joints.iter().map(|j| j.range).collect();
    if joints.shape()[1] != names.len() {
        return Err(err(format!(
            "{} columns, task '{task}''s hand has {} joints",
            joints.shape()[1],
            names.len()
        )));
    }
    check_targets(&rows(&joints), &names, &ranges).map_err(err)
}

/// The twin task's flange targets (n, 7: x, y, z, qw, qx, qy, qz) for wrist poses `wrists`
/// (n, 7), the first the origin, from the reset with `seed`: the pose part of the actions
/// `dexforge record` gives the task.
#[pyfunction]
#[pyo3(signature = (task, wrists, seed=0))]
fn record_flange_targets<'py>(
    py: Python<'py>,
    task: &str,
    wrists: PyReadonlyArray2<'py, f64>,
    seed: u64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let wrists = poses(&wrists)?;
    let env = env_at(task, seed)?;
    let (_, cfg) = hand_for(&env).map_err(err)?;
    let map = FlangeMap::new(&env, cfg.wrist_to_robot).map_err(err)?;
    let rows = map
        .targets(&wrists)
        .into_iter()
        .map(|r| r.to_vec())
        .collect();
    array(py, rows, 7)
}

/// Adds the functions to the native module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(record_hand, m)?)?;
    m.add_function(wrap_pyfunction!(record_resample, m)?)?;
    m.add_function(wrap_pyfunction!(record_check_targets, m)?)?;
    m.add_function(wrap_pyfunction!(record_flange_targets, m)?)?;
    Ok(())
}
