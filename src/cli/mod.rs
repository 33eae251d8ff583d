//! Command-line interface (clap derive). The only module that prints and chooses exit codes.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod convert;
mod inspect;
mod run;
mod run_lcs;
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
    /// Print model quantities (for cross-checking against other libraries).
    #[command(subcommand)]
    Inspect(inspect::InspectCommand),
    /// Convert a decoded dairlib DIRCON trajectory (JSON) into the project's format.
    ConvertTrajectory(convert::ConvertArgs),
}

/// Entry point used by `src/main.rs`.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Validate { paths } => validate::run(paths),
        Command::Run(args) => run::run(args),
        Command::Inspect(cmd) => inspect::run(cmd),
        Command::ConvertTrajectory(args) => convert::run(args),
    }
}
