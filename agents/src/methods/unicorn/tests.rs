//! UNICORN on a constructed two-task problem: each variant's switches, its losses reaching the
//! records, the decoder's inputs and targets, the test-time z of either encoder, and its
//! checkpoint.
#![allow(clippy::disallowed_methods)] // hand-computed references and inputs, compared within a tolerance

use super::*;
use crate::backbone::{MetaLearner, TaskBuffer};
use crate::nn::f32_tensor;
use crate::protocol::MetaPolicy;
use omrl_sim::seeding::stream;
use rand::Rng;

fn layout() -> ContextLayout {
    ContextLayout { obs_dim: 2, action_dim: 2, with_next_obs: true }
}

/// Two tasks with the same dynamics whose rewards differ: +1 and −1 around the state's x.
fn two_tasks() -> Vec<TaskBuffer> {
    let mut rng = stream(0, &["unicorn-test-data"]);
    [1.0f32, -1.0]
        .iter()
        .map(|&sign| {
            let mut b = TaskBuffer::new(2, 2);
            for k in 0..200 {
                let s: Vec<f32> = (0..2).map(|_| rng.random_range(-1.0..1.0)).collect();
                let a: Vec<f32> = (0..2).map(|_| rng.random_range(-1.0..1.0)).collect();
                let next: Vec<f32> = s.iter().zip(&a).map(|(x, u)| x + 0.1 * u).collect();
                b.push(&s, &a, sign + 0.1 * next[0], &next, k % 20 == 19);
            }
            b
        })
        .collect()
}

fn config(spec: &MethodSpec, stochastic: bool) -> MetaConfig {
    let mut c = MetaConfig::reference("point-robot").unwrap();
    (c.meta_batch, c.batch_size, c.embedding_batch_size) = (2, 8, 16);
    (c.latent_size, c.net_size, c.encoder_size, c.hidden_layers) = (3, 16, 16, 2);
    c.edit(|o: &mut UnicornConfig| (o.stochastic, o.decoder_hidden, o.sup_classes) = (stochastic, 8, 2));
    spec.configured(&c).unwrap()
}

fn learner(spec: &'static MethodSpec, stochastic: bool, seed: u64) -> MetaLearner {
    MetaLearner::new(spec, &config(spec, stochastic), layout(), &mut stream(seed, &["init"]))
}

/// The rows of a task's first `n` transitions as a context.
fn context(b: &TaskBuffer, n: usize) -> Vec<f32> {
    let mut out = Vec::new();
    b.context_rows(&(0..n).collect::<Vec<_>>(), &layout(), &mut out);
    out
}

#[test]
fn each_variant_sets_its_objective_and_reads_only_its_section() {
    for (spec, objective) in [(&SPEC, UnicornObjective::SelfSupervised), (&SUP, UnicornObjective::Supervised)]
    {
        let c = spec.configured(&MetaConfig::reference("cheetah-vel").unwrap()).unwrap();
        assert_eq!(c.section::<UnicornConfig>().objective, objective);
        assert!(c.use_next_obs_in_context && !c.allow_backward_z, "{}", spec.name);
        assert_eq!(c.sections.keys().collect::<Vec<_>>(), ["unicorn"]);
        assert!(!spec.pretrains);
    }
    assert!(SUP.description.contains("paper only"));
}

#[test]
fn both_variants_log_their_losses_and_train_every_network() {
    let data = two_tasks();
    for (spec, keys) in [(&SPEC, &["z_loss", "dynamics_loss", "reward_loss"][..]), (&SUP, &["task_loss"][..])]
    {
        for stochastic in [true, false] {
            let mut l = learner(spec, stochastic, 1);
            let dir = tempfile::tempdir().unwrap();
            l.method().save(dir.path()).unwrap();
            let before = std::fs::read(dir.path().join(NETS_FILE)).unwrap();
            for s in 0..3u64 {
                let stats = l.train_step(&data, &mut stream(1, &["step", &s.to_string()]), true).unwrap();
                let logged: Vec<&str> = stats.method_losses.0.iter().map(|(k, _)| k.as_str()).collect();
                assert_eq!(logged, keys, "{} stochastic={stochastic}", spec.name);
                assert!(keys.iter().all(|k| stats.method_losses.get(k).unwrap().is_finite()));
            }
            l.method().save(dir.path()).unwrap();
            assert_ne!(std::fs::read(dir.path().join(NETS_FILE)).unwrap(), before, "{}", spec.name);
        }
    }
}

#[test]
fn the_decoder_reads_z_s_a_and_targets_the_state_change_and_reward() {
    let d = Device::flex();
    let lay = ContextLayout { obs_dim: 1, action_dim: 1, with_next_obs: true };
    let mut rng = stream(0, &["decoder"]);
    let decoder = Decoder {
        dynamics: GaussianHead::new(3, 4, 1, &mut rng, &d),
        reward: GaussianHead::new(3, 4, 1, &mut rng, &d),
    };
    // Two tasks of two rows [s, a, r, s']; z of width 1.
    let ctx = f32_tensor(
        vec![0.5, 1.0, 2.0, 1.5, 0.0, -1.0, 3.0, -0.5, 1.0, 1.0, 4.0, 0.0, 2.0, 0.0, 5.0, 2.5],
        [4, 4],
        &d,
    );
    let z = f32_tensor(vec![0.25, -0.75], [2, 1], &d);
    let (dynamics, reward) = decoder.losses(z, &ctx, &lay);
    let input =
        f32_tensor(vec![0.25, 0.5, 1.0, 0.25, 0.0, -1.0, -0.75, 1.0, 1.0, -0.75, 2.0, 0.0], [4, 3], &d);
    let delta = f32_tensor(vec![1.0, -0.5, -1.0, 0.5], [4, 1], &d);
    let r = f32_tensor(vec![2.0, 3.0, 4.0, 5.0], [4, 1], &d);
    let expect = (decoder.dynamics.loss(input.clone(), delta), decoder.reward.loss(input, r));
    assert_eq!(host(dynamics), host(expect.0));
    assert_eq!(host(reward), host(expect.1));
}

#[test]
fn the_stochastic_encoder_samples_z_and_the_deterministic_one_is_csros() {
    let data = two_tasks();
    let ctx = context(&data[0], 20);
    let z = |l: &MetaLearner, seed: u64| l.eval_policy().infer(&ctx, &mut stream(seed, &["z"]));
    let noisy = learner(&SPEC, true, 2);
    assert!(noisy.method().inference().samples_z());
    assert_eq!(z(&noisy, 0), z(&noisy, 0));
    assert_ne!(z(&noisy, 0), z(&noisy, 1));
    assert!(z(&noisy, 0).iter().all(|v| v.abs() < 1.0));
    assert_eq!(noisy.method().inference().prior(&mut stream(0, &["p"])), vec![0.0; 3]);
    let plain = learner(&SPEC, false, 2);
    assert!(!plain.method().inference().samples_z());
    assert_eq!(z(&plain, 0), z(&plain, 1));
    // The same encoder weights either way: with σ = 1 (log-variance 0) the noise moves z a little.
    let gap: f32 = z(&noisy, 0).iter().zip(z(&plain, 0)).map(|(a, b)| (a - b).abs()).sum();
    assert!(gap > 0.0 && gap < 1.5, "{gap}");
}

#[test]
fn a_checkpoint_restores_every_network() {
    let data = two_tasks();
    let ctx = context(&data[1], 10);
    for spec in [&SPEC, &SUP] {
        let mut trained = learner(spec, true, 3);
        trained.train_step(&data, &mut stream(1, &["step"]), false);
        let dir = tempfile::tempdir().unwrap();
        trained.method().save(dir.path()).unwrap();
        let cfg = config(spec, true);
        let mut fresh = build(&cfg, &layout(), &mut stream(4, &["init"]), &Device::flex().autodiff());
        fresh.load(dir.path()).unwrap();
        let infer = |m: &dyn Method| m.inference().infer(&ctx, &mut stream(0, &["z"]));
        assert_eq!(infer(fresh.as_ref()), infer(trained.method()), "{}", spec.name);
    }
}
