//! Every kernel path this CPU can run (`portable`, `avx2`, and `avx512` where present) gives the
//! same bytes end to end: a `ci` Point-Robot collection, a `ci` training run of every method with
//! its checkpoints, and evaluations from the checkpoint (docs/determinism.md §How it is tested).
//! This is the machine-independence proof that needs no second machine: the paths differ exactly
//! as two CPUs would (vector width, tile shape, which instructions), and only wall-clock fields
//! may differ.
//!
//! The file is its own test binary, so forcing a path here cannot slow other tests.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Mutex;

use omrl_agents::protocol::Protocol;
use omrl_bench::train::{
    RunSpec, TestProtocol, TrainOptions, evaluate_protocol, load_checkpoint, reopen, train,
};
use omrl_kernels::isa::{self, Isa};
use omrl_tests::{ci_store, first_difference, timeless_tree};

/// Serialises the tests of this file: the forced path is process-wide.
static FORCED_PATH: Mutex<()> = Mutex::new(());

fn options(data: &Path, run: &Path, method: &str) -> TrainOptions {
    TrainOptions {
        data: data.to_path_buf(),
        family: None,
        method: method.into(),
        seed: 0,
        profile: "ci".into(),
        out: run.to_path_buf(),
        resume: false,
        max_iterations: None,
        progress: false,
    }
}

/// Collects, trains every registered method and evaluates each from its checkpoint, in `work`.
fn everything(work: &Path) {
    let data = work.join("data");
    ci_store(&data, "point-robot");
    for spec in omrl_agents::methods::REGISTRY {
        let run = work.join(spec.name);
        train(&options(&data, &run, spec.name)).unwrap();
        let spec = RunSpec::read(&run).unwrap();
        let inputs = reopen(&spec, None).unwrap();
        let (learner, _) = load_checkpoint(&run, &spec).unwrap().unwrap();
        let policy = learner.eval_policy();
        for protocol in [TestProtocol::Reference(Protocol::Np), TestProtocol::Idaq] {
            let r = evaluate_protocol(&policy, &inputs, &spec, protocol, &inputs.data.test_tasks, 2).unwrap();
            let per_task: Vec<(usize, f64)> = r.tasks.iter().map(|t| (t.task, t.final_return)).collect();
            let json = serde_json::json!({ "average": r.average_return, "per_task": per_task });
            std::fs::write(run.join(format!("eval-{protocol}.json")), json.to_string()).unwrap();
        }
    }
}

#[test]
fn every_kernel_path_writes_the_same_bytes() {
    let _serial = FORCED_PATH.lock().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let work = dir.path().join("work");
    let mut trees: Vec<(Isa, BTreeMap<String, Vec<u8>>)> = Vec::new();
    for path in isa::available() {
        isa::force(Some(path));
        assert_eq!(isa::active(), path);
        everything(&work);
        trees.push((path, timeless_tree(&work)));
        std::fs::remove_dir_all(&work).unwrap();
    }
    isa::force(None);
    let (first, reference) = &trees[0];
    assert!(reference.keys().any(|k| k.ends_with(".bpk")) && reference.len() > 20, "{:?}", reference.keys());
    for (path, tree) in &trees[1..] {
        if let Some(file) = first_difference(reference, tree) {
            panic!("{} and {} wrote different bytes in {file}", first.name(), path.name());
        }
    }
    eprintln!("kernel paths compared: {:?}", trees.iter().map(|(p, _)| p.name()).collect::<Vec<_>>());
}

/// A run stopped on one machine and resumed on another ends with the same bytes as one that never
/// stopped: here the first iteration runs on the slowest path and the rest on the fastest.
#[test]
fn a_run_resumed_on_another_kernel_path_continues_to_the_same_bits() {
    let _serial = FORCED_PATH.lock().unwrap();
    let (slow, fast) = (Isa::Portable, isa::detected());
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    ci_store(&data, "point-robot");
    let (straight, resumed) = (dir.path().join("straight"), dir.path().join("resumed"));
    isa::force(Some(fast));
    train(&options(&data, &straight, "csro")).unwrap();
    isa::force(Some(slow));
    train(&TrainOptions { max_iterations: Some(1), ..options(&data, &resumed, "csro") }).unwrap();
    isa::force(Some(fast));
    train(&TrainOptions { resume: true, ..options(&data, &resumed, "csro") }).unwrap();
    isa::force(None);
    let (a, b) = (timeless_tree(&straight), timeless_tree(&resumed));
    if let Some(file) = first_difference(&a, &b) {
        panic!("{} then {} differs from {} alone in {file}", slow.name(), fast.name(), fast.name());
    }
}
