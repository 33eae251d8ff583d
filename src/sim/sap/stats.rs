//! What a SAP solve reports: how it ended, its counters, and per-constraint results.
//!
//! A solve never fails (architecture.md: "a solver that does not converge is a status"); these
//! types carry the outcome to the simulator's logs.

use super::constraint::ConstraintMode;

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SapStatus {
    /// The optimality test of contact-sim.md §3.7 passed.
    Converged,
    /// The cost stopped decreasing within round-off (Drake counts this as converged).
    CostStalled,
    /// The iteration limit was reached; the last iterate (the lowest cost so far) is returned.
    MaxIterations,
    /// Round-off prevented further progress (no descent direction or a non-finite trial); the
    /// last finite iterate is returned.
    NumericalFailure,
    /// A, v*, v⁰ or a Jacobian contained NaN or ±∞: v = v* (or v⁰, or 0, the first that is
    /// finite) and γ = 0.
    NonFiniteInput,
}

/// Which start point the Newton iteration used (contact-sim.md §3.8).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum WarmStart {
    /// v⁰, the start-of-step velocity (the previous step's solution).
    InitialVelocity,
    /// v*, the free-motion velocity.
    FreeMotion,
    /// The caller's guess ([`SapSolver::solve_with_guess`](super::SapSolver::solve_with_guess)).
    Guess,
}

/// Outcome and counters of one solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SapStats {
    /// How the solve ended.
    pub status: SapStatus,
    /// `status` is `Converged` or `CostStalled`.
    pub converged: bool,
    /// Newton steps taken (0 when the start point already passed the optimality test).
    pub iterations: usize,
    /// Line-search trials, summed over the Newton steps.
    pub line_search_iterations: usize,
    /// Cholesky factorisations of H.
    pub factorizations: usize,
    /// Factorisations that needed a diagonal shift of H (round-off or A not SPD).
    pub hessian_shifts: usize,
    /// Newton steps replaced by a scaled gradient step.
    pub gradient_steps: usize,
    /// The Cholesky factorisation of A failed (A not SPD), so the Delassus estimate fell back
    /// to the diagonal one.
    pub dynamics_matrix_not_spd: bool,
    /// ‖D·∇ℓ‖ at the returned v [√J].
    pub residual: f64,
    /// max(‖D·A·v‖, ‖D·Jᵀγ‖) at the returned v [√J]; residual/scale is the relative residual.
    pub residual_scale: f64,
    /// ℓ(v) at the returned v \[J\].
    pub cost: f64,
    /// Start point used.
    pub warm_start: WarmStart,
}

/// Per-constraint result: region, and the regularisation it was given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConstraintInfo {
    /// Region of the impulse law at the returned v.
    pub mode: ConstraintMode,
    /// Delassus scalar w = ‖W‖_F/k [s/kg, or 1/(kg·m²) for angular rows].
    pub delassus: f64,
    /// The near-rigid floor β²w/(4π²) set R (always false for Hunt–Crossley).
    pub near_rigid: bool,
    /// Stiffness the law realises, 1/(R·δt·(δt+τ)); equals k unless `near_rigid`
    /// (contact-sim.md §3.3) [N/m or N·m/rad].
    pub effective_stiffness: f64,
}

impl ConstraintInfo {
    pub(crate) const IGNORED: Self = Self {
        mode: ConstraintMode::Ignored,
        delassus: 0.0,
        near_rigid: false,
        effective_stiffness: 0.0,
    };
}
