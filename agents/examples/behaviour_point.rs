//! One behaviour run on Point-Robot: returns per checkpoint and wall time.
//!
//! `cargo run --release -p omrl-agents --example behaviour_point -- [paper|fast|ci] [task] [seed]
//! [hidden_dim] [batch_size]` (the last two override the named config).

use std::ops::ControlFlow;
use std::time::Instant;

use omrl_agents::sac::{BehaviourConfig, SacConfig, ScheduleConfig, train_behaviour};
use omrl_sim::point_robot::PointRobot;

fn main() {
    omrl_agents::alloc::retain_freed_memory();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut sac = match args.first().map(String::as_str).unwrap_or("fast") {
        "paper" => SacConfig::paper(),
        "fast" => SacConfig::fast(),
        "ci" => SacConfig::ci(),
        other => panic!("unknown config `{other}` (paper, fast, ci)"),
    };
    let task = args.get(1).map_or(0, |s| s.parse().expect("task is a number"));
    let seed = args.get(2).map_or(0, |s| s.parse().expect("seed is a number"));
    if let Some(h) = args.get(3) {
        sac.hidden_dim = h.parse().expect("hidden_dim is a number");
    }
    if let Some(b) = args.get(4) {
        sac.batch_size = b.parse().expect("batch_size is a number");
    }
    let cfg = BehaviourConfig { sac, schedule: ScheduleConfig::paper_point() };
    let start = Instant::now();
    let run = train_behaviour(&PointRobot::dense(), task, &cfg, seed, &mut |_| ControlFlow::Continue(()))
        .expect("nothing stops the run");
    let wall = start.elapsed().as_secs_f64();
    println!("label  step  deterministic  stochastic(mean of {})", cfg.schedule.num_eval_sample_episodes);
    for c in &run.checkpoints {
        println!(
            "{:5} {:5} {:14.3} {:11.3}",
            c.label,
            c.step,
            c.mean_deterministic_return(),
            c.mean_stochastic_return()
        );
    }
    println!(
        "hidden {} batch {}, task {task}, seed {seed}: {wall:.1} s",
        cfg.sac.hidden_dim, cfg.sac.batch_size
    );
}
