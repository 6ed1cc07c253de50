//! Writes that appear whole or not at all: [`Output`], [`write`] and their [`WriteError`].

use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// A failed write: the file (or folder) and what the operating system said.
#[derive(Debug)]
pub struct WriteError {
    /// The file or folder the write was for (its final name, not the temporary one).
    pub path: PathBuf,
    /// The cause.
    pub source: io::Error,
}

impl std::fmt::Display for WriteError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.source)
    }
}

impl std::error::Error for WriteError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.source)
    }
}

/// Files written together, that appear together or not at all (see the crate's
/// documentation). Nothing is visible under a final name before [`Output::commit`].
#[derive(Debug, Default)]
pub struct Output {
    /// (temporary file, final name), in the order staged.
    staged: Vec<(PathBuf, PathBuf)>,
    /// Folders this output created, outermost first.
    created: Vec<PathBuf>,
    committed: bool,
}

impl Output {
    /// An output with nothing staged.
    pub fn new() -> Output {
        Output::default()
    }

    /// Creates `dir` and its missing parents, remembering those it created so that a failed
    /// output removes them.
    pub fn create_dir_all(&mut self, dir: &Path) -> Result<(), WriteError> {
        let mut missing = Vec::new();
        let mut d = Some(dir);
        while let Some(p) = d.filter(|p| !p.as_os_str().is_empty() && !p.is_dir()) {
            missing.push(p.to_path_buf());
            d = p.parent();
        }
        for p in missing.into_iter().rev() {
            match std::fs::create_dir(&p) {
                Ok(()) => self.created.push(p),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists && p.is_dir() => {}
                Err(source) => return Err(WriteError { path: p, source }),
            }
        }
        Ok(())
    }

    /// Writes `bytes` to a temporary file beside `path` (its folder created as
    /// [`Output::create_dir_all`] does), flushed and synced to the disk; `path` itself is
    /// written by [`Output::commit`].
    pub fn stage(&mut self, path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
        let fail = |source| WriteError {
            path: path.to_path_buf(),
            source,
        };
        if let Some(dir) = path.parent() {
            self.create_dir_all(dir)?;
        }
        let name = path
            .file_name()
            .ok_or_else(|| fail(io::Error::new(io::ErrorKind::InvalidInput, "names no file")))?;
        let tmp = path.with_file_name(format!(
            ".{}.partial-{}-{}",
            name.to_string_lossy(),
            std::process::id(),
            self.staged.len()
        ));
        // Remembered before it is written, so that a failed write is removed too.
        self.staged.push((tmp.clone(), path.to_path_buf()));
        let mut f = std::fs::File::create(&tmp).map_err(fail)?;
        f.write_all(bytes)
            .and_then(|()| f.flush())
            .and_then(|()| f.sync_all())
            .map_err(fail)
    }

    /// Renames every staged file to its final name, in the order staged. A rename that fails
    /// is an error naming that file; those not yet renamed are removed.
    pub fn commit(mut self) -> Result<(), WriteError> {
        let staged = std::mem::take(&mut self.staged);
        let mut rest = staged.into_iter();
        for (tmp, path) in rest.by_ref() {
            if let Err(source) = std::fs::rename(&tmp, &path) {
                let _ = std::fs::remove_file(&tmp);
                self.staged = rest.collect();
                return Err(WriteError { path, source });
            }
        }
        self.committed = true;
        Ok(())
    }
}

impl Drop for Output {
    fn drop(&mut self) {
        for (tmp, _) in &self.staged {
            let _ = std::fs::remove_file(tmp);
        }
        if !self.committed {
            // Innermost first; a folder that something else wrote into meanwhile stays.
            for d in self.created.iter().rev() {
                let _ = std::fs::remove_dir(d);
            }
        }
    }
}

/// Writes `bytes` to `path` whole or not at all: staged beside it, synced, then renamed over
/// it (an existing file is replaced only once the new one is written).
pub fn write(path: impl AsRef<Path>, bytes: impl AsRef<[u8]>) -> Result<(), WriteError> {
    let mut out = Output::new();
    out.stage(path.as_ref(), bytes.as_ref())?;
    out.commit()
}
