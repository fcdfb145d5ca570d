//! Helpers shared by the integration tests in `tests/tests/`.
//!
//! [`timeless_tree`] reads every file a command wrote, with the wall-clock provenance fields that
//! docs/determinism.md §Files names blanked: what is left must be a pure function of (config, seed),
//! byte for byte, on every machine.

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use sha2::{Digest, Sha256};

/// JSON keys holding wall-clock seconds (iteration records, `pretrain.json`) and the build's
/// identity (`run.json`, manifests), which changes with every commit but not between machines.
/// `run.json`'s `data_checksum` leaves the build out, so it is compared like any other field.
pub const PROVENANCE_KEYS: &[&str] =
    &["train_time_s", "eval_time_s", "wall_time_s", "git_revision", "omrl_version"];
/// A checkpoint's `checksums.json`: its entry for `trainer.json` (a file holding wall-clock
/// seconds) and its self-checksum are provenance too.
pub const CHECKSUM_RECORD: &str = "checksums.json";
/// `progress.csv` columns holding wall-clock seconds.
pub const WALL_CLOCK_COLUMNS: &[&str] = &["Train Time (s)", "Eval Time (s)"];

fn strip_json(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(o) => {
            for key in PROVENANCE_KEYS {
                if let Some(x) = o.get_mut(*key) {
                    *x = serde_json::Value::Null;
                }
            }
            o.values_mut().for_each(strip_json);
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(strip_json),
        _ => {}
    }
}

fn strip_csv(text: &str) -> String {
    let mut lines = text.lines();
    let Some(header) = lines.next() else { return String::new() };
    let blank: Vec<bool> = header.split(',').map(|c| WALL_CLOCK_COLUMNS.contains(&c)).collect();
    let row = |line: &str| {
        line.split(',').zip(&blank).map(|(c, &b)| if b { "" } else { c }).collect::<Vec<_>>().join(",")
    };
    std::iter::once(header.to_owned()).chain(lines.map(row)).collect::<Vec<_>>().join("\n")
}

/// The bytes of `bytes` with wall-clock fields blanked, by the file's kind.
fn timeless(name: &str, bytes: Vec<u8>) -> Vec<u8> {
    let text = || String::from_utf8(bytes.clone()).expect("a text file");
    if name.ends_with(".jsonl") {
        let text = text();
        let lines = text.lines().map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).expect("a JSON line");
            strip_json(&mut v);
            v.to_string()
        });
        lines.collect::<Vec<_>>().join("\n").into_bytes()
    } else if name.ends_with(".json") {
        let mut v: serde_json::Value = serde_json::from_slice(&bytes).expect("a JSON file");
        strip_json(&mut v);
        if name.ends_with(CHECKSUM_RECORD) {
            v["files"]["trainer.json"] = serde_json::Value::Null;
            v["checksum"] = serde_json::Value::Null;
        }
        v.to_string().into_bytes()
    } else if name.ends_with(".csv") {
        strip_csv(&text()).into_bytes()
    } else {
        bytes
    }
}

/// Collects the `ci` store of `family` into `out` (every task, seed 0, two tasks at once): the
/// dataset the integration tests train on.
pub fn ci_store(out: &Path, family: &str) {
    ci_store_seeded(out, family, 0);
}

/// [`ci_store`] with another collection seed: a store of the same shape with other data.
pub fn ci_store_seeded(out: &Path, family: &str, seed: u64) {
    let profile = omrl_bench::profile::Profile::load("ci").unwrap();
    omrl_bench::collect::collect(&omrl_bench::collect::CollectOptions {
        family: family.into(),
        out: out.to_path_buf(),
        profile_name: "ci".into(),
        config: profile.collect_for(family).unwrap().clone(),
        tasks: None,
        jobs: 2,
        seed,
        progress: false,
    })
    .unwrap();
}

/// Every file below `dir` (path relative to it → bytes), wall-clock fields blanked.
pub fn timeless_tree(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<String, Vec<u8>>) {
        for entry in fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(root, &path, out);
            } else {
                let name = path.strip_prefix(root).unwrap().to_string_lossy().into_owned();
                out.insert(name.clone(), timeless(&name, fs::read(&path).unwrap()));
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// `timeless_tree(dir)` as sha256 digests, for snapshots, with every mention of `temp` (the
/// test's temporary directory, which `run.json` names as the data's location) replaced by
/// `[temp]` first.
pub fn tree_digests(dir: &Path, temp: &Path) -> BTreeMap<String, String> {
    let temp = temp.display().to_string();
    let redact = |bytes: Vec<u8>| match String::from_utf8(bytes) {
        Ok(text) => text.replace(&temp, "[temp]").into_bytes(),
        Err(e) => e.into_bytes(),
    };
    timeless_tree(dir).into_iter().map(|(k, v)| (k, hex::encode(Sha256::digest(redact(v))))).collect()
}

/// The first file where two trees differ, if any (missing files count).
pub fn first_difference(a: &BTreeMap<String, Vec<u8>>, b: &BTreeMap<String, Vec<u8>>) -> Option<String> {
    let names: std::collections::BTreeSet<_> = a.keys().chain(b.keys()).collect();
    names.into_iter().find(|n| a.get(*n) != b.get(*n)).cloned()
}
