//! How long an experiment must train before it reproduces the paper (docs/reproducing.md): for
//! every protocol the paper published a number for, the first iteration from which the mean
//! learning curve over the runs, averaged over the last [`WINDOW`] evaluated iterations to damp
//! the noise of single evaluations, stays inside the paper's mean ± 2 std up to the last
//! evaluated iteration, and by how much it stays inside. The shortest budget that holds for all
//! of them is the largest of those.

use omrl_agents::protocol::Protocol;
use serde::Serialize;

use super::paper::PaperValue;
use super::plot::Series;
use super::table::Row;

/// Evaluated iterations the curve is averaged over (the trailing mean).
pub const WINDOW: usize = 5;

/// When one protocol's mean learning curve enters the paper's band for good.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BandEntry {
    /// The protocol.
    pub protocol: Protocol,
    /// The paper's number the band is around.
    pub paper: PaperValue,
    /// The first (0-based) iteration from which every evaluated iteration's mean lies inside
    /// `paper.mean ± 2·paper.std`; `None` when the last one lies outside.
    pub inside_from_iteration: Option<usize>,
    /// Training steps done at the end of that iteration.
    pub inside_from_steps: Option<usize>,
    /// The last evaluated iteration of the curve.
    pub last_iteration: usize,
    /// From that iteration on, the smallest distance of the averaged curve inside the band's
    /// edge.
    pub smallest_margin: Option<f64>,
}

/// One entry per test-task row with a paper number whose protocol has a learning curve;
/// `steps_per_iteration` converts iterations to training steps.
pub fn band_entries(curves: &[Series], rows: &[Row], steps_per_iteration: usize) -> Vec<BandEntry> {
    rows.iter()
        .filter_map(|row| {
            let paper = row.paper?;
            let curve = curves.iter().find(|s| s.protocol == row.protocol)?;
            let last = curve.mean.last()?;
            let ys: Vec<f64> = curve.mean.iter().map(|p| p.y.mean).collect();
            let averaged: Vec<f64> = (0..ys.len())
                .map(|i| {
                    let w = &ys[(i + 1).saturating_sub(WINDOW)..=i];
                    w.iter().sum::<f64>() / w.len() as f64
                })
                .collect();
            let margin = |y: f64| 2.0 * paper.std - (y - paper.mean).abs();
            let from = averaged
                .iter()
                .rposition(|&y| margin(y) < 0.0)
                .map_or(Some(0), |i| (i + 1 < averaged.len()).then_some(i + 1));
            let iteration = from.map(|i| curve.mean[i].x as usize);
            let smallest_margin =
                from.map(|i| averaged[i..].iter().map(|&y| margin(y)).fold(f64::INFINITY, f64::min));
            Some(BandEntry {
                protocol: row.protocol,
                paper,
                inside_from_iteration: iteration,
                inside_from_steps: iteration.map(|i| (i + 1) * steps_per_iteration),
                last_iteration: last.x as usize,
                smallest_margin,
            })
        })
        .collect()
}

/// The `## Budget` section of `report.md` (empty without entries).
pub fn markdown(entries: &[BandEntry]) -> String {
    if entries.is_empty() {
        return String::new();
    }
    let mut md = format!(
        "\n## Budget\n\nThe first iteration from which the mean learning curve over the runs, averaged over the \
         last {WINDOW} evaluated iterations, stays inside the paper's mean ± 2 std up to the last evaluated \
         iteration, and the smallest distance inside the band's edge from there on (docs/reproducing.md).\n\n\
         | protocol | paper band | inside from iteration | training steps | smallest margin |\n|---|---|---|---|---|\n"
    );
    for e in entries {
        let (lo, hi) = (e.paper.mean - 2.0 * e.paper.std, e.paper.mean + 2.0 * e.paper.std);
        let (from, steps, margin) = match (e.inside_from_iteration, e.inside_from_steps, e.smallest_margin) {
            (Some(i), Some(s), Some(m)) => (i.to_string(), s.to_string(), format!("{m:.2}")),
            _ => (format!("not by iteration {}", e.last_iteration), "—".to_owned(), "—".to_owned()),
        };
        md.push_str(&format!("| {} | [{lo:.2}, {hi:.2}] | {from} | {steps} | {margin} |\n", e.protocol));
    }
    match entries.iter().map(|e| e.inside_from_steps).collect::<Option<Vec<_>>>() {
        Some(steps) => md.push_str(&format!(
            "\nEvery curve is inside from **{} training steps** on.\n",
            steps.into_iter().max().unwrap_or(0)
        )),
        None => md.push_str("\nSome curve is outside its band at the last evaluated iteration.\n"),
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::stats::{CurvePoint, MeanStd};

    fn series(protocol: Protocol, ys: &[f64]) -> Series {
        let mean = ys
            .iter()
            .enumerate()
            .map(|(i, &y)| CurvePoint { x: i as f64, y: MeanStd { mean: y, std: None, n: 1 } })
            .collect();
        Series { protocol, per_run: Vec::new(), mean }
    }

    fn row(protocol: Protocol, paper: Option<(f64, f64)>) -> Row {
        Row {
            tasks: "test",
            protocol,
            label: "",
            ours: MeanStd { mean: 0.0, std: None, n: 1 },
            per_run: Vec::new(),
            paper: paper.map(|(mean, std)| PaperValue { mean, std, source: "test" }),
            source: String::new(),
        }
    }

    #[test]
    fn the_entry_is_where_the_averaged_curve_enters_the_band_for_good() {
        // Band [-8, -4.8]. Trailing means of 5: -20, -13.5, -12, -10.875, -9.9, -7.6, -7.3.
        let np = series(Protocol::Np, &[-20.0, -7.0, -9.0, -7.5, -6.0, -8.5, -5.5]);
        // Band [-10.4, -8]: trailing means -9, -9, -10, -11.25: never stays.
        let online = series(Protocol::Online, &[-9.0, -9.0, -12.0, -14.0]);
        let rows = [
            row(Protocol::Np, Some((-6.4, 0.8))),
            row(Protocol::Online, Some((-9.2, 0.6))),
            row(Protocol::Offline, None),
        ];
        let e = band_entries(&[np, online], &rows, 500);
        assert_eq!(e.len(), 2, "no paper number, no entry");
        assert_eq!(
            (e[0].inside_from_iteration, e[0].inside_from_steps, e[0].last_iteration),
            (Some(5), Some(3000), 6)
        );
        assert!((e[0].smallest_margin.unwrap() - 0.4).abs() < 1e-9, "{:?}", e[0].smallest_margin);
        assert_eq!(
            (e[1].inside_from_iteration, e[1].inside_from_steps, e[1].smallest_margin),
            (None, None, None)
        );
        let md = markdown(&e);
        assert!(
            md.contains("| np | [-8.00, -4.80] | 5 | 3000 | 0.40 |") && md.contains("not by iteration 3"),
            "{md}"
        );
        assert!(md.contains("Some curve is outside"), "{md}");
        let always = series(Protocol::Np, &[-6.0, -6.5]);
        let e = band_entries(&[always], &rows[..1], 500);
        assert_eq!(e[0].inside_from_iteration, Some(0));
        assert!(markdown(&e).contains("from **500 training steps**"));
    }
}
