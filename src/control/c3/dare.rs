//! The discrete algebraic Riccati equation P = Q + AᵀPA − AᵀPB(R + BᵀPB)⁻¹BᵀPA, used for the
//! cartpole's terminal cost Q_N = DARE(A, B, Q, R) (c3.md §5.1; the reference calls Drake's
//! `DiscreteAlgebraicRiccatiEquation`). Solved by the structured doubling algorithm
//! (E. K.-W. Chu et al., *Linear Algebra Appl.* 396, 2005), quadratically convergent:
//! A₀ = A, G₀ = BR⁻¹Bᵀ, H₀ = Q; W = I + G_k H_k;
//! A_{k+1} = A_k W⁻¹ A_k, G_{k+1} = G_k + A_k W⁻¹ G_k A_kᵀ, H_{k+1} = H_k + A_kᵀ H_k W⁻¹ A_k;
//! H_k → P.

use super::C3Error;
use nalgebra::DMatrix;

/// Solves the DARE; errors if R is not invertible or the doubling does not converge (the pair
/// (A, B) not stabilisable or (A, Q) with unobservable unit-circle modes).
#[allow(non_snake_case)]
pub fn dare(
    A: &DMatrix<f64>,
    B: &DMatrix<f64>,
    Q: &DMatrix<f64>,
    R: &DMatrix<f64>,
) -> Result<DMatrix<f64>, C3Error> {
    let n = A.nrows();
    let r_inv = R
        .clone()
        .try_inverse()
        .ok_or_else(|| C3Error::Setting("DARE: R is singular".into()))?;
    let mut a = A.clone();
    let mut g = B * r_inv * B.transpose();
    let mut h = Q.clone();
    let eye = DMatrix::<f64>::identity(n, n);
    for _ in 0..100 {
        let w = &eye + &g * &h;
        let lu = w.lu();
        let wa = lu
            .solve(&a)
            .ok_or_else(|| C3Error::Setting("DARE: doubling step singular".into()))?;
        let wg = lu
            .solve(&g)
            .ok_or_else(|| C3Error::Setting("DARE: doubling step singular".into()))?;
        let h_next = &h + a.transpose() * &h * &wa;
        let g_next = &g + &a * wg * a.transpose();
        let a_next = &a * wa;
        let change = (&h_next - &h).norm();
        h = (&h_next + h_next.transpose()) * 0.5;
        g = (&g_next + g_next.transpose()) * 0.5;
        a = a_next;
        if change <= 1e-13 * h.norm().max(1.0) {
            return Ok(h);
        }
    }
    Err(C3Error::Setting(
        "DARE: structured doubling did not converge".into(),
    ))
}
