//! The method seam (baselines.md §0): what an offline meta-RL method changes on the common
//! backbone — its context encoder, the encoder's losses and auxiliary networks, whether the
//! Bellman error reaches the encoder, and how z is inferred at test time — and the registry.
//!
//! # Adding a method
//! Write one file here with a [`Method`] implementation (or reuse one with a config change, as
//! FOCAL does) and a `pub const SPEC: MethodSpec`, then add one line to [`REGISTRY`]. The
//! backbone ([`crate::backbone::MetaLearner`]), the data, the protocols and the CLI need nothing
//! else. A minimal method whose encoder is trained by the Bellman error alone:
//!
//! ```text
//! // agents/src/methods/bellman_only.rs
//! pub const SPEC: MethodSpec = MethodSpec {
//!     name: "bellman-only",
//!     paper_name: "bellman-only",
//!     description: "CSRO's encoder trained by the TD error only",
//!     section: "baselines.md §0 item 3",
//!     default_protocol: Protocol::Online,
//!     reads: &[],
//!     configure: |cfg| encoder_switches(cfg, false, false, true),
//!     build: csro::build,
//! };
//! // and in REGISTRY: bellman_only::SPEC,
//! ```
//! A method with its own encoder implements [`Method`] on its own networks instead of reusing
//! `csro::build`: a task-level encoder also implements [`TaskEncoder`] and returns
//! [`Representation::Task`] (CSRO, OffPearl, CORRO); a per-transition belief implements
//! [`TransitionBeliefs`] and returns [`Representation::Transition`], and its test-time
//! [`TaskInference`] offers a [`BeliefFilter`] (BOReL).

pub mod borel;
pub mod corro;
pub mod csro;
pub mod focal;
pub mod offpearl;

pub use burn::tensor::Gradients;
use burn::tensor::{Device, Tensor};

use crate::backbone::MetaConfig;
pub use crate::backbone::{
    Encoded, EncoderLoss, Method, MethodSpec, PretrainProgress, PretrainStage, Representation, TaskEncoder,
    TaskInference, TransitionBeliefs,
};

/// A test-time context `[n, D]` (row-major, `n ≥ 1`) as a tensor on the plain device, for
/// `encoder`'s input width D; the shared first step of every [`TaskInference::infer`].
///
/// # Panics
/// On an empty context or one whose length is not a multiple of D: the protocols never pass one.
pub fn context_rows(encoder: &crate::nn::Mlp, context: &[f32]) -> Tensor<2> {
    let width = encoder.input_dim();
    assert!(!context.is_empty() && context.len().is_multiple_of(width), "context must be [n ≥ 1, {width}]");
    crate::nn::f32_tensor(context.to_vec(), [context.len() / width, width], &Device::flex())
}

/// Sets the switches of the CSRO-family encoder objective (reference-csro.md §3.6): the CLUB
/// (minMI) term, the DML term, and the Bellman gradient into the encoder.
pub fn encoder_switches(cfg: &mut MetaConfig, use_club: bool, use_dml: bool, allow_backward_z: bool) {
    cfg.csro.use_club = use_club;
    cfg.csro.use_dml = use_dml;
    cfg.allow_backward_z = allow_backward_z;
}

/// Every method omrl provides, in `omrl methods` order.
pub const REGISTRY: &[MethodSpec] = &[
    csro::SPEC,
    csro::NO_MINMI,
    focal::SPEC,
    offpearl::SPEC,
    offpearl::DETERMINISTIC,
    corro::SPEC,
    corro::REWARD_RANDOMIZE,
    borel::SPEC,
];

/// An unknown method name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown method `{name}` (known: {known})")]
pub struct UnknownMethod {
    /// The name asked for.
    pub name: String,
    /// The registered names.
    pub known: String,
}

/// The registered method `name`.
pub fn method_by_name(name: &str) -> Result<&'static MethodSpec, UnknownMethod> {
    REGISTRY.iter().find(|m| m.name == name).ok_or_else(|| UnknownMethod {
        name: name.to_owned(),
        known: REGISTRY.iter().map(|m| m.name).collect::<Vec<_>>().join(", "),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_lookup_explains_misses() {
        let mut names: Vec<&str> = REGISTRY.iter().map(|m| m.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), REGISTRY.len());
        let e = method_by_name("csr0").unwrap_err().to_string();
        assert!(e.contains("csr0") && e.contains("csro") && e.contains("focal"), "{e}");
    }

    #[test]
    fn configure_sets_each_methods_switches() {
        let cfg = |name: &str| {
            let mut c = MetaConfig::reference("cheetah-vel").unwrap();
            (method_by_name(name).unwrap().configure)(&mut c);
            c
        };
        let csro = cfg("csro");
        assert!(csro.csro.use_club && csro.csro.use_dml && !csro.allow_backward_z);
        let focal = cfg("focal");
        assert!(!focal.csro.use_club && focal.csro.use_dml && !focal.allow_backward_z);
        let pearl = cfg("offpearl-det");
        assert!(!pearl.csro.use_club && !pearl.csro.use_dml && pearl.allow_backward_z);
        assert_eq!(cfg("csro-no-minmi").csro, focal.csro);
    }
}
