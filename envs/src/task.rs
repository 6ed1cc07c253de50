//! What every task provides: its numbers ([`TaskSpec`]), the scene parameters that a reset
//! randomises and an episode state records ([`StateKey`]), and its logic ([`TaskLogic`]).

use crate::EnvError;
use crate::rng::Rng;
use dexforge_mjcf::Mjcf;
use dexforge_mjcf::mujoco_rs::prelude::{MjData, MjModel};
use std::sync::Arc;

/// Which group of tasks a task belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Family {
    /// The four DAPG Adroit tasks (bit-exact with gymnasium-robotics).
    Dapg,
    /// MAPLE's tool tasks on dexforge's procedural assets.
    Tool,
    /// The ORCA-hand-on-Franka digital twin.
    Twin,
    /// A task registered by a user of the library.
    User,
}

/// How an episode's per-step goal count becomes episode success.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(tag = "kind", content = "steps", rename_all = "snake_case")]
pub enum SuccessRule {
    /// The goal held on more than this many steps (the R3M/DAPG rule).
    MoreThan(usize),
    /// The goal held on at least this many steps.
    AtLeast(usize),
    /// The goal held on at least one step.
    Once,
}

impl SuccessRule {
    /// Whether an episode whose goal held on `goal_steps` steps is a success.
    pub fn judge(self, goal_steps: usize) -> bool {
        match self {
            SuccessRule::MoreThan(n) => goal_steps > n,
            SuccessRule::AtLeast(n) => goal_steps >= n,
            SuccessRule::Once => goal_steps >= 1,
        }
    }
}

impl std::fmt::Display for SuccessRule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SuccessRule::MoreThan(n) => write!(f, ">{n}"),
            SuccessRule::AtLeast(n) => write!(f, ">={n}"),
            SuccessRule::Once => write!(f, "once"),
        }
    }
}

/// Which reward a task's steps return.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RewardKind {
    /// The task's shaped reward (for the DAPG tasks: gymnasium-robotics' `reward_type="dense"`,
    /// its default).
    #[default]
    Dense,
    /// 10 when the per-step goal holds, else -0.1 (`reward_type="sparse"`).
    Sparse,
}

/// What a task's reward hook sees after a step.
pub struct RewardContext<'a> {
    /// The simulation state after the step.
    pub data: &'a Data,
    /// The observation after the step.
    pub obs: &'a [f64],
    /// The per-step goal's sub-conditions.
    pub conditions: &'a [Condition],
    /// Whether the per-step goal holds.
    pub goal: bool,
}

impl RewardContext<'_> {
    /// The sparse reward: 10 when the goal holds, else -0.1.
    pub fn sparse(&self) -> f64 {
        if self.goal { 10.0 } else { -0.1 }
    }
}

/// What a task's planning cost sees after a step.
pub struct CostContext<'a> {
    /// The simulation state after the step.
    pub data: &'a Data,
    /// The episode's memory after the step (see [`TaskLogic::conditions`]).
    pub memory: &'a [f64],
    /// The step's action as applied (normalised).
    pub action: &'a [f64],
    /// The action of the step before.
    pub previous: &'a [f64],
}

/// The reference implementation a task reproduces.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Reference {
    /// Its Gymnasium id (`AdroitHandDoor-v1`).
    pub gym_id: &'static str,
    /// Its scene file in the gymnasium-robotics Adroit assets (`adroit_door.xml`).
    pub scene: &'static str,
}

/// The numbers of a task: one record per task, held by the [`crate::registry`].
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TaskSpec {
    /// Task name (`door`, `pen`, ...).
    pub name: &'static str,
    /// One line on what the task is.
    pub summary: &'static str,
    /// The group it belongs to.
    pub family: Family,
    /// Action dimension.
    pub action_dim: usize,
    /// Observation vector length.
    pub obs_dim: usize,
    /// Proprioception fed to visual policies: the first `proprio_dim` observation values.
    pub proprio_dim: usize,
    /// Episode length in control steps.
    pub horizon: usize,
    /// How the per-step goal count becomes episode success.
    pub success: SuccessRule,
    /// Physics steps per control step.
    pub frame_skip: usize,
    /// Named cameras.
    pub cameras: &'static [&'static str],
    /// Default standard deviation of Gaussian noise added to actions (normalised units).
    pub action_noise: f64,
    /// The reference implementation, where one exists.
    pub reference: Option<Reference>,
}

impl TaskSpec {
    /// Episode success by the task's rule.
    pub fn episode_success(&self, goal_steps: usize) -> bool {
        self.success.judge(goal_steps)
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

impl Condition {
    /// A sub-condition that holds when `value` passes `test`.
    pub fn new(name: &'static str, value: f64, test: impl FnOnce(f64) -> bool) -> Self {
        Condition {
            name,
            holds: test(value),
            value,
        }
    }
}

/// The data a task reads: the simulation state after a step.
pub type Data = MjData<Arc<MjModel>>;

/// A task's logic, bound to the ids of one compiled model: the hooks the one episode loop
/// (`episode.rs`, behind [`crate::Env::step`]) calls. Only [`TaskLogic::observe`] and
/// [`TaskLogic::conditions`] have no default.
pub trait TaskLogic: Send + Sync {
    /// The scene quantities a reset randomises (and an episode state records); none by
    /// default (tasks whose randomisation is all in joint positions).
    fn state_keys(&self) -> &'static [StateKey] {
        &[]
    }
    /// Draws values for every state key, in order.
    fn randomise(&self, _rng: &mut Rng) -> Vec<Vec<f64>> {
        Vec::new()
    }
    /// The state-key values of a reset seeded as gymnasium seeds it
    /// ([`crate::Seeding::Gymnasium`]): the draws of the reference environment's
    /// `reset_model`, in its order, from numpy's stream `rng`. `None` (the default): the task
    /// has no gymnasium reference, and that seeding is refused.
    fn randomise_gymnasium(&self, _rng: &mut crate::rng::NumpyRng) -> Option<Vec<Vec<f64>>> {
        None
    }
    /// Sets the initial joint positions of an episode (tool poses); `qpos` holds the
    /// model's defaults and `params` the scene values [`TaskLogic::randomise`] drew. Draws
    /// from the same stream, after it.
    fn initial_qpos(&self, _rng: &mut Rng, _params: &[Vec<f64>], _qpos: &mut [f64]) {}
    /// Writes the observation vector (length `spec().obs_dim`).
    fn observe(&self, data: &Data, out: &mut [f64]);
    /// One name per observation value, in order (the proprioception's, its first
    /// `spec().proprio_dim`, are what datasets record as its component names); `None` (the
    /// default) for a task that does not name them. [`crate::names`] names joint values.
    fn observation_names(&self, _model: &MjModel) -> Option<Vec<String>> {
        None
    }
    /// The per-step goal's sub-conditions; the goal is achieved when all hold.
    /// `memory` is the episode's own state (cleared at every reset), for rules that count
    /// events over an episode.
    fn conditions(&self, data: &Data, memory: &mut Vec<f64>) -> Vec<Condition>;
    /// The step's dense (shaped) reward; by default the sparse one. [`RewardKind::Sparse`]
    /// never calls it.
    fn dense_reward(&self, r: &RewardContext<'_>) -> f64 {
        r.sparse()
    }
    /// The running cost a sampling planner minimises, after a step (lower is better);
    /// `None` (the default): the task offers none. Task files derive theirs from their
    /// conditions or name it in `[cost]`.
    fn planning_cost(&self, _c: &CostContext<'_>) -> Option<f64> {
        None
    }
    /// True for tasks with their own action interface (an end-effector pose through a
    /// controller, say): the episode core then hands each action, after the action noise and
    /// unclipped, to [`TaskLogic::write_ctrl`]. False (the default): the normalised rule, clip
    /// to [-1, 1] and ctrl = mid + a * half_range per actuator, with one action per actuator.
    fn custom_actions(&self) -> bool {
        false
    }
    /// The box an action lies in, per dimension (low, high): [-1, 1] for the normalised rule;
    /// a task with its own action interface gives its physical bounds (metres, radians).
    fn action_bounds(&self, action_dim: usize) -> (Vec<f64>, Vec<f64>) {
        (vec![-1.0; action_dim], vec![1.0; action_dim])
    }
    /// Writes `data.ctrl` from an action; called only when [`TaskLogic::custom_actions`].
    fn write_ctrl(&self, _action: &[f64], _data: &mut Data) {}
    /// Checked after every control step: a reason ends the episode (`terminated`) with the
    /// reason in the step info (a safety abort of a real robot's controller).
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
pub fn id(
    model: &MjModel,
    ty: dexforge_mjcf::mujoco_rs::prelude::MjtObjBase,
    name: &str,
) -> Result<usize, crate::EnvError> {
    model
        .name_to_id(ty, name)
        .ok_or_else(|| crate::EnvError::MissingElement {
            kind: kind_name(ty),
            name: name.to_string(),
        })
}

/// The word for an element kind in messages (`body`, `site`, `joint`, ...).
pub fn kind_name(ty: dexforge_mjcf::mujoco_rs::prelude::MjtObjBase) -> &'static str {
    use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase as O;
    match ty {
        O::mjOBJ_BODY | O::mjOBJ_XBODY => "body",
        O::mjOBJ_JOINT => "joint",
        O::mjOBJ_DOF => "dof",
        O::mjOBJ_GEOM => "geom",
        O::mjOBJ_SITE => "site",
        O::mjOBJ_CAMERA => "camera",
        O::mjOBJ_LIGHT => "light",
        O::mjOBJ_MESH => "mesh",
        O::mjOBJ_MATERIAL => "material",
        O::mjOBJ_TEXTURE => "texture",
        O::mjOBJ_TENDON => "tendon",
        O::mjOBJ_ACTUATOR => "actuator",
        O::mjOBJ_SENSOR => "sensor",
        O::mjOBJ_KEY => "keyframe",
        _ => "element",
    }
}

/// Builds a task's scene.
pub type SceneFn = Arc<dyn Fn() -> Result<Mjcf, EnvError> + Send + Sync>;
/// Binds a task's logic to the ids of its compiled scene.
pub type BindFn = Arc<dyn Fn(&MjModel) -> Result<Box<dyn TaskLogic>, EnvError> + Send + Sync>;

/// One task: its numbers, its scene and its logic.
#[derive(Clone)]
pub struct TaskEntry {
    /// The task's numbers.
    pub spec: TaskSpec,
    /// Builds the task's scene (nominal layout).
    pub scene: SceneFn,
    /// Binds the task's logic to a compiled scene.
    pub bind: BindFn,
}

impl TaskEntry {
    /// An entry from a spec, a scene builder and a binder returning the task's logic.
    pub fn new<L, S, B>(spec: TaskSpec, scene: S, bind: B) -> Self
    where
        L: TaskLogic + 'static,
        S: Fn() -> Result<Mjcf, EnvError> + Send + Sync + 'static,
        B: Fn(&MjModel) -> Result<L, EnvError> + Send + Sync + 'static,
    {
        TaskEntry {
            spec,
            scene: Arc::new(scene),
            bind: Arc::new(move |m| Ok(Box::new(bind(m)?) as Box<dyn TaskLogic>)),
        }
    }
}

impl std::fmt::Debug for TaskEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TaskEntry")
            .field("spec", &self.spec)
            .finish_non_exhaustive()
    }
}
