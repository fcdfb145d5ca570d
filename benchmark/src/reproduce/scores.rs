//! What a reproduction is asked for and what it computes from the runs: its options, the
//! protocols every run is scored under, each run's scores and the table cells built from them
//! (docs/reproducing.md). The driver (`reproduce`) fills them and `tables` writes them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use omrl_agents::protocol::Protocol;
use serde::Serialize;

use crate::analysis::shift::RunShift;
use crate::report::paper::paper_value;
use crate::report::stats::MeanStd;
use crate::train::TestProtocol;

/// The test protocols every run is scored under (a table can add `ood-behaviour`,
/// [`Study`](super::Study)).
pub const PROTOCOLS: [TestProtocol; 4] = [
    TestProtocol::Reference(Protocol::Np),
    TestProtocol::Reference(Protocol::Online),
    TestProtocol::Reference(Protocol::Offline),
    TestProtocol::Idaq,
];

/// A protocol's column name in the tables, in the paper's words where it has them.
pub fn protocol_label(p: TestProtocol) -> &'static str {
    match p {
        TestProtocol::Reference(Protocol::Np) => "w/ Np",
        TestProtocol::Reference(Protocol::Online) => "w/o Np (online, prior z)",
        TestProtocol::Reference(Protocol::Offline) => "offline context (Table 1 context A)",
        TestProtocol::Idaq => "IDAQ's collection",
        TestProtocol::OodBehaviour => "OOD-behaviour context",
    }
}

/// What `omrl reproduce` was asked to do.
#[derive(Debug, Clone)]
pub struct ReproduceOptions {
    /// `point-robot` (the paper's Point-Robot tables) or a family name ([`Suite::named`]).
    pub suite: String,
    /// Table ids to produce (all of the suite's when `None`).
    pub tables: Option<Vec<String>>,
    /// Only these methods' rows (all when `None`).
    pub methods: Option<Vec<String>>,
    /// Profile name or path (datasets and training).
    pub profile: String,
    /// Seeds 0..seeds.
    pub seeds: u64,
    /// Runs trained at once.
    pub jobs: usize,
    /// Directory of the dataset stores: `DATA/<family>-<profile>`.
    pub data: PathBuf,
    /// Directory of the runs: `RUNS/<family>-<profile>/<method>-s<seed>`.
    pub runs: PathBuf,
    /// Where the tables go.
    pub out: PathBuf,
    /// Show progress.
    pub progress: bool,
    /// The command that makes these outputs, for their provenance; `None` for the
    /// `omrl reproduce` one these options spell.
    pub command: Option<String>,
}

impl ReproduceOptions {
    /// The command that makes these outputs ([`ReproduceOptions::command`]).
    pub fn invocation(&self) -> String {
        self.command.clone().unwrap_or_else(|| {
            let tables = self.tables.as_ref().map_or(String::new(), |t| format!(" --tables {}", t.join(",")));
            let methods =
                self.methods.as_ref().map_or(String::new(), |m| format!(" --methods {}", m.join(",")));
            format!(
                "omrl reproduce {} --profile {} --seeds {} --jobs {}{tables}{methods}",
                self.suite, self.profile, self.seeds, self.jobs
            )
        })
    }

    /// The dataset store of `family`.
    pub fn store(&self, family: &str) -> PathBuf {
        self.data.join(format!("{family}-{}", profile_stem(&self.profile)))
    }

    /// The run directory of `method` and `seed` on `family`'s data.
    pub fn run_dir(&self, family: &str, method: &str, seed: u64) -> PathBuf {
        self.runs.join(format!("{family}-{}", profile_stem(&self.profile))).join(format!("{method}-s{seed}"))
    }
}

/// Our numbers for one (family, method, protocol): per-seed final returns and context shift.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    /// Family of the data.
    pub family: String,
    /// Method.
    pub method: String,
    /// Protocol name.
    pub protocol: String,
    /// Per-seed final returns (test tasks), by seed.
    pub per_seed: Vec<f64>,
    /// Mean ± sample std over seeds.
    pub ours: Option<MeanStd>,
    /// The paper's number, where it published one.
    pub paper: Option<(f64, f64, &'static str)>,
    /// Whether our mean lies inside the paper's mean ± 2 std ([`within_two_std`]); `None` without
    /// our number or the paper's.
    pub within_two_std: Option<bool>,
}

/// Whether `ours`' mean lies inside `paper`'s `mean ± 2·std`, the band a reproduction is held to
/// (docs/reproducing.md): `None` when either is missing.
pub fn within_two_std(ours: Option<MeanStd>, paper: Option<(f64, f64, &'static str)>) -> Option<bool> {
    let (ours, (mean, std, _)) = (ours?, paper?);
    Some((ours.mean - mean).abs() <= 2.0 * std)
}

/// One run's scores per protocol name: its final return (the mean over test tasks) and each test
/// task's final return, in task order; and its context shift.
#[derive(Debug, Clone)]
pub struct RunScores {
    /// Final return per protocol.
    pub finals: BTreeMap<String, f64>,
    /// Each test task's final return per protocol.
    pub per_task: BTreeMap<String, Vec<f64>>,
    /// Context shift.
    pub shift: RunShift,
}

/// Every finished run's scores, by (family, method, seed).
pub type Scores = BTreeMap<(String, String, u64), RunScores>;

/// Our cell for (family, method, protocol) from the scores.
pub fn cell(scores: &Scores, seeds: u64, family: &str, method: &str, protocol: TestProtocol) -> Cell {
    let name = protocol.to_string();
    let per_seed: Vec<f64> = (0..seeds)
        .filter_map(|s| scores.get(&(family.to_owned(), method.to_owned(), s))?.finals.get(&name).copied())
        .collect();
    let ours = MeanStd::of(&per_seed);
    let paper = paper_value(method, family, protocol).map(|v| (v.mean, v.std, v.source));
    Cell {
        family: family.to_owned(),
        method: method.to_owned(),
        protocol: name,
        ours,
        per_seed,
        paper,
        within_two_std: within_two_std(ours, paper),
    }
}

/// A profile's short name: the built-in name, or a file's stem.
pub(super) fn profile_stem(profile: &str) -> String {
    Path::new(profile).file_stem().map_or(profile.to_owned(), |s| s.to_string_lossy().into_owned())
}
