//! `ctl`: model-based control of dynamic robots through contact.
//!
//! The crate implements the methods of W. Yang, "Controlling Contact Transitions for Dynamic
//! Robots" (UPenn, 2024), cited below as *Diss.* with its equation and table numbers.
//!
//! Data flow (see `ARCHITECTURE.md`): config (TOML, validated) -> models (controller model,
//! simulation world) -> pipeline (FSM, references, OSC, C3) -> plant (simulator | endpoint) -> log.
//!
//! Layers, lowest first: [`model`] (spatial algebra, URDF, dynamics) < [`sim`] < [`config`] <
//! [`task`] < [`sweep`] < [`cli`]; [`reference`](mod@reference) (trajectories; uses [`model`]) and
//! [`control`] (FSM; uses [`model`], [`plant`]) sit beside [`sim`]. Lower layers never import
//! higher ones (`tests/layering.rs`). [`log`] (the MCAP run recorder) imports nothing of the
//! crate, so every layer may use it.
//!
//! Conventions: SI units. Floating base q = [qw, qx, qy, qz, x, y, z] and
//! v = [ωx, ωy, ωz, vx, vy, vz], angular and linear velocity both in the world frame (Diss. 3.1.1).
//! Spatial vectors are angular first. Coordinates are named: `base_qw .. base_z`,
//! `base_wx .. base_vz`, joints by URDF name, velocities `<joint>dot`.

pub mod cli;
pub mod config;
pub mod control;
pub mod endpoint;
pub mod log;
pub mod model;
pub mod plant;
pub mod reference;
pub mod sim;
pub mod sweep;
pub mod task;
