//! `dexforge._native.MlpPolicy` and `dexforge._native.DitPolicy`: train and run the native
//! policies from Python on NumPy float32 arrays (CPU).
//!
//! Each object holds a policy and its trainer (optimizer state, seeded generator); `save` writes
//! a checkpoint directory (safetensors weights + JSON configuration, and the trainer's state) and
//! `load` reads one and continues training exactly where it stopped. Errors become `ValueError` (bad shapes, bad checkpoints) or `OSError` (files).

use dexforge_policies::checkpoint::TRAINER_FILE;
use dexforge_policies::{
    BcDataset, Device, DitConfig, DitPolicy, DitTrainConfig, DitTrainer, MlpConfig, MlpPolicy,
    MlpTrainer, PolicyError, Rng, Tensor,
};
use numpy::ndarray::{Array2, Array3};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray2, PyReadonlyArray3,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use std::path::PathBuf;

fn err(e: PolicyError) -> PyErr {
    match e {
        PolicyError::Io { .. } => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

fn tensor2(a: &PyReadonlyArray2<'_, f32>) -> PyResult<Tensor> {
    // Any layout (slices included): the elements are copied in logical order.
    let v: Vec<f32> = a.as_array().iter().copied().collect();
    let d = a.shape();
    Tensor::from_vec(v, (d[0], d[1]), &Device::Cpu).map_err(|e| err(e.into()))
}

fn tensor3(a: &PyReadonlyArray3<'_, f32>) -> PyResult<Tensor> {
    let v: Vec<f32> = a.as_array().iter().copied().collect();
    let d = a.shape();
    Tensor::from_vec(v, (d[0], d[1], d[2]), &Device::Cpu).map_err(|e| err(e.into()))
}

fn array2<'py>(py: Python<'py>, t: &Tensor) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let (r, c) = t.dims2().map_err(|e| err(e.into()))?;
    let v = t
        .flatten_all()
        .and_then(|t| t.to_vec1::<f32>())
        .map_err(|e| err(e.into()))?;
    let a = Array2::from_shape_vec((r, c), v).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

fn array3<'py>(py: Python<'py>, t: &Tensor) -> PyResult<Bound<'py, PyArray3<f32>>> {
    let (a, b, c) = t.dims3().map_err(|e| err(e.into()))?;
    let v = t
        .flatten_all()
        .and_then(|t| t.to_vec1::<f32>())
        .map_err(|e| err(e.into()))?;
    let arr =
        Array3::from_shape_vec((a, b, c), v).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(arr.into_pyarray(py))
}

/// Behaviour cloning with the R3M harness's MLP (BatchNorm on the input, 256-256 tanh, last
/// layer scaled 1e-2, MSE, Adam lr 1e-3, batch 32).
#[pyclass(name = "MlpPolicy", unsendable)]
struct PyMlp {
    trainer: MlpTrainer,
}

#[pymethods]
impl PyMlp {
    /// A new policy; `seed` fixes the initial weights and the minibatch draws.
    #[new]
    #[pyo3(signature = (feature_dim, proprio_dim, action_dim, seed=0, hidden=None, lr=1e-3, batch_size=32))]
    fn new(
        feature_dim: usize,
        proprio_dim: usize,
        action_dim: usize,
        seed: u64,
        hidden: Option<Vec<usize>>,
        lr: f64,
        batch_size: usize,
    ) -> PyResult<Self> {
        let mut cfg = MlpConfig::new(feature_dim, proprio_dim, action_dim);
        if let Some(h) = hidden {
            cfg.hidden = h;
        }
        cfg.lr = lr;
        cfg.batch_size = batch_size;
        let p = MlpPolicy::new(cfg, seed, &Device::Cpu).map_err(err)?;
        Ok(PyMlp {
            // The minibatch draws seeded as `eval run` seeds them, so the same seed trains the
            // same policy from Python and from a spec.
            trainer: MlpTrainer::new(p, seed).map_err(err)?,
        })
    }

    /// Loads a checkpoint directory; training continues exactly where `save` left it (a
    /// checkpoint without trainer state gets a fresh optimizer and `seed` for minibatch draws).
    #[staticmethod]
    #[pyo3(signature = (path, seed=0))]
    fn load(path: PathBuf, seed: u64) -> PyResult<Self> {
        let trainer = if path.join(TRAINER_FILE).exists() {
            MlpTrainer::load_state(&path, &Device::Cpu).map_err(err)?
        } else {
            let p = MlpPolicy::load(&path, &Device::Cpu).map_err(err)?;
            MlpTrainer::new(p, seed).map_err(err)?
        };
        Ok(PyMlp { trainer })
    }

    /// Writes a checkpoint directory (the policy, plus the trainer's state so `load` continues training exactly).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.trainer.save_state(&path).map_err(err)
    }

    /// Gradient steps taken.
    #[getter]
    fn steps(&self) -> usize {
        self.trainer.steps()
    }

    /// One Adam step on a minibatch: features [B, F], proprio [B, P >= proprio_dim], actions [B, A].
    fn train_step(
        &mut self,
        features: PyReadonlyArray2<'_, f32>,
        proprio: PyReadonlyArray2<'_, f32>,
        actions: PyReadonlyArray2<'_, f32>,
    ) -> PyResult<f32> {
        let x = self
            .trainer
            .policy()
            .input(&tensor2(&features)?, &tensor2(&proprio)?)
            .map_err(err)?;
        self.trainer
            .train_step(&x, &tensor2(&actions)?)
            .map_err(err)
    }

    /// `steps` steps on minibatches drawn with replacement from the whole data set; returns the losses.
    fn fit<'py>(
        &mut self,
        py: Python<'py>,
        features: PyReadonlyArray2<'py, f32>,
        proprio: PyReadonlyArray2<'py, f32>,
        actions: PyReadonlyArray2<'py, f32>,
        steps: usize,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let cfg = self.trainer.policy().config().clone();
        let flat =
            |a: &PyReadonlyArray2<'py, f32>| a.as_array().iter().copied().collect::<Vec<f32>>();
        let data = BcDataset::new(
            &cfg,
            &flat(&features),
            &flat(&proprio),
            proprio.shape()[1],
            &flat(&actions),
            &Device::Cpu,
        )
        .map_err(err)?;
        Ok(self
            .trainer
            .fit(&data, steps)
            .map_err(err)?
            .into_pyarray(py))
    }

    /// Actions [B, A] for a batch of observations (evaluation mode).
    fn act<'py>(
        &self,
        py: Python<'py>,
        features: PyReadonlyArray2<'py, f32>,
        proprio: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let a = self
            .trainer
            .policy()
            .act_batch(&tensor2(&features)?, &tensor2(&proprio)?)
            .map_err(err)?;
        array2(py, &a)
    }
}

/// A fresh DiT trainer of `p` (a new policy, or a checkpoint without trainer state): its training
/// noise is seeded apart from the weights (`seed`) and from `act`'s sampling noise.
fn trainer(p: DitPolicy, seed: u64, lr: f64, warmup: usize, total: usize) -> PyResult<DitTrainer> {
    let tc = DitTrainConfig {
        lr,
        warmup_steps: warmup,
        total_steps: total,
        ..Default::default()
    };
    DitTrainer::new(p, tc, seed.wrapping_add(1)).map_err(err)
}

/// The generator of `act`'s sampling noise, seeded apart from the weights and the training noise.
fn sampling_rng(seed: u64) -> Rng {
    Rng::new(seed.wrapping_add(2))
}

/// The DiT diffusion policy: observation windows [B, window, obs_dim] to action chunks
/// [B, chunk, action_dim] by 8-step DDIM; trained by noise prediction with Adam and a cosine
/// warm-up schedule.
#[pyclass(name = "DitPolicy", unsendable)]
struct PyDit {
    trainer: DitTrainer,
    rng: Rng,
}

#[pymethods]
impl PyDit {
    /// A new policy (the paper's sizes by default); `seed` fixes the weights, training noise and
    /// the sampling noise of `act`.
    #[new]
    #[pyo3(signature = (obs_dim, action_dim, seed=0, obs_window=2, chunk=10, hidden=512, heads=8,
        blocks=6, ff=2048, dropout=0.1, lr=1e-4, warmup_steps=1000, total_steps=35000))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        obs_dim: usize,
        action_dim: usize,
        seed: u64,
        obs_window: usize,
        chunk: usize,
        hidden: usize,
        heads: usize,
        blocks: usize,
        ff: usize,
        dropout: f32,
        lr: f64,
        warmup_steps: usize,
        total_steps: usize,
    ) -> PyResult<Self> {
        let cfg = DitConfig {
            obs_window,
            chunk,
            hidden,
            heads,
            blocks,
            ff,
            dropout,
            ..DitConfig::new(obs_dim, action_dim)
        };
        let p = DitPolicy::new(cfg, seed, &Device::Cpu).map_err(err)?;
        Ok(PyDit {
            trainer: trainer(p, seed, lr, warmup_steps, total_steps)?,
            rng: sampling_rng(seed),
        })
    }

    /// Loads a checkpoint directory; training continues exactly where `save` left it (a
    /// checkpoint without trainer state gets a fresh optimizer with these settings). `seed`
    /// seeds the sampling noise of `act`.
    #[staticmethod]
    #[pyo3(signature = (path, seed=0, lr=1e-4, warmup_steps=1000, total_steps=35000))]
    fn load(
        path: PathBuf,
        seed: u64,
        lr: f64,
        warmup_steps: usize,
        total_steps: usize,
    ) -> PyResult<Self> {
        let trainer = if path.join(TRAINER_FILE).exists() {
            DitTrainer::load_state(&path, &Device::Cpu).map_err(err)?
        } else {
            let p = DitPolicy::load(&path, &Device::Cpu).map_err(err)?;
            trainer(p, seed, lr, warmup_steps, total_steps)?
        };
        Ok(PyDit {
            trainer,
            rng: sampling_rng(seed),
        })
    }

    /// Writes a checkpoint directory (the policy, plus the trainer's state so `load` continues training exactly).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.trainer.save_state(&path).map_err(err)
    }

    /// Gradient steps taken.
    #[getter]
    fn steps(&self) -> usize {
        self.trainer.steps()
    }

    /// One optimizer step on observation windows [B, window, obs_dim] and expert chunks
    /// [B, chunk, action_dim]; returns the noise-prediction MSE.
    fn train_step(
        &mut self,
        obs: PyReadonlyArray3<'_, f32>,
        actions: PyReadonlyArray3<'_, f32>,
    ) -> PyResult<f32> {
        self.trainer
            .train_step(&tensor3(&obs)?, &tensor3(&actions)?)
            .map_err(err)
    }

    /// Action chunks [B, chunk, action_dim] for observation windows [B, window, obs_dim].
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        obs: PyReadonlyArray3<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let c = self
            .trainer
            .policy()
            .act_chunk(&tensor3(&obs)?, &mut self.rng)
            .map_err(err)?;
        array3(py, &c)
    }

    /// Action chunks from the given initial noise [B, chunk, action_dim] (deterministic).
    fn sample<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray3<'py, f32>,
        noise: PyReadonlyArray3<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let c = self
            .trainer
            .policy()
            .sample(&tensor3(&obs)?, &tensor3(&noise)?)
            .map_err(err)?;
        array3(py, &c)
    }
}

/// Adds the policy classes to the native module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyMlp>()?;
    m.add_class::<PyDit>()?;
    Ok(())
}
