//! Dense kernels of the impact-invariant projection, in preallocated storage: Cholesky of the
//! mass matrix, Householder QR with column pivoting (rank revealing), products with its
//! reflectors, and triangular solves.
//!
//! Implements: Golub & Van Loan, *Matrix Computations* (4th ed.): Cholesky (Alg. 4.2.1),
//! Householder vectors (Alg. 5.1.1, LAPACK `dlarfg` sign convention), QR with column pivoting
//! (Alg. 5.4.1), back and forward substitution (Alg. 3.1.1-3.1.2).
//!
//! Every routine works on the leading block of a `DMatrix` sized for the largest problem, given
//! by explicit sizes, and writes in place: nothing allocates. (nalgebra's own decompositions
//! take their input by value and its `gemm` packs through `matrixmultiply`, which allocates.)

use nalgebra::DMatrix;

/// Column j of `w` (all buffer rows): `DMatrix` storage is column-major.
#[inline]
fn col(w: &DMatrix<f64>, j: usize) -> &[f64] {
    let ld = w.nrows();
    &w.as_slice()[j * ld..(j + 1) * ld]
}

/// Columns `k < j` of `w`, the first read-only, the second mutable.
#[inline]
fn col_pair(w: &mut DMatrix<f64>, k: usize, j: usize) -> (&[f64], &mut [f64]) {
    debug_assert!(k < j);
    let ld = w.nrows();
    let (left, right) = w.as_mut_slice().split_at_mut(j * ld);
    (&left[k * ld..(k + 1) * ld], &mut right[..ld])
}

#[inline]
pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `y ← y + a x`.
#[inline]
pub(super) fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// In-place Cholesky `A = L Lᵀ` of the leading n × n block of `a` (left-looking, by columns):
/// reads the lower triangle, overwrites it with L (the strict upper triangle is untouched).
/// `Err(j)`: pivot j is not positive and finite (A is not positive definite, or not finite).
pub(super) fn cholesky(a: &mut DMatrix<f64>, n: usize) -> Result<(), usize> {
    for j in 0..n {
        // a[j.., j] −= L[j.., k] L[j, k] for k < j
        for k in 0..j {
            let (ck, cj) = col_pair(a, k, j);
            axpy(-ck[j], &ck[j..n], &mut cj[j..n]);
        }
        let d = a[(j, j)];
        if !(d > 0.0 && d.is_finite()) {
            return Err(j);
        }
        let d = d.sqrt();
        let ld = a.nrows();
        let cj = &mut a.as_mut_slice()[j * ld..j * ld + n];
        cj[j] = d;
        for x in &mut cj[j + 1..] {
            *x /= d;
        }
    }
    Ok(())
}

/// Solves `L Lᵀ x = b` in place on column `c` of `x` (rows 0..n), L from [`cholesky`].
pub(super) fn cholesky_solve_column(l: &DMatrix<f64>, n: usize, x: &mut DMatrix<f64>, c: usize) {
    let ld = x.nrows();
    let x = &mut x.as_mut_slice()[c * ld..c * ld + n];
    // L y = b, by columns of L
    for k in 0..n {
        let lk = &col(l, k)[..n];
        x[k] /= lk[k];
        let xk = x[k];
        axpy(-xk, &lk[k + 1..], &mut x[k + 1..]);
    }
    // Lᵀ x = y: row i of Lᵀ is column i of L
    for i in (0..n).rev() {
        let li = &col(l, i)[..n];
        x[i] = (x[i] - dot(&li[i + 1..], &x[i + 1..])) / li[i];
    }
}

/// Householder QR with column pivoting of the leading m × n block of `w`: `W Π = Q R`.
///
/// On return, for the returned rank r: R's rows 0..r in the upper triangle of `w` (columns
/// 0..n, in pivoted order), the Householder vectors `v_k` (with `v_k[k] = 1` implicit) below
/// the diagonal of columns 0..r, their factors in `tau[0..r]` (`H_k = I − τ_k v_k v_kᵀ`,
/// `Q = H_0 ⋯ H_{r−1}`), and in `perm[j]` the original index of the column at position j.
/// Factoring stops when every remaining column has norm ≤ `abs_tol` (that block is treated as
/// zero). With `pivot = false` the columns keep their order (used for full-rank inputs).
pub(super) fn qr(
    w: &mut DMatrix<f64>,
    m: usize,
    n: usize,
    tau: &mut [f64],
    perm: &mut [usize],
    abs_tol: f64,
    pivot: bool,
) -> usize {
    for (j, p) in perm.iter_mut().take(n).enumerate() {
        *p = j;
    }
    for k in 0..m.min(n) {
        // the remaining column of largest norm over rows k..m (recomputed: the sizes are small)
        let norm2 = |w: &DMatrix<f64>, j: usize| {
            let c = &col(w, j)[k..m];
            dot(c, c)
        };
        let (mut best, mut best_norm2) = (k, norm2(w, k));
        if pivot {
            for j in k + 1..n {
                let s = norm2(w, j);
                if s > best_norm2 {
                    (best, best_norm2) = (j, s);
                }
            }
        }
        let norm = best_norm2.sqrt();
        if norm.is_nan() || norm <= abs_tol {
            return k;
        }
        if best != k {
            w.swap_columns(k, best);
            perm.swap(k, best);
        }
        // H_k x = β e_k for x = w[k.., k]
        let x0 = w[(k, k)];
        let beta = if x0 >= 0.0 { -norm } else { norm };
        let scale = 1.0 / (x0 - beta);
        let ld = w.nrows();
        let ck = &mut w.as_mut_slice()[k * ld..k * ld + m];
        for x in &mut ck[k + 1..] {
            *x *= scale;
        }
        ck[k] = beta;
        tau[k] = (beta - x0) / beta;
        // apply H_k to the remaining columns
        for j in k + 1..n {
            let (ck, cj) = col_pair(w, k, j);
            let s = tau[k] * (cj[k] + dot(&ck[k + 1..m], &cj[k + 1..m]));
            cj[k] -= s;
            axpy(-s, &ck[k + 1..m], &mut cj[k + 1..m]);
        }
    }
    m.min(n)
}

/// `x ← H_k x` for the reflector k stored by [`qr`] in `w` (vector length m).
#[inline]
fn reflect(w: &DMatrix<f64>, m: usize, k: usize, tau: f64, x: &mut [f64]) {
    let v = &col(w, k)[k + 1..m];
    let s = tau * (x[k] + dot(v, &x[k + 1..m]));
    x[k] -= s;
    axpy(-s, v, &mut x[k + 1..m]);
}

/// `x ← Qᵀ x = H_{r−1} ⋯ H_0 x` with the first `r` reflectors of a [`qr`] of an m-row block.
pub(super) fn apply_qt(w: &DMatrix<f64>, m: usize, r: usize, tau: &[f64], x: &mut [f64]) {
    for (k, &t) in tau.iter().enumerate().take(r) {
        reflect(w, m, k, t, x);
    }
}

/// `x ← Q x = H_0 ⋯ H_{r−1} x` with the first `r` reflectors of a [`qr`] of an m-row block.
pub(super) fn apply_q(w: &DMatrix<f64>, m: usize, r: usize, tau: &[f64], x: &mut [f64]) {
    for (k, &t) in tau.iter().enumerate().take(r).rev() {
        reflect(w, m, k, t, x);
    }
}

/// Solves `R x = b` in place (`x` holds b), R the upper triangle of the leading n × n of `w`.
pub(super) fn solve_upper(w: &DMatrix<f64>, n: usize, x: &mut [f64]) {
    // by columns of R
    for k in (0..n).rev() {
        let ck = col(w, k);
        x[k] /= ck[k];
        let xk = x[k];
        axpy(-xk, &ck[..k], &mut x[..k]);
    }
}

/// Solves `Rᵀ x = b` in place (`x` holds b), R the upper triangle of the leading n × n of `w`.
pub(super) fn solve_upper_transposed(w: &DMatrix<f64>, n: usize, x: &mut [f64]) {
    // row i of Rᵀ is column i of R
    for i in 0..n {
        let ci = col(w, i);
        x[i] = (x[i] - dot(&ci[..i], &x[..i])) / ci[i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    fn sample(m: usize, n: usize, seed: u64) -> DMatrix<f64> {
        // deterministic, well-spread entries
        DMatrix::from_fn(m, n, |i, j| {
            let x = ((i * 7919 + j * 104_729) as u64 ^ seed).wrapping_mul(0x9E37_79B9_7F4A_7C15);
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
    }

    #[test]
    fn pivoted_qr_reconstructs_and_reveals_rank() {
        // 6 × 5 of rank 3: W = U Vᵀ
        let u = sample(6, 3, 1);
        let v = sample(5, 3, 2);
        let w0 = &u * v.transpose();
        let mut w = w0.clone();
        let (mut tau, mut perm) = ([0.0; 5], [0usize; 5]);
        let r = qr(&mut w, 6, 5, &mut tau, &mut perm, 1e-10, true);
        assert_eq!(r, 3);
        // Q R = W Π, column by column
        for j in 0..5 {
            let mut x = [0.0; 6];
            for i in 0..=j.min(r - 1) {
                x[i] = w[(i, j)];
            }
            apply_q(&w, 6, r, &tau, &mut x);
            let want = w0.column(perm[j]);
            let err = (DVector::from_row_slice(&x) - want).norm();
            assert!(err < 1e-12, "column {j}: {err}");
        }
    }

    #[test]
    fn cholesky_solves() {
        let b = sample(5, 5, 3);
        let a = &b * b.transpose() + DMatrix::identity(5, 5);
        let mut l = a.clone();
        cholesky(&mut l, 5).unwrap();
        let mut x = sample(5, 2, 4);
        let rhs = x.clone();
        cholesky_solve_column(&l, 5, &mut x, 1);
        assert!((&a * x.column(1) - rhs.column(1)).norm() < 1e-12);
        let mut bad = -a;
        assert_eq!(cholesky(&mut bad, 5), Err(0));
    }
}
