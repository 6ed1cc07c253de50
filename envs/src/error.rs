//! [`EnvError`], everything that can go wrong making or running an environment, and
//! [`TaskFileError`], a task file that cannot be used. At the bottom of the crate: every
//! module returns them, and they name no module above them.

use std::path::PathBuf;

/// Everything that can go wrong making or running an environment.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// A task name that is not registered.
    #[error(
        "unknown task '{name}'{}; known tasks: {}",
        suggestion.map(|n| format!(" (did you mean '{n}'?)")).unwrap_or_default(),
        known.join(", ")
    )]
    UnknownTask {
        /// The name asked for.
        name: String,
        /// A registered name that differs from it only in case.
        suggestion: Option<&'static str>,
        /// Every registered name, when the lookup failed.
        known: Vec<&'static str>,
    },
    /// A task name another task already holds.
    #[error("{}", name_taken(name, file, holder))]
    NameTaken {
        /// The name.
        name: String,
        /// The task file asking for it, if a file asked.
        file: Option<PathBuf>,
        /// Who holds it: a task file, or `None` for a built-in or registered task.
        holder: Option<PathBuf>,
    },
    /// A task that cannot be registered: numbers that cannot describe an episode.
    #[error("task '{task}': {what}")]
    BadSpec {
        /// The task.
        task: String,
        /// What is wrong with its numbers.
        what: String,
    },
    /// A task file's task cannot replace the registered one (a built-in task, or none).
    #[error("task '{task}': {what}")]
    NotReplaceable {
        /// The task.
        task: String,
        /// Why.
        what: &'static str,
    },
    /// A camera the task's scene does not have.
    #[error("task '{task}' has no camera '{camera}'; its cameras: {known}")]
    UnknownCamera {
        /// The camera asked for.
        camera: String,
        /// The task.
        task: String,
        /// Its cameras.
        known: String,
    },
    /// The scene could not be built or compiled.
    #[error(transparent)]
    Mjcf(#[from] dexforge_mjcf::Error),
    /// A procedural asset of the scene could not be built.
    #[error(transparent)]
    Asset(#[from] dexforge_assets::tools::AssetError),
    /// The compiled scene has a different number of something than its user needs.
    #[error("{user} needs {expected} {what}, the scene has {found}")]
    Count {
        /// Who needs them (`task 'door'`, `the iron expert`).
        user: String,
        /// What is counted (`actuators`, `leg markers`).
        what: &'static str,
        /// How many it needs.
        expected: usize,
        /// How many the scene has.
        found: usize,
    },
    /// The compiled scene lacks an element the task names.
    #[error("the scene has no {kind} named '{name}'")]
    MissingElement {
        /// Its kind (`body`, `site`, `joint`, ...).
        kind: &'static str,
        /// Its name.
        name: String,
    },
    /// An actuator of the scene that drives no joint, where its user needs each to drive one.
    #[error("actuator {actuator} drives no joint")]
    NoJoint {
        /// The actuator's index.
        actuator: usize,
    },
    /// A joint of the scene that no actuator drives, where its user needs it driven.
    #[error("no actuator drives joint '{joint}'")]
    NotActuated {
        /// The joint's name.
        joint: String,
    },
    /// A task that has no scripted expert.
    #[error("task '{task}' has no expert yet; tasks with experts: {}", known.join(", "))]
    NoExpert {
        /// The task.
        task: String,
        /// The tasks that have one.
        known: Vec<&'static str>,
    },
    /// A policy whose observation and action sizes are not its task's.
    #[error(
        "{policy}: the policy maps {obs} observation values to {actions} actions, \
         task '{task}' has {task_obs} and {task_actions}"
    )]
    PolicyShape {
        /// The policy (its file or source name).
        policy: String,
        /// Observation values it reads.
        obs: usize,
        /// Action values it gives.
        actions: usize,
        /// The task.
        task: String,
        /// The task's observation values.
        task_obs: usize,
        /// The task's action values.
        task_actions: usize,
    },
    /// An expert (a scripted one, or a policy run as one) that could not bind to its
    /// environment or give an action.
    #[error("{expert} expert: {source}")]
    Expert {
        /// The expert (`orca-pan`, `dapg-policy`).
        expert: String,
        /// Why.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A tracking run that a safety abort ended.
    #[error("tracking run aborted at step {step}: {why}")]
    TrackingAborted {
        /// The control step it ended at.
        step: usize,
        /// The abort's reason, as the step reported it.
        why: String,
    },
    /// An action of the wrong size.
    #[error("{}", action_len(task, at, *got, *expected))]
    ActionLen {
        /// The task.
        task: &'static str,
        /// Which action.
        at: ActionAt,
        /// Values given.
        got: usize,
        /// Values the task takes.
        expected: usize,
    },
    /// An action with a value that is NaN or infinite.
    #[error("{task}: {at} value {index} is {value}")]
    ActionNotFinite {
        /// The task.
        task: &'static str,
        /// Which action.
        at: ActionAt,
        /// The value's index in the action.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A step mask of a batch with other than one entry per environment.
    #[error("{task}: mask has {got} entries for {envs} environments")]
    MaskLen {
        /// The task.
        task: &'static str,
        /// Entries given.
        got: usize,
        /// Environments of the batch.
        envs: usize,
    },
    /// A setting out of its range (the action noise, the horizon, a batch's size, the MPC
    /// planner's counts).
    #[error("{setting} must be {must}, got {got}")]
    BadSetting {
        /// The setting.
        setting: &'static str,
        /// What it must be.
        must: &'static str,
        /// The value given.
        got: String,
    },
    /// An episode state that does not fit the task.
    #[error("{task}{}: {problem}", env.map(|i| format!(": env {i}")).unwrap_or_default())]
    BadState {
        /// The task.
        task: &'static str,
        /// The environment of a batch it was given to.
        env: Option<usize>,
        /// What does not fit.
        problem: StateProblem,
    },
    /// An environment index past the end of a batch.
    #[error("env {index} out of range (batch of {len})")]
    NoSuchEnv {
        /// The index asked for.
        index: usize,
        /// How many environments the batch has.
        len: usize,
    },
    /// Rendering failed.
    #[error("rendering: {0}")]
    Render(#[from] RenderError),
    /// A PNG could not be encoded.
    #[error("PNG encoding: {0}")]
    Png(#[from] png::EncodingError),
    /// Something that needs more memory than the machine has free now.
    #[error(
        "{what} needs about {:.1} GB of memory, {:.1} GB is available",
        *needed as f64 / 1e9,
        *available as f64 / 1e9
    )]
    OutOfMemory {
        /// What (`a batch of 4096 'door' environments`).
        what: String,
        /// Bytes it needs.
        needed: u64,
        /// Bytes available.
        available: u64,
    },
    /// A render size whose offscreen buffer or shadow map passes the GL device's limits.
    #[error(
        "render size {width}x{height}: the {what} ({got}) passes this GL device's limit of {limit}"
    )]
    PastGlLimit {
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
        /// The part past its limit (`offscreen buffer's side`, `shadow map`).
        what: &'static str,
        /// Its size.
        got: usize,
        /// The device's limit.
        limit: u32,
    },
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// A file that was read but does not hold what it should (a demo file that is not one).
    #[error("{}: {what}", path.display())]
    BadFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        what: String,
    },
    /// Gymnasium seeding asked of a task without a gymnasium-robotics reference.
    #[error(
        "task '{task}' has no gymnasium-robotics reference to seed its resets as; \
         gymnasium seeding is offered by: {}",
        offered.join(", ")
    )]
    NoGymnasiumSeeding {
        /// The task.
        task: &'static str,
        /// The tasks that offer it.
        offered: Vec<&'static str>,
    },
    /// A planner asked of a task that has no planning cost.
    #[error(
        "task '{task}' has no planning cost: the MPC planner plans task files \
         (a [cost] table, or the cost their conditions give)"
    )]
    NoPlanningCost {
        /// The task.
        task: &'static str,
    },
    /// What a replay hands each state to (to write a video frame, say) failed.
    #[error("{0}")]
    Observer(#[source] Box<dyn std::error::Error + Send + Sync>),
    /// A task file that cannot be used (file, line, key).
    #[error(transparent)]
    TaskFile(Box<TaskFileError>),
}

fn name_taken(name: &str, file: &Option<PathBuf>, holder: &Option<PathBuf>) -> String {
    match (file, holder) {
        (None, _) => format!("a task named '{name}' is already registered"),
        (Some(f), Some(h)) => format!(
            "{}: task name '{name}' is already taken by the task file {}: rename one",
            f.display(),
            h.display()
        ),
        (Some(f), None) => format!(
            "{}: task name '{name}' is a built-in task's (or one registered by code): rename it",
            f.display()
        ),
    }
}

fn action_len(task: &str, at: &ActionAt, got: usize, expected: usize) -> String {
    match at {
        ActionAt::Batch { envs } => format!(
            "{task}: {got} action values for {envs} environments of {} actuators",
            expected / (*envs).max(1)
        ),
        _ => format!("{task}: {at} has {got} values, the task has {expected} actuators"),
    }
}

/// Which action an action error is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActionAt {
    /// The action of a single environment.
    One,
    /// The action of environment `i` of a batch.
    Env(usize),
    /// Action `i` of a recorded sequence.
    Step(usize),
    /// The actions of all `envs` environments of a batch, end to end.
    Batch {
        /// Environments of the batch.
        envs: usize,
    },
}

impl std::fmt::Display for ActionAt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ActionAt::One => write!(f, "action"),
            ActionAt::Env(i) => write!(f, "env {i}: action"),
            ActionAt::Step(i) => write!(f, "action {i}"),
            ActionAt::Batch { envs } => write!(f, "the actions of {envs} environments"),
        }
    }
}

/// What in an episode state does not fit the task.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StateProblem {
    /// Positions or velocities of the wrong size.
    #[error("qpos/qvel have {qpos}/{qvel} values, the scene needs {nq}/{nv}")]
    Sizes {
        /// Positions given.
        qpos: usize,
        /// Velocities given.
        qvel: usize,
        /// Positions of the scene.
        nq: usize,
        /// Velocities of the scene.
        nv: usize,
    },
    /// A scene key the task's state has that this one lacks.
    #[error("missing key '{key}'")]
    MissingKey {
        /// The key.
        key: &'static str,
    },
    /// A scene key, or the warm start, with the wrong number of values.
    #[error("'{key}' has {got} values, expected {expected}")]
    Len {
        /// The key (`qacc_warmstart` for the warm start).
        key: &'static str,
        /// Values given.
        got: usize,
        /// Values it needs.
        expected: usize,
    },
    /// A value that is NaN or infinite.
    #[error("value {index} of the state is not finite")]
    NotFinite {
        /// Its index in qpos, qvel, warm start and scene keys end to end.
        index: usize,
    },
    /// A value beyond any scene a task builds.
    #[error("value {index} of the state ({value}) is beyond {limit:e}")]
    Beyond {
        /// Its index in qpos, qvel and scene keys end to end.
        index: usize,
        /// The value.
        value: f64,
        /// The largest magnitude allowed.
        limit: f64,
    },
    /// A task memory of the wrong size or with values that are not finite.
    #[error(
        "task_memory has {got} values{}, the task keeps {expected}",
        if *finite { "" } else { " (not all finite)" }
    )]
    Memory {
        /// Values given.
        got: usize,
        /// Whether they are all finite.
        finite: bool,
        /// Values the task keeps.
        expected: usize,
    },
    /// A noise state of all zeros.
    #[error("noise_state is all zero (the noise generator would repeat one value)")]
    NoiseStateZero,
}

/// Why an image could not be rendered.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// A width or height of zero.
    #[error("image size {width}x{height} is empty")]
    EmptySize {
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },
    /// The render context could not be made.
    #[error("cannot open an offscreen EGL context for {width}x{height} images: {source}")]
    Context {
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
        /// What MuJoCo's renderer said.
        #[source]
        source: dexforge_mjcf::mujoco_rs::renderer::RendererError,
    },
    /// MuJoCo warned while making the context (its buffers are then not what was asked).
    #[error("{width}x{height} context: MuJoCo: {}", warnings.join("; "))]
    Warnings {
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
        /// MuJoCo's warnings.
        warnings: Vec<String>,
    },
    /// A frame could not be drawn or read back.
    #[error("{0}")]
    Frame(#[source] dexforge_mjcf::mujoco_rs::renderer::RendererError),
    /// No EGL device opened a context to read its limits from.
    #[error("cannot open an offscreen EGL context: {0}")]
    Probe(#[from] GlProbeError),
}

/// Why no EGL device gave its GL limits. `Clone`, because the probe runs once per process
/// and every later caller gets its cached answer.
#[derive(Clone, Debug, thiserror::Error)]
pub enum GlProbeError {
    /// The system lists no EGL device.
    #[error("no EGL device")]
    NoDevice,
    /// EGL refused a step (listing devices, a display, a context, a surface).
    #[error("{what}: {source}")]
    Egl {
        /// The step.
        what: &'static str,
        /// What EGL said.
        #[source]
        source: glutin::error::Error,
    },
    /// The device offers no pbuffer configuration.
    #[error("no pbuffer config")]
    NoPbufferConfig,
    /// The driver does not export a GL function the probe calls.
    #[error("no {0}")]
    NoFunction(&'static str),
}

impl EnvError {
    /// A file that could not be read or written.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        EnvError::Io {
            path: path.into(),
            source,
        }
    }
}

/// A task file that cannot be used, with the place in the file that is wrong.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{}: {}", self.place(), self.detail())]
pub struct TaskFileError {
    /// The file (as given).
    pub file: String,
    /// Line (1-based), when the error is about one place.
    pub line: Option<usize>,
    /// Column (1-based).
    pub col: Option<usize>,
    /// The key concerned (`object 'pan': params.radius`).
    pub key: String,
    /// What is wrong.
    pub what: String,
}

impl TaskFileError {
    /// Where: the file, and its line and column when known (`cup.toml:31:5`).
    pub fn place(&self) -> String {
        match (self.line, self.col) {
            (Some(l), Some(c)) => format!("{}:{l}:{c}", self.file),
            (Some(l), None) => format!("{}:{l}", self.file),
            _ => self.file.clone(),
        }
    }

    /// What: the key, when there is one, and what is wrong (`key 'seeds': invalid type`).
    pub fn detail(&self) -> String {
        if self.key.is_empty() {
            self.what.clone()
        } else {
            format!("{}: {}", self.key, self.what)
        }
    }
}

impl From<TaskFileError> for EnvError {
    fn from(e: TaskFileError) -> EnvError {
        EnvError::TaskFile(Box::new(e))
    }
}
