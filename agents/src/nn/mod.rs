//! Network pieces shared by every agent, on burn's flex (CPU) backend.
//!
//! - [`Mlp`] / [`MlpConfig`] / [`MlpInit`]: fully connected networks with the reference's two
//!   init schemes (pytorch_sac orthogonal, docs/dataset.md §2.2; rlkit fan-in, docs/backbone.md §3.2).
//! - [`TanhGaussian`]: the tanh-squashed Gaussian policy head (docs/dataset.md §2.2, docs/backbone.md §3.2).
//! - [`soft_update`] / [`target_copy`]: target networks (docs/dataset.md §2.2, docs/backbone.md §3.3).
//! - [`save_weights`] / [`load_weights`]: SafeTensors weight files.
//! - [`f32_tensor`] / [`host`] / [`normal_noise`]: host ↔ tensor moves and seeded noise.
//! - [`init`]: the weight initialisers, all from explicit RNG streams.
//! - [`ops`]: matrix products and transcendental functions as portable custom operations (the
//!   same bits on every CPU, docs/determinism.md).

pub mod bench;
pub mod init;
mod mlp;
pub mod ops;
mod store;
mod tanh_gaussian;
mod target;
mod tensor;

pub use mlp::{Activation, LayerWeights, Mlp, MlpConfig, MlpInit};
pub use store::{WeightsError, load_weights, save_weights};
pub use tanh_gaussian::{LogStdBound, TanhCorrection, TanhGaussian, TanhSample, tanh_log_det_jacobian};
pub use target::{soft_update, target_copy};
pub use tensor::{f32_tensor, host, l2_normalise, normal, normal_noise, scalar, uniform_noise};
