//! What `omrl reproduce SUITE` trains and reports (issue 4): the paper's tables as rows of
//! (family, method, protocol), and from them the studies — one dataset per family and the
//! methods trained on it. `point-robot` is the paper's Point-Robot material (Tables 1, 2 and 7,
//! the Figure 6 ablations and the IDAQ settings table) and UNICORN's IID vs OOD-behaviour
//! comparison; any other family name gives its Table 1, Table 2 and IID vs OOD rows.
//!
//! Rows reuse runs where the training is the same: IDAQ trains as FOCAL (docs/methods.md §5), so
//! its rows are the `focal` runs under IDAQ's collection, and CSRO without minMI trains exactly
//! as FOCAL (`csro-no-minmi` and `focal` have equal `ci` snapshots), so the ablation's
//! "w/o minMI" rows are the `focal` runs under Np and online.

use anyhow::bail;
use omrl_agents::protocol::Protocol;

use crate::train::TestProtocol;

/// The methods of the paper's main comparison (Table 2). OffPearl runs in both of its forms and
/// CORRO with both of its negative sources, since the paper does not say which it used and they
/// differ sharply on this data (docs/corro.md, docs/methods.md §8).
pub const TABLE_2_METHODS: [&str; 7] =
    ["csro", "focal", "offpearl", "offpearl-det", "corro", "corro-rr", "borel"];

/// The method the paper proposes, which the aggregate metrics compare every other one with.
pub const PAPER_METHOD: &str = "csro";

const NP: TestProtocol = TestProtocol::Reference(Protocol::Np);
const ONLINE: TestProtocol = TestProtocol::Reference(Protocol::Online);
const OFFLINE: TestProtocol = TestProtocol::Reference(Protocol::Offline);

/// One row of a paper table: what it is called and which runs under which protocol give it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Row {
    /// The row's name as the paper gives it.
    pub label: String,
    /// Family of the runs' dataset.
    pub family: String,
    /// Registered method of the runs.
    pub method: &'static str,
    /// Test protocol.
    pub protocol: TestProtocol,
}

/// One of the paper's tables.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PaperTable {
    /// Short id (`--tables`): `table1`, `table2`, `ablation`, `table7`, `idaq-settings`, `iid-ood`.
    pub id: &'static str,
    /// Heading.
    pub title: String,
    /// Rows in the paper's order.
    pub rows: Vec<Row>,
}

/// One dataset, the methods trained on it and the protocols every one of its runs is scored under.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Study {
    /// Family.
    pub family: String,
    /// Methods, in the order the tables first name them.
    pub methods: Vec<&'static str>,
    /// [`PROTOCOLS`](super::PROTOCOLS), and `ood-behaviour` where a table of this family asks for
    /// it (it needs the store's behaviour-policy files, docs/protocols.md §4.8).
    pub protocols: Vec<TestProtocol>,
}

/// A reproduction: its tables.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Suite {
    /// `point-robot` or a family name.
    pub name: String,
    /// The selected tables.
    pub tables: Vec<PaperTable>,
}

fn row(label: impl Into<String>, family: &str, method: &'static str, protocol: TestProtocol) -> Row {
    Row { label: label.into(), family: family.to_owned(), method, protocol }
}

/// Table 1 (context A = the offline data, context B = online) for FOCAL and OffPearl (both
/// forms, as in Table 2).
fn table1(family: &str) -> PaperTable {
    let rows =
        [("FOCAL", "focal"), ("OffPearl", "offpearl"), ("OffPearl, deterministic form", "offpearl-det")]
            .into_iter()
            .flat_map(|(name, m)| {
                [
                    row(format!("{name}, context A (offline)"), family, m, OFFLINE),
                    row(format!("{name}, context B (online)"), family, m, ONLINE),
                ]
            })
            .collect();
    PaperTable { id: "table1", title: format!("Table 1 — context A vs context B, {family}"), rows }
}

/// Table 2 (w/ and w/o Np) for every method, and IDAQ's row (the paper's CSRO vs IDAQ table).
fn table2(family: &str) -> PaperTable {
    let mut rows: Vec<Row> = TABLE_2_METHODS
        .iter()
        .flat_map(|&m| {
            [row(format!("{m} w/ Np"), family, m, NP), row(format!("{m} w/o Np"), family, m, ONLINE)]
        })
        .collect();
    rows.push(row("IDAQ (focal runs, IDAQ's collection)", family, "focal", TestProtocol::Idaq));
    PaperTable { id: "table2", title: format!("Table 2 — online test phase, {family}"), rows }
}

/// The methods of the IID vs OOD-behaviour comparison: Table 2's and UNICORN, whose paper asks it.
pub const IID_OOD_METHODS: [&str; 8] =
    ["csro", "focal", "offpearl", "offpearl-det", "corro", "corro-rr", "borel", "unicorn"];

/// UNICORN's comparison (its Table 2): every method with a context from the test task's own
/// offline data (IID, the offline protocol) and from other behaviour policies (docs/protocols.md
/// §4.8). The UNICORN paper's numbers are on CORRO's task sets, not these, so none is printed.
fn iid_ood(family: &str) -> PaperTable {
    let rows = IID_OOD_METHODS
        .iter()
        .flat_map(|&m| {
            [
                row(format!("{m}, IID context"), family, m, OFFLINE),
                row(format!("{m}, OOD-behaviour context"), family, m, TestProtocol::OodBehaviour),
            ]
        })
        .collect();
    PaperTable { id: "iid-ood", title: format!("IID vs OOD-behaviour context, {family}"), rows }
}

/// The paper's Point-Robot tables.
fn point_robot() -> Vec<PaperTable> {
    let p = "point-robot";
    let ablation = PaperTable {
        id: "ablation",
        title: "Ablations (Figure 6), point-robot".into(),
        rows: vec![
            row("CSRO", p, "csro", NP),
            row("CSRO w/o Np", p, "csro", ONLINE),
            row("CSRO w/o minMI (= focal runs)", p, "focal", NP),
            row("CSRO w/o both (= focal runs)", p, "focal", ONLINE),
        ],
    };
    let sparse = "sparse-point-robot";
    let table7 = PaperTable {
        id: "table7",
        title: "Table 7 — Sparse-Point-Robot".into(),
        rows: vec![
            row("CSRO (Np)", sparse, "csro", NP),
            row("FOCAL", sparse, "focal", ONLINE),
            row("OffPearl", sparse, "offpearl", ONLINE),
            row("IDAQ (focal runs, IDAQ's collection)", sparse, "focal", TestProtocol::Idaq),
        ],
    };
    let settings = PaperTable {
        id: "idaq-settings",
        title: "IDAQ on Sparse-Point-Robot and settings A, B, C".into(),
        rows: [
            ("Sparse-Point-Robot", sparse),
            ("Setting A (radius 0.05)", "sparse-point-robot-idaq-a"),
            ("Setting B (nearest train goals removed)", "sparse-point-robot-idaq-b"),
            ("Setting C (OOD test goals)", "sparse-point-robot-idaq-c"),
        ]
        .into_iter()
        .map(|(label, f)| row(label, f, "focal", TestProtocol::Idaq))
        .collect(),
    };
    vec![table1(p), table2(p), ablation, table7, settings, iid_ood(p)]
}

impl Suite {
    /// The suite `name` with the tables whose ids are in `only` (every table when `None`).
    /// Errors: an unknown suite or family name, or an unknown or empty table selection.
    pub fn named(name: &str, only: Option<&[String]>) -> anyhow::Result<Self> {
        let mut tables = if name == "point-robot" {
            point_robot()
        } else {
            omrl_sim::family_by_name(name)?;
            vec![table1(name), table2(name), iid_ood(name)]
        };
        if let Some(only) = only {
            let known: Vec<&str> = tables.iter().map(|t| t.id).collect();
            if let Some(bad) = only.iter().find(|id| !known.contains(&id.as_str())) {
                bail!("--tables: no table `{bad}` in `{name}` (known: {})", known.join(", "));
            }
            tables.retain(|t| only.iter().any(|id| id == t.id));
        }
        if tables.is_empty() {
            bail!("--tables selects no table of `{name}`");
        }
        Ok(Self { name: name.to_owned(), tables })
    }

    /// The same suite with only the rows of `methods` (`omrl reproduce --methods`): only their
    /// runs are made. Errors: a name that is not registered, or that no selected row has.
    pub fn only_methods(mut self, methods: &[String]) -> anyhow::Result<Self> {
        for m in methods {
            omrl_agents::methods::method_by_name(m)?;
            if !self.tables.iter().flat_map(|t| &t.rows).any(|r| r.method == m) {
                bail!("--methods: no selected table of `{}` has a row of `{m}`", self.name);
            }
        }
        for t in &mut self.tables {
            t.rows.retain(|r| methods.iter().any(|m| m == r.method));
        }
        self.tables.retain(|t| !t.rows.is_empty());
        Ok(self)
    }

    /// A user's grid: every method of `methods` on every family of `families`, one table per
    /// family whose rows are each method under its paper's protocol (the full matrix of
    /// protocols follows in the outputs). Errors name an unknown family or method.
    pub fn sweep(name: &str, families: &[String], methods: &[String]) -> anyhow::Result<Self> {
        let methods: Vec<&'static omrl_agents::methods::MethodSpec> =
            methods.iter().map(|m| omrl_agents::methods::method_by_name(m)).collect::<Result<_, _>>()?;
        let tables = families
            .iter()
            .map(|f| {
                omrl_sim::family_by_name(f)?;
                let rows = methods
                    .iter()
                    .map(|m| row(m.name, f, m.name, TestProtocol::Reference(m.default_protocol)))
                    .collect();
                Ok(PaperTable { id: "sweep", title: format!("{name}: {f}"), rows })
            })
            .collect::<anyhow::Result<_>>()?;
        Ok(Self { name: name.to_owned(), tables })
    }

    /// The datasets and runs the tables need: each family once, in first-mention order, with
    /// its methods in first-mention order, except that the paper's own method ([`PAPER_METHOD`])
    /// comes first wherever a study has it: the aggregate metrics compare the first method with
    /// each other one (docs/reproducing.md §Aggregate metrics).
    pub fn studies(&self) -> Vec<Study> {
        let mut studies: Vec<Study> = Vec::new();
        for r in self.tables.iter().flat_map(|t| &t.rows) {
            let study = match studies.iter_mut().position(|s| s.family == r.family) {
                Some(i) => &mut studies[i],
                None => {
                    studies.push(Study {
                        family: r.family.clone(),
                        methods: Vec::new(),
                        protocols: super::PROTOCOLS.to_vec(),
                    });
                    studies.last_mut().expect("just pushed")
                }
            };
            if !study.methods.contains(&r.method) {
                if r.method == PAPER_METHOD {
                    study.methods.insert(0, r.method);
                } else {
                    study.methods.push(r.method);
                }
            }
            if !study.protocols.contains(&r.protocol) {
                study.protocols.push(r.protocol);
            }
        }
        studies
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::paper::paper_value;
    use crate::reproduce::PROTOCOLS;

    #[test]
    fn point_robot_needs_five_datasets_and_reuses_focal_for_idaq_and_the_ablation() {
        let suite = Suite::named("point-robot", None).unwrap();
        let studies = suite.studies();
        let families: Vec<&str> = studies.iter().map(|s| s.family.as_str()).collect();
        assert_eq!(
            families,
            [
                "point-robot",
                "sparse-point-robot",
                "sparse-point-robot-idaq-a",
                "sparse-point-robot-idaq-b",
                "sparse-point-robot-idaq-c"
            ]
        );
        assert_eq!(
            studies[0].methods,
            ["csro", "focal", "offpearl", "offpearl-det", "corro", "corro-rr", "borel", "unicorn"]
        );
        assert_eq!(studies[1].methods, ["csro", "focal", "offpearl"]);
        // Only the dataset with the IID vs OOD table is scored under ood-behaviour.
        assert_eq!(studies[0].protocols, [&PROTOCOLS[..], &[TestProtocol::OodBehaviour]].concat());
        assert_eq!(studies[1].protocols, PROTOCOLS);
        assert_eq!(studies[4].methods, ["focal"]);
        for r in suite.tables.iter().flat_map(|t| &t.rows) {
            omrl_sim::family_by_name(&r.family).unwrap();
            omrl_agents::methods::method_by_name(r.method).unwrap();
        }
        // Every row of Tables 2 and 7 and the IDAQ settings has its published number.
        for t in suite.tables.iter().filter(|t| ["table2", "table7", "idaq-settings"].contains(&t.id)) {
            for r in &t.rows {
                assert!(paper_value(r.method, &r.family, r.protocol).is_some(), "{}: {}", t.id, r.label);
            }
        }
    }

    #[test]
    fn selection_and_other_families() {
        let only = ["table7".to_owned()];
        let suite = Suite::named("point-robot", Some(&only)).unwrap();
        assert_eq!(suite.tables.len(), 1);
        assert_eq!(suite.studies()[0].family, "sparse-point-robot");
        let cheetah = Suite::named("cheetah-vel", None).unwrap();
        assert_eq!(cheetah.studies().len(), 1);
        assert_eq!(cheetah.studies()[0].methods.len(), IID_OOD_METHODS.len());
        let iid_ood = Suite::named("cheetah-vel", Some(&["iid-ood".to_owned()])).unwrap();
        assert_eq!(iid_ood.tables[0].rows.len(), 2 * IID_OOD_METHODS.len());
        let e = Suite::named("point-robot", Some(&["table9".to_owned()])).unwrap_err().to_string();
        assert!(e.contains("table9") && e.contains("table7"), "{e}");
        assert!(Suite::named("cartpole", None).is_err());
        let two = ["csro".to_owned(), "unicorn".to_owned()];
        let only = Suite::named("point-robot", None).unwrap().only_methods(&two).unwrap();
        assert_eq!(
            only.tables.iter().map(|t| t.id).collect::<Vec<_>>(),
            ["table2", "ablation", "table7", "iid-ood"]
        );
        assert!(only.tables.iter().flat_map(|t| &t.rows).all(|r| two.iter().any(|m| m == r.method)));
        let e = Suite::named("point-robot", None).unwrap().only_methods(&["csr".to_owned()]).unwrap_err();
        assert!(e.to_string().contains("csr"), "{e}");
        let only_table1 = Suite::named("point-robot", Some(&["table1".to_owned()])).unwrap();
        let e = only_table1.only_methods(&two).unwrap_err().to_string();
        assert!(e.contains("no selected table") && e.contains("csro"), "{e}");
    }
}
