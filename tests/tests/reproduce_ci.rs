//! `omrl reproduce point-robot` on a tiny grid (ci profile, one seed): the five datasets, every
//! paper table with the published numbers, every method × every protocol of each dataset, the
//! context-shift tables, the learning curves and the t-SNE figures, and that a second invocation
//! reuses everything and writes the same outputs. Then `omrl reproduce ant-goal` and
//! `omrl reproduce humanoid-dir`: their Tables 1 and 2.

use omrl_bench::reproduce::{ReproduceOptions, Suite, reproduce};

/// `omrl reproduce SUITE --profile ci --seeds 1 --jobs 2` with everything under `dir`.
fn ci_options(suite: &str, dir: &std::path::Path) -> ReproduceOptions {
    ReproduceOptions {
        suite: suite.into(),
        tables: None,
        methods: None,
        profile: "ci".into(),
        seeds: 1,
        jobs: 2,
        data: dir.join("data"),
        runs: dir.join("runs"),
        out: dir.join("out"),
        progress: false,
        command: None,
    }
}

#[test]
fn ci_reproduction_fills_every_paper_table_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let opts = ci_options("point-robot", dir.path());
    let cells = reproduce(&opts).unwrap();
    let studies = Suite::named("point-robot", None).unwrap().studies();
    let runs: usize = studies.iter().map(|s| s.methods.len()).sum();
    let scored: usize = studies.iter().map(|s| s.methods.len() * s.protocols.len()).sum();
    assert_eq!(cells.len(), scored, "every run under every protocol of its study");
    assert_eq!(studies[0].protocols.len(), 5, "Point-Robot's runs are scored under ood-behaviour too");
    assert!(cells.iter().all(|c| c.per_seed.len() == 1 && c.per_seed[0].is_finite()));
    let csro_np =
        cells.iter().find(|c| c.family == "point-robot" && c.method == "csro" && c.protocol == "np");
    assert_eq!(csro_np.unwrap().paper.map(|p| (p.0, p.1)), Some((-6.4, 0.8)));
    let md = std::fs::read_to_string(opts.out.join("tables.md")).unwrap();
    for heading in [
        "## Table 1",
        "## Table 2",
        "## Ablations",
        "## Table 7",
        "## IDAQ on Sparse-Point-Robot",
        "## IID vs OOD-behaviour context, point-robot",
    ] {
        assert!(md.contains(heading), "{heading} missing:\n{md}");
    }
    assert!(
        md.contains("| Setting C (OOD test goals) | `focal` @ idaq |") && md.contains("| 1.3 ± 0.2 |"),
        "{md}"
    );
    // The context-shift tables (every method × protocol + the offline baseline) and a t-SNE per
    // method of 10 tasks × 10 Np contexts (the ci profile's [figures]).
    assert!(md.contains("## Context shift") && md.contains("linear-probe task accuracy"), "{md}");
    // The provenance sums what every run recorded of its own making.
    assert!(md.contains(&format!("time the {runs} runs recorded making themselves")), "{md}");
    // UNICORN's comparison: every method with both contexts, from every stored checkpoint of
    // every task (3 × 40 sources at ci) on each of the 10 test tasks.
    for m in ["csro", "unicorn", "corro-rr"] {
        assert!(
            md.contains(&format!("| {m}, OOD-behaviour context | `{m}` @ ood-behaviour |")),
            "{m}:\n{md}"
        );
    }
    let ood: serde_json::Value = serde_json::from_slice(
        &std::fs::read(opts.run_dir("point-robot", "unicorn", 0).join("eval/ood-behaviour-test.json"))
            .unwrap(),
    )
    .unwrap();
    assert_eq!(ood["context_sources"].as_array().unwrap().len(), 120);
    assert_eq!(ood["context_sources"][0], "task 0 @ 200");
    assert_eq!(ood["tasks"][0]["runs"].as_array().unwrap().len(), 120);
    let tsne_ood = std::fs::read_to_string(opts.out.join("point-robot/tsne-ood-unicorn.svg")).unwrap();
    assert_eq!(tsne_ood.matches("<circle").count(), 100 + 10, "10 of the 120 sources per test task");
    assert!(!opts.out.join("sparse-point-robot/tsne-ood-csro.svg").exists());
    let shift: serde_json::Value =
        serde_json::from_slice(&std::fs::read(opts.out.join("point-robot/shift.json")).unwrap()).unwrap();
    assert_eq!(shift["cells"].as_array().unwrap().len(), studies[0].methods.len() * 6);
    let accuracy = &shift["cells"][0]["summary"]["probe_accuracy"]["mean"];
    assert!(accuracy.as_f64().is_some_and(|a| (0.0..=1.0).contains(&a)), "{accuracy}");
    // The aggregate metrics of every method under every protocol, over seeds × test tasks.
    assert!(
        md.contains("aggregate metrics over seeds × test tasks") && md.contains("| P(csro > method) |"),
        "{md}"
    );
    let aggregates: serde_json::Value =
        serde_json::from_slice(&std::fs::read(opts.out.join("point-robot/aggregates.json")).unwrap())
            .unwrap();
    let rows = aggregates.as_array().unwrap();
    assert_eq!(rows.len(), studies[0].methods.len() * 5);
    assert!(rows.iter().all(|r| r["seeds"] == 1 && r["tasks"] == 10), "{aggregates}");
    assert!(rows[0]["first_improves"].is_null() && rows[1]["first_improves"]["point"].is_f64());
    let plot = std::fs::read_to_string(opts.out.join("point-robot/iqm-np.svg")).unwrap();
    assert_eq!(plot.matches("<circle").count(), studies[0].methods.len(), "one dot per method");
    assert!(opts.out.join("point-robot/improvement-np.svg").is_file());
    let paper_rows = std::fs::read_to_string(opts.out.join("paper-tables.csv")).unwrap();
    assert!(paper_rows.lines().any(|l| l.starts_with("table7,\"IDAQ")), "{paper_rows}");
    let outputs = |opts: &ReproduceOptions| {
        let mut names = vec!["tables.json".to_owned(), "paper-tables.csv".to_owned()];
        names.extend(studies.iter().map(|s| format!("{}/aggregates.csv", s.family)));
        for s in &studies {
            names.extend(s.methods.iter().map(|m| format!("{}/tsne-{m}.svg", s.family)));
            names.extend(s.methods.iter().map(|m| format!("{}/curves-{m}.svg", s.family)));
        }
        names.into_iter().map(|n| std::fs::read(opts.out.join(n)).unwrap()).collect::<Vec<_>>()
    };
    let first = outputs(&opts);
    let svg = String::from_utf8(first[2 + studies.len()].clone()).unwrap();
    assert_eq!(svg.matches("<circle").count(), 100 + 10, "100 points and 10 legend marks");
    let curves = std::fs::read_to_string(opts.out.join("point-robot/curves-borel.svg")).unwrap();
    for protocol in ["online", "offline", "np"] {
        assert!(curves.contains(&format!("{protocol} (n = 1)")), "{protocol} curve missing");
    }
    // Everything is reused the second time: the same numbers and figures.
    reproduce(&opts).unwrap();
    assert!(outputs(&opts) == first);
}

/// `omrl reproduce ant-goal` and `omrl reproduce humanoid-dir` at ci: the family's Tables 1 and 2
/// rows of one method, FOCAL, which has rows in both and is IDAQ's, so every protocol of the two
/// tables runs (the other rows are the same pipeline, tested on Point-Robot above; every method
/// trains and is scored on both families in tests/tests/train_ci.rs). One method keeps cargo
/// test short. The paper has no Ant-Goal or Humanoid-Dir numbers, so the tables print none.
#[test]
fn ci_reproduction_of_the_3d_families_fills_tables_1_and_2() {
    for family in ["ant-goal", "humanoid-dir"] {
        let dir = tempfile::tempdir().unwrap();
        let opts = ReproduceOptions {
            tables: Some(vec!["table1".into(), "table2".into()]),
            methods: Some(vec!["focal".into()]),
            ..ci_options(family, dir.path())
        };
        let cells = reproduce(&opts).unwrap();
        assert_eq!(cells.len(), 4, "{family}: one run × offline, online, np and idaq");
        assert!(cells.iter().all(|c| c.family == family && c.per_seed[0].is_finite() && c.paper.is_none()));
        let md = std::fs::read_to_string(opts.out.join("tables.md")).unwrap();
        for row in [
            format!("## Table 1 — context A vs context B, {family}"),
            format!("## Table 2 — online test phase, {family}"),
            "| FOCAL, context A (offline) | `focal` @ offline |".to_owned(),
            "| focal w/ Np | `focal` @ np |".to_owned(),
            "| IDAQ (focal runs, IDAQ's collection) | `focal` @ idaq |".to_owned(),
        ] {
            assert!(md.contains(&row), "{family}: {row} missing:\n{md}");
        }
        assert!(!md.contains("`csro` @"), "{family}: only the selected method ran:\n{md}");
    }
}
