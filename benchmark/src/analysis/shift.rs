//! The measured context shift of a run's test protocols (issue 4; the measures are defined in
//! `omrl_agents::protocol::context_shift`'s module): per run in `RUN/eval/shift-test.json`
//! ([`run_shift`], `omrl shift RUN`), and over seeds as the context-shift table of
//! `omrl reproduce` ([`ShiftTable`]).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use omrl_agents::backbone::TaskBuffer;
use omrl_agents::protocol::{
    ContextShift, ProtocolResult, ShiftConfig, context_shift, final_latents, offline_reference,
};
use serde::{Deserialize, Serialize};

use super::LoadedRun;
use crate::atomic::write_atomic;
use crate::report::stats::MeanStd;
use crate::train::EVAL_DIR;

/// The per-run file, in `RUN/eval/`.
pub const SHIFT_FILE: &str = "shift-test.json";

/// The column name of the no-shift baseline (the held-out offline z's) in tables.
pub const BASELINE: &str = "offline-data";

/// One run's context shift: every protocol's final z's, and the held-out offline z's as the
/// no-shift baseline, measured against the same offline reference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunShift {
    /// How the offline reference was sampled (from the stream `shift/offline/<task>/<k>` under
    /// the run seed).
    pub config: ShiftConfig,
    /// The held-out offline z's: the within-task spread and the probe's ceiling.
    pub baseline: ContextShift,
    /// Per protocol name (`np`, `online`, `offline`, `idaq`).
    pub protocols: BTreeMap<String, ContextShift>,
}

/// The context shift of `results` (test-task results of `run`) against the offline reference
/// of the run's test tasks ([`ShiftConfig::for_protocol`] of the run's protocol config). Reuses
/// `RUN/eval/shift-test.json` when it has the same config and every protocol of `results`;
/// otherwise measures (loading the run's data and policy) and writes it atomically.
pub fn run_shift(run: &mut LoadedRun, results: &[ProtocolResult]) -> anyhow::Result<RunShift> {
    let file = run.dir().join(EVAL_DIR).join(SHIFT_FILE);
    let config = ShiftConfig::for_protocol(&run.spec().protocol);
    if file.is_file() {
        let text = crate::bounded::read_text(&file).with_context(|| format!("reading {}", file.display()))?;
        let cached: RunShift =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", file.display()))?;
        if cached.config == config && results.iter().all(|r| cached.protocols.contains_key(&r.protocol)) {
            return Ok(cached);
        }
    }
    let seed = run.spec().seed;
    let (inputs, policy) = run.inputs_and_policy()?;
    let buffers = inputs
        .data
        .test_tasks
        .iter()
        .map(|&t| {
            Ok((t, inputs.data.test.get(&t).with_context(|| format!("no offline data for test task {t}"))?))
        })
        .collect::<anyhow::Result<Vec<(usize, &TaskBuffer)>>>()?;
    let reference = offline_reference(policy, &buffers, &config, seed)?;
    let mut protocols = BTreeMap::new();
    for r in results {
        let latents = final_latents(r)?;
        let shift =
            context_shift(&reference, &latents).with_context(|| format!("the {} result", r.protocol))?;
        protocols.insert(r.protocol.clone(), shift);
    }
    let shift = RunShift { config, baseline: context_shift(&reference, &reference.held_out)?, protocols };
    write_atomic(&file, serde_json::to_string_pretty(&shift)?.as_bytes())
        .with_context(|| format!("writing {}", file.display()))?;
    Ok(shift)
}

/// Mean ± sample std over seeds of the three measures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ShiftSummary {
    /// Mean L2 distance to the task's mean offline z.
    pub distance: Option<MeanStd>,
    /// The distance over the task scale (seeds whose scale is 0 are left out).
    pub normalised_distance: Option<MeanStd>,
    /// Linear-probe task-identification accuracy.
    pub probe_accuracy: Option<MeanStd>,
}

impl ShiftSummary {
    /// Over the seeds' measures.
    pub fn of(shifts: &[&ContextShift]) -> Self {
        let over = |f: &dyn Fn(&ContextShift) -> Option<f64>| {
            MeanStd::of(&shifts.iter().filter_map(|s| f(s)).collect::<Vec<_>>())
        };
        Self {
            distance: over(&|s| Some(s.distance)),
            normalised_distance: over(&|s| s.normalised_distance),
            probe_accuracy: over(&|s| Some(s.probe_accuracy)),
        }
    }
}

/// One cell of the table: a method under a protocol (or the baseline).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShiftCell {
    /// Method.
    pub method: String,
    /// Protocol name, or [`BASELINE`].
    pub column: String,
    /// Over the seeds that have it.
    pub summary: ShiftSummary,
}

/// The context-shift table of a reproduction: every method × protocol, plus the no-shift
/// baseline, mean ± sample std over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShiftTable {
    /// The offline reference's sampling (the same for every run of one profile); `None` without
    /// runs.
    pub config: Option<ShiftConfig>,
    /// `(name, label)` of the columns, protocols first, the baseline last.
    pub columns: Vec<(String, String)>,
    /// Row by row (method-major), column by column.
    pub cells: Vec<ShiftCell>,
}

impl ShiftTable {
    /// The table of `methods` × `protocols` (`(name, label)`) from the per-run shifts, each
    /// with its method (one per seed).
    pub fn new(methods: &[&str], protocols: &[(String, String)], runs: &[(&str, &RunShift)]) -> Self {
        let mut columns = protocols.to_vec();
        columns.push((BASELINE.to_owned(), "offline data (held out; no shift)".to_owned()));
        let mut cells = Vec::new();
        for &method in methods {
            let seeds: Vec<&RunShift> = runs.iter().filter(|(m, _)| *m == method).map(|(_, s)| *s).collect();
            for (name, _) in &columns {
                let shifts: Vec<&ContextShift> = if name == BASELINE {
                    seeds.iter().map(|s| &s.baseline).collect()
                } else {
                    seeds.iter().filter_map(|s| s.protocols.get(name)).collect()
                };
                let summary = ShiftSummary::of(&shifts);
                cells.push(ShiftCell { method: method.to_owned(), column: name.clone(), summary });
            }
        }
        Self { config: runs.first().map(|(_, s)| s.config), columns, cells }
    }

    /// The Markdown section: the normalised-distance table and the probe-accuracy table.
    pub fn markdown(&self) -> String {
        let (fit, held_out, rows) =
            self.config.map_or((0, 0, 0), |c| (c.fit_per_task, c.held_out_per_task, c.context_rows));
        let mut md = format!(
            "\n## Context shift (measured; no paper reports it)\n\nPer test task, the z each repeat of a \
             protocol ended with (its last reported trajectory's) against z's inferred from {fit} independent \
             offline contexts of the task ({rows} rows each, as the offline protocol's last context, drawn \
             from the task's offline buffer). **Normalised distance**: mean ‖z − μ_task‖₂ over the mean \
             distance between different tasks' mean offline z's (0 = no shift, 1 = as far as another task). \
             **Probe accuracy**: a ridge-regression linear classifier of the task fitted on those offline \
             z's, scored on the protocol's z's (chance = 1 / tasks). The last column scores {held_out} \
             further offline contexts per task: the within-task spread and the probe's ceiling. Mean ± \
             sample std over seeds; per run in `RUN/eval/shift-test.json`, here also as shift.csv / \
             shift.json.\n",
        );
        for (title, pick) in [
            ("normalised distance", (|s: &ShiftSummary| s.normalised_distance) as fn(&ShiftSummary) -> _),
            ("linear-probe task accuracy", |s: &ShiftSummary| s.probe_accuracy),
        ] {
            let _ = write!(md, "\n| method ({title}) |");
            for (_, label) in &self.columns {
                let _ = write!(md, " {label} |");
            }
            let _ = writeln!(md, "\n|---|{}", "---|".repeat(self.columns.len()));
            for row in self.cells.chunks(self.columns.len()) {
                let _ = write!(md, "| {} |", row[0].method);
                for c in row {
                    let _ = write!(md, " {} |", pick(&c.summary).map_or("—".to_owned(), |m| m.display(2)));
                }
                md.push('\n');
            }
        }
        md
    }

    /// One line per cell: method, column, seeds, and mean and sample std of each measure.
    pub fn csv(&self) -> String {
        let mut csv = "method,column,n,distance_mean,distance_std,normalised_distance_mean,\
                       normalised_distance_std,probe_accuracy_mean,probe_accuracy_std\n"
            .to_owned();
        let cols = |m: Option<MeanStd>| {
            m.map_or(",".to_owned(), |m| {
                format!("{},{}", m.mean, m.std.map_or(String::new(), |s| s.to_string()))
            })
        };
        for c in &self.cells {
            let s = &c.summary;
            let n = s.distance.map_or(0, |m| m.n);
            let (d, nd, p) = (cols(s.distance), cols(s.normalised_distance), cols(s.probe_accuracy));
            let _ = writeln!(csv, "{},{},{n},{d},{nd},{p}", c.method, c.column);
        }
        csv
    }

    /// Writes `shift.csv` and `shift.json` into `dir`, atomically.
    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        write_atomic(&dir.join("shift.csv"), self.csv().as_bytes())?;
        write_atomic(&dir.join("shift.json"), serde_json::to_string_pretty(self)?.as_bytes())?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use omrl_agents::protocol::TaskShift;

    use super::*;

    fn shift(distance: f64, probe: f64) -> ContextShift {
        ContextShift {
            distance,
            task_scale: 2.0,
            normalised_distance: Some(distance / 2.0),
            probe_accuracy: probe,
            per_task: vec![TaskShift { task: 2, distance, probe_accuracy: probe }],
        }
    }

    fn run(np: f64, probe: f64) -> RunShift {
        RunShift {
            config: ShiftConfig { fit_per_task: 1, held_out_per_task: 1, context_rows: 1 },
            baseline: shift(0.2, 1.0),
            protocols: BTreeMap::from([("np".to_owned(), shift(np, probe))]),
        }
    }

    #[test]
    fn the_table_aggregates_seeds_per_method_and_column() {
        let (a, b, c) = (run(1.0, 0.5), run(3.0, 0.7), run(4.0, 0.1));
        let protocols = [("np".to_owned(), "w/ Np".to_owned()), ("online".to_owned(), "online".to_owned())];
        let t = ShiftTable::new(&["csro", "focal"], &protocols, &[("csro", &a), ("focal", &c), ("csro", &b)]);
        assert_eq!(t.cells.len(), 6);
        let csro_np = &t.cells[0].summary;
        assert_eq!(csro_np.normalised_distance.map(|m| (m.mean, m.n)), Some((1.0, 2)));
        assert_eq!(csro_np.probe_accuracy.unwrap().display(2), "0.60 ± 0.14");
        assert_eq!(t.cells[1].summary.distance, None, "no seed has online");
        assert_eq!((t.cells[2].column.as_str(), t.cells[2].summary.distance.unwrap().mean), (BASELINE, 0.2));
        let md = t.markdown();
        assert!(md.contains("| csro | 1.00 ± 0.71 | — | 0.10 ± 0.00 |"), "{md}");
        assert!(md.contains("| focal | 0.10 | — | 1.00 |"), "{md}");
        let csv = t.csv();
        assert!(csv.lines().nth(1).unwrap().starts_with("csro,np,2,2,1.414"), "{csv}");
        assert!(csv.contains("\nfocal,online,0,,,,,,\n"), "{csv}");
    }
}
