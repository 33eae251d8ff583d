//! Dense in-place Cholesky factorisation A = L·Lᵀ and the matching solve, for the SAP Newton step.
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
        // a[j.., j] -= L[j.., 0..j] · L[j, 0..j]ᵀ (column axpys, contiguous in memory)
        for k in 0..j {
            let ljk = a[j + k * n];
            if ljk != 0.0 {
                let (left, right) = a.split_at_mut(j * n);
                let col_k = &left[k * n + j..k * n + n];
                let col_j = &mut right[j..n];
                for (x, l) in col_j.iter_mut().zip(col_k) {
                    *x -= l * ljk;
                }
            }
        }
        // pivot
        let d = a[j + j * n];
        if !(d > 0.0 && d.is_finite()) {
            return Err(j);
        }
        let d = d.sqrt();
        a[j + j * n] = d;
        let inv = 1.0 / d;
        for x in &mut a[j * n + j + 1..j * n + n] {
            *x *= inv;
        }
    }
    Ok(())
}

/// Solve (L·Lᵀ)·x = b in place, with L from [`factor_in_place`]; `x` holds b on entry.
pub(crate) fn solve_in_place(l: &[f64], n: usize, x: &mut [f64]) {
    debug_assert!(l.len() >= n * n && x.len() >= n);
    // forward substitution L·y = b, column oriented
    for j in 0..n {
        let xj = x[j] / l[j + j * n];
        x[j] = xj;
        if xj != 0.0 {
            for (xi, lij) in x[j + 1..n].iter_mut().zip(&l[j * n + j + 1..j * n + n]) {
                *xi -= lij * xj;
            }
        }
    }
    // back substitution Lᵀ·x = y, dot products down the columns of L
    for j in (0..n).rev() {
        let s: f64 = x[j + 1..n]
            .iter()
            .zip(&l[j * n + j + 1..j * n + n])
            .map(|(xi, lij)| xi * lij)
            .sum();
        x[j] = (x[j] - s) / l[j + j * n];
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
        for n in [1, 2, 5, 22, 40] {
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
    fn indefinite_matrix_reports_the_failing_column() {
        let mut a = DMatrix::from_row_slice(3, 3, &[4.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0]);
        assert_eq!(factor_in_place(a.as_mut_slice(), 3), Err(1));
        let mut nan = DMatrix::from_element(2, 2, f64::NAN);
        assert_eq!(factor_in_place(nan.as_mut_slice(), 2), Err(0));
    }
}
