//! The `omrl` binary end to end: collect → verify → inspect → export, and clear errors on bad
//! input (exit status 1 and a message naming the file or argument).

use std::fs;
use std::path::Path;
use std::process::{Command, Output};

fn omrl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_omrl-under-test")).args(args).output().expect("omrl runs")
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
    let data = omrl_bench::store::Store::open(&store).unwrap().manifest().data_checksum();
    assert!(stdout(&o).contains(&format!("data checksum {data}")), "{}", stdout(&o));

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
fn envs_lists_every_family_and_says_where_the_reference_zeroed_contact_forces() {
    let o = omrl(&["envs"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    for family in omrl_sim::families() {
        assert!(text.contains(&format!("| {} |", family.name())), "{}:\n{text}", family.name());
    }
    assert!(
        text.contains("- `ant-goal`: contact cost 0") && text.contains("- `humanoid-dir`: impact cost 0"),
        "{text}"
    );
    assert!(
        text.contains("- `ant-goal-contacts`: contact cost from the engine's contact forces")
            && text.contains("- `humanoid-dir-contacts`: impact cost and the observation's `cfrc_ext` from"),
        "{text}"
    );
}

#[test]
fn locomotion_families_collect_with_the_same_command() {
    for family in ["hopper-rand-params", "humanoid-dir", "ant-goal-contacts"] {
        let dir = tempfile::tempdir().unwrap();
        let s = dir.path().to_str().unwrap();
        let o = omrl(&["collect", family, "--profile", "ci", "--tasks", "1", "--quiet", "--out", s]);
        assert!(o.status.success(), "{}", stderr(&o));
        let o = omrl(&["dataset", "verify", s]);
        assert!(
            o.status.success() && stdout(&o).contains(&format!("1 `{family}` task file(s)")),
            "{}",
            stdout(&o)
        );
        let o = omrl(&["dataset", "inspect", s]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
}

#[test]
fn a_schedule_without_checkpoints_is_an_error_not_an_empty_store() {
    let dir = tempfile::tempdir().unwrap();
    let ci =
        fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../benchmark/profiles/ci.toml")).unwrap();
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

/// A ci store of all 40 Point-Robot tasks (the trainer needs the 30 train and 10 test tasks).
fn collect_ci_all(out: &Path) {
    let o = omrl(&[
        "collect",
        "point-robot",
        "--profile",
        "ci",
        "--jobs",
        "2",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// progress.jsonl without the wall-time fields.
fn timeless_progress(run: &Path) -> Vec<serde_json::Value> {
    fs::read_to_string(run.join("progress.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            let o = v.as_object_mut().unwrap();
            o.remove("train_time_s");
            o.remove("eval_time_s");
            v
        })
        .collect()
}

#[test]
fn train_killed_with_sigkill_or_stopped_with_sigterm_resumes_to_the_same_bits() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("store");
    collect_ci_all(&store);
    // The ci profile with 6 iterations of 20 steps, so the kill lands mid-run.
    let ci = include_str!("../../benchmark/profiles/ci.toml");
    let text = ci.replacen(
        "num_iterations = 2\nnum_train_steps_per_itr = 4",
        "num_iterations = 6\nnum_train_steps_per_itr = 20",
        1,
    );
    assert_ne!(text, ci);
    let profile = dir.path().join("long.toml");
    fs::write(&profile, text).unwrap();
    let args = |out: &Path| -> Vec<String> {
        [
            "train",
            "--data",
            store.to_str().unwrap(),
            "--profile",
            profile.to_str().unwrap(),
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ]
        .map(String::from)
        .to_vec()
    };
    let straight = dir.path().join("straight");
    let o = Command::new(env!("CARGO_BIN_EXE_omrl-under-test")).args(args(&straight)).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));

    let killed = dir.path().join("killed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_omrl-under-test")).args(args(&killed)).spawn().unwrap();
    let progress = killed.join("progress.jsonl");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while fs::read_to_string(&progress).map_or(0, |t| t.lines().count()) < 2 {
        assert!(std::time::Instant::now() < deadline, "no checkpoint within 2 minutes");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let done = timeless_progress(&killed).len();
    assert!(done < 6, "the run finished before the kill; make it longer");

    // Without --resume the non-empty directory is refused; with it the run completes.
    let o = Command::new(env!("CARGO_BIN_EXE_omrl-under-test")).args(args(&killed)).output().unwrap();
    assert!(!o.status.success() && stderr(&o).contains("--resume"), "{}", stderr(&o));
    let mut resume = args(&killed);
    resume.retain(|a| a != "--quiet");
    resume.push("--resume".into());
    let o = Command::new(env!("CARGO_BIN_EXE_omrl-under-test")).args(&resume).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    // Not on a terminal, progress is one line per iteration instead of a bar.
    assert!(stderr(&o).contains("iteration 6/6"), "{}", stderr(&o));
    assert_eq!(timeless_progress(&killed), timeless_progress(&straight));

    // SIGTERM (what Slurm sends before SIGKILL) checkpoints at the next step and says how to go
    // on; the resumed run has the same bits (docs/robustness.md §Interruption).
    let terminated = dir.path().join("terminated");
    let progress = terminated.join("progress.jsonl");
    let o = sigterm_when(&args(&terminated), || fs::read_to_string(&progress).is_ok_and(|t| !t.is_empty()));
    assert!(
        stderr(&o).contains("interrupted by a signal") && stderr(&o).contains("--resume"),
        "{}",
        stderr(&o)
    );
    assert!(timeless_progress(&terminated).len() < 6);
    let mut resume = args(&terminated);
    resume.push("--resume".into());
    let o = Command::new(env!("CARGO_BIN_EXE_omrl-under-test")).args(&resume).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(timeless_progress(&terminated), timeless_progress(&straight));

    // eval writes its result file; report renders the run.
    let k = killed.to_str().unwrap();
    let o = omrl(&["eval", k, "--protocol", "np"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let result: serde_json::Value =
        serde_json::from_slice(&fs::read(killed.join("eval/np-test.json")).unwrap()).unwrap();
    assert_eq!(result["tasks"].as_array().unwrap().len(), 10);
    // Budget, t_r and repeats as options: their own result file, with those settings.
    let o =
        omrl(&["eval", k, "--protocol", "np", "--budget", "40", "--random-steps", "20", "--repeats", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let custom: serde_json::Value =
        serde_json::from_slice(&fs::read(killed.join("eval/np-test-b40-t20-r1.json")).unwrap()).unwrap();
    assert_eq!(
        (custom["config"]["num_steps_per_eval"].as_u64(), custom["config"]["num_evals"].as_u64()),
        (Some(40), Some(1))
    );
    let o = omrl(&["eval", k, "--protocol", "np", "--budget", "0"]);
    assert!(!o.status.success() && stderr(&o).contains("--budget"), "{}", stderr(&o));
    let o = omrl(&["report", k]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(killed.join("report.md").is_file() && killed.join("curves.svg").is_file());
}

/// Runs `omrl args`, sends it SIGTERM once `ready()`, and returns how it ended (which must be a
/// failure: it was stopped before it finished).
fn sigterm_when(args: &[String], ready: impl Fn() -> bool) -> Output {
    let child = Command::new(env!("CARGO_BIN_EXE_omrl-under-test"))
        .args(args)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while !ready() {
        assert!(std::time::Instant::now() < deadline, "not ready to be stopped within 2 minutes");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGTERM) }, 0);
    let o = child.wait_with_output().unwrap();
    assert!(!o.status.success(), "omrl finished before the signal; give it more work");
    o
}

#[test]
fn collect_stopped_with_sigterm_keeps_finished_tasks_and_completes_to_the_same_store() {
    let dir = tempfile::tempdir().unwrap();
    let straight = dir.path().join("straight");
    collect_ci_all(&straight);
    let store = dir.path().join("stopped");
    let args = [
        "collect",
        "point-robot",
        "--profile",
        "ci",
        "--jobs",
        "1",
        "--quiet",
        "--out",
        store.to_str().unwrap(),
    ];
    let written = || (0..40).filter(|&t| store.join(omrl_bench::store::task_file_name(t)).is_file()).count();
    let o = sigterm_when(&args.map(String::from), || written() >= 2);
    assert!(
        stderr(&o).contains("interrupted by a signal") && stderr(&o).contains("dropped"),
        "{}",
        stderr(&o)
    );
    assert!(written() < 40);
    let o = omrl(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let manifest = |d: &Path| -> serde_json::Value {
        serde_json::from_slice(&fs::read(d.join(omrl_bench::store::MANIFEST)).unwrap()).unwrap()
    };
    assert_eq!(manifest(&store)["checksum"], manifest(&straight)["checksum"]);
    assert!(omrl(&["dataset", "verify", store.to_str().unwrap()]).status.success());
}

#[test]
fn train_and_eval_reject_bad_input_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let store = dir.path().join("store");
    collect_ci_all(&store);
    let s = store.to_str().unwrap();
    let out = dir.path().join("run");
    let o = dir.path().join("o");
    let r = out.to_str().unwrap();
    let cases: [(Vec<&str>, &str); 4] = [
        (vec!["train", "--data", s, "--method", "pearl", "--out", r], "unknown method `pearl`"),
        (vec!["train", "--data", s, "--env", "cheetah-vel", "--out", r], "holds `point-robot`"),
        (vec!["train", "--data", o.to_str().unwrap(), "--out", r], "manifest.json"),
        (vec!["eval", o.to_str().unwrap(), "--protocol", "np"], "run.json"),
    ];
    for (args, expect) in cases {
        let o = omrl(&args);
        assert!(!o.status.success() && stderr(&o).contains(expect), "{args:?}: {}", stderr(&o));
    }
    let o = omrl(&["eval", r, "--protocol", "npp"]);
    assert!(!o.status.success() && stderr(&o).contains("npp"), "{}", stderr(&o));
}

/// A reader that closes the pipe early (`omrl envs | head -1`) ends omrl quietly, not with a
/// panic in `println!`.
#[cfg(unix)]
#[test]
fn a_closed_stdout_pipe_is_not_a_panic() {
    use std::io::Read;
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_omrl-under-test"))
        .arg("methods")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    child.wait().unwrap();
    assert!(!err.contains("panicked"), "{err}");
}

/// `omrl bench eval` times the protocol's env steps and reports them as JSON.
#[test]
fn bench_eval_reports_its_steps() {
    let o = omrl(&["bench", "eval", "--profile", "ci", "--runs", "1", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(rows[0]["family"], "point-robot");
    assert!(rows[0]["env_steps"].as_u64().unwrap() > 0);
    assert!(rows[0]["us_per_step"].as_f64().unwrap() > 0.0);
}

/// `omrl bench mlp --out` writes each workload's batch, weights and losses for the numerics check
/// against PyTorch; an output path that cannot be a directory is an error naming it.
#[test]
fn bench_mlp_writes_its_trace() {
    let dir = tempfile::tempdir().unwrap();
    let o = omrl(&["bench", "mlp", "--steps", "1", "--json", "--out", dir.path().to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let a = dir.path().join("mlp-A");
    let trace: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("trace.json")).unwrap()).unwrap();
    assert_eq!(trace["widths"], serde_json::json!([40, 256, 256, 256, 1]));
    assert_eq!(trace["losses"].as_array().unwrap().len(), 1);
    assert!(trace["losses"][0].as_f64().unwrap() > 0.0);
    let size = |file: &str| std::fs::metadata(a.join(file)).unwrap().len();
    assert_eq!(size("x.f32"), 4096 * 40 * 4);
    assert_eq!(size("initial-w0.f32"), 40 * 256 * 4);
    assert_eq!(size("trained-b3.f32"), 4);
    assert_ne!(
        std::fs::read(a.join("initial-w0.f32")).unwrap(),
        std::fs::read(a.join("trained-w0.f32")).unwrap()
    );
    let file = dir.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let bad = omrl(&["bench", "mlp", "--steps", "1", "--out", file.to_str().unwrap()]);
    assert!(!bad.status.success());
    assert!(stderr(&bad).contains("a-file"), "{}", stderr(&bad));
}

/// `omrl bench sac --out` writes what PyTorch needs to repeat the updates: the networks before and
/// after, each update's minibatch and noise, and the logged losses; a path that is a file is an
/// error naming it.
#[test]
fn bench_sac_writes_its_trace() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let o = omrl(&["bench", "sac", "--profile", "fast", "--iters", "2", "--json", "--out", out]);
    assert!(o.status.success(), "{}", stderr(&o));
    let d = dir.path().join("sac-fast");
    let trace: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("trace.json")).unwrap()).unwrap();
    assert_eq!(trace["sac"]["hidden_dim"], 256);
    let updates = trace["updates"].as_array().unwrap();
    assert_eq!(updates.len(), 2);
    assert!(updates.iter().all(|u| u["critic_loss"].as_f64().unwrap() > 0.0 && u["actor_updated"] == true));
    let size = |file: &str| std::fs::metadata(d.join(file)).unwrap().len();
    assert_eq!(size("obs.f32"), 2 * 256 * 2 * 4);
    assert_eq!(size("rewards.f32"), 2 * 256 * 4);
    assert_eq!(size("actor-noise.f32"), 2 * 256 * 2 * 4);
    assert_eq!(size("initial-q2-target-w1.f32"), 256 * 256 * 4);
    assert_ne!(
        std::fs::read(d.join("initial-actor-w0.f32")).unwrap(),
        std::fs::read(d.join("trained-actor-w0.f32")).unwrap()
    );
    let file = dir.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let bad = omrl(&["bench", "sac", "--profile", "fast", "--iters", "1", "--out", file.to_str().unwrap()]);
    assert!(!bad.status.success());
    assert!(stderr(&bad).contains("a-file"), "{}", stderr(&bad));
}

/// `OMRL_ISA` forces a kernel path (docs/determinism.md): an unknown name is refused with the
/// variable, the value and the choices; a path this CPU has is accepted.
#[test]
fn a_forced_kernel_path_is_checked_at_start_up() {
    let run = |value: &str| {
        Command::new(env!("CARGO_BIN_EXE_omrl-under-test"))
            .arg("envs")
            .env("OMRL_ISA", value)
            .output()
            .unwrap()
    };
    let bad = run("sse9");
    assert!(!bad.status.success());
    let e = stderr(&bad);
    assert!(e.contains("OMRL_ISA=sse9") && e.contains("portable") && e.contains("avx2"), "{e}");
    let good = run("portable");
    assert!(good.status.success(), "{}", stderr(&good));
    assert!(stdout(&good).contains("point-robot"));
}
