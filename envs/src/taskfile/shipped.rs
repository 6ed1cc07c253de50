//! The task files shipped with dexforge (the four tool tasks), and the check that turns a
//! file's text into a registry entry.

use super::compile::compile;
use crate::EnvError;
use crate::task::{Family, TaskEntry};
use std::path::Path;

/// Whether a task argument names a task file rather than a registered task.
pub fn is_path(task: &str) -> bool {
    task.ends_with(".toml")
}

/// The built-in task a shipped task file's text defines (a copy of `envs/tasks/pan.toml` is
/// the task `pan`), if `text` is one.
pub fn shipped_name(text: &str) -> Option<&'static str> {
    SHIPPED.iter().find(|(_, t)| *t == text).map(|(file, _)| {
        Path::new(file)
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("")
    })
}

/// The task files shipped with dexforge: the four tool tasks.
pub const SHIPPED: [(&str, &str); 4] = [
    ("envs/tasks/pan.toml", include_str!("../../tasks/pan.toml")),
    (
        "envs/tasks/brush.toml",
        include_str!("../../tasks/brush.toml"),
    ),
    (
        "envs/tasks/drill.toml",
        include_str!("../../tasks/drill.toml"),
    ),
    (
        "envs/tasks/iron.toml",
        include_str!("../../tasks/iron.toml"),
    ),
];

/// The registry entries of the shipped task files. Their names are checked when the scene
/// is bound (every test does), so the registry is not held up by compiling four scenes.
pub(crate) fn shipped() -> Vec<TaskEntry> {
    SHIPPED
        .iter()
        .map(|(file, text)| {
            compile(text, file, Path::new("."), Family::Tool)
                .unwrap_or_else(|e| panic!("shipped task file {file} is broken: {e}"))
        })
        .collect()
}

/// The registry entry a task file describes, checked completely: parsed, its scene built
/// and compiled with MuJoCo, and every name it uses resolved in the compiled model. Not
/// registered.
pub fn entry_from_str(
    text: &str,
    file: &str,
    dir: &Path,
    family: Family,
) -> Result<TaskEntry, EnvError> {
    let entry = compile(text, file, dir, family)?;
    let model = (entry.scene)()?.compile()?;
    (entry.bind)(&model)?;
    Ok(entry)
}
