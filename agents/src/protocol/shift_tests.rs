//! The context-shift measures on constructed z's (hand-checked distances, the probe's closed
//! form, the no-shift and swapped-task extremes) and the offline reference's sampling.

use omrl_sim::point_robot::PointRobot;

use super::*;
use crate::protocol::testkit::{CountingPolicy, offline_buffer};
use crate::protocol::{Protocol, evaluate};

fn latents(task: usize, zs: &[[f32; 2]]) -> TaskLatents {
    TaskLatents { task, zs: zs.iter().map(|z| z.to_vec()).collect() }
}

/// A reference whose task t has fit z's `μ_t ± (1, 0)` (mean exactly μ_t) and held-out z's μ_t.
fn reference(means: &[[f32; 2]]) -> OfflineReference {
    let fit =
        means.iter().enumerate().map(|(t, &[a, b])| latents(t, &[[a + 1.0, b], [a - 1.0, b]])).collect();
    let held_out = means.iter().enumerate().map(|(t, &m)| latents(t, &[m, m])).collect();
    OfflineReference { fit, held_out }
}

#[test]
fn the_task_means_themselves_have_no_shift_and_are_all_identified() {
    let r = reference(&[[0.0, 0.0], [3.0, 4.0], [0.0, 8.0]]);
    let s = context_shift(&r, &r.held_out).unwrap();
    assert_eq!((s.distance, s.normalised_distance, s.probe_accuracy), (0.0, Some(0.0), 1.0));
    assert!(s.per_task.iter().all(|t| t.distance == 0.0 && t.probe_accuracy == 1.0));
}

#[test]
fn swapped_tasks_are_one_task_scale_away_and_never_identified() {
    let r = reference(&[[0.0, 0.0], [3.0, 4.0]]);
    let swapped = [latents(0, &[[3.0, 4.0]]), latents(1, &[[0.0, 0.0]])];
    let s = context_shift(&r, &swapped).unwrap();
    assert_eq!((s.distance, s.task_scale, s.normalised_distance), (5.0, 5.0, Some(1.0)));
    assert_eq!(s.probe_accuracy, 0.0);
}

#[test]
fn distances_by_hand() {
    // Pair distances 5, 8 and 5: scale 6. Task 0's z's lie 1 and 3 from μ_0, task 1's on μ_1.
    let r = reference(&[[0.0, 0.0], [3.0, 4.0], [0.0, 8.0]]);
    let s = context_shift(&r, &[latents(0, &[[0.0, 1.0], [0.0, -3.0]]), latents(1, &[[3.0, 4.0]])]).unwrap();
    assert_eq!(s.task_scale, 6.0);
    assert_eq!(
        s.per_task,
        vec![
            TaskShift { task: 0, distance: 2.0, probe_accuracy: 1.0 },
            TaskShift { task: 1, distance: 0.0, probe_accuracy: 1.0 }
        ]
    );
    assert_eq!((s.distance, s.normalised_distance), (1.0, Some(1.0 / 6.0)));
}

#[test]
fn probe_weights_are_the_ridge_closed_form() {
    // One dimension, x = −1 (task 0) and +1 (task 1) twice each: mean 0, std 1, so the features
    // are [x, 1]; XᵀX = diag(4, 4) + λ·n on the weight (λ·n = 0.004); XᵀY = [[−2, 2], [2, 2]].
    let tasks = [
        TaskLatents { task: 0, zs: vec![vec![-1.0], vec![-1.0]] },
        TaskLatents { task: 1, zs: vec![vec![1.0], vec![1.0]] },
    ];
    let p = LinearProbe::fit(&tasks).unwrap();
    let w = 2.0 / (4.0 + RIDGE * 4.0);
    let expected = [-w, w, 0.5, 0.5];
    assert!(p.weights.iter().zip(expected).all(|(a, b)| (a - b).abs() < 1e-12), "{:?}", p.weights);
    assert_eq!((p.predict(&[-0.5]), p.predict(&[0.7]), p.predict(&[0.0])), (0, 1, 0), "ties: the first");
}

#[test]
fn a_collapsed_encoder_has_no_task_scale_and_a_chance_probe() {
    let same = [latents(0, &[[1.0, 1.0]]), latents(1, &[[1.0, 1.0]])];
    let r = OfflineReference { fit: same.to_vec(), held_out: same.to_vec() };
    let s = context_shift(&r, &same).unwrap();
    assert_eq!((s.task_scale, s.normalised_distance, s.probe_accuracy), (0.0, None, 0.5));
}

#[test]
fn bad_latents_are_named() {
    let r = reference(&[[0.0, 0.0], [3.0, 4.0]]);
    let err = |l: &[TaskLatents]| context_shift(&r, l).unwrap_err().to_string();
    assert!(err(&[latents(7, &[[0.0, 0.0]])]).contains("task 7 has no offline reference"));
    assert!(err(&[TaskLatents { task: 0, zs: vec![vec![0.0]] }]).contains("1 wide"));
    assert!(err(&[latents(0, &[[f32::NAN, 0.0]])]).contains("non-finite"));
    assert!(err(&[latents(0, &[])]).contains("no z's"));
    assert!(err(&[]).contains("no tasks"));
    let one = OfflineReference { fit: r.fit[..1].to_vec(), held_out: r.held_out[..1].to_vec() };
    assert!(context_shift(&one, &r.held_out).unwrap_err().to_string().contains("two tasks"));
}

#[test]
fn offline_reference_is_seeded_per_sample_and_separates_the_tasks() {
    // CountingPolicy's z is [rows, mean reward]; the buffers' rewards are offset + row, so the
    // tasks' z's lie 100 apart.
    let (a, b) = (offline_buffer(2, 2, 10, 0.0), offline_buffer(2, 2, 10, 100.0));
    let p = CountingPolicy::new(2, 2);
    let cfg = ShiftConfig { fit_per_task: 3, held_out_per_task: 2, context_rows: 5 };
    let draw = |seed| offline_reference(&p, &[(4, &a), (9, &b)], &cfg, seed).unwrap();
    let r = draw(1);
    let one_thread = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    assert_eq!(r, one_thread.install(|| draw(1)));
    assert_ne!(r, draw(2));
    assert_eq!(r.fit.iter().map(|t| (t.task, t.zs.len())).collect::<Vec<_>>(), [(4, 3), (9, 3)]);
    assert_eq!(r.held_out.iter().map(|t| t.zs.len()).collect::<Vec<_>>(), [2, 2]);
    assert!(r.fit.iter().chain(&r.held_out).flat_map(|t| &t.zs).all(|z| z[0] == 5.0));
    let s = context_shift(&r, &r.held_out).unwrap();
    assert_eq!(s.probe_accuracy, 1.0);
    assert!(s.normalised_distance.unwrap() < 0.1, "{s:?}");
    assert_eq!(
        ShiftConfig::for_protocol(&ProtocolConfig::reference("point-robot").unwrap()).context_rows,
        400
    );

    let err = |buffers: &[(usize, &TaskBuffer)], cfg: &ShiftConfig| {
        offline_reference(&p, buffers, cfg, 1).unwrap_err().to_string()
    };
    assert!(err(&[(4, &a)], &cfg).contains("two tasks"));
    assert!(err(&[(4, &a), (9, &b)], &ShiftConfig { fit_per_task: 0, ..cfg }).contains("at least 1"));
    assert!(
        err(&[(4, &a), (9, &TaskBuffer::new(2, 2))], &cfg)
            .contains("task 9: the task's offline buffer is empty")
    );
    assert!(err(&[(4, &a), (9, &offline_buffer(3, 2, 5, 0.0))], &cfg).contains("observation is 3 wide"));
}

#[test]
fn final_latents_are_the_last_reported_zs_of_every_repeat() {
    let cfg = ProtocolConfig::reference("point-robot").unwrap();
    let p = CountingPolicy::new(2, 2);
    let mut r =
        evaluate(&p, &PointRobot::dense(), &[2, 6], Protocol::Np.collector(), &|_| None, &cfg, 3).unwrap();
    let l = final_latents(&r).unwrap();
    assert_eq!(l.iter().map(|t| (t.task, t.zs.len())).collect::<Vec<_>>(), [(2, 2), (6, 2)]);
    assert!(l.iter().flat_map(|t| &t.zs).all(|z| z[0] == 380.0), "Np's reported z: 380 rows");
    r.tasks[1].runs[0].trajectories.last_mut().unwrap().z.clear();
    let e = final_latents(&r).unwrap_err().to_string();
    assert!(e.contains("np result of task 6 records no z"), "{e}");
}
