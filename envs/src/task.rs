//! What every task provides: its numbers ([`TaskSpec`]), the scene parameters that a reset
//! randomises and an episode state records ([`StateKey`]), and its logic ([`TaskLogic`]).

use crate::rng::Rng;
use dexforge_mjcf::mujoco_rs::prelude::{MjData, MjModel};
use std::sync::Arc;

/// The published numbers of a task.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskSpec {
    /// Task name (`door`, `pen`, ...).
    pub name: &'static str,
    /// One line on what the task is.
    pub summary: &'static str,
    /// Action dimension (= number of actuators).
    pub action_dim: usize,
    /// Observation vector length.
    pub obs_dim: usize,
    /// Proprioception fed to visual policies: the first `proprio_dim` observation values.
    pub proprio_dim: usize,
    /// Episode length in control steps.
    pub horizon: usize,
    /// Episode success: the per-step goal holds on more than this many steps.
    pub success_steps: usize,
    /// Physics steps per control step.
    pub frame_skip: usize,
    /// Named cameras.
    pub cameras: &'static [&'static str],
    /// Default standard deviation of Gaussian noise added to actions (normalised units).
    pub action_noise: f64,
}

impl TaskSpec {
    /// Episode success by the R3M/DAPG rule.
    pub fn episode_success(&self, goal_steps: usize) -> bool {
        goal_steps > self.success_steps
    }
}

/// A model quantity that a reset randomises, saved in the episode state under `key`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateKey {
    /// Key in the state dictionary (the reference `get_env_state` name).
    pub key: &'static str,
    /// What it sets.
    pub target: Target,
}

/// A model quantity of a named element.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    /// `body_pos` of a body (3 values).
    BodyPos(&'static str),
    /// `body_quat` of a body (4 values).
    BodyQuat(&'static str),
    /// `site_pos` of a site (3 values).
    SitePos(&'static str),
}

impl Target {
    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            Target::BodyQuat(_) => 4,
            _ => 3,
        }
    }

    /// Always false: a target has values.
    pub fn is_empty(&self) -> bool {
        false
    }
}

/// One named sub-condition of a task's per-step goal, for diagnostics.
#[derive(Clone, Debug, PartialEq)]
pub struct Condition {
    /// Name (`door_open`, `pen_close`, ...).
    pub name: &'static str,
    /// Whether it holds.
    pub holds: bool,
    /// The measured value it is judged on.
    pub value: f64,
}

/// The data a task reads: the simulation state after a step.
pub type Data = MjData<Arc<MjModel>>;

/// A task's logic, bound to the ids of one compiled model.
pub trait TaskLogic: Send + Sync {
    /// The task's numbers.
    fn spec(&self) -> &'static TaskSpec;
    /// The scene quantities a reset randomises (and an episode state records); none by
    /// default (tasks whose randomisation is all in joint positions).
    fn state_keys(&self) -> &'static [StateKey] {
        &[]
    }
    /// Draws values for every state key, in order.
    fn randomise(&self, _rng: &mut Rng) -> Vec<Vec<f64>> {
        Vec::new()
    }
    /// Sets the initial joint positions of an episode (tool poses); `qpos` holds the
    /// model's defaults and `params` the scene values [`TaskLogic::randomise`] drew. Draws
    /// from the same stream, after it.
    fn initial_qpos(&self, _rng: &mut Rng, _params: &[Vec<f64>], _qpos: &mut [f64]) {}
    /// Writes the observation vector (length `spec().obs_dim`).
    fn observe(&self, data: &Data, out: &mut [f64]);
    /// The per-step goal's sub-conditions; the goal is achieved when all hold.
    /// `memory` is the episode's own state (cleared at every reset), for rules that count
    /// events over an episode.
    fn conditions(&self, data: &Data, memory: &mut Vec<f64>) -> Vec<Condition>;
    /// Writes `data.ctrl` itself from the (noised) action; true if it did. Then the core
    /// skips its normalised mapping, and the action need not have one value per actuator.
    fn write_ctrl(&self, _action: &[f64], _data: &mut Data) -> bool {
        false
    }
    /// A safety abort after a step: `Some(reason)` ends the episode (`terminated`, with the
    /// reason in [`crate::StepInfo::abort`]). `memory` is the episode memory.
    fn abort(&self, _data: &Data, _memory: &mut Vec<f64>) -> Option<String> {
        None
    }
}

/// A closure that appends slices to `out` in turn (observation vectors are concatenations).
pub(crate) fn writer(out: &mut [f64]) -> impl FnMut(&[f64]) + '_ {
    let mut i = 0;
    move |v: &[f64]| {
        out[i..i + v.len()].copy_from_slice(v);
        i += v.len();
    }
}

/// Resolves a name to an id, or explains which name is missing.
pub(crate) fn id(
    model: &MjModel,
    ty: dexforge_mjcf::mujoco_rs::prelude::MjtObjBase,
    name: &str,
) -> Result<usize, crate::EnvError> {
    model
        .name_to_id(ty, name)
        .ok_or_else(|| crate::EnvError::Model(format!("the scene has no {ty:?} named '{name}'")))
}
