//! Configuration files: robot, task and gains TOML schemas, loading and validation with spans.
//!
//! Implements issue #2, sections 2 and 3:
//! * [`load_robot`], [`load_task`] (with `--set key.path=value` overrides), [`load_gains`]:
//!   parse, check and resolve a file and the files it references (paths relative to the file
//!   that contains them; absolute afterwards). Robot data follows Diss. 3.1-3.4 (reflected
//!   inertia eq. 3.26-3.27, torque-speed curve and delay 3.4.3); gains follow Diss. Tables
//!   4.6-4.9 and 5.3-5.4.
//! * [`load_sweep`]: a parameter-study file for `ctl sweep` ([`SweepConfig`]).
//! * [`validate_paths`]: what `ctl validate` runs; every problem of every file, each located
//!   as `file:line:col` with the offending span ([`ConfigError`], [`render`]).
//!
//! Problem collection: the TOML parser's spanned tree gives byte spans for every key and value;
//! typed deserialization (serde, `deny_unknown_fields`) is repeated after repairing each
//! problem so that all unknown keys and type errors are found, then semantic checks (ranges,
//! lengths, names against the URDF via urdf-rs) run on the typed value. The schemas are
//! documented on their types: [`RobotConfig`], [`TaskConfig`], [`GainsConfig`].

mod check;
pub(crate) mod document;
mod error;
mod gains;
mod lcs;
mod loader;
mod overrides;
mod report;
mod robot;
mod sweep;
mod task;
mod urdf_names;
pub(crate) mod validate;
mod values;

pub use error::{ConfigError, ConfigErrors};
pub use gains::{
    BlockWeights, C3Gains, ContactModelName, GainsConfig, ImpactInvariance, LcsCoordinates,
    ObjectiveKind, OscGains, OscObjective, RelativeTo, RunningGait, ScaledDiag, TrayLcsModel,
    WallBox, Workspace, STANCE_FOOT,
};
pub use lcs::{
    CostMatrix, LcsC3, LcsCost, LcsInitial, LcsMatrices, LcsSuccess, LcsTaskConfig, ProjectionName,
    Rows, TerminalCost,
};
pub use loader::ConfigKind;
pub use report::{render, render_all};
pub use robot::{
    Actuator, BaseKind, Contact, LcmConfig, LoopClosure, NamedFrame, RobotConfig, SafeModeKind,
    SafetyConfig, Spring, QUATERNION_NORM_TOLERANCE,
};
pub use sweep::{
    linspace, load_sweep, lookup, value_text, HeatmapConfig, SuccessCriterion, SweepConfig,
    SweepLog, SweepParameter, FILE_KEYS as SWEEP_FILE_KEYS,
};
pub use task::{
    CommandKnotConfig, ContactLawKind, ControllerConfig, ControllerKind, IdleTimer, InitialNoise,
    InitialState, JointPdConfig, LoadedTask, ObjectShape, OscControllerConfig, OscStateConfig,
    Perturbation, RunControllerConfig, SimSettings, SuccessConfig, TargetXy, TaskConfig,
    TrayControllerConfig, TrayTargetConfig, WorldBox, WorldConfig, WorldObject,
    DEFAULT_HUNT_CROSSLEY_DISSIPATION,
};
pub use validate::{validate_path, validate_paths, FileReport, Report};
pub use values::{Diag, PerJoint};

use loader::{Loaded, Loader};
use std::path::Path;

/// Loads a robot file: checks it, resolves and reads its URDF.
pub fn load_robot(path: impl AsRef<Path>) -> Result<RobotConfig, ConfigErrors> {
    match Loader::load_one(path.as_ref(), ConfigKind::Robot, &[])? {
        Loaded::Robot(r) => Ok(*r),
        _ => Err(ConfigErrors::default()),
    }
}

/// Loads a gains file (and the robot file it names).
pub fn load_gains(path: impl AsRef<Path>) -> Result<GainsConfig, ConfigErrors> {
    match Loader::load_one(path.as_ref(), ConfigKind::Gains, &[])? {
        Loaded::Gains(g) => Ok(*g),
        _ => Err(ConfigErrors::default()),
    }
}

/// Loads a task file with `overrides` (`(key.path, value)` pairs, see [`parse_set`]) applied
/// before it is checked, and the robot, controller-robot and gains files it names.
pub fn load_task(
    path: impl AsRef<Path>,
    overrides: &[(String, String)],
) -> Result<LoadedTask, ConfigErrors> {
    match Loader::load_one(path.as_ref(), ConfigKind::Task, overrides)? {
        Loaded::Task(t) => Ok(*t),
        Loaded::LcsTask(_) => Err(document::single(ConfigError::whole_file(
            path.as_ref(),
            "this is an LCS task (model = \"lcs\"): load it with load_lcs_task",
        ))),
        _ => Err(ConfigErrors::default()),
    }
}

/// Loads an LCS task file (`model = "lcs"`, [`LcsTaskConfig`]) with `overrides` applied.
pub fn load_lcs_task(
    path: impl AsRef<Path>,
    overrides: &[(String, String)],
) -> Result<LcsTaskConfig, ConfigErrors> {
    match Loader::load_one(path.as_ref(), ConfigKind::Task, overrides)? {
        Loaded::LcsTask(t) => Ok(*t),
        _ => Err(ConfigErrors::default()),
    }
}

/// True if the file at `path` is a task with `model = "lcs"` (it reads and parses the file;
/// false if it cannot).
pub fn is_lcs_task(path: impl AsRef<Path>) -> bool {
    document::Document::read(path.as_ref()).is_ok_and(|d| lcs::is_lcs(&d))
}

/// Splits a `--set` argument `key.path=value` at the first `=`.
pub fn parse_set(arg: &str) -> Result<(String, String), String> {
    match arg.split_once('=') {
        Some((k, v)) if !k.trim().is_empty() => Ok((k.trim().to_owned(), v.trim().to_owned())),
        _ => Err(format!("`{arg}` is not of the form key.path=value")),
    }
}

#[cfg(test)]
mod tests;
