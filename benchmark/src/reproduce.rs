//! `omrl reproduce FAMILY`: the paper's comparison in one command (issue 4): collect (or reuse)
//! the datasets, train every registered method × seed on them, score every run under every test
//! protocol, and write the tables with the paper's numbers beside ours. Every step resumes:
//! finished tasks, iterations and evaluations are kept, so an interrupted reproduction continues
//! where it stopped and ends with the same tables. Beside the returns: the measured context shift
//! of every method × protocol and the t-SNE of each method's test-task representations
//! ([`crate::analysis`]).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::Context;
use omrl_agents::methods::REGISTRY;
use omrl_agents::protocol::Protocol;
use serde::Serialize;

use crate::analysis::LoadedRun;
use crate::analysis::figure::write_tsne;
use crate::analysis::shift::{RunShift, ShiftTable, run_shift};
use crate::atomic::write_atomic;
use crate::collect::{CollectOptions, collect};
use crate::profile::Profile;
use crate::provenance::{GIT_REVISION, OMRL_VERSION};
use crate::report::document::machine;
use crate::report::paper::paper_value;
use crate::report::stats::MeanStd;
use crate::train::{TestProtocol, TrainOptions, train};

/// The test protocols every run is scored under, with the paper's column names.
pub const PROTOCOLS: [(TestProtocol, &str); 4] = [
    (TestProtocol::Reference(Protocol::Np), "w/ Np"),
    (TestProtocol::Reference(Protocol::Online), "w/o Np (online, prior z)"),
    (TestProtocol::Reference(Protocol::Offline), "offline context (Table 1 context A)"),
    (TestProtocol::Idaq, "IDAQ's collection"),
];

/// What `omrl reproduce` was asked to do.
#[derive(Debug, Clone)]
pub struct ReproduceOptions {
    /// Task family.
    pub family: String,
    /// Profile name or path (datasets and training).
    pub profile: String,
    /// Seeds 0..seeds.
    pub seeds: u64,
    /// Runs trained at once.
    pub jobs: usize,
    /// Dataset store directory.
    pub data: PathBuf,
    /// Directory of the run directories.
    pub runs: PathBuf,
    /// Where the tables go.
    pub out: PathBuf,
    /// Show progress.
    pub progress: bool,
}

/// One cell of a table: our mean ± std over seeds and the paper's value.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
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
}

/// One run's final return per protocol name, and its context shift.
type RunScores = (BTreeMap<String, f64>, RunShift);

/// The run directory of `method` and `seed`.
fn run_dir(opts: &ReproduceOptions, method: &str, seed: u64) -> PathBuf {
    opts.runs.join(format!("{method}-s{seed}"))
}

/// Trains (or resumes) one run, scores it under every protocol and measures its context shift,
/// reusing finished evaluations.
fn run_one(opts: &ReproduceOptions, method: &str, seed: u64) -> anyhow::Result<RunScores> {
    let out = run_dir(opts, method, seed);
    let train_opts = TrainOptions {
        data: opts.data.clone(),
        family: Some(opts.family.clone()),
        method: method.to_owned(),
        seed,
        profile: opts.profile.clone(),
        out: out.clone(),
        resume: true,
        max_iterations: None,
        progress: false,
    };
    train(&train_opts).with_context(|| format!("training {}", out.display()))?;
    // The data and the trained policy are loaded once and only if some evaluation is missing.
    let mut run = LoadedRun::open(&out)?;
    let results = PROTOCOLS
        .iter()
        .map(|&(protocol, _)| run.test_result(protocol, None))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let finals = results.iter().map(|r| (r.protocol.clone(), r.average_return)).collect();
    Ok((finals, run_shift(&mut run, &results)?))
}

/// Runs the whole reproduction and writes `OUT/tables.md`, `tables.json` and `tables.csv`.
pub fn reproduce(opts: &ReproduceOptions) -> anyhow::Result<Vec<Cell>> {
    let start = Instant::now();
    let profile = Profile::load(&opts.profile)?;
    collect(&CollectOptions {
        family: opts.family.clone(),
        out: opts.data.clone(),
        profile_name: opts.profile.clone(),
        config: profile.collect_for(&opts.family).clone(),
        tasks: None,
        jobs: opts.jobs.max(1),
        seed: 0,
        progress: opts.progress,
    })?;
    let jobs: Vec<(&str, u64)> =
        REGISTRY.iter().flat_map(|m| (0..opts.seeds).map(move |s| (m.name, s))).collect();
    let results: Mutex<BTreeMap<(String, u64), RunScores>> = Mutex::new(BTreeMap::new());
    let next = Mutex::new(0usize);
    let failure: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..opts.jobs.max(1) {
            scope.spawn(|| {
                loop {
                    let i = {
                        let mut n = next.lock().expect("no worker panicked");
                        let i = *n;
                        *n += 1;
                        i
                    };
                    let Some(&(method, seed)) = jobs.get(i) else { break };
                    if failure.lock().expect("no worker panicked").is_some() {
                        break;
                    }
                    if opts.progress {
                        eprintln!("[{}/{}] {method} seed {seed}", i + 1, jobs.len());
                    }
                    match run_one(opts, method, seed) {
                        Ok(f) => {
                            results.lock().expect("no worker panicked").insert((method.to_owned(), seed), f);
                        }
                        Err(e) => *failure.lock().expect("no worker panicked") = Some(e),
                    }
                }
            });
        }
    });
    if let Some(e) = failure.into_inner().expect("no worker panicked") {
        return Err(e);
    }
    let results = results.into_inner().expect("no worker panicked");
    let mut cells = Vec::new();
    for m in REGISTRY {
        for (protocol, _) in PROTOCOLS {
            let name = protocol.to_string();
            let per_seed: Vec<f64> = (0..opts.seeds)
                .filter_map(|s| results.get(&(m.name.to_owned(), s))?.0.get(&name).copied())
                .collect();
            let paper = match protocol {
                TestProtocol::Reference(p) => {
                    paper_value(m.name, &opts.family, p).map(|v| (v.mean, v.std, v.source))
                }
                TestProtocol::Idaq => None,
            };
            cells.push(Cell {
                method: m.name.to_owned(),
                protocol: name,
                ours: MeanStd::of(&per_seed),
                per_seed,
                paper,
            });
        }
    }
    let columns: Vec<(String, String)> =
        PROTOCOLS.iter().map(|(p, l)| (p.to_string(), (*l).to_owned())).collect();
    let names: Vec<&str> = REGISTRY.iter().map(|m| m.name).collect();
    let shifts: Vec<(&str, &RunShift)> = results.iter().map(|((m, _), (_, s))| (m.as_str(), s)).collect();
    let shift = ShiftTable::new(&names, &columns, &shifts);
    // Figure 8: one t-SNE per method, of its seed-0 run.
    std::fs::create_dir_all(&opts.out).with_context(|| format!("creating {}", opts.out.display()))?;
    if opts.seeds > 0 {
        for m in REGISTRY {
            let svg = opts.out.join(format!("tsne-{}.svg", m.name));
            write_tsne(&mut LoadedRun::open(&run_dir(opts, m.name, 0))?, &profile.figures, &svg)?;
        }
    }
    write_tables(opts, &cells, &shift, start.elapsed().as_secs_f64())?;
    Ok(cells)
}

/// `mean ± std (n)` or `—`.
fn show(v: Option<MeanStd>) -> String {
    v.map_or("—".to_owned(), |m| format!("{} (n {})", m.display(2), m.n))
}

/// The Markdown, JSON and CSV tables, the context-shift table included.
fn write_tables(
    opts: &ReproduceOptions,
    cells: &[Cell],
    shift: &ShiftTable,
    wall_s: f64,
) -> anyhow::Result<()> {
    let mut md = String::new();
    let _ = writeln!(md, "# {} — every method under every test protocol\n", opts.family);
    let _ = writeln!(
        md,
        "Final return on the 10 test tasks (last reported trajectory, mean over repeats and tasks, \
         reference-csro.md §4.5); ours = mean ± sample std over seeds 0..{}, paper = the CSRO paper's \
         number for that method and protocol.\n",
        opts.seeds
    );
    let mut header = "| method |".to_owned();
    let mut rule = "|---|".to_owned();
    for (_, label) in PROTOCOLS {
        let _ = write!(header, " {label}: ours | paper |");
        rule.push_str("---|---|");
    }
    let _ = writeln!(md, "{header}\n{rule}");
    for m in REGISTRY {
        let mut row = format!("| {} |", m.name);
        for (protocol, _) in PROTOCOLS {
            let c = cells.iter().find(|c| c.method == m.name && c.protocol == protocol.to_string());
            let ours = show(c.and_then(|c| c.ours));
            let paper = c.and_then(|c| c.paper).map_or("—".to_owned(), |(m, s, _)| format!("{m} ± {s}"));
            let _ = write!(row, " {ours} | {paper} |");
        }
        let _ = writeln!(md, "{row}");
    }
    let _ = writeln!(
        md,
        "\nAblations (paper Figure 6): CSRO = `csro` w/ Np; w/o Np = `csro` online; w/o minMI = \
         `csro-no-minmi` w/ Np; w/o both = `csro-no-minmi` online. Paper numbers: Table 2 (w/ and w/o \
         Np), Table 1 (context A = offline)."
    );
    md.push_str(&shift.markdown());
    let _ = writeln!(
        md,
        "\nt-SNE of each method's test-task representations (paper Figure 8; seed 0, the z's of \
         independent Np runs): `tsne-<method>.svg`, points in `tsne-<method>.csv`."
    );
    let _ = writeln!(md, "\n## Provenance\n");
    let _ = writeln!(
        md,
        "- command: `omrl reproduce {} --profile {} --seeds {} --jobs {}`",
        opts.family, opts.profile, opts.seeds, opts.jobs
    );
    let _ = writeln!(md, "- omrl {OMRL_VERSION}, git revision {GIT_REVISION}");
    let _ = writeln!(md, "- machine: {}", machine());
    let _ = writeln!(md, "- wall time of this invocation: {wall_s:.0} s (finished work is reused)");
    write_atomic(&opts.out.join("tables.md"), md.as_bytes())?;
    write_atomic(&opts.out.join("tables.json"), serde_json::to_string_pretty(cells)?.as_bytes())?;
    let mut csv = "method,protocol,n,mean,sample_std,paper_mean,paper_std,per_seed\n".to_owned();
    for c in cells {
        let (n, mean, std) = c.ours.map_or((0, String::new(), String::new()), |m| {
            (m.n, m.mean.to_string(), m.std.map_or(String::new(), |s| s.to_string()))
        });
        let (pm, ps) =
            c.paper.map_or((String::new(), String::new()), |(m, s, _)| (m.to_string(), s.to_string()));
        let seeds: Vec<String> = c.per_seed.iter().map(f64::to_string).collect();
        let _ = writeln!(csv, "{},{},{n},{mean},{std},{pm},{ps},{}", c.method, c.protocol, seeds.join(" "));
    }
    write_atomic(&opts.out.join("tables.csv"), csv.as_bytes())?;
    shift.write(&opts.out)
}

/// The default data directory of a reproduction: `data/<family>-<profile>`.
pub fn default_data(family: &str, profile: &str) -> PathBuf {
    Path::new("data").join(format!("{family}-{}", profile_stem(profile)))
}

/// The default tables directory: `results/<family>/<profile>`.
pub fn default_out(family: &str, profile: &str) -> PathBuf {
    Path::new("results").join(family).join(profile_stem(profile))
}

/// A profile's short name: the built-in name, or a file's stem.
fn profile_stem(profile: &str) -> String {
    Path::new(profile).file_stem().map_or(profile.to_owned(), |s| s.to_string_lossy().into_owned())
}

/// The default runs directory: `runs/<family>-<profile>`.
pub fn default_runs(family: &str, profile: &str) -> PathBuf {
    Path::new("runs").join(format!("{family}-{}", profile_stem(profile)))
}
