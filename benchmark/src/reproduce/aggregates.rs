//! The aggregate metrics of a reproduction (docs/reproducing.md §Aggregate metrics): per
//! dataset and test protocol, each method's interquartile mean and median over seeds × test
//! tasks with stratified-bootstrap 95% intervals, and the probability that the study's first
//! method (CSRO in the paper's tables) improves on each other one ([`crate::report::aggregate`]),
//! with the seeds and tasks behind each figure. The bootstrap streams are seeded from the
//! dataset, protocol and methods, so the tables are the same bytes every time.

use std::fmt::Write as _;

use omrl_sim::seeding::stream;
use rand::RngCore;
use serde::Serialize;

use super::{Scores, Study, protocol_label};
use crate::report::aggregate::{Interval, ScoreMatrix, improvement_interval, interval, iqm, median};
use crate::report::intervals::render_intervals;

/// Bootstrap resamples per interval (rliable's default).
pub const BOOTSTRAP_REPS: usize = 50_000;

/// One method's aggregates on one dataset under one protocol.
#[derive(Debug, Clone, Serialize)]
pub struct AggregateRow {
    /// Family of the data.
    pub family: String,
    /// Protocol name.
    pub protocol: String,
    /// Method.
    pub method: String,
    /// Seeds behind the figures.
    pub seeds: usize,
    /// Test tasks per seed.
    pub tasks: usize,
    /// Interquartile mean of the per-task final returns.
    pub iqm: Interval,
    /// Median over tasks of the per-task mean final return.
    pub median: Interval,
    /// P(the study's first method > this one), for every method but the first.
    pub first_improves: Option<Interval>,
}

/// The score matrix (seeds × test tasks) of `method` on `family` under `protocol`, from the
/// finished seeds; `None` without any, or if their task counts differ.
fn matrix(scores: &Scores, seeds: u64, family: &str, method: &str, protocol: &str) -> Option<ScoreMatrix> {
    let rows: Vec<Vec<f64>> = (0..seeds)
        .filter_map(|s| {
            scores.get(&(family.to_owned(), method.to_owned(), s))?.per_task.get(protocol).cloned()
        })
        .collect();
    ScoreMatrix::new(&rows)
}

/// A bootstrap seed named by what it resamples.
fn seed(parts: &[&str]) -> u64 {
    let mut path = vec!["reproduce", "bootstrap"];
    path.extend_from_slice(parts);
    stream(0, &path).next_u64()
}

/// Every row of `study` under every protocol.
pub fn aggregates(study: &Study, scores: &Scores, seeds: u64) -> Vec<AggregateRow> {
    let mut rows = Vec::new();
    for p in &study.protocols {
        let protocol = p.to_string();
        let first = study.methods.first().and_then(|m| matrix(scores, seeds, &study.family, m, &protocol));
        for (k, &method) in study.methods.iter().enumerate() {
            let Some(m) = matrix(scores, seeds, &study.family, method, &protocol) else { continue };
            let name = [study.family.as_str(), protocol.as_str(), method];
            let first_improves = match (&first, k) {
                (Some(f), 1..) => improvement_interval(
                    f,
                    &m,
                    BOOTSTRAP_REPS,
                    seed(&[&name[..], &["improvement", study.methods[0]]].concat()),
                ),
                _ => None,
            };
            rows.push(AggregateRow {
                family: study.family.clone(),
                protocol: protocol.clone(),
                method: method.to_owned(),
                seeds: m.runs(),
                tasks: m.tasks(),
                iqm: interval(&m, iqm, BOOTSTRAP_REPS, seed(&[&name[..], &["iqm"]].concat())),
                median: interval(&m, median, BOOTSTRAP_REPS, seed(&[&name[..], &["median"]].concat())),
                first_improves,
            });
        }
    }
    rows
}

/// `rows` (one study's) as a Markdown section, one table per protocol.
pub fn markdown(study: &Study, rows: &[AggregateRow]) -> String {
    if rows.is_empty() {
        return String::new();
    }
    let show = |i: &Interval| format!("{:.2} [{:.2}, {:.2}]", i.point, i.lo, i.hi);
    let mut md = format!(
        "\n### {}: aggregate metrics over seeds × test tasks\n\nInterquartile mean and median of the \
         per-task final returns (Agarwal et al. 2021, rliable's definitions) with stratified-bootstrap \
         95% intervals ({BOOTSTRAP_REPS} resamples, seeded), and the probability that {} scores higher \
         than the method on a test task, averaged over tasks.\n",
        study.family,
        study.methods.first().copied().unwrap_or("the first method")
    );
    for &p in &study.protocols {
        let (protocol, label) = (p.to_string(), protocol_label(p));
        let these: Vec<&AggregateRow> = rows.iter().filter(|r| r.protocol == protocol).collect();
        if these.is_empty() {
            continue;
        }
        let _ = writeln!(
            md,
            "\n{label}:\n\n| method | seeds × tasks | IQM [95% CI] | median [95% CI] | P({} > method) |",
            study.methods[0]
        );
        md.push_str("|---|---|---|---|---|\n");
        for r in these {
            let poi = r.first_improves.as_ref().map_or("—".to_owned(), show);
            let _ = writeln!(
                md,
                "| {} | {} × {} | {} | {} | {poi} |",
                r.method,
                r.seeds,
                r.tasks,
                show(&r.iqm),
                show(&r.median)
            );
        }
    }
    md
}

/// `rows` as CSV, the intervals as `_lo`/`_hi` columns.
pub fn csv(rows: &[AggregateRow]) -> String {
    let mut out = "family,protocol,method,seeds,tasks,iqm,iqm_lo,iqm_hi,median,median_lo,median_hi,\
                   first_improves,first_improves_lo,first_improves_hi\n"
        .to_owned();
    let i = |v: &Interval| format!("{},{},{}", v.point, v.lo, v.hi);
    for r in rows {
        let poi = r.first_improves.as_ref().map_or(",,".to_owned(), i);
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{poi}",
            r.family,
            r.protocol,
            r.method,
            r.seeds,
            r.tasks,
            i(&r.iqm),
            i(&r.median)
        );
    }
    out
}

/// Per protocol, the interval plots of `rows` (one study's) in `dir`: `iqm-<protocol>.svg` (every
/// method) and `improvement-<protocol>.svg` (P(first method > each other)).
pub fn write_plots(dir: &std::path::Path, study: &Study, rows: &[AggregateRow]) -> anyhow::Result<()> {
    for &p in &study.protocols {
        let (protocol, label) = (p.to_string(), protocol_label(p));
        let these: Vec<&AggregateRow> = rows.iter().filter(|r| r.protocol == protocol).collect();
        if these.is_empty() {
            continue;
        }
        let iqm: Vec<(String, Interval)> = these.iter().map(|r| (r.method.clone(), r.iqm)).collect();
        let title = format!("{}: IQM of the final return, {label}", study.family);
        let svg = render_intervals(&title, "interquartile mean over seeds × test tasks (95% CI)", &iqm)?;
        crate::atomic::write_atomic(&dir.join(format!("iqm-{protocol}.svg")), svg.as_bytes())?;
        let poi: Vec<(String, Interval)> =
            these.iter().filter_map(|r| Some((r.method.clone(), r.first_improves?))).collect();
        if !poi.is_empty() {
            let title = format!("{}: P({} > method), {label}", study.family, study.methods[0]);
            let svg = render_intervals(&title, "probability of improvement (95% CI)", &poi)?;
            crate::atomic::write_atomic(&dir.join(format!("improvement-{protocol}.svg")), svg.as_bytes())?;
        }
    }
    Ok(())
}
