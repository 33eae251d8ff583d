//! The contact simulator: time-stepping multibody dynamics with convex (SAP-style) contact,
//! loop closures, springs, joint limits and actuator models.

pub mod actuator;
pub mod geometry;
