//! Exclusive lock files that name their holder: the store's lock for appends, and the lock an
//! evaluation holds on its output folder.
//!
//! The lock is the operating system's advisory lock on the open file (released when the
//! file is closed, so also when its process dies: a lock file left by a dead process is
//! taken over as it is); the file's text says who holds it (process id, host and command
//! line), for the message of a writer that is refused.

use std::fs::File;
use std::io::{Read, Seek, Write};
use std::path::Path;
use std::time::{Duration, Instant};

/// Why a lock was not taken.
#[derive(Debug)]
pub enum LockError {
    /// Another process holds it (what its lock file says; "another process" when empty).
    Busy(String),
    /// The lock file could not be opened, locked or written.
    Io(std::io::Error),
}

/// This process, as lock files name it: `process PID on HOST (command line)`.
pub fn holder() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "an unknown host".into());
    let args = std::env::args().collect::<Vec<_>>().join(" ");
    format!("process {} on {host} ({args})", std::process::id())
}

/// Takes the exclusive lock of the file at `path` (created when missing), waiting up to
/// `wait` for another holder to let go; the lock is held until the returned file is dropped.
pub fn take(path: &Path, wait: Duration) -> Result<File, LockError> {
    let mut f = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .map_err(LockError::Io)?;
    let since = Instant::now();
    let mut tried = fs4::FileExt::try_lock(&f);
    while matches!(tried, Err(fs4::TryLockError::WouldBlock)) && since.elapsed() < wait {
        std::thread::sleep(Duration::from_millis(20));
        tried = fs4::FileExt::try_lock(&f);
    }
    match tried {
        Ok(()) => {
            f.set_len(0)
                .and_then(|()| f.rewind())
                .and_then(|()| f.write_all(holder().as_bytes()))
                .map_err(LockError::Io)?;
            Ok(f)
        }
        Err(fs4::TryLockError::WouldBlock) => {
            let mut text = String::new();
            let _ = f.read_to_string(&mut text);
            let text = text.trim();
            Err(LockError::Busy(if text.is_empty() {
                "another process".into()
            } else {
                text.into()
            }))
        }
        Err(fs4::TryLockError::Error(e)) => Err(LockError::Io(e)),
    }
}
