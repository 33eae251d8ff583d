//! `ctl validate [PATH...]`: check robot, task and gains files and print every problem.
//!
//! Implements issue #2, section 3: each problem as `file:line:col: what is wrong (expected)`
//! with the offending line underlined, on stderr, then a summary line; exit 1 if there are
//! problems. Clean: the summary (`checked 12 files (5 robots, 2 tasks, 5 gains): no problems`)
//! on stdout and exit 0. Without arguments it checks `robots/`, `tasks/` and `gains/` of the
//! current folder.

use crate::config::{render_all, validate_paths};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// The folders checked when no path is given.
const DEFAULT_FOLDERS: [&str; 3] = ["robots", "tasks", "gains"];

/// Runs `ctl validate` on `paths` (default: the folders of [`DEFAULT_FOLDERS`] that exist).
pub(crate) fn run(paths: Vec<PathBuf>) -> ExitCode {
    let paths = if paths.is_empty() {
        let found: Vec<PathBuf> = DEFAULT_FOLDERS
            .iter()
            .map(PathBuf::from)
            .filter(|p| p.is_dir())
            .collect();
        if found.is_empty() {
            let _ = writeln!(
                std::io::stderr(),
                "ctl validate: no robots/, tasks/ or gains/ folder here; give the files or folders to check"
            );
            return ExitCode::from(2);
        }
        found
    } else {
        paths
    };
    let report = validate_paths(&paths);
    if report.is_clean() {
        // A closed stdout (broken pipe) is not an error.
        let _ = writeln!(std::io::stdout(), "{}", report.summary());
        ExitCode::SUCCESS
    } else {
        let mut err = std::io::stderr().lock();
        let _ = writeln!(err, "{}", render_all(&report.errors()));
        let _ = writeln!(err, "{}", report.summary());
        ExitCode::from(1)
    }
}
