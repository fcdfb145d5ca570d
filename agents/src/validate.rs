//! The one mechanism that checks config values (docs/robustness.md §Configs): every number of
//! every config section is declared with a rule here — finite, in its range, and for sizes below
//! a sane bound — and the memory a config's networks and batches need is estimated before
//! anything is allocated. A violation names the dotted key, the value and the rule.

use std::fmt;

/// The largest width of any network layer (the paper's widest is 1,024).
pub const MAX_WIDTH: usize = 1 << 16;
/// The largest batch, context or sample count drawn at once (the paper's largest is 1,024).
pub const MAX_BATCH: usize = 1 << 20;
/// The most hidden layers of any network (the paper's deepest has 3).
pub const MAX_LAYERS: usize = 64;
/// The most steps, iterations, episodes or repeats of any loop: a run this long would not end.
pub const MAX_STEPS: usize = 1_000_000_000;

/// The most repeats of a measurement (protocol repeats per task, `omrl eval --repeats`).
pub const MAX_REPEATS: usize = 10_000;

/// A config value outside its rule: the dotted key, the value as written and the rule.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{key}` = {value}: {rule}")]
pub struct InvalidValue {
    /// Dotted key of the value, e.g. `sac.actor_lr` or `corro.temperature`.
    pub key: String,
    /// The value found.
    pub value: String,
    /// What the value must be.
    pub rule: String,
}

/// The rules a section's values are checked against; `prefix` is the section's dotted key.
#[derive(Debug, Clone, Copy)]
pub struct Rules<'a> {
    prefix: &'a str,
}

/// A result of one rule.
pub type Checked = Result<(), InvalidValue>;

impl<'a> Rules<'a> {
    /// Rules for the section at dotted key `prefix` (`""` for the top level).
    pub fn new(prefix: &'a str) -> Self {
        Self { prefix }
    }

    /// The full dotted key of `key` in this section.
    pub fn key(&self, key: &str) -> String {
        if self.prefix.is_empty() { key.to_owned() } else { format!("{}.{key}", self.prefix) }
    }

    /// An [`InvalidValue`] for `key` of this section.
    pub fn invalid(&self, key: &str, value: impl fmt::Display, rule: impl Into<String>) -> InvalidValue {
        InvalidValue { key: self.key(key), value: value.to_string(), rule: rule.into() }
    }

    fn require(&self, ok: bool, key: &str, value: impl fmt::Display, rule: &str) -> Checked {
        if ok { Ok(()) } else { Err(self.invalid(key, value, rule)) }
    }

    /// A finite number (weights, offsets; any sign).
    pub fn finite(&self, key: &str, v: f64) -> Checked {
        self.require(v.is_finite(), key, v, "must be a finite number")
    }

    /// A finite number > 0 (learning rates, temperatures, scales, standard deviations).
    pub fn positive(&self, key: &str, v: f64) -> Checked {
        self.require(v.is_finite() && v > 0.0, key, v, "must be a finite number > 0")
    }

    /// A finite number ≥ 0 (loss weights, penalties, noise levels).
    pub fn non_negative(&self, key: &str, v: f64) -> Checked {
        self.require(v.is_finite() && v >= 0.0, key, v, "must be a finite number ≥ 0")
    }

    /// A finite number ≥ `min`.
    pub fn at_least(&self, key: &str, v: f64, min: f64) -> Checked {
        self.require(v.is_finite() && v >= min, key, v, &format!("must be a finite number ≥ {min}"))
    }

    /// A number in `[0, 1]` (discounts, Polyak rates).
    pub fn unit(&self, key: &str, v: f64) -> Checked {
        self.require((0.0..=1.0).contains(&v), key, v, "must lie in [0, 1]")
    }

    /// A number in `[0, 1)` (Adam's β's).
    pub fn below_one(&self, key: &str, v: f64) -> Checked {
        self.require((0.0..1.0).contains(&v), key, v, "must lie in [0, 1)")
    }

    /// A finite `[lo, hi]` with `lo < hi`.
    pub fn interval(&self, key: &str, v: [f64; 2]) -> Checked {
        let ok = v.iter().all(|x| x.is_finite()) && v[0] < v[1];
        self.require(ok, key, format!("{v:?}"), "must be [lo, hi] of finite numbers with lo < hi")
    }

    /// A whole number from 1 to `max`.
    pub fn count(&self, key: &str, v: usize, max: usize) -> Checked {
        self.require((1..=max).contains(&v), key, v, &format!("must be a whole number from 1 to {max}"))
    }

    /// A whole number from 0 to `max`.
    pub fn count_or_zero(&self, key: &str, v: usize, max: usize) -> Checked {
        self.require(v <= max, key, v, &format!("must be a whole number from 0 to {max}"))
    }
}

/// Bytes of `f32` values: `4 · Π counts`, saturating.
pub fn f32_bytes(counts: &[usize]) -> u64 {
    counts.iter().fold(4u64, |acc, &c| acc.saturating_mul(c as u64))
}

/// This machine's memory in bytes (`MemTotal` of `/proc/meminfo`), where the platform says.
pub fn machine_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib.saturating_mul(1024))
}

/// Refuses a config whose estimated memory (`bytes`, from the values `keys` describe) exceeds
/// `limit` (this machine's memory, [`machine_memory`], when the caller has it).
pub fn fits_in_memory(keys: &str, bytes: u64, limit: Option<u64>) -> Checked {
    let Some(limit) = limit else { return Ok(()) };
    if bytes <= limit {
        return Ok(());
    }
    let gib = |b: u64| b as f64 / f64::from(1u32 << 30);
    Err(InvalidValue {
        key: keys.to_owned(),
        value: format!("≈ {:.1} GiB of networks and batches", gib(bytes)),
        rule: format!("more than this machine's {:.1} GiB of memory; use smaller sizes", gib(limit)),
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Proves that every number of the method section `cfg` has a rule: each mutation of
    /// [`mutations`] that still parses must fail validation naming exactly that key. `at_least`
    /// guards against a walk that finds nothing.
    pub(crate) fn every_number_has_a_rule<T: crate::backbone::MethodConfig>(cfg: &T, at_least: usize) {
        let value = toml::Value::try_from(cfg).unwrap();
        let mutations = mutations(&value);
        assert!(mutations.len() >= at_least, "{} mutations", mutations.len());
        for (key, bad) in mutations {
            let Ok(c) = bad.try_into::<T>() else { continue };
            let e = c.validate().expect_err(&key);
            assert_eq!(e.key, format!("{}.{key}", T::SECTION), "{e}");
        }
    }

    /// Every float of `value` (a serialised config) set to NaN and every integer set to a huge
    /// value, one at a time, as `(dotted key, mutated value)`. Config tests use it to prove that
    /// every number of a section has a rule (docs/robustness.md §Configs).
    pub(crate) fn mutations(value: &toml::Value) -> Vec<(String, toml::Value)> {
        fn walk(v: &toml::Value, path: &str, root: &toml::Value, out: &mut Vec<(String, toml::Value)>) {
            match v {
                toml::Value::Table(t) => {
                    for (k, x) in t {
                        let p = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                        walk(x, &p, root, out);
                    }
                }
                toml::Value::Array(a) => {
                    for (i, x) in a.iter().enumerate() {
                        walk(x, &format!("{path}[{i}]"), root, out);
                    }
                }
                toml::Value::Float(_) => {
                    out.push((path.to_owned(), set(root, path, toml::Value::Float(f64::NAN))))
                }
                toml::Value::Integer(_) => {
                    out.push((path.to_owned(), set(root, path, toml::Value::Integer(1 << 40))));
                }
                _ => {}
            }
        }
        fn set(root: &toml::Value, path: &str, new: toml::Value) -> toml::Value {
            let mut root = root.clone();
            let mut cur = &mut root;
            for part in path.split('.') {
                let (name, index) = match part.split_once('[') {
                    Some((n, i)) => (n, Some(i.trim_end_matches(']').parse::<usize>().unwrap())),
                    None => (part, None),
                };
                cur = cur.get_mut(name).unwrap();
                if let Some(i) = index {
                    cur = cur.get_mut(i).unwrap();
                }
            }
            *cur = new;
            root
        }
        let mut out = Vec::new();
        walk(value, "", value, &mut out);
        out
    }

    #[test]
    fn rules_name_the_key_and_the_rule() {
        let r = Rules::new("corro");
        let e = r.positive("temperature", 0.0).unwrap_err();
        assert_eq!(e.to_string(), "`corro.temperature` = 0: must be a finite number > 0");
        assert!(r.positive("lr", f64::NAN).is_err() && r.positive("lr", f64::INFINITY).is_err());
        assert!(r.non_negative("w", 0.0).is_ok() && r.non_negative("w", -1.0).is_err());
        assert!(r.below_one("b", 0.999).is_ok() && r.below_one("b", 1.0).is_err());
        assert!(r.unit("d", 1.0).is_ok() && r.unit("d", f64::NAN).is_err());
        assert!(r.interval("i", [-5.0, 2.0]).is_ok() && r.interval("i", [f64::NAN, 2.0]).is_err());
        assert!(r.count("n", 0, 4).is_err() && r.count("n", 5, 4).is_err() && r.count("n", 4, 4).is_ok());
        assert!(r.count_or_zero("n", 0, 4).is_ok());
        assert_eq!(Rules::new("").key("x"), "x");
    }

    #[test]
    fn memory_estimates_saturate_and_refuse_what_does_not_fit() {
        assert_eq!(f32_bytes(&[1 << 40, 1 << 40]), u64::MAX);
        assert!(fits_in_memory("a", 10, Some(9)).unwrap_err().to_string().contains("`a`"));
        assert!(fits_in_memory("a", 10, None).is_ok() && fits_in_memory("a", 9, Some(9)).is_ok());
    }
}
