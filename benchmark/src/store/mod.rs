//! The offline dataset store: one directory with `manifest.json`, one safetensors file of data per
//! task and (schema 2) one of its behaviour policies (docs/dataset.md §2.4). Every write is
//! atomic; every read is verified against the manifest's sha256 and the family's dimensions, and
//! every problem is reported naming the file.

mod error;
mod manifest;
pub mod npz;
mod policy;
mod task_data;

use std::fs;
use std::path::{Path, PathBuf};

use omrl_sim::TaskFamily;

pub use error::{Problem, StoreError};
pub use manifest::{
    FileEntry, Generator, Manifest, OLDEST_READABLE_SCHEMA, PolicyEntry, SCHEMA_VERSION, sha256_hex,
    task_file_name,
};
pub use policy::{CheckpointPolicy, policy_file_name};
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

    /// Loads the behaviour policies of task `task`, every checkpoint's actor by increasing label,
    /// verifying checksum, size, header, shapes and count (docs/dataset.md §2.4 "Policy files").
    /// A schema-1 store has none, and says so.
    pub fn load_policies(&self, task: usize) -> Result<Vec<CheckpointPolicy>, StoreError> {
        let m = &self.manifest;
        let entry = m.file(task).ok_or_else(|| {
            StoreError::mismatch(self.dir.join(MANIFEST), format!("the store has no data for task {task}"))
        })?;
        let Some(policy) = &entry.policy else {
            return Err(StoreError::mismatch(
                self.dir.join(MANIFEST),
                format!(
                    "this store has schema {}, written before stores kept behaviour-policy weights (schema \
                     {SCHEMA_VERSION}), which the ood-behaviour protocol needs; collect it again into a new --out",
                    m.schema_version
                ),
            ));
        };
        load_policy_entry(&self.dir, m, entry.task, policy)
    }

    /// Loads every finished task and its behaviour policies (verifying each); the first problem
    /// is returned.
    pub fn verify(&self) -> Result<Vec<(usize, TaskData)>, StoreError> {
        self.tasks()
            .into_iter()
            .map(|t| {
                let data = self.load_task(t)?;
                if self.manifest.schema_version >= 2 {
                    let labels: Vec<u32> = self.load_policies(t)?.iter().map(|p| p.label).collect();
                    let mut in_data = data.checkpoint.clone();
                    in_data.dedup();
                    if labels != in_data {
                        let file = policy_file_name(t);
                        return Err(StoreError::mismatch(
                            self.dir.join(&file),
                            format!("checkpoints {labels:?}, but the task's data has {in_data:?}"),
                        ));
                    }
                }
                Ok((t, data))
            })
            .collect()
    }
}

/// The bytes of `file` in `dir`, checked against the size and sha256 the manifest records.
fn read_recorded(dir: &Path, file: &str, size: u64, sha256: &str) -> Result<Vec<u8>, StoreError> {
    let path = dir.join(file);
    let bytes = bounded::read_inside(dir, &path, size.min(MAX_TASK_FILE_BYTES))
        .map_err(|e| StoreError::io(&path, e))?;
    if bytes.len() as u64 != size {
        return Err(StoreError::mismatch(
            &path,
            format!(
                "the file has {} bytes but the manifest records {size} (truncated or replaced)",
                bytes.len()
            ),
        ));
    }
    let found = sha256_hex(&bytes);
    if found != sha256 {
        return Err(StoreError::new(&path, Problem::Checksum { expected: sha256.to_owned(), found }));
    }
    Ok(bytes)
}

/// The header a file of `task` must carry.
fn expected_meta(m: &Manifest, task: usize) -> TaskFileMeta {
    TaskFileMeta {
        schema_version: m.schema_version,
        family: m.family.clone(),
        task,
        generator_sha256: m.generator.fingerprint(),
    }
}

fn check_meta(path: &Path, meta: &TaskFileMeta, expect: &TaskFileMeta) -> Result<(), StoreError> {
    if meta == expect {
        Ok(())
    } else {
        Err(StoreError::mismatch(
            path,
            format!("file metadata {meta:?} does not match the manifest ({expect:?})"),
        ))
    }
}

fn load_entry(dir: &Path, m: &Manifest, entry: &FileEntry) -> Result<TaskData, StoreError> {
    let path = dir.join(&entry.file);
    let bytes = read_recorded(dir, &entry.file, entry.bytes, &entry.sha256)?;
    let (data, meta) = TaskData::from_safetensors(&bytes, &path, m.obs_dim, m.action_dim, m.sparse)?;
    check_meta(&path, &meta, &expected_meta(m, entry.task))?;
    if data.len() != entry.transitions || data.num_episodes() != entry.episodes {
        return Err(StoreError::mismatch(&path, "transition or episode count differs from the manifest"));
    }
    Ok(data)
}

fn load_policy_entry(
    dir: &Path,
    m: &Manifest,
    task: usize,
    entry: &PolicyEntry,
) -> Result<Vec<CheckpointPolicy>, StoreError> {
    let path = dir.join(&entry.file);
    let bytes = read_recorded(dir, &entry.file, entry.bytes, &entry.sha256)?;
    let (policies, meta) = policy::from_safetensors(&bytes, &path, m.obs_dim, m.action_dim)?;
    check_meta(&path, &meta, &expected_meta(m, task))?;
    if policies.len() != entry.checkpoints {
        return Err(StoreError::mismatch(&path, "checkpoint count differs from the manifest"));
    }
    Ok(policies)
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
            if existing.schema_version != SCHEMA_VERSION {
                return Err(StoreError::mismatch(
                    &manifest_path,
                    format!(
                        "this store has schema {}, but this omrl writes schema {SCHEMA_VERSION}; one store \
                         cannot mix them, so collect into a new --out",
                        existing.schema_version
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

    /// Whether `task` is finished and its files verify; a task whose data or policy file fails
    /// verification is dropped from the manifest so the task is redone.
    pub fn is_done(&mut self, task: usize) -> Result<bool, StoreError> {
        let Some(entry) = self.manifest.file(task).cloned() else { return Ok(false) };
        let policy_ok = entry
            .policy
            .as_ref()
            .is_some_and(|p| load_policy_entry(&self.dir, &self.manifest, task, p).is_ok());
        if policy_ok && load_entry(&self.dir, &self.manifest, &entry).is_ok() {
            return Ok(true);
        }
        self.manifest.files.retain(|f| f.task != task);
        self.write_manifest()?;
        Ok(false)
    }

    /// Writes task `task`'s data and behaviour policies atomically (the policies first) and
    /// records them in the manifest.
    pub fn write_task(
        &mut self,
        task: usize,
        data: &TaskData,
        policies: &[CheckpointPolicy],
    ) -> Result<(), StoreError> {
        let meta = expected_meta(&self.manifest, task);
        let write = |file: String, bytes: &[u8]| -> Result<String, StoreError> {
            let path = self.dir.join(&file);
            write_atomic(&path, bytes).map_err(|e| StoreError::io(&path, e))?;
            Ok(file)
        };
        let policy_bytes = policy::to_safetensors(policies, &meta);
        let policy = PolicyEntry {
            file: write(policy_file_name(task), &policy_bytes)?,
            sha256: sha256_hex(&policy_bytes),
            bytes: policy_bytes.len() as u64,
            checkpoints: policies.len(),
        };
        let bytes = data.to_safetensors(&meta);
        self.manifest.set_file(FileEntry {
            task,
            file: write(task_file_name(task), &bytes)?,
            sha256: sha256_hex(&bytes),
            bytes: bytes.len() as u64,
            transitions: data.len(),
            episodes: data.num_episodes(),
            policy: Some(policy),
        });
        self.write_manifest()
    }

    /// Records that this store regenerates the schema-1 store whose data checksum
    /// ([`Manifest::data_checksum`]) is `checksum` (`omrl dataset upgrade`).
    pub fn set_upgraded_from(&mut self, checksum: &str) -> Result<(), StoreError> {
        self.manifest.upgraded_from = Some(checksum.to_owned());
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
        w.write_task(0, &task_data::tests::sample(false), &policy::tests::sample()).unwrap();
        w.write_task(5, &task_data::tests::sample(false), &policy::tests::sample()).unwrap();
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
        for name in [MANIFEST.to_owned(), task_file_name(5), policy_file_name(5)] {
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
    fn a_schema_1_store_trains_but_has_no_policies_and_is_not_collected_into() {
        let dir = tempfile::tempdir().unwrap();
        drop(written(dir.path()));
        let mut m = Store::open(dir.path()).unwrap().manifest().clone();
        m.schema_version = 1;
        let metas: Vec<TaskFileMeta> = m.files.iter().map(|f| expected_meta(&m, f.task)).collect();
        for (f, meta) in m.files.iter_mut().zip(metas) {
            fs::remove_file(dir.path().join(&f.policy.take().unwrap().file)).unwrap();
            let bytes = task_data::tests::sample(false).to_safetensors(&meta);
            (f.sha256, f.bytes) = (sha256_hex(&bytes), bytes.len() as u64);
            fs::write(dir.path().join(&f.file), bytes).unwrap();
        }
        fs::write(dir.path().join(MANIFEST), m.to_json()).unwrap();
        let store = Store::open(dir.path()).unwrap();
        assert_eq!(store.verify().unwrap().len(), 2);
        let e = store.load_policies(5).unwrap_err().to_string();
        assert!(e.contains("manifest.json") && e.contains("schema 1") && e.contains("ood-behaviour"), "{e}");
        let e = StoreWriter::create_or_resume(dir.path(), &PointRobot::dense(), generator(1)).unwrap_err();
        assert!(e.to_string().contains("cannot mix"), "{e}");
    }

    #[test]
    fn policies_round_trip_and_must_match_the_data_checkpoints() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = written(dir.path());
        assert_eq!(Store::open(dir.path()).unwrap().load_policies(5).unwrap(), policy::tests::sample());
        let mut one = policy::tests::sample();
        one.pop();
        w.write_task(5, &task_data::tests::sample(false), &one).unwrap();
        let e = Store::open(dir.path()).unwrap().verify().unwrap_err().to_string();
        assert!(e.contains("task_05.policy.safetensors") && e.contains("[2000]"), "{e}");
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
