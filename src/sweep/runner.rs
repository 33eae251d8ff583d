//! Runs a sweep into its output folder: `sweep.toml` (the file as given), `plan.json` (its
//! [`Definition`]), `runs/<cell>-<trial>.json` per run (written atomically as each run
//! finishes), `logs/<cell>-<trial>/` (run folders with `run.mcap`, written by the same writer
//! as `ctl run`), `results.csv`, `cells.csv` and `summary.json` (success rates per cell and over
//! all runs, each with its 95 % interval) and `heatmap.png`.
//!
//! Runs go in parallel on a rayon pool (`jobs` threads, default all cores). A run whose result
//! file exists is skipped, so an interrupted sweep resumes where it stopped; the stored
//! `plan.json` must define the same runs. With `log = "failures"` each failed run is run again
//! with its MCAP log (runs are deterministic given task, overrides and seed).
//!
//! A file that cannot be written (a run record, a run folder, a log) stops the sweep from
//! starting runs, and so does a disk with less than `keep_free` bytes free before a run:
//! otherwise a full disk makes every remaining run compute and lose its result. With
//! `log = "all"` a run is done only once its folder is, so a run whose log was lost is run
//! again on the next call.

use super::results::{self, RunRecord};
use super::{Definition, Plan, RunSpec, Shard};
use crate::config::{self, SweepLog};
use crate::task::folder::{run_in_folder, FolderError};
use crate::task::run::{self, Ending, RunOptions};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::time::Instant;

/// Options of [`run`].
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Output folder.
    pub out: PathBuf,
    /// Which runs.
    pub shard: Shard,
    /// Worker threads (None: all cores).
    pub jobs: Option<usize>,
    /// Show a progress bar on stderr.
    pub progress: bool,
    /// Start no run while the output's disk has fewer free bytes than this (0: no check).
    pub keep_free: u64,
}

/// What a sweep invocation did.
#[derive(Debug, Clone, Default)]
pub struct Outcome {
    /// Runs in this shard.
    pub in_shard: usize,
    /// Runs skipped because their result file existed.
    pub skipped: usize,
    /// Runs run now.
    pub ran: usize,
    /// Runs of the table that failed by the success criterion.
    pub failed: usize,
    /// Runs of the table.
    pub done: usize,
    /// Runs that could not be assembled (see their result files).
    pub errors: usize,
    /// Failed runs logged now into `logs/`.
    pub logged: usize,
    /// Stopped by Ctrl-C before every run was done.
    pub interrupted: bool,
    /// Runs not started because a file could not be written (see `warnings`).
    pub not_started: usize,
    /// Failed runs not logged because a file could not be written (see `warnings`).
    pub not_logged: usize,
    /// Bytes of MCAP logs written by this call.
    pub log_bytes: u64,
    /// Why runs were not started for want of disk space (`--keep-free`), if they were not.
    pub disk_full: Option<String>,
    /// Wall time of this invocation (s).
    pub wall_time: f64,
    /// Metrics that no run's summary has.
    pub missing_metrics: Vec<String>,
    /// Files that could not be written (run records, logs, tables, plots), each with its path
    /// and the reason. A run whose record is missing runs again on the next call.
    pub warnings: Vec<String>,
    /// One line per cell with its success rate and 95 % interval ([`results::cell_line`]).
    pub cells: Vec<String>,
    /// Whether `results.csv` was written by this call.
    pub results_written: bool,
}

/// Why a sweep could not run.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// File system problem.
    #[error("{0}: {1}")]
    Io(PathBuf, std::io::Error),
    /// The output folder holds another sweep.
    #[error("{0}")]
    Mismatch(String),
    /// Bad `--jobs`.
    #[error("{0}")]
    Pool(String),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> SweepError + '_ {
    move |e| SweepError::Io(path.to_path_buf(), e)
}

/// Reads `dir/plan.json`.
pub fn read_definition(dir: &Path) -> Result<Option<Definition>, SweepError> {
    let path = dir.join("plan.json");
    match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str(&text).map(Some).map_err(|e| {
            SweepError::Mismatch(format!(
                "{}: not a sweep plan ({e}); use another --out",
                path.display()
            ))
        }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(SweepError::Io(path, e)),
    }
}

/// Writes `sweep.toml` and `plan.json` into `dir`.
pub fn write_definition(dir: &Path, def: &Definition, text: &str) -> Result<(), SweepError> {
    let runs = dir.join("runs");
    std::fs::create_dir_all(&runs).map_err(io(&runs))?;
    let p = dir.join("sweep.toml");
    results::write_atomic(&p, text.as_bytes()).map_err(io(&p))?;
    let json = serde_json::to_string_pretty(def).unwrap_or_default() + "\n";
    let p = dir.join("plan.json");
    results::write_atomic(&p, json.as_bytes()).map_err(io(&p))
}

/// [`run_inner`], with a panic turned into a failed run (the sweep goes on).
fn run_one(
    plan: &Plan,
    spec: &RunSpec,
    log_dir: Option<&Path>,
) -> Option<(RunRecord, Option<String>)> {
    let start = Instant::now();
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        run_inner(plan, spec, log_dir)
    }))
    .unwrap_or_else(|p| {
        let what = p
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_default();
        let def = &plan.definition;
        Some((
            RunRecord {
                run: spec.index,
                cell: spec.cell,
                trial: spec.trial,
                seed: spec.seed,
                params: params(def, spec),
                overrides: def.overrides(spec),
                wall_time: start.elapsed().as_secs_f64(),
                summary: None,
                error: Some(format!("panicked: {what}")),
            },
            None,
        ))
    })
}

fn params(def: &Definition, spec: &RunSpec) -> Vec<(String, toml::Value)> {
    def.parameters
        .iter()
        .zip(def.cell_values(spec.cell))
        .map(|(p, j)| (p.path.clone(), p.values[j].clone()))
        .collect()
}

/// Runs one run; `log_dir`: write a run folder there. None if interrupted.
fn run_inner(
    plan: &Plan,
    spec: &RunSpec,
    log_dir: Option<&Path>,
) -> Option<(RunRecord, Option<String>)> {
    let def = &plan.definition;
    let start = Instant::now();
    let overrides = def.overrides(spec);
    let params = params(def, spec);
    let mut log_error = None;
    // A run without a run folder: the summary only.
    let without_log = |task| {
        run::simulate(task, &RunOptions::default(), &mut ())
            .map(|(s, _)| s)
            .map_err(|e| e.to_string())
    };
    let result = match config::load_task(&plan.config.task, &overrides) {
        Err(e) => Err(e.to_string()),
        Ok(task) => match log_dir {
            None => without_log(&task),
            Some(d) => match std::fs::create_dir_all(d)
                .map_err(|e| FolderError::Io(d.to_path_buf(), e))
                .and_then(|()| run_in_folder(&task, d, &mut (), None))
            {
                Ok(s) => {
                    if let Some(e) = &s.log_error {
                        log_error = Some(format!("{}: {e}", d.join("run.mcap").display()));
                        // Not a finished run folder: the next call logs this run again.
                        let _ = std::fs::remove_file(d.join("summary.json"));
                    }
                    Ok(s)
                }
                Err(FolderError::Task(e)) => Err(e.to_string()),
                // The folder could not be written (a full disk, say): the run's result is
                // still recorded, from a run without a log.
                Err(e) => {
                    log_error = Some(e.to_string());
                    without_log(&task)
                }
            },
        },
    };
    let (summary, error) = match result {
        Ok(s) if s.ending == Ending::Interrupted => return None,
        Ok(s) => (serde_json::to_value(&s).ok(), None),
        Err(e) => (None, Some(e)),
    };
    Some((
        RunRecord {
            run: spec.index,
            cell: spec.cell,
            trial: spec.trial,
            seed: spec.seed,
            params,
            overrides,
            wall_time: start.elapsed().as_secs_f64(),
            summary,
            error,
        },
        log_error,
    ))
}

fn bar(n: usize, show: bool, what: &str) -> Option<indicatif::ProgressBar> {
    (show && n > 0).then(|| {
        let b = indicatif::ProgressBar::new(n as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(&format!(
                "{{bar:40}} {{pos}}/{{len}} {what}, {{elapsed}} elapsed, eta {{eta}}"
            ))
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    })
}

/// The run folder of `spec` under `dir/logs`.
fn logged_folder(dir: &Path, def: &Definition, spec: &RunSpec) -> PathBuf {
    dir.join("logs").join(def.run_name(spec))
}

/// Whether `spec` ran (its record has a summary), its record passes `want`, and its run folder
/// is not finished (no `summary.json`).
fn lacks_log(
    dir: &Path,
    def: &Definition,
    spec: &RunSpec,
    want: impl Fn(&RunRecord) -> bool,
) -> bool {
    !logged_folder(dir, def, spec).join("summary.json").exists()
        && results::read_record(&results::record_path(dir, def, spec))
            .is_some_and(|rec| rec.summary.is_some() && want(&rec))
}

/// Why no run may start now: `dir`'s disk has fewer than `keep_free` bytes free (None if it
/// has them, `keep_free` is 0 or the free space cannot be read).
fn disk_too_full(dir: &Path, keep_free: u64) -> Option<String> {
    let free = fs4::available_space(dir).ok()?;
    (free < keep_free).then(|| {
        format!(
            "{}: {} free on its disk, less than the {} that --keep-free leaves",
            dir.display(),
            human_bytes(free),
            human_bytes(keep_free)
        )
    })
}

/// `b` bytes for a person: "820 kB", "39.0 MB", "2.3 GB".
pub fn human_bytes(b: u64) -> String {
    let b = b as f64;
    if b < 1e6 {
        format!("{:.0} kB", b / 1e3)
    } else if b < 1e9 {
        format!("{:.1} MB", b / 1e6)
    } else {
        format!("{:.1} GB", b / 1e9)
    }
}

/// Bytes of the MCAP log in the run folder `d` (0 without one).
fn log_size(d: Option<&Path>) -> u64 {
    d.and_then(|d| std::fs::metadata(d.join("run.mcap")).ok())
        .map_or(0, |m| m.len())
}

/// Runs the pending runs of `plan`'s shard into `opts.out`, then writes the tables and plots.
pub fn run(plan: &Plan, opts: &Options) -> Result<Outcome, SweepError> {
    let start = Instant::now();
    let def = &plan.definition;
    let dir = &opts.out;
    if let Some(old) = read_definition(dir)? {
        def.same_runs(&old).map_err(|why| {
            SweepError::Mismatch(format!(
                "{} holds results of another sweep ({why} from its plan.json); use another --out or delete it",
                dir.display()
            ))
        })?;
    }
    write_definition(dir, def, &plan.config.text)?;
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(j) = opts.jobs {
        pool = pool.num_threads(j);
    }
    let pool = pool
        .build()
        .map_err(|e| SweepError::Pool(format!("thread pool: {e}")))?;

    let shard: Vec<RunSpec> = (0..def.runs())
        .filter(|&i| opts.shard.contains(i))
        .map(|i| def.run(i))
        .collect();
    let log_all = def.tables.log == SweepLog::All;
    // With `log = "all"` a run that ran is done once its log is too (a run that could not be
    // assembled has no log to wait for).
    let pending: Vec<RunSpec> = shard
        .iter()
        .filter(|r| {
            !results::record_path(dir, def, r).exists()
                || log_all && lacks_log(dir, def, r, |_| true)
        })
        .copied()
        .collect();
    let mut out = Outcome {
        in_shard: shard.len(),
        skipped: shard.len() - pending.len(),
        ..Default::default()
    };
    let progress = bar(pending.len(), opts.progress, "runs");
    let ran = AtomicUsize::new(0);
    let log_bytes = AtomicU64::new(0);
    // The first file that cannot be written stops the sweep from starting runs: on a full
    // disk every later run would be computed and lost (and its log fill what is left).
    let write_errors: std::sync::Mutex<Vec<String>> = Default::default();
    let stop = AtomicBool::new(false);
    let stopping = || run::INTERRUPT.load(Ordering::Relaxed) || stop.load(Ordering::Relaxed);
    let failed_write = |errs: Vec<String>| {
        if !errs.is_empty() {
            stop.store(true, Ordering::Relaxed);
            let mut all = write_errors.lock().unwrap_or_else(|e| e.into_inner());
            all.extend(errs);
        }
    };
    // Stops the sweep if the disk is too full to start a run.
    let full: std::sync::Mutex<Option<String>> = Default::default();
    let low_space = || match disk_too_full(dir, opts.keep_free) {
        Some(why) => {
            stop.store(true, Ordering::Relaxed);
            full.lock()
                .unwrap_or_else(|e| e.into_inner())
                .get_or_insert(why);
            true
        }
        None => false,
    };
    pool.install(|| {
        pending.par_iter().for_each(|spec| {
            if stopping() || low_space() {
                return;
            }
            let log_dir = log_all.then(|| logged_folder(dir, def, spec));
            if let Some((rec, log_error)) = run_one(plan, spec, log_dir.as_deref()) {
                let path = results::record_path(dir, def, spec);
                let mut errs: Vec<String> = log_error.into_iter().collect();
                if let Err(e) = results::write_record(&path, &rec) {
                    errs.push(format!("{}: {e}", path.display()));
                }
                failed_write(errs);
                log_bytes.fetch_add(log_size(log_dir.as_deref()), Ordering::Relaxed);
                ran.fetch_add(1, Ordering::Relaxed);
            }
            if let Some(b) = &progress {
                b.inc(1);
            }
        });
    });
    if let Some(b) = &progress {
        b.finish_and_clear();
    }
    out.ran = ran.load(Ordering::Relaxed);
    out.interrupted = run::INTERRUPT.load(Ordering::Relaxed) && out.ran < pending.len();
    if stop.load(Ordering::Relaxed) {
        out.not_started = pending.len() - out.ran;
    }

    // Failed runs of this shard get their log (unless they have it already).
    if def.tables.log == SweepLog::Failures && !out.interrupted && !stop.load(Ordering::Relaxed) {
        let to_log: Vec<RunSpec> = shard
            .iter()
            .filter(|r| lacks_log(dir, def, r, |rec| !results::success(def, rec)))
            .copied()
            .collect();
        let progress = bar(to_log.len(), opts.progress, "failed runs logged");
        let logged = AtomicUsize::new(0);
        pool.install(|| {
            to_log.par_iter().for_each(|spec| {
                if stopping() || low_space() {
                    return;
                }
                let d = logged_folder(dir, def, spec);
                if let Some((_, log_error)) = run_one(plan, spec, Some(&d)) {
                    if log_error.is_none() {
                        logged.fetch_add(1, Ordering::Relaxed);
                    }
                    failed_write(log_error.into_iter().collect());
                    log_bytes.fetch_add(log_size(Some(&d)), Ordering::Relaxed);
                }
                if let Some(b) = &progress {
                    b.inc(1);
                }
            });
        });
        if let Some(b) = &progress {
            b.finish_and_clear();
        }
        out.logged = logged.into_inner();
        if stop.load(Ordering::Relaxed) {
            out.not_logged = to_log.len() - out.logged;
        }
    }
    out.log_bytes = log_bytes.into_inner();
    out.disk_full = full.into_inner().unwrap_or_default();
    // The files either pass could not write (tabulate adds the tables' own).
    out.warnings = write_errors.into_inner().unwrap_or_default();
    let recs = results::read_all(dir, def);
    tabulate(dir, def, &recs, &mut out);
    out.wall_time = start.elapsed().as_secs_f64();
    Ok(out)
}

/// Writes `results.csv`, `cells.csv`, `summary.json` and `heatmap.png` for `recs` into `dir`
/// and counts them into `out`.
pub fn tabulate(dir: &Path, def: &Definition, recs: &[RunRecord], out: &mut Outcome) {
    out.done = recs.len();
    out.failed = recs.iter().filter(|r| !results::success(def, r)).count();
    out.errors = recs.iter().filter(|r| r.error.is_some()).count();
    out.missing_metrics = results::missing_metrics(def, recs);
    let rates = results::cell_rates(def, recs);
    out.cells = rates.iter().map(|c| results::cell_line(def, c)).collect();
    let summary = results::summary_json(def, &rates, out.errors);
    for (name, text) in [
        ("results.csv", results::csv(def, recs)),
        ("cells.csv", results::cells_csv(def, &rates)),
        (
            "summary.json",
            serde_json::to_string_pretty(&summary).unwrap_or_default() + "\n",
        ),
    ] {
        let p = dir.join(name);
        match results::write_atomic(&p, text.as_bytes()) {
            Ok(()) => out.results_written |= name == "results.csv",
            Err(e) => out.warnings.push(format!("{}: {e}", p.display())),
        }
    }
    if let Some(h) = &def.tables.heatmap {
        if let Some(g) = super::plot::grid(def, h, recs) {
            let title = format!("sweep {}", def.name);
            let p = dir.join("heatmap.png");
            if let Err(e) = super::plot::draw(&p, &title, h, &g) {
                out.warnings.push(e);
            }
        }
    }
}

/// `ctl sweep merge`: checks that every folder in `dirs` holds the same sweep, copies their
/// run files (and logs) into `out` and writes the tables and plots there.
pub fn merge(dirs: &[PathBuf], out_dir: &Path) -> Result<Outcome, SweepError> {
    let start = Instant::now();
    let mut def: Option<(Definition, PathBuf)> = None;
    for d in dirs {
        let Some(this) = read_definition(d)? else {
            return Err(SweepError::Mismatch(format!(
                "{} has no plan.json: not a sweep output folder",
                d.display()
            )));
        };
        match &def {
            None => def = Some((this, d.clone())),
            Some((first, at)) => first.same_runs(&this).map_err(|why| {
                SweepError::Mismatch(format!(
                    "{} and {} are not the same sweep ({why})",
                    at.display(),
                    d.display()
                ))
            })?,
        }
    }
    let Some((def, first)) = def else {
        return Err(SweepError::Mismatch("no folders to merge".into()));
    };
    if let Some(old) = read_definition(out_dir)? {
        def.same_runs(&old).map_err(|why| {
            SweepError::Mismatch(format!(
                "{} holds another sweep ({why}); use another --out",
                out_dir.display()
            ))
        })?;
    }
    let text = std::fs::read_to_string(first.join("sweep.toml")).unwrap_or_default();
    write_definition(out_dir, &def, &text)?;
    let same = |a: &Path, b: &Path| match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    };
    for d in dirs.iter().filter(|d| !same(d, out_dir)) {
        for i in 0..def.runs() {
            let spec = def.run(i);
            let from = results::record_path(d, &def, &spec);
            let to = results::record_path(out_dir, &def, &spec);
            if from.exists() && !to.exists() {
                std::fs::copy(&from, &to).map_err(io(&from))?;
            }
            let logs = d.join("logs").join(def.run_name(&spec));
            let to_logs = out_dir.join("logs").join(def.run_name(&spec));
            if logs.is_dir() && !to_logs.exists() {
                copy_dir(&logs, &to_logs).map_err(io(&logs))?;
            }
        }
    }
    let recs = results::read_all(out_dir, &def);
    let mut out = Outcome {
        in_shard: def.runs(),
        ..Default::default()
    };
    tabulate(out_dir, &def, &recs, &mut out);
    out.wall_time = start.elapsed().as_secs_f64();
    Ok(out)
}

fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()))?;
        } else {
            std::fs::copy(&p, to.join(e.file_name()))?;
        }
    }
    Ok(())
}
