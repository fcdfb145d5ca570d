//! What a training run writes per iteration (docs/protocols.md §4.6): the records kept in the
//! checkpoint, and their rendering as the reference's `progress.csv` columns and as JSON lines.

use omrl_agents::backbone::{LoggedLoss, StepStats, Summary};
use serde::{Deserialize, Serialize};

/// The evaluation of one iteration: per protocol, the docs/protocols.md §4.5 averages and curves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationEval {
    /// `Average_OnlineReturn_all_test_tasks` (docs/protocols.md §4.2 protocol).
    pub online: ProtocolSummary,
    /// `Average_OfflineReturn_all_test_tasks` (docs/protocols.md §4.4).
    pub offline: ProtocolSummary,
    /// `Average_NpOnlineReturn_all_test_tasks` (docs/protocols.md §4.3).
    pub np: ProtocolSummary,
}

/// One protocol's result on the test tasks, without the per-run logs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProtocolSummary {
    /// Mean over tasks of the last reported trajectory's return (mean over repeats).
    pub average_return: f64,
    /// Mean over tasks of each reported trajectory's return: the adaptation curve.
    pub curve: Vec<f64>,
    /// Per test task: (task, final return).
    pub per_task: Vec<(usize, f64)>,
}

impl From<&omrl_agents::protocol::ProtocolResult> for ProtocolSummary {
    fn from(r: &omrl_agents::protocol::ProtocolResult) -> Self {
        Self {
            average_return: r.average_return,
            curve: r.average_curve.clone(),
            per_task: r.tasks.iter().map(|t| (t.task, t.final_return)).collect(),
        }
    }
}

/// One outer-loop iteration (docs/backbone.md §3.5): the first training step's diagnostics, the evaluation, and
/// wall times. Everything but the times is a pure function of (config, seed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// Iteration index (`Epoch`).
    pub epoch: usize,
    /// Training steps done at the end of the iteration (`Number of train steps total`).
    pub train_steps: u64,
    /// Diagnostics of the iteration's first training step.
    pub stats: StepStats,
    /// The evaluation, when this iteration was evaluated.
    pub eval: Option<IterationEval>,
    /// Seconds of training (`Train Time (s)`); machine-dependent.
    pub train_time_s: f64,
    /// Seconds of evaluation (`Eval Time (s)`); machine-dependent.
    pub eval_time_s: f64,
}

/// The `progress.csv` header and row values of `records`, in the reference's column order
/// (docs/protocols.md §4.6), the method's own losses under the columns its `logs` name. Columns
/// the config does not produce (no CLUB, no BRAC) are left out, as the reference does; the
/// `Z mean eval` block and the always-zero env-step counters are not written.
pub fn progress_csv(records: &[IterationRecord], logs: &[LoggedLoss]) -> String {
    let mut out = String::new();
    for (i, r) in records.iter().enumerate() {
        let cols = columns(r, logs);
        if i == 0 {
            out.push_str(&cols.iter().map(|(k, _)| k.as_str()).collect::<Vec<_>>().join(","));
            out.push('\n');
        }
        out.push_str(&cols.iter().map(|(_, v)| v.as_str()).collect::<Vec<_>>().join(","));
        out.push('\n');
    }
    out
}

/// One record's (column, value) pairs.
fn columns(r: &IterationRecord, logs: &[LoggedLoss]) -> Vec<(String, String)> {
    let s = &r.stats;
    let mut c: Vec<(String, String)> = Vec::new();
    let mut put = |k: &str, v: String| c.push((k.to_owned(), v));
    for (i, z) in s.z_mean_train.iter().enumerate() {
        put(&format!("Z mean train{i}"), z.to_string());
    }
    put("Z variance train", s.z_variance_train.to_string());
    put("task idx", s.task_idx.to_string());
    for l in logs {
        if let Some(v) = s.method_losses.get(l.key) {
            put(l.column, v.to_string());
        }
    }
    put("QF Loss", s.qf_loss.to_string());
    put("VF Loss", s.vf_loss.to_string());
    put("Policy Loss", s.policy_loss.to_string());
    if let Some(v) = s.dual_critic_loss {
        put("Dual Critic Loss", v.to_string());
    }
    let alpha = Summary { mean: s.alpha, std: 0.0, max: s.alpha, min: s.alpha };
    let summaries = [
        ("Q Predictions", Some(s.q_predictions)),
        ("V Predictions", Some(s.v_predictions)),
        ("Log Pis", Some(s.log_pis)),
        ("Policy mu", Some(s.policy_mu)),
        ("Policy log std", Some(s.policy_log_std)),
        ("alpha", Some(alpha)),
        ("div_estimate", s.div_estimate),
    ];
    for (name, summary) in summaries {
        if let Some(m) = summary {
            for (stat, v) in [("Mean", m.mean), ("Std", m.std), ("Max", m.max), ("Min", m.min)] {
                put(&format!("{name} {stat}"), v.to_string());
            }
        }
    }
    let ret = |f: fn(&IterationEval) -> f64| r.eval.as_ref().map_or(String::new(), |e| f(e).to_string());
    put("Average_OnlineReturn_all_test_tasks", ret(|e| e.online.average_return));
    put("Average_OfflineReturn_all_test_tasks", ret(|e| e.offline.average_return));
    put("Average_NpOnlineReturn_all_test_tasks", ret(|e| e.np.average_return));
    put("Number of train steps total", r.train_steps.to_string());
    put("Train Time (s)", format!("{:.3}", r.train_time_s));
    put("Eval Time (s)", format!("{:.3}", r.eval_time_s));
    put("Epoch", r.epoch.to_string());
    c
}

/// `records` as JSON lines, one object per iteration.
pub fn progress_jsonl(records: &[IterationRecord]) -> String {
    records.iter().map(|r| serde_json::to_string(r).expect("records serialise") + "\n").collect()
}
