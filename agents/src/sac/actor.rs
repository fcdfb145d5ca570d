//! A behaviour policy frozen at one of its checkpoints (docs/dataset.md §2.3 (c)): the SAC actor's
//! weights, acting as the learner did at that moment. The OOD-behaviour protocol rolls such
//! policies out on test tasks to make contexts from behaviour the task's data never saw
//! (docs/protocols.md §4.8).

use burn::tensor::Device;
use rand::Rng;

use super::config::SacConfig;
use crate::nn::{LayerWeights, LogStdBound, Mlp, MlpConfig, TanhGaussian, f32_tensor};

/// The actions of a tanh-Gaussian actor (pytorch_sac's `act`) for `n` observations (row-major
/// `[n, obs_dim]`, one forward pass): `tanh(μ)` if `deterministic`, else `tanh(μ + σ·ε)` with ε
/// drawn row by row from `rng`, clamped to `[−1, 1]`. `actor` lives on a plain (non-autodiff)
/// device. Returns `[n, action_dim]`.
pub(super) fn actor_actions(
    actor: &Mlp,
    bound: LogStdBound,
    obs_dim: usize,
    obs: &[f64],
    deterministic: bool,
    rng: &mut (impl Rng + ?Sized),
) -> Vec<f64> {
    assert_eq!(obs.len() % obs_dim, 0, "observations must be [n, obs_dim]");
    let n = obs.len() / obs_dim;
    let x = f32_tensor(obs.iter().map(|&v| v as f32).collect(), [n, obs_dim], &Device::flex());
    TanhGaussian::from_output(actor.forward(x), bound).host_actions(deterministic, rng)
}

/// A SAC actor rebuilt from the weights a behaviour checkpoint stored (docs/dataset.md §2.3 (c)).
#[derive(Debug)]
pub struct BehaviourActor {
    actor: Mlp,
    bound: LogStdBound,
    obs_dim: usize,
    action_dim: usize,
}

impl BehaviourActor {
    /// The actor of `cfg`'s shape (`obs_dim → hidden_dim × hidden_depth → 2·action_dim`) with the
    /// stored `layers`. Errors: layers that do not have that shape, or a weight that is not
    /// finite; the message says which layer.
    pub fn new(
        cfg: &SacConfig,
        obs_dim: usize,
        action_dim: usize,
        layers: &[LayerWeights],
    ) -> Result<Self, String> {
        let shape = MlpConfig::new(obs_dim, &vec![cfg.hidden_dim; cfg.hidden_depth], 2 * action_dim);
        let actor = shape.from_weights(layers, &Device::flex())?;
        Ok(Self { actor, bound: cfg.log_std_bound(), obs_dim, action_dim })
    }

    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action width.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// The action for one observation: `tanh(μ)` if `deterministic`, else a sample (as
    /// [`super::SacAgent::act`]).
    pub fn act(&self, obs: &[f64], deterministic: bool, rng: &mut (impl Rng + ?Sized)) -> Vec<f64> {
        actor_actions(&self.actor, self.bound, self.obs_dim, obs, deterministic, rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sac::SacAgent;
    use omrl_sim::seeding::stream;

    #[test]
    fn a_rebuilt_actor_acts_exactly_as_the_agent_it_was_taken_from() {
        let cfg = SacConfig::ci();
        let agent = SacAgent::new(&cfg, 3, 2, &mut stream(4, &["init"]));
        let actor = BehaviourActor::new(&cfg, 3, 2, &agent.actor_weights()).unwrap();
        let obs = [0.3, -1.2, 0.7];
        for deterministic in [true, false] {
            let ours = actor.act(&obs, deterministic, &mut stream(1, &["noise"]));
            let theirs = agent.act(&obs, deterministic, &mut stream(1, &["noise"]));
            assert_eq!(ours, theirs, "deterministic = {deterministic}");
        }
    }

    #[test]
    fn weights_of_another_shape_are_refused_naming_the_layer() {
        let cfg = SacConfig::ci();
        let weights = SacAgent::new(&cfg, 3, 2, &mut stream(4, &["init"])).actor_weights();
        let e = BehaviourActor::new(&cfg, 4, 2, &weights).unwrap_err();
        assert!(e.contains("layer 0"), "{e}");
        let e =
            BehaviourActor::new(&SacConfig { hidden_depth: 3, ..cfg.clone() }, 3, 2, &weights).unwrap_err();
        assert!(e.contains("3 layers") || e.contains("4 layers"), "{e}");
        let mut bad = weights;
        bad[1].bias[0] = f32::NAN;
        assert!(BehaviourActor::new(&cfg, 3, 2, &bad).unwrap_err().contains("layer 1"));
    }
}
