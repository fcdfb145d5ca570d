//! The final-results table: one row per protocol and task set, our mean ± sample std over the
//! runs beside the paper's number, and where each of our numbers came from. Rendered as Markdown
//! and CSV; serialised as is into `report.json`.

use std::collections::BTreeMap;

use omrl_agents::protocol::Protocol;
use serde::Serialize;

use super::load::{ORDER, RunData, TaskSet, summary_of};
use super::paper::{PaperValue, paper_value};
use super::stats::MeanStd;
use crate::train::TestProtocol;

/// One row: a protocol on a task set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// `test` or `train`.
    pub tasks: &'static str,
    /// The protocol.
    pub protocol: Protocol,
    /// The paper's name for it (`w/ Np`, `w/o Np`, `offline context`).
    pub label: &'static str,
    /// Mean ± sample std over the runs that have this number.
    pub ours: MeanStd,
    /// Each contributing run's value, in run order.
    pub per_run: Vec<f64>,
    /// The paper's number, where it published one (test tasks only).
    pub paper: Option<PaperValue>,
    /// Where our number came from: `omrl eval` files or the last evaluated iteration.
    pub source: String,
}

/// The paper's column name for a protocol.
fn label(p: Protocol) -> &'static str {
    match p {
        Protocol::Np => "w/ Np",
        Protocol::Online => "w/o Np",
        Protocol::Offline => "offline context",
    }
}

/// The distinct sources of a row with how many runs each, in first-seen order.
fn describe_sources(sources: &[String]) -> String {
    let mut counts: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    for (i, s) in sources.iter().enumerate() {
        counts.entry(s).or_insert((i, 0)).1 += 1;
    }
    if counts.len() == 1 {
        return sources[0].clone();
    }
    let mut parts: Vec<(usize, String)> = counts
        .into_iter()
        .map(|(s, (first, n))| (first, format!("{s} ({n} run{})", if n == 1 { "" } else { "s" })))
        .collect();
    parts.sort();
    parts.into_iter().map(|(_, s)| s).collect::<Vec<_>>().join("; ")
}

/// The rows for `runs`: every protocol on the test tasks (from `eval/<p>-test.json` where a
/// run has it, else from its last evaluated iteration), then every protocol some run has an
/// `eval/<p>-train.json` for.
pub fn final_rows(runs: &[RunData]) -> Vec<Row> {
    let spec = &runs[0].spec;
    let mut rows = Vec::new();
    for p in ORDER {
        let (values, sources): (Vec<f64>, Vec<String>) = runs
            .iter()
            .map(|r| match r.eval(p, TaskSet::Test) {
                Some(e) => (e.result.average_return, format!("omrl eval ({})", e.name)),
                None => {
                    let (epoch, e) = r.last_evaluated();
                    (
                        summary_of(e, p).average_return,
                        format!("progress.jsonl, last evaluated iteration {epoch}"),
                    )
                }
            })
            .unzip();
        rows.push(Row {
            tasks: TaskSet::Test.name(),
            protocol: p,
            label: label(p),
            ours: MeanStd::of(&values).expect("at least one run"),
            per_run: values,
            paper: paper_value(&spec.method, &spec.family, TestProtocol::Reference(p)),
            source: describe_sources(&sources),
        });
    }
    for p in ORDER {
        let files: Vec<_> = runs.iter().filter_map(|r| r.eval(p, TaskSet::Train)).collect();
        let values: Vec<f64> = files.iter().map(|e| e.result.average_return).collect();
        let Some(ours) = MeanStd::of(&values) else { continue };
        let name = &files[0].name;
        let source = if files.len() == runs.len() {
            format!("omrl eval ({name})")
        } else {
            format!("omrl eval ({name}), {} of {} runs", files.len(), runs.len())
        };
        rows.push(Row {
            tasks: TaskSet::Train.name(),
            protocol: p,
            label: label(p),
            ours,
            per_run: values,
            paper: None,
            source,
        });
    }
    rows
}

/// Our value as `mean ± std (n = N)`.
fn ours_cell(m: &MeanStd) -> String {
    format!("{} (n = {})", m.display(2), m.n)
}

/// The paper's value as `mean ± std`, or a dash.
fn paper_cell(p: &Option<PaperValue>) -> String {
    p.map_or_else(|| "—".to_owned(), |p| format!("{:.1} ± {:.1} ({})", p.mean, p.std, p.source))
}

/// The rows as a Markdown table with a note on the statistics.
pub fn markdown(rows: &[Row], method: &str) -> String {
    let mut out = format!(
        "| tasks | protocol | ours: mean ± sample std | paper ({method}) | source of ours |\n|---|---|---|---|---|\n"
    );
    for r in rows {
        out.push_str(&format!(
            "| {} | {} (`{}`) | {} | {} | {} |\n",
            r.tasks,
            r.label,
            r.protocol,
            ours_cell(&r.ours),
            paper_cell(&r.paper),
            r.source
        ));
    }
    out.push_str(
        "\nOurs: average return over the tasks (the last reported trajectory, docs/protocols.md §4.5), then mean ± \
         **sample** standard deviation (n − 1) over the n runs (seeds); one run shows no ±. Paper: \
         mean ± std as published.\n",
    );
    out
}

/// A CSV field, quoted when it holds a comma, quote or newline.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_owned() }
}

/// The rows as CSV (`std` empty for one run; `paper_*` empty where the paper has no number;
/// `per_run` space-separated in run order).
pub fn csv(rows: &[Row]) -> String {
    let mut out = "tasks,protocol,label,n,mean,sample_std,paper_mean,paper_std,paper_source,source,per_run\n"
        .to_owned();
    for r in rows {
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
        let fields = [
            r.tasks.to_owned(),
            r.protocol.to_string(),
            r.label.to_owned(),
            r.ours.n.to_string(),
            r.ours.mean.to_string(),
            opt(r.ours.std),
            opt(r.paper.map(|p| p.mean)),
            opt(r.paper.map(|p| p.std)),
            r.paper.map_or(String::new(), |p| p.source.to_owned()),
            r.source.clone(),
            r.per_run.iter().map(f64::to_string).collect::<Vec<_>>().join(" "),
        ];
        out.push_str(&fields.iter().map(|f| csv_field(f)).collect::<Vec<_>>().join(","));
        out.push('\n');
    }
    out
}
