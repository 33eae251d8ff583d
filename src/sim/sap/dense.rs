//! Dense kernels of the SAP Newton step: in-place Cholesky A = L·Lᵀ, its solves, a dot product
//! and a symmetric matrix–vector product.
//!
//! Implements the left-looking (column) Cholesky algorithm on a column-major n×n buffer
//! (Golub & Van Loan, *Matrix Computations*, 4th ed., Alg. 4.2.1), reading and writing only the
//! lower triangle. No allocation: the factor overwrites the input. Sized for the solver's
//! nv ≤ ~40 Hessians (contact-sim.md §4: "a hand-written in-place Cholesky is fine").
//!
//! Inputs/outputs: `a` (n·n, column-major; entry (i, j) at `a[i + j*n]`). On success the lower
//! triangle holds L; the strict upper triangle is left untouched and must not be read.

/// Factor the lower triangle of the column-major n×n matrix `a` in place.
///
/// Returns `Err(j)` with the first column whose pivot is not strictly positive and finite; the
/// buffer is then partially overwritten and must be rebuilt before another attempt.
pub(crate) fn factor_in_place(a: &mut [f64], n: usize) -> Result<(), usize> {
    debug_assert!(a.len() >= n * n);
    for j in 0..n {
        let (done, rest) = a.split_at_mut(j * n);
        let col_j = &mut rest[j..n];
        // a[j.., j] -= L[j.., 0..j] · L[j, 0..j]ᵀ, four columns of L per pass
        let mut k = 0;
        while k + 4 <= j {
            let l = [
                done[j + k * n],
                done[j + (k + 1) * n],
                done[j + (k + 2) * n],
                done[j + (k + 3) * n],
            ];
            let c0 = &done[k * n + j..k * n + n];
            let c1 = &done[(k + 1) * n + j..(k + 1) * n + n];
            let c2 = &done[(k + 2) * n + j..(k + 2) * n + n];
            let c3 = &done[(k + 3) * n + j..(k + 3) * n + n];
            for ((((x, a0), a1), a2), a3) in col_j.iter_mut().zip(c0).zip(c1).zip(c2).zip(c3) {
                *x -= (l[0] * a0 + l[1] * a1) + (l[2] * a2 + l[3] * a3);
            }
            k += 4;
        }
        while k < j {
            let ljk = done[j + k * n];
            for (x, c) in col_j.iter_mut().zip(&done[k * n + j..k * n + n]) {
                *x -= c * ljk;
            }
            k += 1;
        }
        // pivot
        let d = col_j[0];
        if !(d > 0.0 && d.is_finite()) {
            return Err(j);
        }
        let d = d.sqrt();
        col_j[0] = d;
        let inv = 1.0 / d;
        for x in &mut col_j[1..] {
            *x *= inv;
        }
    }
    Ok(())
}

/// Solve (L·Lᵀ)·x = b in place, with L from [`factor_in_place`]; `x` holds b on entry.
pub(crate) fn solve_in_place(l: &[f64], n: usize, x: &mut [f64]) {
    debug_assert!(l.len() >= n * n && x.len() >= n);
    let col = |j: usize, from: usize| &l[j * n + from..j * n + n];
    // forward substitution L·y = b, four columns per pass
    let mut j = 0;
    while j + 4 <= n {
        for t in j..j + 4 {
            x[t] /= l[t + t * n];
            for u in t + 1..j + 4 {
                x[u] -= l[u + t * n] * x[t];
            }
        }
        let y = [x[j], x[j + 1], x[j + 2], x[j + 3]];
        let (c0, c1, c2, c3) = (
            col(j, j + 4),
            col(j + 1, j + 4),
            col(j + 2, j + 4),
            col(j + 3, j + 4),
        );
        for ((((xi, a0), a1), a2), a3) in x[j + 4..n].iter_mut().zip(c0).zip(c1).zip(c2).zip(c3) {
            *xi -= (a0 * y[0] + a1 * y[1]) + (a2 * y[2] + a3 * y[3]);
        }
        j += 4;
    }
    while j < n {
        x[j] /= l[j + j * n];
        let xj = x[j];
        for (xi, c) in x[j + 1..n].iter_mut().zip(col(j, j + 1)) {
            *xi -= c * xj;
        }
        j += 1;
    }
    // back substitution Lᵀ·x = y, from the bottom: the trailing columns first, then blocks of
    // four whose dots with the solved tail share one pass
    let mut j = n;
    while !j.is_multiple_of(4) {
        j -= 1;
        let s = dot(&x[j + 1..n], col(j, j + 1));
        x[j] = (x[j] - s) / l[j + j * n];
    }
    while j >= 4 {
        j -= 4;
        let tail = &x[j + 4..n];
        let (c0, c1, c2, c3) = (
            col(j, j + 4),
            col(j + 1, j + 4),
            col(j + 2, j + 4),
            col(j + 3, j + 4),
        );
        let mut s = [0.0; 4];
        for ((((xi, a0), a1), a2), a3) in tail.iter().zip(c0).zip(c1).zip(c2).zip(c3) {
            s[0] += a0 * xi;
            s[1] += a1 * xi;
            s[2] += a2 * xi;
            s[3] += a3 * xi;
        }
        for t in (j..j + 4).rev() {
            let mut v = x[t] - s[t - j];
            for u in t + 1..j + 4 {
                v -= l[u + t * n] * x[u];
            }
            x[t] = v / l[t + t * n];
        }
    }
}

/// Solve L·X = B in place for m right-hand sides stored row-major in `x` (n × m: row i holds
/// the i-th entry of every right-hand side, so the inner loop runs over m contiguous values).
pub(crate) fn solve_lower_rows_in_place(l: &[f64], n: usize, x: &mut [f64], m: usize) {
    debug_assert!(l.len() >= n * n && x.len() >= n * m);
    if m == 0 {
        return;
    }
    for j in 0..n {
        let inv = 1.0 / l[j + j * n];
        let (head, tail) = x.split_at_mut((j + 1) * m);
        let xj = &mut head[j * m..];
        for v in xj.iter_mut() {
            *v *= inv;
        }
        for (i, xi) in tail.chunks_exact_mut(m).enumerate() {
            let lij = l[j + 1 + i + j * n];
            if lij != 0.0 {
                for (a, b) in xi.iter_mut().zip(xj.iter()) {
                    *a -= lij * b;
                }
            }
        }
    }
}

/// a·b with four independent accumulators, so the reduction is not bound by the latency of one
/// serial chain of additions (and vectorises).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0; 4];
    let (ac, bc) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ar, br) = (ac.remainder(), bc.remainder());
    for (x, y) in ac.zip(bc) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    let mut s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for (x, y) in ar.iter().zip(br) {
        s += x * y;
    }
    s
}

/// y = S·x for a full symmetric column-major n×n `s` (column axpys, no reductions).
#[inline]
pub(crate) fn symv(s: &[f64], n: usize, x: &[f64], y: &mut [f64]) {
    y[..n].fill(0.0);
    for (j, &xj) in x.iter().enumerate().take(n) {
        if xj != 0.0 {
            for (yi, sij) in y[..n].iter_mut().zip(&s[j * n..(j + 1) * n]) {
                *yi += sij * xj;
            }
        }
    }
}

/// True when every entry is finite, without branches (an OR over the exponent bits).
#[inline]
pub(crate) fn all_finite(x: &[f64]) -> bool {
    const EXP: u64 = 0x7ff0_0000_0000_0000;
    x.iter()
        .fold(0u64, |bad, v| bad | u64::from(v.to_bits() & EXP == EXP))
        == 0
}

#[cfg(test)]
#[allow(non_snake_case)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_spd(n: usize, rng: &mut ChaCha8Rng) -> DMatrix<f64> {
        let b = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
        &b * b.transpose() + DMatrix::identity(n, n) * 0.1
    }

    #[test]
    fn factor_and_solve_reproduce_a_random_spd_system() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for n in [1, 2, 3, 4, 5, 7, 8, 9, 22, 40] {
            let a = random_spd(n, &mut rng);
            let x_true = DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0));
            let b = &a * &x_true;
            let mut l = a.clone();
            factor_in_place(l.as_mut_slice(), n).expect("SPD");
            let mut x = b.clone();
            solve_in_place(l.as_slice(), n, x.as_mut_slice());
            let err = (&x - &x_true).norm() / x_true.norm();
            assert!(err < 1e-10, "n = {n}: relative error {err}");
            // L·Lᵀ = A on the lower triangle
            let lower = DMatrix::from_fn(n, n, |i, j| if i >= j { l[(i, j)] } else { 0.0 });
            let rec = &lower * lower.transpose();
            assert!((rec - &a).norm() < 1e-12 * a.norm());
            // L·Y = B for 3 right-hand sides at once, row-major
            let B = DMatrix::from_fn(n, 3, |_, _| rng.random_range(-1.0..1.0));
            let mut rows: Vec<f64> = (0..n)
                .flat_map(|i| (0..3).map(move |r| (i, r)))
                .map(|(i, r)| B[(i, r)])
                .collect();
            solve_lower_rows_in_place(l.as_slice(), n, &mut rows, 3);
            for r in 0..3 {
                let y = DVector::from_fn(n, |i, _| rows[i * 3 + r]);
                assert!((&lower * &y - B.column(r)).norm() < 1e-10 * (1.0 + B.norm()));
            }
        }
    }

    #[test]
    fn dot_symv_and_finiteness_kernels() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for n in [0, 1, 3, 4, 7, 22] {
            let a = DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0));
            let b = DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0));
            assert!((dot(a.as_slice(), b.as_slice()) - a.dot(&b)).abs() < 1e-14);
            let S = random_spd(n.max(1), &mut rng);
            let x = DVector::from_fn(n.max(1), |_, _| rng.random_range(-1.0..1.0));
            let mut y = DVector::zeros(n.max(1));
            symv(S.as_slice(), n.max(1), x.as_slice(), y.as_mut_slice());
            assert!((y - &S * &x).norm() < 1e-12);
        }
        assert!(all_finite(&[0.0, -1e308, f64::MIN_POSITIVE, 1e-320]));
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert!(!all_finite(&[1.0, bad, 2.0]));
        }
    }

    #[test]
    fn indefinite_matrix_reports_the_failing_column() {
        let mut a = DMatrix::from_row_slice(3, 3, &[4.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0]);
        assert_eq!(factor_in_place(a.as_mut_slice(), 3), Err(1));
        let mut nan = DMatrix::from_element(2, 2, f64::NAN);
        assert_eq!(factor_in_place(nan.as_mut_slice(), 2), Err(0));
    }
}
