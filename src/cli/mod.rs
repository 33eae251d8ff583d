//! Command-line interface (clap derive). The only module that prints and chooses exit codes.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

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
}

/// Entry point used by `src/main.rs`.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Validate { paths } => validate::run(paths),
    }
}
