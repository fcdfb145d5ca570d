//! Stopping cleanly on a signal (docs/robustness.md §Interruption). While a resumable loop runs
//! (training, collection), the first SIGTERM (what Slurm sends on preemption, `scancel` and the
//! time limit, `KillWait` seconds before SIGKILL) or SIGINT (Ctrl-C) does not kill the process: it
//! sets a flag that the loop reads at its next step boundary, where training writes a checkpoint
//! and collection drops the tasks in flight, and the command then fails saying how to continue.
//! The same command (`--resume` for `omrl train`) goes on with the same bits. A second signal,
//! or a signal while no such loop runs, has its default effect: the process ends at once.

use std::io;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, Once};

use signal_hook::consts::{SIGINT, SIGTERM};

/// Set by the first signal caught while a loop is catching.
static REQUESTED: AtomicBool = AtomicBool::new(false);
/// Whether a signal now has its default effect: no loop is catching, or one was already caught.
static TERMINATE: AtomicBool = AtomicBool::new(true);
/// How many loops are catching.
static CATCHING: Mutex<usize> = Mutex::new(0);
static INSTALL: Once = Once::new();

/// A loop that stops cleanly on a signal, for as long as this value lives ([`catch`]).
#[derive(Debug)]
pub struct Catching(());

/// Starts catching SIGTERM and SIGINT for the caller's loop; the signals' default effect
/// returns when every [`Catching`] is dropped. Nested and concurrent loops (the runs of
/// `omrl reproduce --jobs N`) share one flag: one signal stops them all.
pub fn catch() -> io::Result<Catching> {
    let mut install_error = None;
    INSTALL.call_once(|| {
        for signal in [SIGTERM, SIGINT] {
            // SAFETY: the action only loads and stores atomics and, on a second signal, runs
            // signal-hook's emulation of the default action, which is async-signal-safe.
            let registered = unsafe {
                signal_hook::low_level::register(signal, move || {
                    if TERMINATE.load(Ordering::SeqCst) {
                        let _ = signal_hook::low_level::emulate_default_handler(signal);
                    }
                    REQUESTED.store(true, Ordering::SeqCst);
                    TERMINATE.store(true, Ordering::SeqCst);
                })
            };
            if let Err(e) = registered {
                install_error = Some(e);
            }
        }
    });
    if let Some(e) = install_error {
        return Err(e);
    }
    let mut n = CATCHING.lock().unwrap_or_else(|e| e.into_inner());
    *n += 1;
    TERMINATE.store(REQUESTED.load(Ordering::SeqCst), Ordering::SeqCst);
    Ok(Catching(()))
}

impl Drop for Catching {
    fn drop(&mut self) {
        let mut n = CATCHING.lock().unwrap_or_else(|e| e.into_inner());
        *n -= 1;
        if *n == 0 {
            TERMINATE.store(true, Ordering::SeqCst);
        }
    }
}

/// Whether a signal asked the catching loops to stop.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_is_requested_without_a_signal() {
        // Raising a signal here would stop every other test of this binary that trains; the
        // signal path is tested on the `omrl` binary (tests/tests/cli.rs).
        let outer = catch().unwrap();
        let inner = catch().unwrap();
        assert!(!requested());
        drop(inner);
        assert!(!requested() && !TERMINATE.load(Ordering::SeqCst));
        drop(outer);
        assert!(!requested());
    }
}
