//! The rigid impact map: post-impact velocity for a set of active contact constraints.
//!
//! Implements: Diss. (3.4)-(3.8): `M (v⁺ - v⁻) = J_λᵀ Λ`, `J_λ v⁺ = 0`, so
//! `Λ = -(J_λ M⁻¹ J_λᵀ)⁻¹ J_λ v⁻` and `v⁺ = (I - M⁻¹ J_λᵀ (J_λ M⁻¹ J_λᵀ)⁻¹ J_λ) v⁻`, with `q⁺ = q⁻`.
//! Redundant constraint rows (rank-deficient `J_λ M⁻¹ J_λᵀ`) are handled with a pseudo-inverse,
//! which gives the minimum-norm impulse.

use nalgebra::{DMatrix, DVector};

/// Result of the impact map.
#[derive(Debug, Clone)]
pub struct Impact {
    /// Post-impact velocity `v⁺` (nv).
    pub v_plus: DVector<f64>,
    /// Impulse `Λ` (one entry per constraint row, N s).
    pub impulse: DVector<f64>,
}

/// Post-impact velocity for mass matrix `m` (nv × nv, SPD) and active constraint Jacobian `j`
/// (rows × nv). Returns `None` if `m` is not positive definite.
pub fn impact_map(m: &DMatrix<f64>, j: &DMatrix<f64>, v_minus: &DVector<f64>) -> Option<Impact> {
    let chol = m.clone().cholesky()?;
    let minv_jt = chol.solve(&j.transpose()); // M⁻¹ J_λᵀ
    let a = j * &minv_jt; // J_λ M⁻¹ J_λᵀ
    let rhs = -(j * v_minus);
    let eps = 1e-12 * a.norm().max(1.0);
    let pinv = a.pseudo_inverse(eps).ok()?;
    let impulse = pinv * rhs; // Diss. (3.6)
    let v_plus = v_minus + &minv_jt * &impulse; // Diss. (3.8)
    Some(Impact { v_plus, impulse })
}
