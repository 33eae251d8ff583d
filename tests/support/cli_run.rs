//! Runs `ctl run --quiet --duration D --out DIR TASK` as a process in a fresh temporary folder,
//! for the tests of commands that read run folders (`plot-speed`, `plot-tray`); included with
//! `#[path = "support/cli_run.rs"] mod cli_run;`.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The `ctl` binary under test.
pub fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_ctl")
}

/// Runs `task` for `duration` seconds into a fresh `$TMP/<name>-<pid>`; returns that folder
/// (for the caller to remove) and the run folder `ctl run` printed.
pub fn short_run(name: &str, task: &Path, duration: &str) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let o = Command::new(exe())
        .args(["run", "--quiet", "--duration", duration, "--out"])
        .arg(&dir)
        .arg(task)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let run_dir = PathBuf::from(stdout.trim().lines().last().unwrap());
    (dir, run_dir)
}
