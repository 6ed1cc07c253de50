//! dexforge's file input and output, shared by every crate that reads or writes a user's files.
//!
//! - **Reads are bounded.** Each format has a [`Limit`] (an MJCF file [`MJCF`], a mesh
//!   [`MESH`], a task file [`TASK_FILE`], ...). [`read`] and [`read_to_string`] refuse a file
//!   past its limit before holding it: a regular file by its size, anything else (a pipe, a
//!   `/proc` file) by reading at most the limit and one byte more through [`std::io::Read::take`].
//!   A character or block device (a link to `/dev/zero` or `/dev/urandom`) is no file of any
//!   format and is refused before a byte is read. The error says which limit was hit; the
//!   caller names the file.
//! - **Writes are whole or absent.** An [`Output`] stages every file as a temporary file in its
//!   final folder (written, flushed and synced, so a full disk is seen as an error there), and
//!   [`Output::commit`] renames them into place only once all are written. Dropped before
//!   that, or on any error, it removes its temporary files and every folder it created, so a
//!   failed command leaves what was there before and nothing else. [`write`] is the one-file
//!   case.

use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};

/// The most bytes a reader takes from one file of a format, and how the format is called in
/// the error that refuses a larger one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limit {
    /// The format, as an error names it (`an MJCF file`).
    pub what: &'static str,
    /// The most bytes read.
    pub bytes: u64,
}

const MIB: u64 = 1 << 20;

/// An MJCF model file, or a file it includes.
pub const MJCF: Limit = Limit {
    what: "an MJCF file",
    bytes: 64 * MIB,
};
/// A mesh (STL, OBJ) or another asset file a model names (texture, height field).
pub const MESH: Limit = Limit {
    what: "a mesh or asset file",
    bytes: 512 * MIB,
};
/// A URDF robot description.
pub const URDF: Limit = Limit {
    what: "a URDF file",
    bytes: 64 * MIB,
};
/// A task file (TOML).
pub const TASK_FILE: Limit = Limit {
    what: "a task file",
    bytes: 4 * MIB,
};
/// An evaluation spec (TOML).
pub const EVAL_SPEC: Limit = Limit {
    what: "an eval spec",
    bytes: 4 * MIB,
};
/// A retargeting config (YAML).
pub const RETARGET_CONFIG: Limit = Limit {
    what: "a retargeting config",
    bytes: 4 * MIB,
};
/// A keypoint file (NumPy, CSV, JSON) or a glove recording (BVH, Rokoko JSON).
pub const KEYPOINTS: Limit = Limit {
    what: "a keypoint or glove file",
    bytes: 1024 * MIB,
};
/// A demonstration or trajectory file (a DAPG pickle, a demonstration JSON, a joint
/// trajectory `.npy`).
pub const DEMO: Limit = Limit {
    what: "a demonstration or trajectory file",
    bytes: 1024 * MIB,
};
/// A checkpoint of weights (safetensors, a PyTorch state dict, a DAPG policy pickle).
pub const CHECKPOINT: Limit = Limit {
    what: "a checkpoint",
    bytes: 8192 * MIB,
};
/// A chunk of a zarr store.
pub const CHUNK: Limit = Limit {
    what: "a stored chunk",
    bytes: 2048 * MIB,
};
/// A metadata file of JSON or TOML that dexforge writes beside its data (`.zarray`,
/// `.zattrs`, `config.json`, an evaluation's log and results).
pub const METADATA: Limit = Limit {
    what: "a metadata file",
    bytes: 256 * MIB,
};

impl Limit {
    fn exceeded(&self, seen: &str) -> io::Error {
        io::Error::new(
            io::ErrorKind::FileTooLarge,
            format!(
                "{seen}: past the limit of {} on {}; refused",
                size(self.bytes),
                self.what
            ),
        )
    }
}

/// `n` bytes in words (`64 MiB`, `4 GiB`, `100 bytes`).
fn size(n: u64) -> String {
    if n >= 1 << 30 && n % (1 << 30) == 0 {
        format!("{} GiB", n >> 30)
    } else if n >= MIB && n % MIB == 0 {
        format!("{} MiB", n >> 20)
    } else {
        format!("{n} bytes")
    }
}

/// Opens `path` for a read bounded by `limit`: refuses a device, and a regular file larger
/// than the limit, before reading (for a reader of its own, such as a zarr store's, that
/// reads a file it knows the size of).
pub fn open(path: &Path, limit: Limit) -> io::Result<std::fs::File> {
    use std::os::unix::fs::FileTypeExt;
    let f = std::fs::File::open(path)?;
    let meta = f.metadata()?;
    let kind = meta.file_type();
    if kind.is_char_device() || kind.is_block_device() {
        let dev = if kind.is_char_device() {
            "character"
        } else {
            "block"
        };
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!(
                "a {dev} device, not a file: refused (a device is read without end; {} is read \
                 whole, at most {})",
                limit.what,
                size(limit.bytes)
            ),
        ));
    }
    if kind.is_file() && meta.len() > limit.bytes {
        return Err(limit.exceeded(&format!("{} bytes", meta.len())));
    }
    Ok(f)
}

/// Reads all of `from`, at most `limit.bytes`: more is an error naming the limit (after
/// reading `limit.bytes + 1` bytes at most).
pub fn read_from(from: impl Read, limit: Limit) -> io::Result<Vec<u8>> {
    let mut out = Vec::new();
    from.take(limit.bytes.saturating_add(1))
        .read_to_end(&mut out)?;
    if out.len() as u64 > limit.bytes {
        return Err(limit.exceeded("more bytes"));
    }
    Ok(out)
}

/// The bytes of the file at `path`, refused past `limit` (see the crate's documentation).
pub fn read(path: impl AsRef<Path>, limit: Limit) -> io::Result<Vec<u8>> {
    read_from(open(path.as_ref(), limit)?, limit)
}

/// The text of the file at `path` (UTF-8), refused past `limit`.
pub fn read_to_string(path: impl AsRef<Path>, limit: Limit) -> io::Result<String> {
    String::from_utf8(read(path, limit)?).map_err(|_| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            "stream did not contain valid UTF-8",
        )
    })
}

/// A reader of the file at `path` that fails once it has given `limit.bytes` bytes and finds
/// more (a device, or a regular file past the limit, is refused at once), for a file too large
/// to hold (a checkpoint hashed as it is read).
pub fn reader(path: impl AsRef<Path>, limit: Limit) -> io::Result<impl Read> {
    Ok(Capped {
        inner: open(path.as_ref(), limit)?,
        left: limit.bytes,
        limit,
        over: false,
    })
}

struct Capped<R> {
    inner: R,
    left: u64,
    limit: Limit,
    /// A byte past the limit was seen.
    over: bool,
}

impl<R: Read> Read for Capped<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if buf.is_empty() {
            return Ok(0);
        }
        // One byte past what is left shows whether the file goes on past the limit.
        let want = buf
            .len()
            .min(usize::try_from(self.left + 1).unwrap_or(usize::MAX));
        if self.over {
            return Err(self.limit.exceeded("more bytes"));
        }
        let n = self.inner.read(&mut buf[..want])?;
        if n as u64 > self.left {
            // The bytes within the limit are given; the next read is the error.
            self.over = true;
            let kept = self.left as usize;
            self.left = 0;
            return if kept == 0 {
                Err(self.limit.exceeded("more bytes"))
            } else {
                Ok(kept)
            };
        }
        self.left -= n as u64;
        Ok(n)
    }
}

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

#[cfg(test)]
mod tests;
