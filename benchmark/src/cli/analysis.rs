//! `omrl shift RUN …`: the measured context shift of a run's test protocols and, with `--tsne`,
//! the t-SNE figure of its test-task representations (issue 4, paper Figure 8).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use omrl_agents::protocol::Protocol;

use crate::analysis::LoadedRun;
use crate::analysis::figure::write_tsne;
use crate::analysis::shift::{SHIFT_FILE, run_shift};
use crate::profile::Profile;
use crate::reproduce::PROTOCOLS;
use crate::train::{EVAL_DIR, TestProtocol};

/// Arguments of `omrl shift`.
#[derive(Debug, Args)]
pub struct ShiftArgs {
    /// Run directory written by `omrl train`.
    pub run: PathBuf,
    /// Protocols to measure, comma-separated (default: np, online, offline, idaq; also
    /// ood-behaviour, docs/protocols.md §4.8). Test-task
    /// results missing from RUN/eval/ are evaluated and saved first, as `omrl eval` would.
    #[arg(long = "protocol", value_delimiter = ',')]
    pub protocols: Vec<TestProtocol>,
    /// Also write RUN/tsne.svg and RUN/tsne.csv: the t-SNE of the z's of independent Np runs on
    /// every test task (the run's profile's [figures] settings; paper Figure 8); with
    /// ood-behaviour among the protocols, RUN/tsne-ood.svg from its contexts too.
    #[arg(long)]
    pub tsne: bool,
}

/// Runs `omrl shift`: prints the measures as Markdown and writes RUN/eval/shift-test.json.
pub fn run(a: ShiftArgs) -> anyhow::Result<()> {
    let mut run = LoadedRun::open(&a.run)?;
    let _lock = crate::lock::DirLock::acquire(&a.run, "the run directory")
        .with_context(|| format!("locking {}", a.run.display()))?;
    let protocols = if a.protocols.is_empty() { PROTOCOLS.to_vec() } else { a.protocols };
    let results = protocols.iter().map(|&p| run.test_result(p, None)).collect::<anyhow::Result<Vec<_>>>()?;
    let shift = run_shift(&mut run, &results)?;
    println!(
        "| z's | distance to the task's offline mean | task scale | normalised distance | probe accuracy |"
    );
    println!("|---|---|---|---|---|");
    let rows = results.iter().filter_map(|r| Some((r.protocol.as_str(), shift.protocols.get(&r.protocol)?)));
    for (name, s) in rows.chain([("offline data (held out; no shift)", &shift.baseline)]) {
        let normalised = s.normalised_distance.map_or("—".to_owned(), |v| format!("{v:.3}"));
        println!(
            "| {name} | {:.4} | {:.4} | {normalised} | {:.3} |",
            s.distance, s.task_scale, s.probe_accuracy
        );
    }
    eprintln!("per task → {}", a.run.join(EVAL_DIR).join(SHIFT_FILE).display());
    if a.tsne {
        let figures = Profile::load(&run.spec().profile)?.figures;
        let svg = a.run.join("tsne.svg");
        let fig = write_tsne(&mut run, &figures, TestProtocol::Reference(Protocol::Np), &svg)?;
        eprintln!("t-SNE of {} points (KL {:.3}) → {}", fig.points.len(), fig.kl_divergence, svg.display());
        if protocols.contains(&TestProtocol::OodBehaviour) {
            let svg = a.run.join("tsne-ood.svg");
            let fig = write_tsne(&mut run, &figures, TestProtocol::OodBehaviour, &svg)?;
            eprintln!(
                "t-SNE of {} OOD-behaviour points (KL {:.3}) → {}",
                fig.points.len(),
                fig.kl_divergence,
                svg.display()
            );
        }
    }
    Ok(())
}
