//! `ctl convert-trajectory IN.json OUT.json`: convert a decoded dairlib DIRCON trajectory into
//! the project's trajectory format (`tasks/trajectories/README.md`), keeping every number.
//!
//! The output is read back and checked before the command reports success. Errors (missing
//! file, not JSON, not a DIRCON trajectory) name the file and exit with code 2.

use crate::reference::convert::{convert_dairlib_file, ConvertOptions};
use crate::reference::{Trajectory, TrajectoryFile};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `ctl convert-trajectory`.
#[derive(Debug, clap::Args)]
pub struct ConvertArgs {
    /// The decoded dairlib trajectory (JSON).
    input: PathBuf,
    /// The file to write.
    output: PathBuf,
    /// Trajectory name (default: the output file's stem).
    #[arg(long)]
    name: Option<String>,
    /// Mode names, comma separated, replacing the recognised ones.
    #[arg(long, value_delimiter = ',')]
    modes: Option<Vec<String>>,
    /// Robot file name replacing the recognised one.
    #[arg(long)]
    robot: Option<String>,
}

fn convert(args: &ConvertArgs) -> Result<String, crate::reference::ReferenceError> {
    let name = args.name.clone().unwrap_or_else(|| {
        args.output
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    let options = ConvertOptions {
        name,
        mode_names: args.modes.clone(),
        robot: args.robot.clone(),
    };
    let file = convert_dairlib_file(&args.input, &options)?;
    // Check before writing: the result must load as a trajectory.
    let out = args.output.display().to_string();
    let traj = Trajectory::from_file(&file, &out)?;
    file.write(&args.output)?;
    let back = TrajectoryFile::read(&args.output)?;
    if back != file {
        return Err(crate::reference::ReferenceError::Invalid {
            file: out,
            message: "the written file does not read back identically".into(),
        });
    }
    let modes: Vec<String> = traj
        .modes()
        .iter()
        .map(|m| format!("{} {}-{} s", m.name, m.start, m.end))
        .collect();
    let impacts: Vec<String> = traj.impact_times().iter().map(|t| t.to_string()).collect();
    Ok(format!(
        "wrote {}: {} modes ({}); impacts at [{}] s{}",
        args.output.display(),
        modes.len(),
        modes.join(", "),
        impacts.join(", "),
        match traj.periodic() {
            Some((p, _)) => format!("; periodic, period {p} s"),
            None => String::new(),
        }
    ))
}

/// Runs `ctl convert-trajectory`.
pub(crate) fn run(args: ConvertArgs) -> ExitCode {
    match convert(&args) {
        Ok(summary) => {
            let _ = writeln!(std::io::stdout(), "{summary}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "ctl convert-trajectory: {e}");
            ExitCode::from(2)
        }
    }
}
