//! Point-Robot and its sparse variants (docs/families.md §1.1, docs/methods.md §7, the CSRO paper's
//! appendix on IDAQ's settings A/B/C).
//!
//! Every variant: obs = position `(x, y)`, start `(0, 0)`, the agent acts in `[-1, 1]²` scaled
//! by 0.1, `s' = s + a`, dense reward `r = −‖s' − g‖`, horizon 20, time limit only.

use std::f64::consts::PI;

use omrl_kernels::math;
use rand::RngCore;

use crate::{
    ActionBox, BehaviourMetric, Env, EvalBudget, FamilyGroup, FamilyReference, IdaqReference, Step,
    TaskFamily, TaskParams, TaskSplit,
};

/// Horizon of every Point-Robot variant (the reference config's `max_episode_steps`).
pub const HORIZON: usize = 20;
/// Number of tasks of every variant.
pub const NUM_TASKS: usize = 40;
/// Reward radius of the sparse variants (FOCAL/IDAQ configs' `goal_radius: -0.2`).
pub const SPARSE_RADIUS: f64 = 0.2;
/// Reward radius of IDAQ's setting A.
pub const SETTING_A_RADIUS: f64 = 0.05;

/// How a sparse variant pays inside the goal radius `ρ` (docs/methods.md §7).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SparseMode {
    /// `1 − d/ρ` inside the radius, 0 outside (FOCAL / IDAQ / the CSRO repo's class).
    Linear,
    /// 1 inside the radius, 0 outside (BOReL's `PointRobotSparse`).
    Binary,
}

/// The sparse reward of a variant: radius and payout shape.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SparseReward {
    /// Goal radius `ρ`.
    pub radius: f64,
    /// Payout inside the radius.
    pub mode: SparseMode,
}

impl SparseReward {
    /// The sparse reward at distance `d` from the goal.
    pub fn at_distance(&self, d: f64) -> f64 {
        if d > self.radius {
            0.0
        } else {
            match self.mode {
                SparseMode::Linear => 1.0 - d / self.radius,
                SparseMode::Binary => 1.0,
            }
        }
    }
}

/// A Point-Robot task family: 40 goals, a split, and optionally a sparse reward.
#[derive(Debug, Clone)]
pub struct PointRobot {
    name: String,
    description: String,
    goals: Vec<[f64; 2]>,
    split: TaskSplit,
    sparse: Option<SparseReward>,
}

/// Goals on the unit circle at the given angles.
fn goals_at(angles: impl IntoIterator<Item = f64>) -> Vec<[f64; 2]> {
    angles.into_iter().map(|a| [math::cos(a), math::sin(a)]).collect()
}

/// numpy's `linspace(start, stop, n)` (endpoint included), with its rounding: `start + k·step`.
pub(crate) fn linspace(start: f64, stop: f64, n: usize) -> impl Iterator<Item = f64> {
    let step = (stop - start) / (n - 1) as f64;
    (0..n).map(move |k| if k == n - 1 { stop } else { start + k as f64 * step })
}

impl PointRobot {
    /// The reference goal angles `θ_k = linspace(0, π, 40)[k] = kπ/39` (docs/families.md §1.1).
    fn reference_goals() -> Vec<[f64; 2]> {
        goals_at(linspace(0.0, PI, NUM_TASKS))
    }

    /// `point-robot`: the dense reference family (docs/families.md §1.1).
    pub fn dense() -> Self {
        Self {
            name: "point-robot".into(),
            description: "goal on the upper unit half-circle (reward varies), dense −distance".into(),
            goals: Self::reference_goals(),
            split: TaskSplit::interleaved(NUM_TASKS, 10),
            sparse: None,
        }
    }

    /// `sparse-point-robot`: the reference goals and split with a sparse reward of radius 0.2
    /// (docs/methods.md §7); `mode` picks the FOCAL/IDAQ linear payout or BOReL's binary one.
    pub fn sparse(mode: SparseMode) -> Self {
        let suffix = match mode {
            SparseMode::Linear => "",
            SparseMode::Binary => "-binary",
        };
        Self {
            name: format!("sparse-point-robot{suffix}"),
            description: format!(
                "goal on the upper unit half-circle, sparse reward ({mode:?}) within radius 0.2"
            )
            .to_lowercase(),
            sparse: Some(SparseReward { radius: SPARSE_RADIUS, mode }),
            ..Self::dense()
        }
    }

    /// IDAQ's setting A (paper appendix): the sparse family with the reward radius cut to 0.05,
    /// so no train goal lies within the radius of a test goal.
    pub fn idaq_setting_a() -> Self {
        Self {
            name: "sparse-point-robot-idaq-a".into(),
            description: "sparse point robot, reward radius 0.05 (IDAQ setting A)".into(),
            sparse: Some(SparseReward { radius: SETTING_A_RADIUS, mode: SparseMode::Linear }),
            ..Self::dense()
        }
    }

    /// IDAQ's setting B (paper appendix): the four train goals nearest each test goal removed.
    ///
    /// With the reference's 10 interleaved test goals, the four nearest train goals of all test
    /// goals together are *every* train goal, so the paper's rule cannot be applied to that split
    /// literally. omrl's construction: the reference goals, every other reference test goal as
    /// test (`[2, 10, 18, 26, 34]`), and as train every other goal except the four nearest to any
    /// test goal (15 train goals; tasks in neither half are unused). The nearest train goal is
    /// then 3 steps (chord 0.24 > 0.2) from every test goal.
    pub fn idaq_setting_b() -> Self {
        let test: Vec<usize> = vec![2, 10, 18, 26, 34];
        let near = |t: usize| test.iter().any(|&g| t.abs_diff(g) <= 2);
        let train = (0..NUM_TASKS).filter(|&t| !near(t)).collect();
        Self {
            name: "sparse-point-robot-idaq-b".into(),
            description:
                "sparse point robot, four train goals nearest each test goal removed (IDAQ setting B)".into(),
            split: TaskSplit { train, test },
            ..Self::sparse(SparseMode::Linear)
        }
    }

    /// IDAQ's setting C (paper appendix): out-of-distribution test goals. Tasks 0–29 are train
    /// goals at `linspace(0, 3π/4, 30, endpoint=False)`, tasks 30–39 test goals at
    /// `linspace(3π/4, π, 10)`. (The train goal nearest 3π/4 is 0.08 away from the first test
    /// goal, inside the 0.2 radius, as the paper's literal definition implies.)
    pub fn idaq_setting_c() -> Self {
        let train_angles = (0..30).map(|k| k as f64 * (0.75 * PI) / 30.0);
        let test_angles = linspace(0.75 * PI, PI, 10);
        Self {
            name: "sparse-point-robot-idaq-c".into(),
            description:
                "sparse point robot, train goals in [0, 3π/4), test goals in [3π/4, π] (IDAQ setting C)"
                    .into(),
            goals: goals_at(train_angles.chain(test_angles)),
            split: TaskSplit { train: (0..30).collect(), test: (30..40).collect() },
            ..Self::sparse(SparseMode::Linear)
        }
    }

    /// The goal of task `task`.
    pub fn goal(&self, task: usize) -> [f64; 2] {
        self.goals[task]
    }

    /// The sparse reward, if the family has one.
    pub fn sparse_reward(&self) -> Option<SparseReward> {
        self.sparse
    }

    /// A concrete (non-boxed) env for task `task`, for callers that want static dispatch.
    pub fn env(&self, task: usize) -> PointEnv {
        PointEnv {
            goal: self.goals[task],
            pos: [0.0, 0.0],
            t: 0,
            sparse: self.sparse,
            action_box: ActionBox::uniform(2, -0.1, 0.1),
        }
    }
}

/// The reference's settings for Point-Robot, which its sparse variants and the IDAQ settings
/// share (same dynamics and horizon): 400-step evaluation, K = 20 and 10 exploration
/// trajectories for IDAQ, and `configs/point-robot.json` (no BRAC).
const REFERENCE: FamilyReference = FamilyReference {
    group: FamilyGroup::Point,
    eval: EvalBudget { num_steps_per_eval: 400, num_exp_traj_eval: 1, max_path_length: 20 },
    idaq: IdaqReference { candidates: 20, exploration_trajectories: 10 },
    meta_overrides: &[r#"
embedding_batch_size = 1024
checkpoints = [2200, 5000, 200]
discount = 0.9
reward_scale = 100.0
num_iterations = 65
brac.use_brac = false
csro.club_loss_weight = 25.0
borel.tasks_per_batch = 8
"#],
};

impl TaskFamily for PointRobot {
    fn reference(&self) -> FamilyReference {
        REFERENCE
    }
    /// Distance to the goal after the step, `−r`, for the dense family (a sparse reward does not
    /// determine it).
    fn behaviour_metric(&self) -> Option<BehaviourMetric> {
        self.sparse.is_none().then_some(BehaviourMetric { name: "distance to goal", per_step: |r, _| -r })
    }
    fn name(&self) -> &str {
        &self.name
    }
    fn description(&self) -> &str {
        &self.description
    }
    fn obs_dim(&self) -> usize {
        2
    }
    fn action_dim(&self) -> usize {
        2
    }
    fn horizon(&self) -> usize {
        HORIZON
    }
    fn num_tasks(&self) -> usize {
        NUM_TASKS
    }
    fn task_params(&self, task: usize) -> TaskParams {
        let mut p = TaskParams::new();
        p.insert("goal".into(), self.goals[task].to_vec());
        if let Some(s) = self.sparse {
            p.insert("goal_radius".into(), vec![s.radius]);
        }
        p
    }
    fn split(&self) -> TaskSplit {
        self.split.clone()
    }
    fn is_sparse(&self) -> bool {
        self.sparse.is_some()
    }
    fn make_env(&self, task: usize) -> Box<dyn Env> {
        Box::new(self.env(task))
    }
}

/// One Point-Robot task: a position integrator towards a fixed goal.
#[derive(Debug, Clone)]
pub struct PointEnv {
    goal: [f64; 2],
    pos: [f64; 2],
    t: usize,
    sparse: Option<SparseReward>,
    action_box: ActionBox,
}

impl Env for PointEnv {
    fn obs_dim(&self) -> usize {
        2
    }
    fn action_dim(&self) -> usize {
        2
    }
    fn horizon(&self) -> usize {
        HORIZON
    }
    /// The start is deterministic, `(0, 0)`; `rng` is unused.
    fn reset(&mut self, _rng: &mut dyn RngCore) -> Vec<f64> {
        self.pos = [0.0, 0.0];
        self.t = 0;
        self.pos.to_vec()
    }
    fn step(&mut self, action: &[f64]) -> Step {
        let mut a = [0.0; 2];
        self.action_box.to_env_into(action, &mut a);
        self.pos = [self.pos[0] + a[0], self.pos[1] + a[1]];
        self.t += 1;
        let (dx, dy) = (self.pos[0] - self.goal[0], self.pos[1] - self.goal[1]);
        let d = (dx * dx + dy * dy).sqrt();
        let dense = -d;
        let (reward, dense_reward) = match self.sparse {
            None => (dense, None),
            Some(s) => (s.at_distance(d), Some(dense)),
        };
        Step { obs: self.pos.to_vec(), reward, dense_reward, terminated: false, truncated: self.t >= HORIZON }
    }
    fn clone_box(&self) -> Box<dyn Env> {
        Box::new(self.clone())
    }
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)] // hand-computed references, compared within a tolerance
mod tests {
    use super::*;
    use crate::seeding::stream;

    #[test]
    fn goals_are_on_the_upper_half_circle_at_k_pi_over_39() {
        let f = PointRobot::dense();
        for k in 0..NUM_TASKS {
            let g = f.goal(k);
            let angle = k as f64 * PI / 39.0;
            assert!((g[0] - angle.cos()).abs() < 1e-12 && (g[1] - angle.sin()).abs() < 1e-12, "goal {k}");
            assert!(g[1] >= 0.0);
        }
        assert_eq!(f.goal(0), [1.0, 0.0]);
        assert_eq!(f.goal(39), [PI.cos(), PI.sin()]);
    }

    #[test]
    fn reference_split() {
        let s = PointRobot::dense().split();
        assert_eq!(s.test, (0..10).map(|i| 4 * i + 2).collect::<Vec<_>>());
        assert_eq!(s.train.len(), 30);
    }

    #[test]
    fn dynamics_scale_actions_and_reward_is_negative_distance() {
        let f = PointRobot::dense();
        let mut env = f.env(0);
        let mut rng = stream(0, &["test"]);
        assert_eq!(env.reset(&mut rng), vec![0.0, 0.0]);
        let s = env.step(&[1.0, -0.5]);
        assert!((s.obs[0] - 0.1).abs() < 1e-15 && (s.obs[1] + 0.05).abs() < 1e-15);
        let expect = -((0.1f64 - 1.0).powi(2) + 0.05f64.powi(2)).sqrt();
        assert!((s.reward - expect).abs() < 1e-15);
        assert_eq!(s.dense_reward, None);
        // Actions beyond [-1, 1] are clipped to the 0.1 box.
        let s = env.step(&[5.0, 0.0]);
        assert!((s.obs[0] - 0.2).abs() < 1e-15);
    }

    #[test]
    fn time_limit_truncates_at_twenty() {
        let mut env = PointRobot::dense().env(3);
        env.reset(&mut stream(0, &["t"]));
        for t in 1..=HORIZON {
            let s = env.step(&[0.0, 0.0]);
            assert_eq!(s.truncated, t == HORIZON);
            assert!(!s.terminated);
        }
    }

    #[test]
    fn sparse_rewards_pay_only_inside_the_radius() {
        let lin = SparseReward { radius: 0.2, mode: SparseMode::Linear };
        assert_eq!(lin.at_distance(0.3), 0.0);
        assert!((lin.at_distance(0.1) - 0.5).abs() < 1e-15);
        assert_eq!(lin.at_distance(0.0), 1.0);
        let bin = SparseReward { radius: 0.2, mode: SparseMode::Binary };
        assert_eq!(bin.at_distance(0.19), 1.0);
        assert_eq!(bin.at_distance(0.21), 0.0);

        let f = PointRobot::sparse(SparseMode::Linear);
        let mut env = f.env(0);
        env.reset(&mut stream(0, &["t"]));
        let s = env.step(&[0.0, 0.0]);
        assert_eq!(s.reward, 0.0);
        assert_eq!(s.dense_reward, Some(-1.0));
        // Walk to the goal (1, 0): ten steps of +0.1.
        let mut last = s;
        for _ in 0..9 {
            last = env.step(&[1.0, 0.0]);
        }
        assert!((last.obs[0] - 0.9).abs() < 1e-12);
        assert!((last.reward - 0.5).abs() < 1e-9);
    }

    #[test]
    fn idaq_settings_keep_test_goals_out_of_reach_of_train_goals() {
        let a = PointRobot::idaq_setting_a();
        let b = PointRobot::idaq_setting_b();
        let c = PointRobot::idaq_setting_c();
        for f in [&a, &b, &c] {
            f.split().validate(NUM_TASKS).unwrap();
        }
        assert_eq!(a.sparse_reward().unwrap().radius, 0.05);
        let min_dist = |f: &PointRobot| {
            let s = f.split();
            let mut m = f64::INFINITY;
            for &t in &s.test {
                for &r in &s.train {
                    let (g, h) = (f.goal(t), f.goal(r));
                    m = m.min(((g[0] - h[0]).powi(2) + (g[1] - h[1]).powi(2)).sqrt());
                }
            }
            m
        };
        assert!(min_dist(&a) > a.sparse_reward().unwrap().radius);
        assert!(min_dist(&b) > b.sparse_reward().unwrap().radius);
        assert_eq!(b.split().train.len(), 15);
        let s = c.split();
        for &t in &s.test {
            let g = c.goal(t);
            assert!(g[1].atan2(g[0]) >= 0.75 * PI - 1e-12);
        }
        for &t in &s.train {
            let g = c.goal(t);
            assert!(g[1].atan2(g[0]) < 0.75 * PI);
        }
    }
}
