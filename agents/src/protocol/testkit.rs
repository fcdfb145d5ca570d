//! Test doubles for the protocol tests: a policy whose z records how many context rows it came
//! from, and a 1-D env with a 200-step horizon and optional early termination.

use std::sync::Mutex;

use omrl_sim::{Env, Step};
use rand::{Rng, RngCore};

use super::{BeliefFilter, MetaPolicy};
use crate::backbone::{ContextLayout, TaskBuffer};

/// One `act` call: whether it was deterministic and `z[0]` (the rows z came from, 0 = prior).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ActCall {
    pub deterministic: bool,
    pub z_rows: f32,
}

/// z = `[rows, mean reward of the rows]`; action = `tanh(obs + z[1])` per component, plus
/// uniform noise when stochastic. Records every call. The filtering variant computes the same z
/// step by step through a [`BeliefFilter`] (state `[rows, reward sum]`). The sampling variant
/// draws its z (PEARL-like, [`MetaPolicy::samples_z`]): `z[1]` gets a uniform `[0, 0.001)` draw
/// added, prior included.
pub(super) struct CountingPolicy {
    layout: ContextLayout,
    filtering: bool,
    sampling: bool,
    pub acts: Mutex<Vec<ActCall>>,
    pub infers: Mutex<Vec<usize>>,
}

impl CountingPolicy {
    pub fn new(obs_dim: usize, action_dim: usize) -> Self {
        let layout = ContextLayout { obs_dim, action_dim, with_next_obs: false };
        Self { layout, filtering: false, sampling: false, acts: Mutex::default(), infers: Mutex::default() }
    }

    pub fn sampling(obs_dim: usize, action_dim: usize) -> Self {
        Self { sampling: true, ..Self::new(obs_dim, action_dim) }
    }

    /// The sampling variant's draw (0 for the others).
    fn draw(&self, rng: &mut dyn RngCore) -> f32 {
        if self.sampling { rng.random_range(0.0..0.001) } else { 0.0 }
    }

    pub fn filtering(obs_dim: usize, action_dim: usize) -> Self {
        Self { filtering: true, ..Self::new(obs_dim, action_dim) }
    }

    pub fn acts(&self) -> Vec<ActCall> {
        self.acts.lock().unwrap().clone()
    }

    pub fn infers(&self) -> Vec<usize> {
        self.infers.lock().unwrap().clone()
    }
}

impl MetaPolicy for CountingPolicy {
    fn context_layout(&self) -> ContextLayout {
        self.layout
    }

    fn latent_dim(&self) -> usize {
        2
    }

    fn prior(&self, rng: &mut dyn RngCore) -> Vec<f32> {
        vec![0.0, self.draw(rng)]
    }

    fn infer(&self, context: &[f32], rng: &mut dyn RngCore) -> Vec<f32> {
        let width = self.layout.width();
        let rows = context.len() / width;
        let reward_col = self.layout.obs_dim + self.layout.action_dim;
        let mean = context.chunks_exact(width).map(|r| r[reward_col]).sum::<f32>() / rows as f32;
        self.infers.lock().unwrap().push(rows);
        vec![rows as f32, mean + self.draw(rng)]
    }

    fn samples_z(&self) -> bool {
        self.sampling
    }

    fn belief_filter(&self) -> Option<&dyn BeliefFilter> {
        self.filtering.then_some(self as &dyn BeliefFilter)
    }

    fn act(&self, obs: &[f64], z: &[f32], deterministic: bool, rng: &mut dyn RngCore) -> Vec<f64> {
        self.acts.lock().unwrap().push(ActCall { deterministic, z_rows: z[0] });
        (0..self.layout.action_dim)
            .map(|i| {
                let noise = if deterministic { 0.0 } else { rng.random_range(-0.1..0.1) };
                (omrl_kernels::math::tanh(obs[i % obs.len()] + f64::from(z[1])) + noise).clamp(-1.0, 1.0)
            })
            .collect()
    }
}

impl BeliefFilter for CountingPolicy {
    fn initial(&self) -> Vec<f32> {
        vec![0.0, 0.0]
    }

    fn update(&self, state: &mut Vec<f32>, row: &[f32]) {
        state[0] += 1.0;
        state[1] += row[self.layout.obs_dim + self.layout.action_dim];
    }

    fn z(&self, state: &[f32]) -> Vec<f32> {
        vec![state[0], if state[0] > 0.0 { state[1] / state[0] } else { 0.0 }]
    }
}

/// A point on a line moving towards 1 by `0.01·a` per step; horizon 200; terminates on step
/// `terminate_at` if set. The start is drawn from the reset RNG.
#[derive(Debug, Clone)]
pub(super) struct LineEnv {
    terminate_at: Option<usize>,
    x: f64,
    t: usize,
}

impl LineEnv {
    pub fn new(terminate_at: Option<usize>) -> Self {
        Self { terminate_at, x: 0.0, t: 0 }
    }
}

impl Env for LineEnv {
    fn obs_dim(&self) -> usize {
        1
    }
    fn action_dim(&self) -> usize {
        1
    }
    fn horizon(&self) -> usize {
        200
    }
    fn reset(&mut self, rng: &mut dyn RngCore) -> Vec<f64> {
        self.x = rng.random_range(-0.1..0.1);
        self.t = 0;
        vec![self.x]
    }
    fn step(&mut self, action: &[f64]) -> Step {
        self.x += 0.01 * action[0].clamp(-1.0, 1.0);
        self.t += 1;
        Step {
            obs: vec![self.x],
            reward: -(self.x - 1.0).abs(),
            dense_reward: None,
            terminated: self.terminate_at == Some(self.t),
            truncated: self.t >= 200,
        }
    }
    fn clone_box(&self) -> Box<dyn Env> {
        Box::new(self.clone())
    }
}

/// A buffer of `n` transitions of width (`obs_dim`, `action_dim`) whose rewards are
/// `offset + row`.
pub(super) fn offline_buffer(obs_dim: usize, action_dim: usize, n: usize, offset: f32) -> TaskBuffer {
    let mut b = TaskBuffer::new(obs_dim, action_dim);
    for k in 0..n {
        let x = k as f32 * 0.01;
        b.push(&vec![x; obs_dim], &vec![0.5; action_dim], offset + k as f32, &vec![x + 0.01; obs_dim], false);
    }
    b
}
