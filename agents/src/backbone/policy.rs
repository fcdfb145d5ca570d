//! What a test-time protocol needs from a trained offline meta-RL agent
//! (docs/protocols.md §4.1: `clear_z`, `infer_posterior`, deterministic / stochastic actions).

use rand::RngCore;

use super::ContextLayout;

/// A trained agent seen from the test protocols: infer a task representation from a context,
/// and act given it. Implemented by every method's learner; the protocols never see networks.
pub trait MetaPolicy: Sync {
    /// The features of one context row.
    fn context_layout(&self) -> ContextLayout;

    /// Width of the task representation z.
    fn latent_dim(&self) -> usize;

    /// The prior z used before any posterior update (docs/protocols.md §4.1 `clear_z`: zeros for CSRO; a sample
    /// of N(0, I) for probabilistic encoders, drawn from `rng`, docs/methods.md §1.2).
    fn prior(&self, rng: &mut dyn RngCore) -> Vec<f32> {
        let _ = rng;
        vec![0.0; self.latent_dim()]
    }

    /// The posterior z from `context`, row-major `[n, D]` with `D = context_layout().width()`,
    /// `n ≥ 1` (docs/backbone.md §3.2 `infer_posterior`: the mean of the per-transition embeddings for CSRO; a
    /// sample of the posterior, from `rng`, for probabilistic encoders).
    fn infer(&self, context: &[f32], rng: &mut dyn RngCore) -> Vec<f32>;

    /// The action for observation `obs` under task representation `z`: `tanh(μ)` when
    /// `deterministic`, else a sample of the tanh-Gaussian with noise from `rng` (docs/backbone.md §3.2).
    fn act(&self, obs: &[f64], z: &[f32], deterministic: bool, rng: &mut dyn RngCore) -> Vec<f64>;

    /// Whether z is a random draw that the reference's sampler redraws after every trajectory
    /// (PEARL's `sample_z` with `resample = 1`, docs/reproducing.md): from the prior until
    /// the first posterior update, from the posterior of the same context after it. `false` (the
    /// default) for encoders whose z is a function of the context.
    fn samples_z(&self) -> bool {
        false
    }

    /// The recurrent belief whose z follows every transition, for agents that have one (BOReL,
    /// docs/methods.md §4.4); `None` (the default) for agents whose z changes only when a collector
    /// re-infers it.
    fn belief_filter(&self) -> Option<&dyn BeliefFilter> {
        None
    }
}

/// A belief updated one transition at a time (BOReL's GRU, docs/methods.md §4.1, §4.4): the
/// collectors carry its state across the run's context and, within a trajectory, act on the
/// belief after each step (BAMDP semantics). [`MetaPolicy::infer`] of a context equals the z of
/// the state after feeding its rows in order from [`BeliefFilter::initial`], and
/// [`MetaPolicy::prior`] the z of the initial state.
pub trait BeliefFilter: Sync {
    /// The state before any transition.
    fn initial(&self) -> Vec<f32>;

    /// The state after one more context row (in the policy's [`ContextLayout`]).
    fn update(&self, state: &mut Vec<f32>, row: &[f32]);

    /// The z of `state`.
    fn z(&self, state: &[f32]) -> Vec<f32>;
}
