//! The machine's free memory, so that a size too large for it (a batch's environment count,
//! an image) is refused up front with a clear error instead of the process being killed by
//! the kernel part-way.

use crate::EnvError;

/// Bytes of memory the kernel reports as available (`MemAvailable` of `/proc/meminfo`), when
/// it says.
pub fn available() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

/// Refuses `what` when it needs more than `bytes` of the memory available now (nothing is
/// refused where the kernel does not say).
pub(crate) fn check(what: &str, bytes: u64) -> Result<(), EnvError> {
    match available() {
        Some(free) if bytes > free => Err(EnvError::OutOfMemory {
            what: what.to_string(),
            needed: bytes,
            available: free,
        }),
        _ => Ok(()),
    }
}
