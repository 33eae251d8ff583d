//! Command-line interface (clap derive). The only module that prints and chooses exit codes.

use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

mod convert;
mod endpoint;
mod inspect;
mod plot_speed;
mod plot_tray;
mod run;
mod run_lcs;
mod sweep;
mod tray_plan;
mod validate;

/// Model-based control of dynamic robots through contact.
#[derive(Debug, Parser)]
#[command(name = "ctl", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Check robot, task, gains and sweep TOML files and report every problem.
    Validate {
        /// Files or folders (default: robots/ tasks/ gains/ sweeps/).
        paths: Vec<std::path::PathBuf>,
    },
    /// Run a task in the simulator and write runs/<task>-<UTC stamp>/.
    ///
    /// Exit code 0: the run completed and its folder is whole; 1: it ended early (a fall, a
    /// fault, Ctrl-C) or its log could not be written whole (a full disk); 2: bad input or a
    /// folder that could not be written, with the file named.
    Run(run::RunArgs),
    /// Run a parameter study (cells x trials in parallel) and tabulate and plot it.
    Sweep(sweep::SweepArgs),
    /// Run a task's simulation as the robot process over LCM (state out, torques in).
    ServeSim(endpoint::ServeArgs),
    /// Print model quantities (for cross-checking against other libraries).
    #[command(subcommand)]
    Inspect(inspect::InspectCommand),
    /// Plot the running speed study (Diss. Fig. 4.15) from running tasks' runs.
    PlotSpeed(plot_speed::PlotSpeedArgs),
    /// Plot a tray run's trajectories (Diss. Figs. 5.9, 5.11): tray, end effector, targets.
    PlotTray(plot_tray::PlotTrayArgs),
    /// Convert a decoded dairlib DIRCON trajectory (JSON) into the project's format.
    ConvertTrajectory(convert::ConvertArgs),
}

/// Whether a run's `run.mcap` in `dir` is whole; if not, says why on stderr, even with
/// `--quiet`: a script must not take a run whose log was lost (a full disk) for a good one.
fn log_whole(dir: &Path, log_error: Option<&str>) -> bool {
    if let Some(e) = log_error {
        eprintln!("error: {}: {e}", dir.join("run.mcap").display());
    }
    log_error.is_none()
}

/// A run's `summary.json` as JSON, with the file read: `path` is the run folder or the file
/// itself. Errors name the file.
fn read_summary(path: &Path) -> Result<(PathBuf, serde_json::Value), String> {
    let file = if path.is_dir() {
        path.join("summary.json")
    } else {
        path.to_path_buf()
    };
    let text = std::fs::read_to_string(&file).map_err(|e| format!("{}: {e}", file.display()))?;
    let v = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", file.display()))?;
    Ok((file, v))
}

/// Entry point used by `src/main.rs`.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Validate { paths } => validate::run(paths),
        Command::Run(args) => run::run(args),
        Command::Sweep(args) => sweep::run(args),
        Command::ServeSim(args) => endpoint::serve(args),
        Command::Inspect(cmd) => inspect::run(cmd),
        Command::ConvertTrajectory(args) => convert::run(args),
        Command::PlotSpeed(args) => plot_speed::run(args),
        Command::PlotTray(args) => plot_tray::run(args),
    }
}
