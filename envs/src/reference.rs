//! The gymnasium-robotics Adroit reference scenes, compiled and stepped with MuJoCo.

use dexforge_mjcf::mujoco_rs::prelude::MjModel;
use dexforge_mjcf::{Mjcf, ModelSummary};
use std::time::Instant;

/// Why a reference scene could not be run.
#[derive(Debug, thiserror::Error)]
pub enum ReferenceError {
    /// The assets are not installed.
    #[error(transparent)]
    Missing(#[from] dexforge_assets::MissingAsset),
    /// The task is not registered.
    #[error(transparent)]
    Task(#[from] crate::EnvError),
    /// The task has no reference implementation.
    #[error("task '{0}' has no reference scene")]
    NoReference(String),
    /// The scene failed to parse or compile.
    #[error(transparent)]
    Mjcf(#[from] dexforge_mjcf::Error),
    /// The simulation produced a non-finite state.
    #[error("{task}: simulation diverged at step {step} (non-finite qpos or qvel)")]
    Diverged {
        /// Task name.
        task: String,
        /// Physics step at which it was detected.
        step: usize,
    },
}

/// The outcome of stepping one reference scene.
#[derive(Clone, Debug)]
pub struct SteppedScene {
    /// Task name.
    pub task: String,
    /// Model sizes.
    pub summary: ModelSummary,
    /// Physics steps taken.
    pub steps: usize,
    /// Simulated time, seconds.
    pub sim_time: f64,
    /// Wall-clock seconds spent stepping.
    pub wall_seconds: f64,
    /// Largest |qpos| at the end (a sanity figure: finite and bounded).
    pub max_abs_qpos: f64,
}

/// The reference scene file of a registered task that has one (the DAPG tasks).
pub fn scene_path(task: &str) -> Result<std::path::PathBuf, ReferenceError> {
    let spec = crate::spec(task)?;
    let reference = spec
        .reference
        .ok_or_else(|| ReferenceError::NoReference(task.to_string()))?;
    Ok(dexforge_assets::adroit_reference_scene(reference.scene)?)
}

/// The registered tasks that have a reference scene, in registry order.
pub fn tasks() -> Vec<&'static str> {
    crate::registry::entries()
        .iter()
        .filter(|e| e.spec.reference.is_some())
        .map(|e| e.spec.name)
        .collect()
}

/// Compiles the reference scene of `task` through the dexforge MJCF model.
pub fn compile(task: &str) -> Result<MjModel, ReferenceError> {
    Ok(Mjcf::from_file(scene_path(task)?)?.compile()?)
}

/// Compiles `task`'s reference scene and takes `steps` physics steps with zero controls.
pub fn step(task: &str, steps: usize) -> Result<SteppedScene, ReferenceError> {
    let model = compile(task)?;
    let mut data = model.make_data();
    let start = Instant::now();
    for i in 0..steps {
        data.step();
        if i % 100 == 99 && !data.qpos().iter().chain(data.qvel()).all(|x| x.is_finite()) {
            return Err(ReferenceError::Diverged {
                task: task.into(),
                step: i + 1,
            });
        }
    }
    let wall_seconds = start.elapsed().as_secs_f64();
    Ok(SteppedScene {
        task: task.into(),
        summary: ModelSummary::of(&model),
        steps,
        sim_time: data.ffi().time,
        wall_seconds,
        max_abs_qpos: data.qpos().iter().fold(0.0, |m, x| m.max(x.abs())),
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_reference_scene_steps_to_a_finite_state() {
        for task in super::tasks() {
            let s = super::step(task, 200).unwrap();
            assert!(
                (s.sim_time - 200.0 * 0.002).abs() < 1e-9,
                "{task}: timestep is 0.002"
            );
            assert!(s.max_abs_qpos.is_finite());
        }
    }
}
