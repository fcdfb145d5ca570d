//! Which instruction-set path the kernels run (docs/determinism.md §Kernel paths).
//!
//! Every path computes the same bits; the choice only changes speed. The default is the fastest
//! path the CPU has. `OMRL_ISA=portable|avx2|avx512` (read once) or [`force`] (tests) pick one
//! explicitly; asking for a path the CPU lacks is an error ([`check_env`]) rather than a crash.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicU8, Ordering};

/// A kernel path.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Isa {
    /// Plain Rust with `f32::mul_add` (one fused multiply-add per lane): runs everywhere; on
    /// aarch64 it compiles to NEON FMAs.
    Portable,
    /// x86-64 AVX2 + FMA, 8 lanes.
    Avx2,
    /// x86-64 AVX-512F, 16 lanes.
    Avx512,
}

/// The environment variable that forces a path for a whole process.
pub const ENV: &str = "OMRL_ISA";

impl Isa {
    /// Every path, slowest first.
    pub const ALL: [Isa; 3] = [Isa::Portable, Isa::Avx2, Isa::Avx512];

    /// The name used by `OMRL_ISA` and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Portable => "portable",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// Parses a name written by [`Isa::name`].
    pub fn from_name(name: &str) -> Option<Isa> {
        Isa::ALL.into_iter().find(|isa| isa.name() == name)
    }

    /// Whether this CPU can run the path.
    pub fn is_available(self) -> bool {
        match self {
            Isa::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            Isa::Avx2 | Isa::Avx512 => false,
        }
    }
}

/// The paths this CPU can run, slowest first.
pub fn available() -> Vec<Isa> {
    Isa::ALL.into_iter().filter(|isa| isa.is_available()).collect()
}

/// The fastest path this CPU has.
pub fn detected() -> Isa {
    *Isa::ALL.iter().rev().find(|isa| isa.is_available()).expect("the portable path always runs")
}

/// `OMRL_ISA`'s path, if the variable is set: an error names a value that is unknown or that this
/// CPU cannot run. Binaries call this at start-up so a bad value is a message, not a panic later.
pub fn check_env() -> Result<Option<Isa>, String> {
    let Ok(value) = std::env::var(ENV) else { return Ok(None) };
    let isa = Isa::from_name(&value).ok_or_else(|| {
        let names: Vec<_> = Isa::ALL.iter().map(|i| i.name()).collect();
        format!("{ENV}={value}: unknown kernel path (one of {})", names.join(", "))
    })?;
    if !isa.is_available() {
        let names: Vec<_> = available().iter().map(|i| i.name()).collect();
        return Err(format!("{ENV}={value}: this CPU cannot run it (available: {})", names.join(", ")));
    }
    Ok(Some(isa))
}

const UNSET: u8 = u8::MAX;
static FORCED: AtomicU8 = AtomicU8::new(UNSET);

/// Forces `isa` for the rest of the process (or until the next call); `None` returns to the
/// default. Panics if the CPU cannot run it.
pub fn force(isa: Option<Isa>) {
    let code = match isa {
        Some(isa) => {
            assert!(isa.is_available(), "kernel path {} is not available on this CPU", isa.name());
            Isa::ALL.iter().position(|&i| i == isa).expect("listed") as u8
        }
        None => UNSET,
    };
    FORCED.store(code, Ordering::SeqCst);
}

/// The path the kernels use now: [`force`]'s, else `OMRL_ISA`'s, else [`detected`].
pub fn active() -> Isa {
    match FORCED.load(Ordering::Relaxed) {
        UNSET => {
            static DEFAULT: OnceLock<Isa> = OnceLock::new();
            *DEFAULT.get_or_init(|| match check_env() {
                Ok(isa) => isa.unwrap_or_else(detected),
                Err(message) => panic!("{message}"),
            })
        }
        code => Isa::ALL[usize::from(code)],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_portable_is_always_available() {
        for isa in Isa::ALL {
            assert_eq!(Isa::from_name(isa.name()), Some(isa));
        }
        assert_eq!(Isa::from_name("sse9"), None);
        assert!(available().contains(&Isa::Portable));
        assert!(available().contains(&detected()));
    }
}
