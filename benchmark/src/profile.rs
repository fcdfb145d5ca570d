//! Experiment profiles: named TOML files in `benchmark/profiles/` (embedded in the binary) or any
//! TOML file given by path. `paper` holds the reference values, `faithful` the laptop budget of
//! the paper's Point-Robot reproduction (docs/reproducing.md), `fast` a shorter quick look,
//! `ci` a seconds-long smoke configuration. Unknown keys are rejected with their name.
//!
//! Meta-training and evaluation settings are written as *overrides* of the reference values
//! ([`MetaConfig::reference`], [`ProtocolConfig::reference`]): a table `[train.GROUP]` applies
//! to a group (`point` for the Point-Robot variants, `locomotion` for the rest) and
//! `[train.FAMILY]` to one family after it; `[eval.*]` likewise. An empty profile section means
//! the reference configuration.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, bail};
use omrl_agents::backbone::{MetaConfig, merge_toml};
use omrl_agents::protocol::ProtocolConfig;
use omrl_agents::sac::BehaviourConfig;
use omrl_agents::validate::{InvalidValue, MAX_BATCH, MAX_STEPS, Rules, machine_memory};
use omrl_sim::FamilyGroup;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// The profiles shipped with omrl: (name, TOML text).
pub const BUILTIN: &[(&str, &str)] = &[
    ("paper", include_str!("../profiles/paper.toml")),
    ("fast", include_str!("../profiles/fast.toml")),
    ("ci", include_str!("../profiles/ci.toml")),
    ("faithful", include_str!("../profiles/faithful.toml")),
];

/// Behaviour-data generation settings, per schedule group (docs/dataset.md §2.3: the reference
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
    /// For a profile whose budget is known not to reproduce the paper: what it misses, printed
    /// at the head of `omrl reproduce`'s tables (docs/reproducing.md).
    #[serde(default)]
    pub caveat: Option<String>,
    /// `omrl collect` settings.
    pub collect: CollectProfile,
    /// Overrides of the reference meta-training config, by group or family name.
    #[serde(default)]
    pub train: BTreeMap<String, toml::Table>,
    /// Overrides of the reference test-protocol config, by group or family name.
    #[serde(default)]
    pub eval: BTreeMap<String, toml::Table>,
    /// Outer-loop settings of `omrl train`.
    #[serde(default)]
    pub trainer: TrainerProfile,
    /// Figures of `omrl reproduce` / `omrl shift --tsne`.
    #[serde(default)]
    pub figures: FigureProfile,
}

/// Outer-loop settings of `omrl train` that are not part of the method's config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainerProfile {
    /// Evaluate every this many iterations (the reference: every one, docs/backbone.md §3.5); the last iteration
    /// is always evaluated.
    pub eval_every: usize,
}

impl Default for TrainerProfile {
    fn default() -> Self {
        Self { eval_every: 1 }
    }
}

/// Settings of the t-SNE figure of test-task representations (paper Figure 8,
/// `crate::analysis::figure`); every key is optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FigureProfile {
    /// Np contexts per test task (the paper's appendix: 100).
    pub tsne_contexts_per_task: usize,
    /// t-SNE perplexity.
    pub tsne_perplexity: f64,
    /// t-SNE gradient-descent iterations.
    pub tsne_iterations: usize,
}

impl Default for FigureProfile {
    /// 100 contexts per task, perplexity 30, 1000 iterations.
    fn default() -> Self {
        Self { tsne_contexts_per_task: 100, tsne_perplexity: 30.0, tsne_iterations: 1000 }
    }
}

/// The group a registered family's overrides start from ([`omrl_sim::FamilyReference::group`]).
fn group_of(family: &str) -> anyhow::Result<FamilyGroup> {
    Ok(omrl_sim::family_by_name(family)?.reference().group)
}

/// `base` with the profile's `[section.GROUP]` then `[section.FAMILY]` overrides applied.
fn resolve<T: Serialize + DeserializeOwned>(
    base: &T,
    tables: &BTreeMap<String, toml::Table>,
    section: &str,
    family: &str,
) -> anyhow::Result<T> {
    let mut value = toml::Table::try_from(base).context("serialising the reference config")?;
    let mut applied = Vec::new();
    for key in [group_of(family)?.name(), family] {
        if let Some(o) = tables.get(key) {
            merge_toml(&mut value, o);
            applied.push(format!("[{section}.{key}]"));
        }
    }
    T::deserialize(value).map_err(|e| anyhow::anyhow!("{}: {e}", applied.join(" + ")))
}

impl Profile {
    /// Parses profile TOML; `origin` names the file in errors.
    pub fn parse(text: &str, origin: &str) -> anyhow::Result<Self> {
        let p: Profile = toml::from_str(text).map_err(|e| anyhow::anyhow!("profile {origin}: {e}"))?;
        let at = |e: InvalidValue| anyhow::anyhow!("profile {origin}: {e}");
        Rules::new("trainer").count("eval_every", p.trainer.eval_every, MAX_STEPS).map_err(at)?;
        let (f, r) = (&p.figures, Rules::new("figures"));
        r.count("tsne_contexts_per_task", f.tsne_contexts_per_task, MAX_BATCH).map_err(at)?;
        r.at_least("tsne_perplexity", f.tsne_perplexity, 1.0).map_err(at)?;
        r.count("tsne_iterations", f.tsne_iterations, MAX_STEPS).map_err(at)?;
        for (section, tables) in [("train", &p.train), ("eval", &p.eval)] {
            for key in tables.keys() {
                if key != "point" && key != "locomotion" && omrl_sim::family_by_name(key).is_err() {
                    bail!("profile {origin}: [{section}.{key}]: not `point`, `locomotion` or a family name");
                }
            }
        }
        let memory = machine_memory();
        for family in omrl_sim::families() {
            let name = family.name();
            p.meta_config(name).map_err(|e| anyhow::anyhow!("profile {origin}: {e:#}"))?;
            p.protocol_config(name).map_err(|e| anyhow::anyhow!("profile {origin}: {e:#}"))?;
            let group = family.reference().group;
            p.collect_of(group)
                .validate_for(family.obs_dim(), family.action_dim(), memory)
                .map_err(|e| anyhow::anyhow!("profile {origin}: collect.{}: {e}", group.name()))?;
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
            let text = crate::bounded::read_text(path)
                .with_context(|| format!("reading profile {}", path.display()))?;
            return Self::parse(&text, &path.display().to_string());
        }
        let known: Vec<&str> = BUILTIN.iter().map(|(n, _)| *n).collect();
        bail!(
            "unknown profile `{name_or_path}` (built in: {}; or give a path to a .toml file)",
            known.join(", ")
        )
    }

    /// The behaviour-data settings of the registered family `family` (its group's).
    pub fn collect_for(&self, family: &str) -> anyhow::Result<&BehaviourConfig> {
        Ok(self.collect_of(group_of(family)?))
    }

    /// The behaviour-data settings of a group.
    pub fn collect_of(&self, group: FamilyGroup) -> &BehaviourConfig {
        match group {
            FamilyGroup::Point => &self.collect.point,
            FamilyGroup::Locomotion => &self.collect.locomotion,
        }
    }

    /// The meta-training config of `family`: the reference's with this profile's overrides,
    /// validated.
    pub fn meta_config(&self, family: &str) -> anyhow::Result<MetaConfig> {
        let f = omrl_sim::family_by_name(family)?;
        let base = MetaConfig::reference(family).expect("every registered family has a reference config");
        let cfg = resolve(&base, &self.train, "train", family)?;
        let tables: Vec<String> = [group_of(family)?.name(), family]
            .into_iter()
            .filter(|k| self.train.contains_key(*k))
            .map(|k| format!("[train.{k}]"))
            .collect();
        let invalid =
            |e: InvalidValue| anyhow::anyhow!("train config of {family} ({}): {e}", tables.join(" + "));
        cfg.validate_for(f.obs_dim(), f.action_dim(), machine_memory()).map_err(invalid)?;
        cfg.validate_sections(&omrl_agents::methods::sections()).map_err(invalid)?;
        // As `MetaConfig::reference` caps it: distinct tasks need that many train tasks.
        let train_tasks = f.split().train.len();
        if cfg.meta_batch > train_tasks {
            bail!(
                "train config of {family}: meta_batch = {} distinct tasks, but the family has only \
                 {train_tasks} train tasks",
                cfg.meta_batch
            );
        }
        Ok(cfg)
    }

    /// The test-protocol config of `family`: the reference's with this profile's overrides,
    /// validated.
    pub fn protocol_config(&self, family: &str) -> anyhow::Result<ProtocolConfig> {
        let base = ProtocolConfig::reference(family)?;
        let cfg = resolve(&base, &self.eval, "eval", family)?;
        cfg.validate().map_err(|e| anyhow::anyhow!("eval config of {family}: {e}"))?;
        Ok(cfg)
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
        for family in ["point-robot", "cheetah-vel", "walker-rand-params"] {
            assert_eq!(p.meta_config(family).unwrap(), MetaConfig::reference(family).unwrap());
            assert_eq!(p.protocol_config(family).unwrap(), ProtocolConfig::reference(family).unwrap());
        }
    }

    #[test]
    fn overrides_apply_group_then_family() {
        let text = format!(
            "{}\n[train.locomotion]\nnum_iterations = 7\n[train.locomotion.brac]\nc_iter = 1\n\
             [train.hopper-rand-params]\nnum_iterations = 9\n",
            BUILTIN[0].1
        );
        let p = Profile::parse(&text, "o.toml").unwrap();
        let cheetah = p.meta_config("cheetah-vel").unwrap();
        assert_eq!((cheetah.num_iterations, cheetah.brac.c_iter, cheetah.brac.alpha_init), (7, 1, 50.0));
        assert_eq!(p.meta_config("hopper-rand-params").unwrap().num_iterations, 9);
        assert_eq!(p.meta_config("point-robot").unwrap(), MetaConfig::reference("point-robot").unwrap());
    }

    #[test]
    fn meta_batch_must_fit_the_train_tasks() {
        // IDAQ setting B has 15 train tasks: the reference's 16 is lowered for it, and a profile
        // that raises it again is refused when it is loaded.
        let p = Profile::load("paper").unwrap();
        assert_eq!(p.meta_config("sparse-point-robot-idaq-b").unwrap().meta_batch, 15);
        let text = format!("{}\n[train.sparse-point-robot-idaq-b]\nmeta_batch = 16\n", BUILTIN[0].1);
        let e = format!("{:#}", Profile::parse(&text, "m.toml").unwrap_err());
        assert!(e.contains("m.toml") && e.contains("meta_batch = 16") && e.contains("15 train tasks"), "{e}");
    }

    #[test]
    fn faithful_is_fast_with_a_longer_point_robot_run() {
        let (fast, faithful) = (Profile::load("fast").unwrap(), Profile::load("faithful").unwrap());
        assert_eq!(faithful.collect, fast.collect, "the same datasets");
        use omrl_agents::methods::corro::CorroConfig;
        // Every section in full: a profile sets only some of a section's keys.
        let full = |c: MetaConfig| c.keep_sections(&omrl_agents::methods::sections()).unwrap();
        for f in omrl_sim::families() {
            let family = f.name();
            let (long, short) = (faithful.meta_config(family).unwrap(), fast.meta_config(family).unwrap());
            if f.reference().group != FamilyGroup::Point {
                assert_eq!(long, short, "{family}");
                continue;
            }
            // Every Point family trains 53 iterations of 500 steps, dense CORRO pre-trains longer.
            assert_eq!((long.num_iterations, long.num_train_steps_per_itr), (53, 500), "{family}");
            let mut shortened = MetaConfig { num_iterations: 16, ..long };
            if family == "point-robot" {
                assert_eq!(shortened.section::<CorroConfig>().encoder_steps, 100_000);
                shortened.edit(|c: &mut CorroConfig| c.encoder_steps = 20_000);
            }
            assert_eq!(full(shortened), full(short), "{family}: only the run lengths differ");
        }
        assert!(faithful.caveat.is_none() && fast.caveat.is_some());
    }

    #[test]
    fn unknown_keys_and_names_are_named() {
        let mut text = BUILTIN[2].1.to_owned();
        text = text.replacen("[collect.point.sac]", "[collect.point.sac]\nbatchsize = 3", 1);
        let e = format!("{:#}", Profile::parse(&text, "x.toml").unwrap_err());
        assert!(e.contains("x.toml") && e.contains("batchsize"), "{e}");
        let bad = BUILTIN[2].1.replacen("eval_frequency = 40", "eval_frequency = 0", 1);
        let e = format!("{:#}", Profile::parse(&bad, "y.toml").unwrap_err());
        assert!(e.contains("y.toml") && e.contains("collect.point: `schedule.eval_frequency` = 0"), "{e}");
        // The paper profile has no [train.*] tables (it is the reference), so they can be added.
        let bad = format!("{}\n[train.point]\nmeta_bach = 3\n", BUILTIN[0].1);
        let e = format!("{:#}", Profile::parse(&bad, "z.toml").unwrap_err());
        assert!(e.contains("z.toml") && e.contains("[train.point]") && e.contains("meta_bach"), "{e}");
        let bad = format!("{}\n[train.point.corr]\ntemperature = 0.5\n", BUILTIN[0].1);
        let e = format!("{:#}", Profile::parse(&bad, "v.toml").unwrap_err());
        assert!(e.contains("`corr`") && e.contains("no method reads it") && e.contains("corro"), "{e}");
        let bad = format!("{}\n[train.point.corro]\ntemprature = 0.5\n", BUILTIN[0].1);
        let e = format!("{:#}", Profile::parse(&bad, "u.toml").unwrap_err());
        assert!(e.contains("`corro`") && e.contains("temprature"), "{e}");
        let bad = format!("{}\n[eval.cartpole]\nnum_evals = 3\n", BUILTIN[0].1);
        let e = format!("{:#}", Profile::parse(&bad, "w.toml").unwrap_err());
        assert!(e.contains("eval.cartpole"), "{e}");
        let bad = format!("{}\n[figures]\ntsne_contexts_per_task = 0\n", BUILTIN[0].1);
        let e = format!("{:#}", Profile::parse(&bad, "v.toml").unwrap_err());
        assert!(e.contains("v.toml") && e.contains("tsne_contexts_per_task"), "{e}");
        let bad = format!("{}\n[train.point.corro]\ntemperature = 0.0\n", BUILTIN[0].1);
        let e = format!("{:#}", Profile::parse(&bad, "u.toml").unwrap_err());
        assert!(
            e.contains("u.toml") && e.contains("`corro.temperature` = 0: must be a finite number > 0"),
            "{e}"
        );
        let bad = BUILTIN[2].1.replacen("actor_lr = 1e-4", "actor_lr = nan", 1);
        let e = format!("{:#}", Profile::parse(&bad, "t.toml").unwrap_err());
        assert!(e.contains("t.toml") && e.contains("collect.point: `sac.actor_lr` = NaN"), "{e}");
        assert_eq!(Profile::load("paper").unwrap().figures, FigureProfile::default());
        let e = format!("{:#}", Profile::load("fastest").unwrap_err());
        assert!(e.contains("fastest") && e.contains("paper"), "{e}");
    }
}
