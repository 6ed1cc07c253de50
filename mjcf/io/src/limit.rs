//! Bounded reads: a [`Limit`] per format, and the readers that refuse a file past it.

use std::io::{self, Read};
use std::path::Path;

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

pub(crate) struct Capped<R> {
    pub(crate) inner: R,
    pub(crate) left: u64,
    pub(crate) limit: Limit,
    /// A byte past the limit was seen.
    pub(crate) over: bool,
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
