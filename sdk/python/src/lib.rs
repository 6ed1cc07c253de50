//! `dexforge._native`: the Rust environments, exposed to Python. The Gymnasium classes in the
//! `dexforge` Python package wrap these.
//!
//! Arrays handed to Python are Rust buffers moved into NumPy (no copy); errors become Python
//! exceptions carrying the Rust message (`ValueError` for bad arguments).

mod demos;
mod encoders;
mod eval;
mod live;
mod policies;
mod record;
mod teleop;

use dexforge_envs::{Batch, Env, EnvError, EnvState, Quality, RenderOptions};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::collections::BTreeMap;

fn err(e: EnvError) -> PyErr {
    match e {
        EnvError::UnknownTask { .. }
        | EnvError::UnknownCamera { .. }
        | EnvError::ActionLen { .. }
        | EnvError::ActionNotFinite { .. }
        | EnvError::MaskLen { .. }
        | EnvError::BadSetting { .. }
        | EnvError::BadState { .. }
        | EnvError::NoSuchEnv { .. }
        | EnvError::TaskFile(_)
        | EnvError::OutOfMemory { .. }
        | EnvError::PastGlLimit { .. } => PyValueError::new_err(e.to_string()),
        _ => PyRuntimeError::new_err(e.to_string()),
    }
}

/// The reward kind named `dense` or `sparse`.
fn reward_kind(name: &str) -> PyResult<dexforge_envs::RewardKind> {
    match name {
        "dense" => Ok(dexforge_envs::RewardKind::Dense),
        "sparse" => Ok(dexforge_envs::RewardKind::Sparse),
        r => Err(PyValueError::new_err(format!(
            "unknown reward_type '{r}'; use 'dense' or 'sparse'"
        ))),
    }
}

/// RGB rendering options of a quality preset named `fast` or `reference`.
fn render_options(quality: &str) -> PyResult<RenderOptions> {
    let quality = match quality {
        "fast" => Quality::Fast,
        "reference" => Quality::Reference,
        q => {
            return Err(PyValueError::new_err(format!(
                "unknown quality '{q}'; use 'fast' or 'reference'"
            )));
        }
    };
    Ok(RenderOptions {
        quality,
        depth: false,
    })
}

/// A read-only 1-D float64 array as a slice, or a ValueError naming what was expected.
fn as_f64<'a>(a: &'a PyReadonlyArray1<'_, f64>, what: &str) -> PyResult<&'a [f64]> {
    a.as_slice().map_err(|_| {
        PyValueError::new_err(format!("{what} must be a contiguous 1-D float64 array"))
    })
}

fn image<'py>(py: Python<'py>, img: dexforge_envs::Image) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let a = Array3::from_shape_vec((img.height, img.width, 3), img.rgb)
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// The registry record of a task as JSON: the same text `dexforge tasks --json` prints for it.
#[pyfunction]
fn task_spec_json(name: &str) -> PyResult<String> {
    let s = dexforge_envs::spec(name).map_err(err)?;
    serde_json::to_string(s).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// Names of all registered tasks.
#[pyfunction]
fn task_names() -> Vec<&'static str> {
    dexforge_envs::task_names()
}

/// The seed environment `i` of a batch reset with `seed` gets (a single `Env.reset` with it
/// reproduces that environment).
#[pyfunction]
fn env_seed(seed: u64, i: usize) -> u64 {
    Batch::env_seed(seed, i)
}

/// One environment.
#[pyclass(name = "Env", unsendable)]
struct PyEnv {
    env: Env,
    /// The `render_mode="human"` window, opened by the first `show`.
    viewer: Option<dexforge_viewer::Viewer>,
    /// The window was closed by its user: later `show`s draw nothing.
    viewer_closed: bool,
}

#[pymethods]
impl PyEnv {
    #[new]
    fn new(task: &str) -> PyResult<Self> {
        Ok(PyEnv {
            env: Env::new(task).map_err(err)?,
            viewer: None,
            viewer_closed: false,
        })
    }

    /// Starts an episode; returns the observation.
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> Bound<'py, PyArray1<f64>> {
        self.env.reset(seed).to_vec().into_pyarray(py)
    }

    /// The current observation.
    fn observation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.env.observation().to_vec().into_pyarray(py)
    }

    /// The step info of the state as it is, without stepping: after a reset, the conditions
    /// at reset (`goal_achieved`, `success`, `goal_steps`, `diverged` and each condition).
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        info_dict(py, &self.env.info())
    }

    /// One control step: (obs, reward, terminated, truncated, info).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f64>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let a = as_f64(&action, "action")?;
        let s = self.env.step(a).map_err(err)?;
        let info = info_dict(py, &s.info)?;
        Ok((
            s.obs.into_pyarray(py),
            s.reward,
            s.info.terminated,
            s.info.truncated,
            info,
        ))
    }

    /// Sets Gaussian action noise (standard deviation in normalised units).
    fn set_action_noise(&mut self, sigma: f64) -> PyResult<()> {
        self.env.set_action_noise(sigma).map_err(err)
    }

    /// The action noise standard deviation in force.
    fn action_noise(&self) -> f64 {
        self.env.action_noise()
    }

    /// Truncates episodes after `horizon` control steps.
    fn set_horizon(&mut self, horizon: usize) -> PyResult<()> {
        self.env.set_horizon(horizon).map_err(err)
    }

    /// Chooses the reward: `dense` (the task's shaped reward, the default) or `sparse`.
    fn set_reward(&mut self, kind: &str) -> PyResult<()> {
        self.env.set_reward(reward_kind(kind)?);
        Ok(())
    }

    /// The action box (low, high) per dimension.
    fn action_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let (lo, hi) = self.env.action_bounds();
        (lo.into_pyarray(py), hi.into_pyarray(py))
    }

    /// Seconds of simulated time per control step.
    fn dt(&self) -> f64 {
        self.env.dt()
    }

    /// The last action as applied (after noise and clipping).
    fn last_action<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.env.last_action().to_vec().into_pyarray(py)
    }

    /// The episode state as a dict of float64 arrays.
    fn get_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        state_dict(py, &self.env.get_state())
    }

    /// Restores an episode state (a dict as `get_state` returns).
    fn set_state(&mut self, state: &Bound<'_, PyDict>) -> PyResult<()> {
        self.env.set_state(&state_from_dict(state)?).map_err(err)
    }

    /// Renders the current state: an HxWx3 uint8 array.
    #[pyo3(signature = (camera, width=224, height=224, quality="fast"))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        camera: &str,
        width: usize,
        height: usize,
        quality: &str,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let img = self
            .env
            .render(camera, width, height, render_options(quality)?)
            .map_err(err)?;
        image(py, img)
    }

    /// Shows the current state in the viewer window (opened on the first call, titled
    /// `dexforge view: TASK`, paced to the control rate): the window of `dexforge view`, with
    /// its cameras (C), free-camera orbit and Esc/Q to close it. Returns whether the window is
    /// still open; once it is closed, later calls draw nothing.
    #[pyo3(signature = (camera, width=224, height=224, quality="fast"))]
    fn show(&mut self, camera: &str, width: usize, height: usize, quality: &str) -> PyResult<bool> {
        if self.viewer_closed {
            return Ok(false);
        }
        let view_err = |e: dexforge_viewer::ViewerError| match e {
            dexforge_viewer::ViewerError::Env(e) => err(e),
            dexforge_viewer::ViewerError::Options(e) => PyValueError::new_err(e),
            e => PyRuntimeError::new_err(e.to_string()),
        };
        if self.viewer.is_none() {
            let options = dexforge_viewer::ViewerOptions {
                width,
                height,
                camera: Some(camera.to_string()),
                quality: render_options(quality)?.quality,
                fps: (1.0 / self.env.dt()).round() as usize,
            };
            self.viewer =
                Some(dexforge_viewer::Viewer::open(&self.env, &options).map_err(view_err)?);
        }
        let viewer = self.viewer.as_mut().expect("opened above");
        viewer.show(&mut self.env).map_err(view_err)?;
        if !viewer.is_open() {
            self.close_window();
            self.viewer_closed = true;
        }
        Ok(!self.viewer_closed)
    }

    /// Closes the viewer window, if one is open.
    fn close_window(&mut self) {
        self.viewer = None;
    }

    /// Renders the current state's depth: an HxW float32 array, metres from the camera.
    #[pyo3(signature = (camera, width=224, height=224, quality="fast"))]
    fn render_depth<'py>(
        &mut self,
        py: Python<'py>,
        camera: &str,
        width: usize,
        height: usize,
        quality: &str,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let opts = RenderOptions {
            depth: true,
            ..render_options(quality)?
        };
        let img = self.env.render(camera, width, height, opts).map_err(err)?;
        let depth = img
            .depth
            .ok_or_else(|| PyRuntimeError::new_err("the renderer returned no depth"))?;
        let a = Array2::from_shape_vec((img.height, img.width), depth)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }
}

/// An episode state from a dict as `get_state` returns it.
fn state_from_dict(state: &Bound<'_, PyDict>) -> PyResult<EnvState> {
    let mut qpos = None;
    let mut qvel = None;
    let mut warm = None;
    let mut memory = Vec::new();
    let mut noise = None;
    let mut scene = BTreeMap::new();
    for (k, v) in state.iter() {
        let key: String = k.extract()?;
        if key == "noise_state" {
            let n: Vec<u64> = v.extract().map_err(|_| {
                PyValueError::new_err("state 'noise_state' must be 4 unsigned integers")
            })?;
            noise =
                Some(<[u64; 4]>::try_from(n).map_err(|_| {
                    PyValueError::new_err("state 'noise_state' must be 4 integers")
                })?);
            continue;
        }
        let vals: Vec<f64> = v.extract().map_err(|_| {
            PyValueError::new_err(format!("state '{key}' must be a sequence of floats"))
        })?;
        match key.as_str() {
            "qpos" => qpos = Some(vals),
            "qvel" => qvel = Some(vals),
            "qacc_warmstart" => warm = Some(vals),
            "task_memory" => memory = vals,
            _ => {
                scene.insert(key, vals);
            }
        }
    }
    let missing = |k: &str| PyValueError::new_err(format!("state is missing '{k}'"));
    let s = EnvState {
        qpos: qpos.ok_or_else(|| missing("qpos"))?,
        qvel: qvel.ok_or_else(|| missing("qvel"))?,
        qacc_warmstart: warm,
        noise_state: noise,
        task_memory: memory,
        scene,
    };
    Ok(s)
}

fn info_dict<'py>(py: Python<'py>, i: &dexforge_envs::StepInfo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("goal_achieved", i.goal_achieved)?;
    d.set_item("success", i.success)?;
    d.set_item("goal_steps", i.goal_steps)?;
    d.set_item("diverged", i.divergence.is_some())?;
    if let Some(why) = &i.divergence {
        d.set_item("divergence", why)?;
    }
    if let Some(why) = &i.abort {
        d.set_item("abort", why)?;
    }
    for c in &i.conditions {
        d.set_item(c.name, c.holds)?;
    }
    Ok(d)
}

fn state_dict<'py>(py: Python<'py>, s: &EnvState) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("qpos", s.qpos.clone().into_pyarray(py))?;
    d.set_item("qvel", s.qvel.clone().into_pyarray(py))?;
    if let Some(w) = &s.qacc_warmstart {
        d.set_item("qacc_warmstart", w.clone().into_pyarray(py))?;
    }
    if let Some(n) = s.noise_state {
        d.set_item("noise_state", n.to_vec())?;
    }
    if !s.task_memory.is_empty() {
        d.set_item("task_memory", s.task_memory.clone().into_pyarray(py))?;
    }
    for (k, v) in &s.scene {
        d.set_item(k, v.clone().into_pyarray(py))?;
    }
    Ok(d)
}

/// N environments stepped in parallel (the GIL is released while stepping).
#[pyclass(name = "Batch", unsendable)]
struct PyBatch {
    batch: Batch,
    renderer: Option<dexforge_envs::render::Renderer>,
}

#[pymethods]
impl PyBatch {
    #[new]
    #[pyo3(signature = (task, n, threads=None))]
    fn new(task: &str, n: usize, threads: Option<usize>) -> PyResult<Self> {
        Ok(PyBatch {
            batch: Batch::new(task, n, threads).map_err(err)?,
            renderer: None,
        })
    }

    /// Number of environments.
    fn __len__(&self) -> usize {
        self.batch.len()
    }

    /// The action box (low, high) per dimension.
    fn action_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let (lo, hi) = self.batch.action_bounds();
        (lo.into_pyarray(py), hi.into_pyarray(py))
    }

    /// Resets environment `i` with `seed`.
    fn reset_env(&mut self, i: usize, seed: u64) -> PyResult<()> {
        self.batch.reset_env(i, seed).map_err(err)
    }

    /// The step info of environment `i`'s state as it is, without stepping: after a reset,
    /// the conditions at reset (the keys a step's info has).
    fn info<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        info_dict(py, &self.batch.info(i).map_err(err)?)
    }

    /// All observations, (n, obs_dim).
    fn observations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (n, d) = (self.batch.len(), self.batch.spec().obs_dim);
        let a = Array2::from_shape_vec((n, d), self.batch.observations())
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// Sets Gaussian action noise in every environment.
    fn set_action_noise(&mut self, sigma: f64) -> PyResult<()> {
        self.batch.set_action_noise(sigma).map_err(err)
    }

    /// Truncates every environment's episodes after `horizon` control steps.
    fn set_horizon(&mut self, horizon: usize) -> PyResult<()> {
        self.batch.set_horizon(horizon).map_err(err)
    }

    /// Chooses every environment's reward: `dense` (default) or `sparse`.
    fn set_reward(&mut self, kind: &str) -> PyResult<()> {
        self.batch.set_reward(reward_kind(kind)?);
        Ok(())
    }

    /// The episode state of environment `i`.
    fn get_state<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyDict>> {
        state_dict(py, &self.batch.get_state(i).map_err(err)?)
    }

    /// Restores an episode state in environment `i`.
    fn set_state(&mut self, i: usize, state: &Bound<'_, PyDict>) -> PyResult<()> {
        self.batch
            .set_state(i, &state_from_dict(state)?)
            .map_err(err)
    }

    /// Steps the environments whose `active` entry is true (all when omitted); returns
    /// (obs (n, d), reward, terminated, truncated, goal_achieved, success, infos), `infos`
    /// one dict per environment as `Env.step` gives it. The tasks terminate only when the
    /// simulation diverges or a controller aborts.
    #[pyo3(signature = (actions, active=None))]
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
        active: Option<Vec<bool>>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Vec<Bound<'py, PyDict>>,
    )> {
        let flat = actions.as_slice().map_err(|_| {
            PyValueError::new_err("actions must be a C-contiguous (n, action_dim) float64 array")
        })?;
        let batch = &mut self.batch;
        let out = py
            .detach(|| batch.step_masked(flat, active.as_deref()))
            .map_err(err)?;
        let (n, d) = (self.batch.len(), self.batch.spec().obs_dim);
        let obs = Array2::from_shape_vec((n, d), out.obs)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let infos = out
            .info
            .iter()
            .map(|i| info_dict(py, i))
            .collect::<PyResult<Vec<_>>>()?;
        Ok((
            obs.into_pyarray(py),
            out.reward.into_pyarray(py),
            out.terminated.into_pyarray(py),
            out.truncated.into_pyarray(py),
            out.goal_achieved.into_pyarray(py),
            out.success.into_pyarray(py),
            infos,
        ))
    }

    /// Renders environment `i`: an HxWx3 uint8 array.
    #[pyo3(signature = (i, camera, width=224, height=224, quality="fast"))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        i: usize,
        camera: &str,
        width: usize,
        height: usize,
        quality: &str,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let opts = render_options(quality)?;
        let img = self
            .batch
            .render(&mut self.renderer, i, camera, width, height, opts)
            .map_err(err)?;
        image(py, img)
    }
}

/// The native module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(task_names, m)?)?;
    m.add_function(wrap_pyfunction!(task_spec_json, m)?)?;
    m.add_function(wrap_pyfunction!(env_seed, m)?)?;
    m.add_class::<PyEnv>()?;
    m.add_class::<PyBatch>()?;
    m.add_class::<live::PyRokokoReceiver>()?;
    m.add_class::<teleop::PyTeleopSession>()?;
    m.add_class::<encoders::PyEncoder>()?;
    m.add_function(wrap_pyfunction!(encoders::embed, m)?)?;
    policies::register(m)?;
    demos::register(m)?;
    record::register(m)?;
    eval::register(m)?;
    Ok(())
}
