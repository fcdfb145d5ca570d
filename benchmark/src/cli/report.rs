//! `omrl report RUN… [--out DIR]`.

use std::path::PathBuf;

use clap::Args;

use crate::report::{table, write_report};

/// Arguments of `omrl report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// Run directories written by `omrl train`; several must be seeds of one experiment (same
    /// family, method, profile and configs) and are aggregated as mean ± sample std.
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// Output directory (default: the run directory; required with several runs).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Runs `omrl report`: writes the report files and prints the final table.
pub fn run(a: ReportArgs) -> anyhow::Result<()> {
    let w = write_report(&a.runs, a.out.as_deref())?;
    print!("{}", table::markdown(&w.report.rows, &w.report.method));
    let names: Vec<String> =
        w.files.iter().filter_map(|f| f.file_name()).map(|n| n.to_string_lossy().into_owned()).collect();
    eprintln!("wrote {} → {}", names.join(", "), w.dir.display());
    Ok(())
}
