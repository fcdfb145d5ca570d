//! The diagnostics a training step logs: the reference's `progress.csv` training columns
//! (reference-csro.md §4.6 items 1–4) and rlkit's mean/std/max/min summaries.

/// Mean, standard deviation, max and min of a logged quantity (rlkit's `create_stats_ordered_dict`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    /// Mean.
    pub mean: f64,
    /// Population standard deviation (NumPy's `np.std`).
    pub std: f64,
    /// Largest value.
    pub max: f64,
    /// Smallest value.
    pub min: f64,
}

impl Summary {
    /// The summary of `values` (non-empty).
    pub fn of(values: &[f32]) -> Self {
        let n = values.len() as f64;
        let mean = values.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
        let var = values.iter().map(|&v| (f64::from(v) - mean) * (f64::from(v) - mean)).sum::<f64>() / n;
        let (mut max, mut min) = (f64::NEG_INFINITY, f64::INFINITY);
        for &v in values {
            max = max.max(f64::from(v));
            min = min.min(f64::from(v));
        }
        Self { mean, std: var.sqrt(), max, min }
    }
}

/// The diagnostics of one training step, the reference's `progress.csv` training columns
/// (§4.6 items 1–4). Absent entries are the ones the reference does not log for the config.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepStats {
    /// z of the first meta-batch task (`Z mean train*`).
    pub z_mean_train: Vec<f32>,
    /// Mean over latent dims of the unbiased std of that task's embeddings (`Z variance train`).
    pub z_variance_train: f64,
    /// Index of the first meta-batch task (`task idx`).
    pub task_idx: usize,
    /// q_ψ's weighted NLL (`Club model Loss`), when CLUB is on.
    pub club_model_loss: Option<f64>,
    /// λ·minMI (`Club Loss`), when CLUB is on.
    pub club_loss: Option<f64>,
    /// 10·DML (`Z Loss`), when DML is on.
    pub z_loss: Option<f64>,
    /// kl_lambda·KL (`KL Loss`), for probabilistic encoders.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kl_loss: Option<f64>,
    /// `QF Loss`.
    pub qf_loss: f64,
    /// `VF Loss`.
    pub vf_loss: f64,
    /// `Policy Loss`.
    pub policy_loss: f64,
    /// The last dual-critic loss of the step (`Dual Critic Loss`), when BRAC is on.
    pub dual_critic_loss: Option<f64>,
    /// `Q Predictions` (Q1 on the batch).
    pub q_predictions: Summary,
    /// `V Predictions`.
    pub v_predictions: Summary,
    /// `Log Pis`.
    pub log_pis: Summary,
    /// `Policy mu`.
    pub policy_mu: Summary,
    /// `Policy log std`.
    pub policy_log_std: Summary,
    /// α as read (clipped), before this step's update.
    pub alpha: f64,
    /// `div_estimate` (D̂ for the policy), when BRAC is on.
    pub div_estimate: Option<Summary>,
}
