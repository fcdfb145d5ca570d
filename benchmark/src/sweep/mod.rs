//! `omrl sweep`: a user's own comparison grid (README, "Your own comparison"): families, methods,
//! seeds, a profile and config overrides in one TOML file, compiled to a plan of units (collect
//! each family's data → pre-train the runs whose method pre-trains → train each method × seed →
//! score it under every protocol → tables) and
//! run on the local pool with everything `omrl reproduce` writes: the method × protocol matrix,
//! the context shift, the aggregate metrics with their intervals, curves and t-SNEs. Every unit
//! resumes: the same command again does only what is missing. `omrl sweep status` reads the files
//! and says what is done.

pub mod slurm;

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};

use crate::atomic::write_atomic;
use crate::profile::{BUILTIN, Profile};
use crate::reproduce::{Cell, PROTOCOLS, ReproduceOptions, Suite, reproduce_suite};

/// A sweep file.
///
/// ```toml
/// name = "pull-vs-csro"
/// profile = "fast"                 # a built-in profile or a path to one
/// families = ["point-robot"]
/// methods = ["csro", "focal", "focal-pull"]
/// seeds = 5
///
/// [overrides]                      # meta-training keys for every family, dotted as in profiles
/// "num_iterations" = 8
/// "pull.pull_weight" = 0.5
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// The sweep's name, in its tables' titles.
    pub name: String,
    /// Profile of the data and the runs (`fast` when not given).
    #[serde(default = "default_profile")]
    pub profile: String,
    /// Task families, each collected at the profile's settings.
    #[serde(default)]
    pub families: Vec<String>,
    /// Registered methods (`omrl methods`).
    #[serde(default)]
    pub methods: Vec<String>,
    /// Instead of `families` × `methods`: a suite of `omrl reproduce` (`point-robot` or a family
    /// name), so the paper's reproduction runs as a sweep (`omrl reproduce --backend slurm`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub suite: Option<String>,
    /// With `suite`: only these of its tables.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tables: Option<Vec<String>>,
    /// Seeds 0..seeds of every method.
    pub seeds: u64,
    /// Meta-training config keys set for every family, validated as a profile's are.
    #[serde(default)]
    pub overrides: toml::Table,
    /// Resources of the Slurm jobs (`--backend slurm`).
    #[serde(default, skip_serializing_if = "slurm::SlurmSection::is_empty")]
    pub slurm: slurm::SlurmSection,
}

fn default_profile() -> String {
    "fast".to_owned()
}

/// The sweep file's copy, the derived profile and the plan, inside the output directory.
pub const SWEEP_FILE: &str = "sweep.toml";
/// The profile every unit runs with: the sweep's profile with its overrides.
pub const PROFILE_FILE: &str = "profile.toml";
/// The units and their dependencies ([`Plan`]).
pub const PLAN_FILE: &str = "plan.json";

impl SweepSpec {
    /// Reads and checks a sweep file; errors name the file and the field.
    pub fn read(path: &Path) -> anyhow::Result<Self> {
        let text = crate::bounded::read_text(path).with_context(|| format!("reading {}", path.display()))?;
        let spec: SweepSpec =
            toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let at = |what: String| anyhow::anyhow!("{}: {what}", path.display());
        let grid = !spec.families.is_empty() && !spec.methods.is_empty();
        let named = spec.suite.is_some() && spec.families.is_empty() && spec.methods.is_empty();
        if !(grid || named) {
            return Err(at("give `families` and `methods` (each at least one), or a `suite`".into()));
        }
        omrl_agents::validate::Rules::new("")
            .count("seeds", spec.seeds as usize, omrl_agents::validate::MAX_REPEATS)
            .map_err(|e| at(e.to_string()))?;
        spec.suite().map_err(|e| at(format!("{e:#}")))?;
        Ok(spec)
    }

    /// The suite the sweep runs: its `suite`'s, or the grid of `families` × `methods`.
    pub fn suite(&self) -> anyhow::Result<Suite> {
        match &self.suite {
            Some(name) => Suite::named(name, self.tables.as_deref()),
            None => Suite::sweep(&self.name, &self.families, &self.methods),
        }
    }

    /// The datasets and runs of [`SweepSpec::suite`] (none for a spec [`SweepSpec::read`] refused).
    pub fn studies(&self) -> Vec<crate::reproduce::Study> {
        self.suite().map(|s| s.studies()).unwrap_or_default()
    }

    /// The protocols the runs on `family`'s data are scored under (its study's).
    pub fn protocols_of(&self, family: &str) -> Vec<crate::train::TestProtocol> {
        self.studies()
            .into_iter()
            .find(|s| s.family == family)
            .map_or_else(|| PROTOCOLS.to_vec(), |s| s.protocols)
    }

    /// The profile TOML the units run with: the sweep's profile with every override set in each
    /// family's `[train.FAMILY]` table, checked as any profile (its errors name the sweep file).
    pub fn derived_profile(&self, origin: &Path) -> anyhow::Result<String> {
        let base = match BUILTIN.iter().find(|(n, _)| *n == self.profile) {
            Some((_, text)) => (*text).to_owned(),
            None => crate::bounded::read_text(Path::new(&self.profile))
                .with_context(|| format!("{}: reading profile {}", origin.display(), self.profile))?,
        };
        let mut table: toml::Table =
            base.parse().with_context(|| format!("parsing profile {}", self.profile))?;
        let train = table.entry("train").or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let train = train.as_table_mut().context("the profile's `train` is not a table")?;
        for study in self.studies() {
            let family = study.family;
            let t = train.entry(family.clone()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
            for (key, value) in &self.overrides {
                let mut at = t.as_table_mut().context("a [train.FAMILY] entry is not a table")?;
                let parts: Vec<&str> = key.split('.').collect();
                for part in &parts[..parts.len() - 1] {
                    let next = at
                        .entry((*part).to_owned())
                        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                    at = next
                        .as_table_mut()
                        .with_context(|| format!("override `{key}`: `{part}` is not a table"))?;
                }
                at.insert(parts[parts.len() - 1].to_owned(), value.clone());
            }
        }
        let text = toml::to_string(&table)?;
        Profile::parse(
            &text,
            &format!("{} (profile {} with its overrides)", origin.display(), self.profile),
        )?;
        Ok(text)
    }

    /// The plan: its units in dependency order.
    pub fn plan(&self) -> Plan {
        let mut units = Vec::new();
        for study in self.studies() {
            let f = &study.family;
            units.push(Unit { id: format!("collect:{f}"), kind: UnitKind::Collect, after: vec![] });
            for m in &study.methods {
                for s in 0..self.seeds {
                    let run = format!("{f}/{m}-s{s}");
                    let mut after = vec![format!("collect:{f}")];
                    if pretrains(m) {
                        let id = format!("pretrain:{run}");
                        units.push(Unit { id: id.clone(), kind: UnitKind::Pretrain, after: after.clone() });
                        after.push(id);
                    }
                    units.push(Unit { id: format!("train:{run}"), kind: UnitKind::Train, after });
                    let train = format!("train:{run}");
                    units.push(Unit {
                        id: format!("score:{run}"),
                        kind: UnitKind::Score,
                        after: vec![train],
                    });
                }
            }
        }
        let after = units.iter().filter(|u| u.kind == UnitKind::Score).map(|u| u.id.clone()).collect();
        units.push(Unit { id: "tables".into(), kind: UnitKind::Tables, after });
        Plan { units }
    }

    /// The runs `(family, method, seed)` in plan order: the index of a pretrain, train or score
    /// unit.
    pub fn runs(&self) -> Vec<(String, &'static str, u64)> {
        let mut out = Vec::new();
        for study in self.studies() {
            for m in &study.methods {
                out.extend((0..self.seeds).map(|s| (study.family.clone(), *m, s)));
            }
        }
        out
    }

    /// The indices of the plan's units of `kind`, in plan order: the studies' for collect, the
    /// runs' for train and score, and among those the runs whose method pre-trains for
    /// pretrain (so a run's units of every kind share its index).
    pub fn indices(&self, kind: UnitKind) -> Vec<usize> {
        match kind {
            UnitKind::Collect => (0..self.studies().len()).collect(),
            UnitKind::Pretrain => {
                self.runs().iter().enumerate().filter(|(_, (_, m, _))| pretrains(m)).map(|(i, _)| i).collect()
            }
            UnitKind::Train | UnitKind::Score => (0..self.runs().len()).collect(),
            UnitKind::Tables => vec![0],
        }
    }
}

/// Whether the registered method `name` has a pre-training stage.
fn pretrains(name: &str) -> bool {
    omrl_agents::methods::method_by_name(name).is_ok_and(|m| m.pretrains)
}

/// What a unit does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum UnitKind {
    /// Collect (or resume) one family's dataset store.
    Collect,
    /// Run one run's pre-training (CORRO's, BOReL's) and checkpoint it.
    Pretrain,
    /// Train (or resume) one run.
    Train,
    /// Score one run under every test protocol and measure its context shift.
    Score,
    /// Write the tables.
    Tables,
}

/// One unit of work and the units it needs first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Unit {
    /// `collect:FAMILY`, `pretrain:FAMILY/METHOD-sSEED`, `train:…`, `score:…`, `tables`.
    pub id: String,
    /// What it does.
    pub kind: UnitKind,
    /// Units that must be done first.
    pub after: Vec<String>,
}

/// A sweep's units, written to `OUT/plan.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Units in dependency order.
    pub units: Vec<Unit>,
}

/// The `omrl reproduce` options a sweep in `out` runs with.
fn reproduce_options(
    spec: &SweepSpec,
    file: &Path,
    out: &Path,
    jobs: usize,
    progress: bool,
) -> ReproduceOptions {
    ReproduceOptions {
        suite: spec.name.clone(),
        tables: None,
        methods: None,
        profile: out.join(PROFILE_FILE).display().to_string(),
        seeds: spec.seeds,
        jobs,
        data: out.join("data"),
        runs: out.join("runs"),
        out: out.to_path_buf(),
        progress,
        command: Some(match &spec.suite {
            Some(suite) => {
                let tables =
                    spec.tables.as_ref().map_or(String::new(), |t| format!(" --tables {}", t.join(",")));
                format!(
                    "omrl reproduce {suite} --profile {} --seeds {}{tables} --backend slurm --out {}",
                    spec.profile,
                    spec.seeds,
                    out.display()
                )
            }
            None => format!("omrl sweep run {} --out {} --jobs {jobs}", file.display(), out.display()),
        }),
    }
}

/// The sweep whose copy `out` holds.
fn read_copy(out: &Path) -> anyhow::Result<SweepSpec> {
    let file = out.join(SWEEP_FILE);
    let text = crate::bounded::read_text(&file)
        .with_context(|| format!("reading {} (is this a sweep?)", file.display()))?;
    toml::from_str(&text).with_context(|| format!("parsing {}", file.display()))
}

/// `omrl sweep unit`: runs unit `index` of `kind` of the sweep in `out` (what one Slurm array
/// element runs): collect that family, pre-train, train or score that run, or write the tables.
pub fn run_unit(out: &Path, kind: UnitKind, index: usize) -> anyhow::Result<()> {
    let spec = read_copy(out)?;
    let opts = reproduce_options(&spec, &out.join(SWEEP_FILE), out, 1, false);
    let indices = spec.indices(kind);
    anyhow::ensure!(
        indices.contains(&index),
        "the plan has no unit {index} of kind {kind:?} (its units: {indices:?})"
    );
    let runs = spec.runs();
    match kind {
        UnitKind::Collect => {
            let profile = Profile::load(&opts.profile)?;
            crate::reproduce::collect_store(&opts, &profile, &spec.studies()[index].family)
        }
        UnitKind::Pretrain => {
            let (f, m, s) = &runs[index];
            crate::reproduce::train_run(&opts, f, m, *s, Some(0))
        }
        UnitKind::Train => {
            let (f, m, s) = &runs[index];
            crate::reproduce::train_run(&opts, f, m, *s, None)
        }
        UnitKind::Score => {
            let (f, m, s) = &runs[index];
            crate::reproduce::run_one(&opts, f, m, *s, &spec.protocols_of(f)).map(|_| ())
        }
        UnitKind::Tables => {
            // The tables are the last unit: they do no other unit's work.
            let mut others = Vec::new();
            for k in KINDS.into_iter().filter(|&k| k != UnitKind::Tables) {
                others.extend(
                    spec.indices(k)
                        .into_iter()
                        .filter(|&i| !unit_done(&spec, out, k, i))
                        .map(|i| format!("{k:?} {i}")),
                );
            }
            anyhow::ensure!(
                others.is_empty(),
                "the tables need every other unit done; not done: {}",
                others.join(", ")
            );
            reproduce_suite(&opts, &spec.suite()?).map(|_| ())
        }
    }
}

/// `omrl sweep run`: writes the sweep file's copy, the derived profile and the plan into `out`,
/// then runs every unit not yet done (all of them with `dry_run` off) on `jobs` workers.
/// A directory holding another sweep is refused.
pub fn run(file: &Path, out: &Path, jobs: usize, progress: bool, dry_run: bool) -> anyhow::Result<Vec<Cell>> {
    let spec = prepare(file, out)?;
    if dry_run {
        return Ok(Vec::new());
    }
    reproduce_suite(&reproduce_options(&spec, file, out, jobs, progress), &spec.suite()?)
}

/// Reads the sweep file, then writes its copy, the derived profile and the plan into `out`
/// (refusing a directory that holds another sweep).
fn prepare(file: &Path, out: &Path) -> anyhow::Result<SweepSpec> {
    let spec = SweepSpec::read(file)?;
    prepare_spec(spec, file, out)
}

/// [`prepare`] of a spec made in memory (`omrl reproduce --backend slurm`); `origin` names it in
/// errors.
pub fn prepare_spec(spec: SweepSpec, origin: &Path, out: &Path) -> anyhow::Result<SweepSpec> {
    spec.suite().with_context(|| format!("{}", origin.display()))?;
    let profile = spec.derived_profile(origin)?;
    let copy = toml::to_string(&spec)?;
    if let Ok(existing) = std::fs::read_to_string(out.join(SWEEP_FILE))
        && existing != copy
    {
        bail!("{} holds another sweep ({}); use a new --out", out.display(), out.join(SWEEP_FILE).display());
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    write_atomic(&out.join(SWEEP_FILE), copy.as_bytes())?;
    write_atomic(&out.join(PROFILE_FILE), profile.as_bytes())?;
    write_atomic(&out.join(PLAN_FILE), (serde_json::to_string_pretty(&spec.plan())? + "\n").as_bytes())?;
    Ok(spec)
}

/// Where a unit stands ([`status`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum UnitState {
    /// Its files are complete.
    Done,
    /// The scheduler runs it.
    Running,
    /// The scheduler holds it, waiting for resources or dependencies (or requeued).
    Pending,
    /// Not done, not queued, and its log exists: it ran and stopped (the log says why).
    Failed,
    /// Not done, not queued, never run on the cluster (or run locally and not finished).
    Missing,
}

/// One unit not done: its id, state and log.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UnitStatus {
    /// The plan's id of the unit.
    pub id: String,
    /// Where it stands.
    pub state: UnitState,
    /// Its Slurm log, where one exists.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub log: Option<PathBuf>,
}

/// The units of one kind by state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KindStatus {
    /// The kind.
    pub kind: UnitKind,
    /// Units done.
    pub done: usize,
    /// Units the scheduler runs.
    pub running: usize,
    /// Units the scheduler holds.
    pub pending: usize,
    /// Units that ran and stopped undone.
    pub failed: usize,
    /// Units neither done, queued nor run.
    pub missing: usize,
}

/// What `omrl sweep status` reports: the counts per kind and every unit not done.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Status {
    /// Per kind, in plan order.
    pub kinds: Vec<KindStatus>,
    /// The units not done, in plan order.
    pub units: Vec<UnitStatus>,
    /// What the scheduler said: `squeue` was asked about the sweep's jobs, or why it was not.
    pub queue: String,
}

impl Status {
    /// Whether every unit is done.
    pub fn complete(&self) -> bool {
        self.units.is_empty()
    }
}

/// Whether unit `index` of `kind` of `spec` (in `out`) is done, read from its files: a store
/// with every task, a run with a checkpoint (written after its pre-training), a run with every
/// iteration, a run with every protocol's test result, the tables.
pub fn unit_done(spec: &SweepSpec, out: &Path, kind: UnitKind, index: usize) -> bool {
    let opts = reproduce_options(spec, &out.join(SWEEP_FILE), out, 1, false);
    let run_dir = || {
        let (f, m, s) = &spec.runs()[index];
        opts.run_dir(f, m, *s)
    };
    match kind {
        UnitKind::Collect => {
            let family = &spec.studies()[index].family;
            crate::store::Store::open(opts.store(family)).is_ok_and(|s| {
                omrl_sim::family_by_name(family).is_ok_and(|f| s.tasks().len() == f.num_tasks())
            })
        }
        UnitKind::Pretrain => {
            let d = run_dir();
            d.join(crate::train::CHECKPOINT).is_dir() || unit_done(spec, out, UnitKind::Train, index)
        }
        UnitKind::Train => {
            let d = run_dir();
            crate::train::RunSpec::read(&d).is_ok_and(|spec| {
                std::fs::read_to_string(d.join(crate::train::PROGRESS_JSONL))
                    .is_ok_and(|t| t.lines().count() >= spec.config.num_iterations)
            })
        }
        UnitKind::Score => {
            let d = run_dir().join(crate::train::EVAL_DIR);
            spec.protocols_of(&spec.runs()[index].0).iter().all(|p| {
                d.join(crate::analysis::eval_file_name(*p, "test", None, None, None, None)).is_file()
            })
        }
        UnitKind::Tables => out.join("tables.md").is_file(),
    }
}

/// The unit kinds in plan order.
pub const KINDS: [UnitKind; 5] =
    [UnitKind::Collect, UnitKind::Pretrain, UnitKind::Train, UnitKind::Score, UnitKind::Tables];

/// `omrl sweep status`: where every unit of the sweep in `out` stands, from its files and, for
/// a sweep submitted to Slurm, from `squeue` (running or pending), naming each failed unit's log.
pub fn status(out: &Path) -> anyhow::Result<Status> {
    let spec = read_copy(out)?;
    let plan = spec.plan();
    let (queued, queue) = slurm::queued(out, &spec.name);
    let mut kinds = Vec::new();
    let mut units = Vec::new();
    for kind in KINDS {
        let ids: Vec<&Unit> = plan.units.iter().filter(|u| u.kind == kind).collect();
        let mut count = KindStatus { kind, done: 0, running: 0, pending: 0, failed: 0, missing: 0 };
        for (n, i) in spec.indices(kind).into_iter().enumerate() {
            if unit_done(&spec, out, kind, i) {
                count.done += 1;
                continue;
            }
            let log = Some(slurm::log_file(out, kind, i)).filter(|l| l.is_file());
            let state = match queued.get(&(kind, i)) {
                Some(&state) => state,
                None if log.is_some() => UnitState::Failed,
                None => UnitState::Missing,
            };
            match state {
                UnitState::Running => count.running += 1,
                UnitState::Pending => count.pending += 1,
                UnitState::Failed => count.failed += 1,
                UnitState::Done | UnitState::Missing => count.missing += 1,
            }
            units.push(UnitStatus { id: ids[n].id.clone(), state, log });
        }
        kinds.push(count);
    }
    Ok(Status { kinds, units, queue })
}
