//! One writer per directory (docs/robustness.md §Writers): `omrl collect` holds an advisory lock
//! (flock) on its store and `omrl train` / `omrl eval` / `omrl shift` on their run directory, so a second writer
//! is refused with the holder's pid instead of both writing and one's work being lost. The lock
//! file is removed when the lock is released; a stale one left by a killed process holds no
//! lock (the kernel drops it with the process) and is taken over.

use std::fs::{self, File, OpenOptions, TryLockError};
use std::io::{self, Read, Seek, Write};
use std::path::{Path, PathBuf};

/// The lock file's name inside the locked directory.
pub const LOCK_FILE: &str = ".omrl.lock";

/// A held lock on a directory; released (and its file removed) when dropped.
#[derive(Debug)]
pub struct DirLock {
    file: File,
    path: PathBuf,
}

/// Whether `file` is still the one at `path` (another process may have removed and recreated
/// the lock file between our open and our lock).
fn still_linked(file: &File, path: &Path) -> io::Result<bool> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        let (ours, now) = (file.metadata()?, fs::metadata(path));
        Ok(now.is_ok_and(|m| m.ino() == ours.ino() && m.dev() == ours.dev()))
    }
    #[cfg(not(unix))]
    {
        let _ = (file, path);
        Ok(true)
    }
}

impl DirLock {
    /// Locks the existing directory `dir` for writing `what` (e.g. "the dataset store"), or
    /// says which process holds it.
    pub fn acquire(dir: &Path, what: &str) -> io::Result<Self> {
        let path = dir.join(LOCK_FILE);
        loop {
            let mut file =
                OpenOptions::new().read(true).write(true).create(true).truncate(false).open(&path)?;
            match file.try_lock() {
                Ok(()) => {}
                Err(TryLockError::WouldBlock) => {
                    let mut holder = String::new();
                    let _ = file.read_to_string(&mut holder);
                    let holder = holder.trim();
                    let pid =
                        if holder.is_empty() { "unknown pid".to_owned() } else { format!("pid {holder}") };
                    return Err(io::Error::new(
                        io::ErrorKind::WouldBlock,
                        format!(
                            "{what} is being written by another omrl process ({pid}, lock {}); wait for it \
                             to finish or stop it",
                            path.display()
                        ),
                    ));
                }
                Err(TryLockError::Error(e)) => return Err(e),
            }
            if !still_linked(&file, &path)? {
                continue;
            }
            file.set_len(0)?;
            file.rewind()?;
            writeln!(file, "{}", std::process::id())?;
            return Ok(Self { file, path });
        }
    }
}

impl Drop for DirLock {
    fn drop(&mut self) {
        // Remove the file while still holding the lock, so no one can lock it and lose it.
        let _ = fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// Whether a directory entry is one of omrl's own bookkeeping files (the lock, a temp file of an
/// interrupted atomic write), which do not make a directory "not empty".
pub fn is_bookkeeping(name: &str) -> bool {
    name == LOCK_FILE || (name.starts_with('.') && name.ends_with(".tmp"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_writer_is_refused_with_the_holders_pid_and_the_file_goes_with_the_lock() {
        let dir = tempfile::tempdir().unwrap();
        let held = DirLock::acquire(dir.path(), "the store").unwrap();
        let e = DirLock::acquire(dir.path(), "the store").unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::WouldBlock);
        let msg = e.to_string();
        assert!(msg.contains("the store") && msg.contains(&format!("pid {}", std::process::id())), "{msg}");
        drop(held);
        assert!(!dir.path().join(LOCK_FILE).exists());
        // A stale file of a killed holder locks nothing.
        fs::write(dir.path().join(LOCK_FILE), "999999\n").unwrap();
        let again = DirLock::acquire(dir.path(), "the store").unwrap();
        let text = fs::read_to_string(dir.path().join(LOCK_FILE)).unwrap();
        assert_eq!(text.trim(), std::process::id().to_string());
        drop(again);
        assert!(is_bookkeeping(LOCK_FILE) && is_bookkeeping(".a.json.12.tmp") && !is_bookkeeping("a.json"));
    }
}
