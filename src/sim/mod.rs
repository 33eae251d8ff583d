//! The contact simulator: time-stepping multibody dynamics with convex (SAP-style) contact,
//! loop closures, springs, joint limits and actuator models (Diss. 3.4; contact-sim.md).
//!
//! Stages, as files: [`geometry`] (closed-form signed distances), [`sap`] (the convex contact
//! step: friction cones, lagged Hunt-Crossley, holonomic rods, joint limits; Newton with exact
//! line search), [`actuator`] (torque-speed curve and command delay), [`world`] (the scene as
//! plain data) and [`simulator`] (one step: dynamics, free motion, constraints, solve,
//! integration on the manifold). The simulator implements [`crate::plant::Plant`].

pub mod actuator;
pub mod geometry;
pub mod sap;
pub mod simulator;
pub mod world;

pub use simulator::{ContactReport, SimError, Simulator, StepStats};
pub use world::World;
