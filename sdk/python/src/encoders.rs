//! `dexforge.Encoder`: the native frozen encoders of `dexforge-encoders`, numpy in, numpy out.

use dexforge_encoders::{Encoder, EncoderSpec, Frames, NativeEncoder};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray4, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A frozen visual encoder: `Encoder(name, weights, prefix=None, heads=None, feature=None)`;
/// `encode(frames)` takes `uint8 (N, H, W, 3)` RGB (top row first) and returns `float32 (N, dim)`.
#[pyclass(name = "Encoder", module = "dexforge._native", frozen)]
pub struct PyEncoder {
    enc: NativeEncoder,
}

fn err(e: dexforge_encoders::Error) -> PyErr {
    PyValueError::new_err(e.to_string())
}

#[pymethods]
impl PyEncoder {
    #[new]
    #[pyo3(signature = (name, weights, prefix=None, heads=None, feature=None))]
    fn new(
        py: Python<'_>,
        name: &str,
        weights: std::path::PathBuf,
        prefix: Option<String>,
        heads: Option<usize>,
        feature: Option<&str>,
    ) -> PyResult<Self> {
        let mut spec = EncoderSpec::named(name).map_err(err)?;
        spec.prefix = prefix;
        if let Some(h) = heads {
            spec = spec.with_heads(h);
        }
        if let Some(f) = feature {
            spec = spec.with_feature(f.parse().map_err(err)?);
        }
        let enc = py
            .detach(|| spec.load(&weights, &dexforge_encoders::candle_core::Device::Cpu))
            .map_err(err)?;
        Ok(Self { enc })
    }

    /// Feature width.
    #[getter]
    fn dim(&self) -> usize {
        self.enc.dim()
    }

    /// Encoder, weights hash and preprocessing, for keying caches.
    #[getter]
    fn id(&self) -> &str {
        self.enc.id()
    }

    /// Features of `frames` (`uint8 (N, H, W, 3)`), `float32 (N, dim)`.
    fn encode<'py>(
        &self,
        py: Python<'py>,
        frames: PyReadonlyArray4<'py, u8>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let shape = frames.shape().to_vec();
        if shape[3] != 3 {
            return Err(PyValueError::new_err(format!(
                "frames must be (N, H, W, 3) RGB, got shape {shape:?}"
            )));
        }
        let data = frames
            .as_slice()
            .map_err(|_| PyValueError::new_err("frames must be a C-contiguous uint8 array"))?;
        let feats = py.detach(|| {
            let f = Frames::new(data, shape[0], shape[1], shape[2])?;
            self.enc.encode(f)
        });
        let feats = feats.map_err(err)?;
        let a = Array2::from_shape_vec((shape[0], self.enc.dim()), feats)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }
}
