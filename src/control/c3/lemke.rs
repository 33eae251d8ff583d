//! Lemke's complementary pivoting method for the linear complementarity problem
//!
//! ```text
//! find z  s.t.  w = M z + q ≥ 0,  z ≥ 0,  zᵀ w = 0
//! ```
//!
//! used to simulate an LCS (c3.md §1.1, `LCS::Simulate`: the reference calls Drake's
//! `MobyLcpSolver`, also Lemke) and to pin λ₀ when H₀ ≡ 0 (c3.md §2.2). Dense tableau with the
//! covering vector e = 1 (Cottle, Pang & Stone, *The Linear Complementarity Problem*, §4.4).
//! Lemke terminates with a solution for P-matrices (and more generally when the LCP has one and
//! M is copositive-plus); otherwise it can end on a secondary ray, reported as
//! [`LemkeError::Ray`]. Ties in the ratio test are broken lexicographically (rows of the
//! current basis inverse), which prevents cycling on degenerate problems.

use nalgebra::{DMatrix, DVector};

/// Why Lemke's method did not return a solution.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LemkeError {
    /// M is not square or q has the wrong length.
    #[error("LCP dimension mismatch: M is {rows}×{cols}, q has {q}")]
    Dimension {
        /// Rows of M.
        rows: usize,
        /// Columns of M.
        cols: usize,
        /// Length of q.
        q: usize,
    },
    /// Non-finite entries in M or q.
    #[error("LCP data is not finite")]
    NonFinite,
    /// Termination on a secondary ray: no solution found (M is not a P-matrix or the LCP has
    /// no solution).
    #[error("Lemke's method ended on a secondary ray after {pivots} pivots")]
    Ray {
        /// Pivots performed.
        pivots: usize,
    },
    /// The returned point violates w ≥ 0 or w ⊥ z by more than 1e-8 (relative to the data):
    /// round-off in the tableau on a degenerate problem.
    #[error("Lemke's method ended with an inaccurate solution (violation {violation:e})")]
    Inaccurate {
        /// max(−min w, max min(w_i, z_i)).
        violation: f64,
    },
    /// The pivot limit was reached.
    #[error("Lemke's method did not terminate within {0} pivots")]
    MaxPivots(usize),
}

/// Entries of the entering column below this fraction of its largest are treated as zero in
/// the ratio test (round-off on degenerate problems, e.g. the tray's redundant contacts).
const PIVOT_TOLERANCE: f64 = 1e-9;

/// Solves the LCP (M, q) with Lemke's method; returns z.
pub fn lemke(m: &DMatrix<f64>, q: &DVector<f64>) -> Result<DVector<f64>, LemkeError> {
    let n = q.len();
    if m.nrows() != n || m.ncols() != n {
        return Err(LemkeError::Dimension {
            rows: m.nrows(),
            cols: m.ncols(),
            q: n,
        });
    }
    if !m.iter().chain(q.iter()).all(|x| x.is_finite()) {
        return Err(LemkeError::NonFinite);
    }
    if q.iter().all(|&x| x >= 0.0) {
        return Ok(DVector::zeros(n));
    }
    // Tableau columns: w (0..n), z (n..2n), z0 (2n), rhs (2n + 1). Rows: w − M z − e z0 = q.
    let cols = 2 * n + 2;
    let z0 = 2 * n;
    let rhs = 2 * n + 1;
    let mut t = DMatrix::<f64>::zeros(n, cols);
    for i in 0..n {
        t[(i, i)] = 1.0;
        for j in 0..n {
            t[(i, n + j)] = -m[(i, j)];
        }
        t[(i, z0)] = -1.0;
        t[(i, rhs)] = q[i];
    }
    let mut basis: Vec<usize> = (0..n).collect();
    let scale = m.amax().max(q.amax()).max(1.0);
    let tol = 1e-12 * scale;

    // First pivot: z0 enters, the most negative q leaves.
    let mut r = 0;
    for i in 1..n {
        if q[i] < q[r] {
            r = i;
        }
    }
    pivot(&mut t, r, z0);
    let mut leaving = basis[r];
    basis[r] = z0;
    let max_pivots = 50 * (n + 1) * (n + 1);
    for pivots in 1..=max_pivots {
        let entering = complement(leaving, n);
        // Ratio test over rows with a positive entry in the entering column.
        let mut best: Option<usize> = None;
        let col_tol = tol.max(PIVOT_TOLERANCE * t.column(entering).amax());
        for i in 0..n {
            let a = t[(i, entering)];
            if a <= col_tol {
                continue;
            }
            best = Some(match best {
                None => i,
                Some(b) => {
                    if lex_less(&t, i, b, entering, n) {
                        i
                    } else {
                        b
                    }
                }
            });
        }
        // Prefer z0 leaving on an exact tie of the ratios (ends the method).
        let Some(mut r) = best else {
            return Err(LemkeError::Ray { pivots });
        };
        if let Some(i0) = basis.iter().position(|&b| b == z0) {
            let a0 = t[(i0, entering)];
            if i0 != r && a0 > tol {
                let ratio0 = t[(i0, rhs)] / a0;
                let ratio_r = t[(r, rhs)] / t[(r, entering)];
                if (ratio0 - ratio_r).abs() <= 1e-12 * ratio_r.abs().max(1.0) {
                    r = i0;
                }
            }
        }
        pivot(&mut t, r, entering);
        leaving = basis[r];
        basis[r] = entering;
        if leaving == z0 {
            let mut z = DVector::zeros(n);
            for (i, &b) in basis.iter().enumerate() {
                if (n..2 * n).contains(&b) {
                    z[b - n] = t[(i, rhs)].max(0.0);
                }
            }
            // The tableau accumulates round-off; check the answer against the data.
            let w = m * &z + q;
            let worst = w.iter().fold(0.0f64, |a, &wi| a.max(-wi));
            let comp = w
                .iter()
                .zip(z.iter())
                .fold(0.0f64, |a, (&wi, &zi)| a.max(wi.min(zi).max(0.0)));
            if worst > 1e-8 * scale || comp > 1e-8 * scale {
                return Err(LemkeError::Inaccurate {
                    violation: worst.max(comp),
                });
            }
            return Ok(z);
        }
    }
    Err(LemkeError::MaxPivots(max_pivots))
}

/// Lemke's method, retried on the regularised LCP (M + εI, q) for ε = 10⁻¹⁶·s, 10⁻¹²·s, …,
/// 10⁻⁴·s (s = max(1, ‖M‖_max)) when the plain method fails — Drake's
/// `MobyLcpSolver::SolveLcpLemkeRegularized` strategy, used by the reference's LCS simulation
/// for LCPs that are not P-matrix problems (Stewart–Trinkle's friction rows, redundant contact
/// points). Returns z and the ε used (0 for the plain method). A regularised solution solves
/// the perturbed problem exactly, the original one to O(ε).
pub fn lemke_regularized(
    m: &DMatrix<f64>,
    q: &DVector<f64>,
) -> Result<(DVector<f64>, f64), LemkeError> {
    let first = match lemke(m, q) {
        Ok(z) => return Ok((z, 0.0)),
        Err(e @ (LemkeError::Dimension { .. } | LemkeError::NonFinite)) => return Err(e),
        Err(e) => e,
    };
    let s = m.amax().max(1.0);
    let mut mr = m.clone();
    for exp in [-16, -12, -8, -6, -4] {
        let eps = 10f64.powi(exp) * s;
        for i in 0..m.nrows() {
            mr[(i, i)] = m[(i, i)] + eps;
        }
        if let Ok(z) = lemke(&mr, q) {
            return Ok((z, eps));
        }
    }
    Err(first)
}

/// The complementary variable of tableau column `v` (w_i ↔ z_i).
fn complement(v: usize, n: usize) -> usize {
    if v < n {
        v + n
    } else {
        v - n
    }
}

/// Lexicographic ratio comparison: row i before row b if (rhs_i, B⁻¹ row i)/t_i,col is
/// lexicographically smaller than row b's. The basis inverse sits in the w columns (0..n)
/// because they started as the identity.
fn lex_less(t: &DMatrix<f64>, i: usize, b: usize, col: usize, n: usize) -> bool {
    let rhs = 2 * n + 1;
    let (ai, ab) = (t[(i, col)], t[(b, col)]);
    let keys = std::iter::once(rhs).chain(0..n);
    for k in keys {
        let (ri, rb) = (t[(i, k)] / ai, t[(b, k)] / ab);
        let tol = 1e-12 * ri.abs().max(rb.abs()).max(1.0);
        if ri < rb - tol {
            return true;
        }
        if ri > rb + tol {
            return false;
        }
    }
    false
}

/// Gauss–Jordan pivot on (r, c).
fn pivot(t: &mut DMatrix<f64>, r: usize, c: usize) {
    let p = t[(r, c)];
    let cols = t.ncols();
    for j in 0..cols {
        t[(r, j)] /= p;
    }
    for i in 0..t.nrows() {
        if i == r {
            continue;
        }
        let f = t[(i, c)];
        if f != 0.0 {
            for j in 0..cols {
                let v = t[(r, j)];
                t[(i, j)] -= f * v;
            }
        }
    }
}
