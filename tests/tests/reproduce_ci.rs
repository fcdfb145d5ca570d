//! `omrl reproduce` on a tiny grid (ci profile, one seed): every method × every protocol, the
//! tables with the paper's numbers, and that a second invocation reuses everything and writes the
//! same tables.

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
    let json = std::fs::read(opts.out.join("tables.json")).unwrap();
    // Everything is reused the second time: the same numbers.
    reproduce(&opts).unwrap();
    assert_eq!(std::fs::read(opts.out.join("tables.json")).unwrap(), json);
}
