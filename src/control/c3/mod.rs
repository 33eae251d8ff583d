//! C3, consensus complementarity control (Aydinoglu, Wei, Huang & Posa, T-RO 2024): the
//! contact-implicit MPC of Diss. §5.5.1 (problem 5.5–5.11) for a linear complementarity system,
//! following the reference implementation written out in `shared/design/c3.md`.
//!
//! - [`lcs`]: the LCS x_{k+1} = A x + B u + D λ + d, 0 ≤ λ ⊥ E x + F λ + H u + c ≥ 0
//!   (c3.md §1.1, Diss. eq. 5.6–5.9), its Lemke simulation and `scale_lcs` (§1.9).
//! - [`lemke`](mod@lemke): Lemke's method for the LCPs of the simulation and of the pinned λ₀ (§2.2).
//! - `qp_step` (private): the ADMM's QP step with the G-weighted consensus term
//!   (c3.md §2.2), on the dense Goldfarb–Idnani solver of [`crate::control::qp`], and
//!   `riccati` (private): the same QP by a Riccati recursion with a dual active set on the
//!   bounds, O(N) — the default ([`QpBackend`]), checked against the dense solver and Clarabel.
//! - [`projection`]: the per-knot projections (c3.md §2.3, §3): the exact big-M MIQP by
//!   branch-and-bound over QP relaxations (the reference; no Gurobi), the C3+ closed form
//!   (§3.2) and the QP relaxation C3QP (§3.1).
//! - [`solver`]: the ADMM (c3.md §2.4–2.7: dual update, ρ scaling of G, early termination
//!   after the QP step or after the projection), warm starts per sub-problem shifted in time
//!   (Diss. 5.5.3, c3.md §2.6), and the plan.
//! - [`lcs_factory`]: an LCS knot from a linearised model and its contacts (c3.md §1.2–1.5:
//!   semi-implicit Euler, Anitescu or Stewart–Trinkle, Diss. 5.5.2).
//! - [`tray`], [`contact_geometry`]: the Franka tray MPC model of Diss. §5.4.1 (Fig. 5.4) with
//!   closed-form contact geometry, and the quaternion target handling of Diss. 5.7.6.
//! - [`dare`](mod@dare): the DARE for the cartpole's terminal cost (c3.md §5.1).
//!
//! Where the dissertation and the reference differ (c3.md §8) this module follows the
//! reference and makes the choice a switch: `end_on_qp_step` (Diss. 5.5.1 says the QP step;
//! the tray yamls end on the projection), `penalize_input_change` a plain bool (§8.1), state
//! bounds on knots 1..N−1 only (§8.3), λ₀ pinned when H₀ ≡ 0 (§8.4).

pub mod contact_geometry;
pub mod dare;
pub mod lcs;
pub mod lcs_factory;
pub mod lemke;
pub mod projection;
mod qp_step;
mod riccati;
pub mod solver;
pub mod tray;
pub mod tray_mpc;

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tray_tests;

pub use dare::dare;
pub use lcs::{Lcs, LcsKnot};
pub use lemke::{lemke, lemke_regularized, LemkeError};
pub use projection::{
    project_c3plus, project_miqp_enumerate, KnotProjector, MiqpResult, Projection,
};
pub use solver::{C3Costs, C3Options, C3Plan, QpBackend, SolveStats, C3};
pub use tray_mpc::TrayMpc;

/// Errors of C3: bad shapes or settings, and failed sub-problems.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum C3Error {
    /// A matrix has the wrong shape.
    #[error("{what} is {}×{}, expected {}×{}", got.0, got.1, expected.0, expected.1)]
    Shape {
        /// Which matrix (and knot).
        what: String,
        /// Expected (rows, columns).
        expected: (usize, usize),
        /// Actual (rows, columns).
        got: (usize, usize),
    },
    /// A setting is out of range or inconsistent.
    #[error("{0}")]
    Setting(String),
    /// A QP step did not solve.
    #[error("QP step failed: {0}")]
    Qp(String),
    /// A projection did not solve.
    #[error("projection failed: {0}")]
    Projection(String),
}

impl C3Error {
    /// The same error with the knot named.
    pub(crate) fn at_knot(self, i: usize) -> Self {
        match self {
            C3Error::Shape {
                what,
                expected,
                got,
            } => C3Error::Shape {
                what: format!("{what} (knot {i})"),
                expected,
                got,
            },
            other => other,
        }
    }
}
