//! `manifest.json`: what a store holds and how it was made (issue 2 format).

use std::path::Path;

use omrl_sim::{TaskFamily, TaskParams, TaskSplit};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::error::{Problem, StoreError};
use super::policy::policy_file_name;

/// The store schema this omrl writes (docs/dataset.md §2.4 "Versions"): 2 adds the per-task
/// behaviour-policy files.
pub const SCHEMA_VERSION: u32 = 2;

/// The oldest store schema this omrl reads: 1, a store without policy files, which trains and
/// scores under every protocol but the OOD-behaviour one.
pub const OLDEST_READABLE_SCHEMA: u32 = 1;

/// How the data was generated: profile name, run seed and the full behaviour-learner config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Generator {
    /// Profile the config came from (`paper`, `fast`, `ci` or a file path).
    pub profile: String,
    /// Run seed; every task's streams derive from it.
    pub seed: u64,
    /// The complete SAC + schedule configuration (`omrl_agents::sac::BehaviourConfig`).
    pub config: serde_json::Value,
}

impl Generator {
    /// sha256 (hex) of the canonical JSON of this generator; task files carry it.
    pub fn fingerprint(&self) -> String {
        sha256_hex(serde_json::to_string(self).expect("serialisable").as_bytes())
    }
}

/// One task file of the store.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileEntry {
    /// Task index.
    pub task: usize,
    /// File name inside the store directory.
    pub file: String,
    /// sha256 (hex) of the file's bytes.
    pub sha256: String,
    /// File size in bytes.
    pub bytes: u64,
    /// Transitions in the file.
    pub transitions: usize,
    /// Episodes in the file.
    pub episodes: usize,
    /// The task's behaviour-policy file (schema 2; absent in schema-1 stores).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy: Option<PolicyEntry>,
}

/// The behaviour-policy file of one task (docs/dataset.md §2.4 "Policy files").
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicyEntry {
    /// File name inside the store directory.
    pub file: String,
    /// sha256 (hex) of the file's bytes.
    pub sha256: String,
    /// File size in bytes.
    pub bytes: u64,
    /// Checkpoints (actors) in the file.
    pub checkpoints: usize,
}

/// The store manifest. Self-checksummed: `checksum` is the sha256 of the pretty JSON written with
/// an empty `checksum`, so any edit or corruption of the manifest is detected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Store schema version ([`SCHEMA_VERSION`]).
    pub schema_version: u32,
    /// Family name (a registry name of `omrl_sim`).
    pub family: String,
    /// Observation dimension.
    pub obs_dim: usize,
    /// Action dimension.
    pub action_dim: usize,
    /// Episode horizon.
    pub horizon: usize,
    /// Whether task files carry `dense_rewards`.
    pub sparse: bool,
    /// Parameters of every task of the family, by index.
    pub task_params: Vec<TaskParams>,
    /// The family's train/test split.
    pub split: TaskSplit,
    /// How the data was generated.
    pub generator: Generator,
    /// omrl version that wrote the store.
    pub omrl_version: String,
    /// Git revision of the omrl that wrote the store.
    pub git_revision: String,
    /// Finished task files, ascending by task.
    pub files: Vec<FileEntry>,
    /// The data checksum of the schema-1 store this one was regenerated from with identical data
    /// (`omrl dataset upgrade`, docs/dataset.md §2.4 "Versions"; stores upgraded before the data
    /// checksum hold that store's `checksum`): runs trained on that store accept this one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub upgraded_from: Option<String>,
    /// Self-checksum (see the type's docs).
    pub checksum: String,
}

/// Lower-case hex sha256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex::encode(Sha256::digest(bytes))
}

/// Task file name for task `task`.
pub fn task_file_name(task: usize) -> String {
    format!("task_{task:02}.safetensors")
}

impl Manifest {
    /// A manifest with no files yet for `family` made by `generator`.
    pub fn new(family: &dyn TaskFamily, generator: Generator) -> Self {
        Self {
            schema_version: SCHEMA_VERSION,
            family: family.name().to_owned(),
            obs_dim: family.obs_dim(),
            action_dim: family.action_dim(),
            horizon: family.horizon(),
            sparse: family.is_sparse(),
            task_params: (0..family.num_tasks()).map(|t| family.task_params(t)).collect(),
            split: family.split(),
            generator,
            omrl_version: crate::provenance::OMRL_VERSION.to_owned(),
            git_revision: crate::provenance::GIT_REVISION.to_owned(),
            files: Vec::new(),
            upgraded_from: None,
            checksum: String::new(),
        }
    }

    /// The checksum of the data this store holds: sha256 of the pretty JSON written with the build
    /// that wrote it (`omrl_version`, `git_revision`), `upgraded_from` and `checksum` cleared. It
    /// still covers every file's sha256, the tasks, the split and the generator, so every machine
    /// and revision that collects the same bytes gets the same value; runs record it as their
    /// `data_checksum` (docs/dataset.md §2.4 "Which data a run used").
    pub fn data_checksum(&self) -> String {
        Manifest { upgraded_from: None, ..self.built_by("", "") }.self_checksum()
    }

    /// Whether a run that recorded `checksum` as its data, started by the build `omrl_version` at
    /// `git_revision`, was trained on this store's data (docs/dataset.md §2.4 "Which data a run
    /// used"). Accepted: the [`Manifest::data_checksum`]; this manifest's own checksum; the
    /// checksum this manifest would have had, had the run's build written it (runs begun before
    /// the data checksum recorded the whole manifest's, which names the collecting build, and
    /// `omrl reproduce` collects with the build that starts its runs); the checksum of the store
    /// this one was upgraded from. Each is a sha256 over every file's sha256, so none accepts
    /// other data.
    pub fn identifies(&self, checksum: &str, omrl_version: &str, git_revision: &str) -> bool {
        checksum == self.data_checksum()
            || checksum == self.checksum
            || self.upgraded_from.as_deref() == Some(checksum)
            || checksum == self.built_by(omrl_version, git_revision).self_checksum()
    }

    /// This manifest as the build `omrl_version` at `git_revision` would have written it.
    fn built_by(&self, omrl_version: &str, git_revision: &str) -> Manifest {
        Manifest {
            omrl_version: omrl_version.to_owned(),
            git_revision: git_revision.to_owned(),
            ..self.clone()
        }
    }

    /// The `checksum` this manifest's fields give (see the type's docs).
    fn self_checksum(&self) -> String {
        sha256_hex(self.unchecked_json().as_bytes())
    }

    /// The file entry of `task`, if that task is finished.
    pub fn file(&self, task: usize) -> Option<&FileEntry> {
        self.files.iter().find(|f| f.task == task)
    }

    /// Adds or replaces the entry of `entry.task`, keeping files sorted by task.
    pub fn set_file(&mut self, entry: FileEntry) {
        self.files.retain(|f| f.task != entry.task);
        self.files.push(entry);
        self.files.sort_by_key(|f| f.task);
    }

    fn unchecked_json(&self) -> String {
        let mut m = self.clone();
        m.checksum.clear();
        serde_json::to_string_pretty(&m).expect("serialisable")
    }

    /// The manifest's bytes, with a freshly computed checksum.
    pub fn to_json(&self) -> String {
        let mut m = self.clone();
        m.checksum = self.self_checksum();
        let mut s = serde_json::to_string_pretty(&m).expect("serialisable");
        s.push('\n');
        s
    }

    /// Parses and validates a manifest: schema version, self-checksum, and agreement with the
    /// family of the same name (dims, horizon, sparsity, task parameters). Errors name `path`.
    pub fn parse(text: &str, path: &Path) -> Result<Self, StoreError> {
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| StoreError::malformed(path, format!("not JSON: {e}")))?;
        let found = value.get("schema_version").and_then(serde_json::Value::as_u64);
        match found {
            Some(v) if (u64::from(OLDEST_READABLE_SCHEMA)..=u64::from(SCHEMA_VERSION)).contains(&v) => {}
            Some(v) => {
                let found = u32::try_from(v).unwrap_or(u32::MAX);
                return Err(StoreError::new(
                    path,
                    Problem::SchemaVersion { found, expected: SCHEMA_VERSION },
                ));
            }
            None => return Err(StoreError::malformed(path, "no integer field `schema_version`")),
        }
        let m: Manifest = serde_json::from_value(value).map_err(|e| StoreError::malformed(path, e))?;
        let expect = m.self_checksum();
        if m.checksum != expect {
            return Err(StoreError::new(
                path,
                Problem::Checksum { expected: m.checksum.clone(), found: expect },
            ));
        }
        let family = omrl_sim::family_by_name(&m.family)
            .map_err(|e| StoreError::new(path, Problem::UnknownFamily(format!("field `family`: {e}"))))?;
        m.check_against(family.as_ref(), path)?;
        Ok(m)
    }

    /// Checks the manifest's description of the family against the family itself.
    fn check_against(&self, family: &dyn TaskFamily, path: &Path) -> Result<(), StoreError> {
        let field = |name: &str, ours: usize, theirs: usize| {
            if ours == theirs {
                Ok(())
            } else {
                Err(StoreError::mismatch(
                    path,
                    format!("field `{name}` is {ours}, but {} has {theirs}", family.name()),
                ))
            }
        };
        field("obs_dim", self.obs_dim, family.obs_dim())?;
        field("action_dim", self.action_dim, family.action_dim())?;
        field("horizon", self.horizon, family.horizon())?;
        field("task_params (count)", self.task_params.len(), family.num_tasks())?;
        if self.sparse != family.is_sparse() {
            return Err(StoreError::mismatch(
                path,
                format!("field `sparse` disagrees with {}", family.name()),
            ));
        }
        for (t, params) in self.task_params.iter().enumerate() {
            if *params != family.task_params(t) {
                return Err(StoreError::mismatch(
                    path,
                    format!("field `task_params[{t}]` differs from {}'s task {t}", family.name()),
                ));
            }
        }
        if self.split != family.split() {
            return Err(StoreError::mismatch(
                path,
                format!("field `split` differs from {}'s train/test split", family.name()),
            ));
        }
        for f in &self.files {
            if f.task >= family.num_tasks() || f.file != task_file_name(f.task) {
                return Err(StoreError::mismatch(
                    path,
                    format!("field `files`: bad entry for task {}", f.task),
                ));
            }
            let policy_ok = match (&f.policy, self.schema_version >= 2) {
                (Some(p), true) => p.file == policy_file_name(f.task),
                (None, false) => true,
                _ => false,
            };
            if !policy_ok {
                return Err(StoreError::mismatch(
                    path,
                    format!(
                        "field `files`: task {}'s `policy` entry does not fit schema {}",
                        f.task, self.schema_version
                    ),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use omrl_sim::point_robot::PointRobot;

    fn manifest() -> Manifest {
        let g = Generator { profile: "ci".into(), seed: 7, config: serde_json::json!({"a": 1}) };
        let mut m = Manifest::new(&PointRobot::dense(), g);
        m.set_file(FileEntry {
            task: 3,
            file: task_file_name(3),
            sha256: "00".into(),
            bytes: 1,
            transitions: 2,
            episodes: 1,
            policy: Some(PolicyEntry {
                file: policy_file_name(3),
                sha256: "01".into(),
                bytes: 1,
                checkpoints: 1,
            }),
        });
        m
    }

    #[test]
    fn a_schema_1_manifest_without_policy_files_is_read_and_mixing_schemas_is_not() {
        let mut m = manifest();
        m.schema_version = 1;
        let e = Manifest::parse(&m.to_json(), Path::new("m.json")).unwrap_err().to_string();
        assert!(e.contains("task 3's `policy` entry does not fit schema 1"), "{e}");
        m.files[0].policy = None;
        let text = m.to_json();
        assert!(!text.contains("policy"), "a schema-1 manifest keeps its bytes:\n{text}");
        let back = Manifest::parse(&text, Path::new("m.json")).unwrap();
        assert_eq!((back.schema_version, &back.files), (1, &m.files));
        m.schema_version = 2;
        let e = Manifest::parse(&m.to_json(), Path::new("m.json")).unwrap_err().to_string();
        assert!(e.contains("does not fit schema 2"), "{e}");
    }

    #[test]
    fn round_trip_and_checksum() {
        let m = manifest();
        let text = m.to_json();
        let back = Manifest::parse(&text, Path::new("manifest.json")).unwrap();
        assert_eq!(back.files, m.files);
        assert_eq!(back.to_json(), text);
        let edited = text.replacen("\"seed\": 7", "\"seed\": 8", 1);
        let e = Manifest::parse(&edited, Path::new("manifest.json")).unwrap_err().to_string();
        assert!(e.contains("manifest.json") && e.contains("checksum"), "{e}");
    }

    #[test]
    fn the_data_checksum_ignores_the_build_and_nothing_else() {
        let m = manifest();
        let other_build =
            Manifest { git_revision: "0".repeat(40), omrl_version: "9.9.9".into(), ..m.clone() };
        assert_ne!(other_build.self_checksum(), m.self_checksum());
        assert_eq!(other_build.data_checksum(), m.data_checksum());
        let (version, revision) = (m.omrl_version.as_str(), m.git_revision.as_str());
        // A run recorded the data checksum, or (begun earlier) the manifest its own build wrote.
        let own = Manifest::parse(&m.to_json(), Path::new("m.json")).unwrap().checksum;
        assert!(other_build.identifies(&m.data_checksum(), "9.9.9", "x"));
        assert!(other_build.identifies(&own, version, revision));
        assert!(!other_build.identifies(&own, version, "another revision"));
        let mut other_data = other_build.clone();
        other_data.files[0].sha256 = "f".repeat(64);
        assert_ne!(other_data.data_checksum(), m.data_checksum());
        assert!(!other_data.identifies(&m.data_checksum(), version, revision));
        assert!(!other_data.identifies(&own, version, revision));
    }

    #[test]
    fn other_schema_and_unknown_family_are_named() {
        let text = manifest().to_json().replacen("\"schema_version\": 2", "\"schema_version\": 9", 1);
        let e = Manifest::parse(&text, Path::new("m.json")).unwrap_err().to_string();
        assert!(e.contains("schema version 9"), "{e}");
        let mut m = manifest();
        m.family = "moon-walker".into();
        let e = Manifest::parse(&m.to_json(), Path::new("m.json")).unwrap_err().to_string();
        assert!(e.contains("moon-walker") && e.contains("`family`"), "{e}");
        let mut m = manifest();
        m.split.test.swap(0, 1);
        m.split.train.push(m.split.test.pop().unwrap());
        let e = Manifest::parse(&m.to_json(), Path::new("m.json")).unwrap_err().to_string();
        assert!(e.contains("`split`"), "{e}");
        let mut m = manifest();
        m.obs_dim = 3;
        let e = Manifest::parse(&m.to_json(), Path::new("m.json")).unwrap_err().to_string();
        assert!(e.contains("`obs_dim`"), "{e}");
    }
}
