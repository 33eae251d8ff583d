//! Parameter sweeps (`ctl sweep`): expand a sweep file into cells and runs, run them in
//! parallel, and tabulate and plot the results.
//!
//! Implements the sweep issue (the study of Diss. Fig. 4.10: landing offset x projection window,
//! 11 x 11 cells x 5 trials):
//! * [`Plan`]: the cells of the parameter grid (the first parameter varies slowest, like nested
//!   loops in file order), run `index = cell * trials + trial`, trial k seeded with
//!   `sim.seed = seed + k` (the same seeds in every cell), the `--set` overrides of each run
//!   and the [`Definition`] written to `plan.json` that resume and merge compare.
//! * [`Shard`]: `--shard i/n` takes the runs with `index % n == i`.
//! * [`runner`]: rayon-parallel runs, one result file per run written atomically, resume,
//!   re-running failures with the MCAP log.
//! * [`results`]: `results.csv` (one row per run, ordered by run index, wall time last), the
//!   normalised columns (Diss. Fig. 4.10: "J_u normalised so the largest is 1") and `cells.csv`
//!   (each cell's success rate with its 95 % Wilson interval).
//! * [`plot`]: `heatmap.png`, the mean of a metric over the successful trials of each cell.

pub mod plot;
pub mod results;
pub mod runner;

use crate::config::{self, ConfigErrors, HeatmapConfig, SuccessCriterion, SweepConfig};
use crate::config::{SweepLog, SweepParameter};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What defines a sweep's runs and tables; written to `plan.json` in the output folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Definition {
    /// Sweep name.
    pub name: String,
    /// The base task as written in the sweep file.
    pub task: String,
    /// FNV-1a hash (hex) of the base task file's text.
    pub task_hash: String,
    /// Parameters with their values; the first varies slowest.
    pub parameters: Vec<SweepParameter>,
    /// Trials per cell.
    pub trials: u32,
    /// Base seed.
    pub seed: u64,
    /// Fixed overrides.
    pub set: Vec<(String, String)>,
    /// What is tabulated (may change on resume: the tables are rebuilt from the run files).
    pub tables: Tables,
}

/// The tabulation part of a [`Definition`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tables {
    /// Metrics (dotted paths into summary.json).
    pub metrics: Vec<String>,
    /// Success criterion.
    pub success: SuccessCriterion,
    /// Normalised metrics.
    pub normalize: Vec<String>,
    /// Heatmap.
    pub heatmap: Option<HeatmapConfig>,
    /// Logging of runs.
    pub log: SweepLog,
}

impl Definition {
    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.parameters.iter().map(|p| p.values.len()).product()
    }

    /// Number of runs (cells x trials).
    pub fn runs(&self) -> usize {
        self.cells() * self.trials as usize
    }

    /// Value index of each parameter in `cell` (the last parameter varies fastest).
    pub fn cell_values(&self, cell: usize) -> Vec<usize> {
        let mut rest = cell;
        let mut out = vec![0; self.parameters.len()];
        for (i, p) in self.parameters.iter().enumerate().rev() {
            let n = p.values.len().max(1);
            out[i] = rest % n;
            rest /= n;
        }
        out
    }

    /// Run `index`: its cell, trial and seed.
    pub fn run(&self, index: usize) -> RunSpec {
        let trials = self.trials.max(1) as usize;
        let trial = (index % trials) as u32;
        RunSpec {
            index,
            cell: index / trials,
            trial,
            seed: self.seed.wrapping_add(u64::from(trial)),
        }
    }

    /// `--set` overrides of run `r`: the fixed ones, the cell's parameters, then `sim.seed`.
    pub fn overrides(&self, r: &RunSpec) -> Vec<(String, String)> {
        let mut out = self.set.clone();
        for (p, &j) in self.parameters.iter().zip(&self.cell_values(r.cell)) {
            out.push((p.path.clone(), config::value_text(&p.values[j])));
        }
        out.push(("sim.seed".into(), r.seed.to_string()));
        out
    }

    /// File stem of run `r`'s result file and log folder: `<cell>-<trial>`, zero-padded.
    pub fn run_name(&self, r: &RunSpec) -> String {
        format!("{:04}-{:02}", r.cell, r.trial)
    }

    /// `Ok` if `other` defines the same runs (tables may differ); else what differs.
    pub fn same_runs(&self, other: &Definition) -> Result<(), String> {
        let diff = |what: &str| Err(format!("{what} differ"));
        if self.task != other.task {
            return diff("the base tasks");
        }
        if self.task_hash != other.task_hash {
            return Err("the base task file's content differs".into());
        }
        if self.parameters != other.parameters {
            return diff("the parameters or their values");
        }
        if self.trials != other.trials {
            return diff("the trial counts");
        }
        if self.seed != other.seed {
            return diff("the seeds");
        }
        if self.set != other.set {
            return diff("the fixed `set` overrides");
        }
        Ok(())
    }
}

/// One run of a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunSpec {
    /// Run index (`cell * trials + trial`).
    pub index: usize,
    /// Cell index.
    pub cell: usize,
    /// Trial within the cell.
    pub trial: u32,
    /// `sim.seed` of the run.
    pub seed: u64,
}

/// `--shard i/n`: the runs with `index % n == i`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, `0 <= index < count`.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Default for Shard {
    fn default() -> Self {
        Self { index: 0, count: 1 }
    }
}

impl Shard {
    /// Parses `i/n`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = || format!("`{text}` is not a shard `i/n` with 0 <= i < n");
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    /// True if run `index` belongs to this shard.
    pub fn contains(&self, index: usize) -> bool {
        index % self.count == self.index
    }
}

/// A loaded sweep: the file and its [`Definition`].
#[derive(Debug, Clone)]
pub struct Plan {
    /// The sweep file.
    pub config: SweepConfig,
    /// What it defines.
    pub definition: Definition,
}

/// FNV-1a (64 bit) of `bytes`, as 16 hex digits: a stable fingerprint of a file.
pub fn fnv1a(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

impl Plan {
    /// Loads a sweep file and checks it, including every parameter value against the base
    /// task (the task is loaded with the first cell's overrides, then once per other value of
    /// each parameter), so a bad path or value is reported at its line before anything runs.
    pub fn load(path: &Path) -> Result<Self, ConfigErrors> {
        let config = config::load_sweep(path)?;
        let text = std::fs::read(&config.task).unwrap_or_default();
        let definition = Definition {
            name: config.name.clone(),
            task: config.task_as_written.clone(),
            task_hash: fnv1a(&text),
            parameters: config.parameters.clone(),
            trials: config.trials,
            seed: config.seed,
            set: config.set.clone(),
            tables: Tables {
                metrics: config.metrics.clone(),
                success: config.success.clone(),
                normalize: config.normalize.clone(),
                heatmap: config.heatmap.clone(),
                log: config.log,
            },
        };
        let plan = Plan { config, definition };
        plan.check_task()?;
        Ok(plan)
    }

    fn check_task(&self) -> Result<(), ConfigErrors> {
        let d = &self.definition;
        let first = d.run(0);
        let base = d.overrides(&first);
        // (parameter, value) variants: the first cell, then each other value of each parameter.
        let mut variants: Vec<Option<(usize, usize)>> = vec![None];
        for (i, p) in d.parameters.iter().enumerate() {
            variants.extend((1..p.values.len()).map(|j| Some((i, j))));
        }
        let nset = d.set.len();
        for v in variants {
            let mut sets = base.clone();
            if let Some((i, j)) = v {
                sets[nset + i].1 = config::value_text(&d.parameters[i].values[j]);
            }
            let Err(errors) = config::load_task(&self.config.task, &sets) else {
                continue;
            };
            return Err(self.relocate(errors, &sets, v));
        }
        Ok(())
    }

    /// Moves problems caused by a sweep override to the sweep file's line for it.
    fn relocate(
        &self,
        errors: ConfigErrors,
        sets: &[(String, String)],
        variant: Option<(usize, usize)>,
    ) -> ConfigErrors {
        let d = &self.definition;
        let nset = d.set.len();
        let task = self.config.task.display();
        // A file a sweep names is resolved from the sweep file's folder, so that is the hint
        // for a missing one (the task loader's hint is about `--set` on the command line).
        let expected = |key: &str, e: &crate::config::ConfigError| {
            if config::SWEEP_FILE_KEYS.contains(&key) && e.message.contains("not found") {
                Some("expected a path relative to the sweep file".to_owned())
            } else {
                e.expected.clone()
            }
        };
        let mut out = ConfigErrors::default();
        for e in &errors.errors {
            let found = sets.iter().enumerate().find_map(|(k, (key, value))| {
                let prefix = format!("in `--set {key}={value}`: ");
                e.message.strip_prefix(&prefix).map(|rest| (k, rest))
            });
            match found {
                Some((k, rest)) if k >= nset && k < nset + d.parameters.len() => {
                    let i = k - nset;
                    let unknown = rest.contains("unknown key") || rest.contains("has no");
                    let j = match variant {
                        Some((vi, vj)) if vi == i => vj,
                        _ => 0,
                    };
                    let value = &sets[k].1;
                    let message = if unknown {
                        format!(
                            "parameter `{}`: {rest} in task {task}",
                            d.parameters[i].path
                        )
                    } else {
                        format!(
                            "parameter `{}` = {value}: {rest} in task {task}",
                            d.parameters[i].path
                        )
                    };
                    out.extend(self.config.error_at(
                        i,
                        (!unknown).then_some(j),
                        message,
                        expected(&sets[k].0, e),
                    ));
                }
                Some((k, rest)) if k < nset => {
                    let message = format!("set `{}`: {rest} in task {task}", sets[k].0);
                    out.extend(self.config.error_at_set(message, expected(&sets[k].0, e)));
                }
                _ => out.extend(ConfigErrors {
                    errors: vec![e.clone()],
                    sources: errors.sources.clone(),
                }),
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SweepLog;

    fn def(sizes: &[usize], trials: u32) -> Definition {
        Definition {
            name: "t".into(),
            task: "t.toml".into(),
            task_hash: String::new(),
            parameters: sizes
                .iter()
                .enumerate()
                .map(|(i, &n)| SweepParameter {
                    path: format!("p{i}"),
                    values: (0..n as i64).map(toml::Value::Integer).collect(),
                })
                .collect(),
            trials,
            seed: 10,
            set: vec![("duration".into(), "0.2".into())],
            tables: Tables {
                metrics: vec![],
                success: SuccessCriterion::Path("x".into()),
                normalize: vec![],
                heatmap: None,
                log: SweepLog::None,
            },
        }
    }

    #[test]
    fn cells_enumerate_with_the_last_parameter_fastest() {
        let d = def(&[2, 3], 2);
        assert_eq!(d.cells(), 6);
        assert_eq!(d.runs(), 12);
        let cells: Vec<Vec<usize>> = (0..6).map(|c| d.cell_values(c)).collect();
        assert_eq!(
            cells,
            vec![
                vec![0, 0],
                vec![0, 1],
                vec![0, 2],
                vec![1, 0],
                vec![1, 1],
                vec![1, 2]
            ]
        );
        let r = d.run(7);
        assert_eq!((r.cell, r.trial, r.seed), (3, 1, 11));
        assert_eq!(
            d.overrides(&r),
            vec![
                ("duration".to_owned(), "0.2".to_owned()),
                ("p0".to_owned(), "1".to_owned()),
                ("p1".to_owned(), "0".to_owned()),
                ("sim.seed".to_owned(), "11".to_owned()),
            ]
        );
        // Trial k has the same seed in every cell.
        assert_eq!(d.run(1).seed, d.run(5).seed);
        assert_eq!(d.run_name(&r), "0003-01");
    }

    #[test]
    fn shards_are_disjoint_and_cover_every_run() {
        for n in 1..6 {
            let shards: Vec<Shard> = (0..n)
                .map(|i| Shard::parse(&format!("{i}/{n}")).expect("valid"))
                .collect();
            for run in 0..37 {
                let owners = shards.iter().filter(|s| s.contains(run)).count();
                assert_eq!(owners, 1, "run {run} of {n} shards");
            }
        }
        assert!(Shard::parse("2/2").is_err());
        assert!(Shard::parse("0/0").is_err());
        assert!(Shard::parse("a/2").is_err());
        assert!(Shard::parse("1").is_err());
    }

    #[test]
    fn same_runs_ignores_tables_but_not_values() {
        let a = def(&[2, 2], 2);
        let mut b = a.clone();
        b.tables.metrics.push("m".into());
        assert!(a.same_runs(&b).is_ok());
        b.parameters[0].values[1] = toml::Value::Integer(7);
        assert!(a.same_runs(&b).is_err());
        let mut c = a.clone();
        c.seed = 3;
        assert!(a.same_runs(&c).unwrap_err().contains("seed"));
    }
}
