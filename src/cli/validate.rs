//! `ctl validate [PATH...]`: check robot, task and gains files and print every problem.
//!
//! Implements issue #2, section 3: each problem as `file:line:col: what is wrong (expected)`
//! with the offending line underlined, on stderr, then a summary line; exit 1 if there are
//! problems. Clean: the summary (`checked 12 files (5 robots, 2 tasks, 5 gains): no problems`)
//! on stdout and exit 0. Without arguments it checks `robots/`, `tasks/`, `gains/` and
//! `sweeps/` of the current folder. Sweep files (those in a `sweeps/` folder, or elsewhere with
//! a top-level `task` key) get `ctl sweep`'s own check: the file, the task it names, and every
//! parameter value applied to that task.

use crate::config::{render_all, validate_paths, ConfigError, Report};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The folders checked when no path is given.
const DEFAULT_FOLDERS: [&str; 4] = ["robots", "tasks", "gains", "sweeps"];

/// Whether `path` is a sweep file: a `.toml` in a folder called `sweeps`, or one outside the
/// robot, task and gains folders whose top level names a `task` and has no task key of its own
/// (`duration`). A file that does not parse is left to the robot/task/gains check, which
/// reports the syntax error.
fn is_sweep(path: &Path) -> bool {
    let folder = path.parent().and_then(Path::file_name);
    if folder.is_some_and(|n| n == "sweeps") {
        return true;
    }
    if folder.is_some_and(|n| ["robots", "tasks", "gains"].iter().any(|k| n == *k)) {
        return false;
    }
    std::fs::read_to_string(path)
        .ok()
        .and_then(|text| text.parse::<toml::Table>().ok())
        .is_some_and(|t| t.contains_key("task") && !t.contains_key("duration"))
}

/// Checks robot/task/gains files with [`validate_paths`] and sweep files with the sweep plan.
fn check(paths: &[PathBuf]) -> Report {
    let mut sweeps = Vec::new();
    let mut others = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut files = Vec::new();
            crate::config::validate::collect_tomls(p, 0, &mut files);
            let (s, o): (Vec<PathBuf>, Vec<PathBuf>) = files.into_iter().partition(|f| is_sweep(f));
            if s.is_empty() && o.is_empty() {
                others.push(p.clone()); // reported as an empty folder
            }
            sweeps.extend(s);
            others.extend(o);
        } else if p.is_file() && is_sweep(p) {
            sweeps.push(p.clone());
        } else {
            others.push(p.clone());
        }
    }
    let mut report = if others.is_empty() {
        Report::default()
    } else {
        validate_paths(&others)
    };
    for f in sweeps {
        let errors = match crate::sweep::Plan::load(&f) {
            Ok(_) => Default::default(),
            Err(e) if e.errors.is_empty() => {
                crate::config::document::single(ConfigError::whole_file(&f, "cannot be checked"))
            }
            Err(e) => e,
        };
        report.add_sweep(&f, errors);
    }
    report
}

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
                "ctl validate: no robots/, tasks/, gains/ or sweeps/ folder here; give the files or folders to check"
            );
            return ExitCode::from(2);
        }
        found
    } else {
        paths
    };
    let report = check(&paths);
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
