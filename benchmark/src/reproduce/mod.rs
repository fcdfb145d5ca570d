//! `omrl reproduce SUITE`: the paper's comparison in one command (issue 4). For every dataset
//! the suite's tables need ([`suite`]), collect (or reuse) it, train each of its methods × seed,
//! score every run under every test protocol and measure its context shift, then write the
//! paper's tables with the published numbers beside ours, the full method × protocol matrix of
//! each dataset, the context-shift tables and a t-SNE per method ([`crate::analysis`]). Every
//! step resumes: finished tasks, iterations and evaluations are kept, so an interrupted
//! reproduction continues where it stopped and ends with the same tables.

mod aggregates;
mod scores;
pub mod suite;
mod tables;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

pub use self::scores::{Cell, PROTOCOLS, ReproduceOptions, Scores, cell, protocol_label, within_two_std};
use self::scores::{RunScores, profile_stem};
pub use self::suite::{PaperTable, Row, Study, Suite};
use self::tables::write_outputs;
use crate::analysis::LoadedRun;
use crate::analysis::figure::write_tsne;
use crate::analysis::shift::run_shift;
use crate::atomic::write_atomic;
use crate::collect::{CollectOptions, collect};
use crate::profile::Profile;
use crate::progress::milestone;
use crate::report::load::{RunData, load_run};
use crate::report::plot::{Labels, learning_series, render_svg};
use crate::train::{TestProtocol, TrainOptions, train};

const NP: TestProtocol = TestProtocol::Reference(omrl_agents::protocol::Protocol::Np);

/// Collects (or resumes) the dataset store of `family` at `profile`'s settings.
pub fn collect_store(opts: &ReproduceOptions, profile: &Profile, family: &str) -> anyhow::Result<()> {
    collect(&CollectOptions {
        family: family.to_owned(),
        out: opts.store(family),
        profile_name: opts.profile.clone(),
        config: profile.collect_for(family)?.clone(),
        tasks: None,
        jobs: opts.jobs.max(1),
        seed: 0,
        progress: opts.progress,
    })
    .map(|_| ())
    .with_context(|| format!("collecting {}", opts.store(family).display()))
}

/// Trains (or resumes) one run to the end of its config, or to `max_iterations` (0: only the
/// method's pre-training).
pub fn train_run(
    opts: &ReproduceOptions,
    family: &str,
    method: &str,
    seed: u64,
    max_iterations: Option<usize>,
) -> anyhow::Result<()> {
    let out = opts.run_dir(family, method, seed);
    let train_opts = TrainOptions {
        data: opts.store(family),
        family: Some(family.to_owned()),
        method: method.to_owned(),
        seed,
        profile: opts.profile.clone(),
        out: out.clone(),
        resume: true,
        max_iterations,
        progress: false,
    };
    train(&train_opts).map(|_| ()).with_context(|| format!("training {}", out.display()))
}

/// Trains (or resumes) one run, scores it under every protocol of its study and measures its
/// context shift, reusing finished evaluations.
pub fn run_one(
    opts: &ReproduceOptions,
    family: &str,
    method: &str,
    seed: u64,
    protocols: &[TestProtocol],
) -> anyhow::Result<RunScores> {
    train_run(opts, family, method, seed, None)?;
    let out = opts.run_dir(family, method, seed);
    // The data and the trained policy are loaded once and only if some evaluation is missing.
    let mut run = LoadedRun::open(&out)?;
    let results = protocols
        .iter()
        .map(|&protocol| run.test_result(protocol, None))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let finals = results.iter().map(|r| (r.protocol.clone(), r.average_return)).collect();
    let per_task = results
        .iter()
        .map(|r| (r.protocol.clone(), r.tasks.iter().map(|t| t.final_return).collect()))
        .collect();
    Ok(RunScores { finals, per_task, shift: run_shift(&mut run, &results)? })
}

/// Runs `jobs` on `opts.jobs` threads, stopping at the first error, with a bar over the runs
/// (finished runs are reused, so a resumed reproduction moves quickly over them).
fn run_all(opts: &ReproduceOptions, jobs: &[(&Study, &str, u64)]) -> anyhow::Result<Scores> {
    let bar = if opts.progress { ProgressBar::new(jobs.len() as u64) } else { ProgressBar::hidden() };
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{wide_bar}] {pos}/{len} runs · ETA {eta} · {msg}")
            .expect("a valid template"),
    );
    let running: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let results: Mutex<Scores> = Mutex::new(BTreeMap::new());
    let next = Mutex::new(0usize);
    let failure: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    let workers = opts.jobs.clamp(1, jobs.len().max(1));
    // One job on the calling thread, several each on a pool of its own (docs/determinism.md §Threads).
    let job = || {
        loop {
            let i = {
                let mut n = next.lock().expect("no worker panicked");
                *n += 1;
                *n - 1
            };
            let Some(&(study, method, seed)) = jobs.get(i) else { break };
            let family = study.family.as_str();
            if failure.lock().expect("no worker panicked").is_some() {
                break;
            }
            let label = format!("{family}: {method} seed {seed}");
            {
                let mut now = running.lock().expect("no worker panicked");
                now.push(label.clone());
                bar.set_message(now.join(", "));
            }
            let outcome = run_one(opts, family, method, seed, &study.protocols);
            let done = if outcome.is_ok() { "done" } else { "failed" };
            milestone(opts.progress, &format!("{label}: {done}"));
            {
                let mut now = running.lock().expect("no worker panicked");
                now.retain(|l| *l != label);
                bar.set_message(now.join(", "));
                bar.inc(1);
            }
            match outcome {
                Ok(f) => {
                    let key = (family.to_owned(), method.to_owned(), seed);
                    results.lock().expect("no worker panicked").insert(key, f);
                }
                Err(e) => *failure.lock().expect("no worker panicked") = Some(e),
            }
        }
    };
    omrl_kernels::pool::run_workers(workers, job);
    bar.finish_and_clear();
    match failure.into_inner().expect("no worker panicked") {
        Some(e) => Err(e),
        None => Ok(results.into_inner().expect("no worker panicked")),
    }
}

/// Runs the whole reproduction of the suite `opts.suite` names and writes its outputs into
/// `opts.out` (see [`tables`]); returns every (family, method, protocol) cell of the studies.
pub fn reproduce(opts: &ReproduceOptions) -> anyhow::Result<Vec<Cell>> {
    let suite = Suite::named(&opts.suite, opts.tables.as_deref())?;
    let suite = match &opts.methods {
        Some(methods) => suite.only_methods(methods)?,
        None => suite,
    };
    reproduce_suite(opts, &suite)
}

/// [`reproduce`] of any `suite`: a paper's, or a user's sweep (`crate::sweep`).
pub fn reproduce_suite(opts: &ReproduceOptions, suite: &Suite) -> anyhow::Result<Vec<Cell>> {
    let start = Instant::now();
    anyhow::ensure!(opts.seeds >= 1, "seeds = 0: a table needs at least one seed per method");
    let profile = Profile::load(&opts.profile)?;
    let studies = suite.studies();
    for study in &studies {
        collect_store(opts, &profile, &study.family)?;
    }
    let jobs: Vec<(&Study, &str, u64)> = studies
        .iter()
        .flat_map(|s| s.methods.iter().flat_map(move |&m| (0..opts.seeds).map(move |k| (s, m, k))))
        .collect();
    let scores = run_all(opts, &jobs)?;
    // Every run's records, read once: the learning curves and the time the runs recorded.
    let mut runs: BTreeMap<(&str, &str), Vec<RunData>> = BTreeMap::new();
    for (family, method, seed) in scores.keys() {
        let run = load_run(&opts.run_dir(family, method, *seed))?;
        runs.entry((family.as_str(), method.as_str())).or_default().push(run);
    }
    let recorded_s = runs.values().flatten().map(RunData::recorded_seconds).sum::<anyhow::Result<f64>>()?;
    // Per study and method: the learning curves over the seeds, and Figure 8's t-SNE of seed 0.
    if opts.seeds > 0 {
        for study in &studies {
            let dir = opts.out.join(&study.family);
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            for m in &study.methods {
                let seeds = runs.get(&(study.family.as_str(), *m)).map_or(&[][..], Vec::as_slice);
                write_learning_curves(opts, &study.family, m, seeds, &dir.join(format!("curves-{m}.svg")))?;
                let mut run = LoadedRun::open(&opts.run_dir(&study.family, m, 0))?;
                write_tsne(&mut run, &profile.figures, NP, &dir.join(format!("tsne-{m}.svg")))?;
                if study.protocols.contains(&TestProtocol::OodBehaviour) {
                    let svg = dir.join(format!("tsne-ood-{m}.svg"));
                    write_tsne(&mut run, &profile.figures, TestProtocol::OodBehaviour, &svg)?;
                }
            }
        }
    }
    let cells: Vec<Cell> = studies
        .iter()
        .flat_map(|s| {
            s.methods
                .iter()
                .flat_map(|m| s.protocols.iter().map(|&p| cell(&scores, opts.seeds, &s.family, m, p)))
        })
        .collect();
    let timing = (start.elapsed().as_secs_f64(), recorded_s);
    write_outputs(opts, &profile, suite, &studies, &scores, &cells, timing)?;
    Ok(cells)
}

/// `method`'s learning curves on `family` from its seeds' `runs` (test-task return of every
/// evaluated iteration per protocol, mean ± std over the seeds) as an SVG at `svg`.
fn write_learning_curves(
    opts: &ReproduceOptions,
    family: &str,
    method: &str,
    runs: &[RunData],
    svg: &Path,
) -> anyhow::Result<()> {
    let title = format!("{family}: {method}, profile {}, {} seeds", opts.profile, opts.seeds);
    let labels = Labels { title: &title, x: "iteration", y: "average return on the test tasks" };
    let text = render_svg(labels, &learning_series(runs))?;
    write_atomic(svg, text.as_bytes()).with_context(|| format!("writing {}", svg.display()))
}

/// The default tables directory: `results/<suite>/<profile>`.
pub fn default_out(suite: &str, profile: &str) -> PathBuf {
    Path::new("results").join(suite).join(profile_stem(profile))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::stats::MeanStd;

    #[test]
    fn the_band_is_the_papers_mean_plus_minus_two_std() {
        let ours = |mean| MeanStd::of(&[mean - 0.1, mean + 0.1]);
        let paper = Some((-6.4, 0.8, "CSRO paper Table 2"));
        assert_eq!(within_two_std(ours(-7.99), paper), Some(true), "just inside the edge");
        assert_eq!(within_two_std(ours(-4.81), paper), Some(true));
        assert_eq!(within_two_std(ours(-8.01), paper), Some(false));
        assert_eq!(within_two_std(ours(-3.0), paper), Some(false), "better than the band is outside too");
        assert_eq!(within_two_std(None, paper), None);
        assert_eq!(within_two_std(ours(-6.4), None), None);
    }
}
