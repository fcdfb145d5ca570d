//! Interval plots of the aggregate metrics (docs/reproducing.md §Aggregate metrics), as rliable
//! draws them: one row per method, a dot at the point estimate and a bar over its 95% interval,
//! rendered as SVG with plotters.

use anyhow::anyhow;
use plotters::prelude::*;

use super::aggregate::Interval;
use super::plot::padded;

/// `rows` (label, interval), top to bottom, under `title` with the value axis named `x`.
pub fn render_intervals(title: &str, x: &str, rows: &[(String, Interval)]) -> anyhow::Result<String> {
    let lo = rows.iter().map(|(_, i)| i.lo).fold(f64::INFINITY, f64::min);
    let hi = rows.iter().map(|(_, i)| i.hi).fold(f64::NEG_INFINITY, f64::max);
    let xs = if rows.is_empty() { 0.0..1.0 } else { padded(lo, hi) };
    let n = rows.len().max(1);
    let draw_err = |e: &dyn std::fmt::Display| anyhow!("drawing `{title}`: {e}");
    let mut svg = String::new();
    {
        let height = 120 + 44 * n as u32;
        let root = SVGBackend::with_string(&mut svg, (760, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw_err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(150)
            .build_cartesian_2d(xs, -0.5..(n as f64 - 0.5))
            .map_err(|e| draw_err(&e))?;
        // Row k is drawn at y = n − 1 − k, so the first row is on top.
        let label = |y: &f64| {
            let k = (n as f64 - 1.0 - y).round();
            if (k - (n as f64 - 1.0 - y)).abs() < 1e-6 && k >= 0.0 {
                rows.get(k as usize).map_or(String::new(), |(l, _)| l.clone())
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .x_desc(x)
            .y_labels(n)
            .y_label_formatter(&label)
            .disable_y_mesh()
            .draw()
            .map_err(|e| draw_err(&e))?;
        let c = RGBColor(31, 119, 180);
        for (k, (_, i)) in rows.iter().enumerate() {
            let y = (n - 1 - k) as f64;
            chart
                .draw_series(std::iter::once(PathElement::new(vec![(i.lo, y), (i.hi, y)], c.stroke_width(6))))
                .map_err(|e| draw_err(&e))?;
            chart
                .draw_series(std::iter::once(Circle::new((i.point, y), 5, BLACK.filled())))
                .map_err(|e| draw_err(&e))?;
        }
        root.present().map_err(|e| draw_err(&e))?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_row_is_labelled_and_drawn() {
        let rows = vec![
            ("csro".to_owned(), Interval { point: -6.0, lo: -7.0, hi: -5.5 }),
            ("focal".to_owned(), Interval { point: -9.0, lo: -10.0, hi: -8.0 }),
        ];
        let svg = render_intervals("IQM, np", "final return", &rows).unwrap();
        let texts: Vec<&str> = svg.lines().map(str::trim).collect();
        assert!(texts.contains(&"csro") && texts.contains(&"focal"), "{svg}");
        assert_eq!(svg.matches("<circle").count(), 2);
    }
}
