//! `omrl sweep run --backend slurm` (README, "On a cluster"): the plan as `sbatch` job arrays,
//! one per unit kind and chain, every element running one unit through this same `omrl` binary
//! (`omrl sweep unit DIR KIND INDEX`, the array index being the unit's index). Runs whose method
//! pre-trains form one chain (pretrain → train → score), the others another (train → score):
//! within a chain each run's unit waits for that run's previous unit only (`aftercorr`), so one
//! failed run does not stop the others, and Slurm's `aftercorr` needs equal index sets (an
//! element with no counterpart waits for the whole array). The first array of a chain waits for
//! every collection (`afterok`); the tables wait for every scoring to end (`afterany`) and say
//! what is missing. Only units not yet done are submitted, so running the command again after a
//! failure, a preemption or a `scancel` submits what is missing; it is refused while jobs of the
//! sweep are still queued (`OUT/slurm/jobs.json` lists them). The arrays ask for `--requeue`:
//! SIGTERM makes a training unit checkpoint at its next step (docs/robustness.md
//! §Interruption), and the requeued element resumes from there. A shared filesystem is assumed:
//! every node sees the sweep's directory.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};

use super::{SweepSpec, UnitKind, UnitState, prepare, pretrains, unit_done};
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
    /// Resources of the pretrain units.
    #[serde(default)]
    pub pretrain: KindResources,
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
            UnitKind::Pretrain => &self.pretrain,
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
        UnitKind::Pretrain => "pretrain",
        UnitKind::Train => "train",
        UnitKind::Score => "score",
        UnitKind::Tables => "tables",
    }
}

/// The Slurm job name of `kind`'s arrays of the sweep `sweep`: `omrl-SWEEP-KIND`.
fn job_name(sweep: &str, kind: UnitKind) -> String {
    format!("omrl-{sweep}-{}", name(kind))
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
    opt(format!("--job-name={}", job_name(&spec.name, kind)));
    opt(format!("--array={}", list.join(",")));
    opt(format!("--output={}", out.join("logs").join(format!("{}-%a.log", name(kind))).display()));
    opt("--requeue".to_owned());
    opt("--open-mode=append".to_owned());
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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

/// The arrays last submitted for the sweep: `OUT/slurm/jobs.json`.
pub const JOBS_FILE: &str = "jobs.json";

/// `omrl sweep run --backend slurm`: prepares `out` as a local run does, writes one batch script
/// per array of units not done (`OUT/slurm/KIND.sbatch`, `KIND-pretrained.sbatch` for the
/// pre-training chain) and, unless `dry_run`, submits them with `sbatch` and lists the jobs in
/// `OUT/slurm/jobs.json`.
pub fn submit(file: &Path, out: &Path, dry_run: bool) -> anyhow::Result<Vec<Submitted>> {
    submit_prepared(prepare(file, out)?, out, dry_run)
}

/// [`submit`] of a sweep already prepared in `out` ([`super::prepare_spec`]). Refused while
/// jobs it submitted before are still queued, so no unit runs twice at once.
pub fn submit_prepared(spec: SweepSpec, out: &Path, dry_run: bool) -> anyhow::Result<Vec<Submitted>> {
    let out = std::path::absolute(out).with_context(|| format!("resolving {}", out.display()))?;
    let omrl = std::env::current_exe().context("finding the omrl binary")?;
    let (queued, _) = queued(&out, &spec.name);
    if !queued.is_empty() && !dry_run {
        bail!(
            "{} units of the sweep in {} are still queued or running (omrl sweep status {}); wait for them or \
             scancel them, then submit again",
            queued.len(),
            out.display(),
            out.display()
        );
    }
    for dir in ["slurm", "logs"] {
        std::fs::create_dir_all(out.join(dir))
            .with_context(|| format!("creating {}/{dir}", out.display()))?;
    }
    let not_done = |kind: UnitKind, chain: Option<bool>| -> Vec<usize> {
        let runs = spec.runs();
        spec.indices(kind)
            .into_iter()
            .filter(|&i| chain.is_none_or(|pre| pretrains(runs[i].1) == pre))
            .filter(|&i| !unit_done(&spec, &out, kind, i))
            .collect()
    };
    let mut submitted = Vec::new();
    let mut submit_one = |kind: UnitKind, suffix: &str, indices: Vec<usize>, after: Vec<String>| {
        let path = out.join("slurm").join(format!("{}{suffix}.sbatch", name(kind)));
        write_atomic(&path, script(&spec, &out, &omrl, kind, &indices).as_bytes())?;
        let job = if dry_run { None } else { Some(sbatch(&path, &after)?) };
        submitted.push(Submitted { kind, job: job.clone(), indices, script: path });
        anyhow::Ok(job.unwrap_or_default())
    };
    let collect = not_done(UnitKind::Collect, None);
    let collected =
        if collect.is_empty() { None } else { Some(submit_one(UnitKind::Collect, "", collect, vec![])?) };
    let mut scores = Vec::new();
    for (pre, suffix) in [(false, ""), (true, "-pretrained")] {
        let mut previous: Option<(String, Vec<usize>)> = None;
        for kind in [UnitKind::Pretrain, UnitKind::Train, UnitKind::Score] {
            let indices = not_done(kind, Some(pre));
            if indices.is_empty() {
                continue;
            }
            let after = match (&previous, &collected) {
                (Some((id, before)), _) if *before == indices => vec![format!("aftercorr:{id}")],
                (Some((id, _)), _) => vec![format!("afterok:{id}")],
                (None, Some(id)) => vec![format!("afterok:{id}")],
                (None, None) => vec![],
            };
            let suffix = if kind == UnitKind::Pretrain { "" } else { suffix };
            let id = submit_one(kind, suffix, indices.clone(), after)?;
            if kind == UnitKind::Score {
                scores.push(format!("afterany:{id}"));
            }
            previous = Some((id, indices));
        }
    }
    let tables = not_done(UnitKind::Tables, None);
    if !tables.is_empty() {
        submit_one(UnitKind::Tables, "", tables, scores)?;
    }
    if !dry_run {
        let jobs = serde_json::to_string_pretty(&submitted)? + "\n";
        write_atomic(&out.join("slurm").join(JOBS_FILE), jobs.as_bytes())?;
    }
    Ok(submitted)
}

/// Submits `script` after the dependencies `after` (`afterok:ID`, …); its job id.
fn sbatch(script: &Path, after: &[String]) -> anyhow::Result<String> {
    let mut cmd = Command::new("sbatch");
    cmd.arg("--parsable");
    if !after.is_empty() {
        cmd.arg(format!("--dependency={}", after.join(",")));
    }
    let o = cmd.arg(script).output().context("running sbatch (is Slurm installed and reachable?)")?;
    if !o.status.success() {
        bail!("sbatch {}: {}", script.display(), String::from_utf8_lossy(&o.stderr).trim());
    }
    Ok(String::from_utf8_lossy(&o.stdout).trim().split(';').next().unwrap_or("").to_owned())
}

/// The units of the sweep `sweep` in `out` that Slurm still holds, as `squeue` reports the jobs
/// of `OUT/slurm/jobs.json` (one line per array element), and a note of what was asked.
pub fn queued(out: &Path, sweep: &str) -> (BTreeMap<(UnitKind, usize), UnitState>, String) {
    let file = out.join("slurm").join(JOBS_FILE);
    let Ok(text) = std::fs::read_to_string(&file) else {
        return (BTreeMap::new(), "not submitted to Slurm".into());
    };
    let Ok(arrays) = serde_json::from_str::<Vec<Submitted>>(&text) else {
        return (BTreeMap::new(), format!("{} is unreadable; the scheduler was not asked", file.display()));
    };
    let kinds: BTreeMap<&str, UnitKind> =
        arrays.iter().filter_map(|a| Some((a.job.as_deref()?, a.kind))).collect();
    if kinds.is_empty() {
        return (BTreeMap::new(), "no job submitted".into());
    }
    // By job name: `squeue -j` fails outright once one of the ids has left slurmctld's memory.
    let mut names: Vec<String> = kinds.values().map(|&k| job_name(sweep, k)).collect();
    names.sort();
    names.dedup();
    let o = Command::new("squeue").args(["-h", "-r", "-o", "%F|%K|%T", "-n", &names.join(",")]).output();
    let o = match o {
        Ok(o) if o.status.success() => o,
        Ok(o) => {
            return (
                BTreeMap::new(),
                format!("squeue failed: {}", String::from_utf8_lossy(&o.stderr).trim()),
            );
        }
        Err(e) => {
            return (BTreeMap::new(), format!("squeue could not run ({e}); states are from the files only"));
        }
    };
    let mut units = BTreeMap::new();
    for line in String::from_utf8_lossy(&o.stdout).lines() {
        let mut f = line.split('|');
        let (Some(job), Some(task), Some(state)) = (f.next(), f.next(), f.next()) else { continue };
        let (Some(&kind), Ok(index)) = (kinds.get(job.trim()), task.trim().parse::<usize>()) else {
            continue;
        };
        let state = match state.trim() {
            "PENDING" | "REQUEUED" | "REQUEUE_HOLD" | "REQUEUE_FED" | "RESV_DEL_HOLD" => UnitState::Pending,
            _ => UnitState::Running,
        };
        units.insert((kind, index), state);
    }
    (units, format!("squeue asked about jobs {}", kinds.keys().copied().collect::<Vec<_>>().join(", ")))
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
