//! Aggregate metrics over runs × tasks (Agarwal et al. 2021, "Deep RL at the Edge of the
//! Statistical Precipice"; the `rliable` library): the interquartile mean and the median with
//! stratified-bootstrap 95% confidence intervals, and the probability that one method improves on
//! another. The definitions are rliable's, and `tests` checks them against values the package
//! computed (`fixtures/rliable/`). The bootstrap draws from a seeded stream, so a table is the
//! same bytes every time.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Scores of `runs` independent runs (seeds) on `tasks` tasks, row-major `[runs, tasks]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScoreMatrix {
    runs: usize,
    tasks: usize,
    values: Vec<f64>,
}

impl ScoreMatrix {
    /// The matrix of `rows` (one per run, each with one score per task); `None` if there is no
    /// run, no task, or the rows differ in length.
    pub fn new(rows: &[Vec<f64>]) -> Option<Self> {
        let tasks = rows.first()?.len();
        if tasks == 0 || rows.iter().any(|r| r.len() != tasks) {
            return None;
        }
        Some(Self { runs: rows.len(), tasks, values: rows.concat() })
    }

    /// Runs (rows).
    pub fn runs(&self) -> usize {
        self.runs
    }

    /// Tasks (columns).
    pub fn tasks(&self) -> usize {
        self.tasks
    }

    fn at(&self, run: usize, task: usize) -> f64 {
        self.values[run * self.tasks + task]
    }

    /// The matrix whose run `r` of task `t` is this one's run `pick[r·tasks + t]` of task `t`.
    fn resampled(&self, pick: &[usize]) -> Self {
        let values = (0..self.runs * self.tasks).map(|i| self.at(pick[i], i % self.tasks)).collect();
        Self { values, ..*self }
    }
}

/// The interquartile mean of every score: the mean of the middle half after dropping
/// `⌊n/4⌋` scores from each end (rliable's `aggregate_iqm`, SciPy's `trim_mean(·, 0.25)`).
pub fn iqm(m: &ScoreMatrix) -> f64 {
    let mut v = m.values.clone();
    v.sort_by(f64::total_cmp);
    let cut = v.len() / 4;
    let middle = &v[cut..v.len() - cut];
    middle.iter().sum::<f64>() / middle.len() as f64
}

/// The median over tasks of each task's mean over runs (rliable's `aggregate_median`).
pub fn median(m: &ScoreMatrix) -> f64 {
    let mut means: Vec<f64> =
        (0..m.tasks).map(|t| (0..m.runs).map(|r| m.at(r, t)).sum::<f64>() / m.runs as f64).collect();
    means.sort_by(f64::total_cmp);
    let n = means.len();
    if n % 2 == 1 { means[n / 2] } else { 0.5 * (means[n / 2 - 1] + means[n / 2]) }
}

/// The probability that a run of X scores higher than a run of Y on a task, averaged over tasks:
/// per task the Mann–Whitney U of X over Y divided by `runs_x · runs_y`, ties counting ½
/// (rliable's `probability_of_improvement`). `None` if the two do not have the same tasks.
pub fn probability_of_improvement(x: &ScoreMatrix, y: &ScoreMatrix) -> Option<f64> {
    if x.tasks != y.tasks {
        return None;
    }
    let per_task = (0..x.tasks).map(|t| {
        let mut u = 0.0;
        for i in 0..x.runs {
            for j in 0..y.runs {
                let (a, b) = (x.at(i, t), y.at(j, t));
                u += if a > b {
                    1.0
                } else if a == b {
                    0.5
                } else {
                    0.0
                };
            }
        }
        u / (x.runs * y.runs) as f64
    });
    Some(per_task.sum::<f64>() / x.tasks as f64)
}

/// A point estimate with its 95% confidence interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// The statistic on the data.
    pub point: f64,
    /// 2.5th percentile of the bootstrap distribution.
    pub lo: f64,
    /// 97.5th percentile.
    pub hi: f64,
}

/// The `q`-th quantile (0–1) of sorted `v`, linearly interpolated (NumPy's default).
fn quantile(v: &[f64], q: f64) -> f64 {
    let pos = q * (v.len() - 1) as f64;
    let (i, frac) = (pos.floor() as usize, pos - pos.floor());
    if i + 1 < v.len() { v[i] + frac * (v[i + 1] - v[i]) } else { v[i] }
}

/// The percentile interval of `reps` values of `stat`, each on a fresh stratified resample of
/// every matrix of `ms` (per task, runs drawn with replacement, each matrix on its own), drawn
/// from a stream seeded by `seed`.
fn bootstrap(
    ms: &[&ScoreMatrix],
    reps: usize,
    seed: u64,
    stat: impl Fn(&[ScoreMatrix]) -> f64,
) -> (f64, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut values: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let sample: Vec<ScoreMatrix> = ms
                .iter()
                .map(|m| {
                    let pick: Vec<usize> =
                        (0..m.runs * m.tasks).map(|_| rng.random_range(0..m.runs)).collect();
                    m.resampled(&pick)
                })
                .collect();
            stat(&sample)
        })
        .collect();
    values.sort_by(f64::total_cmp);
    (quantile(&values, 0.025), quantile(&values, 0.975))
}

/// `stat` on `m` with its stratified-bootstrap 95% interval (`reps` resamples, stream `seed`).
pub fn interval(m: &ScoreMatrix, stat: fn(&ScoreMatrix) -> f64, reps: usize, seed: u64) -> Interval {
    let (lo, hi) = bootstrap(&[m], reps, seed, |s| stat(&s[0]));
    Interval { point: stat(m), lo, hi }
}

/// [`probability_of_improvement`] of X over Y with its 95% interval, X and Y resampled
/// independently; `None` if they do not have the same tasks.
pub fn improvement_interval(x: &ScoreMatrix, y: &ScoreMatrix, reps: usize, seed: u64) -> Option<Interval> {
    let point = probability_of_improvement(x, y)?;
    let (lo, hi) =
        bootstrap(&[x, y], reps, seed, |s| probability_of_improvement(&s[0], &s[1]).unwrap_or(0.5));
    Some(Interval { point, lo, hi })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn matrix(v: &serde_json::Value) -> ScoreMatrix {
        let rows: Vec<Vec<f64>> = serde_json::from_value(v.clone()).unwrap();
        ScoreMatrix::new(&rows).unwrap()
    }

    /// rliable's own numbers on fixed score matrices (`scripts/rliable-fixture.py` made them):
    /// the point estimates must agree to rounding, and our intervals (another generator, the same
    /// resampling) with theirs to a small share of the interval's width.
    #[test]
    fn the_estimators_agree_with_rliable() {
        let text = include_str!("../../../fixtures/rliable/aggregate.json");
        let cases: Vec<serde_json::Value> = serde_json::from_str(text).unwrap();
        assert!(cases.len() >= 3);
        for c in &cases {
            let (x, y) = (matrix(&c["x"]), matrix(&c["y"]));
            let close =
                |ours: f64, theirs: &serde_json::Value| (ours - theirs.as_f64().unwrap()).abs() < 1e-9;
            assert!(close(iqm(&x), &c["iqm"]), "{}: iqm {}", c["name"], iqm(&x));
            assert!(close(median(&x), &c["median"]), "{}: median {}", c["name"], median(&x));
            let poi = probability_of_improvement(&x, &y).unwrap();
            assert!(close(poi, &c["poi"]), "{}: poi {poi}", c["name"]);
            let reps = c["reps"].as_u64().unwrap() as usize;
            let check = |ours: Interval, theirs: &serde_json::Value, what: &str| {
                let (lo, hi) = (theirs[0].as_f64().unwrap(), theirs[1].as_f64().unwrap());
                let slack = 0.05 * (hi - lo).max(1e-9);
                assert!(
                    (ours.lo - lo).abs() <= slack && (ours.hi - hi).abs() <= slack,
                    "{} {what}: ours [{}, {}], rliable [{lo}, {hi}]",
                    c["name"],
                    ours.lo,
                    ours.hi
                );
            };
            check(interval(&x, iqm, reps, 1), &c["iqm_ci"], "iqm");
            check(interval(&x, median, reps, 2), &c["median_ci"], "median");
            check(improvement_interval(&x, &y, reps, 3).unwrap(), &c["poi_ci"], "poi");
        }
    }

    #[test]
    fn hand_values_and_determinism() {
        let m =
            ScoreMatrix::new(&[vec![1.0, 2.0], vec![3.0, 4.0], vec![5.0, 6.0], vec![7.0, 100.0]]).unwrap();
        // 8 scores, 2 cut from each end: mean of 3, 4, 5, 6.
        assert_eq!(iqm(&m), 4.5);
        // Task means 4 and 28.
        assert_eq!(median(&m), 16.0);
        let y = ScoreMatrix::new(&[vec![0.0, 2.0], vec![10.0, 2.0]]).unwrap();
        // Task 0: 4 of the 8 pairs are wins (each x beats 0, none beats 10); task 1: 6 wins and
        // two ties of x = 2 with y = 2, so 7 of 8.
        assert_eq!(probability_of_improvement(&m, &y), Some((4.0 / 8.0 + 7.0 / 8.0) / 2.0));
        assert_eq!(interval(&m, iqm, 500, 7), interval(&m, iqm, 500, 7));
        let i = interval(&m, iqm, 500, 7);
        assert!(i.lo <= i.point && i.point <= i.hi, "{i:?}");
        assert!(ScoreMatrix::new(&[vec![1.0], vec![1.0, 2.0]]).is_none() && ScoreMatrix::new(&[]).is_none());
        assert!(probability_of_improvement(&m, &ScoreMatrix::new(&[vec![1.0]]).unwrap()).is_none());
    }
}
