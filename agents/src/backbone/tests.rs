//! Cross-module checks of the learner with CSRO plugged in: determinism, exact resume, thread
//! independence and that each switch of docs/backbone.md §3.3 does what it says.
#![allow(clippy::disallowed_methods)] // hand-computed references and inputs, compared within a tolerance

use super::*;
use crate::methods::borel::BorelConfig;
use crate::methods::corro::CorroConfig;
use crate::methods::csro::{self, CsroConfig};
use crate::nn::host;
use crate::protocol::MetaPolicy;
use omrl_sim::seeding::stream;
use rand::Rng;

fn tiny(family: &str) -> MetaConfig {
    let mut c = MetaConfig::reference(family).unwrap();
    c.meta_batch = 3;
    c.batch_size = 8;
    c.embedding_batch_size = 16;
    c.latent_size = 4;
    c.net_size = 16;
    c.encoder_size = 12;
    c.hidden_layers = 2;
    c
}

/// Five tasks of a 2-D point-like system whose reward depends on the task.
fn data(layout: &ContextLayout) -> Vec<TaskBuffer> {
    let mut rng = stream(0, &["csro-test-data"]);
    (0..5)
        .map(|task| {
            let mut b = TaskBuffer::new(layout.obs_dim, layout.action_dim);
            for k in 0..40 {
                let s: Vec<f32> = (0..layout.obs_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
                let a: Vec<f32> = (0..layout.action_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
                let next: Vec<f32> = s.iter().zip(a.iter().cycle()).map(|(x, u)| x + 0.1 * u).collect();
                let r = -(next[0] - task as f32 * 0.2).abs();
                b.push(&s, &a, r, &next, k % 20 == 19);
            }
            b
        })
        .collect()
}

fn layout(cfg: &MetaConfig) -> ContextLayout {
    ContextLayout { obs_dim: 2, action_dim: 2, with_next_obs: cfg.use_next_obs_in_context }
}

fn run(cfg: &MetaConfig, steps: u64) -> (MetaLearner, Vec<StepStats>) {
    let l = layout(cfg);
    let buffers = data(&l);
    let mut learner = MetaLearner::new(&csro::SPEC, cfg, l, &mut stream(1, &["init"]));
    let stats = (0..steps)
        .filter_map(|s| learner.train_step(&buffers, &mut stream(1, &["step", &s.to_string()]), true))
        .collect();
    (learner, stats)
}

/// Everything observable about a learner's networks: the policy's actions and z for fixed inputs.
fn fingerprint(learner: &MetaLearner) -> Vec<f32> {
    let policy = learner.eval_policy();
    let width = policy.context_layout().width();
    let ctx: Vec<f32> = (0..3 * width).map(|i| (i as f32 * 0.37).sin()).collect();
    let z = policy.infer(&ctx, &mut stream(0, &["fp-z"]));
    let mut out = z.clone();
    out.extend(policy.act(&[0.3, -0.2], &z, true, &mut stream(0, &["fp"])).iter().map(|&x| x as f32));
    let v = learner.v_target().layers()[0].weight.val();
    out.extend(host(v).into_iter().take(8));
    out
}

#[test]
fn training_is_deterministic_and_finite() {
    for family in ["point-robot", "cheetah-vel", "walker-rand-params"] {
        let cfg = tiny(family);
        let (a, sa) = run(&cfg, 3);
        let (b, sb) = run(&cfg, 3);
        assert_eq!(sa, sb, "{family}");
        assert_eq!(fingerprint(&a), fingerprint(&b));
        for s in &sa {
            assert!(s.qf_loss.is_finite() && s.vf_loss.is_finite() && s.policy_loss.is_finite(), "{s:?}");
            assert_eq!(s.method_losses.get("club_loss").is_some(), cfg.section::<CsroConfig>().use_club);
            assert_eq!(s.dual_critic_loss.is_some(), cfg.brac.use_brac, "{family}");
            assert_eq!(s.div_estimate.is_some(), cfg.brac.use_brac);
        }
    }
}

#[test]
fn brac_moves_alpha_and_point_robot_leaves_it_alone() {
    let (point, _) = run(&tiny("point-robot"), 2);
    assert_eq!(point.alpha_raw(), tiny("point-robot").brac.alpha_init);
    let (cheetah, stats) = run(&tiny("cheetah-vel"), 2);
    let d = stats[1].div_estimate.unwrap().mean;
    assert!(cheetah.alpha_raw() != 50.0 && d.is_finite());
}

#[test]
fn resuming_from_a_checkpoint_gives_the_same_bits() {
    let cfg = tiny("cheetah-vel");
    let (straight, _) = run(&cfg, 4);
    let l = layout(&cfg);
    let buffers = data(&l);
    let mut first = MetaLearner::new(&csro::SPEC, &cfg, l, &mut stream(1, &["init"]));
    for s in 0..2u64 {
        first.train_step(&buffers, &mut stream(1, &["step", &s.to_string()]), false);
    }
    let dir = tempfile::tempdir().unwrap();
    save_learner(&first, dir.path()).unwrap();
    drop(first);
    let mut resumed = load_learner(dir.path(), &csro::SPEC, &cfg).unwrap();
    assert_eq!(resumed.steps(), 2);
    for s in 2..4u64 {
        resumed.train_step(&buffers, &mut stream(1, &["step", &s.to_string()]), false);
    }
    assert_eq!(fingerprint(&resumed), fingerprint(&straight));
    assert_eq!(resumed.alpha_raw(), straight.alpha_raw());
    let mut other = cfg.clone();
    other.discount = 0.5;
    let err = load_learner(dir.path(), &csro::SPEC, &other).unwrap_err().to_string();
    assert!(err.contains("learner.json") && err.contains("different"), "{err}");
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let cfg = tiny("cheetah-vel");
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let a = one.install(|| fingerprint(&run(&cfg, 2).0));
    let b = two.install(|| fingerprint(&run(&cfg, 2).0));
    assert_eq!(a, b);
}

#[test]
fn the_encoder_learns_only_from_its_switches() {
    let mut cfg = tiny("point-robot");
    cfg.edit(|c: &mut CsroConfig| (c.use_club, c.use_dml) = (false, false));
    let encoder_weights = |l: &MetaLearner| {
        let policy = l.eval_policy();
        policy.infer(&[0.1, -0.2, 0.3, 0.4, 0.5, 0.2, -0.1, 0.9, 0.3, -0.4], &mut stream(0, &["z"]))
    };
    let init = MetaLearner::new(&csro::SPEC, &cfg, layout(&cfg), &mut stream(1, &["init"]));
    let (frozen, _) = run(&cfg, 2);
    assert_eq!(encoder_weights(&frozen), encoder_weights(&init), "no encoder loss, no Bellman gradient");
    cfg.allow_backward_z = true;
    let (bellman, _) = run(&cfg, 2);
    assert_ne!(
        encoder_weights(&bellman),
        encoder_weights(&init),
        "allow_backward_z trains φ by the TD error"
    );
}

#[test]
fn every_registered_method_trains_saves_and_resumes() {
    use crate::methods::REGISTRY;
    for spec in REGISTRY {
        let mut cfg = tiny("cheetah-vel");
        cfg.edit(|c: &mut CorroConfig| {
            (c.encoder_steps, c.cvae_steps, c.queries, c.cvae_batch) = (3, 3, 4, 8)
        });
        cfg.edit(|c: &mut BorelConfig| (c.epochs, c.gru_hidden) = (2, 8));
        let cfg = spec.configured(&cfg).unwrap();
        let l = layout(&cfg);
        let buffers = data(&l);
        let fresh = || {
            let mut learner = MetaLearner::new(spec, &cfg, l, &mut stream(1, &["init"]));
            let rng = &mut stream(1, &["pretrain"]);
            super::pretrain::testing::pretrain(&mut learner, &buffers, rng, None, None).0.unwrap();
            learner
        };
        let steps = |learner: &mut MetaLearner, range: std::ops::Range<u64>| {
            for s in range {
                let stats =
                    learner.train_step(&buffers, &mut stream(1, &["step", &s.to_string()]), true).unwrap();
                assert!(
                    stats.qf_loss.is_finite() && stats.policy_loss.is_finite(),
                    "{}: {stats:?}",
                    spec.name
                );
            }
        };
        let mut straight = fresh();
        steps(&mut straight, 0..3);
        let mut first = fresh();
        steps(&mut first, 0..2);
        let dir = tempfile::tempdir().unwrap();
        save_learner(&first, dir.path()).unwrap();
        let mut resumed = load_learner(dir.path(), spec, &cfg).unwrap();
        steps(&mut resumed, 2..3);
        assert_eq!(fingerprint(&resumed), fingerprint(&straight), "{}", spec.name);
        let another = REGISTRY.iter().find(|s| s.name != spec.name).unwrap();
        assert!(load_learner(dir.path(), another, &cfg).is_err(), "{} loaded as {}", spec.name, another.name);
        // Another method's section does not define this method's run; its own does.
        let mut other = cfg.clone();
        other.edit(|c: &mut BorelConfig| c.kl_weight *= 2.0);
        other.edit(|c: &mut CorroConfig| c.temperature *= 2.0);
        let reads_them = spec.sections.iter().any(|s| s.name == "borel" || s.name == "corro");
        assert_eq!(load_learner(dir.path(), spec, &other).is_err(), reads_them, "{}", spec.name);
        // Its stats carry exactly the losses it declares.
        let stats = straight.train_step(&buffers, &mut stream(1, &["stats"]), true).unwrap();
        let keys: Vec<&str> = stats.method_losses.0.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(keys, spec.logs.iter().map(|l| l.key).collect::<Vec<_>>(), "{}", spec.name);
    }
}

#[test]
fn a_checkpoint_of_an_older_omrl_with_every_methods_section_still_loads() {
    // Before method sections were the methods' own, every config carried all four of them.
    let cfg = csro::SPEC.configured(&tiny("point-robot")).unwrap();
    let (learner, _) = run(&cfg, 1);
    let dir = tempfile::tempdir().unwrap();
    save_learner(&learner, dir.path()).unwrap();
    let path = dir.path().join("learner.json");
    let mut state: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let old = &mut state["config"];
    old["corro"] = serde_json::to_value(CorroConfig::default()).unwrap();
    old["borel"] = serde_json::to_value(BorelConfig::default()).unwrap();
    std::fs::write(&path, serde_json::to_string(&state).unwrap()).unwrap();
    let loaded = load_learner(dir.path(), &csro::SPEC, &cfg).unwrap();
    assert_eq!(fingerprint(&loaded), fingerprint(&learner));
    // Its own section still defines it.
    let mut other = cfg.clone();
    other.edit(|c: &mut CsroConfig| c.club_loss_weight += 1.0);
    assert!(load_learner(dir.path(), &csro::SPEC, &other).is_err());
}
