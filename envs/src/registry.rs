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

use crate::builtins::builtins;
use crate::episode::Shared;
use crate::task::{Family, Target, TaskSpec};
use crate::{EnvError, rng, taskfile};
use dexforge_mjcf::Mjcf;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{LazyLock, Mutex, RwLock};

pub use crate::task::{BindFn, SceneFn, TaskEntry};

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
/// on its first use ([`load_file`]).
pub fn get(name: &str) -> Result<&'static TaskEntry, EnvError> {
    if taskfile::is_path(name) {
        return load_file(Path::new(name));
    }
    let t = table();
    t.iter()
        .copied()
        .find(|e| e.spec.name == name)
        .ok_or_else(|| EnvError::UnknownTask {
            name: name.into(),
            suggestion: t
                .iter()
                .map(|e| e.spec.name)
                .find(|n| n.eq_ignore_ascii_case(name)),
            known: t.iter().map(|e| e.spec.name).collect(),
        })
}

/// Names of every registered task.
pub fn task_names() -> Vec<&'static str> {
    names()
}

/// The numbers of task `name`.
pub fn spec(name: &str) -> Result<&'static TaskSpec, EnvError> {
    Ok(&get(name)?.spec)
}

/// The MJCF scene of task `name`.
pub fn scene(name: &str) -> Result<Mjcf, EnvError> {
    (get(name)?.scene)()
}

/// The MJCF scene of task `name` with the scene parameters of `seed`'s reset written into it
/// (the door's position, the pen target's orientation, the brush's cup, ...), as
/// [`crate::Env::reset`] would draw them. The joint state a reset draws on top (a tool's
/// starting pose on its free joint, the brush resting in its cup) is not part of the file: the
/// scene holds the tools at their nominal places.
pub fn scene_for_seed(name: &str, seed: u64) -> Result<Mjcf, EnvError> {
    let entry = get(name)?;
    let mut m = (entry.scene)()?;
    let shared = Shared::of(entry)?;
    let values = shared.task.randomise(&mut rng::Rng::new(seed));
    for (k, v) in shared.state_keys().iter().zip(values) {
        use dexforge_mjcf::{Kind, Value};
        let (kind, name, attr) = match k.target {
            Target::BodyPos(n) => (Kind::Body, n, "pos"),
            Target::BodyQuat(n) => (Kind::Body, n, "quat"),
            Target::SitePos(n) => (Kind::Site, n, "pos"),
        };
        let el = m.find_mut(kind, name).ok_or(EnvError::MissingElement {
            kind: kind.tag(),
            name: name.into(),
        })?;
        if attr == "quat" {
            for o in ["euler", "axisangle", "xyaxes", "zaxis"] {
                el.remove(o);
            }
        }
        el.set(attr, Value::Reals(v))?;
    }
    Ok(m)
}

/// A task file loaded in this process: its text when loaded, and the entry made from it.
struct Loaded {
    text: String,
    entry: &'static TaskEntry,
}

// Task files loaded in this process, by canonical path: the registry keeps them, so a file is
// compiled once while it is unchanged and the task-file compiler never needs the registry.
static LOADED: LazyLock<Mutex<HashMap<PathBuf, Loaded>>> =
    LazyLock::new(|| Mutex::new(HashMap::new()));

/// Loads a task file and registers its task. A second load of the same file returns the same
/// entry while the file is unchanged; a file edited since is loaded again and its task
/// replaces the one it defined before (environments made earlier keep the old version). A
/// name another task file or a built-in task already holds is refused, naming the holder.
pub fn load_file(path: &Path) -> Result<&'static TaskEntry, EnvError> {
    let canonical = std::fs::canonicalize(path).map_err(|e| EnvError::io(path, e))?;
    let text = dexforge_io::read_to_string(path, dexforge_io::TASK_FILE)
        .map_err(|e| EnvError::io(path, e))?;
    let mut loaded = LOADED.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(l) = loaded.get(&canonical)
        && l.text == text
    {
        return Ok(l.entry);
    }
    // A copy of a shipped file is the built-in task it defines.
    if let Some(name) = taskfile::shipped_name(&text) {
        return get(name);
    }
    let dir = canonical.parent().unwrap_or(Path::new("/")).to_path_buf();
    let entry = taskfile::entry_from_str(&text, &path.display().to_string(), &dir, Family::User)?;
    let name = entry.spec.name;
    let holder = loaded
        .iter()
        .find(|(p, l)| l.entry.spec.name == name && **p != canonical)
        .map(|(p, _)| p.clone());
    if holder.is_some() {
        return Err(EnvError::NameTaken {
            name: name.into(),
            file: Some(path.into()),
            holder,
        });
    }
    let e = match loaded.get(&canonical) {
        // This file's earlier version holds the name: the edited one replaces it.
        Some(old) if old.entry.spec.name == name => replace(entry)?,
        _ => register(entry).map_err(|e| match e {
            EnvError::NameTaken { name, .. } => EnvError::NameTaken {
                name,
                file: Some(path.into()),
                holder: None,
            },
            e => e,
        })?,
    };
    loaded.insert(canonical, Loaded { text, entry: e });
    Ok(e)
}

/// Adds a task to the registry. Refused: a name already taken or not usable as an
/// identifier, and numbers that cannot describe an episode (zero dimensions, horizon or frame
/// skip, a proprio part longer than the observation, a noise that is not a finite sigma).
pub fn register(entry: TaskEntry) -> Result<&'static TaskEntry, EnvError> {
    check(&entry.spec)?;
    let mut t = REGISTRY.write().unwrap_or_else(|p| p.into_inner());
    if t.iter().any(|e| e.spec.name == entry.spec.name) {
        return Err(EnvError::NameTaken {
            name: entry.spec.name.into(),
            file: None,
            holder: None,
        });
    }
    let e: &'static TaskEntry = Box::leak(Box::new(entry));
    t.push(e);
    Ok(e)
}

/// Puts `entry` in place of the task file task of the same name (a task file edited and loaded
/// again); environments made from the old entry keep it. Refused for a built-in task or a name
/// not registered.
fn replace(entry: TaskEntry) -> Result<&'static TaskEntry, EnvError> {
    check(&entry.spec)?;
    let mut t = REGISTRY.write().unwrap_or_else(|p| p.into_inner());
    let not = |what| EnvError::NotReplaceable {
        task: entry.spec.name.into(),
        what,
    };
    let Some(slot) = t.iter_mut().find(|e| e.spec.name == entry.spec.name) else {
        return Err(not("no task of that name to replace"));
    };
    if slot.spec.family != Family::User {
        return Err(not("a built-in task cannot be replaced"));
    }
    let e: &'static TaskEntry = Box::leak(Box::new(entry));
    *slot = e;
    Ok(e)
}

fn check(s: &TaskSpec) -> Result<(), EnvError> {
    let bad = |what: String| {
        Err(EnvError::BadSpec {
            task: s.name.into(),
            what,
        })
    };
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
