//! # omrl-agents — networks and learners for offline meta-RL
//!
//! - [`nn`]: shared network pieces on burn (MLPs with the reference inits, the tanh-Gaussian
//!   policy head, target networks, SafeTensors weights).
//! - [`alloc`]: [`alloc::retain_freed_memory`], allocator tuning that binaries should apply
//!   (large tensors otherwise cost a page-fault storm per allocation).
//! - [`backbone`]: the offline meta-RL backbone: buffers, meta-batch sampling (docs/backbone.md §3).
//! - [`methods`]: the registered methods ([`methods::REGISTRY`], listed by `omrl methods`):
//!   CSRO and its ablation, FOCAL, OffPearl and its deterministic variant, CORRO and its
//!   reward-randomising variant, BOReL, and the worked example FOCAL-pull (docs/methods.md,
//!   docs/extending.md §A new method).
//!   The interface they implement ([`backbone::Method`]) belongs to the backbone.
//! - [`protocol`]: the meta-test protocols and their context collectors (docs/protocols.md §4).
//! - [`sac`]: the SAC behaviour learner and the schedule that turns one SAC run per task into
//!   checkpoint trajectories (docs/dataset.md §2.2, §2.3).
//! - [`validate`]: the rules every config value is checked against, and the memory estimate
//!   that refuses a config too large for the machine (docs/robustness.md).
//!
//! Determinism: a run is a pure function of its config and seed, and the same function on every
//! machine (docs/determinism.md). Weights are built from data drawn from explicit
//! [`omrl_sim::seeding`] streams and every noise sample comes from a stream passed in by the
//! caller; burn's own RNG is never used, and parameter ids are drawn from the streams too
//! ([`nn::init::param`]). Matrix products and transcendental functions go through [`nn::ops`],
//! burn custom operations on `omrl_kernels` whose results do not depend on the CPU's vector width,
//! its cache sizes, the thread count or the platform's libm; burn-flex's reductions are built
//! without its `simd` feature, so they are sequential loops.
//!
//! One burn-flex op is *not* thread-count independent: a full reduction (`Tensor::sum`, and
//! `mean` through it) of a contiguous `f32` tensor with ≥ 4 Mi elements adds 64 Ki-element chunk
//! sums in rayon's reduction tree, whose shape depends on the pool size and on work stealing, so
//! its last bit varies between thread counts and even between calls on 2 threads. Reduce such
//! tensors along a dimension (`sum_dim`, sequential per output) instead.

pub mod alloc;
pub mod backbone;
pub mod methods;
pub mod nn;
pub mod protocol;
pub mod sac;
pub mod validate;
