//! What a solve returns: status, the primal-dual solution, counters and the active set.
//!
//! A solve never fails with an `Err` (aesthetics.md §3.6): every numerical outcome is a
//! [`QpStatus`], with a [`QpReason`] naming the row or stage when it is not `Solved`.

use nalgebra::DVector;

/// How a solve ended (mirrors the outcomes of Clarabel's `SolverStatus` that a dense
/// active-set method can reach).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum QpStatus {
    /// Not solved yet (a fresh solver).
    #[default]
    Unsolved,
    /// Optimal: every constraint holds within tolerance and the multipliers are dual feasible.
    Solved,
    /// The active-set iteration limit was reached; x is the minimiser over the last active set
    /// (dual feasible, possibly violating some inequalities).
    MaxIterations,
    /// No x satisfies the constraints: crossed bounds, inconsistent equalities, or an
    /// inequality that cannot be met together with the active ones ([`QpReason`] says which).
    Infeasible,
    /// Non-finite input, a reduced Hessian that is not positive definite (P not positive
    /// definite on the null space of A_eq), or a breakdown of the factorisations.
    NumericalError,
}

/// Why a solve did not end `Solved`: the stage and, when there is one, the row.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum QpReason {
    /// P, q, A_eq, b_eq or A_in holds NaN or ±∞, or l/u holds NaN.
    NonFiniteInput,
    /// Inequality row `row` has l > u (or l = +∞, or u = −∞).
    CrossedBounds {
        /// Row of A_in.
        row: usize,
    },
    /// Equality row `row` is a combination of other rows with a different right-hand side.
    InconsistentEqualities {
        /// Row of A_eq, or m_eq + i for an inequality row i with l = u.
        row: usize,
    },
    /// Inequality row `row` cannot be satisfied together with the equalities and the active
    /// inequalities (the dual is unbounded along its direction).
    InfeasibleInequality {
        /// Row of A_in.
        row: usize,
    },
    /// The reduced Hessian ZᵀPZ is not (numerically) positive definite.
    NotPositiveDefinite,
    /// The active-set factorisation broke down (a constraint judged independent was not).
    Breakdown,
}

/// Which side of an inequality row is active.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Bound {
    /// aᵢᵀx = lᵢ (multiplier yᵢ ≤ 0).
    Lower,
    /// aᵢᵀx = uᵢ (multiplier yᵢ ≥ 0).
    Upper,
}

/// One active inequality: a row of A_in at one of its bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ActiveConstraint {
    /// Row of A_in.
    pub row: usize,
    /// The bound it sits at.
    pub bound: Bound,
}

/// Primal-dual solution and counters of one solve, kept in the solver and overwritten by the
/// next solve.
///
/// Sign convention (OSQP's): P·x + q + A_eqᵀ·y_eq + A_inᵀ·y_in = 0, with y_in,i ≥ 0 at an
/// upper bound, ≤ 0 at a lower bound and 0 when row i is inactive.
#[derive(Clone, Debug, PartialEq)]
pub struct QpSolution {
    /// How the solve ended.
    pub status: QpStatus,
    /// Why, when `status` is not `Solved`.
    pub reason: Option<QpReason>,
    /// Primal solution (n). After `Infeasible` or `NumericalError` it is the particular
    /// solution x_p of the equalities when they were eliminated, else 0, and the multipliers
    /// and the active set are 0/empty.
    pub x: DVector<f64>,
    /// Equality multipliers (m_eq). When A_eq is rank deficient they are not unique; the
    /// redundant rows (those the pivoted QR left out) get 0.
    pub y_eq: DVector<f64>,
    /// Inequality multipliers (m_in).
    pub y_in: DVector<f64>,
    /// ½xᵀPx + qᵀx.
    pub objective: f64,
    /// Active-set changes (constraints added or dropped, warm-start repairs included).
    pub iterations: usize,
    /// Largest constraint violation of x over all rows (unscaled, in row units).
    pub primal_residual: f64,
    /// Numerical rank of the equality rows (A_eq plus the inequality rows with l = u).
    pub equality_rank: usize,
    /// Active inequality rows at x (rows with l = u are not listed: they are equalities).
    pub active_set: Vec<ActiveConstraint>,
    /// Warm-start constraints kept after the feasibility check and the dual repair.
    pub warm_start_kept: usize,
}

impl QpSolution {
    pub(crate) fn new() -> Self {
        Self {
            status: QpStatus::Unsolved,
            reason: None,
            x: DVector::zeros(0),
            y_eq: DVector::zeros(0),
            y_in: DVector::zeros(0),
            objective: 0.0,
            iterations: 0,
            primal_residual: 0.0,
            equality_rank: 0,
            active_set: Vec::new(),
            warm_start_kept: 0,
        }
    }
}
