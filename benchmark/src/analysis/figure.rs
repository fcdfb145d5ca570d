//! The t-SNE of test-task representations (paper Figure 8 and its Point-Robot appendix figure):
//! "for each test task, use the non-prior context collection strategy to sample 100 contexts",
//! colours by task from red to purple; and the same figure from OOD-behaviour contexts
//! (docs/protocols.md §4.8), which shows how other behaviour policies' contexts move the z's.
//!
//! What is sampled: per test task, [`FigureProfile::tsne_contexts_per_task`] independent runs of
//! the Np protocol (docs/protocols.md §4.3; the result `omrl eval RUN --protocol np --repeats C`
//! writes, `eval/np-test-bref-tref-rC.json`, reused when present), and from each run the z its
//! last reported trajectory ran: the z inferred from that run's whole Np context, the one the
//! reported return and the context-shift measure use. The z's are embedded by [`tsne`] from the
//! stream `figure/tsne` under the run seed. Tasks are ranked by their task parameter where the
//! family has a single scalar one (Cheetah-Vel's target velocity), else by index (Point-Robot's
//! goal angle grows with it), and coloured in rainbow order from red to purple.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, anyhow};
use omrl_agents::protocol::{Protocol, final_latents};
use omrl_sim::TaskFamily;
use omrl_sim::seeding::stream;
use plotters::prelude::*;

use super::LoadedRun;
use super::tsne::{TsneConfig, tsne};
use crate::atomic::write_atomic;
use crate::profile::FigureProfile;
use crate::train::TestProtocol;

/// The 2-D points of one run's figure.
#[derive(Debug, Clone, PartialEq)]
pub struct TsneFigure {
    /// Title: family, method, seed, what was sampled.
    pub title: String,
    /// `(task, legend label)` in colour order (red first).
    pub tasks: Vec<(usize, String)>,
    /// `(task, point)`, task by task in the order of the Np result.
    pub points: Vec<(usize, [f64; 2])>,
    /// The t-SNE's final KL divergence.
    pub kl_divergence: f64,
}

/// The figure of `run` (module docs) from the contexts of `protocol`: for Np, evaluates it with
/// the profile's number of contexts per task unless that result exists; for ood-behaviour
/// (docs/protocols.md §4.8), takes that many of its sources per task, evenly spaced in source
/// order (every checkpoint of every task would be thousands of points). Then embeds the z's.
/// Errors: another protocol.
pub fn tsne_figure(
    run: &mut LoadedRun,
    settings: &FigureProfile,
    protocol: TestProtocol,
) -> anyhow::Result<TsneFigure> {
    let contexts = settings.tsne_contexts_per_task;
    let (result, what) = match protocol {
        TestProtocol::Reference(Protocol::Np) => (run.test_result(protocol, Some(contexts))?, "Np"),
        TestProtocol::OodBehaviour => {
            let mut result = run.test_result(protocol, None)?;
            for task in &mut result.tasks {
                let (n, k) = (task.runs.len(), contexts.min(task.runs.len()));
                task.runs = (0..k).map(|i| task.runs[i * n / k].clone()).collect();
            }
            (result, "OOD-behaviour")
        }
        other => anyhow::bail!("a t-SNE figure is drawn from np or ood-behaviour contexts, not {other}"),
    };
    let latents = final_latents(&result)?;
    let z: Vec<Vec<f64>> =
        latents.iter().flat_map(|t| t.zs.iter().map(|z| z.iter().map(|&v| f64::from(v)).collect())).collect();
    let cfg = TsneConfig { perplexity: settings.tsne_perplexity, iterations: settings.tsne_iterations };
    let spec = run.spec();
    let embedding = tsne(&z, &cfg, &mut stream(spec.seed, &["figure", "tsne"]))
        .with_context(|| format!("t-SNE of {}", run.dir().display()))?;
    let family = omrl_sim::family_by_name(&spec.family)?;
    let task_ids: Vec<usize> = latents.iter().map(|t| t.task).collect();
    let tasks = ranked_tasks(family.as_ref(), &task_ids);
    let labels = latents.iter().flat_map(|t| std::iter::repeat_n(t.task, t.zs.len()));
    Ok(TsneFigure {
        title: format!(
            "{} / {} / seed {}: t-SNE of test-task z ({} {what} contexts per task)",
            spec.family,
            spec.method,
            spec.seed,
            latents.first().map_or(0, |t| t.zs.len())
        ),
        tasks,
        points: labels.zip(embedding.points).collect(),
        kl_divergence: embedding.kl_divergence,
    })
}

/// `tasks` in colour order with their legend labels (module docs).
fn ranked_tasks(family: &dyn TaskFamily, tasks: &[usize]) -> Vec<(usize, String)> {
    let scalar = |t: usize| {
        let params = family.task_params(t);
        match params.iter().next() {
            Some((name, values)) if params.len() == 1 && values.len() == 1 => Some((name.clone(), values[0])),
            _ => None,
        }
    };
    let mut ranked: Vec<(usize, Option<(String, f64)>)> = tasks.iter().map(|&t| (t, scalar(t))).collect();
    if ranked.iter().all(|(_, s)| s.is_some()) {
        ranked.sort_by(|a, b| {
            let value = |x: &(usize, Option<(String, f64)>)| x.1.as_ref().map_or(0.0, |s| s.1);
            value(a).total_cmp(&value(b)).then(a.0.cmp(&b.0))
        });
    } else {
        ranked.sort_by_key(|x| x.0);
    }
    ranked
        .into_iter()
        .map(|(t, s)| (t, s.map_or(format!("task {t}"), |(name, v)| format!("task {t} ({name} {v:.2})"))))
        .collect()
}

/// Rainbow colour of rank `k` of `n`: hue from red (0°) to purple (280°).
fn rainbow(k: usize, n: usize) -> HSLColor {
    let frac = if n > 1 { k as f64 / (n - 1) as f64 } else { 0.0 };
    HSLColor(frac * 280.0 / 360.0, 0.85, 0.45)
}

/// The figure as SVG: the points coloured by task, a legend in colour order on the right.
pub fn render_tsne_svg(fig: &TsneFigure) -> anyhow::Result<String> {
    let draw_err = |e: &dyn std::fmt::Display| anyhow!("drawing `{}`: {e}", fig.title);
    let (mut x0, mut x1, mut y0, mut y1) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(_, [x, y]) in &fig.points {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    let pad = |lo: f64, hi: f64| {
        let p = if hi > lo { (hi - lo) * 0.05 } else { 1.0 };
        (lo - p)..(hi + p)
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (980, 720)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw_err(&e))?;
        let (plot, legend) = root.split_horizontally(740);
        let mut chart = ChartBuilder::on(&plot)
            .caption(&fig.title, ("sans-serif", 17))
            .margin(14)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(pad(x0, x1), pad(y0, y1))
            .map_err(|e| draw_err(&e))?;
        chart.configure_mesh().x_desc("t-SNE 1").y_desc("t-SNE 2").draw().map_err(|e| draw_err(&e))?;
        let n = fig.tasks.len();
        for (k, (task, label)) in fig.tasks.iter().enumerate() {
            let c = rainbow(k, n);
            let xy = fig.points.iter().filter(|p| p.0 == *task).map(|p| (p.1[0], p.1[1]));
            chart.draw_series(xy.map(|p| Circle::new(p, 4, c.filled()))).map_err(|e| draw_err(&e))?;
            let y = 60 + 26 * k as i32;
            legend.draw(&Circle::new((16, y), 6, c.filled())).map_err(|e| draw_err(&e))?;
            legend
                .draw(&Text::new(label.as_str(), (30, y - 8), ("sans-serif", 15)))
                .map_err(|e| draw_err(&e))?;
        }
        root.present().map_err(|e| draw_err(&e))?;
    }
    Ok(svg)
}

/// The figure's points as CSV: `task,colour_rank,x,y`.
pub fn tsne_csv(fig: &TsneFigure) -> String {
    let mut csv = "task,colour_rank,x,y\n".to_owned();
    for &(task, [x, y]) in &fig.points {
        let rank = fig.tasks.iter().position(|t| t.0 == task).unwrap_or(0);
        let _ = writeln!(csv, "{task},{rank},{x},{y}");
    }
    csv
}

/// Computes the figure of `run` and writes it to `svg` and its points beside it (same stem,
/// `.csv`), atomically.
pub fn write_tsne(
    run: &mut LoadedRun,
    settings: &FigureProfile,
    protocol: TestProtocol,
    svg: &Path,
) -> anyhow::Result<TsneFigure> {
    let fig = tsne_figure(run, settings, protocol)?;
    write_atomic(svg, render_tsne_svg(&fig)?.as_bytes())
        .with_context(|| format!("writing {}", svg.display()))?;
    let csv = svg.with_extension("csv");
    write_atomic(&csv, tsne_csv(&fig).as_bytes()).with_context(|| format!("writing {}", csv.display()))?;
    Ok(fig)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tasks_are_ranked_by_a_scalar_parameter_else_by_index() {
        let cheetah = omrl_sim::family_by_name("cheetah-vel").unwrap();
        let split = cheetah.split().test;
        let ranked = ranked_tasks(cheetah.as_ref(), &split);
        let v = |t: usize| cheetah.task_params(t)["target_velocity"][0];
        assert!(ranked.windows(2).all(|w| v(w[0].0) <= v(w[1].0)), "{ranked:?}");
        assert!(ranked[0].1.starts_with(&format!("task {} (target_velocity ", ranked[0].0)));
        let point = omrl_sim::family_by_name("point-robot").unwrap();
        let ranked = ranked_tasks(point.as_ref(), &[10, 2, 6]);
        assert_eq!(ranked, [(2, "task 2".into()), (6, "task 6".into()), (10, "task 10".into())]);
    }

    #[test]
    fn the_svg_has_every_point_in_rainbow_order_and_the_csv_every_row() {
        let fig = TsneFigure {
            title: "t".into(),
            tasks: vec![(6, "task 6".into()), (2, "task 2".into())],
            points: vec![(2, [0.0, 1.0]), (2, [0.5, 1.0]), (6, [3.0, -1.0])],
            kl_divergence: 0.1,
        };
        let svg = render_tsne_svg(&fig).unwrap();
        assert_eq!(svg.matches("<circle").count(), 3 + 2, "3 points + 2 legend marks");
        let red = rainbow(0, 2).to_rgba();
        assert_eq!((red.0, red.1 < 30, red.2 < 30), (212, true, true), "{red:?}");
        assert!(svg.contains("task 6") && svg.contains("task 2"));
        assert_eq!(tsne_csv(&fig), "task,colour_rank,x,y\n2,1,0,1\n2,1,0.5,1\n6,0,3,-1\n");
    }
}
