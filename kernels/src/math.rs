//! Transcendental functions from one portable implementation (docs/determinism.md
//! §Transcendental functions).
//!
//! `f64::exp` and friends call the platform's libm, whose last bits differ between glibc versions,
//! between its FMA and non-FMA variants and between architectures. These wrap the `libm` crate, a
//! pure-Rust port of musl's libm that compiles to the same operations everywhere (Rust never fuses
//! `a*b + c` on its own). `sqrt`, `mul_add`, `abs`, `min`/`max` and the four basic operations are
//! exact in IEEE 754 and need no wrapper. The workspace's clippy configuration forbids the `std`
//! methods these replace, so a new call site cannot slip back to the platform's libm.

/// `eˣ`.
pub fn exp(x: f64) -> f64 {
    libm::exp(x)
}

/// `ln x`.
pub fn ln(x: f64) -> f64 {
    libm::log(x)
}

/// `ln(1 + x)`, accurate near 0.
pub fn ln_1p(x: f64) -> f64 {
    libm::log1p(x)
}

/// `tanh x`.
pub fn tanh(x: f64) -> f64 {
    libm::tanh(x)
}

/// `sin x`.
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

/// `cos x`.
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

/// `atan2(y, x)`.
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}

/// `xʸ`.
pub fn powf(x: f64, y: f64) -> f64 {
    libm::pow(x, y)
}

/// `xⁿ` for an integer `n`, by binary powering in a fixed order (`f64::powi`'s rounding is
/// documented as unspecified).
pub fn powi(x: f64, n: i32) -> f64 {
    let mut result = 1.0;
    let mut base = x;
    let mut e = n.unsigned_abs();
    while e > 0 {
        if e & 1 == 1 {
            result *= base;
        }
        base *= base;
        e >>= 1;
    }
    if n < 0 { 1.0 / result } else { result }
}

/// `eˣ` in `f32`.
pub fn expf(x: f32) -> f32 {
    libm::expf(x)
}

/// `ln x` in `f32`.
pub fn lnf(x: f32) -> f32 {
    libm::logf(x)
}

/// `ln(1 + x)` in `f32`.
pub fn ln_1pf(x: f32) -> f32 {
    libm::log1pf(x)
}

/// `tanh x` in `f32`.
pub fn tanhf(x: f32) -> f32 {
    libm::tanhf(x)
}

/// The logistic function `1 / (1 + e⁻ˣ)` in `f32`.
pub fn sigmoidf(x: f32) -> f32 {
    1.0 / (1.0 + expf(-x))
}

/// `ln(1 + eˣ)` in `f32`, written `max(x, 0) + ln(1 + e^{−|x|})` so it neither overflows nor
/// loses small values.
pub fn softplusf(x: f32) -> f32 {
    x.max(0.0) + ln_1pf(expf(-x.abs()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agrees_with_the_exact_values_it_must() {
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(ln(1.0), 0.0);
        assert_eq!(tanhf(0.0), 0.0);
        assert_eq!(sigmoidf(0.0), 0.5);
        assert_eq!(powi(3.0, 4), 81.0);
        assert_eq!(powi(2.0, -2), 0.25);
        assert_eq!(powi(7.5, 0), 1.0);
        assert!((softplusf(0.0) - std::f32::consts::LN_2).abs() < 1e-7);
        assert_eq!(softplusf(100.0), 100.0);
        assert!(softplusf(-100.0) > 0.0);
        assert!((atan2(1.0, 1.0) - std::f64::consts::FRAC_PI_4).abs() < 1e-15);
    }

    /// Pinned bits: these are the values on every machine. A platform libm may differ in the last
    /// place: glibc's `expf(0.3)` and `tanhf(0.7)` (as CPython on glibc computes them) are one unit
    /// above these.
    #[test]
    fn bits_are_pinned() {
        assert_eq!(expf(0.3).to_bits(), 0x3FAC_C82C);
        assert_eq!(tanhf(0.7).to_bits(), 0x3F1A_B7D8);
        assert_eq!(exp(0.3).to_bits(), 0x3FF5_9905_8C8C_1A96);
    }
}
