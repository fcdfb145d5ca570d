//! The method seam (docs/methods.md §0): what an offline meta-RL method changes on the common
//! backbone — its context encoder, the encoder's losses and auxiliary networks, whether the
//! Bellman error reaches the encoder, and how z is inferred at test time — and the registry.
//!
//! # Adding a method
//! Write one file here and add one line to the [`registry!`] invocation (docs/extending.md §A
//! new method). The file holds a `pub const SPEC: MethodSpec`, the method's hyperparameters as a
//! [`MethodConfig`] section, and its [`Method`] implementation (or a config change of one, as
//! FOCAL's is of CSRO's); the losses it logs are named in `SPEC.logs`. The backbone, the data,
//! the protocols, the records, the reports and the CLI need nothing else: [`focal_pull`] is the
//! worked example, and `tests/tests/extension_seam.rs` fails if it ever needs more.
//!
//! A method with its own encoder implements [`Method`] on its own networks instead of reusing
//! `csro::build`: a task-level encoder also implements [`TaskEncoder`] and returns
//! [`Representation::Task`] (CSRO, OffPearl, CORRO); a per-transition belief implements
//! [`TransitionBeliefs`] and returns [`Representation::Transition`], and its test-time
//! [`TaskInference`] offers a [`BeliefFilter`] (BOReL).

pub use burn::tensor::Gradients;
use burn::tensor::{Device, Tensor};

pub use crate::backbone::{
    Encoded, EncoderLoss, Method, MethodConfig, MethodSpec, PretrainError, PretrainStage, Pretraining,
    Representation, SectionSpec, StageCursor, TaskEncoder, TaskInference, TransitionBeliefs,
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

/// Declares each method's module and lists its specs in [`REGISTRY`], so that registering a
/// method is one line of [`registry!`]'s invocation below.
macro_rules! registry {
    ($($module:ident: $($spec:ident),+;)+) => {
        $(pub mod $module;)+
        /// Every method omrl provides, in `omrl methods` order.
        pub const REGISTRY: &[MethodSpec] = &[$($($module::$spec),+),+];
    };
}

registry! {
    csro: SPEC, NO_MINMI;
    focal: SPEC;
    offpearl: SPEC, DETERMINISTIC;
    corro: SPEC, REWARD_RANDOMIZE;
    borel: SPEC;
    unicorn: SPEC, SUP;
    focal_pull: SPEC;
}

/// Every config section a registered method reads, each once, in registry order: what a
/// profile's `[train.*.NAME]` tables may name ([`crate::backbone::MetaConfig::validate_sections`]).
pub fn sections() -> Vec<SectionSpec> {
    let mut out: Vec<SectionSpec> = Vec::new();
    for s in REGISTRY.iter().flat_map(|m| m.sections) {
        if !out.iter().any(|o| o.name == s.name) {
            out.push(*s);
        }
    }
    out
}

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
    fn configure_sets_each_methods_switches_and_keeps_its_sections() {
        use crate::backbone::MetaConfig;
        use csro::CsroConfig;
        let cfg = |name: &str| {
            let c = MetaConfig::reference("point-robot").unwrap();
            method_by_name(name).unwrap().configured(&c).unwrap()
        };
        let (csro, focal, pearl) = (cfg("csro"), cfg("focal"), cfg("offpearl-det"));
        let s = csro.section::<CsroConfig>();
        assert!(s.use_club && s.use_dml && !csro.allow_backward_z && s.club_loss_weight == 25.0);
        let s = focal.section::<CsroConfig>();
        assert!(!s.use_club && s.use_dml && !focal.allow_backward_z);
        let s = pearl.section::<CsroConfig>();
        assert!(!s.use_club && !s.use_dml && pearl.allow_backward_z);
        assert_eq!(cfg("csro-no-minmi"), focal);
        let names = |c: &MetaConfig| c.sections.keys().cloned().collect::<Vec<_>>();
        assert_eq!(names(&csro), ["csro"], "point-robot's borel value is not a csro run's");
        assert_eq!(names(&cfg("borel")), ["borel"]);
        assert_eq!(names(&cfg("offpearl")), ["pearl"]);
        let known: Vec<&str> = sections().iter().map(|s| s.name).collect();
        assert_eq!(&known[..4], ["csro", "pearl", "corro", "borel"], "each once, in registry order");
        let mut unique = known.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), known.len());
        assert!(REGISTRY.iter().flat_map(|m| m.sections).all(|s| known.contains(&s.name)));
    }
}
