//! `report.md` and `report.json`: the final table, the curves and, for every run, where it came
//! from (revision, version, profile, seed, data, progress, wall time), so a reader can tell what
//! was measured and regenerate the report.

use serde::Serialize;

use super::budget::BandEntry;
use super::load::RunData;
use super::plot::Series;
use super::table::{Row, markdown};

/// Version of the `report.json` layout.
pub const REPORT_SCHEMA_VERSION: u32 = 3;

/// Where one run came from and how far it got.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunProvenance {
    /// The run directory as given on the command line.
    pub dir: String,
    /// Run seed.
    pub seed: u64,
    /// Git revision that started the run.
    pub git_revision: String,
    /// omrl version that started the run.
    pub omrl_version: String,
    /// Profile name or path.
    pub profile: String,
    /// Checksum of the dataset manifest.
    pub data_checksum: String,
    /// Profile that generated the dataset.
    pub data_profile: String,
    /// Iteration records in `progress.jsonl`.
    pub iterations_done: usize,
    /// Iterations the config asks for.
    pub iterations_planned: usize,
    /// Sum of the records' training seconds (on the machine that trained).
    pub train_time_s: f64,
    /// Sum of the records' evaluation seconds.
    pub eval_time_s: f64,
    /// The `omrl eval` result files present, relative to the run directory.
    pub eval_files: Vec<String>,
    /// The last record's training losses by `progress.csv` column: the backbone's, then the ones
    /// the run's method logs (`MethodSpec::logs`), whatever their names.
    pub final_losses: Vec<(String, f64)>,
}

impl RunProvenance {
    /// The provenance of a loaded run.
    pub fn of(run: &RunData) -> Self {
        let s = &run.spec;
        Self {
            dir: run.dir.display().to_string(),
            seed: s.seed,
            git_revision: s.git_revision.clone(),
            omrl_version: s.omrl_version.clone(),
            profile: s.profile.clone(),
            data_checksum: s.data_checksum.clone(),
            data_profile: s.data_profile.clone(),
            iterations_done: run.records.len(),
            iterations_planned: s.config.num_iterations,
            train_time_s: run.records.iter().map(|r| r.train_time_s).sum(),
            eval_time_s: run.records.iter().map(|r| r.eval_time_s).sum(),
            eval_files: run.evals.iter().map(|e| e.name.clone()).collect(),
            final_losses: final_losses(run),
        }
    }
}

/// The last record's losses of `run` (see [`RunProvenance::final_losses`]).
fn final_losses(run: &RunData) -> Vec<(String, f64)> {
    let Some(last) = run.records.last() else { return Vec::new() };
    let s = &last.stats;
    let mut out = vec![
        ("QF Loss".to_owned(), s.qf_loss),
        ("VF Loss".to_owned(), s.vf_loss),
        ("Policy Loss".to_owned(), s.policy_loss),
    ];
    let logs = omrl_agents::methods::method_by_name(&run.spec.method).map_or(&[][..], |m| m.logs);
    out.extend(logs.iter().filter_map(|l| Some((l.column.to_owned(), s.method_losses.get(l.key)?))));
    out
}

/// The runs' final losses as a Markdown table, one column per loss any run logs.
fn losses_markdown(runs: &[RunProvenance]) -> String {
    let mut columns: Vec<&str> = Vec::new();
    for (name, _) in runs.iter().flat_map(|r| &r.final_losses) {
        if !columns.contains(&name.as_str()) {
            columns.push(name);
        }
    }
    if columns.is_empty() {
        return String::new();
    }
    let mut md = format!(
        "\n## Training losses\n\nAt each run's last iteration.\n\n| run | {} |\n|---|{}\n",
        columns.join(" | "),
        "---|".repeat(columns.len())
    );
    for r in runs {
        let value = |c: &str| {
            r.final_losses.iter().find(|(n, _)| n == c).map_or("—".to_owned(), |(_, v)| format!("{v:.4}"))
        };
        md.push_str(&format!(
            "| `{}` | {} |\n",
            r.dir,
            columns.iter().map(|c| value(c)).collect::<Vec<_>>().join(" | ")
        ));
    }
    md
}

/// The CPU model and logical core count from `/proc/cpuinfo` text (`None` if it names no model).
pub fn machine_from_cpuinfo(cpuinfo: &str) -> Option<String> {
    let model = cpuinfo
        .lines()
        .find_map(|l| l.strip_prefix("model name").and_then(|r| r.split_once(':')).map(|(_, m)| m.trim()))?;
    let cores = cpuinfo.lines().filter(|l| l.starts_with("processor")).count();
    Some(format!("{model}, {cores} logical cores"))
}

/// This machine's CPU as [`machine_from_cpuinfo`] reads it (or `unknown`), and the instruction
/// set: the kernel path in use and the ones the CPU has (docs/determinism.md; results are the same
/// bytes on every path, timings are not).
pub fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| machine_from_cpuinfo(&t))
        .unwrap_or_else(|| "unknown".to_owned());
    let available: Vec<&str> = omrl_kernels::isa::available().iter().map(|i| i.name()).collect();
    format!(
        "{cpu} ({}; kernel path {}, available: {})",
        std::env::consts::ARCH,
        omrl_kernels::isa::active().name(),
        available.join(", ")
    )
}

/// Everything `report.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// [`REPORT_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Task family of the runs.
    pub family: String,
    /// Method of the runs.
    pub method: String,
    /// Profile of the runs.
    pub profile: String,
    /// How `±` is computed.
    pub std: &'static str,
    /// The final table.
    pub rows: Vec<Row>,
    /// Test-task average return per evaluated iteration, per protocol.
    pub learning_curves: Vec<Series>,
    /// When each learning curve with a paper number enters the paper's band for good.
    pub budget: Vec<BandEntry>,
    /// Return of the k-th reported trajectory (from `omrl eval` results), per protocol.
    pub adaptation_curves: Vec<Series>,
    /// One entry per run, in command-line order.
    pub runs: Vec<RunProvenance>,
    /// CPU of the machine the report was generated on.
    pub machine: String,
    /// The command that regenerates the report.
    pub command: String,
    /// omrl version that generated the report.
    pub report_omrl_version: &'static str,
    /// Git revision that generated the report.
    pub report_git_revision: &'static str,
}

/// How the report's `±` is computed.
pub const STD_NOTE: &str = "sample standard deviation over runs (n - 1 denominator)";

/// At most 12 characters of a hash, keeping a `-dirty` mark.
fn short(hash: &str) -> String {
    let dirty = hash.ends_with("-dirty");
    let head: String = hash.trim_end_matches("-dirty").chars().take(12).collect();
    if dirty { format!("{head}-dirty") } else { head }
}

/// A duration in seconds, minutes or hours, whichever reads best.
fn duration(s: f64) -> String {
    if s < 60.0 {
        format!("{s:.1} s")
    } else if s < 3600.0 {
        format!("{:.1} min", s / 60.0)
    } else {
        format!("{:.2} h", s / 3600.0)
    }
}

/// `report.md`: title, final table, curves, provenance.
pub fn render_markdown(r: &Report) -> String {
    let seeds: Vec<String> = r.runs.iter().map(|p| p.seed.to_string()).collect();
    let mut md = format!(
        "# {} · {} · profile `{}`\n\n{} run(s), seeds {}.\n\n## Final results\n\n{}",
        r.family,
        r.method,
        r.profile,
        r.runs.len(),
        seeds.join(", "),
        markdown(&r.rows, &r.method)
    );
    md.push_str(&super::budget::markdown(&r.budget));
    md.push_str("\n## Curves\n\n![learning curves: test-task average return per iteration](curves.svg)\n");
    if !r.adaptation_curves.is_empty() {
        md.push_str("\n![adaptation curves: return of the k-th reported trajectory](adaptation.svg)\n");
    }
    md.push_str(&losses_markdown(&r.runs));
    md.push_str(
        "\n## Provenance\n\n| run | seed | git revision | omrl | profile | data checksum | data profile | \
         iterations done / planned | train + eval time |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for p in &r.runs {
        md.push_str(&format!(
            "| `{}` | {} | `{}` | {} | `{}` | `{}` | {} | {} / {} | {} + {} |\n",
            p.dir,
            p.seed,
            short(&p.git_revision),
            p.omrl_version,
            p.profile,
            short(&p.data_checksum),
            p.data_profile,
            p.iterations_done,
            p.iterations_planned,
            duration(p.train_time_s),
            duration(p.eval_time_s)
        ));
    }
    md.push_str(&format!(
        "\nTimes are the sums of the runs' per-iteration records, measured on the machine that \
         trained. This report was generated on: {}, by omrl {} (`{}`).\n\nRegenerate with:\n\n```sh\n{}\n```\n",
        r.machine,
        r.report_omrl_version,
        short(r.report_git_revision),
        r.command
    ));
    md
}
