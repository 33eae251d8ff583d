//! Command-line interface (clap derive). The only module that prints and chooses exit codes.

use clap::{Parser, Subcommand};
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
    /// Check robot, task and gains TOML files and report every problem.
    Validate {
        /// Files or folders (default: robots/ tasks/ gains/).
        paths: Vec<std::path::PathBuf>,
    },
    /// Run a task in the simulator and write runs/<task>-<UTC stamp>/.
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
