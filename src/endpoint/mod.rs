//! The hardware endpoint: the robot reached over LCM, as the lab's stack does (Diss. 3.4.4,
//! Fig. 3.1; 5.6): a bridge process publishes the robot's state as `lcmt_robot_output` and
//! applies torques received as `lcmt_robot_input`.
//!
//! - [`lcm`]: the LCM wire format, fingerprints and providers (ecosystem.md §1);
//! - [`supervisor`]: the safety supervisor between the controller and the robot (torque clamp,
//!   joint-velocity trip, stale-state timeout, rejected messages, latched safe mode, e-stop;
//!   ecosystem.md §3.2, dairlib's `InputSupervisor`).
//!
//! Uses only [`crate::plant`] and [`crate::log`] (tests/layering.rs).

pub mod lcm;
pub mod robot;
pub mod supervisor;
