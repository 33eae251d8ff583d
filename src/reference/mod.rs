//! Reference trajectories: the project's trajectory format, its conversion from dairlib's
//! DIRCON output, and their evaluation for the controllers' reference generators.
//!
//! Implements the reference side of Diss. 4.4 (the five-link walking gait) and 4.5.1 (the Cassie
//! jumps: "the target trajectory is generated using the full order model"; the mode switch
//! times are the FSM's nominal impact times).
//!
//! | file | what |
//! |---|---|
//! | [`format`](mod@format) | the JSON file format (`tasks/trajectories/README.md`), read and write |
//! | [`convert`] | decoded dairlib `lcmt_saved_traj` JSON → the format (`ctl convert-trajectory`) |
//! | [`spline`] | piecewise cubic Hermite splines, first-order holds |
//! | [`trajectory`] | a loaded trajectory: modes, lookup by time and name, maps to a model's order, floating-base orientation and ω |
//! | [`command`] | operator command schedules (velocity, yaw rate) for the running controller |
//! | [`raibert`] | the Raibert footstep law of the running controller, Diss. (4.21) |
//! | [`swing_foot`] | the running swing-foot quadratic with swing-leg retraction, Diss. 4.6.2 |
//! | [`gait`] | the five-link biped's periodic gait: joint targets, stance leg, nominal impacts |
//!
//! Conventions as in the crate root: coordinates by name (`base_qw .. base_z`,
//! `base_wx .. base_vz`, joints by URDF name, velocities `<joint>dot`), SI units, floating-base
//! angular velocity in the world frame.

pub mod command;
pub mod convert;
pub mod format;
pub mod gait;
pub mod raibert;
pub mod spline;
pub mod swing_foot;
pub mod trajectory;

pub use format::TrajectoryFile;
pub use gait::{GaitImpact, JointTargets, Leg, PeriodicGait, FIVE_LINK_JOINTS};
pub use spline::{CubicHermite, FirstOrderHold, Sample};
pub use trajectory::{
    angular_velocity_world, BaseOrientation, Coordinate, FloatingBase, Mode, Part, StateMap,
    StateSample, Trajectory,
};

/// Errors reading, converting or using a trajectory.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReferenceError {
    /// The file could not be read or written.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not valid JSON of the expected shape.
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// What is wrong, with the JSON path and line when known.
        message: String,
    },
    /// The file parses but its contents are inconsistent.
    #[error("{file}: {message}")]
    Invalid {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// Coordinates a user needs are not in the trajectory.
    #[error("{trajectory}: no coordinate(s) {}", names.join(", "))]
    MissingCoordinates {
        /// The trajectory's file.
        trajectory: String,
        /// Every missing name.
        names: Vec<String>,
    },
    /// Knot data that cannot form a spline.
    #[error("{message}")]
    Spline {
        /// What is wrong.
        message: String,
    },
}
