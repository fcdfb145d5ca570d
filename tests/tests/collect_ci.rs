//! End-to-end `omrl collect` with the `ci` profile: determinism, the manifest snapshot, resume,
//! and verification of the store it writes.

use std::fs;
use std::path::Path;

use omrl_bench::collect::{CollectOptions, collect};
use omrl_bench::profile::Profile;
use omrl_bench::store::{MANIFEST, Store};

fn options(out: &Path, tasks: &[usize], jobs: usize, seed: u64) -> CollectOptions {
    let profile = Profile::load("ci").unwrap();
    CollectOptions {
        family: "point-robot".into(),
        out: out.to_path_buf(),
        profile_name: "ci".into(),
        config: profile.collect_for("point-robot").unwrap().clone(),
        tasks: Some(tasks.to_vec()),
        jobs,
        seed,
        progress: false,
    }
}

fn store_bytes(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .map(|e| (e.file_name().to_string_lossy().into_owned(), fs::read(e.path()).unwrap()))
        .collect();
    files.sort();
    files
}

#[test]
fn same_seed_gives_byte_identical_stores_whatever_the_job_count() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    collect(&options(a.path(), &[0, 2, 5], 1, 3)).unwrap();
    collect(&options(b.path(), &[0, 2, 5], 2, 3)).unwrap();
    assert_eq!(store_bytes(a.path()), store_bytes(b.path()));
    let c = tempfile::tempdir().unwrap();
    collect(&options(c.path(), &[0, 2, 5], 1, 4)).unwrap();
    let store = Store::open(c.path()).unwrap();
    assert_ne!(store.load_task(0).unwrap(), Store::open(a.path()).unwrap().load_task(0).unwrap());
}

#[test]
fn ci_manifest_snapshot() {
    let dir = tempfile::tempdir().unwrap();
    collect(&options(dir.path(), &[0, 1], 1, 0)).unwrap();
    let manifest: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.path().join(MANIFEST)).unwrap()).unwrap();
    insta::assert_json_snapshot!("ci_point_robot_manifest", manifest, {
        ".git_revision" => "[revision]",
        ".omrl_version" => "[version]",
        ".checksum" => "[checksum of the lines above]",
    });
}

#[test]
fn resume_skips_finished_tasks_and_redoes_damaged_ones() {
    let dir = tempfile::tempdir().unwrap();
    let first = collect(&options(dir.path(), &[1, 2], 1, 0)).unwrap();
    assert_eq!(first.collected, vec![1, 2]);
    let good = store_bytes(dir.path());
    // Damage task 2's file, then ask for tasks 1–3.
    let t2 = dir.path().join("task_02.safetensors");
    let mut bytes = fs::read(&t2).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xFF;
    fs::write(&t2, bytes).unwrap();
    let second = collect(&options(dir.path(), &[1, 2, 3], 1, 0)).unwrap();
    assert_eq!(second.skipped, vec![1]);
    assert_eq!(second.collected, vec![2, 3]);
    let store = Store::open(dir.path()).unwrap();
    store.verify().unwrap();
    let after = store_bytes(dir.path());
    let file =
        |files: &[(String, Vec<u8>)], name: &str| files.iter().find(|(n, _)| n == name).unwrap().1.clone();
    assert_eq!(file(&good, "task_02.safetensors"), file(&after, "task_02.safetensors"));
}

#[test]
fn collected_data_follows_the_reference_schedule() {
    let dir = tempfile::tempdir().unwrap();
    collect(&options(dir.path(), &[7], 1, 0)).unwrap();
    let store = Store::open(dir.path()).unwrap();
    let data = store.load_task(7).unwrap();
    let sched = &Profile::load("ci").unwrap().collect.point.schedule;
    let summaries = data.summaries(None);
    // Every checkpoint has the configured numbers of stochastic and deterministic episodes of 20 steps.
    for s in &summaries {
        let expect = if s.deterministic { sched.num_eval_episodes } else { sched.num_eval_sample_episodes };
        assert_eq!(s.episodes, expect, "checkpoint {}", s.checkpoint);
        assert_eq!(s.transitions, 20 * expect);
    }
    assert!(data.actions.iter().all(|a| (-1.0..=1.0).contains(a)));
    assert!(data.truncated.iter().filter(|&&t| t).count() == data.num_episodes());
}
