//! The task registry: one table of every task, each entry holding the task's numbers
//! ([`TaskSpec`], including its family, episode success rule and reference id), its scene
//! builder and its logic binder. Every lookup of a task by name goes through it; a name it
//! does not hold is an error, never a fallback.
//!
//! Code outside dexforge registers a task of its own with [`register`] and then gets
//! everything a built-in task gets (`Env`, `Batch`, rendering, replay, recording):
//!
//! ```no_run
//! use dexforge_envs::registry::{self, TaskEntry};
//! # fn my_spec() -> dexforge_envs::TaskSpec { unimplemented!() }
//! # fn my_scene() -> Result<dexforge_mjcf::Mjcf, dexforge_envs::EnvError> { unimplemented!() }
//! # struct MyLogic;
//! # impl dexforge_envs::task::TaskLogic for MyLogic {
//! #     fn observe(&self, _: &dexforge_envs::task::Data, _: &mut [f64]) {}
//! #     fn conditions(&self, _: &dexforge_envs::task::Data, _: &mut Vec<f64>) -> Vec<dexforge_envs::Condition> { vec![] }
//! # }
//! registry::register(TaskEntry::new(my_spec(), my_scene, |_model| Ok(MyLogic))).unwrap();
//! let env = dexforge_envs::Env::new("my-task").unwrap();
//! ```

use crate::task::{TaskLogic, TaskSpec};
use crate::{EnvError, dapg, twin};
use dexforge_mjcf::Mjcf;
use dexforge_mjcf::mujoco_rs::prelude::MjModel;
use std::sync::{Arc, LazyLock, RwLock};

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

/// The built-in tasks, in the order they are listed. The tool tasks are the shipped task
/// files (pan, brush, drill, iron), loaded as a user's file is; their Rust definitions
/// (`tools::pan::entry()`, ...) stay as the reference the files are tested against.
fn builtins() -> Vec<TaskEntry> {
    let mut all = vec![
        dapg::door::entry(),
        dapg::hammer::entry(),
        dapg::pen::entry(),
        dapg::relocate::entry(),
    ];
    all.extend(crate::taskfile::shipped());
    all.extend([
        twin::bottle::entry(),
        twin::pan::entry(),
        twin::pan::distractor_entry(),
        twin::sponge::entry(),
        twin::sponge::unseen_entry(),
    ]);
    all
}

// Entries are never removed, so each is leaked once and handed out as `&'static`.
static REGISTRY: LazyLock<RwLock<Vec<&'static TaskEntry>>> = LazyLock::new(|| {
    RwLock::new(
        builtins()
            .into_iter()
            .map(|e| &*Box::leak(Box::new(e)))
            .collect(),
    )
});

fn table() -> std::sync::RwLockReadGuard<'static, Vec<&'static TaskEntry>> {
    // A poisoned lock still holds a consistent table: entries are only ever pushed whole.
    REGISTRY.read().unwrap_or_else(|p| p.into_inner())
}

/// Every registered task, built-in ones first, in registration order.
pub fn entries() -> Vec<&'static TaskEntry> {
    table().clone()
}

/// Names of every registered task.
pub fn names() -> Vec<&'static str> {
    table().iter().map(|e| e.spec.name).collect()
}

/// The entry of task `name`; a name ending in `.toml` is a task file, loaded and registered
/// on its first use ([`crate::taskfile::load`]).
pub fn get(name: &str) -> Result<&'static TaskEntry, EnvError> {
    if crate::taskfile::is_path(name) {
        return crate::taskfile::load(std::path::Path::new(name));
    }
    table()
        .iter()
        .copied()
        .find(|e| e.spec.name == name)
        .ok_or_else(|| EnvError::UnknownTask(name.into()))
}

/// Adds a task to the registry. Refused: a name already taken or not usable as an
/// identifier, and numbers that cannot describe an episode (zero dimensions, horizon or frame
/// skip, a proprio part longer than the observation, a noise that is not a finite sigma).
pub fn register(entry: TaskEntry) -> Result<&'static TaskEntry, EnvError> {
    check(&entry.spec)?;
    let mut t = REGISTRY.write().unwrap_or_else(|p| p.into_inner());
    if t.iter().any(|e| e.spec.name == entry.spec.name) {
        return Err(EnvError::Registry(format!(
            "a task named '{}' is already registered",
            entry.spec.name
        )));
    }
    let e: &'static TaskEntry = Box::leak(Box::new(entry));
    t.push(e);
    Ok(e)
}

/// Puts `entry` in place of the task file task of the same name (a task file edited and loaded
/// again); environments made from the old entry keep it. Refused for a built-in task or a name
/// not registered.
pub(crate) fn replace(entry: TaskEntry) -> Result<&'static TaskEntry, EnvError> {
    check(&entry.spec)?;
    let mut t = REGISTRY.write().unwrap_or_else(|p| p.into_inner());
    let Some(slot) = t.iter_mut().find(|e| e.spec.name == entry.spec.name) else {
        return Err(EnvError::Registry(format!(
            "no task named '{}' to replace",
            entry.spec.name
        )));
    };
    if slot.spec.family != crate::task::Family::User {
        return Err(EnvError::Registry(format!(
            "'{}' is a built-in task and cannot be replaced",
            entry.spec.name
        )));
    }
    let e: &'static TaskEntry = Box::leak(Box::new(entry));
    *slot = e;
    Ok(e)
}

fn check(s: &TaskSpec) -> Result<(), EnvError> {
    let bad = |what: String| Err(EnvError::Registry(format!("task '{}': {what}", s.name)));
    let ident = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_';
    if s.name.is_empty() || !s.name.chars().all(ident) {
        return bad("the name must be non-empty ASCII letters, digits, '-' or '_'".into());
    }
    for (what, n) in [
        ("action_dim", s.action_dim),
        ("obs_dim", s.obs_dim),
        ("horizon", s.horizon),
        ("frame_skip", s.frame_skip),
    ] {
        if n == 0 {
            return bad(format!("{what} must be at least 1"));
        }
    }
    if s.proprio_dim > s.obs_dim {
        return bad(format!(
            "proprio_dim {} is longer than obs_dim {}",
            s.proprio_dim, s.obs_dim
        ));
    }
    if !(s.action_noise.is_finite() && s.action_noise >= 0.0) {
        return bad(format!(
            "action_noise must be a finite sigma >= 0, got {}",
            s.action_noise
        ));
    }
    Ok(())
}
