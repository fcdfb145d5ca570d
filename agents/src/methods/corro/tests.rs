//! CORRO's pre-training on a constructed two-task problem: the stages lower their losses, the
//! encoder tells the tasks apart, the runs are deterministic, and meta-training leaves φ frozen.
#![allow(clippy::disallowed_methods)] // hand-computed references and inputs, compared within a tolerance

use super::*;
use crate::backbone::MetaLearner;
use crate::backbone::pretrain::testing::{self, DirSaves};
use crate::protocol::MetaPolicy;
use omrl_sim::seeding::stream;

/// Two tasks with the same dynamics whose rewards differ: +1 and −1 around the state's x.
fn two_tasks(layout: &ContextLayout) -> Vec<TaskBuffer> {
    let mut rng = stream(0, &["corro-test-data"]);
    [1.0f32, -1.0]
        .iter()
        .map(|&sign| {
            let mut b = TaskBuffer::new(layout.obs_dim, layout.action_dim);
            for k in 0..200 {
                let s: Vec<f32> = (0..layout.obs_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
                let a: Vec<f32> = (0..layout.action_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
                let next: Vec<f32> = s.iter().zip(&a).map(|(x, u)| x + 0.1 * u).collect();
                b.push(&s, &a, sign + 0.1 * next[0], &next, k % 20 == 19);
            }
            b
        })
        .collect()
}

fn config(negatives: CorroNegatives) -> MetaConfig {
    let spec = if negatives == CorroNegatives::Generative { SPEC } else { REWARD_RANDOMIZE };
    let mut c = spec.configured(&MetaConfig::reference("point-robot").unwrap()).unwrap();
    c.meta_batch = 2;
    c.batch_size = 8;
    c.embedding_batch_size = 32;
    c.latent_size = 4;
    c.net_size = 16;
    c.encoder_size = 32;
    c.hidden_layers = 2;
    c.edit(|o: &mut CorroConfig| {
        (o.encoder_steps, o.queries, o.negatives_per_query) = (300, 16, 4);
        (o.cvae_steps, o.cvae_batch, o.cvae_hidden, o.cvae_latent) = (300, 32, 16, 2);
    });
    c
}

fn layout() -> ContextLayout {
    ContextLayout { obs_dim: 2, action_dim: 2, with_next_obs: true }
}

/// The rows of a task's first `n` transitions as a context.
fn context(b: &TaskBuffer, n: usize) -> Vec<f32> {
    let mut out = Vec::new();
    b.context_rows(&(0..n).collect::<Vec<_>>(), &layout(), &mut out);
    out
}

fn pretrained(negatives: CorroNegatives, seed: u64) -> (MetaLearner, Vec<PretrainStage>) {
    pretrained_with(config(negatives), seed)
}

fn pretrained_with(cfg: MetaConfig, seed: u64) -> (MetaLearner, Vec<PretrainStage>) {
    let (learner, stages) = pretrain_from(&cfg, seed, None, None);
    (learner, stages.unwrap())
}

/// A fresh learner of `cfg` pre-trained with `seed` from the save `resumed`, saving to `saves`;
/// the stages, or the error that stopped it.
fn pretrain_from(
    cfg: &MetaConfig,
    seed: u64,
    saves: Option<&mut DirSaves>,
    resumed: Option<(crate::backbone::PretrainState, std::path::PathBuf)>,
) -> (MetaLearner, Result<Vec<PretrainStage>, PretrainError>) {
    let negatives = cfg.section::<CorroConfig>().negatives;
    let spec = if negatives == CorroNegatives::Generative { &SPEC } else { &REWARD_RANDOMIZE };
    let cfg = spec.configured(cfg).unwrap();
    let mut learner = MetaLearner::new(spec, &cfg, layout(), &mut stream(seed, &["init"]));
    let resumes = resumed.is_some();
    let (result, reports) =
        testing::pretrain(&mut learner, &two_tasks(&layout()), &mut stream(seed, &["pretrain"]), saves, resumed);
    assert!(reports.iter().all(|&(_, done, total)| done >= 1 && done <= total));
    if let (Ok(stages), false) = (&result, resumes) {
        let expected_calls: usize = stages.iter().map(|s| s.steps).sum();
        assert_eq!(reports.len(), expected_calls, "one progress call per step");
    }
    (learner, result)
}

#[test]
fn pretraining_lowers_both_losses_and_separates_the_tasks() {
    for negatives in [CorroNegatives::Generative, CorroNegatives::RewardRandomize] {
        let (learner, stages) = pretrained(negatives, 3);
        let names: Vec<&str> = stages.iter().map(|s| s.name.as_str()).collect();
        let expected: &[&str] =
            if negatives == CorroNegatives::Generative { &["cvae", "infonce"] } else { &["infonce"] };
        assert_eq!(names, expected);
        for s in &stages {
            assert!(
                s.last_loss < s.first_loss,
                "{negatives:?} {}: {} → {}",
                s.name,
                s.first_loss,
                s.last_loss
            );
        }
        let policy = learner.eval_policy();
        let data = two_tasks(&layout());
        let z = |b: &TaskBuffer| policy.infer(&context(b, 40), &mut stream(0, &["z"]));
        let (za, zb) = (z(&data[0]), z(&data[1]));
        let gap: f32 = za.iter().zip(&zb).map(|(a, b)| (a - b).powi(2)).sum::<f32>().sqrt();
        assert!(gap > 0.5, "{negatives:?}: task means only {gap} apart ({za:?} vs {zb:?})");
        // A mean of unit vectors lies in the unit ball.
        assert!(za.iter().map(|v| v * v).sum::<f32>() <= 1.0 + 1e-5);
        // The logged scale agrees: tasks far apart, a task's two z's close.
        let m = &stages.last().unwrap().measures;
        assert!(
            m["z_task_distance"] > 0.5 && m["z_within_task_distance"] < 0.2 * m["z_task_distance"],
            "{m:?}"
        );
        if negatives == CorroNegatives::RewardRandomize {
            // r + N(0, 0.5²) with s' kept: E|r_neg − r_q| = 0.5·√(2/π) ≈ 0.40.
            assert!((m["negative_reward_gap"] - 0.399).abs() < 0.05, "{m:?}");
            assert_eq!(m["negative_next_obs_gap"], 0.0);
            assert!(m["negative_reward_spread"] > 0.2, "{m:?}");
        }
    }
}

#[test]
fn negative_gaps_of_hand_made_rows() {
    // Rows [s, a, r, s'] with one obs and one action dim; two queries, two negatives each.
    let layout = ContextLayout { obs_dim: 1, action_dim: 1, with_next_obs: true };
    let queries = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0, 2.0];
    let negatives = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 3.0, 4.0, 0.0, 0.0, -1.0, 2.0, 0.0, 0.0, -1.0, 2.0];
    let g = NegativeGaps::of(&queries, &negatives, &layout, 2);
    // Gaps: (0, 0), (2, 4), (0, 0), (0, 0); reward spreads: 1 and 0.
    assert_eq!(g, NegativeGaps { reward: 0.5, next_obs: 1.0, reward_spread: 0.5 });
}

#[test]
fn pretraining_is_deterministic_in_the_seed() {
    let z = |seed| {
        let (learner, stages) = pretrained(CorroNegatives::Generative, seed);
        let ctx = context(&two_tasks(&layout())[0], 10);
        (learner.eval_policy().infer(&ctx, &mut stream(0, &["z"])), stages)
    };
    assert_eq!(z(5), z(5));
    assert_ne!(z(5).0, z(6).0);
}

#[test]
fn meta_training_keeps_the_encoder_frozen() {
    let (mut learner, _) = pretrained(CorroNegatives::RewardRandomize, 1);
    let data = two_tasks(&layout());
    let ctx = context(&data[1], 10);
    let before = learner.eval_policy().infer(&ctx, &mut stream(0, &["z"]));
    for s in 0..3u64 {
        let stats = learner.train_step(&data, &mut stream(1, &["step", &s.to_string()]), true).unwrap();
        assert!(stats.qf_loss.is_finite() && stats.method_losses.0.is_empty());
    }
    assert_eq!(learner.eval_policy().infer(&ctx, &mut stream(0, &["z"])), before);
}

#[test]
fn attention_pooling_trains_its_score_layer_by_the_critic_loss_only() {
    let mut cfg = config(CorroNegatives::RewardRandomize);
    cfg.edit(|o: &mut CorroConfig| o.attention = true);
    let (mut learner, _) = pretrained_with(cfg, 1);
    let (plain, _) = pretrained(CorroNegatives::RewardRandomize, 1);
    let data = two_tasks(&layout());
    let ctx = context(&data[1], 10);
    let z = |l: &MetaLearner| l.eval_policy().infer(&ctx, &mut stream(0, &["z"]));
    let (before, mean) = (z(&learner), z(&plain));
    // The same frozen encoder (the score layer is drawn after it); the pooling differs.
    assert!(before.iter().zip(&mean).all(|(a, b)| (a - b).abs() < 0.05), "{before:?} vs {mean:?}");
    assert_ne!(before, mean);
    for s in 0..3u64 {
        learner.train_step(&data, &mut stream(1, &["step", &s.to_string()]), true).unwrap();
    }
    assert_ne!(z(&learner), before, "the Bellman gradient moved the score layer");
}

#[test]
fn a_stopped_pretraining_resumes_to_the_same_bits() {
    let z = |learner: &MetaLearner| {
        let ctx = context(&two_tasks(&layout())[0], 10);
        learner.eval_policy().infer(&ctx, &mut stream(0, &["z"]))
    };
    // Stopped in the CVAE stage (question 100 of its 300 steps), in InfoNCE (question 450:
    // 300 CVAE steps, then 150), and with reward-noise negatives (InfoNCE only).
    for (negatives, stop_at, stage, done) in [
        (CorroNegatives::Generative, 100, "cvae", 100),
        (CorroNegatives::Generative, 450, "infonce", 150),
        (CorroNegatives::RewardRandomize, 120, "infonce", 120),
    ] {
        let (whole, stages) = pretrained(negatives, 7);
        let dir = tempfile::tempdir().unwrap();
        let mut saves = DirSaves::new(dir.path(), Some(stop_at));
        let (_, stopped) = pretrain_from(&config(negatives), 7, Some(&mut saves), None);
        match stopped {
            Err(PretrainError::Interrupted { stage: s, done: d }) => assert_eq!((s.as_str(), d), (stage, done)),
            other => panic!("{negatives:?}: {other:?}"),
        }
        let (state, _) = saves.last();
        assert_eq!((state.stage.as_str(), state.done, state.losses.len()), (stage, done, done));
        let mut again = DirSaves::new(dir.path(), None);
        let (resumed, resumed_stages) = pretrain_from(&config(negatives), 7, Some(&mut again), Some(saves.last()));
        assert_eq!(resumed_stages.unwrap(), stages, "{negatives:?} stopped in {stage}");
        assert_eq!(z(&resumed), z(&whole), "{negatives:?} stopped in {stage}");
    }
}
