//! The one error type of the dataset store: every problem names the file it is about.

use std::fmt;
use std::path::{Path, PathBuf};

/// What is wrong with a store file.
#[derive(Debug)]
pub enum Problem {
    /// The file could not be read or written.
    Io(std::io::Error),
    /// The file does not parse as what it should be (JSON, safetensors, …).
    Malformed(String),
    /// The manifest was written by another store schema.
    SchemaVersion {
        /// The version in the file.
        found: u32,
        /// The version this omrl reads.
        expected: u32,
    },
    /// The file's bytes do not hash to the recorded sha256.
    Checksum {
        /// Recorded hash.
        expected: String,
        /// Hash of the bytes on disk.
        found: String,
    },
    /// The content disagrees with the manifest or the family (dimensions, lengths, parameters).
    Mismatch(String),
    /// The manifest names a family this omrl does not know.
    UnknownFamily(String),
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::Io(e) => write!(f, "{e}"),
            Problem::Malformed(m) => write!(f, "malformed: {m}"),
            Problem::SchemaVersion { found, expected } => write!(
                f,
                "store schema version {found}, but this omrl reads version {expected}; re-collect the store"
            ),
            Problem::Checksum { expected, found } => write!(
                f,
                "checksum mismatch (manifest says sha256 {expected}, the file hashes to {found}): \
                 the file is corrupted or was modified; delete it and re-run `omrl collect` to redo it"
            ),
            Problem::Mismatch(m) => write!(f, "{m}"),
            Problem::UnknownFamily(m) => write!(f, "{m}"),
        }
    }
}

/// A store error: the file and what is wrong with it.
#[derive(Debug)]
pub struct StoreError {
    /// The file (or directory) the problem is in.
    pub path: PathBuf,
    /// What is wrong.
    pub problem: Problem,
}

impl StoreError {
    /// An error about `path`.
    pub fn new(path: impl AsRef<Path>, problem: Problem) -> Self {
        Self { path: path.as_ref().to_path_buf(), problem }
    }

    /// A [`Problem::Mismatch`] about `path`.
    pub fn mismatch(path: impl AsRef<Path>, msg: impl Into<String>) -> Self {
        Self::new(path, Problem::Mismatch(msg.into()))
    }

    /// A [`Problem::Malformed`] about `path`.
    pub fn malformed(path: impl AsRef<Path>, msg: impl fmt::Display) -> Self {
        Self::new(path, Problem::Malformed(msg.to_string()))
    }

    /// A [`Problem::Io`] about `path`.
    pub fn io(path: impl AsRef<Path>, e: std::io::Error) -> Self {
        Self::new(path, Problem::Io(e))
    }
}

impl fmt::Display for StoreError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.problem)
    }
}

impl std::error::Error for StoreError {}
