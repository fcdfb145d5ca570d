//! Context shift, measured (issue 4; the CSRO paper argues it but reports no number): how far the
//! task representations a test protocol ends with lie from the ones the encoder infers from the
//! task's *offline* data, the contexts it was trained on (docs/backbone.md §3.1, docs/protocols.md §4.4).
//!
//! For each test task t, [`offline_reference`] draws independent offline contexts (rows i.i.d.
//! with replacement from the task's offline buffer, as the offline protocol does, §4.4; for a
//! belief filter, consecutive rows from a trajectory start, as its offline protocol does) and infers
//! one z from each: a *fit* set and a *held-out* set. [`final_latents`] takes the z each repeat of
//! a protocol ended with (its last reported trajectory's z, §4.5). [`context_shift`] compares them:
//!
//! - **distance**: with μ_t the mean fit z of task t, the mean over the protocol's z's of task t of
//!   ‖z − μ_t‖₂, averaged over tasks; **task scale** s = the mean of ‖μ_t − μ_u‖₂ over task pairs
//!   t < u; **normalised distance** = distance / s (scale-free: ≈ 0 is no shift, ≈ 1 is as far as
//!   another task's representation).
//! - **probe accuracy**: a linear classifier of the task fitted on the fit set (closed-form
//!   ridge regression to one-hot labels, see `LinearProbe`) and scored on the protocol's z's: the
//!   fraction it assigns to their own task (chance = 1 / tasks).
//!
//! Scoring the held-out offline z's the same way gives the no-shift baseline: their distance is
//! the within-task spread of offline z's and their probe accuracy the probe's ceiling.

use omrl_sim::seeding::stream;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::collect::{check_width, offline_indices};
use super::config::{ProtocolConfig, ProtocolError};
use super::evaluate::ProtocolResult;
use crate::backbone::MetaPolicy;
use crate::backbone::TaskBuffer;

/// The z's of one task.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskLatents {
    /// The task index in its family.
    pub task: usize,
    /// Its z's, each `latent_dim` wide.
    pub zs: Vec<Vec<f32>>,
}

/// How many offline contexts [`offline_reference`] draws per task, and their size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShiftConfig {
    /// Contexts per task whose z's fit the task means and the probe.
    pub fit_per_task: usize,
    /// Further contexts per task, scored as the no-shift baseline.
    pub held_out_per_task: usize,
    /// Rows per context.
    pub context_rows: usize,
}

impl ShiftConfig {
    /// 16 fit and 16 held-out contexts per task of `cfg.num_steps_per_eval` rows: the size of
    /// the offline protocol's last context (docs/protocols.md §4.4), so the offline protocol measures no shift up to
    /// the spread between contexts.
    pub fn for_protocol(cfg: &ProtocolConfig) -> Self {
        Self { fit_per_task: 16, held_out_per_task: 16, context_rows: cfg.num_steps_per_eval }
    }
}

/// The offline z's of every test task (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct OfflineReference {
    /// Fit z's per task, in the order the tasks were given.
    pub fit: Vec<TaskLatents>,
    /// Held-out z's per task, in the same order.
    pub held_out: Vec<TaskLatents>,
}

/// Draws the offline reference: for each `(task, buffer)` and sample k in
/// `0..fit_per_task + held_out_per_task`, `context_rows` rows of the buffer as the offline
/// protocol draws them (i.i.d. with replacement; contiguous for a belief filter) and z = `policy.infer` of them, all from the stream `stream(seed, &["shift", "offline",
/// task, k])` (decimal), so the result does not depend on the thread count. Samples
/// `0..fit_per_task` are the fit set, the rest the held-out set.
///
/// Errors: fewer than two tasks (the task scale needs a pair), a count of 0, an empty buffer, or
/// one that does not fit the policy's context layout.
pub fn offline_reference(
    policy: &dyn MetaPolicy,
    buffers: &[(usize, &TaskBuffer)],
    cfg: &ShiftConfig,
    seed: u64,
) -> Result<OfflineReference, ProtocolError> {
    if buffers.len() < 2 {
        return Err(shift_error("needs at least two tasks (the task scale is a mean over task pairs)"));
    }
    if cfg.fit_per_task == 0 || cfg.held_out_per_task == 0 || cfg.context_rows == 0 {
        return Err(shift_error("fit_per_task, held_out_per_task and context_rows must be at least 1"));
    }
    let layout = policy.context_layout();
    for &(task, buffer) in buffers {
        let at = |e: ProtocolError| shift_error(&format!("task {task}: {e}"));
        check_width("the offline buffer's observation", layout.obs_dim, buffer.obs_dim()).map_err(at)?;
        check_width("the offline buffer's action", layout.action_dim, buffer.action_dim()).map_err(at)?;
        if buffer.is_empty() {
            return Err(at(ProtocolError::EmptyOffline));
        }
    }
    let per_task = cfg.fit_per_task + cfg.held_out_per_task;
    let jobs: Vec<(usize, &TaskBuffer, usize)> =
        buffers.iter().flat_map(|&(task, b)| (0..per_task).map(move |k| (task, b, k))).collect();
    let zs: Vec<Vec<f32>> = jobs
        .par_iter()
        .map(|&(task, buffer, k)| {
            let mut rng = stream(seed, &["shift", "offline", &task.to_string(), &k.to_string()]);
            let mut context = Vec::with_capacity(cfg.context_rows * layout.width());
            let indices = offline_indices(policy, buffer, cfg.context_rows, &mut rng);
            buffer.context_rows(&indices, &layout, &mut context);
            policy.infer(&context, &mut rng)
        })
        .collect();
    let (mut fit, mut held_out) = (Vec::new(), Vec::new());
    for (&(task, _), chunk) in buffers.iter().zip(zs.chunks(per_task)) {
        let (a, b) = chunk.split_at(cfg.fit_per_task);
        fit.push(TaskLatents { task, zs: a.to_vec() });
        held_out.push(TaskLatents { task, zs: b.to_vec() });
    }
    Ok(OfflineReference { fit, held_out })
}

/// Per task of `result`, the z each repeat ended with: the z of its last reported trajectory,
/// the one whose return is the reported `final_return` (docs/protocols.md §4.5). Errors: a result written before
/// trajectories recorded their z.
pub fn final_latents(result: &ProtocolResult) -> Result<Vec<TaskLatents>, ProtocolError> {
    result
        .tasks
        .iter()
        .map(|t| {
            let zs = t
                .runs
                .iter()
                .filter_map(|run| run.trajectories.last())
                .map(|traj| traj.z.clone())
                .collect::<Vec<_>>();
            if zs.iter().any(Vec::is_empty) {
                return Err(shift_error(&format!(
                    "the {} result of task {} records no z (written before z's were recorded); evaluate \
                     it again",
                    result.protocol, t.task
                )));
            }
            Ok(TaskLatents { task: t.task, zs })
        })
        .collect()
}

/// One task's part of a [`ContextShift`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskShift {
    /// The task index.
    pub task: usize,
    /// Mean ‖z − μ_t‖₂ over the task's z's.
    pub distance: f64,
    /// Fraction of the task's z's the probe assigns to it.
    pub probe_accuracy: f64,
}

/// The context-shift measures of one set of z's against an [`OfflineReference`] (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContextShift {
    /// Mean over tasks of [`TaskShift::distance`].
    pub distance: f64,
    /// Mean ‖μ_t − μ_u‖₂ over the reference's task pairs t < u.
    pub task_scale: f64,
    /// `distance / task_scale`; `None` when every task has the same mean z (scale 0).
    pub normalised_distance: Option<f64>,
    /// Fraction of all the z's the probe assigns to their own task.
    pub probe_accuracy: f64,
    /// Per task, in the order given.
    pub per_task: Vec<TaskShift>,
}

/// Measures `latents` (a protocol's [`final_latents`], or the reference's own held-out set for
/// the baseline) against `reference`, as the module docs define.
///
/// Errors: a task of `latents` that the reference lacks, a task without z's, no tasks, z's of
/// different widths or with non-finite values.
pub fn context_shift(
    reference: &OfflineReference,
    latents: &[TaskLatents],
) -> Result<ContextShift, ProtocolError> {
    let probe = LinearProbe::fit(&reference.fit)?;
    let width = probe.mean.len();
    if latents.is_empty() {
        return Err(shift_error("no tasks to measure"));
    }
    let means: Vec<Vec<f64>> = reference.fit.iter().map(|t| mean_z(&t.zs)).collect();
    let mut pairs = Vec::new();
    for (i, a) in means.iter().enumerate() {
        pairs.extend(means[i + 1..].iter().map(|b| l2(a, b)));
    }
    let task_scale = mean(&pairs);
    let (mut per_task, mut correct, mut total) = (Vec::with_capacity(latents.len()), 0usize, 0usize);
    for t in latents {
        let class = reference
            .fit
            .iter()
            .position(|r| r.task == t.task)
            .ok_or_else(|| shift_error(&format!("task {} has no offline reference z's", t.task)))?;
        if t.zs.is_empty() {
            return Err(shift_error(&format!("task {} has no z's", t.task)));
        }
        check_latents(&format!("task {}", t.task), &t.zs, width)?;
        let distances: Vec<f64> = t.zs.iter().map(|z| l2(&widen(z), &means[class])).collect();
        let hits = t.zs.iter().filter(|z| probe.predict(z) == class).count();
        (correct, total) = (correct + hits, total + t.zs.len());
        per_task.push(TaskShift {
            task: t.task,
            distance: mean(&distances),
            probe_accuracy: hits as f64 / t.zs.len() as f64,
        });
    }
    let distance = mean(&per_task.iter().map(|t| t.distance).collect::<Vec<_>>());
    Ok(ContextShift {
        distance,
        task_scale,
        normalised_distance: (task_scale > 0.0).then(|| distance / task_scale),
        probe_accuracy: correct as f64 / total as f64,
        per_task,
    })
}

/// Ridge penalty per fit sample on the standardised weights: `λ = RIDGE · n`. Small: it only
/// keeps the normal equations well posed when z's are collinear or a dimension is constant.
const RIDGE: f64 = 1e-3;

/// A linear task classifier on z (module docs): each dimension is standardised by the fit set's
/// mean and standard deviation (1 where it is constant), x = [standardised z, 1], and the weights
/// W ((D+1) × tasks) solve the ridge normal equations (XᵀX + λ·diag(1, …, 1, 0)) W = XᵀY with Y
/// the one-hot task labels and λ = [`RIDGE`] · n, the bias unpenalised. A z is assigned the
/// task of its largest score, the first task on ties. Closed form (Cholesky), so deterministic.
#[derive(Debug, Clone, PartialEq)]
struct LinearProbe {
    mean: Vec<f64>,
    scale: Vec<f64>,
    /// Row-major (D+1) × classes.
    weights: Vec<f64>,
    classes: usize,
}

impl LinearProbe {
    /// Fits on `tasks`; class c is `tasks[c]`. Errors: fewer than two tasks, a task without z's,
    /// z's of different widths, empty or non-finite z's.
    fn fit(tasks: &[TaskLatents]) -> Result<Self, ProtocolError> {
        if tasks.len() < 2 {
            return Err(shift_error("the reference needs at least two tasks"));
        }
        let width = tasks[0].zs.first().map_or(0, Vec::len);
        if width == 0 {
            return Err(shift_error(&format!("the reference z's of task {} are empty", tasks[0].task)));
        }
        for t in tasks {
            if t.zs.is_empty() {
                return Err(shift_error(&format!("task {} has no reference z's", t.task)));
            }
            check_latents(&format!("reference task {}", t.task), &t.zs, width)?;
        }
        let all: Vec<Vec<f64>> = tasks.iter().flat_map(|t| t.zs.iter().map(|z| widen(z))).collect();
        let n = all.len() as f64;
        let mean = mean_z_f64(&all);
        let scale: Vec<f64> = (0..width)
            .map(|d| {
                let var = all.iter().map(|z| (z[d] - mean[d]) * (z[d] - mean[d])).sum::<f64>() / n;
                if var > 0.0 { var.sqrt() } else { 1.0 }
            })
            .collect();
        let mut probe = Self { mean, scale, weights: Vec::new(), classes: tasks.len() };
        let (m, k) = (width + 1, tasks.len());
        let (mut a, mut b) = (vec![0.0; m * m], vec![0.0; m * k]);
        for (c, t) in tasks.iter().enumerate() {
            for z in &t.zs {
                let x = probe.features(z);
                for i in 0..m {
                    for j in 0..m {
                        a[i * m + j] += x[i] * x[j];
                    }
                    b[i * k + c] += x[i];
                }
            }
        }
        for i in 0..width {
            a[i * m + i] += RIDGE * n;
        }
        probe.weights =
            solve_spd(a, m, b, k).ok_or_else(|| shift_error("the probe's normal equations are singular"))?;
        Ok(probe)
    }

    /// `[standardised z, 1]`.
    fn features(&self, z: &[f32]) -> Vec<f64> {
        let mut x: Vec<f64> = z
            .iter()
            .zip(self.mean.iter().zip(&self.scale))
            .map(|(&v, (m, s))| (f64::from(v) - m) / s)
            .collect();
        x.push(1.0);
        x
    }

    /// The class of the largest score, the first on ties. `z` has the fit width.
    fn predict(&self, z: &[f32]) -> usize {
        let x = self.features(z);
        let score =
            |c: usize| x.iter().enumerate().map(|(i, xi)| xi * self.weights[i * self.classes + c]).sum();
        let mut best = (0, score(0));
        for c in 1..self.classes {
            let s: f64 = score(c);
            if s > best.1 {
                best = (c, s);
            }
        }
        best.0
    }
}

/// Solves A X = B for symmetric positive definite A (m × m, row-major) and B (m × k) by
/// Cholesky; `None` if A is not positive definite.
fn solve_spd(mut a: Vec<f64>, m: usize, mut b: Vec<f64>, k: usize) -> Option<Vec<f64>> {
    // A = L Lᵀ, L stored in the lower triangle of `a`.
    for j in 0..m {
        let d = a[j * m + j] - (0..j).map(|p| a[j * m + p] * a[j * m + p]).sum::<f64>();
        if d <= 0.0 || !d.is_finite() {
            return None;
        }
        let d = d.sqrt();
        a[j * m + j] = d;
        for i in j + 1..m {
            let s = a[i * m + j] - (0..j).map(|p| a[i * m + p] * a[j * m + p]).sum::<f64>();
            a[i * m + j] = s / d;
        }
    }
    for c in 0..k {
        // L y = b, then Lᵀ x = y, in place in column c of `b`.
        for i in 0..m {
            let s = b[i * k + c] - (0..i).map(|p| a[i * m + p] * b[p * k + c]).sum::<f64>();
            b[i * k + c] = s / a[i * m + i];
        }
        for i in (0..m).rev() {
            let s = b[i * k + c] - (i + 1..m).map(|p| a[p * m + i] * b[p * k + c]).sum::<f64>();
            b[i * k + c] = s / a[i * m + i];
        }
    }
    Some(b)
}

/// Checks that every z is `width` wide and finite.
fn check_latents(what: &str, zs: &[Vec<f32>], width: usize) -> Result<(), ProtocolError> {
    if let Some(z) = zs.iter().find(|z| z.len() != width) {
        return Err(shift_error(&format!("{what}: a z is {} wide, the reference's are {width}", z.len())));
    }
    if zs.iter().flatten().any(|v| !v.is_finite()) {
        return Err(shift_error(&format!("{what}: a z has non-finite values")));
    }
    Ok(())
}

fn shift_error(message: &str) -> ProtocolError {
    ProtocolError::Config(format!("context shift: {message}"))
}

fn widen(z: &[f32]) -> Vec<f64> {
    z.iter().map(|&v| f64::from(v)).collect()
}

fn mean_z(zs: &[Vec<f32>]) -> Vec<f64> {
    mean_z_f64(&zs.iter().map(|z| widen(z)).collect::<Vec<_>>())
}

/// The componentwise mean of equally wide, non-empty `zs`.
fn mean_z_f64(zs: &[Vec<f64>]) -> Vec<f64> {
    let mut sum = vec![0.0; zs[0].len()];
    for z in zs {
        sum.iter_mut().zip(z).for_each(|(s, v)| *s += v);
    }
    sum.iter().map(|s| s / zs.len() as f64).collect()
}

fn l2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
}

/// The mean of non-empty `values`.
fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

#[cfg(test)]
#[path = "shift_tests.rs"]
mod tests;
