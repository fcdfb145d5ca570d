//! The `omrl` binary end to end: collect → verify → inspect → export, and clear errors on bad
//! input (exit status 1 and a message naming the file or argument).

use std::fs;
use std::path::Path;
use std::process::{Command, Output};

fn omrl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_omrl")).args(args).output().expect("omrl runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn collect_ci(out: &Path) {
    let o = omrl(&[
        "collect",
        "point-robot",
        "--profile",
        "ci",
        "--tasks",
        "0,3",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn collect_verify_inspect_export() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("store");
    collect_ci(&store);
    let s = store.to_str().unwrap();

    let o = omrl(&["dataset", "verify", s]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("OK — 2 `point-robot` task file(s), 480 transitions"), "{}", stdout(&o));

    let o = omrl(&["dataset", "inspect", s]);
    assert!(o.status.success());
    assert!(stdout(&o).lines().filter(|l| l.starts_with("| 3 | train |")).count() == 6, "{}", stdout(&o));
    let o = omrl(&["dataset", "inspect", s, "--by-checkpoint", "--json"]);
    let rows: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(rows.as_array().unwrap().len(), 6);
    assert_eq!(rows[0]["tasks"], 2);

    let npz = dir.path().join("npz");
    let o = omrl(&["dataset", "export", s, "--npz", npz.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(npz.join("task_00.npz").is_file() && npz.join("task_03.npz").is_file());

    // Re-running the same collection skips both tasks.
    let o = omrl(&["collect", "point-robot", "--profile", "ci", "--tasks", "0,3", "--quiet", "--out", s]);
    assert!(stderr(&o).contains("collected 0 task(s), 2 already done"), "{}", stderr(&o));
}

#[test]
fn corruption_fails_verify_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    collect_ci(dir.path());
    let f = dir.path().join("task_03.safetensors");
    let mut bytes = fs::read(&f).unwrap();
    bytes[100] ^= 0x40;
    fs::write(&f, bytes).unwrap();
    let o = omrl(&["dataset", "verify", dir.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("task_03.safetensors") && stderr(&o).contains("checksum mismatch"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn bad_input_gets_one_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    let o = omrl(&["collect", "point-robott", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("unknown task family `point-robott`"), "{}", stderr(&o));

    let profile = dir.path().join("mine.toml");
    fs::write(&profile, "description = \"x\"\n[collect.point.sac]\nhidden = 3\n").unwrap();
    let o = omrl(&[
        "collect",
        "point-robot",
        "--profile",
        profile.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("mine.toml") && stderr(&o).contains("hidden"), "{}", stderr(&o));

    let o = omrl(&["collect", "point-robot", "--tasks", "40", "--out", out.to_str().unwrap()]);
    assert!(stderr(&o).contains("--tasks: `40`"), "{}", stderr(&o));

    let o = omrl(&["dataset", "verify", dir.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("manifest.json"), "{}", stderr(&o));
}

#[test]
fn locomotion_families_collect_with_the_same_command() {
    let dir = tempfile::tempdir().unwrap();
    let s = dir.path().to_str().unwrap();
    let o =
        omrl(&["collect", "hopper-rand-params", "--profile", "ci", "--tasks", "1", "--quiet", "--out", s]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = omrl(&["dataset", "verify", s]);
    assert!(
        o.status.success() && stdout(&o).contains("1 `hopper-rand-params` task file(s)"),
        "{}",
        stdout(&o)
    );
}

#[test]
fn a_schedule_without_checkpoints_is_an_error_not_an_empty_store() {
    let dir = tempfile::tempdir().unwrap();
    let ci = fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/profiles/ci.toml")).unwrap();
    let profile = dir.path().join("short.toml");
    fs::write(&profile, ci.replacen("num_train_steps = 300", "num_train_steps = 210", 1)).unwrap();
    let out = dir.path().join("store");
    let o = omrl(&[
        "collect",
        "point-robot",
        "--profile",
        profile.to_str().unwrap(),
        "--tasks",
        "0",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("took no checkpoint"), "{}", stderr(&o));
}
