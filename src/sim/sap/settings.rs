//! Settings of the SAP solver, with Drake's `SapSolverParameters` defaults.
//!
//! Implements the tolerances of contact-sim.md §3.6 (exact line search) and §3.7 (optimality
//! and cost-stall tests), and the choice of Delassus estimate of §3.3.

use super::SapError;

/// How the Delassus block Wᵢ ≈ JᵢA⁻¹Jᵢᵀ behind the regularisation is estimated
/// (contact-sim.md §3.3); the scalar used is wᵢ = ‖Wᵢ‖_F / kᵢ.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DelassusEstimate {
    /// Wᵢ = JᵢA⁻¹Jᵢᵀ with a Cholesky factor of A (what Drake's `SapModel` does, per tree).
    Exact,
    /// Wᵢ = Jᵢ·diag(A)⁻¹·Jᵢᵀ (cheaper; exact for a point mass).
    Diagonal,
}

/// Solver settings, with Drake's `SapSolverParameters` defaults (contact-sim.md §3.6–§3.7).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SapParameters {
    /// Newton iteration limit. Default 50.
    pub max_iterations: usize,
    /// ε_a of the optimality test [√J]. Default 1e-14.
    pub abs_tolerance: f64,
    /// ε_r of the optimality test [-]. Default 1e-6.
    pub rel_tolerance: f64,
    /// ε_c,a of the cost-stall test \[J\]. Default 1e-30.
    pub cost_abs_tolerance: f64,
    /// ε_c,r of the cost-stall test [-]. Default 1e-15.
    pub cost_rel_tolerance: f64,
    /// Largest line-search step α_max [-]. Default 1.5.
    pub line_search_alpha_max: f64,
    /// Line search stops at |ℓ′(α)| ≤ tol·|ℓ′(0)| [-]. Default 1e-8.
    pub line_search_tolerance: f64,
    /// Line-search iteration limit per Newton step. Default 40.
    pub line_search_max_iterations: usize,
    /// Delassus estimate for the regularisation. Default [`DelassusEstimate::Exact`].
    pub delassus: DelassusEstimate,
    /// Soft-norm tolerance ε of the friction cone [N·s]. Default 1e-7.
    pub soft_norm_tolerance: f64,
}

impl Default for SapParameters {
    fn default() -> Self {
        Self {
            max_iterations: 50,
            abs_tolerance: 1e-14,
            rel_tolerance: 1e-6,
            cost_abs_tolerance: 1e-30,
            cost_rel_tolerance: 1e-15,
            line_search_alpha_max: 1.5,
            line_search_tolerance: 1e-8,
            line_search_max_iterations: 40,
            delassus: DelassusEstimate::Exact,
            soft_norm_tolerance: 1e-7,
        }
    }
}

impl SapParameters {
    /// Check every setting's range.
    pub fn validate(&self) -> Result<(), SapError> {
        let pos = |name, v: f64| {
            if v >= 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(SapError::InvalidParameter { name, value: v })
            }
        };
        pos("abs_tolerance", self.abs_tolerance)?;
        pos("rel_tolerance", self.rel_tolerance)?;
        pos("cost_abs_tolerance", self.cost_abs_tolerance)?;
        pos("cost_rel_tolerance", self.cost_rel_tolerance)?;
        pos("line_search_tolerance", self.line_search_tolerance)?;
        pos("soft_norm_tolerance", self.soft_norm_tolerance)?;
        if !(self.line_search_alpha_max >= 1.0 && self.line_search_alpha_max.is_finite()) {
            return Err(SapError::InvalidParameter {
                name: "line_search_alpha_max",
                value: self.line_search_alpha_max,
            });
        }
        Ok(())
    }
}
