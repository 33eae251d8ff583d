//! Controllers: the operational space controller and its impact handling (Diss. 3.3, ch. 4).
//!
//! Uses only [`crate::model`] and [`crate::plant`] (`tests/layering.rs`).

pub mod osc;
