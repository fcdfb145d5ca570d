//! End-to-end training with the `ci` profile on `ci` stores: the insta snapshot of a run
//! (losses and returns, full precision) for every method on Point-Robot, Ant-Goal and
//! Humanoid-Dir, exact resume, and `omrl eval`'s protocols.

use std::path::{Path, PathBuf};

use omrl_agents::protocol::Protocol;
use omrl_bench::train::{
    Interrupted, IterationRecord, RunSpec, TestProtocol, TrainOptions, evaluate_protocol, load_checkpoint,
    reopen, train, train_until,
};

fn store(dir: &Path, family: &str) -> PathBuf {
    let out = dir.join(format!("data-{family}"));
    omrl_tests::ci_store(&out, family);
    out
}

fn options(data: &Path, out: &Path, seed: u64) -> TrainOptions {
    TrainOptions {
        data: data.to_path_buf(),
        family: None,
        method: "csro".into(),
        seed,
        profile: "ci".into(),
        out: out.to_path_buf(),
        resume: false,
        max_iterations: None,
        progress: false,
    }
}

/// The records with wall times zeroed: what must be a pure function of (config, seed).
fn timeless(records: &[IterationRecord]) -> Vec<IterationRecord> {
    records.iter().map(|r| IterationRecord { train_time_s: 0.0, eval_time_s: 0.0, ..r.clone() }).collect()
}

#[test]
fn ci_point_robot_run_snapshot_and_exact_resume() {
    let dir = tempfile::tempdir().unwrap();
    let data = store(dir.path(), "point-robot");
    let straight = train(&options(&data, &dir.path().join("straight"), 0)).unwrap();
    assert_eq!(straight.iterations_done, 2);
    insta::assert_json_snapshot!("ci_point_robot_csro_run", snapshot_of(&straight.records));
    // Every file the run wrote (checkpoint included), by sha256, wall-clock fields blanked.
    insta::assert_json_snapshot!(
        "ci_point_robot_csro_files",
        omrl_tests::tree_digests(&dir.path().join("straight"), dir.path())
    );

    // One iteration, stop, resume: the same records and the same final policy.
    let run = dir.path().join("interrupted");
    let first = train(&TrainOptions { max_iterations: Some(1), ..options(&data, &run, 0) }).unwrap();
    assert_eq!(first.iterations_done, 1);
    let resumed = train(&TrainOptions { resume: true, ..options(&data, &run, 0) }).unwrap();
    assert_eq!(timeless(&resumed.records), timeless(&straight.records));

    // Another seed is another run, and resuming under it is refused.
    let err = train(&TrainOptions { resume: true, ..options(&data, &run, 1) }).unwrap_err().to_string();
    assert!(err.contains("run.json") && err.contains("different run"), "{err}");
    let other = train(&options(&data, &dir.path().join("seed1"), 1)).unwrap();
    assert_ne!(timeless(&other.records), timeless(&straight.records));

    // `omrl eval`'s path: every protocol on test and train tasks from the checkpoint.
    let spec = RunSpec::read(&run).unwrap();
    let inputs = reopen(&spec, None).unwrap();
    let (learner, _) = load_checkpoint(&run, &spec).unwrap().unwrap();
    let policy = learner.eval_policy();
    let protocols = Protocol::ALL.map(TestProtocol::Reference).into_iter().chain([TestProtocol::Idaq]);
    for protocol in protocols {
        for tasks in [&inputs.data.test_tasks, &inputs.data.train_tasks] {
            let r = evaluate_protocol(&policy, &inputs, &spec, protocol, tasks, 5).unwrap();
            assert_eq!(r.tasks.len(), tasks.len());
            assert!(
                r.average_return.is_finite() && r.average_return < 0.0,
                "{protocol}: {}",
                r.average_return
            );
        }
    }
}

/// The records of a run as snapshot JSON at full precision (the same bits on every machine,
/// docs/determinism.md), wall times dropped.
fn snapshot_of(records: &[IterationRecord]) -> Vec<serde_json::Value> {
    records
        .iter()
        .map(|r| {
            let mut v = serde_json::to_value(r).unwrap();
            let o = v.as_object_mut().unwrap();
            o.remove("train_time_s");
            o.remove("eval_time_s");
            v
        })
        .collect()
}

#[test]
fn ci_point_robot_snapshot_of_every_other_method() {
    let dir = tempfile::tempdir().unwrap();
    let data = store(dir.path(), "point-robot");
    for spec in omrl_agents::methods::REGISTRY.iter().filter(|m| m.name != "csro") {
        let out = dir.path().join(spec.name);
        let report = train(&TrainOptions { method: spec.name.into(), ..options(&data, &out, 0) }).unwrap();
        insta::assert_json_snapshot!(
            format!("ci_point_robot_{}_run", spec.name),
            snapshot_of(&report.records)
        );
        assert_eq!(out.join("pretrain.json").is_file(), spec.pretrains, "{}", spec.name);
        if spec.pretrains {
            // Pre-training alone (a sweep's pretrain unit) is checkpointed, and the run goes on
            // from that checkpoint with the same bits.
            let split = dir.path().join(format!("{}-pretrained", spec.name));
            let opts = TrainOptions { method: spec.name.into(), ..options(&data, &split, 0) };
            let pre = train(&TrainOptions { max_iterations: Some(0), ..opts.clone() }).unwrap();
            assert!(pre.records.is_empty() && split.join("checkpoint").is_dir(), "{}", spec.name);
            let rest = train(&TrainOptions { resume: true, ..opts }).unwrap();
            assert_eq!(timeless(&rest.records), timeless(&report.records), "{}", spec.name);
        }
    }
}

#[test]
fn a_run_stopped_inside_an_iteration_resumes_to_the_same_bits() {
    let dir = tempfile::tempdir().unwrap();
    let data = store(dir.path(), "point-robot");
    let straight = train(&options(&data, &dir.path().join("straight"), 0)).unwrap();
    // The ci profile has 4 steps per iteration. Stop after step 3 (inside the first iteration),
    // after step 4 (its training done, its evaluation not), after its evaluation (the boundary:
    // the stop is asked again at step 4 once the iteration is written) and after step 8,
    // resuming each time.
    let run = dir.path().join("stopped");
    let opts = options(&data, &run, 0);
    for (n, stop_at) in [3u64, 4, 4, 8].into_iter().enumerate() {
        let err =
            train_until(&TrainOptions { resume: n > 0, ..opts.clone() }, &mut |s| s == stop_at).unwrap_err();
        let interrupted = err.downcast_ref::<Interrupted>().unwrap_or_else(|| panic!("{err:#}"));
        assert_eq!(interrupted.step, stop_at);
        let spec = RunSpec::read(&run).unwrap();
        let (learner, _) = load_checkpoint(&run, &spec).unwrap().unwrap();
        assert_eq!(learner.steps(), stop_at);
    }
    let resumed = train(&TrainOptions { resume: true, ..opts }).unwrap();
    assert_eq!(timeless(&resumed.records), timeless(&straight.records));
}

#[test]
fn a_run_stopped_in_pre_training_resumes_to_the_same_bits() {
    let dir = tempfile::tempdir().unwrap();
    let data = store(dir.path(), "point-robot");
    let pretrain_record = |run: &Path| omrl_tests::timeless_tree(run).remove("pretrain.json").unwrap();
    // ci's CORRO asks at each of its 6 CVAE and 6 InfoNCE steps: stopped at InfoNCE step 3;
    // BOReL asks at the end of each epoch: stopped after its one epoch.
    for (method, stop_at) in [("corro", 9), ("borel", 1)] {
        let straight_run = dir.path().join(format!("{method}-straight"));
        let straight =
            train(&TrainOptions { method: method.into(), ..options(&data, &straight_run, 0) }).unwrap();
        let run = dir.path().join(format!("{method}-stopped"));
        let opts = TrainOptions { method: method.into(), ..options(&data, &run, 0) };
        let mut asked = 0;
        let err = train_until(&opts, &mut |_| {
            asked += 1;
            asked >= stop_at
        })
        .unwrap_err();
        assert!(
            format!("{err:#}").contains("pretrain-save") && format!("{err:#}").contains("--resume"),
            "{err:#}"
        );
        assert!(
            run.join("pretrain-save/checksums.json").is_file() && !run.join("checkpoint").exists(),
            "{method}"
        );
        let resumed = train(&TrainOptions { resume: true, ..opts }).unwrap();
        assert!(!run.join("pretrain-save").exists(), "{method}: the checkpoint replaces the save");
        assert_eq!(pretrain_record(&run), pretrain_record(&straight_run), "{method}");
        assert_eq!(timeless(&resumed.records), timeless(&straight.records), "{method}");
    }
}

/// The run's test-task returns with an IID context (the offline protocol) and with
/// OOD-behaviour contexts (docs/protocols.md §4.8), after checking that the latter came from
/// the last checkpoint of each of the 40 tasks (the ci profile's locomotion setting).
fn iid_and_ood(run: &Path) -> (f64, f64) {
    let spec = RunSpec::read(run).unwrap();
    let inputs = reopen(&spec, None).unwrap();
    let (learner, _) = load_checkpoint(run, &spec).unwrap().unwrap();
    let score =
        |p| evaluate_protocol(&learner.eval_policy(), &inputs, &spec, p, &inputs.data.test_tasks, 5).unwrap();
    let ood = score(TestProtocol::OodBehaviour);
    assert_eq!(ood.context_sources.len(), 40);
    assert_eq!(ood.context_sources[39], "task 39 @ 800");
    assert!(ood.tasks.iter().all(|t| t.runs.len() == 40 && t.runs.iter().all(|r| r.trajectories.len() == 1)));
    (score(TestProtocol::Reference(Protocol::Offline)).average_return, ood.average_return)
}

#[test]
fn ci_cheetah_run_with_brac_trains_and_evaluates() {
    let dir = tempfile::tempdir().unwrap();
    let data = store(dir.path(), "cheetah-vel");
    let report = train(&options(&data, &dir.path().join("run"), 0)).unwrap();
    let last = report.records.last().unwrap();
    assert!(last.stats.dual_critic_loss.is_some() && last.stats.div_estimate.is_some());
    let eval = last.eval.as_ref().unwrap();
    assert_eq!(eval.np.per_task.len(), 10);
    assert!(eval.offline.average_return.is_finite());
    let (iid, ood) = iid_and_ood(&dir.path().join("run"));
    assert!(iid.is_finite() && ood.is_finite() && iid != ood, "{iid} {ood}");
}

#[test]
fn ci_ant_goal_run_snapshot_and_evaluation() {
    let dir = tempfile::tempdir().unwrap();
    let data = store(dir.path(), "ant-goal");
    let run = dir.path().join("run");
    let report = train(&options(&data, &run, 0)).unwrap();
    insta::assert_json_snapshot!("ci_ant_goal_csro_run", snapshot_of(&report.records));
    // The family's reference config reached the run where the ci profile does not shrink it.
    let spec = RunSpec::read(&run).unwrap();
    let saved: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(saved["config"]["csro"]["club_loss_weight"].as_f64(), Some(50.0));
    let eval = report.records.last().unwrap().eval.as_ref().unwrap();
    assert_eq!(eval.np.per_task.len(), 10);
    let inputs = reopen(&spec, None).unwrap();
    let (learner, _) = load_checkpoint(&run, &spec).unwrap().unwrap();
    let r = evaluate_protocol(
        &learner.eval_policy(),
        &inputs,
        &spec,
        TestProtocol::Reference(Protocol::Offline),
        &inputs.data.test_tasks,
        5,
    )
    .unwrap();
    assert!(r.average_return.is_finite() && r.average_return < 0.0, "{}", r.average_return);
    // Every other method trains on the same store, each with its snapshot.
    snapshot_every_method("ant_goal", &data, dir.path(), &["csro"]);
    // UNICORN against CSRO with IID and OOD-behaviour contexts (docs/protocols.md §4.8).
    for r in [run, dir.path().join("unicorn")] {
        let (iid, ood) = iid_and_ood(&r);
        assert!(iid.is_finite() && ood.is_finite() && iid != ood, "{}: {iid} {ood}", r.display());
    }
}

/// Trains every registered method but `except` on `data` at ci, each into `dir/METHOD`, and
/// snapshots its records as `ci_{label}_{METHOD}_run`; each run's last evaluation covers the 10
/// test tasks.
fn snapshot_every_method(label: &str, data: &Path, dir: &Path, except: &[&str]) {
    for method in omrl_agents::methods::REGISTRY.iter().filter(|m| !except.contains(&m.name)) {
        let out = dir.join(method.name);
        let report = train(&TrainOptions { method: method.name.into(), ..options(data, &out, 0) }).unwrap();
        insta::assert_json_snapshot!(format!("ci_{label}_{}_run", method.name), snapshot_of(&report.records));
        let eval = report.records.last().and_then(|r| r.eval.as_ref()).expect("an evaluated iteration");
        assert_eq!(eval.np.per_task.len(), 10, "{}", method.name);
    }
}

#[test]
fn ci_humanoid_dir_every_method_trains_evaluates_and_snapshots() {
    let dir = tempfile::tempdir().unwrap();
    let data = store(dir.path(), "humanoid-dir");
    snapshot_every_method("humanoid_dir", &data, dir.path(), &[]);
    // The family's reference config reached the runs, and the ci profile's one iteration.
    let run = dir.path().join("csro");
    let spec = RunSpec::read(&run).unwrap();
    assert_eq!(spec.config.num_iterations, 1);
    let saved: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(saved["config"]["csro"]["club_loss_weight"].as_f64(), Some(50.0));
    // `omrl eval`'s path from the checkpoint: the alive bonus makes every return positive.
    let inputs = reopen(&spec, None).unwrap();
    let (learner, _) = load_checkpoint(&run, &spec).unwrap().unwrap();
    let offline = TestProtocol::Reference(Protocol::Offline);
    let r = evaluate_protocol(&learner.eval_policy(), &inputs, &spec, offline, &inputs.data.test_tasks, 5)
        .unwrap();
    assert!(r.average_return.is_finite() && r.average_return > 0.0, "{}", r.average_return);
}
