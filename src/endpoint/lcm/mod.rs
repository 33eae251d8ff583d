//! LCM in Rust, with no C library: marshalling with fingerprints computed by lcm-gen's hash
//! rules ([`schema`], [`codec`], [`types`]), and the providers `udpm://` (UDP multicast with
//! LC02/LC03 framing and reassembly, [`udpm`]), `memq://` (in-process) and `file://` (lcmlog
//! record and playback, [`lcmlog`]) behind one handle, [`Lcm`] ([`transport`]).
//!
//! Implements ecosystem.md §1 (wire format §1.2-1.4, fingerprints §1.5, golden vectors §1.6,
//! dairlib types §1.7, single-host multicast §1.8), byte-compatible with liblcm 1.5.3 and
//! dairlib's `lcmt_robot_output`, `lcmt_robot_input`, `lcmt_object_state` and `lcmt_osc_output`, so `ctl` can be
//! any process of the lab's LCM stack (Diss. 3.4.4, 5.6).

pub mod codec;
pub mod lcmlog;
pub mod schema;
pub mod transport;
pub mod types;
pub mod udpm;

pub use codec::{DecodeError, EncodeError};
pub use transport::{Lcm, Received, TransportError, Url};
pub use types::{
    LcmMessage, ObjectState, OscOutput, OscQpOutput, OscTrackingData, RobotInput, RobotOutput,
    SupervisorCommand,
};
