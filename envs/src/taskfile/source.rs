//! A task file's text and where its values sit ([`Source`]: byte spans to lines and columns,
//! errors naming file, line, column and key), parsing TOML with such errors, and the folders a
//! task file may read assets from. The bottom of the task-file modules.

use super::format;
use crate::EnvError;
use crate::error::TaskFileError;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::{Arc, LazyLock, Mutex};

/// The text of a task file, for turning byte spans into lines and columns.
#[derive(Clone, Debug)]
pub(crate) struct Source {
    /// How the file is named in errors.
    pub file: String,
    /// Its text.
    pub text: String,
    /// The folder relative paths (meshes) are resolved against.
    pub dir: PathBuf,
}

impl Source {
    /// An error at byte span `span` (an empty span at 0: no place).
    pub fn err(
        &self,
        span: Range<usize>,
        key: impl Into<String>,
        what: impl Into<String>,
    ) -> TaskFileError {
        let (line, col) = if span.start == 0 && span.end == 0 {
            (None, None)
        } else {
            let before = &self.text[..span.start.min(self.text.len())];
            let line = before.matches('\n').count() + 1;
            let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            (Some(line), Some(col))
        };
        TaskFileError {
            file: self.file.clone(),
            line,
            col,
            key: key.into(),
            what: what.into(),
        }
    }
}

/// Parses a task file's text into its records; syntax errors and unknown keys name their
/// line and key.
pub fn parse(text: &str, file: &str) -> Result<format::TaskFile, TaskFileError> {
    parse_toml(text, file)
}

/// Parses any TOML file `file` (a task file, an eval spec) into `T`: a syntax error, an
/// unknown, missing or duplicate key and a value of the wrong type name the file, the line,
/// the column and the key (`spec.toml:3:14: key 'seeds': unclosed array, expected `]``).
pub fn parse_toml<T: serde::de::DeserializeOwned>(
    text: &str,
    file: &str,
) -> Result<T, TaskFileError> {
    toml::from_str(text).map_err(|e| {
        let src = Source {
            file: file.into(),
            text: text.into(),
            dir: PathBuf::new(),
        };
        let span = e.span().unwrap_or(0..0);
        let what = e.message().trim().to_string();
        // Messages about a key (unknown, missing, duplicate) name it already.
        let names_key = what.contains(" field `") || what.contains(" key `");
        let key = (!names_key)
            .then(|| key_before(text, span.start))
            .flatten()
            .map(|k| format!("key '{k}'"))
            .unwrap_or_default();
        src.err(span, key, what)
    })
}

/// The key whose value starts at byte `at` (the word before the last `=` on its line before
/// it), for naming the key of a value of the wrong type.
fn key_before(text: &str, at: usize) -> Option<&str> {
    let before = text.get(..at)?;
    let line = &before[before.rfind('\n').map_or(0, |i| i + 1)..];
    let (head, _) = line.rsplit_once('=')?;
    let word = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
    let head = head.trim_end();
    let key = &head[head.rfind(|c: char| !word(c)).map_or(0, |i| i + 1)..];
    (!key.is_empty()).then_some(key)
}

// Folders beyond a task file's own that its assets may be read from: those given to
// `allow_assets_under`.
static ALLOWED: LazyLock<Mutex<Vec<PathBuf>>> = LazyLock::new(|| Mutex::new(Vec::new()));

/// The environment variable listing folders (separated as `PATH` is) from which any task
/// file may read assets, besides its own folder and below.
pub const ALLOW_ASSETS_VAR: &str = "DEXFORGE_ALLOW_ASSETS";

/// Lets every task file loaded from now on in this process read assets from `dir` and below,
/// besides its own folder (`dexforge --allow-assets DIR`). Errors when `dir` cannot be
/// resolved.
pub fn allow_assets_under(dir: &Path) -> Result<(), EnvError> {
    let d = std::fs::canonicalize(dir).map_err(|e| EnvError::io(dir, e))?;
    let mut allowed = ALLOWED.lock().unwrap_or_else(|p| p.into_inner());
    if !allowed.contains(&d) {
        allowed.push(d);
    }
    Ok(())
}

/// The folders a task file in `dir` reads assets from: `dir`, those of
/// [`allow_assets_under`] and those of [`ALLOW_ASSETS_VAR`], each resolved (links and `..`
/// followed).
fn asset_roots(dir: &Path) -> Vec<PathBuf> {
    let mut roots = vec![std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf())];
    roots.extend(
        ALLOWED
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .iter()
            .cloned(),
    );
    if let Some(v) = std::env::var_os(ALLOW_ASSETS_VAR) {
        roots.extend(std::env::split_paths(&v).filter_map(|d| std::fs::canonicalize(d).ok()));
    }
    roots
}

impl Source {
    /// The file an asset path of the task file names (`rel`, relative to the file's folder),
    /// confined to that folder and below, or to a folder allowed by [`allow_assets_under`]
    /// or [`ALLOW_ASSETS_VAR`]: an absolute path, `..` or a link leading elsewhere is refused
    /// before anything is read, in the same words whether or not the file exists.
    pub(crate) fn asset_path(
        &self,
        rel: &toml::Spanned<String>,
        key: &str,
    ) -> Result<PathBuf, TaskFileError> {
        let joined = self.dir.join(rel.get_ref());
        let roots = asset_roots(&self.dir);
        let within = |p: &Path| roots.iter().any(|r| p.starts_with(r));
        let real = std::fs::canonicalize(&joined);
        let inside = match &real {
            Ok(p) => within(p),
            // A missing file is judged by its folder, so that a refusal does not tell whether
            // a file elsewhere exists.
            Err(_) => joined
                .parent()
                .and_then(|d| std::fs::canonicalize(d).ok())
                .is_some_and(|d| within(&d)),
        };
        if !inside {
            return Err(self.err(
                rel.span(),
                key,
                format!(
                    "'{}' is not a file of the task file's folder {} or below: a task file \
                     reads files only from there; allow another folder with \
                     `dexforge --allow-assets DIR` or {ALLOW_ASSETS_VAR}=DIR",
                    rel.get_ref(),
                    roots[0].display()
                ),
            ));
        }
        real.map_err(|e| self.err(rel.span(), key, format!("{}: {e}", joined.display())))
    }
}

/// Shared by the scene builder and the binder of one file.
pub(crate) type Plan = Arc<(Source, format::TaskFile)>;
