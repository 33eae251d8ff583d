//! The seam between a controller pipeline and the world (architecture.md, "Plant").
//!
//! Implemented by the simulator (the simulator (`sim::Simulator`)) and, later, the hardware endpoint.
//! A pipeline sees only [`Observation`]s and sends torque commands; it cannot tell the two apart
//! except through timing.

use nalgebra::DVector;

/// What a plant reports: time and measured state, in the plant's own coordinates (named by
/// [`Plant::q_names`] and [`Plant::v_names`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Time (s): simulated or wall-clock since start.
    pub t: f64,
    /// Configuration (nq).
    pub q: DVector<f64>,
    /// Velocity (nv).
    pub v: DVector<f64>,
}

/// A world that takes torques and gives measured state.
pub trait Plant {
    /// Current time (s).
    fn time(&self) -> f64;
    /// Names of the configuration coordinates.
    fn q_names(&self) -> &[String];
    /// Names of the velocity coordinates.
    fn v_names(&self) -> &[String];
    /// Names of the actuators, in command order.
    fn actuator_names(&self) -> &[String];
    /// The newest measured state.
    fn observe(&self) -> Observation;
    /// Sends a torque command (one entry per actuator, N m), issued at the plant's current time.
    fn command(&mut self, u: &[f64]);
    /// Advances the world until time `t` (s).
    fn advance_to(&mut self, t: f64);
}
