//! The allocator setting that training on the CPU needs.

/// Asks glibc's `malloc` to keep the memory it is given back, for the rest of the process:
/// blocks up to 32 MiB come from its heap instead of fresh `mmap`s, and freed memory stays
/// mapped (up to 1 GiB at the heap's top) instead of going back to the kernel.
///
/// A training step of the DiT allocates and frees the same few hundred megabytes of
/// activations and gradients every step. With glibc's defaults most of them were mapped and
/// unmapped each time, and faulting the pages back in took about a fifth of the step
/// (BENCHMARKS.md, "DiT training step"). The cost is that the process keeps its peak heap.
/// Idempotent; does nothing on other C libraries.
pub fn retain_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            // glibc's largest allowed mmap threshold on 64-bit systems.
            const MMAP_THRESHOLD: libc::c_int = 32 << 20;
            const TRIM_THRESHOLD: libc::c_int = 1 << 30;
            // SAFETY: mallopt only changes malloc's tuning parameters; any value is accepted
            // or refused (returning 0), never undefined.
            unsafe {
                libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD);
                libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD);
            }
        });
    }
}
