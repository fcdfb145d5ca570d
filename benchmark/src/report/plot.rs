//! The report's curves: their data (per protocol, aggregated over seeds) and their rendering as
//! SVG with plotters. Learning curves come from `progress.jsonl`, adaptation curves from the
//! `omrl eval` results' `average_curve`.

use std::ops::Range;

use anyhow::anyhow;
use omrl_agents::protocol::Protocol;
use plotters::prelude::*;
use serde::Serialize;

use super::load::{ORDER, RunData, TaskSet, summary_of};
use super::stats::{CurvePoint, aggregate_curves};

/// One protocol's curve over the runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Series {
    /// The protocol.
    pub protocol: Protocol,
    /// Each run's own (x, y) points, in run order (only runs that have the curve).
    pub per_run: Vec<Vec<(f64, f64)>>,
    /// Mean ± sample std over `per_run` at the x values all of them have.
    pub mean: Vec<CurvePoint>,
}

/// One series per protocol in [`ORDER`], from each run's points (`None` for a run without the
/// curve); protocols no run has are left out.
fn per_protocol(
    runs: &[RunData],
    points: impl Fn(&RunData, Protocol) -> Option<Vec<(f64, f64)>>,
) -> Vec<Series> {
    ORDER
        .iter()
        .filter_map(|&protocol| {
            let per_run: Vec<_> = runs.iter().filter_map(|r| points(r, protocol)).collect();
            let mean = aggregate_curves(&per_run);
            (!mean.is_empty()).then_some(Series { protocol, per_run, mean })
        })
        .collect()
}

/// Learning curves: the test-task average return of every evaluated iteration, per protocol.
pub fn learning_series(runs: &[RunData]) -> Vec<Series> {
    per_protocol(runs, |r, p| {
        Some(
            r.evaluated()
                .into_iter()
                .map(|(epoch, e)| (epoch as f64, summary_of(e, p).average_return))
                .collect(),
        )
    })
}

/// Adaptation curves: the return of the k-th reported trajectory (k from 1) on the test tasks,
/// per protocol, from the runs that have `eval/<protocol>-test.json`.
pub fn adaptation_series(runs: &[RunData]) -> Vec<Series> {
    per_protocol(runs, |r, p| {
        let curve = &r.eval(p, TaskSet::Test)?.result.average_curve;
        Some(curve.iter().enumerate().map(|(k, &y)| ((k + 1) as f64, y)).collect())
    })
}

/// The colour of a protocol's curves.
fn color(p: Protocol) -> RGBColor {
    match p {
        Protocol::Np => RGBColor(214, 39, 40),
        Protocol::Online => RGBColor(31, 119, 180),
        Protocol::Offline => RGBColor(44, 160, 44),
    }
}

/// `lo..hi` widened by 5 % (or by 1 when flat), so curves do not touch the frame.
pub(super) fn padded(lo: f64, hi: f64) -> Range<f64> {
    let pad = if hi > lo { (hi - lo) * 0.05 } else { 1.0 };
    (lo - pad)..(hi + pad)
}

/// The corner of the plot whose legend box would cover the fewest curve points or bands.
fn legend_corner(series: &[Series], xs: &Range<f64>, ys: &Range<f64>) -> SeriesLabelPosition {
    use SeriesLabelPosition::{LowerLeft, LowerRight, UpperLeft, UpperRight};
    let frac = |v: f64, r: &Range<f64>| (v - r.start) / (r.end - r.start);
    let covered = |right: bool, upper: bool| {
        let points = series.iter().flat_map(|s| &s.mean);
        points
            .filter(|p| {
                let fx = frac(p.x, xs);
                let std = p.y.std.unwrap_or(0.0);
                let (lo, hi) = (frac(p.y.mean - std, ys), frac(p.y.mean + std, ys));
                let in_x = if right { fx > 0.6 } else { fx < 0.4 };
                let in_y = if upper { hi > 0.7 } else { lo < 0.3 };
                in_x && in_y
            })
            .count()
    };
    [(UpperLeft, false, true), (UpperRight, true, true), (LowerRight, true, false), (LowerLeft, false, false)]
        .into_iter()
        .min_by_key(|&(_, right, upper)| covered(right, upper))
        .map_or(UpperLeft, |(corner, _, _)| corner)
}

/// An x tick label: integers only (iterations and trajectory indices are whole numbers).
fn integer_label(x: &f64) -> String {
    if (x - x.round()).abs() < 1e-9 { format!("{x:.0}") } else { String::new() }
}

/// Axis titles and the figure title of one plot.
#[derive(Debug, Clone, Copy)]
pub struct Labels<'a> {
    /// Figure title.
    pub title: &'a str,
    /// x-axis description.
    pub x: &'a str,
    /// y-axis description.
    pub y: &'a str,
}

/// Renders `series` as an SVG document: each protocol's mean line with points and, over
/// several runs, a shaded ±1 sample-std band. `series` must not be empty.
pub fn render_svg(labels: Labels<'_>, series: &[Series]) -> anyhow::Result<String> {
    let spread = |p: &CurvePoint| p.y.std.unwrap_or(0.0);
    let (mut x0, mut x1, mut y0, mut y1) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for p in series.iter().flat_map(|s| &s.mean) {
        (x0, x1) = (x0.min(p.x), x1.max(p.x));
        (y0, y1) = (y0.min(p.y.mean - spread(p)), y1.max(p.y.mean + spread(p)));
    }
    let (xs, ys) = (padded(x0, x1), padded(y0, y1));
    let corner = legend_corner(series, &xs, &ys);
    let draw_err = |e: &dyn std::fmt::Display| anyhow!("drawing `{}`: {e}", labels.title);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 540)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw_err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(labels.title, ("sans-serif", 22))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(xs, ys)
            .map_err(|e| draw_err(&e))?;
        chart
            .configure_mesh()
            .x_desc(labels.x)
            .y_desc(labels.y)
            .x_label_formatter(&integer_label)
            .draw()
            .map_err(|e| draw_err(&e))?;
        for s in series {
            let c = color(s.protocol);
            if s.mean.iter().any(|p| p.y.std.is_some()) {
                let upper = s.mean.iter().map(|p| (p.x, p.y.mean + spread(p)));
                let lower = s.mean.iter().rev().map(|p| (p.x, p.y.mean - spread(p)));
                let band = Polygon::new(upper.chain(lower).collect::<Vec<_>>(), c.mix(0.18).filled());
                chart.draw_series(std::iter::once(band)).map_err(|e| draw_err(&e))?;
            }
            let line: Vec<(f64, f64)> = s.mean.iter().map(|p| (p.x, p.y.mean)).collect();
            let n = s.per_run.len();
            chart
                .draw_series(LineSeries::new(line.clone(), c.stroke_width(2)))
                .map_err(|e| draw_err(&e))?
                .label(format!("{} (n = {n})", s.protocol))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            chart
                .draw_series(line.into_iter().map(|xy| Circle::new(xy, 3, c.filled())))
                .map_err(|e| draw_err(&e))?;
        }
        chart
            .configure_series_labels()
            .position(corner)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| draw_err(&e))?;
        root.present().map_err(|e| draw_err(&e))?;
    }
    Ok(svg)
}
