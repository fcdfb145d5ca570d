//! The outputs of `omrl reproduce` in `OUT/`:
//! - `tables.md`: the paper's tables (ours beside the published number, with each row's context
//!   shift), then per dataset the full method × protocol matrix, its context-shift tables and its
//!   aggregate metrics (IQM, median, probability of improvement, [`aggregates`]), then the
//!   provenance;
//! - `tables.json` (everything), `paper-tables.csv` (the paper tables' rows) and `tables.csv`
//!   (the matrices);
//! - per dataset `OUT/<family>/shift.csv|json`, `aggregates.csv|json`, the interval plots
//!   `iqm-<protocol>.svg` and `improvement-<protocol>.svg`, and the t-SNE figures
//!   `tsne-<method>.svg|csv`.

use std::fmt::Write as _;

use anyhow::Context;
use serde::Serialize;

use super::{Cell, ReproduceOptions, Scores, Study, Suite, aggregates, cell, protocol_label};
use crate::analysis::shift::{RunShift, ShiftSummary, ShiftTable};
use crate::atomic::write_atomic;
use crate::profile::Profile;
use crate::provenance::{GIT_REVISION, OMRL_VERSION};
use crate::report::document::machine;
use crate::report::stats::MeanStd;

/// Per dataset: the aggregate metrics as CSV ([`aggregates::csv`]).
pub const AGGREGATES_CSV: &str = "aggregates.csv";
/// Per dataset: the aggregate metrics as JSON.
pub const AGGREGATES_JSON: &str = "aggregates.json";

/// One row of a paper table with our numbers.
#[derive(Debug, Clone, Serialize)]
struct RowResult {
    label: String,
    #[serde(flatten)]
    cell: Cell,
    shift: ShiftSummary,
}

/// A paper table with our numbers.
#[derive(Debug, Clone, Serialize)]
struct TableResult {
    id: &'static str,
    title: String,
    rows: Vec<RowResult>,
}

/// `mean ± std (n k)` or `—`.
fn show(v: Option<MeanStd>) -> String {
    v.map_or("—".to_owned(), |m| format!("{} (n {})", m.display(2), m.n))
}

fn paper_cell(c: &Cell) -> String {
    c.paper.map_or("—".to_owned(), |(m, s, _)| format!("{m} ± {s}"))
}

/// `yes`, `**no**` or `—` for [`Cell::within_two_std`].
fn band_cell(c: &Cell) -> &'static str {
    match c.within_two_std {
        Some(true) => "yes",
        Some(false) => "**no**",
        None => "—",
    }
}

fn opt(v: Option<MeanStd>) -> String {
    v.map_or("—".to_owned(), |m| m.display(2))
}

/// The paper tables filled in from `scores`.
fn table_results(suite: &Suite, scores: &Scores, seeds: u64) -> Vec<TableResult> {
    suite
        .tables
        .iter()
        .map(|t| TableResult {
            id: t.id,
            title: t.title.clone(),
            rows: t
                .rows
                .iter()
                .map(|r| {
                    let name = r.protocol.to_string();
                    let shifts: Vec<_> = (0..seeds)
                        .filter_map(|s| {
                            scores
                                .get(&(r.family.clone(), r.method.to_owned(), s))?
                                .shift
                                .protocols
                                .get(&name)
                        })
                        .collect();
                    RowResult {
                        label: r.label.clone(),
                        cell: cell(scores, seeds, &r.family, r.method, r.protocol),
                        shift: ShiftSummary::of(&shifts),
                    }
                })
                .collect(),
        })
        .collect()
}

/// Writes every output (module docs).
/// `timing` is (this invocation's wall time, the time the runs recorded), in seconds.
pub(super) fn write_outputs(
    opts: &ReproduceOptions,
    profile: &Profile,
    suite: &Suite,
    studies: &[Study],
    scores: &Scores,
    cells: &[Cell],
    timing: (f64, f64),
) -> anyhow::Result<()> {
    let (wall_s, recorded_s) = timing;
    let tables = table_results(suite, scores, opts.seeds);
    let mut md = String::new();
    let _ = writeln!(md, "# `{}`\n\nProfile `{}`.\n", opts.invocation(), opts.profile);
    let _ = writeln!(md, "Profile: {}\n", profile.description);
    if let Some(caveat) = &profile.caveat {
        let _ = writeln!(md, "> **Not a reproduction.** {caveat}\n");
    }
    let _ = writeln!(
        md,
        "Final return on the test tasks (last reported trajectory, mean over repeats and tasks, \
         docs/protocols.md §4.5). Ours: mean ± sample std over the finished seeds of 0..{} (n = how \
         many); paper: the CSRO paper's number. Context shift of each row (measured, see below): \
         normalised distance of the protocol's z's from the offline z's (0 none, 1 = another task's) \
         and linear-probe task accuracy. \"in ± 2σ\": whether our mean lies inside the paper's mean ± 2 \
         std.\n",
        opts.seeds
    );
    let marked: Vec<&Cell> =
        tables.iter().flat_map(|t| &t.rows).filter_map(|r| r.cell.within_two_std.map(|_| &r.cell)).collect();
    let inside = marked.iter().filter(|c| c.within_two_std == Some(true)).count();
    let _ = writeln!(
        md,
        "**{inside} of the {} rows with a published number lie inside the paper's mean ± 2σ.**\n",
        marked.len()
    );
    for t in &tables {
        let _ = writeln!(md, "## {}\n", t.title);
        let _ = writeln!(
            md,
            "| row | runs | ours | paper | in ± 2σ | shift: normalised distance | shift: probe accuracy |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|");
        for r in &t.rows {
            let _ = writeln!(
                md,
                "| {} | `{}` @ {} | {} | {} | {} | {} | {} |",
                r.label,
                r.cell.method,
                r.cell.protocol,
                show(r.cell.ours),
                paper_cell(&r.cell),
                band_cell(&r.cell),
                opt(r.shift.normalised_distance),
                opt(r.shift.probe_accuracy)
            );
        }
        md.push('\n');
        if t.id == "table2" {
            md.push_str(&np_claims(&t.rows));
        }
    }
    for study in studies {
        let _ = writeln!(md, "## {}: every method under every test protocol\n", study.family);
        let mut header = "| method |".to_owned();
        for &p in &study.protocols {
            let _ = write!(header, " {}: ours | paper |", protocol_label(p));
        }
        let _ = writeln!(md, "{header}\n|---|{}", "---|---|".repeat(study.protocols.len()));
        for m in &study.methods {
            let _ = write!(md, "| {m} |");
            for &p in &study.protocols {
                let name = p.to_string();
                let c =
                    cells.iter().find(|c| c.family == study.family && c.method == *m && c.protocol == name);
                let (ours, paper) =
                    c.map_or(("—".to_owned(), "—".to_owned()), |c| (show(c.ours), paper_cell(c)));
                let _ = write!(md, " {ours} | {paper} |");
            }
            md.push('\n');
        }
        let runs: Vec<(&str, &RunShift)> = scores
            .iter()
            .filter(|((f, _, _), _)| *f == study.family)
            .map(|((_, m, _), r)| (m.as_str(), &r.shift))
            .collect();
        let columns: Vec<(String, String)> =
            study.protocols.iter().map(|&p| (p.to_string(), protocol_label(p).to_owned())).collect();
        let shift = ShiftTable::new(&study.methods, &columns, &runs);
        md.push_str(&shift.markdown());
        let dir = opts.out.join(&study.family);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        shift.write(&dir)?;
        let rows = aggregates::aggregates(study, scores, opts.seeds);
        md.push_str(&aggregates::markdown(study, &rows));
        write_atomic(&dir.join(AGGREGATES_CSV), aggregates::csv(&rows).as_bytes())?;
        write_atomic(&dir.join(AGGREGATES_JSON), (serde_json::to_string_pretty(&rows)? + "\n").as_bytes())?;
        aggregates::write_plots(&dir, study, &rows)?;
        let _ = writeln!(
            md,
            "\nt-SNE of each method's test-task representations (paper Figure 8; seed 0, the z's of \
             independent Np runs): `{}/tsne-<method>.svg`, points in `tsne-<method>.csv`.\n",
            study.family
        );
        if study.protocols.contains(&crate::train::TestProtocol::OodBehaviour) {
            let _ = writeln!(
                md,
                "The same from OOD-behaviour contexts (docs/protocols.md §4.8; the profile's contexts per \
                 task, evenly over the sources): `{}/tsne-ood-<method>.svg`.\n",
                study.family
            );
        }
    }
    let _ = writeln!(md, "## Provenance\n");
    let _ = writeln!(md, "- command: `{}`", opts.invocation());
    let _ = writeln!(md, "- omrl {OMRL_VERSION}, git revision {GIT_REVISION}");
    let _ = writeln!(md, "- machine: {}", machine());
    let _ = writeln!(md, "- wall time of this invocation: {wall_s:.0} s (finished work is reused)");
    let _ = writeln!(
        md,
        "- time the {} runs recorded making themselves (iterations' train and eval time, pre-training; \
         whichever invocations did it, with the runs side by side as `--jobs` set): {recorded_s:.0} s ({:.1} h). \
         Not in it: collecting the datasets and scoring the protocols.",
        scores.len(),
        recorded_s / 3600.0
    );
    std::fs::create_dir_all(&opts.out).with_context(|| format!("creating {}", opts.out.display()))?;
    write_atomic(&opts.out.join("tables.md"), md.as_bytes())?;
    let json = serde_json::json!({
        "suite": opts.suite,
        "profile": opts.profile,
        "profile_caveat": profile.caveat,
        "seeds": opts.seeds,
        "tables": tables,
        "cells": cells,
    });
    write_atomic(&opts.out.join("tables.json"), serde_json::to_string_pretty(&json)?.as_bytes())?;
    write_atomic(&opts.out.join("tables.csv"), cells_csv(cells).as_bytes())?;
    write_atomic(&opts.out.join("paper-tables.csv"), rows_csv(&tables).as_bytes())?;
    Ok(())
}

/// The paper's two claims about Table 2 checked on our numbers (docs/reproducing.md): the
/// methods' order with Np (as the pairs the paper orders strictly that we order the same way)
/// and, per method, whether Np is at least as good as the online prior protocol.
fn np_claims(rows: &[RowResult]) -> String {
    let of = |protocol: &str| -> Vec<(&str, f64, f64)> {
        rows.iter()
            .filter(|r| r.cell.protocol == protocol)
            .filter_map(|r| Some((r.cell.method.as_str(), r.cell.ours?.mean, r.cell.paper?.0)))
            .collect()
    };
    let (np, online) = (of("np"), of("online"));
    if np.len() < 2 {
        return String::new();
    }
    let mut ours = np.clone();
    ours.sort_by(|a, b| b.1.total_cmp(&a.1));
    let order: Vec<String> = ours.iter().map(|(m, v, _)| format!("{m} ({v:.2})")).collect();
    let (mut same, mut pairs) = (0, 0);
    for (i, a) in np.iter().enumerate() {
        for b in &np[i + 1..] {
            if a.2 != b.2 {
                pairs += 1;
                same += usize::from((a.1 > b.1) == (a.2 > b.2));
            }
        }
    }
    let mut md = format!(
        "**Order with Np.** Ours: {}. Of the {pairs} pairs of methods the paper orders, we order {same} \
         the same way.\n\n",
        order.join(" > ")
    );
    let verdicts: Vec<String> = np
        .iter()
        .filter_map(|(m, with, _)| {
            let (_, without, _) = online.iter().find(|(o, ..)| o == m)?;
            Some(format!("{m} {}", if with >= without { "yes" } else { "**no**" }))
        })
        .collect();
    if !verdicts.is_empty() {
        md.push_str(&format!("**w/ Np at least as good as w/o Np:** {}.\n\n", verdicts.join(", ")));
    }
    md
}

/// `n,mean,sample_std` of a cell (empty fields when it has no seed).
fn stats_fields(c: &Cell) -> String {
    let (n, mean, std) = c.ours.map_or((0, String::new(), String::new()), |m| {
        (m.n, m.mean.to_string(), m.std.map_or(String::new(), |s| s.to_string()))
    });
    let (pm, ps) = c.paper.map_or((String::new(), String::new()), |(m, s, _)| (m.to_string(), s.to_string()));
    let band = c.within_two_std.map_or(String::new(), |b| b.to_string());
    format!("{n},{mean},{std},{pm},{ps},{band}")
}

fn cells_csv(cells: &[Cell]) -> String {
    let mut csv =
        "family,method,protocol,n,mean,sample_std,paper_mean,paper_std,within_two_std,per_seed\n".to_owned();
    for c in cells {
        let seeds: Vec<String> = c.per_seed.iter().map(f64::to_string).collect();
        let _ =
            writeln!(csv, "{},{},{},{},{}", c.family, c.method, c.protocol, stats_fields(c), seeds.join(" "));
    }
    csv
}

fn rows_csv(tables: &[TableResult]) -> String {
    let mut csv = "table,row,family,method,protocol,n,mean,sample_std,paper_mean,paper_std,within_two_std,\
                   normalised_distance,probe_accuracy\n"
        .to_owned();
    let mean = |m: Option<MeanStd>| m.map_or(String::new(), |m| m.mean.to_string());
    for t in tables {
        for r in &t.rows {
            let c = &r.cell;
            let _ = writeln!(
                csv,
                "{},\"{}\",{},{},{},{},{},{}",
                t.id,
                r.label,
                c.family,
                c.method,
                c.protocol,
                stats_fields(c),
                mean(r.shift.normalised_distance),
                mean(r.shift.probe_accuracy)
            );
        }
    }
    csv
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(method: &str, protocol: &str, ours: f64, paper: f64) -> RowResult {
        let ours = MeanStd::of(&[ours]);
        let paper = Some((paper, 1.0, "test"));
        RowResult {
            label: format!("{method} {protocol}"),
            cell: Cell {
                family: "point-robot".into(),
                method: method.into(),
                protocol: protocol.into(),
                per_seed: Vec::new(),
                ours,
                paper,
                within_two_std: super::super::within_two_std(ours, paper),
            },
            shift: ShiftSummary { distance: None, normalised_distance: None, probe_accuracy: None },
        }
    }

    #[test]
    fn np_claims_count_the_pairs_in_the_papers_order_and_check_np_per_method() {
        // The paper: a (−6) > b (−8) = c (−8) > d (−12); ours swaps b and d.
        let rows = [
            row("a", "np", -5.0, -6.0),
            row("b", "np", -13.0, -8.0),
            row("c", "np", -9.0, -8.0),
            row("d", "np", -10.0, -12.0),
            row("a", "online", -7.0, -9.0),
            row("b", "online", -11.0, -10.0),
        ];
        let md = np_claims(&rows);
        assert!(md.contains("Ours: a (-5.00) > c (-9.00) > d (-10.00) > b (-13.00)"), "{md}");
        // Five strictly ordered pairs (b–c is a tie); b < d is the one we get wrong.
        assert!(md.contains("Of the 5 pairs of methods the paper orders, we order 4 the same way"), "{md}");
        assert!(md.contains("a yes, b **no**"), "{md}");
        assert_eq!(np_claims(&rows[..1]), "", "one method has no order");
    }
}
