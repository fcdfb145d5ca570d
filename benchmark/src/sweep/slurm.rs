//! `omrl sweep run --backend slurm` (README, "On a cluster"): the plan as one `sbatch` job array
//! per unit kind, every element running one unit through this same `omrl` binary
//! (`omrl sweep unit DIR KIND INDEX`). Training waits for every collection (`afterok`); each
//! run's scoring waits for that run's training only (`aftercorr`), so one failed run does not
//! stop the others; the tables wait for every scoring to end (`afterany`) and say what is
//! missing. Only units not yet
//! done are submitted, so running the command again after a failure, a preemption or a
//! `scancel` submits what is missing. The arrays ask for `--requeue`: a preempted training unit
//! resumes from its last checkpoint, losing at most one iteration. A shared filesystem is assumed:
//! every node sees the sweep's directory.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};

use super::{KINDS, SweepSpec, UnitKind, prepare, unit_done};
use crate::atomic::write_atomic;

/// The `[slurm]` section of a sweep file: where the jobs go and what each kind asks for.
///
/// ```toml
/// [slurm]
/// partition = "cpu"
/// account = "my-lab"
/// extra = ["--constraint=avx2"]
/// [slurm.train]
/// time = "12:00:00"
/// cpus_per_task = 4
/// mem = "8G"
/// ```
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmSection {
    /// `--partition`.
    pub partition: Option<String>,
    /// `--account`.
    pub account: Option<String>,
    /// `--qos`.
    pub qos: Option<String>,
    /// More `sbatch` options, one per line of every script (`--constraint=avx2`).
    #[serde(default)]
    pub extra: Vec<String>,
    /// Resources of the collect units.
    #[serde(default)]
    pub collect: KindResources,
    /// Resources of the train units.
    #[serde(default)]
    pub train: KindResources,
    /// Resources of the score units.
    #[serde(default)]
    pub score: KindResources,
    /// Resources of the tables unit.
    #[serde(default)]
    pub tables: KindResources,
}

impl SlurmSection {
    /// Whether nothing is set (the section is then left out of the sweep's copy).
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    fn resources(&self, kind: UnitKind) -> &KindResources {
        match kind {
            UnitKind::Collect => &self.collect,
            UnitKind::Train => &self.train,
            UnitKind::Score => &self.score,
            UnitKind::Tables => &self.tables,
        }
    }
}

/// What one kind of unit asks the scheduler for; unset values are the cluster's defaults.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KindResources {
    /// `--time`, e.g. `02:00:00`.
    pub time: Option<String>,
    /// `--cpus-per-task` (omrl uses them for its matrix products).
    pub cpus_per_task: Option<usize>,
    /// `--mem`, e.g. `8G`.
    pub mem: Option<String>,
}

/// The kind's name in file names and commands.
fn name(kind: UnitKind) -> &'static str {
    match kind {
        UnitKind::Collect => "collect",
        UnitKind::Train => "train",
        UnitKind::Score => "score",
        UnitKind::Tables => "tables",
    }
}

/// The log of unit `index` of `kind`: `OUT/logs/KIND-INDEX.log`.
pub fn log_file(out: &Path, kind: UnitKind, index: usize) -> PathBuf {
    out.join("logs").join(format!("{}-{index}.log", name(kind)))
}

/// The batch script of `kind`'s array over `indices` of the sweep in `out`, run by `omrl`.
pub fn script(spec: &SweepSpec, out: &Path, omrl: &Path, kind: UnitKind, indices: &[usize]) -> String {
    let s = &spec.slurm;
    let r = s.resources(kind);
    let list: Vec<String> = indices.iter().map(usize::to_string).collect();
    let mut text = "#!/bin/bash\n".to_owned();
    let mut opt = |line: String| {
        let _ = writeln!(text, "#SBATCH {line}");
    };
    opt(format!("--job-name=omrl-{}-{}", spec.name, name(kind)));
    opt(format!("--array={}", list.join(",")));
    opt(format!("--output={}", out.join("logs").join(format!("{}-%a.log", name(kind))).display()));
    opt("--requeue".to_owned());
    opt("--kill-on-invalid-dep=yes".to_owned());
    for (flag, value) in [("partition", &s.partition), ("account", &s.account), ("qos", &s.qos)] {
        if let Some(v) = value {
            opt(format!("--{flag}={v}"));
        }
    }
    if let Some(t) = &r.time {
        opt(format!("--time={t}"));
    }
    if let Some(c) = r.cpus_per_task {
        opt(format!("--cpus-per-task={c}"));
    }
    if let Some(m) = &r.mem {
        opt(format!("--mem={m}"));
    }
    for line in &s.extra {
        opt(line.clone());
    }
    let _ = writeln!(
        text,
        "export RAYON_NUM_THREADS=\"${{SLURM_CPUS_PER_TASK:-1}}\"\nexec '{}' sweep unit '{}' {} \"$SLURM_ARRAY_TASK_ID\"",
        omrl.display(),
        out.display(),
        name(kind)
    );
    text
}

/// One submitted array: its kind, its job id (`None` on a dry run) and its units.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Submitted {
    /// Unit kind.
    pub kind: UnitKind,
    /// The scheduler's job id.
    pub job: Option<String>,
    /// The unit indices of the array.
    pub indices: Vec<usize>,
    /// The batch script.
    pub script: PathBuf,
}

/// `omrl sweep run --backend slurm`: prepares `out` as a local run does, writes one batch script
/// per kind with units not done (`OUT/slurm/KIND.sbatch`) and, unless `dry_run`, submits them
/// with `sbatch`, each after the previous one succeeded.
pub fn submit(file: &Path, out: &Path, dry_run: bool) -> anyhow::Result<Vec<Submitted>> {
    submit_prepared(prepare(file, out)?, out, dry_run)
}

/// [`submit`] of a sweep already prepared in `out` ([`super::prepare_spec`]).
pub fn submit_prepared(spec: SweepSpec, out: &Path, dry_run: bool) -> anyhow::Result<Vec<Submitted>> {
    let out = std::path::absolute(out).with_context(|| format!("resolving {}", out.display()))?;
    let omrl = std::env::current_exe().context("finding the omrl binary")?;
    std::fs::create_dir_all(out.join("slurm"))
        .with_context(|| format!("creating {}/slurm", out.display()))?;
    std::fs::create_dir_all(out.join("logs")).with_context(|| format!("creating {}/logs", out.display()))?;
    let mut previous: Option<(UnitKind, String, Vec<usize>)> = None;
    let mut submitted = Vec::new();
    for kind in KINDS {
        let indices: Vec<usize> =
            (0..spec.count(kind)).filter(|&i| !unit_done(&spec, &out, kind, i)).collect();
        if indices.is_empty() {
            continue;
        }
        let path = out.join("slurm").join(format!("{}.sbatch", name(kind)));
        write_atomic(&path, script(&spec, &out, &omrl, kind, &indices).as_bytes())?;
        let job = if dry_run {
            None
        } else {
            let mut cmd = Command::new("sbatch");
            cmd.arg("--parsable");
            if let Some((before, id, before_indices)) = &previous {
                let kind_of_wait = match (before, kind) {
                    (UnitKind::Train, UnitKind::Score) if *before_indices == indices => "aftercorr",
                    (_, UnitKind::Tables) => "afterany",
                    _ => "afterok",
                };
                cmd.arg(format!("--dependency={kind_of_wait}:{id}"));
            }
            let o = cmd.arg(&path).output().context("running sbatch (is Slurm installed and reachable?)")?;
            if !o.status.success() {
                bail!("sbatch {}: {}", path.display(), String::from_utf8_lossy(&o.stderr).trim());
            }
            let id = String::from_utf8_lossy(&o.stdout).trim().split(';').next().unwrap_or("").to_owned();
            previous = Some((kind, id.clone(), indices.clone()));
            Some(id)
        };
        submitted.push(Submitted { kind, job, indices, script: path });
    }
    Ok(submitted)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_script_asks_for_what_the_section_says() {
        let mut spec: SweepSpec = toml::from_str(
            "name = \"s\"\nfamilies = [\"point-robot\"]\nmethods = [\"csro\"]\nseeds = 2\n\
             [slurm]\npartition = \"cpu\"\nextra = [\"--constraint=avx2\"]\n[slurm.train]\ntime = \"1:00:00\"\ncpus_per_task = 4\n",
        )
        .unwrap();
        let text = script(&spec, Path::new("/o"), Path::new("/bin/omrl"), UnitKind::Train, &[0, 1]);
        for line in [
            "#SBATCH --array=0,1",
            "#SBATCH --partition=cpu",
            "#SBATCH --time=1:00:00",
            "#SBATCH --cpus-per-task=4",
            "#SBATCH --constraint=avx2",
            "#SBATCH --requeue",
            "#SBATCH --output=/o/logs/train-%a.log",
            "exec '/bin/omrl' sweep unit '/o' train \"$SLURM_ARRAY_TASK_ID\"",
        ] {
            assert!(text.contains(line), "{line} missing:\n{text}");
        }
        assert!(
            !script(&spec, Path::new("/o"), Path::new("/bin/omrl"), UnitKind::Score, &[0]).contains("--time")
        );
        spec.slurm = SlurmSection::default();
        assert!(spec.slurm.is_empty());
        let bad = toml::from_str::<SweepSpec>(
            "name = \"s\"\nfamilies = []\nmethods = []\nseeds = 1\n[slurm.train]\ncpus = 4\n",
        );
        assert!(bad.unwrap_err().to_string().contains("cpus"));
    }
}
