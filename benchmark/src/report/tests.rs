//! Reports of hand-written run directories built from the real record types.

use std::path::{Path, PathBuf};

use omrl_agents::backbone::MetaConfig;
use omrl_agents::backbone::{Logged, StepStats, Summary};
use omrl_agents::protocol::{Protocol, ProtocolConfig, ProtocolResult, TaskResult};

use super::document::machine_from_cpuinfo;
use super::*;
use crate::profile::TrainerProfile;
use crate::train::data::DataSummary;
use crate::train::{
    EVAL_DIR, IterationEval, IterationRecord, PROGRESS_JSONL, ProtocolSummary, RUN_FILE, RUN_SCHEMA_VERSION,
    RunSpec, progress_jsonl,
};

fn spec(family: &str, seed: u64) -> RunSpec {
    RunSpec {
        schema_version: RUN_SCHEMA_VERSION,
        family: family.into(),
        method: "csro".into(),
        seed,
        profile: "ci".into(),
        config: MetaConfig::reference("point-robot").unwrap(),
        protocol: ProtocolConfig::reference("point-robot").unwrap(),
        trainer: TrainerProfile::default(),
        data_dir: "data/point-robot".into(),
        data_checksum: "0123456789abcdef0123456789abcdef".into(),
        data_profile: "fast".into(),
        data: DataSummary {
            checkpoints: vec![2000, 2200],
            episodes_per_checkpoint: [1, 1],
            transitions_per_task: [40, 40],
        },
        omrl_version: "0.1.0".into(),
        git_revision: "feedfacecafebeef00112233-dirty".into(),
    }
}

fn summary(average_return: f64) -> ProtocolSummary {
    ProtocolSummary {
        average_return,
        curve: vec![average_return - 1.0, average_return],
        per_task: vec![(0, average_return)],
    }
}

/// An iteration record; `eval` is (np, online, offline).
fn record(epoch: usize, eval: Option<[f64; 3]>) -> IterationRecord {
    let s = Summary { mean: 0.5, std: 0.1, max: 1.0, min: 0.0 };
    let stats = StepStats {
        z_mean_train: vec![0.1, -0.2],
        z_variance_train: 0.3,
        task_idx: 4,
        method_losses: Logged(vec![("club_model_loss".into(), Some(1.0)), ("z_loss".into(), Some(2.0))]),
        qf_loss: 3.0,
        vf_loss: 4.0,
        policy_loss: -1.0,
        dual_critic_loss: None,
        q_predictions: s,
        v_predictions: s,
        log_pis: s,
        policy_mu: s,
        policy_log_std: s,
        alpha: 0.0,
        div_estimate: None,
    };
    let eval = eval.map(|[np, online, offline]| IterationEval {
        online: summary(online),
        offline: summary(offline),
        np: summary(np),
    });
    IterationRecord {
        epoch,
        train_steps: 100 * (epoch as u64 + 1),
        stats,
        eval,
        train_time_s: 10.0,
        eval_time_s: 2.5,
    }
}

fn write_run(dir: &Path, spec: &RunSpec, records: &[IterationRecord]) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join(RUN_FILE), serde_json::to_string_pretty(spec).unwrap()).unwrap();
    std::fs::write(dir.join(PROGRESS_JSONL), progress_jsonl(records)).unwrap();
}

fn write_eval(dir: &Path, protocol: Protocol, tasks: &str, average_return: f64, curve: Vec<f64>) {
    let result = ProtocolResult {
        protocol: protocol.to_string(),
        seed: 7,
        config: ProtocolConfig::reference("point-robot").unwrap(),
        tasks: vec![TaskResult {
            task: 0,
            final_return: average_return,
            all_returns: curve.clone(),
            runs: vec![],
        }],
        average_return,
        average_curve: curve,
        context_sources: Vec::new(),
    };
    std::fs::create_dir_all(dir.join(EVAL_DIR)).unwrap();
    let path = dir.join(EVAL_DIR).join(format!("{protocol}-{tasks}.json"));
    std::fs::write(path, serde_json::to_string(&result).unwrap()).unwrap();
}

/// Three seeds: epoch 0 evaluated, epoch 1 evaluated last, epoch 2 not evaluated.
fn three_runs(root: &Path) -> Vec<PathBuf> {
    let last = [[-6.0, -9.0, -4.0], [-7.0, -10.0, -4.5], [-8.0, -11.0, -5.0]];
    (0..3)
        .map(|i| {
            let dir = root.join(format!("seed{i}"));
            let records = [record(0, Some([-30.0, -30.0, -30.0])), record(1, Some(last[i])), record(2, None)];
            write_run(&dir, &spec("point-robot", i as u64), &records);
            dir
        })
        .collect()
}

fn row<'a>(report: &'a Report, tasks: &str, p: Protocol) -> &'a table::Row {
    report.rows.iter().find(|r| r.tasks == tasks && r.protocol == p).unwrap()
}

#[test]
fn three_seeds_give_mean_and_sample_std_by_hand() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = three_runs(tmp.path());
    let out = tmp.path().join("report");
    let w = write_report(&runs, Some(&out)).unwrap();
    let r = &w.report;
    // np: -6, -7, -8 → mean -7, deviations 1, 0, 1 → sample variance 2 / 2 = 1.
    let np = row(r, "test", Protocol::Np);
    assert_eq!((np.ours.mean, np.ours.std, np.ours.n), (-7.0, Some(1.0), 3));
    assert_eq!((np.paper.unwrap().mean, np.paper.unwrap().std), (-6.4, 0.8));
    assert_eq!(np.source, "progress.jsonl, last evaluated iteration 1");
    let online = row(r, "test", Protocol::Online);
    assert_eq!((online.ours.mean, online.ours.std), (-10.0, Some(1.0)));
    assert_eq!(online.paper.unwrap().mean, -9.2);
    // offline: -4, -4.5, -5 → mean -4.5, sample variance (0.25 + 0 + 0.25) / 2 = 0.25.
    let offline = row(r, "test", Protocol::Offline);
    assert_eq!((offline.ours.mean, offline.ours.std), (-4.5, Some(0.5)));
    assert!(offline.paper.is_none());
    assert_eq!(r.rows.len(), 3, "no train rows without eval/*-train.json");
    assert_eq!((r.runs[2].iterations_done, r.runs[2].train_time_s, r.runs[2].eval_time_s), (3, 30.0, 7.5));

    let md = std::fs::read_to_string(out.join(REPORT_MD)).unwrap();
    assert!(
        md.contains("| test | w/ Np (`np`) | -7.00 ± 1.00 (n = 3) | -6.4 ± 0.8 (CSRO paper Table 2) |"),
        "{md}"
    );
    assert!(
        md.contains("**sample** standard deviation (n − 1)") && md.contains("| 3 / 65 | 30.0 s + 7.5 s |"),
        "{md}"
    );
    assert!(md.contains("`feedfacecafe-dirty`") && md.contains("`0123456789ab`") && md.contains("3 / "));
    let command = format!(
        "omrl report {} {} {} --out {}",
        runs[0].display(),
        runs[1].display(),
        runs[2].display(),
        out.display()
    );
    assert!(md.contains(&command), "{md}");
    let csv = std::fs::read_to_string(out.join(REPORT_CSV)).unwrap();
    assert!(
        csv.lines().nth(1).unwrap().starts_with("test,np,w/ Np,3,-7,1,-6.4,0.8,CSRO paper Table 2,"),
        "{csv}"
    );
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join(REPORT_JSON)).unwrap()).unwrap();
    assert_eq!(json["rows"][0]["ours"]["mean"], -7.0);
    assert_eq!(json["learning_curves"][0]["mean"].as_array().unwrap().len(), 2);
    let svg = std::fs::read_to_string(out.join(CURVES_SVG)).unwrap();
    assert!(svg.contains("<svg") && svg.contains("point-robot / csro / profile ci (3 runs)"));
    assert!(!out.join(ADAPTATION_SVG).exists());
}

#[test]
fn eval_results_take_precedence_and_give_train_rows_and_adaptation_curves() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = three_runs(tmp.path());
    write_eval(&runs[0], Protocol::Np, "test", -5.5, vec![-9.0, -5.5]);
    write_eval(&runs[0], Protocol::Np, "train", -4.0, vec![-8.0, -4.0]);
    write_eval(&runs[1], Protocol::Np, "train", -5.0, vec![-8.0, -5.0]);
    let out = tmp.path().join("report");
    let w = write_report(&runs, Some(&out)).unwrap();
    let np = row(&w.report, "test", Protocol::Np);
    assert_eq!(np.per_run, vec![-5.5, -7.0, -8.0]);
    assert_eq!(
        np.source,
        "omrl eval (eval/np-test.json) (1 run); progress.jsonl, last evaluated iteration 1 (2 runs)"
    );
    let train = row(&w.report, "train", Protocol::Np);
    assert_eq!((train.ours.mean, train.ours.n, train.paper), (-4.5, 2, None));
    assert_eq!(train.source, "omrl eval (eval/np-train.json), 2 of 3 runs");
    assert_eq!(w.report.adaptation_curves.len(), 1);
    assert_eq!(w.report.adaptation_curves[0].mean[1].x, 2.0);
    assert!(std::fs::read_to_string(out.join(ADAPTATION_SVG)).unwrap().contains("<svg"));
    assert!(std::fs::read_to_string(out.join(REPORT_MD)).unwrap().contains("adaptation.svg"));
}

#[test]
fn one_run_writes_into_its_directory_without_std() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = three_runs(tmp.path());
    let w = write_report(&runs[..1], None).unwrap();
    assert_eq!(w.dir, runs[0]);
    assert_eq!(row(&w.report, "test", Protocol::Np).ours.std, None);
    for name in [REPORT_MD, REPORT_JSON, REPORT_CSV, CURVES_SVG] {
        assert!(runs[0].join(name).exists(), "{name}");
    }
    let csv = std::fs::read_to_string(runs[0].join(REPORT_CSV)).unwrap();
    assert!(csv.lines().nth(1).unwrap().starts_with("test,np,w/ Np,1,-6,,-6.4,"), "{csv}");
}

#[test]
fn different_families_methods_or_seeds_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = three_runs(tmp.path());
    let odd = tmp.path().join("odd");
    write_run(&odd, &spec("sparse-point-robot", 9), &[record(0, Some([0.0; 3]))]);
    let e = format!("{:#}", write_report(&[runs[0].clone(), odd], Some(tmp.path())).unwrap_err());
    assert!(e.contains("different family") && e.contains("sparse-point-robot"), "{e}");
    let mut other = spec("point-robot", 9);
    other.method = "focal".into();
    let odd = tmp.path().join("focal");
    write_run(&odd, &other, &[record(0, Some([0.0; 3]))]);
    let e = format!("{:#}", write_report(&[runs[0].clone(), odd], Some(tmp.path())).unwrap_err());
    assert!(e.contains("different method"), "{e}");
    let e = format!("{:#}", write_report(&[runs[0].clone(), runs[0].clone()], Some(tmp.path())).unwrap_err());
    assert!(e.contains("same seed 0"), "{e}");
    let e = format!("{:#}", write_report(&runs, None).unwrap_err());
    assert!(e.contains("--out DIR is required"), "{e}");
}

#[test]
fn bad_inputs_are_named_in_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let run = tmp.path().join("run");
    let err = |run: &Path| format!("{:#}", write_report(&[run.to_path_buf()], None).unwrap_err());
    assert!(err(&run).contains(RUN_FILE));
    write_run(&run, &spec("point-robot", 0), &[record(0, None), record(1, None)]);
    let e = err(&run);
    assert!(
        e.contains(PROGRESS_JSONL) && e.contains("no evaluated iteration") && e.contains("2 iteration"),
        "{e}"
    );
    let good = progress_jsonl(&[record(0, Some([1.0; 3])), record(1, Some([1.0; 3]))]);
    std::fs::write(run.join(PROGRESS_JSONL), good.clone() + "{\"epoch\": 2, truncated\n").unwrap();
    let e = err(&run);
    assert!(e.contains("progress.jsonl line 3"), "{e}");
    std::fs::write(run.join(PROGRESS_JSONL), good.clone() + &progress_jsonl(&[record(0, None)])).unwrap();
    assert!(err(&run).contains("line 3: epoch 0 does not follow epoch 1"));
    std::fs::write(run.join(PROGRESS_JSONL), &good).unwrap();
    std::fs::create_dir_all(run.join(EVAL_DIR)).unwrap();
    std::fs::write(run.join(EVAL_DIR).join("online-test.json"), "{}").unwrap();
    assert!(err(&run).contains("online-test.json"));
    write_eval(&run, Protocol::Np, "test", 0.0, vec![0.0]);
    std::fs::rename(run.join(EVAL_DIR).join("np-test.json"), run.join(EVAL_DIR).join("online-test.json"))
        .unwrap();
    assert!(err(&run).contains("holds a `np` result, not `online`"));
    std::fs::write(run.join(RUN_FILE), "{\"schema_version\": 1}").unwrap();
    assert!(err(&run).contains("parsing") && err(&run).contains(RUN_FILE));
}

#[test]
fn machine_and_command_line() {
    let cpuinfo =
        "processor\t: 0\nmodel name\t: Test CPU @ 2GHz\n\nprocessor\t: 1\nmodel name\t: Test CPU @ 2GHz\n";
    assert_eq!(machine_from_cpuinfo(cpuinfo).unwrap(), "Test CPU @ 2GHz, 2 logical cores");
    assert_eq!(machine_from_cpuinfo("flags: x"), None);
    let runs = [PathBuf::from("runs/s0"), PathBuf::from("my runs/it's")];
    assert_eq!(
        command_line(&runs, Some(Path::new("out"))),
        r"omrl report runs/s0 'my runs/it'\''s' --out out"
    );
}

#[test]
fn recorded_seconds_add_iterations_and_pretraining() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = three_runs(tmp.path());
    // Three iterations of 10 s training + 2.5 s evaluation each.
    assert_eq!(load::load_run(&runs[2]).unwrap().recorded_seconds().unwrap(), 37.5);
    let pretrain = runs[2].join(crate::train::PRETRAIN_FILE);
    std::fs::write(&pretrain, r#"{"stages": [], "wall_time_s": 12.5}"#).unwrap();
    assert_eq!(load::load_run(&runs[2]).unwrap().recorded_seconds().unwrap(), 50.0);
    std::fs::write(&pretrain, r#"{"stages": []}"#).unwrap();
    let e = format!("{:#}", load::load_run(&runs[2]).unwrap().recorded_seconds().unwrap_err());
    assert!(e.contains("pretrain.json") && e.contains("wall_time_s"), "{e}");
}

#[test]
fn seeds_aggregate_up_to_the_config_sections_their_method_does_not_read() {
    let tmp = tempfile::tempdir().unwrap();
    let runs = three_runs(tmp.path());
    // A CSRO run whose BOReL section differs (CSRO does not read it) is another seed of the
    // same experiment...
    let mut later = spec("point-robot", 7);
    later.config.edit(|b: &mut omrl_agents::methods::borel::BorelConfig| b.tasks_per_batch += 1);
    let dir = tmp.path().join("later");
    write_run(&dir, &later, &[record(0, Some([-6.0, -9.0, -4.0]))]);
    write_report(&[runs[0].clone(), dir], Some(&tmp.path().join("ok"))).unwrap();
    // ...but one that trained longer is not.
    let mut longer = spec("point-robot", 8);
    longer.config.num_iterations += 1;
    let dir = tmp.path().join("longer");
    write_run(&dir, &longer, &[record(0, Some([-6.0, -9.0, -4.0]))]);
    let e = format!("{:#}", write_report(&[runs[0].clone(), dir], Some(tmp.path())).unwrap_err());
    assert!(e.contains("different resolved configs"), "{e}");
}
