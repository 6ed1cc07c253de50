//! `dexforge._native.TeleopSession`: the teleoperation loop of `dexforge teleop` driven from
//! Python, one control step per `step()`, its hand samples from a Python callable (a webcam
//! hand tracker, a headset's hand joints, a synthetic source in tests).

use dexforge_demos::teleop::{Sample, Session, SessionOptions, Stepped};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

fn err(e: dexforge_demos::Error) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A teleoperation session on one task. `source()` is called once per control step and
/// returns `None` (no new sample: the hand holds its targets, and a recording pauses once the
/// dropout time passes) or `(keypoints, wrist)`: 21 x 3 keypoints (metres, OpenPose order) and
/// the wrist pose as `(x, y, z, qw, qx, qy, qz)` or `None` (the keypoints' own wrist frame
/// moves the base). Time is the session's own, one control step per call, so a run is
/// deterministic.
#[pyclass(
    name = "TeleopSession",
    module = "dexforge._native",
    unsendable,
    subclass
)]
pub struct PyTeleopSession {
    session: Session,
    source: Py<PyAny>,
    /// Session time (s): control steps times the control period.
    now: f64,
    /// Control steps asked for, stepped or not.
    calls: u64,
}

/// Reads `source()`'s value at control step `call`.
fn sample_of(value: &Bound<'_, PyAny>, call: u64) -> PyResult<Option<Sample>> {
    if value.is_none() {
        return Ok(None);
    }
    let at = |m: String| PyValueError::new_err(format!("source() at step {call}: {m}"));
    let (kp, wrist): (Bound<'_, PyAny>, Option<Bound<'_, PyAny>>) =
        value.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "source() at step {call}: return None or (keypoints, wrist)"
            ))
        })?;
    let rows: Vec<Vec<f64>> = kp
        .call_method0("tolist")
        .unwrap_or(kp.clone())
        .extract()
        .map_err(|_| at("keypoints must be 21 rows of x, y, z".into()))?;
    if rows.len() != 21 || rows.iter().any(|r| r.len() != 3) {
        return Err(at(format!(
            "keypoints must be 21 rows of x, y, z, got {} rows",
            rows.len()
        )));
    }
    let flat: Vec<f64> = rows.into_iter().flatten().collect();
    let wrist = match wrist {
        None => None,
        Some(w) if w.is_none() => None,
        Some(w) => {
            let v: Vec<f64> = w
                .call_method0("tolist")
                .unwrap_or(w.clone())
                .extract()
                .map_err(|_| at("the wrist pose must be 7 numbers".into()))?;
            let w: [f64; 7] = v.try_into().map_err(|v: Vec<f64>| {
                at(format!("the wrist pose must be 7 numbers, got {}", v.len()))
            })?;
            Some(w)
        }
    };
    Sample::from_rows(&flat, wrist)
        .map(Some)
        .map_err(|e| at(e.to_string()))
}

#[pymethods]
impl PyTeleopSession {
    /// A session on `task` (a name or a task file path) reset with `seed`; `out` is the store
    /// episodes are recorded into (as `dexforge demos` writes them, with the hand samples and
    /// calibration beside each), `scale` the wrist translation scale, `dropout` the seconds
    /// without a sample after which a recording pauses, `cameras`/`size` the frames recorded.
    #[new]
    #[pyo3(signature = (task, source, out=None, seed=0, scale=1.0, dropout=0.25, cameras=Vec::new(), size=84, hold_base=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        task: &str,
        source: Py<PyAny>,
        out: Option<PathBuf>,
        seed: u64,
        scale: f64,
        dropout: f64,
        cameras: Vec<String>,
        size: usize,
        hold_base: bool,
    ) -> PyResult<Self> {
        let options = SessionOptions {
            out,
            seed,
            cameras,
            size,
            scale,
            hold_base,
            dropout,
            source: "python".into(),
            ..SessionOptions::default()
        };
        Ok(PyTeleopSession {
            session: Session::new(task, options).map_err(err)?,
            source,
            now: 0.0,
            calls: 0,
        })
    }

    /// One control step: asks `source()` for a sample and steps the simulation. Returns what
    /// happened: `"stepped"`, `"waiting"` (no sample yet), `"dropout"` (recording, and the
    /// glove is gone) or `"paused"`.
    fn step(&mut self, py: Python<'_>) -> PyResult<&'static str> {
        let value = self.source.bind(py).call0()?;
        let sample = sample_of(&value, self.calls)?;
        let r = self.session.step(sample, self.now).map_err(err)?;
        self.calls += 1;
        self.now += self.session.dt();
        Ok(match r {
            Stepped::Stepped => "stepped",
            Stepped::Waiting => "waiting",
            Stepped::DropoutPaused => "dropout",
            Stepped::Paused => "paused",
        })
    }

    /// Starts recording an episode from the current state.
    fn start(&mut self) -> PyResult<()> {
        self.session.start().map_err(err)
    }

    /// Stops recording and stores the episode; its index in the store (None if it had no
    /// steps).
    fn stop(&mut self) -> PyResult<Option<usize>> {
        self.session.stop().map_err(err)
    }

    /// Drops the episode being recorded; whether there was one.
    fn discard(&mut self) -> bool {
        self.session.discard()
    }

    /// Resets to the next seed (storing an episode being recorded first); the new seed.
    fn reset(&mut self) -> PyResult<u64> {
        self.session.reset().map_err(err)
    }

    /// Makes the last sample's wrist pose the origin that maps to the hand's start pose.
    fn set_origin(&mut self) -> PyResult<()> {
        self.session.set_origin().map_err(err)
    }

    /// Whether the simulation is paused (set it to pause or resume).
    #[getter]
    fn get_paused(&self) -> bool {
        self.session.paused()
    }

    #[setter]
    fn set_paused(&mut self, paused: bool) {
        self.session.set_paused(paused)
    }

    /// The session's state: seed, steps, recording (steps so far or None), stored, dropout,
    /// paused, conditions (name: holds), success, malformed (samples that could not be used)
    /// and last_malformed (why the last one could not).
    fn status<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.session.status(self.now);
        let d = PyDict::new(py);
        d.set_item("seed", s.seed)?;
        d.set_item("steps", s.steps)?;
        d.set_item("recording", s.recording)?;
        d.set_item("stored", s.stored)?;
        d.set_item("dropout", s.dropout)?;
        d.set_item("paused", s.paused)?;
        let c = PyDict::new(py);
        for k in &s.conditions {
            c.set_item(k.name, k.holds)?;
        }
        d.set_item("conditions", c)?;
        d.set_item("success", s.success)?;
        d.set_item("malformed", s.malformed)?;
        d.set_item("last_malformed", s.last_malformed)?;
        Ok(d)
    }

    /// The environment's observation now.
    fn observation(&self) -> Vec<f64> {
        self.session.env().observation().to_vec()
    }

    /// The control period (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.session.dt()
    }
}
