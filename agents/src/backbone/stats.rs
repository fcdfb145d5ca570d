//! The diagnostics a training step logs: the reference's `progress.csv` training columns
//! (docs/protocols.md §4.6) and rlkit's mean/std/max/min summaries.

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
/// (docs/protocols.md §4.6). Absent entries are the ones omrl does not compute for the config:
/// CLUB's with CLUB off, as in the reference; the dual critic's and `div_estimate` with BRAC off,
/// which the reference computes and logs anyway (docs/paper-vs-code.md §6.12).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepStats {
    /// z of the first meta-batch task (`Z mean train*`).
    pub z_mean_train: Vec<f32>,
    /// Mean over latent dims of the unbiased std of that task's embeddings (`Z variance train`).
    pub z_variance_train: f64,
    /// Index of the first meta-batch task (`task idx`).
    pub task_idx: usize,
    /// The method's own losses, under the keys its [`super::MethodSpec::logs`] declares (CSRO's
    /// `club_loss`, OffPearl's `kl_loss`, …), in that order.
    #[serde(flatten)]
    pub method_losses: Logged,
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

/// A method's logged values by key, in the order it declares them; `None` for one its config
/// switches off this run (FOCAL's `club_loss`), which the CSV leaves out as the reference does.
/// Serialised as the keys of the record itself, so a new method's loss is a new JSON key and a
/// new `progress.csv` column with no code outside the method.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Logged(pub Vec<(String, Option<f64>)>);

impl Logged {
    /// The value logged under `key`, if any.
    pub fn get(&self, key: &str) -> Option<f64> {
        self.0.iter().find(|(k, _)| k == key).and_then(|(_, v)| *v)
    }
}

impl serde::Serialize for Logged {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            map.serialize_entry(k, v)?;
        }
        map.end()
    }
}

impl<'de> serde::Deserialize<'de> for Logged {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visit;
        impl<'de> serde::de::Visitor<'de> for Visit {
            type Value = Logged;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("logged values: numbers or null by key")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Logged, A::Error> {
                let mut out = Vec::new();
                while let Some(entry) = map.next_entry::<String, Option<f64>>()? {
                    out.push(entry);
                }
                Ok(Logged(out))
            }
        }
        d.deserialize_map(Visit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn logged_values_keep_their_order_and_nulls_through_json() {
        let l = Logged(vec![("z_loss".into(), Some(1.5)), ("a_loss".into(), None)]);
        let json = serde_json::to_string(&l).unwrap();
        assert_eq!(json, r#"{"z_loss":1.5,"a_loss":null}"#);
        assert_eq!(serde_json::from_str::<Logged>(&json).unwrap(), l);
        assert_eq!((l.get("z_loss"), l.get("a_loss"), l.get("b")), (Some(1.5), None, None));
    }
}
