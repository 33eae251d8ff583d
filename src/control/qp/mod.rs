//! A dense, warm-started QP solver for the operational space controller's QP, with Clarabel as
//! the reference.
//!
//! Implements the QP shape of Diss. (3.18)–(3.25) (section 3.3.2): decision variables
//! [v̇, u, λ_c, λ_h], the dynamics, loop-closure and no-slip equalities, friction-pyramid and
//! torque-limit inequalities, every variable regularised. The solver is general; it is tuned
//! for that shape (n ≈ 20–60, m_eq ≈ 10–40, m_in ≈ 10–50) repeated every 1 kHz tick with slowly
//! changing values.
//!
//! # Formulation
//!
//! ```text
//! minimise    ½ xᵀ P x + qᵀ x
//! subject to  A_eq x = b_eq            (m_eq rows)
//!             l ≤ A_in x ≤ u           (m_in rows; lᵢ = −∞ or uᵢ = +∞ allowed, lᵢ = uᵢ too)
//! ```
//!
//! P is symmetric positive semidefinite and must be positive definite on the null space of
//! A_eq (the OSC regularises every variable, so it is). A_eq may be rank deficient (duplicated
//! contact rows): redundant rows are detected and checked for consistency.
//!
//! # Algorithm
//!
//! 1. **Equality elimination, null-space method** (Nocedal & Wright, *Numerical Optimization*,
//!    2nd ed., §16.2): a Householder QR with column pivoting of [A_eq; rows with l = u]ᵀ, its
//!    rows scaled to unit norm, gives the numerical rank r ([`QpSettings::rank_tolerance`]), a
//!    particular solution x_p and an orthonormal null-space basis Z (n × (n − r)); the rows
//!    beyond the rank (redundant ones, e.g. duplicated contact constraints) must be satisfied
//!    by x_p, else [`QpStatus::Infeasible`] with [`QpReason::InconsistentEqualities`]. Then
//!    x = x_p + Z·w. Pivoting is by threshold (norm ≥ 0.1 × the largest), preferring the rows
//!    on the fewest leading variables, so the OSC's no-slip and loop-closure rows (v̇ only) are
//!    eliminated first with short reflectors: about 3·10⁴ flops instead of 6·10⁴ for the
//!    Cassie QP.
//! 2. **Reduced problem**: H = ZᵀPZ (Cholesky; not positive definite →
//!    [`QpStatus::NumericalError`]), g = Zᵀ(P·x_p + q), rows C = A_in·Z with the bounds shifted
//!    by A_in·x_p. The sparsity of P (column ranges) and of A_in (compressed columns; bound
//!    rows have one entry) is found each solve, so no pattern has to be declared.
//! 3. **Dual active-set method of Goldfarb & Idnani** (Math. Programming 27, 1983, 1–33) on
//!    the reduced inequality QP, each side of a two-sided row being one constraint.
//!    **Warm start**: the previous solve's active set is added first as equalities (rows that
//!    left the problem, sit at an infinite bound or are linearly dependent are skipped), the
//!    equality-constrained minimiser is computed, and constraints with negative multipliers
//!    are dropped until the set is dual feasible; the GI iteration then continues from there.
//!    With a correct warm set the solve ends after one check of the constraints.
//! 4. **Recovery**: x = x_p + Z·w, the inequality multipliers from GI's, and the equality
//!    multipliers from A_eqᵀ·y_eq = −(P·x + q + A_inᵀ·y_in) by the same QR.
//!
//! # Cost
//!
//! On the Cassie OSC QP (n = 42, 32 equalities of rank 30, 30 inequalities; `benches/qp.rs`)
//! a solve takes about 20 µs on the project machine, 15–17× faster than Clarabel on the same
//! problems in the same run, with 0.8 active-set changes per warm-started solve (2.4 cold).
//! The QR and Z take about half of it; the dual iteration is O(nz²) per active-set change with
//! nz = n − r = 12. Every solve refactors (the values change each tick); the warm start reuses
//! the active set only.
//!
//! # Usage
//!
//! ```
//! use ctl::control::qp::{DenseQp, QpSettings, QpSolver, QpStatus};
//!
//! // minimise ½‖x‖² − x₀ − x₁  s.t.  x₀ + x₁ + x₂ = 1,  x₀ ≤ 0.2
//! let mut qp = DenseQp::new(3, 1, 1);
//! qp.P_mut().fill_with_identity();
//! qp.q_mut().copy_from_slice(&[-1.0, -1.0, 0.0]);
//! qp.A_eq_mut().fill(1.0);
//! qp.b_eq_mut()[0] = 1.0;
//! qp.A_in_mut()[(0, 0)] = 1.0;
//! qp.u_mut()[0] = 0.2;
//! let mut solver = QpSolver::new(QpSettings::default())?;
//! let sol = solver.solve(&qp);
//! assert_eq!(sol.status, QpStatus::Solved);
//! assert!((sol.x[0] - 0.2).abs() < 1e-12 && (sol.x[1] - 0.9).abs() < 1e-12);
//! assert!(sol.y_in[0] > 0.0); // active at its upper bound
//! # Ok::<(), ctl::control::qp::QpError>(())
//! ```
//!
//! # Statuses, errors and allocation
//!
//! Bad settings and mismatched shapes are an [`QpError`] at construction. A solve never fails
//! and never panics on NaN/∞: the outcome is a [`QpStatus`] with a [`QpReason`]. Once the
//! solver has seen the largest shape, a solve allocates nothing.
//!
//! # Limitations
//!
//! - Dense: every solve refactors A_eqᵀ (O(n·m_eq²)); meant for n up to ~100.
//! - Portable scalar/SSE2 code (no runtime SIMD dispatch, no `unsafe`); the QR kernels would
//!   gain from AVX2.
//! - With redundant equalities y_eq is not unique: the redundant rows get 0 (A_eqᵀ·y_eq is
//!   unique and is what the tests compare).
//! - P must be positive definite on null(A_eq); a merely semidefinite reduced Hessian is
//!   reported as `NumericalError`, not regularised.
//! - Degenerate active sets are handled by GI's linear-dependence test but not by an
//!   anti-cycling rule; `max_iterations` is the guard.
//! - Unbounded problems cannot occur (the reduced Hessian is positive definite); infeasibility
//!   of the inequalities is detected by the dual method (GI step 2c).

#![allow(non_snake_case)]
#![allow(
    clippy::neg_cmp_op_on_partial_ord,
    reason = "`!(a > b)` is used on purpose: it also holds when a is NaN"
)]

mod dense;
mod diagonal;
mod dual;
mod elimination;
mod problem;
mod reference;
mod settings;
mod solution;
mod solver;

#[cfg(test)]
mod tests;

pub use diagonal::{DiagonalQp, DiagonalQpState, DiagonalStatus};
pub use problem::DenseQp;
pub use reference::{solve_reference, solve_reference_with, ReferenceSettings};
pub use settings::QpSettings;
pub use solution::{ActiveConstraint, Bound, QpReason, QpSolution, QpStatus};
pub use solver::QpSolver;

/// Structural errors: bad settings or problem shapes (never a numerical outcome).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum QpError {
    /// A setting is out of range.
    #[error("invalid QP setting `{name}` = {value}")]
    InvalidSetting {
        /// Setting name.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A matrix or vector has the wrong size.
    #[error("QP dimension mismatch: {what} is {got}, expected {expected}")]
    Dimension {
        /// What was checked.
        what: &'static str,
        /// Expected size.
        expected: usize,
        /// Actual size.
        got: usize,
    },
    /// A row declared an equality in the stacked form has l ≠ u.
    #[error("row {row} is declared an equality but has l = {lower}, u = {upper}")]
    NotAnEquality {
        /// Row of the stacked A.
        row: usize,
        /// Its lower bound.
        lower: f64,
        /// Its upper bound.
        upper: f64,
    },
}
