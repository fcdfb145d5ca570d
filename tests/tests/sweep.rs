//! `omrl sweep` end to end on the `ci` profile: a user's grid of 2 methods × 2 seeds with an
//! override of each kind (a backbone key and a method's section), its plan, its status before and
//! after, the tables with the aggregate metrics, an unchanged second run, and clear refusals.

use std::fs;
use std::path::Path;
use std::process::{Command, Output};

fn omrl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_omrl-under-test")).args(args).output().expect("omrl runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const SWEEP: &str = r#"
name = "pull-vs-focal"
profile = "ci"
families = ["point-robot"]
methods = ["focal", "focal-pull"]
seeds = 2

[overrides]
"num_iterations" = 1
"pull.pull_weight" = 0.25
"#;

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_owned()
}

#[test]
fn a_sweep_plans_runs_reports_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let file = write(dir.path(), "sweep.toml", SWEEP);
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();

    let planned = omrl(&["sweep", "run", &file, "--out", o, "--dry-run"]);
    assert!(planned.status.success(), "{}", stderr(&planned));
    let plan: serde_json::Value = serde_json::from_slice(&fs::read(out.join("plan.json")).unwrap()).unwrap();
    let units = plan["units"].as_array().unwrap();
    assert_eq!(units.len(), 1 + 2 * 2 * 2 + 1, "collect, train and score per run, tables");
    assert_eq!(units[1]["after"][0], "collect:point-robot");
    let pending = omrl(&["sweep", "status", o]);
    assert!(!pending.status.success() && stderr(&pending).contains("10 units"), "{}", stderr(&pending));

    let done = omrl(&["sweep", "run", &file, "--out", o, "--jobs", "2", "--quiet"]);
    assert!(done.status.success(), "{}", stderr(&done));
    let md = fs::read_to_string(out.join("tables.md")).unwrap();
    assert!(md.contains("omrl sweep run") && md.contains("| P(focal > method) |"), "{md}");
    let rows: serde_json::Value =
        serde_json::from_slice(&fs::read(out.join("point-robot/aggregates.json")).unwrap()).unwrap();
    assert_eq!(rows.as_array().unwrap().len(), 2 * 4, "2 methods × 4 protocols");
    assert!(rows.as_array().unwrap().iter().all(|r| r["seeds"] == 2 && r["tasks"] == 10));
    // The overrides reached the runs, each through the section that owns it.
    let run: serde_json::Value = serde_json::from_slice(
        &fs::read(out.join("runs/point-robot-profile/focal-pull-s1/run.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(
        (run["config"]["num_iterations"].as_u64(), run["config"]["pull"]["pull_weight"].as_f64()),
        (Some(1), Some(0.25))
    );
    let status = omrl(&["sweep", "status", o, "--json"]);
    assert!(status.status.success(), "{}", stderr(&status));

    // Again: nothing to do, the same aggregate bytes.
    let before = fs::read(out.join("point-robot/aggregates.csv")).unwrap();
    let again = omrl(&["sweep", "run", &file, "--out", o, "--quiet"]);
    assert!(again.status.success(), "{}", stderr(&again));
    assert_eq!(fs::read(out.join("point-robot/aggregates.csv")).unwrap(), before);
}

#[test]
fn bad_sweeps_are_refused_naming_the_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    for (text, expect) in [
        (SWEEP.replace("\"focal-pull\"", "\"focal-pul\""), "unknown method `focal-pul`"),
        (SWEEP.replace("\"pull.pull_weight\"", "\"pull.pull_wieght\""), "pull_wieght"),
        (SWEEP.replace("\"num_iterations\" = 1", "\"num_iterations\" = 0"), "num_iterations"),
        (SWEEP.replace("seeds = 2", "seeds = 0"), "seeds"),
        (SWEEP.replace("name =", "nmae ="), "nmae"),
    ] {
        let file = write(dir.path(), "bad.toml", &text);
        let e = omrl(&["sweep", "run", &file, "--out", o, "--dry-run"]);
        assert!(
            !e.status.success() && stderr(&e).contains("bad.toml") && stderr(&e).contains(expect),
            "{}",
            stderr(&e)
        );
    }
    let file = write(dir.path(), "one.toml", SWEEP);
    assert!(omrl(&["sweep", "run", &file, "--out", o, "--dry-run"]).status.success());
    let other = write(dir.path(), "two.toml", &SWEEP.replace("seeds = 2", "seeds = 3"));
    let e = omrl(&["sweep", "run", &other, "--out", o, "--dry-run"]);
    assert!(!e.status.success() && stderr(&e).contains("another sweep"), "{}", stderr(&e));
    let e = omrl(&["sweep", "status", dir.path().to_str().unwrap()]);
    assert!(!e.status.success() && stderr(&e).contains("is this a sweep"), "{}", stderr(&e));
}
