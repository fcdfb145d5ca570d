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
    let early = omrl(&["sweep", "report", o]);
    assert!(!early.status.success() && stderr(&early).contains("not done: Collect 0"), "{}", stderr(&early));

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
    // The report is rewritten from the finished units alone.
    fs::remove_file(out.join("tables.md")).unwrap();
    let report = omrl(&["sweep", "report", o]);
    assert!(report.status.success() && out.join("tables.md").is_file(), "{}", stderr(&report));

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

/// Whether a Slurm cluster answers (`scripts/slurm-cluster.sh start`; `.ci/run` starts one);
/// says so when it does not, for the test to skip.
fn cluster() -> bool {
    let up =
        Command::new("sinfo").arg("-h").output().is_ok_and(|o| o.status.success() && !o.stdout.is_empty());
    if !up {
        eprintln!("skipped: no Slurm cluster answers `sinfo` (scripts/slurm-cluster.sh start)");
    }
    up
}

#[test]
fn a_sweep_on_a_real_slurm_cluster_gives_the_local_bytes() {
    if !cluster() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // 2 methods × 3 seeds, as a user's comparison.
    let text = SWEEP.replace("seeds = 2", "seeds = 3");
    let file = write(dir.path(), "sweep.toml", &format!("{text}\n[slurm.train]\ncpus_per_task = 1\n"));
    let (local, cluster) = (dir.path().join("local"), dir.path().join("cluster"));
    let o = omrl(&["sweep", "run", &file, "--out", local.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let c = cluster.to_str().unwrap();
    let o = omrl(&["sweep", "run", &file, "--out", c, "--backend", "slurm"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("Train: 6 units") && cluster.join("slurm/train.sbatch").is_file(),
        "{}",
        stderr(&o)
    );
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(600);
    while !omrl(&["sweep", "status", c]).status.success() {
        let queued = Command::new("squeue").args(["-h", "-n", "omrl-pull-vs-focal-tables"]).output().unwrap();
        let logs: Vec<String> = fs::read_dir(cluster.join("logs"))
            .map(|d| d.filter_map(|e| fs::read_to_string(e.ok()?.path()).ok()).collect())
            .unwrap_or_default();
        assert!(
            std::time::Instant::now() < deadline
                && !(queued.stdout.is_empty() && cluster.join("tables.md").is_file()),
            "the cluster did not finish the sweep:\n{}",
            logs.join("\n---\n")
        );
        std::thread::sleep(std::time::Duration::from_millis(500));
    }
    for f in ["point-robot/aggregates.csv", "point-robot/shift.csv", "tables.csv", "paper-tables.csv"] {
        assert!(fs::read(local.join(f)).unwrap() == fs::read(cluster.join(f)).unwrap(), "{f} differs");
    }
    // The cluster's tables carry the aggregate metrics over 3 seeds × 10 test tasks.
    let md = fs::read_to_string(cluster.join("tables.md")).unwrap();
    assert!(md.contains("IQM") && md.contains("| P(focal > method) |"), "{md}");
    let rows: serde_json::Value =
        serde_json::from_slice(&fs::read(cluster.join("point-robot/aggregates.json")).unwrap()).unwrap();
    assert!(rows.as_array().unwrap().iter().all(|r| r["seeds"] == 3 && r["tasks"] == 10), "{rows}");
    // Everything is done: submitting again submits nothing.
    let o = omrl(&["sweep", "run", &file, "--out", c, "--backend", "slurm"]);
    assert!(o.status.success() && !stderr(&o).contains("units"), "{}", stderr(&o));
}

#[test]
fn a_failed_unit_on_the_cluster_is_named_with_its_log_and_the_others_finish() {
    if !cluster() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let file =
        write(dir.path(), "sweep.toml", &SWEEP.replace("name = \"pull-vs-focal\"", "name = \"one-fails\""));
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    // Run focal seed 1's directory already holds something that is not a run: its training fails.
    let broken = out.join("runs/point-robot-profile/focal-s1");
    fs::create_dir_all(&broken).unwrap();
    fs::write(broken.join("run.json"), "not a run").unwrap();
    let sub = omrl(&["sweep", "run", &file, "--out", o, "--backend", "slurm"]);
    assert!(sub.status.success(), "{}", stderr(&sub));
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(600);
    loop {
        let queued = Command::new("squeue").args(["-h", "-n", "omrl-one-fails-tables"]).output().unwrap();
        if queued.stdout.is_empty() {
            break;
        }
        assert!(std::time::Instant::now() < deadline, "the cluster did not finish");
        std::thread::sleep(std::time::Duration::from_millis(500));
    }
    let status = omrl(&["sweep", "status", o, "--json"]);
    assert!(!status.status.success());
    let s: serde_json::Value = serde_json::from_slice(&status.stdout).unwrap();
    let units = s["units"].as_array().unwrap();
    let failed = units.iter().find(|u| u["id"] == "train:point-robot/focal-s1").unwrap();
    assert!(
        failed["state"] == "failed" && failed["log"].as_str().unwrap().ends_with("logs/train-1.log"),
        "{s}"
    );
    assert!(
        !units.iter().any(|u| u["id"].as_str().unwrap().starts_with("score:point-robot/focal-pull")),
        "the other runs finished: {s}"
    );
    let train = s["kinds"].as_array().unwrap().iter().find(|k| k["kind"] == "train").unwrap();
    assert_eq!((train["done"].as_u64(), train["failed"].as_u64()), (Some(3), Some(1)), "{s}");
    let md = omrl(&["sweep", "status", o]);
    assert!(String::from_utf8_lossy(&md.stdout).contains("failed: train:point-robot/focal-s1 (log: "));
    let log = fs::read_to_string(out.join("logs/train-1.log")).unwrap();
    assert!(log.contains("run.json"), "{log}");
}

/// Whether some run under `runs` has written its first iteration.
fn an_iteration_is_written(runs: &Path) -> bool {
    fs::read_dir(runs).is_ok_and(|d| {
        d.filter_map(Result::ok)
            .any(|e| fs::read_to_string(e.path().join("progress.jsonl")).is_ok_and(|t| !t.is_empty()))
    })
}

/// Asserts that the local and the cluster sweep wrote the same tables.
fn assert_same_tables(local: &Path, cluster: &Path) {
    for f in ["point-robot/aggregates.csv", "tables.csv", "paper-tables.csv"] {
        assert!(fs::read(local.join(f)).unwrap() == fs::read(cluster.join(f)).unwrap(), "{f} differs");
    }
}

/// The sweep named `name` with `iterations` of 40 steps, long enough for a signal to land inside
/// its training, in `dir`: its file and the local and cluster output directories.
fn long_sweep(dir: &Path, name: &str, iterations: usize) -> (String, std::path::PathBuf, std::path::PathBuf) {
    let text = SWEEP.replace("name = \"pull-vs-focal\"", &format!("name = \"{name}\"")).replace(
        "\"num_iterations\" = 1",
        &format!("\"num_iterations\" = {iterations}\n\"num_train_steps_per_itr\" = 40"),
    );
    (write(dir, "sweep.toml", &text), dir.join("local"), dir.join("cluster"))
}

/// Waits until no job named `name` is queued or running.
fn wait_for(name: &str) {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(600);
    while !Command::new("squeue").args(["-h", "-n", name]).output().unwrap().stdout.is_empty() {
        assert!(std::time::Instant::now() < deadline, "{name} did not finish");
        std::thread::sleep(std::time::Duration::from_millis(300));
    }
}

#[test]
fn a_sweep_scancelled_mid_run_completes_on_resubmission_with_the_same_bytes() {
    if !cluster() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (file, local, cluster) = long_sweep(dir.path(), "cancelled", 6);
    let c = cluster.to_str().unwrap();
    let o = omrl(&["sweep", "run", &file, "--out", c, "--backend", "slurm"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Cancel every job once the first training iteration of some run is written.
    let runs = cluster.join("runs/point-robot-profile");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(600);
    while !an_iteration_is_written(&runs) {
        assert!(std::time::Instant::now() < deadline, "no training started");
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    assert!(Command::new("scancel").args(["-n", "omrl-cancelled-train"]).status().unwrap().success());
    for kind in ["collect", "train", "score", "tables"] {
        wait_for(&format!("omrl-cancelled-{kind}"));
    }
    assert!(!omrl(&["sweep", "status", c]).status.success(), "the cancel left work undone");
    let again = omrl(&["sweep", "run", &file, "--out", c, "--backend", "slurm"]);
    assert!(again.status.success(), "{}", stderr(&again));
    wait_for("omrl-cancelled-tables");
    let status = omrl(&["sweep", "status", c]);
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stdout));
    let o = omrl(&["sweep", "run", &file, "--out", local.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_tables(&local, &cluster);
}

#[test]
fn the_papers_reproduction_on_the_cluster_gives_the_local_tables() {
    if !cluster() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_owned();
    let (data, runs, out, c) = (p("data"), p("runs"), p("local"), p("cluster"));
    let base = ["reproduce", "point-robot", "--profile", "ci", "--seeds", "1", "--tables", "table1"];
    let local = [&base[..], &["--data", &data, "--runs", &runs, "--out", &out, "--quiet"]].concat();
    let o = omrl(&local);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = omrl(&[&base[..], &["--backend", "slurm", "--out", &c]].concat());
    assert!(o.status.success() && stderr(&o).contains("Tables: 1 units"), "{}", stderr(&o));
    wait_for("omrl-point-robot-tables");
    let status = omrl(&["sweep", "status", &c]);
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stdout));
    for f in ["paper-tables.csv", "tables.csv", "point-robot/aggregates.csv"] {
        let (a, b) = (
            fs::read(dir.path().join("local").join(f)).unwrap(),
            fs::read(dir.path().join("cluster").join(f)).unwrap(),
        );
        assert!(
            a == b,
            "{f} differs:\n{}\n---\n{}",
            String::from_utf8_lossy(&a),
            String::from_utf8_lossy(&b)
        );
    }
    let md = fs::read_to_string(dir.path().join("cluster/tables.md")).unwrap();
    assert!(
        md.contains("omrl reproduce point-robot --profile ci --seeds 1 --tables table1 --backend slurm"),
        "{md}"
    );
}

#[test]
fn a_method_that_pre_trains_gets_its_own_chain_of_arrays_on_the_cluster() {
    if !cluster() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let text = SWEEP
        .replace("name = \"pull-vs-focal\"", "name = \"with-corro\"")
        .replace("[\"focal\", \"focal-pull\"]", "[\"focal\", \"corro\"]")
        .replace("seeds = 2", "seeds = 1")
        .replace("\"pull.pull_weight\" = 0.25\n", "");
    let file = write(dir.path(), "sweep.toml", &text);
    let (local, cluster) = (dir.path().join("local"), dir.path().join("cluster"));
    let o = omrl(&["sweep", "run", &file, "--out", local.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let c = cluster.to_str().unwrap();
    let o = omrl(&["sweep", "run", &file, "--out", c, "--backend", "slurm"]);
    assert!(o.status.success() && stderr(&o).contains("Pretrain: 1 units"), "{}", stderr(&o));
    // While the jobs are queued, status says so from squeue, and a second submission is refused.
    let status = omrl(&["sweep", "status", c, "--json"]);
    let s: serde_json::Value = serde_json::from_slice(&status.stdout).unwrap();
    assert!(s["queue"].as_str().unwrap().starts_with("squeue asked"), "{s}");
    assert!(
        s["units"].as_array().unwrap().iter().any(|u| u["state"] == "running" || u["state"] == "pending"),
        "{s}"
    );
    let again = omrl(&["sweep", "run", &file, "--out", c, "--backend", "slurm"]);
    assert!(!again.status.success() && stderr(&again).contains("still queued"), "{}", stderr(&again));
    wait_for("omrl-with-corro-tables");
    let status = omrl(&["sweep", "status", c]);
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stdout));
    // corro's runs: pretrain → train → score in arrays of their own, each after the previous.
    let plan: serde_json::Value =
        serde_json::from_slice(&fs::read(cluster.join("plan.json")).unwrap()).unwrap();
    let train =
        plan["units"].as_array().unwrap().iter().find(|u| u["id"] == "train:point-robot/corro-s0").unwrap();
    assert_eq!(train["after"], serde_json::json!(["collect:point-robot", "pretrain:point-robot/corro-s0"]));
    let jobs: serde_json::Value =
        serde_json::from_slice(&fs::read(cluster.join("slurm/jobs.json")).unwrap()).unwrap();
    let kinds: Vec<&str> = jobs.as_array().unwrap().iter().map(|j| j["kind"].as_str().unwrap()).collect();
    assert_eq!(kinds, ["collect", "train", "score", "pretrain", "train", "score", "tables"]);
    assert!(cluster.join("slurm/train-pretrained.sbatch").is_file());
    assert_same_tables(&local, &cluster);
}

#[test]
fn a_requeued_training_unit_resumes_from_its_sigterm_checkpoint_with_the_same_bytes() {
    if !cluster() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (file, local, cluster) = long_sweep(dir.path(), "requeued", 6);
    let o = omrl(&["sweep", "run", &file, "--out", local.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let c = cluster.to_str().unwrap();
    let o = omrl(&["sweep", "run", &file, "--out", c, "--backend", "slurm"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Once some run has written an iteration, requeue a running training element, as a
    // preemption does: Slurm sends it SIGTERM and queues it again.
    let runs = cluster.join("runs/point-robot-profile");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(600);
    let job = loop {
        let started = an_iteration_is_written(&runs);
        let running = Command::new("squeue")
            .args(["-h", "-r", "-t", "RUNNING", "-n", "omrl-requeued-train", "-o", "%i"])
            .output();
        let first = String::from_utf8_lossy(&running.unwrap().stdout).lines().next().map(str::to_owned);
        // The element may end between squeue and the requeue: then try the next one.
        if let (true, Some(job)) = (started, first)
            && Command::new("scontrol").args(["requeue", &job]).status().unwrap().success()
        {
            break job;
        }
        assert!(std::time::Instant::now() < deadline, "no training element could be requeued");
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    // A requeued job waits a while before it may start again; let it start now.
    let _ = Command::new("scontrol").args(["update", &format!("JobId={job}"), "StartTime=now"]).status();
    wait_for("omrl-requeued-tables");
    let status = omrl(&["sweep", "status", c]);
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stdout));
    let index = job.rsplit('_').next().unwrap();
    let log = fs::read_to_string(cluster.join(format!("logs/train-{index}.log"))).unwrap();
    assert!(log.contains("interrupted by a signal"), "{log}");
    assert_same_tables(&local, &cluster);
}
