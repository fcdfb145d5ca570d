//! # omrl-kernels — numbers that do not depend on the machine
//!
//! Everything in omrl that turns floats into other floats in a way whose rounding could vary with
//! the CPU goes through this crate (docs/determinism.md):
//!
//! - [`gemm`]: `f32` matrix products with a fixed accumulation order. Each output is one FMA chain
//!   along K, from `0.0`, in increasing `k`; SIMD width, tiling and threads change only how many
//!   outputs are computed at once, so every kernel path gives the same bits.
//! - [`isa`]: which kernel path runs (portable, AVX2+FMA, AVX-512), detected at run time and
//!   forcible by a setting (`OMRL_ISA`), so tests can run every path this machine has.
//! - [`math`]: transcendental functions (`exp`, `ln`, `tanh`, …) from one portable
//!   implementation (the `libm` crate, pure Rust) instead of the platform's libm.
//! - [`pool`]: runs a command or job on a rayon pool's worker, so that the products' parallel loops
//!   start from a pool thread instead of waking the pool from outside for every product.
//! - [`normal`]: standard-normal draws computed with [`math`], replacing samplers that call the
//!   platform's libm.
//!
//! The burn custom operations that route networks through these kernels live in
//! `omrl_agents::nn::ops`; this crate has no burn dependency so the simulator can use it too.

pub mod gemm;
pub mod isa;
pub mod math;
pub mod normal;
pub mod pool;
