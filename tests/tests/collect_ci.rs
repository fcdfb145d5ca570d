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

/// Rewrites the store in `dir` as schema 1 wrote it: no policy files, schema-1 headers and
/// manifest. With `nudge_task`, that task's first reward is changed first (a store made by a
/// build that computes otherwise).
fn as_schema_1(dir: &Path, nudge_task: Option<usize>) {
    use omrl_bench::store::{TaskFileMeta, sha256_hex};
    let store = Store::open(dir).unwrap();
    let mut m = store.manifest().clone();
    m.schema_version = 1;
    let fingerprint = m.generator.fingerprint();
    for f in &mut m.files {
        fs::remove_file(dir.join(f.policy.take().unwrap().file)).unwrap();
        let mut data = store.load_task(f.task).unwrap();
        if nudge_task == Some(f.task) {
            data.rewards[0] += 0.25;
        }
        let meta = TaskFileMeta {
            schema_version: 1,
            family: m.family.clone(),
            task: f.task,
            generator_sha256: fingerprint.clone(),
        };
        let bytes = data.to_safetensors(&meta);
        (f.sha256, f.bytes) = (sha256_hex(&bytes), bytes.len() as u64);
        fs::write(dir.join(&f.file), bytes).unwrap();
    }
    fs::write(dir.join(MANIFEST), m.to_json()).unwrap();
}

#[test]
fn a_schema_1_store_upgrades_to_the_same_data_with_policies_and_its_runs_accept_it() {
    use omrl_bench::train::{TestProtocol, TrainOptions, evaluate_protocol, load_checkpoint, reopen, train};
    let dir = tempfile::tempdir().unwrap();
    let (old, new) = (dir.path().join("old"), dir.path().join("new"));
    omrl_tests::ci_store(&old, "point-robot");
    as_schema_1(&old, None);
    let run = dir.path().join("run");
    let options = |data: &Path, resume| TrainOptions {
        data: data.to_path_buf(),
        family: None,
        method: "csro".into(),
        seed: 0,
        profile: "ci".into(),
        out: run.clone(),
        resume,
        max_iterations: None,
        progress: false,
    };
    train(&options(&old, false)).unwrap();
    let spec = omrl_bench::train::RunSpec::read(&run).unwrap();
    let (learner, _) = load_checkpoint(&run, &spec).unwrap().unwrap();
    let ood = |data: Option<&Path>| {
        let inputs = reopen(&spec, data)?;
        evaluate_protocol(&learner.eval_policy(), &inputs, &spec, TestProtocol::OodBehaviour, &[2, 5], 3)
    };
    let e = format!("{:#}", ood(None).unwrap_err());
    assert!(
        e.contains("old/manifest.json") && e.contains("schema 1") && e.contains("collect it again"),
        "{e}"
    );

    omrl_bench::collect::upgrade(&old, &new, 2, false).unwrap();
    let (a, b) = (Store::open(&old).unwrap(), Store::open(&new).unwrap());
    assert_eq!(b.manifest().schema_version, 2);
    assert_eq!(b.manifest().upgraded_from, Some(a.manifest().data_checksum()));
    assert_eq!(b.verify().unwrap(), a.verify().unwrap(), "the same data, task for task");
    assert_eq!(b.load_policies(7).unwrap().len(), 3);
    // The run trained on the old store accepts the new one: scored, and resumed.
    let result = ood(Some(&new)).unwrap();
    assert_eq!(result.context_sources.len(), 120);
    train(&options(&new, true)).unwrap();
    assert!(
        format!("{:#}", omrl_bench::collect::upgrade(&new, &dir.path().join("x"), 1, false).unwrap_err())
            .contains("nothing to upgrade")
    );

    // A store whose data this build does not regenerate is not upgraded.
    let other = dir.path().join("other");
    omrl_tests::ci_store(&other, "point-robot");
    as_schema_1(&other, Some(3));
    let e = format!(
        "{:#}",
        omrl_bench::collect::upgrade(&other, &dir.path().join("other2"), 2, false).unwrap_err()
    );
    assert!(e.contains("task 3") && e.contains("cannot be upgraded"), "{e}");
}
