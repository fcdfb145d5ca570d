//! `omrl report`: a training run (or several seeds of one experiment) as a Markdown report with a
//! final table beside the CSRO paper's numbers, learning and adaptation curves as SVG, and the
//! same data as JSON and CSV.
//!
//! - [`aggregate`]: IQM, median and probability of improvement with bootstrap intervals.
//! - [`intervals`]: interval plots of those metrics (SVG).
//! - [`load`]: reading and checking run directories.
//! - [`stats`]: mean ± sample std over seeds.
//! - [`paper`]: the paper's published numbers (reference data, never outputs).
//! - [`table`]: the final table (Markdown, CSV).
//! - [`plot`]: curve data and SVG rendering.
//! - [`budget`]: when the learning curves enter the paper's bands.
//! - [`document`]: `report.md`, `report.json` and the per-run provenance.

pub mod aggregate;
pub mod budget;
pub mod document;
pub mod intervals;
pub mod load;
pub mod paper;
pub mod plot;
pub mod stats;
pub mod table;

#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use self::document::{REPORT_SCHEMA_VERSION, Report, RunProvenance, STD_NOTE, machine, render_markdown};
use self::plot::{Labels, adaptation_series, learning_series, render_svg};
use crate::atomic::write_atomic;
use crate::provenance::{GIT_REVISION, OMRL_VERSION};

/// The Markdown report.
pub const REPORT_MD: &str = "report.md";
/// The report's data as JSON ([`Report`]).
pub const REPORT_JSON: &str = "report.json";
/// The final table as CSV.
pub const REPORT_CSV: &str = "report.csv";
/// Learning curves.
pub const CURVES_SVG: &str = "curves.svg";
/// Adaptation curves, written when some run has `omrl eval` test results.
pub const ADAPTATION_SVG: &str = "adaptation.svg";

/// What [`write_report`] produced.
#[derive(Debug, Clone)]
pub struct Written {
    /// The directory written to.
    pub dir: PathBuf,
    /// The files written, in writing order.
    pub files: Vec<PathBuf>,
    /// The report's content.
    pub report: Report,
}

/// `path` as a shell word: quoted when it holds anything but plain path characters.
fn shell_word(path: &Path) -> String {
    let s = path.display().to_string();
    let plain = !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || "_-./=:+,@%".contains(c));
    if plain { s } else { format!("'{}'", s.replace('\'', r"'\''")) }
}

/// The `omrl report` command line that regenerates a report.
pub fn command_line(runs: &[PathBuf], out: Option<&Path>) -> String {
    let mut words = vec!["omrl report".to_owned()];
    words.extend(runs.iter().map(|r| shell_word(r)));
    if let Some(out) = out {
        words.push(format!("--out {}", shell_word(out)));
    }
    words.join(" ")
}

/// Builds the report of `runs` (one run, or several seeds of the same family, method, profile
/// and configs) without writing anything.
pub fn build_report(runs: &[PathBuf], command: String) -> anyhow::Result<Report> {
    let data = runs.iter().map(|r| load::load_run(r)).collect::<anyhow::Result<Vec<_>>>()?;
    load::check_same_experiment(&data)?;
    let spec = &data[0].spec;
    let (rows, learning) = (table::final_rows(&data), learning_series(&data));
    Ok(Report {
        schema_version: REPORT_SCHEMA_VERSION,
        family: spec.family.clone(),
        method: spec.method.clone(),
        profile: spec.profile.clone(),
        std: STD_NOTE,
        budget: budget::band_entries(&learning, &rows, spec.config.num_train_steps_per_itr),
        rows,
        learning_curves: learning,
        adaptation_curves: adaptation_series(&data),
        runs: data.iter().map(RunProvenance::of).collect(),
        machine: machine(),
        command,
        report_omrl_version: OMRL_VERSION,
        report_git_revision: GIT_REVISION,
    })
}

/// `omrl report RUN… [--out DIR]`: writes `report.md`, `report.json`, `report.csv`,
/// `curves.svg` and, when there are `omrl eval` test results, `adaptation.svg` into `out` (by
/// default the run directory; required with several runs). Every file is written atomically.
pub fn write_report(runs: &[PathBuf], out: Option<&Path>) -> anyhow::Result<Written> {
    let dir = match (runs, out) {
        ([], _) => bail!("no run directory given"),
        (_, Some(out)) => out.to_path_buf(),
        ([one], None) => one.clone(),
        (_, None) => bail!("{} runs given: --out DIR is required to aggregate several runs", runs.len()),
    };
    let report = build_report(runs, command_line(runs, out))?;
    let n = report.runs.len();
    let title = format!(
        "{} / {} / profile {} ({n} run{})",
        report.family,
        report.method,
        report.profile,
        if n == 1 { "" } else { "s" }
    );
    let band = if n == 1 { "" } else { ", mean ± sample std" };
    let (y_learning, y_adaptation) =
        (format!("average return (test tasks){band}"), format!("return of trajectory k (test tasks){band}"));
    let curves =
        render_svg(Labels { title: &title, x: "iteration", y: &y_learning }, &report.learning_curves)?;
    let mut outputs = vec![
        (REPORT_MD, render_markdown(&report)),
        (REPORT_JSON, serde_json::to_string_pretty(&report)? + "\n"),
        (REPORT_CSV, table::csv(&report.rows)),
        (CURVES_SVG, curves),
    ];
    let adaptation = dir.join(ADAPTATION_SVG);
    if report.adaptation_curves.is_empty() {
        if adaptation.exists() {
            std::fs::remove_file(&adaptation)
                .with_context(|| format!("removing stale {}", adaptation.display()))?;
        }
    } else {
        let labels = Labels { title: &title, x: "reported trajectory k", y: &y_adaptation };
        outputs.push((ADAPTATION_SVG, render_svg(labels, &report.adaptation_curves)?));
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut files = Vec::new();
    for (name, text) in outputs {
        let path = dir.join(name);
        write_atomic(&path, text.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
        files.push(path);
    }
    Ok(Written { dir, files, report })
}
