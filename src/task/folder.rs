//! The run folder writer shared by `ctl run` and `ctl sweep`: `resolved.toml`, the robot files
//! and URDFs the run used, `run.mcap` (opened on the first step, when the simulator's world
//! exists) and `summary.json`, so the folder reproduces the run.

use super::controller::TickDiagnostics;
use super::logging::{fill_osc_record, RunLogger};
use super::run::{self, Observer, RunOptions, Summary};
use super::TaskError;
use crate::config::LoadedTask;
use crate::endpoint::lcm::OscOutput;
use crate::log::recorder::Mirror;
use crate::log::Level;
use crate::sim::Simulator;
use std::path::{Path, PathBuf};

/// Why a run folder could not be written.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    /// A file of the folder could not be written.
    #[error("writing {0}: {1}")]
    Io(PathBuf, std::io::Error),
    /// `summary.json` could not be written; what it would have said went wrong (the run's
    /// faults, and a log that could not be written either, as on a full disk) is in the
    /// message.
    #[error("writing {}: {source}{}", path.display(), lost.iter().map(|f| format!("\n  {f}")).collect::<String>())]
    Summary {
        path: PathBuf,
        source: std::io::Error,
        /// The faults and the log's error, one line each.
        lost: Vec<String>,
    },
    /// The task could not be assembled.
    #[error("{0}")]
    Task(#[from] TaskError),
}

/// Writes `resolved.toml` and the robot files (and their URDFs) into `dir`; returns the
/// resolved TOML.
pub fn write_inputs(task: &LoadedTask, dir: &Path) -> Result<String, FolderError> {
    let resolved = task.resolved_toml().unwrap_or_default();
    let write = |name: &str, text: &str| {
        std::fs::write(dir.join(name), text).map_err(|e| FolderError::Io(dir.join(name), e))
    };
    write("resolved.toml", &resolved)?;
    for (name, r) in [
        ("robot.toml", Some(&task.robot)),
        ("controller_robot.toml", task.controller_robot.as_ref()),
    ] {
        if let Some(r) = r {
            if let Ok(text) = std::fs::read_to_string(&r.source) {
                write(name, &text)?;
            }
            write(
                &format!("{}.urdf", name.trim_end_matches(".toml")),
                &r.urdf_text,
            )?;
        }
    }
    Ok(resolved)
}

/// Observer that opens `run.mcap` on the first step and records every step, then forwards it.
struct Logged<'a> {
    inner: &'a mut dyn Observer,
    path: PathBuf,
    urdf: String,
    config: String,
    mirror: Option<Box<dyn Mirror>>,
    logger: Option<RunLogger>,
    open_error: Option<String>,
    /// Diagnostics of a tick before the log was open.
    pending: Option<(f64, OscOutput)>,
}

impl Observer for Logged<'_> {
    fn on_step(&mut self, sim: &Simulator, commanded: &[f64]) {
        if self.logger.is_none() && self.open_error.is_none() {
            match RunLogger::create(
                &self.path,
                sim,
                &self.urdf,
                &self.config,
                self.mirror.take(),
            ) {
                Ok(mut l) => {
                    l.event(0.0, Level::Info, "run started");
                    self.logger = Some(l);
                }
                Err(e) => self.open_error = Some(e.to_string()),
            }
        }
        if let Some(l) = self.logger.as_mut() {
            if let Some((t, msg)) = self.pending.take() {
                l.write_osc(t, &msg);
            }
            l.on_step(sim, commanded);
        }
        self.inner.on_step(sim, commanded);
    }

    fn on_tick(&mut self, t: f64, diag: &TickDiagnostics<'_>) {
        match self.logger.as_mut() {
            Some(l) => l.on_tick(t, diag),
            // The first tick comes before the first step opens the log: keep it.
            None => {
                let mut msg = OscOutput::default();
                fill_osc_record(&mut msg, t, diag);
                self.pending = Some((t, msg));
            }
        }
        self.inner.on_tick(t, diag);
    }
}

/// Runs `task` into the existing folder `dir`: writes the inputs, simulates with `observer`
/// seeing every step (after the logger), finishes the log with the run's faults and ending, and
/// writes `summary.json`. `mirror` also receives every logged message (`--live`).
pub fn run_in_folder(
    task: &LoadedTask,
    dir: &Path,
    observer: &mut dyn Observer,
    mirror: Option<Box<dyn Mirror>>,
) -> Result<Summary, FolderError> {
    let resolved = write_inputs(task, dir)?;
    let mut logged = Logged {
        inner: observer,
        path: dir.join("run.mcap"),
        urdf: task.robot.urdf_text.clone(),
        config: resolved,
        mirror,
        logger: None,
        open_error: None,
        pending: None,
    };
    let result = run::simulate(task, &RunOptions::default(), &mut logged);
    let (mut summary, _sim) = result?;
    summary.run_dir = Some(dir.display().to_string());
    if let Some(e) = logged.open_error.take() {
        summary.log_error = Some(format!("not written: {e}"));
    }
    if let Some(l) = logged.logger.as_mut() {
        let level = if summary.faults.is_empty() {
            Level::Info
        } else {
            Level::Error
        };
        for f in summary.faults.clone() {
            l.event(summary.duration, level, &f);
        }
        l.event(
            summary.duration,
            Level::Info,
            &format!("run ended: {:?}", summary.ending),
        );
        summary.log_error = l.finish();
    }
    let json = serde_json::to_string_pretty(&summary).unwrap_or_default();
    let path = dir.join("summary.json");
    std::fs::write(&path, json + "\n").map_err(|e| {
        let log = summary.log_error.iter().map(|l| format!("run.mcap: {l}"));
        let faults = summary.faults.iter().map(|f| format!("fault: {f}"));
        FolderError::Summary {
            path,
            source: e,
            lost: faults.chain(log).collect(),
        }
    })?;
    Ok(summary)
}
