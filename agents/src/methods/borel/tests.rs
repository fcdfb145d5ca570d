//! BOReL on constructed problems: the sequences, the GRU and KL against hand formulas, the
//! training beliefs against the test-time filter, pre-training that learns the task from one
//! reward, determinism, and a frozen VAE during meta-training.
#![allow(clippy::disallowed_methods)] // hand-computed references and inputs, compared within a tolerance

use burn::tensor::{Tensor, TensorData};

use super::vae::{GruCell, gaussian_kl};
use super::*;
use crate::backbone::MetaLearner;
use crate::backbone::pretrain::testing::{self, DirSaves};
use crate::protocol::MetaPolicy;
use omrl_sim::seeding::stream;
use rand::Rng;

fn layout() -> ContextLayout {
    ContextLayout { obs_dim: 2, action_dim: 2, with_next_obs: true }
}

/// Two tasks with the same dynamics whose rewards are +1 and −1 (plus a little of the state),
/// in 10-step trajectories of alternating collection groups 0, 0, 1, 1, ….
fn two_tasks() -> Vec<TaskBuffer> {
    let mut rng = stream(0, &["borel-test-data"]);
    [1.0f32, -1.0]
        .iter()
        .map(|&sign| {
            let mut b = TaskBuffer::new(2, 2);
            for k in 0..160 {
                if k % 10 == 0 {
                    b.begin_episode((k / 20) as u32);
                }
                let s: Vec<f32> = (0..2).map(|_| rng.random_range(-1.0..1.0)).collect();
                let a: Vec<f32> = (0..2).map(|_| rng.random_range(-1.0..1.0)).collect();
                let next: Vec<f32> = s.iter().zip(&a).map(|(x, u)| x + 0.1 * u).collect();
                b.push(&s, &a, sign + 0.1 * next[0], &next, k % 10 == 9);
            }
            b
        })
        .collect()
}

fn config() -> MetaConfig {
    let mut c = SPEC.configured(&MetaConfig::reference("point-robot").unwrap()).unwrap();
    c.meta_batch = 2;
    c.batch_size = 8;
    c.net_size = 16;
    c.hidden_layers = 2;
    c.edit(|b: &mut BorelConfig| {
        (b.gru_hidden, b.epochs, b.lr) = (16, 100, 3e-3);
        (b.sequences_per_batch, b.tasks_per_batch) = (4, 2);
    });
    c
}

fn pretrained(seed: u64) -> (MetaLearner, Vec<PretrainStage>) {
    let (learner, stages) = pretrain_from(seed, None, None);
    (learner, stages.unwrap())
}

/// A fresh learner pre-trained with `seed` from the save `resumed`, saving to `saves`; the
/// stages, or the error that stopped it.
fn pretrain_from(
    seed: u64,
    saves: Option<&mut DirSaves>,
    resumed: Option<(crate::backbone::PretrainState, std::path::PathBuf)>,
) -> (MetaLearner, Result<Vec<PretrainStage>, PretrainError>) {
    let mut learner = MetaLearner::new(&SPEC, &config(), layout(), &mut stream(seed, &["init"]));
    let resumes = resumed.is_some();
    let (result, reports) =
        testing::pretrain(&mut learner, &two_tasks(), &mut stream(seed, &["pretrain"]), saves, resumed);
    assert!(reports.iter().all(|(stage, done, total)| stage == "vae" && *done >= 1 && done <= total));
    if let (Ok(stages), false) = (&result, resumes) {
        assert_eq!(reports.len(), stages[0].steps, "one progress call per step");
    }
    (learner, result)
}

#[test]
fn sequences_join_consecutive_trajectories_of_one_group() {
    let mut b = TaskBuffer::new(1, 1);
    for (group, len) in [(7, 2), (7, 3), (7, 1), (9, 2)] {
        b.begin_episode(group);
        for _ in 0..len {
            b.push(&[0.0], &[0.0], 0.0, &[0.0], false);
        }
    }
    assert_eq!(sequences(&b, 2), vec![vec![0, 1, 2, 3, 4], vec![5], vec![6, 7]]);
    assert_eq!(sequences(&b, 1).len(), 4);
    assert_eq!(sequences(&two_tasks()[0], 2).len(), 8, "16 trajectories in pairs");
}

#[test]
fn gru_step_follows_pytorchs_equations() {
    let dev = Device::flex();
    let cell = GruCell::new(3, 2, &mut stream(1, &["gru"]), &dev);
    let (x, h) = ([0.3f32, -0.7, 1.1], [0.5f32, -0.2]);
    let got = host(cell.step(
        Tensor::from_data(TensorData::new(x.to_vec(), [1, 3]), &dev),
        Tensor::from_data(TensorData::new(h.to_vec(), [1, 2]), &dev),
    ));
    let (wi, wh) = (host(cell.input.weight.val()), host(cell.hidden.weight.val()));
    // Weights are [in, 3H]; biases are zero at init.
    let gi = |j: usize| (0..3).map(|i| f64::from(x[i] * wi[i * 6 + j])).sum::<f64>();
    let gh = |j: usize| (0..2).map(|i| f64::from(h[i] * wh[i * 6 + j])).sum::<f64>();
    let sig = |v: f64| 1.0 / (1.0 + (-v).exp());
    for k in 0..2 {
        let r = sig(gi(k) + gh(k));
        let z = sig(gi(2 + k) + gh(2 + k));
        let n = (gi(4 + k) + r * gh(4 + k)).tanh();
        let expected = (1.0 - z) * n + z * f64::from(h[k]);
        assert!((f64::from(got[k]) - expected).abs() < 1e-6, "unit {k}: {} vs {expected}", got[k]);
    }
}

#[test]
fn kl_matches_the_closed_form_by_hand() {
    let dev = Device::flex();
    let t = |v: [f32; 2]| Tensor::<3>::from_data(TensorData::new(v.to_vec(), [1, 1, 2]), &dev);
    // KL(N(1, 1) ‖ N(0, 1)) = ½ per dim; KL(N(0, 4) ‖ N(0, 1)) = ½(4 − 1 − ln 4).
    let kl = host(gaussian_kl(t([1.0, 0.0]), t([0.0, 4f32.ln()]), t([0.0, 0.0]), t([0.0, 0.0])));
    let expected = 0.5 + 0.5 * (3.0 - 4f64.ln());
    assert!((f64::from(kl[0]) - expected).abs() < 1e-6, "{kl:?}");
    // Against a non-standard prior: KL(N(0, 1) ‖ N(1, e²)) = ½(2 + (1 + 1)/e² − 1).
    let kl = host(gaussian_kl(t([0.0, 0.0]), t([0.0, 0.0]), t([1.0, 0.0]), t([2.0, 0.0])));
    let expected = 0.5 * (2.0 + 2.0 / 2f64.exp() - 1.0) + 0.0;
    assert!((f64::from(kl[0]) - expected).abs() < 1e-6, "{kl:?}");
}

#[test]
fn training_beliefs_are_the_test_time_filter_over_the_sequence() {
    let (mut learner, _) = pretrained(5);
    let train = two_tasks();
    let seqs = sequences(&train[1], 2);
    let policy = learner.eval_policy();
    let filter = policy.belief_filter().expect("BOReL filters");
    let rows: Vec<usize> = seqs[3].clone();
    let Representation::Transition(beliefs) = learner.method_mut().representation() else {
        panic!("BOReL's z is per transition")
    };
    let (before, after) = beliefs.beliefs(&train, &[1], &rows);
    let w = 10;
    let mut state = filter.initial();
    assert_eq!(&before[..w], filter.z(&state).as_slice(), "a sequence starts from the prior");
    assert_eq!(policy.prior(&mut stream(0, &["p"])), filter.z(&state));
    let mut context = Vec::new();
    for (p, &i) in rows.iter().enumerate() {
        let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-4);
        assert!(close(&before[p * w..(p + 1) * w], &filter.z(&state)), "row {p} before");
        train[1].context_rows(&[i], &layout(), &mut context);
        filter.update(&mut state, &context[context.len() - layout().width()..]);
        assert!(close(&after[p * w..(p + 1) * w], &filter.z(&state)), "row {p} after");
    }
    let inferred = policy.infer(&context, &mut stream(0, &["i"]));
    assert_eq!(inferred, filter.z(&state), "infer = the filter over the context");
}

#[test]
fn pretraining_learns_the_task_from_its_rewards() {
    let (learner, stages) = pretrained(3);
    let s = &stages[0];
    // 100 epochs × 2 chunks of 4 of the 8 sequences × 1 group of 2 tasks.
    assert_eq!(s.steps, 100 * 2);
    assert!(s.last_loss < 0.3 * s.first_loss, "ELBO {} → {}", s.first_loss, s.last_loss);
    // After one transition of each task the belief means differ, the same across its rows.
    let policy = learner.eval_policy();
    let train = two_tasks();
    let mean_after_one = |task: usize| {
        let mut row = Vec::new();
        train[task].context_rows(&[0], &layout(), &mut row);
        policy.infer(&row, &mut stream(0, &["i"]))[..5].to_vec()
    };
    let (a, b) = (mean_after_one(0), mean_after_one(1));
    let gap: f32 = a.iter().zip(&b).map(|(x, y)| (x - y).powi(2)).sum::<f32>().sqrt();
    assert!(gap > 0.5, "beliefs after one +1 / −1 reward: {a:?} vs {b:?}");
}

#[test]
fn pretraining_is_deterministic_in_the_seed() {
    let (_, a) = pretrained(9);
    let (_, b) = pretrained(9);
    assert_eq!(a, b);
}

#[test]
fn meta_training_leaves_the_vae_frozen_and_sees_ten_wide_hyper_states() {
    let (mut learner, _) = pretrained(4);
    let train = two_tasks();
    assert_eq!(learner.model().v.input_dim(), 2 + 10, "V on [s, μ, log σ²]");
    let before = learner.eval_policy().infer(&[0.1, 0.2, 0.3, 0.4, 1.0, 0.1, 0.2], &mut stream(0, &["i"]));
    let mut rng = stream(4, &["train"]);
    for _ in 0..3 {
        let stats = learner.train_step(&train, &mut rng, true).expect("stats");
        assert!(stats.qf_loss.is_finite() && stats.method_losses.0.is_empty());
        assert_eq!(stats.z_mean_train.len(), 10);
    }
    let after = learner.eval_policy().infer(&[0.1, 0.2, 0.3, 0.4, 1.0, 0.1, 0.2], &mut stream(0, &["i"]));
    assert_eq!(before, after, "no gradient reaches the VAE");
}

#[test]
fn a_stopped_pretraining_resumes_to_the_same_bits() {
    let belief = |learner: &MetaLearner| {
        let mut row = Vec::new();
        two_tasks()[0].context_rows(&[0, 1, 2], &layout(), &mut row);
        learner.eval_policy().infer(&row, &mut stream(0, &["i"]))
    };
    let (whole, stages) = pretrained(11);
    let dir = tempfile::tempdir().unwrap();
    // The save points are the epochs' ends: stopped after epoch 40 of 100.
    let mut saves = DirSaves::new(dir.path(), Some(40));
    match pretrain_from(11, Some(&mut saves), None).1 {
        Err(PretrainError::Interrupted { stage, done }) => assert_eq!((stage.as_str(), done), ("vae", 40)),
        other => panic!("{other:?}"),
    }
    let (state, _) = saves.last();
    assert_eq!((state.done, state.losses.len()), (40, 40 * 2));
    let mut again = DirSaves::new(dir.path(), None);
    let (resumed, resumed_stages) = pretrain_from(11, Some(&mut again), Some(saves.last()));
    assert_eq!(resumed_stages.unwrap(), stages);
    assert_eq!(belief(&resumed), belief(&whole));
}
