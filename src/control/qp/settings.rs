//! Settings of the dense QP solver (Clarabel style: plain fields, defaults, one `validate`).

use super::QpError;

/// Solver settings. Every field has a default ([`QpSettings::default`]); check a hand-made
/// value with [`QpSettings::validate`] (done by [`QpSolver::new`](super::QpSolver::new)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QpSettings {
    /// Limit on active-set changes (one constraint added or dropped) per solve. Default 500.
    pub max_iterations: usize,
    /// Absolute primal feasibility tolerance ε_a of every constraint row [row units]: row i is
    /// satisfied when its violation is at most ε_a + ε_r·sᵢ (see `eps_rel`). Default 1e-9.
    pub eps_abs: f64,
    /// Relative primal feasibility tolerance ε_r [-]; sᵢ is the smaller |bound| for
    /// inequality rows and max(|bᵢ|, ‖aᵢ‖₂·‖x_p‖_∞) for the redundant-equality check. Default
    /// 1e-12 (an active-set solution is exact to round-off; this only absorbs it).
    pub eps_rel: f64,
    /// Rank threshold of the equality elimination [-]: the pivoted QR of A_eqᵀ stops when the
    /// largest remaining column norm is at most this times the first pivot's, and the rows left
    /// are treated as redundant (checked for consistency). Default 1e-9.
    pub rank_tolerance: f64,
    /// A bound with |value| ≥ this is infinite (the instance files store ±1e30). Default 1e20.
    pub infinity: f64,
    /// Start from the previous solve's active set (verified and repaired). Default true.
    pub warm_start: bool,
}

impl Default for QpSettings {
    fn default() -> Self {
        Self {
            max_iterations: 500,
            eps_abs: 1e-9,
            eps_rel: 1e-12,
            rank_tolerance: 1e-9,
            infinity: 1e20,
            warm_start: true,
        }
    }
}

impl QpSettings {
    /// A row's feasibility tolerance ε_a + ε_r·min(|lo|, |hi|) (ε_a alone when both bounds
    /// are infinite).
    pub(super) fn row_tolerance(&self, lo: f64, hi: f64) -> f64 {
        let scale = lo.abs().min(hi.abs());
        self.eps_abs + self.eps_rel * if scale.is_finite() { scale } else { 0.0 }
    }

    /// Check every setting's range: tolerances finite and ≥ 0 (the rank tolerance < 1),
    /// `infinity` positive (∞ allowed), `max_iterations` ≥ 1.
    pub fn validate(&self) -> Result<(), QpError> {
        let nonneg = |name, value: f64| {
            if value >= 0.0 && value.is_finite() {
                Ok(())
            } else {
                Err(QpError::InvalidSetting { name, value })
            }
        };
        nonneg("eps_abs", self.eps_abs)?;
        nonneg("eps_rel", self.eps_rel)?;
        nonneg("rank_tolerance", self.rank_tolerance)?;
        if self.rank_tolerance >= 1.0 {
            return Err(QpError::InvalidSetting {
                name: "rank_tolerance",
                value: self.rank_tolerance,
            });
        }
        if !(self.infinity > 0.0) {
            return Err(QpError::InvalidSetting {
                name: "infinity",
                value: self.infinity,
            });
        }
        if self.max_iterations == 0 {
            return Err(QpError::InvalidSetting {
                name: "max_iterations",
                value: 0.0,
            });
        }
        Ok(())
    }
}
