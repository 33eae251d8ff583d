//! The contact simulator.
//!
//! For now only the numerical core of its step: [`sap`], the convex SAP contact solver that turns
//! a dynamics matrix, a free-motion velocity and constraint Jacobians into next-step velocities
//! and impulses (contact-sim.md §3). Geometry, multibody assembly and integration are built on
//! top of it.

pub mod sap;
