//! Where the products' parallel loops start (docs/determinism.md §Threads).
//!
//! A product large enough to split ([`crate::gemm`]) hands its row blocks to the current rayon
//! pool. Called from a thread outside any pool, every such call injects a job, wakes a sleeping
//! worker and parks the caller until the workers finish: a round trip through the scheduler per
//! product, which dominates small products. Called from one of the pool's workers, the caller
//! takes part in the work and the others steal from it. [`adopt_main_thread`] makes a program's
//! main thread such a worker; [`run_workers`] runs concurrent jobs, each on a pool of its own.
//! Measured on a 2-core EPYC: the SAC `fast` update (256-wide, batch 256) at 5.4–5.6 ms against
//! 6.0 ms from outside the pool, two alternating runs. Results are unaffected: no product depends
//! on which thread computes which rows.

/// Makes the calling thread worker 0 of rayon's global pool (of rayon's default size:
/// `RAYON_NUM_THREADS`, else the cores), so that the parallel loops it starts run from a pool
/// thread while it keeps doing the serial work and the allocating itself (docs/determinism.md
/// §Threads says why the main thread should). For a program's main thread, once, before anything
/// uses rayon; returns `false` (and changes nothing) if the global pool already exists.
pub fn adopt_main_thread() -> bool {
    rayon::ThreadPoolBuilder::new().use_current_thread().build_global().is_ok()
}

/// Runs `f` on a worker of a new rayon pool of `threads` threads (the caller waits), so that the
/// parallel loops inside `f` start from a pool thread: for concurrent jobs, each on its own pool.
/// If the pool cannot be built (the system refuses threads) `f` runs on the calling thread
/// instead, with the same result.
fn run_on_pool<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    match rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build() {
        Ok(pool) => pool.install(f),
        Err(_) => f(),
    }
}

/// Runs `job` on `workers` threads at once, until each returns (a job loop takes its work from
/// a shared queue). One worker runs on the calling thread (for `omrl`, the main thread that
/// [`adopt_main_thread`] made a pool worker); several each run on a pool of their own
/// ([`run_on_pool`]) with their share of the current pool's threads ([`threads_per_job`]).
pub fn run_workers(workers: usize, job: impl Fn() + Sync) {
    if workers <= 1 {
        job();
        return;
    }
    let threads = threads_per_job(rayon::current_num_threads(), workers);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| run_on_pool(threads, &job));
        }
    });
}

/// The threads each of `jobs` concurrent jobs gets when they share `total`: at least one each.
fn threads_per_job(total: usize, jobs: usize) -> usize {
    (total / jobs.max(1)).max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_job_runs_on_a_worker_of_a_pool_of_the_asked_size() {
        let (index, size) = run_on_pool(3, || (rayon::current_thread_index(), rayon::current_num_threads()));
        assert!(index.is_some(), "the closure runs on a pool worker");
        assert_eq!(size, 3);
        assert_eq!(rayon::current_thread_index(), None, "the caller is not a worker");
    }

    #[test]
    fn every_worker_runs_the_job_once() {
        for workers in [1, 3] {
            let runs = std::sync::atomic::AtomicUsize::new(0);
            run_workers(workers, || {
                runs.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            });
            assert_eq!(runs.into_inner(), workers);
        }
    }

    #[test]
    fn jobs_share_the_threads_and_each_gets_one_at_least() {
        assert_eq!(threads_per_job(16, 3), 5);
        assert_eq!(threads_per_job(2, 2), 1);
        assert_eq!(threads_per_job(2, 5), 1);
        assert_eq!(threads_per_job(8, 0), 8);
    }
}
