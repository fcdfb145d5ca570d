//! The offline dataset store: one directory with `manifest.json` and one safetensors file per
//! task (issue 2). Every write is atomic; every read is verified against the manifest's sha256
//! and the family's dimensions, and every problem is reported naming the file.

mod error;
mod manifest;
pub mod npz;
mod task_data;

use std::fs;
use std::path::{Path, PathBuf};

use omrl_sim::TaskFamily;

pub use error::{Problem, StoreError};
pub use manifest::{FileEntry, Generator, Manifest, SCHEMA_VERSION, sha256_hex, task_file_name};
pub use task_data::{CheckpointSummary, Column, ColumnKind, TaskData, TaskFileMeta};

use crate::atomic::write_atomic;
use crate::bounded::{self, MAX_TEXT_BYTES};
use crate::lock::{DirLock, LOCK_FILE, is_bookkeeping};

/// The manifest file name inside a store directory.
pub const MANIFEST: &str = "manifest.json";

/// The largest task file a store may hold: eight times a paper-profile Humanoid task's.
pub const MAX_TASK_FILE_BYTES: u64 = 4 << 30;

/// A store opened for reading.
#[derive(Debug, Clone)]
pub struct Store {
    dir: PathBuf,
    manifest: Manifest,
}

fn read_manifest(dir: &Path) -> Result<Manifest, StoreError> {
    let path = dir.join(MANIFEST);
    let bytes = bounded::read_inside(dir, &path, MAX_TEXT_BYTES).map_err(|e| StoreError::io(&path, e))?;
    let text =
        String::from_utf8(bytes).map_err(|e| StoreError::malformed(&path, format!("not UTF-8: {e}")))?;
    Manifest::parse(&text, &path)
}

impl Store {
    /// Opens the store in `dir`, validating the manifest.
    pub fn open(dir: impl AsRef<Path>) -> Result<Self, StoreError> {
        let dir = dir.as_ref().to_path_buf();
        let manifest = read_manifest(&dir)?;
        Ok(Self { dir, manifest })
    }

    /// The store's manifest.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// The store directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Tasks with a finished file, ascending.
    pub fn tasks(&self) -> Vec<usize> {
        self.manifest.files.iter().map(|f| f.task).collect()
    }

    /// Loads task `task`, verifying checksum, size, dimensions and metadata.
    pub fn load_task(&self, task: usize) -> Result<TaskData, StoreError> {
        let m = &self.manifest;
        let entry = m.file(task).ok_or_else(|| {
            StoreError::mismatch(self.dir.join(MANIFEST), format!("the store has no data for task {task}"))
        })?;
        load_entry(&self.dir, m, entry)
    }

    /// Loads every finished task (verifying each); the first problem is returned.
    pub fn verify(&self) -> Result<Vec<(usize, TaskData)>, StoreError> {
        self.tasks().into_iter().map(|t| Ok((t, self.load_task(t)?))).collect()
    }
}

fn load_entry(dir: &Path, m: &Manifest, entry: &FileEntry) -> Result<TaskData, StoreError> {
    let path = dir.join(&entry.file);
    let bytes = bounded::read_inside(dir, &path, entry.bytes.min(MAX_TASK_FILE_BYTES))
        .map_err(|e| StoreError::io(&path, e))?;
    if bytes.len() as u64 != entry.bytes {
        return Err(StoreError::mismatch(
            &path,
            format!(
                "the file has {} bytes but the manifest records {} (truncated or replaced)",
                bytes.len(),
                entry.bytes
            ),
        ));
    }
    let found = sha256_hex(&bytes);
    if found != entry.sha256 {
        return Err(StoreError::new(&path, Problem::Checksum { expected: entry.sha256.clone(), found }));
    }
    let (data, meta) = TaskData::from_safetensors(&bytes, &path, m.obs_dim, m.action_dim, m.sparse)?;
    let expect = TaskFileMeta {
        schema_version: SCHEMA_VERSION,
        family: m.family.clone(),
        task: entry.task,
        generator_sha256: m.generator.fingerprint(),
    };
    if meta != expect {
        return Err(StoreError::mismatch(
            &path,
            format!("file metadata {meta:?} does not match the manifest ({expect:?})"),
        ));
    }
    if data.len() != entry.transitions || data.num_episodes() != entry.episodes {
        return Err(StoreError::mismatch(&path, "transition or episode count differs from the manifest"));
    }
    Ok(data)
}

/// A store being written (or resumed). Finished tasks are recorded in the manifest, which is
/// rewritten atomically after each task, so an interrupted collection keeps every finished task.
#[derive(Debug)]
pub struct StoreWriter {
    dir: PathBuf,
    manifest: Manifest,
    _lock: DirLock,
}

impl StoreWriter {
    /// Creates `dir` for `family` made by `generator`, or resumes it if it already holds a store
    /// of the same family, seed and collection config. The profile's *name* is provenance only:
    /// two profiles with the same collection settings (say `fast` and a longer-training copy of
    /// it) make the same bytes, so either resumes the other's store, which keeps its first name.
    /// Another family, seed or config is an error (the data would mix two runs), and so is a
    /// non-empty directory that holds no store (its files would be overwritten). The writer
    /// holds the store's lock until it is dropped, so a second writer is refused
    /// (docs/robustness.md §Writers). Stale temp files of an interrupted run are removed.
    pub fn create_or_resume(
        dir: impl AsRef<Path>,
        family: &dyn TaskFamily,
        generator: Generator,
    ) -> Result<Self, StoreError> {
        let dir = dir.as_ref().to_path_buf();
        fs::create_dir_all(&dir).map_err(|e| StoreError::io(&dir, e))?;
        let lock = DirLock::acquire(&dir, "the dataset store").map_err(|e| StoreError::io(&dir, e))?;
        let manifest_path = dir.join(MANIFEST);
        let manifest = if manifest_path.exists() {
            let existing = read_manifest(&dir)?;
            if existing.family != family.name() {
                return Err(StoreError::mismatch(
                    &manifest_path,
                    format!(
                        "this store holds `{}`, not `{}`; use another --out",
                        existing.family,
                        family.name()
                    ),
                ));
            }
            if (existing.generator.seed, &existing.generator.config) != (generator.seed, &generator.config) {
                return Err(StoreError::mismatch(
                    &manifest_path,
                    "this store was made with another seed or collection config; use another --out (or delete it)",
                ));
            }
            existing
        } else {
            let entries = fs::read_dir(&dir).map_err(|e| StoreError::io(&dir, e))?.flatten();
            let names = entries.map(|e| e.file_name().to_string_lossy().into_owned());
            if let Some(other) = names.into_iter().find(|n| !is_bookkeeping(n)) {
                return Err(StoreError::mismatch(
                    &dir,
                    format!(
                        "the directory is not empty (it holds `{other}`) but has no {MANIFEST}, so it is \
                         not a store; collect into a new or empty --out"
                    ),
                ));
            }
            Manifest::new(family, generator)
        };
        for entry in fs::read_dir(&dir).map_err(|e| StoreError::io(&dir, e))?.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if name != LOCK_FILE && is_bookkeeping(&name) {
                let _ = fs::remove_file(entry.path());
            }
        }
        let writer = Self { dir, manifest, _lock: lock };
        writer.write_manifest()?;
        Ok(writer)
    }

    /// Whether `task` is finished and its file verifies; a file that fails verification is
    /// dropped from the manifest so the task is redone.
    pub fn is_done(&mut self, task: usize) -> Result<bool, StoreError> {
        let Some(entry) = self.manifest.file(task).cloned() else { return Ok(false) };
        if load_entry(&self.dir, &self.manifest, &entry).is_ok() {
            return Ok(true);
        }
        self.manifest.files.retain(|f| f.task != task);
        self.write_manifest()?;
        Ok(false)
    }

    /// Writes task `task`'s data atomically and records it in the manifest.
    pub fn write_task(&mut self, task: usize, data: &TaskData) -> Result<(), StoreError> {
        let meta = TaskFileMeta {
            schema_version: SCHEMA_VERSION,
            family: self.manifest.family.clone(),
            task,
            generator_sha256: self.manifest.generator.fingerprint(),
        };
        let bytes = data.to_safetensors(&meta);
        let file = task_file_name(task);
        let path = self.dir.join(&file);
        write_atomic(&path, &bytes).map_err(|e| StoreError::io(&path, e))?;
        self.manifest.set_file(FileEntry {
            task,
            file,
            sha256: sha256_hex(&bytes),
            bytes: bytes.len() as u64,
            transitions: data.len(),
            episodes: data.num_episodes(),
        });
        self.write_manifest()
    }

    /// The manifest as it stands.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    fn write_manifest(&self) -> Result<(), StoreError> {
        let path = self.dir.join(MANIFEST);
        write_atomic(&path, self.manifest.to_json().as_bytes()).map_err(|e| StoreError::io(&path, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use omrl_sim::point_robot::PointRobot;

    fn generator(seed: u64) -> Generator {
        Generator { profile: "ci".into(), seed, config: serde_json::json!({}) }
    }

    fn written(dir: &Path) -> StoreWriter {
        let mut w = StoreWriter::create_or_resume(dir, &PointRobot::dense(), generator(1)).unwrap();
        w.write_task(0, &task_data::tests::sample(false)).unwrap();
        w.write_task(5, &task_data::tests::sample(false)).unwrap();
        w
    }

    #[test]
    fn write_then_read_back() {
        let dir = tempfile::tempdir().unwrap();
        written(dir.path());
        let store = Store::open(dir.path()).unwrap();
        assert_eq!(store.tasks(), vec![0, 5]);
        assert_eq!(store.load_task(5).unwrap(), task_data::tests::sample(false));
        assert!(store.load_task(1).unwrap_err().to_string().contains("no data for task 1"));
    }

    #[test]
    fn flipping_any_byte_is_detected_and_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        written(dir.path());
        for name in [MANIFEST.to_owned(), task_file_name(5)] {
            let path = dir.path().join(&name);
            let original = fs::read(&path).unwrap();
            // Every byte of the small task file; a spread of bytes of the manifest.
            let step = if name == MANIFEST { 97 } else { 1 };
            for i in (0..original.len()).step_by(step) {
                let mut bad = original.clone();
                bad[i] ^= 0x01;
                fs::write(&path, &bad).unwrap();
                let err = Store::open(dir.path()).and_then(|s| s.verify()).err();
                let msg =
                    err.unwrap_or_else(|| panic!("flip of byte {i} of {name} not detected")).to_string();
                assert!(msg.contains(&name), "byte {i} of {name}: {msg}");
            }
            fs::write(&path, &original).unwrap();
        }
        Store::open(dir.path()).unwrap().verify().unwrap();
    }

    #[test]
    fn a_directory_of_other_files_is_not_written_into() {
        let dir = tempfile::tempdir().unwrap();
        fs::write(dir.path().join(task_file_name(0)), b"someone's data").unwrap();
        let e = StoreWriter::create_or_resume(dir.path(), &PointRobot::dense(), generator(1)).unwrap_err();
        assert!(e.to_string().contains("not empty") && e.to_string().contains("task_00"), "{e}");
        assert_eq!(fs::read(dir.path().join(task_file_name(0))).unwrap(), b"someone's data");
    }

    #[cfg(unix)]
    #[test]
    fn task_files_that_are_not_regular_files_of_the_recorded_size_are_refused_unread() {
        let dir = tempfile::tempdir().unwrap();
        written(dir.path());
        let path = dir.path().join(task_file_name(0));
        fs::remove_file(&path).unwrap();
        std::os::unix::fs::symlink("/dev/zero", &path).unwrap();
        let e = Store::open(dir.path()).unwrap().verify().unwrap_err().to_string();
        assert!(e.contains("task_00") && e.contains("outside"), "{e}");
        fs::remove_file(&path).unwrap();
        let sparse = fs::File::create(&path).unwrap();
        sparse.set_len(2 << 30).unwrap();
        let e = Store::open(dir.path()).unwrap().verify().unwrap_err().to_string();
        assert!(e.contains("task_00") && e.contains("more than the"), "{e}");
    }

    #[test]
    fn truncation_is_detected() {
        let dir = tempfile::tempdir().unwrap();
        written(dir.path());
        let path = dir.path().join(task_file_name(0));
        let bytes = fs::read(&path).unwrap();
        fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let e = Store::open(dir.path()).unwrap().verify().unwrap_err().to_string();
        assert!(e.contains("task_00.safetensors") && e.contains("truncated"), "{e}");
    }

    #[test]
    fn resume_keeps_good_tasks_redoes_bad_ones_and_refuses_other_runs() {
        let dir = tempfile::tempdir().unwrap();
        written(dir.path());
        fs::write(dir.path().join(task_file_name(5)), b"junk").unwrap();
        fs::write(dir.path().join(".task_07.safetensors.1.tmp"), b"half").unwrap();
        let mut w = StoreWriter::create_or_resume(dir.path(), &PointRobot::dense(), generator(1)).unwrap();
        assert!(w.is_done(0).unwrap());
        assert!(!w.is_done(5).unwrap());
        assert!(!dir.path().join(".task_07.safetensors.1.tmp").exists());
        let e = StoreWriter::create_or_resume(dir.path(), &PointRobot::dense(), generator(1)).unwrap_err();
        assert!(e.to_string().contains("being written by another omrl process"), "{e}");
        drop(w);
        let e = StoreWriter::create_or_resume(dir.path(), &PointRobot::dense(), generator(2)).unwrap_err();
        assert!(e.to_string().contains("another seed or collection config"), "{e}");
        let other_config = Generator { config: serde_json::json!({ "lr": 1 }), ..generator(1) };
        assert!(StoreWriter::create_or_resume(dir.path(), &PointRobot::dense(), other_config).is_err());
        // The same settings under another profile name resume the store, which keeps its name.
        let renamed = Generator { profile: "copy-of-ci.toml".into(), ..generator(1) };
        let mut w = StoreWriter::create_or_resume(dir.path(), &PointRobot::dense(), renamed).unwrap();
        assert!(w.is_done(0).unwrap());
        drop(w);
        assert_eq!(Store::open(dir.path()).unwrap().manifest().generator.profile, "ci");
        let e = StoreWriter::create_or_resume(dir.path(), &PointRobot::idaq_setting_a(), generator(1))
            .unwrap_err();
        assert!(e.to_string().contains("holds `point-robot`"), "{e}");
    }
}
