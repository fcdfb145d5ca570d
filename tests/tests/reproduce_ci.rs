//! `omrl reproduce` on a tiny grid (ci profile, one seed): every method × every protocol, the
//! tables with the paper's numbers, the context-shift table and the t-SNE figures, and that a
//! second invocation reuses everything and writes the same tables and figures.

use omrl_bench::reproduce::{ReproduceOptions, reproduce};

#[test]
fn ci_reproduction_covers_every_method_and_protocol_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let opts = ReproduceOptions {
        family: "point-robot".into(),
        profile: "ci".into(),
        seeds: 1,
        jobs: 2,
        data: dir.path().join("data"),
        runs: dir.path().join("runs"),
        out: dir.path().join("out"),
        progress: false,
    };
    let cells = reproduce(&opts).unwrap();
    let methods = omrl_agents::methods::REGISTRY.len();
    assert_eq!(cells.len(), methods * 4);
    assert!(cells.iter().all(|c| c.per_seed.len() == 1 && c.per_seed[0].is_finite()));
    let csro_np = cells.iter().find(|c| c.method == "csro" && c.protocol == "np").unwrap();
    assert_eq!(csro_np.paper.map(|p| (p.0, p.1)), Some((-6.4, 0.8)));
    let md = std::fs::read_to_string(opts.out.join("tables.md")).unwrap();
    for m in omrl_agents::methods::REGISTRY {
        assert!(md.contains(&format!("| {} |", m.name)), "{md}");
    }
    // The context-shift table (every method × protocol + the offline baseline) and a t-SNE per
    // method of 10 tasks × 10 Np contexts (the ci profile's [figures]).
    assert!(md.contains("## Context shift") && md.contains("linear-probe task accuracy"), "{md}");
    let shift: serde_json::Value =
        serde_json::from_slice(&std::fs::read(opts.out.join("shift.json")).unwrap()).unwrap();
    assert_eq!(shift["cells"].as_array().unwrap().len(), methods * 5);
    let accuracy = &shift["cells"][0]["summary"]["probe_accuracy"]["mean"];
    assert!(accuracy.as_f64().is_some_and(|a| (0.0..=1.0).contains(&a)), "{accuracy}");
    let outputs = |opts: &ReproduceOptions| {
        let mut names = vec!["tables.json".to_owned(), "shift.json".to_owned()];
        names.extend(omrl_agents::methods::REGISTRY.iter().map(|m| format!("tsne-{}.svg", m.name)));
        names.into_iter().map(|n| std::fs::read(opts.out.join(n)).unwrap()).collect::<Vec<_>>()
    };
    let first = outputs(&opts);
    let svg = String::from_utf8(first[2].clone()).unwrap();
    assert_eq!(svg.matches("<circle").count(), 100 + 10, "100 points and 10 legend marks");
    // Everything is reused the second time: the same numbers and figures.
    reproduce(&opts).unwrap();
    assert!(outputs(&opts) == first);
}
