//! `checkpoint/checksums.json`: the sha256 and size of every file of a checkpoint, itself
//! self-checksummed as the store's manifest is (docs/robustness.md §Checkpoints). `omrl eval` and
//! `--resume` verify it before anything is loaded, so one flipped byte of a weight file is an
//! error naming the file, not a silently different score or a resumed run that is not the same.

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};

use crate::bounded;
use crate::store::{MAX_TASK_FILE_BYTES, sha256_hex};

/// The file name inside a checkpoint directory.
pub const CHECKSUMS: &str = "checksums.json";

/// One file's digest.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileDigest {
    sha256: String,
    bytes: u64,
}

/// Every file of a checkpoint, by name, and the sha256 of this record written with an empty
/// `checksum`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Checksums {
    files: BTreeMap<String, FileDigest>,
    checksum: String,
}

impl Checksums {
    fn self_checksum(&self) -> String {
        let unchecked = Self { checksum: String::new(), ..self.clone() };
        sha256_hex(serde_json::to_string_pretty(&unchecked).expect("serialisable").as_bytes())
    }
}

/// The names of the files in `dir` other than [`CHECKSUMS`], sorted.
fn file_names(dir: &Path) -> anyhow::Result<Vec<String>> {
    let entries = fs::read_dir(dir).with_context(|| format!("listing {}", dir.display()))?;
    let mut names = Vec::new();
    for entry in entries {
        let name = entry.with_context(|| format!("listing {}", dir.display()))?.file_name();
        let name = name.to_string_lossy().into_owned();
        if name != CHECKSUMS {
            names.push(name);
        }
    }
    names.sort();
    Ok(names)
}

/// Hashes every file of the checkpoint directory `dir` and writes `dir/checksums.json`.
pub fn write(dir: &Path) -> anyhow::Result<()> {
    let mut files = BTreeMap::new();
    for name in file_names(dir)? {
        let path = dir.join(&name);
        let bytes = bounded::read(&path, MAX_TASK_FILE_BYTES)
            .with_context(|| format!("hashing {}", path.display()))?;
        files.insert(name, FileDigest { sha256: sha256_hex(&bytes), bytes: bytes.len() as u64 });
    }
    let mut record = Checksums { files, checksum: String::new() };
    record.checksum = record.self_checksum();
    let path = dir.join(CHECKSUMS);
    fs::write(&path, serde_json::to_string_pretty(&record)? + "\n")
        .with_context(|| format!("writing {}", path.display()))
}

/// Verifies the checkpoint directory `dir` against its `checksums.json`: the record's own
/// checksum, then every file's size and sha256, and that no file is missing or unlisted. A
/// checkpoint written before checksums existed (no `checksums.json`) returns `Ok(false)`.
pub fn verify(dir: &Path) -> anyhow::Result<bool> {
    let path = dir.join(CHECKSUMS);
    if !path.exists() {
        return Ok(false);
    }
    let text = bounded::read_text(&path).with_context(|| format!("reading {}", path.display()))?;
    let record: Checksums =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    if record.checksum != record.self_checksum() {
        bail!("{}: the record's own checksum does not match: the checkpoint is damaged", path.display());
    }
    let names = file_names(dir)?;
    let listed: Vec<&String> = record.files.keys().collect();
    if names.iter().collect::<Vec<_>>() != listed {
        bail!(
            "checkpoint {} holds files {names:?}, but {CHECKSUMS} lists {listed:?}: the checkpoint is damaged",
            dir.display()
        );
    }
    for (name, digest) in &record.files {
        let file = dir.join(name);
        let bytes = bounded::read_inside(dir, &file, digest.bytes)
            .with_context(|| format!("checkpoint file {}", file.display()))?;
        if bytes.len() as u64 != digest.bytes || sha256_hex(&bytes) != digest.sha256 {
            bail!(
                "checkpoint file {}: checksum mismatch ({CHECKSUMS} says sha256 {} over {} bytes): the file is \
                 damaged; restore it, or delete the run's checkpoint to retrain",
                file.display(),
                digest.sha256,
                digest.bytes
            );
        }
    }
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn any_flipped_byte_missing_or_added_file_is_named() {
        let dir = tempfile::tempdir().unwrap();
        fs::write(dir.path().join("a.bpk"), [1u8, 2, 3]).unwrap();
        fs::write(dir.path().join("b.json"), b"{}").unwrap();
        assert!(!verify(dir.path()).unwrap(), "no record yet: an older checkpoint");
        write(dir.path()).unwrap();
        assert!(verify(dir.path()).unwrap());
        for i in 0..3 {
            let mut bad = vec![1u8, 2, 3];
            bad[i] ^= 0x10;
            fs::write(dir.path().join("a.bpk"), &bad).unwrap();
            let e = format!("{:#}", verify(dir.path()).unwrap_err());
            assert!(e.contains("a.bpk") && e.contains("checksum mismatch"), "{e}");
        }
        fs::write(dir.path().join("a.bpk"), [1u8, 2, 3]).unwrap();
        fs::write(dir.path().join("c.bpk"), b"x").unwrap();
        assert!(format!("{:#}", verify(dir.path()).unwrap_err()).contains("c.bpk"));
        fs::remove_file(dir.path().join("c.bpk")).unwrap();
        let record = dir.path().join(CHECKSUMS);
        let text = fs::read_to_string(&record).unwrap();
        fs::write(&record, text.replacen("\"bytes\": 3", "\"bytes\": 4", 1)).unwrap();
        assert!(format!("{:#}", verify(dir.path()).unwrap_err()).contains("own checksum"));
    }
}
