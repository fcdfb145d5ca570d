//! Process allocator tuning for tensor workloads.
//!
//! burn-flex allocates a fresh buffer for most op outputs. With glibc's defaults, multi-MiB
//! buffers (a 1024×1024 `f32` activation is 4 MiB) are returned to the OS when freed and
//! page-faulted back in on the next allocation; on this project's VMs that costs ~5 ms per
//! 4 MiB buffer (a `[1024, 4] · [4, 1024]` matmul took 7 ms instead of 0.3 ms). Keeping freed
//! memory in the heap removes that: the SAC update at the paper config ran 6–15% faster
//! (mean 11%) in alternating side-by-side runs. Small networks (256-wide) are unaffected.

/// Makes glibc's malloc keep freed memory for reuse: serve blocks up to 32 MiB from the heap
/// (`M_MMAP_THRESHOLD`), never trim the heap (`M_TRIM_THRESHOLD = −1`), and serve every thread
/// from that one heap (`M_ARENA_MAX = 1`). Threads other than the main one otherwise get their own
/// arenas, made of 64 MiB heaps that glibc unmaps as soon as one empties, whatever the trim
/// threshold: the SAC `paper` update run on a pool worker (docs/determinism.md §Threads) took
/// 288,000 page faults in 10 updates instead of 23,000, and 12–18% longer. The process's resident
/// memory stays at its peak instead of shrinking. Results are unaffected.
///
/// Process-global, so it is for binaries (`omrl`, examples) to call once at start-up; returns
/// whether the setting was applied (only on glibc Linux; elsewhere a no-op returning `false`).
pub fn retain_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: `mallopt` only changes allocator parameters; it is safe to call at any time.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, -1) == 1
                && libc::mallopt(libc::M_ARENA_MAX, 1) == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    #[test]
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    fn applies_on_glibc() {
        assert!(super::retain_freed_memory());
    }
}
