//! Process allocator tuning for tensor workloads.
//!
//! burn-flex allocates a fresh buffer for most op outputs. With glibc's defaults, multi-MiB
//! buffers (a 1024×1024 `f32` activation is 4 MiB) are returned to the OS when freed and
//! page-faulted back in on the next allocation; on this project's VMs that costs ~5 ms per
//! 4 MiB buffer (a `[1024, 4] · [4, 1024]` matmul took 7 ms instead of 0.3 ms). Keeping freed
//! memory in the heap removes that: the SAC update at the paper config ran 6–15% faster
//! (mean 11%) in alternating side-by-side runs. Small networks (256-wide) are unaffected.

/// Makes glibc's malloc keep freed memory for reuse: serve blocks up to 32 MiB from the heap
/// (`M_MMAP_THRESHOLD`) and never trim the heap (`M_TRIM_THRESHOLD = −1`). The process's resident
/// memory then stays at its peak instead of shrinking. Results are unaffected.
///
/// This holds for the main thread's heap. Other threads get arenas of 64 MiB heaps that glibc
/// unmaps as soon as one empties, whatever the trim threshold: the SAC `paper` update run on a
/// pool worker took 288,000 page faults in 10 updates instead of 23,000, and 12–18% longer. One
/// arena for all threads (`M_ARENA_MAX = 1`) cures that but serialises small allocations: two
/// concurrent `ci` collections took 2.2 s instead of 1.25. So the work of a single run stays on
/// the main thread (docs/determinism.md §Threads).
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
