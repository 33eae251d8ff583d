//! Controllers: the building blocks of the operational space controller (Diss. §3.3).
//!
//! Layering: `control` uses only [`crate::model`] and [`crate::plant`] (`tests/layering.rs`).
//!
//! - [`qp`]: a dense, warm-started QP solver for the OSC's QP shape (Diss. (3.18)–(3.25)), with
//!   clarabel as the reference.

pub mod qp;
