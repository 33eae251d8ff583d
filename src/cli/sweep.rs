//! `ctl sweep SWEEP.toml` and `ctl sweep merge DIR...`: parameter studies (see `crate::sweep`).

use crate::config;
use crate::sweep::runner::{self, human_bytes, Options, Outcome};
use crate::sweep::{Plan, Shard};
use crate::task::run::INTERRUPT;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `ctl sweep`.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    /// The sweep file.
    #[arg(required = true)]
    sweep: Option<PathBuf>,
    /// Output folder (default `runs/sweep-<name>`); rerunning with the same folder resumes.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run only the runs with `index % n == i` (`--shard i/n`).
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    /// Start no run while the output folder's disk has less than this free, in GB (0: no
    /// check); the sweep stops and the same command resumes it. A run's log takes about 2 MB
    /// per simulated second (the tray tasks: 40-50 MB a run).
    #[arg(long, value_name = "GB", default_value_t = 1.0)]
    keep_free: f64,
}

#[derive(Debug, clap::Subcommand)]
enum SweepCommand {
    /// Combine the output folders of the shards of one sweep and write its tables and plots.
    Merge {
        /// Shard output folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder (default `runs/sweep-<name>`).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

fn default_out(name: &str) -> PathBuf {
    Path::new("runs").join(format!("sweep-{name}"))
}

/// Runs `ctl sweep`.
pub fn run(args: SweepArgs) -> ExitCode {
    if let Some(SweepCommand::Merge { dirs, out }) = args.command {
        return merge(&dirs, out);
    }
    let Some(file) = args.sweep else {
        eprintln!("error: no sweep file");
        return ExitCode::from(2);
    };
    let shard = match args.shard.as_deref().map(Shard::parse).transpose() {
        Ok(s) => s.unwrap_or_default(),
        Err(e) => {
            eprintln!("error: --shard {e}");
            return ExitCode::from(2);
        }
    };
    if !(args.keep_free >= 0.0 && args.keep_free.is_finite()) {
        eprintln!(
            "error: --keep-free {}: a size in GB, 0 or more",
            args.keep_free
        );
        return ExitCode::from(2);
    }
    if args.jobs == Some(0) {
        eprintln!("error: --jobs 0: at least 1 thread");
        return ExitCode::from(2);
    }
    let plan = match Plan::load(&file) {
        Ok(p) => p,
        Err(e) => {
            eprint!("{}", config::render_all(&e));
            eprintln!("error: {} has problems; nothing was run", file.display());
            return ExitCode::from(2);
        }
    };
    let out = args
        .out
        .unwrap_or_else(|| default_out(&plan.definition.name));
    let _ = ctrlc::set_handler(|| INTERRUPT.store(true, std::sync::atomic::Ordering::Relaxed));
    let opts = Options {
        out: out.clone(),
        shard,
        jobs: args.jobs,
        progress: std::io::stderr().is_terminal(),
        keep_free: (args.keep_free * 1e9) as u64,
    };
    match runner::run(&plan, &opts) {
        Ok(o) => report(&plan.definition.name, &out, &o, Some(shard)),
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn merge(dirs: &[PathBuf], out: Option<PathBuf>) -> ExitCode {
    let out = match out {
        Some(o) => o,
        None => match runner::read_definition(&dirs[0]) {
            Ok(Some(d)) => default_out(&d.name),
            Ok(None) => {
                eprintln!(
                    "error: {} has no plan.json: not a sweep output folder",
                    dirs[0].display()
                );
                return ExitCode::from(2);
            }
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(2);
            }
        },
    };
    match runner::merge(dirs, &out) {
        Ok(o) => {
            let name = runner::read_definition(&out)
                .ok()
                .flatten()
                .map_or_else(String::new, |d| d.name);
            report(&name, &out, &o, None)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

/// Sweeps with more cells than this print where their per-cell rates are instead of the rates.
const MAX_CELL_LINES: usize = 16;

fn report(name: &str, out: &Path, o: &Outcome, shard: Option<Shard>) -> ExitCode {
    for w in &o.warnings {
        eprintln!("warning: {w}");
    }
    for m in &o.missing_metrics {
        eprintln!("warning: metric `{m}` is in no run's summary.json");
    }
    let shard = match shard {
        Some(s) if s.count > 1 => format!(" in shard {}/{}", s.index, s.count),
        _ => String::new(),
    };
    let run_now = if shard.is_empty() && o.ran == 0 && o.skipped == 0 {
        String::new()
    } else {
        format!(" ({} run now, {} skipped as done)", o.ran, o.skipped)
    };
    println!(
        "sweep {name}: {}/{} runs done{shard}{run_now}, {} succeeded, {} failed{}{}, {:.2} s wall",
        o.done.min(o.in_shard.max(o.done)),
        o.in_shard,
        o.done - o.failed,
        o.failed,
        if o.errors > 0 {
            format!(" ({} could not run: see their run files)", o.errors)
        } else {
            String::new()
        },
        match (o.logged, o.log_bytes) {
            (0, 0) => String::new(),
            (0, b) => format!(", {} of logs written", human_bytes(b)),
            (n, b) => format!(", {n} failed runs logged ({})", human_bytes(b)),
        },
        o.wall_time
    );
    // One line per cell for small sweeps; a grid's rates are in cells.csv.
    if o.cells.len() <= MAX_CELL_LINES {
        for line in &o.cells {
            println!("  {line}");
        }
    } else {
        println!(
            "  {} cells: their success rates and 95 % intervals are in {}",
            o.cells.len(),
            out.join("cells.csv").display()
        );
    }
    // The last line is the table's path, for scripts; not a table that is not there.
    if o.results_written {
        println!("{}", out.join("results.csv").display());
    }
    if o.interrupted {
        eprintln!("interrupted: rerun the same command to resume");
        return ExitCode::from(1);
    }
    let stopped = match (o.not_started, o.not_logged) {
        (0, 0) => String::new(),
        (n, 0) => format!("; the sweep stopped there, with {n} runs not started"),
        (0, n) => format!("; the sweep stopped there, with {n} failed runs not logged"),
        (n, l) => format!(
            "; the sweep stopped there, with {n} runs not started and {l} failed runs not logged"
        ),
    };
    if let Some(why) = &o.disk_full {
        eprintln!(
            "error: {why}{stopped}; once there is room, the same command runs what is missing"
        );
        return ExitCode::from(1);
    }
    if !o.warnings.is_empty() {
        // A run whose record was not written runs again on the next call.
        eprintln!(
            "error: {} of the sweep's files could not be written (above){stopped}; once that is \
             mended, the same command runs what is missing",
            o.warnings.len()
        );
        return ExitCode::from(1);
    }
    ExitCode::SUCCESS
}
