//! Aggregation over seeds: mean and **sample** standard deviation (n − 1 in the denominator, the
//! unbiased variance), so that a few seeds do not understate the spread.

use serde::Serialize;

/// Mean ± sample std of one quantity over `n` runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanStd {
    /// Mean over the runs.
    pub mean: f64,
    /// Sample standard deviation (n − 1); `None` for a single run, where it is undefined.
    pub std: Option<f64>,
    /// Number of runs.
    pub n: usize,
}

impl MeanStd {
    /// The mean and sample std of `values` (`None` when there are none).
    pub fn of(values: &[f64]) -> Option<Self> {
        let n = values.len();
        if n == 0 {
            return None;
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let std = (n > 1)
            .then(|| (values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64).sqrt());
        Some(Self { mean, std, n })
    }

    /// `mean ± std` with `decimals` decimals, or the mean alone for one run.
    pub fn display(&self, decimals: usize) -> String {
        match self.std {
            Some(s) => format!("{:.decimals$} ± {s:.decimals$}", self.mean),
            None => format!("{:.decimals$}", self.mean),
        }
    }
}

/// One point of an aggregated curve: x and the mean ± std of y over the runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CurvePoint {
    /// Iteration (learning curves) or 1-based trajectory index (adaptation curves).
    pub x: f64,
    /// The runs' values at x.
    pub y: MeanStd,
}

/// The pointwise mean ± std of `curves` (each a list of (x, y)) on the x values every curve
/// has, in the first curve's order: runs stopped at different iterations share only those.
pub fn aggregate_curves(curves: &[Vec<(f64, f64)>]) -> Vec<CurvePoint> {
    let Some(first) = curves.first() else { return Vec::new() };
    first
        .iter()
        .filter_map(|&(x, _)| {
            let ys: Option<Vec<f64>> =
                curves.iter().map(|c| c.iter().find(|p| p.0 == x).map(|p| p.1)).collect();
            Some(CurvePoint { x, y: MeanStd::of(&ys?)? })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_std_by_hand() {
        // mean 2, squared deviations 1 + 0 + 1 = 2, / (3 − 1) = 1.
        let m = MeanStd::of(&[1.0, 2.0, 3.0]).unwrap();
        assert_eq!((m.mean, m.std, m.n), (2.0, Some(1.0), 3));
        assert_eq!(m.display(2), "2.00 ± 1.00");
        let one = MeanStd::of(&[-4.5]).unwrap();
        assert_eq!((one.std, one.display(1)), (None, "-4.5".to_owned()));
        assert!(MeanStd::of(&[]).is_none());
    }

    #[test]
    fn curves_are_aggregated_on_common_x() {
        let a = vec![(0.0, 1.0), (1.0, 2.0), (2.0, 9.0)];
        let b = vec![(0.0, 3.0), (1.0, 4.0)];
        let agg = aggregate_curves(&[a, b]);
        assert_eq!(agg.len(), 2);
        assert_eq!((agg[1].x, agg[1].y.mean), (1.0, 3.0));
        assert!((agg[1].y.std.unwrap() - 2f64.sqrt()).abs() < 1e-12);
    }
}
