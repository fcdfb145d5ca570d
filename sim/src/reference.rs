//! What the reference sets per family beyond the environment itself: which behaviour-data
//! schedule it collects with, the meta-test budget, IDAQ's test-time values and the
//! meta-training config (the authors' `configs/<env>.json`). Each family states its own
//! [`FamilyReference`] next to its env, and the learning crate reads it from there, so no code
//! outside a family's module decides anything by the family's name.

/// The reference's two behaviour-data schedules (`train_point.yaml` for Point-Robot and its
/// variants, `train.yaml` for every MuJoCo family); profiles group their collection settings
/// the same way.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FamilyGroup {
    /// Point-Robot and its sparse variants.
    Point,
    /// Every locomotion family.
    Locomotion,
}

impl FamilyGroup {
    /// The group's name in profiles (`[collect.point]`, `[train.locomotion]`, …).
    pub fn name(self) -> &'static str {
        match self {
            Self::Point => "point",
            Self::Locomotion => "locomotion",
        }
    }
}

/// The reference's meta-test budget on a family.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EvalBudget {
    /// Reported transitions per evaluation run (`num_steps_per_eval`).
    pub num_steps_per_eval: usize,
    /// Trajectories before z is re-inferred (`num_exp_traj_eval`).
    pub num_exp_traj_eval: usize,
    /// Step limit of a trajectory (`max_path_length`).
    pub max_path_length: usize,
}

/// IDAQ's test-time values on a family under the CSRO budget.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IdaqReference {
    /// Candidate z's kept per posterior draw (`onlineadapt_max_num_candidates`).
    pub candidates: usize,
    /// Exploration trajectories before the posterior phase.
    pub exploration_trajectories: usize,
}

/// Everything the reference sets per family around the env.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FamilyReference {
    /// The behaviour-data schedule and profile group.
    pub group: FamilyGroup,
    /// The meta-test budget.
    pub eval: EvalBudget,
    /// IDAQ's values.
    pub idaq: IdaqReference,
    /// The meta-training config as TOML overrides of the MuJoCo defaults, applied in order, in a
    /// profile's `[train.*]` form: keys of the backbone and of the methods' sections, as the
    /// authors' per-env JSON lists them.
    pub meta_overrides: &'static [&'static str],
}

/// The budget of the 200-step locomotion families.
pub const LOCOMOTION_EVAL: EvalBudget =
    EvalBudget { num_steps_per_eval: 600, num_exp_traj_eval: 2, max_path_length: 200 };

/// Ant-Goal's budget (`configs/ant-goal.json`): 800 steps, z re-inferred after 2 trajectories
/// of 200, so 4 trajectories (docs/configs.md §5.2).
pub const ANT_GOAL_EVAL: EvalBudget =
    EvalBudget { num_steps_per_eval: 800, num_exp_traj_eval: 2, max_path_length: 200 };

/// IDAQ on the locomotion budgets (600 steps; Ant-Goal's 800 too): K = 5, two exploration
/// trajectories and the final z*.
pub const LOCOMOTION_IDAQ: IdaqReference = IdaqReference { candidates: 5, exploration_trajectories: 2 };
