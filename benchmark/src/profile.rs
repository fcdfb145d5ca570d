//! Experiment profiles: named TOML files in `benchmark/profiles/` (embedded in the binary) or any
//! TOML file given by path. `paper` holds the reference values, `fast` a documented reduction for
//! a laptop, `ci` a seconds-long smoke configuration. Unknown keys are rejected with their name.

use std::path::Path;

use anyhow::{Context, bail};
use omrl_agents::sac::BehaviourConfig;
use serde::{Deserialize, Serialize};

/// The profiles shipped with omrl: (name, TOML text).
pub const BUILTIN: &[(&str, &str)] = &[
    ("paper", include_str!("../profiles/paper.toml")),
    ("fast", include_str!("../profiles/fast.toml")),
    ("ci", include_str!("../profiles/ci.toml")),
];

/// Behaviour-data generation settings, per schedule group (reference-csro.md §2.3: the reference
/// uses `train_point.yaml` for Point-Robot and `train.yaml` for every MuJoCo family).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollectProfile {
    /// Point-Robot and its sparse variants.
    pub point: BehaviourConfig,
    /// Every locomotion family.
    pub locomotion: BehaviourConfig,
}

/// One profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// One line saying what the profile is for.
    pub description: String,
    /// `omrl collect` settings.
    pub collect: CollectProfile,
}

impl Profile {
    /// Parses profile TOML; `origin` names the file in errors.
    pub fn parse(text: &str, origin: &str) -> anyhow::Result<Self> {
        let p: Profile = toml::from_str(text).map_err(|e| anyhow::anyhow!("profile {origin}: {e}"))?;
        for (group, cfg) in [("point", &p.collect.point), ("locomotion", &p.collect.locomotion)] {
            cfg.sac.validate().map_err(|e| anyhow::anyhow!("profile {origin}: collect.{group}.sac: {e}"))?;
            cfg.schedule
                .validate()
                .map_err(|e| anyhow::anyhow!("profile {origin}: collect.{group}.schedule: {e}"))?;
        }
        Ok(p)
    }

    /// A built-in profile by name, or a TOML file if `name_or_path` ends in `.toml` or names an
    /// existing file.
    pub fn load(name_or_path: &str) -> anyhow::Result<Self> {
        if let Some((_, text)) = BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            return Self::parse(text, &format!("`{name_or_path}` (built in)"));
        }
        let path = Path::new(name_or_path);
        if name_or_path.ends_with(".toml") || path.is_file() {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading profile {}", path.display()))?;
            return Self::parse(&text, &path.display().to_string());
        }
        let known: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
        bail!(
            "unknown profile `{name_or_path}` (built in: {}; or give a path to a .toml file)",
            known.join(", ")
        )
    }

    /// The behaviour-data settings for a family (Point-Robot variants use `point`).
    pub fn collect_for(&self, family: &str) -> &BehaviourConfig {
        if family.contains("point-robot") { &self.collect.point } else { &self.collect.locomotion }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use omrl_agents::sac::{SacConfig, ScheduleConfig};
    use omrl_sim::point_robot::PointRobot;

    #[test]
    fn builtin_profiles_parse() {
        for (name, _) in BUILTIN {
            Profile::load(name).unwrap_or_else(|e| panic!("{e:#}"));
        }
    }

    #[test]
    fn paper_profile_is_the_reference_config() {
        let p = Profile::load("paper").unwrap();
        assert_eq!(p.collect.point, BehaviourConfig::paper(&PointRobot::dense()));
        assert_eq!(p.collect.locomotion.sac, SacConfig::paper());
        assert_eq!(p.collect.locomotion.schedule, ScheduleConfig::paper_mujoco());
    }

    #[test]
    fn unknown_keys_and_names_are_named() {
        let mut text = BUILTIN[2].1.to_owned();
        text = text.replacen("[collect.point.sac]", "[collect.point.sac]\nbatchsize = 3", 1);
        let e = format!("{:#}", Profile::parse(&text, "x.toml").unwrap_err());
        assert!(e.contains("x.toml") && e.contains("batchsize"), "{e}");
        let bad = BUILTIN[2].1.replacen("eval_frequency = 40", "eval_frequency = 0", 1);
        let e = format!("{:#}", Profile::parse(&bad, "y.toml").unwrap_err());
        assert!(e.contains("y.toml") && e.contains("collect.point.schedule"), "{e}");
        let e = format!("{:#}", Profile::load("fastest").unwrap_err());
        assert!(e.contains("fastest") && e.contains("paper"), "{e}");
    }
}
