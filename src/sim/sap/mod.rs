//! SAP: one convex, unconstrained minimisation over the next-step velocities per time step.
//!
//! Implements the Semi-Analytic Primal formulation of Castro, Permenter, Han, "An Unconstrained
//! Convex Formulation of Compliant Contact" (IEEE T-RO 39(2), 2022; [SAP]), with the lagged
//! Hunt–Crossley contact of Castro, Han, Masterjohn, arXiv 2312.03908 ([ICF]), following
//! `design/contact-sim.md` §3 (section tags below refer to it). This is the "convex
//! time-stepping model implicit in the contact impulses" of issue #3 and Diss. §3.4.1: Coulomb
//! friction on the exact (second-order) cone, inelastic compliant impacts, a stiffness and a
//! dissipation per contact.
//!
//! # The step
//!
//! The simulator supplies, per step of length δt (all at q⁰, the start of the step):
//! - A = M(q⁰) + δt·D + δt²·K_s (nv × nv, symmetric positive definite; reflected rotor inertias
//!   on the diagonal of M) and either the free-motion velocity v* = v⁰ + δt·A⁻¹k̃⁰
//!   ([`SapProblem::reset`]) or the non-constraint impulse δt·k̃⁰, from which the problem forms v*
//!   with its own factor of A ([`SapProblem::reset_with_impulse`], the cheaper path: the solver
//!   reuses that factor), plus the start-of-step velocity v⁰ (§3.1);
//! - one entry per constraint ([`SapProblem::add_constraint`]): its kind and parameters
//!   ([`FrictionCone`], [`HuntCrossley`], [`Holonomic`], [`Limit`], with φ⁰ or g⁰) and its
//!   Jacobian rows Jᵢ (kᵢ × nv, any nalgebra matrix), expressed in the constraint's local frame
//!   (§3.2). Exact zeros are dropped, so a foot Jacobian costs only its base and leg columns.
//!
//! [`SapSolver::solve`] returns [`SapStats`] (status, converged flag, iterations,
//! factorisations, residual, cost) and leaves in the solver:
//! - [`SapSolver::velocity`]: v = v_{n+1} (nv), the minimiser of
//!   ℓ(v) = ½‖v − v*‖²_A + Σᵢ ℓᵢ(Jᵢv) (§3.5), so that A(v − v*) = Σᵢ Jᵢᵀγᵢ;
//! - [`SapSolver::impulse`] / [`SapSolver::force`]: γᵢ \[N·s\] and γᵢ/δt \[N\] of one
//!   constraint in its local frame and row order ([`SapSolver::impulses`]: all, stacked);
//! - [`SapSolver::generalized_impulse`]: Jᵀγ (nv);
//! - [`SapSolver::info`]: the constraint's region ([`ConstraintMode`]), Delassus scalar, and
//!   whether the near-rigid floor set its stiffness.
//!
//! The simulator then integrates q (§3.9) and maps contact forces to the world with its R_WC
//! (f_B = R_WC·γ/δt on body B, −f_B on A). One [`SapProblem`] and one [`SapSolver`] are kept per
//! simulation and refilled every step.
//!
//! ```
//! use ctl::sim::sap::{FrictionCone, SapParameters, SapProblem, SapSolver};
//! use nalgebra::{DMatrix, DVector, Matrix3};
//!
//! // a 1 kg point resting on the ground, after one step of gravity
//! let (dt, g) = (1e-3, 9.81);
//! let mut problem = SapProblem::new(3);
//! let A = DMatrix::identity(3, 3);
//! let v0 = DVector::zeros(3);
//! let v_star = DVector::from_vec(vec![0.0, 0.0, -g * dt]);
//! problem.reset(dt, &A, &v_star, &v0)?;
//! let phi0 = -g / 1e5; // resting penetration mg/k
//! let contact = problem.add_constraint(FrictionCone::new(phi0, 1e5, 6.3e-3, 0.5), &Matrix3::identity())?;
//! let mut solver = SapSolver::new(3, 3, SapParameters::default())?;
//! let stats = solver.solve(&problem);
//! assert!(stats.converged);
//! assert!((solver.force(contact)[2] - g).abs() < 1e-6); // normal force = mg
//! assert!(solver.velocity().norm() < 1e-9);
//! # Ok::<(), ctl::sim::sap::SapError>(())
//! ```
//!
//! # Row order and signs
//!
//! Contact rows are `[t₁, t₂, n]` (3 rows) or `[t, n]` (2 rows, planar models): tangents first,
//! the normal *last*, with n̂ pointing from body A into body B so that vₙ > 0 separates and
//! γₙ ≥ 0 pushes B away from A. Holonomic (g = 0) and limit (g ≥ 0, γ ≥ 0) constraints have
//! one row; γ > 0 pushes g up. The lagged Hunt–Crossley normal velocity at the start of the
//! step is taken as (Jᵢv⁰)ₙ, so v⁰ must be the true start-of-step velocity.
//!
//! # Preconditions
//!
//! - A is symmetric positive definite; only its lower triangle is read. A merely semidefinite A
//!   (a massless direction) is tolerated when the constraints cover that direction; otherwise
//!   the solver shifts H's diagonal ([`SapStats::hessian_shifts`]) and still returns a finite v.
//! - δt > 0, every input finite. Non-finite input is not an error: the step returns
//!   [`SapStatus::NonFiniteInput`] with v = v* (or v⁰, or 0) and γ = 0.
//! - A constraint whose Jacobian is all zeros (Delassus estimate w = 0) is left out
//!   ([`ConstraintMode::Ignored`], γ = 0). k = ∞ selects the near-rigid floor; an over-stiff k
//!   (1e20) is capped by it, so H stays well conditioned.
//!
//! # Errors, statuses and allocation
//!
//! Sizes and parameter ranges are checked when the data enters ([`SapProblem::reset`],
//! [`SapProblem::add_constraint`]) and returned as [`SapError`]. A solve never fails: a
//! non-converged solve is a [`SapStatus`]. After the first steps (storage grows to the largest
//! problem seen) a step allocates nothing.
//!
//! # Known artefacts
//!
//! - SAP cone: gliding O((δt+τ_d)·μ·‖vₜ‖) while sliding, stiction creep ≈ σ·w·‖γₜ‖, braking
//!   before touch-down when τ_d > 0, softening by the near-rigid floor (see `cone.rs`).
//! - Lagged Hunt–Crossley: friction lags the normal impulse by one step (none on the first
//!   contact step), viscous stiction below v_s (see `hunt_crossley.rs`).
//! - Regularisation uses a Delassus estimate frozen for the step ([`DelassusEstimate`]; the
//!   default is the exact block JᵢA⁻¹Jᵢᵀ as in Drake's `SapModel`, reduced to ‖Wᵢ‖_F/kᵢ, which
//!   is 1/(√3·m) for a point mass, not 1/m).
//! - Linearly implicit in q: every Jacobian and φ⁰, g⁰ are taken at q⁰ (first order in δt).
//!   A constraint on a curved path keeps an O(δt²) position error per step even when
//!   near-rigid: δt²·v²/(2L) for a pendulum of length L swinging at v (1e-5 m at 4.4 m/s).
//!
//! [SAP]: https://arxiv.org/abs/2110.10107
//! [ICF]: https://arxiv.org/abs/2312.03908

#![allow(non_snake_case)]

mod cone;
mod constraint;
mod dense;
mod holonomic;
mod hunt_crossley;
mod problem;
mod settings;
mod solver;
mod stats;

#[cfg(test)]
mod tests;

pub use constraint::{Constraint, ConstraintMode, FrictionCone, Holonomic, HuntCrossley, Limit};
pub use problem::{ConstraintId, SapProblem};
pub use settings::{DelassusEstimate, SapParameters};
pub use solver::SapSolver;
pub use stats::{ConstraintInfo, SapStats, SapStatus, WarmStart};

/// Bad input to the SAP step: wrong sizes or a parameter out of range. Numerical trouble is
/// never an error (see [`SapStatus`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SapError {
    /// A vector or matrix has the wrong size.
    #[error("{what}: expected {expected}, found {found}")]
    DimensionMismatch {
        /// What was being checked.
        what: &'static str,
        /// The size required.
        expected: usize,
        /// The size passed.
        found: usize,
    },
    /// A constraint got a Jacobian with a row count its kind does not accept.
    #[error("a {kind} constraint cannot have {rows} Jacobian rows")]
    InvalidRows {
        /// The constraint kind.
        kind: &'static str,
        /// The rows passed.
        rows: usize,
    },
    /// A parameter is out of its documented range (or not finite).
    #[error("parameter `{name}` out of range: {value}")]
    InvalidParameter {
        /// The parameter's field name.
        name: &'static str,
        /// The value passed.
        value: f64,
    },
}
