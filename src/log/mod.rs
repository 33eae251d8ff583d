//! Run recorder: every component hands named signals to one [`Recorder`], which owns the run's
//! MCAP file (`run.mcap`).
//!
//! The file is chunked and compressed (zstd by default), with JSON messages under JSON Schemas
//! (MCAP encodings `json` / `jsonschema`), so Foxglove plots every field without plugins and
//! renders the well-known types (`foxglove.FrameTransforms` on `/tf` moves the URDF in the 3D
//! panel, `foxglove.Log` on `/events` fills the Log panel). Log and publish times are the
//! *simulated* time in nanoseconds; nothing in a message depends on the host unless the caller
//! puts it there (the `wall` field of `/time`).
//!
//! Usage, in the order a run does it:
//! 1. [`Recorder::create`] with [`RecorderOptions`];
//! 2. register every channel up front with [`Recorder::channel`] (or
//!    [`Recorder::channel_with_period`] to decimate, e.g. `/tf` every 10 ms), getting a typed
//!    [`Channel`] handle; attach the URDF and config ([`Recorder::attach`]) and run metadata
//!    ([`Recorder::metadata`]);
//! 3. each step, [`Recorder::write`] with the handle, the simulated time and a borrowed view of the
//!    values ([`Recorder::due`] says beforehand whether a decimated channel will take it);
//! 4. [`Recorder::finish`] writes the summary and index. Dropping an unfinished recorder finishes
//!    it too (ignoring errors), so a run that unwinds still leaves an indexed file.
//!
//! Crash safety: chunks are closed at step boundaries every [`RecorderOptions::flush_period`] of
//! simulated time and whenever [`RecorderOptions::chunk_bytes`] of messages have accumulated. A
//! chunk is built in memory and written whole, so a killed process leaves a file that ends after
//! its last complete chunk (with the writer thread, minus what was still queued for it);
//! [`read_log`] reads such a file up to there and says it was not finished. Chunk boundaries
//! depend only on the messages and their times, and the writer thread does not change the bytes:
//! the same run gives the same file.
//!
//! ```no_run
//! use ctl::log::{topics, NamedValues, NamedValuesLayout, Recorder, RecorderOptions, State};
//! use ctl::log::{StateLayout, StateSample};
//!
//! # fn main() -> Result<(), ctl::log::LogError> {
//! let mut rec = Recorder::create("run.mcap", RecorderOptions::default())?;
//! let layout = StateLayout::new(&["base_z", "knee"], &["base_vz", "kneedot"])?;
//! let state = rec.channel::<State>(topics::STATE, layout)?;
//! let torque = rec.channel::<NamedValues>(
//!     topics::TORQUE_APPLIED,
//!     NamedValuesLayout::torques(&["knee_motor"])?,
//! )?;
//! rec.attach("robot.urdf", "application/xml", b"<robot name=\"r\"/>")?;
//! for k in 1..=1000 {
//!     let t = k as f64 * 1e-3;
//!     rec.write(&state, t, StateSample { q: &[0.9, 0.1], v: &[0.0, 0.0] })?;
//!     rec.write(&torque, t, &[1.5])?;
//! }
//! rec.finish()?;
//! # Ok(())
//! # }
//! ```
//!
//! Standard topics are in [`topics`]. The message kinds and their schemas are in [`message`].
//! This module depends on nothing else in the crate.

pub mod live;
pub mod message;
pub mod read;
pub mod recorder;

mod json;
mod sink;

pub use message::{
    ContactSample, Contacts, Description, Event, FrameTransforms, FramesLayout, JointSample,
    JointStates, Json, JsonLayout, Level, Log, Message, NamedValues, NamedValuesLayout, Names,
    RobotDescription, State, StateLayout, StateSample, Time, TimeSample,
};
pub use read::{
    for_each_message, read_log, read_messages, AttachmentReport, ChannelReport, LogReport,
    LoggedMessage,
};
pub use recorder::{Channel, Compression, RecordStats, Recorder, RecorderOptions};

use std::path::PathBuf;

/// The standard topics of a run log.
pub mod topics {
    /// Simulation clock, `ctl.Time`, every step.
    pub const TIME: &str = "/time";
    /// Generalized positions and velocities, `ctl.State`.
    pub const STATE: &str = "/state";
    /// Torques the controller asked for, `ctl.Torques`.
    pub const TORQUE_COMMANDED: &str = "/torque/commanded";
    /// Torques the actuator model applied (delayed, clipped), `ctl.Torques`.
    pub const TORQUE_APPLIED: &str = "/torque/applied";
    /// Contact candidates, `ctl.Contacts`.
    pub const CONTACTS: &str = "/contacts";
    /// Link poses, `foxglove.FrameTransforms`.
    pub const TF: &str = "/tf";
    /// Joint positions, velocities and efforts, `foxglove.JointStates`.
    pub const JOINT_STATES: &str = "/joint_states";
    /// Events and faults, `foxglove.Log`.
    pub const EVENTS: &str = "/events";
    /// The URDF, `foxglove.RobotDescription`, written once.
    pub const ROBOT_DESCRIPTION: &str = "/robot_description";
}

/// Errors of the recorder and the log reader.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The log file could not be created, written or read.
    #[error("log file {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The MCAP library refused a record or could not parse one.
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A message could not be encoded as JSON.
    #[error("JSON encoding: {0}")]
    Json(serde_json::Error),
    /// A channel layout is invalid (empty or repeated names, bad schema).
    #[error("invalid channel layout: {0}")]
    Layout(String),
    /// Written values do not match the channel's layout.
    #[error("topic `{topic}`: `{field}` has {found} entries but the channel has {expected} names")]
    Length {
        /// The channel's topic.
        topic: String,
        /// Which field of the message.
        field: &'static str,
        /// Number of names in the layout.
        expected: usize,
        /// Number of values given.
        found: usize,
    },
    /// A time that is negative, not finite, or too large for nanoseconds in a `u64`.
    #[error("time {0} s is not a valid simulated time (finite, >= 0, < 584 years)")]
    Time(f64),
    /// Two channels with the same topic, or an empty topic.
    #[error("topic `{0}` is empty or registered twice")]
    Topic(String),
    /// A channel handle used with a recorder other than the one that made it.
    #[error("topic `{0}`: the channel handle belongs to another recorder")]
    ForeignChannel(String),
    /// An invalid [`RecorderOptions`] value.
    #[error("invalid recorder option: {0}")]
    Options(String),
    /// The writer thread failed (the text is its error) or stopped.
    #[error("log writer: {0}")]
    Writer(String),
    /// The recorder was already finished.
    #[error("the recorder is finished")]
    Finished,
}

impl LogError {
    /// Fills in the topic of a [`LogError::Length`] raised while encoding.
    fn on_topic(self, name: &str) -> Self {
        match self {
            Self::Length {
                field,
                expected,
                found,
                ..
            } => Self::Length {
                topic: name.to_owned(),
                field,
                expected,
                found,
            },
            other => other,
        }
    }
}
