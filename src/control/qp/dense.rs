//! Dense kernels of the QP solver on column-major buffers: dot/axpy, Householder reflectors,
//! Cholesky, triangular solves and Givens rotations.
//!
//! Implements Golub & Van Loan, *Matrix Computations* (4th ed.): Householder vectors
//! (Alg. 5.1.1, LAPACK `dlarfg` sign convention), the left-looking Cholesky (Alg. 4.2.1) and
//! Givens rotations (Alg. 5.1.3). Sized for the OSC's n ≤ ~60; no allocation, no `unsafe`.
//! Entry (i, j) of an r-row column-major buffer is at `a[i + j*r]`.

/// a·b with four independent accumulators (vectorises; not bound by one addition chain).
#[inline]
pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0; 4];
    let (ac, bc) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ar, br) = (ac.remainder(), bc.remainder());
    for (x, y) in ac.zip(bc) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for (x, y) in ar.iter().zip(br) {
        s += x * y;
    }
    s
}

/// y += alpha·x.
#[inline]
pub(super) fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// True when every entry is finite (an OR over the exponent bits, no branches).
#[inline]
pub(super) fn all_finite(x: &[f64]) -> bool {
    const EXP: u64 = 0x7ff0_0000_0000_0000;
    x.iter()
        .fold(0u64, |bad, v| bad | u64::from(v.to_bits() & EXP == EXP))
        == 0
}

/// Householder reflector H = I − τ·v·vᵀ with v = [1; v₁..] and H·x = β·e₁ (LAPACK `dlarfg`):
/// on return x\[0\] = β and x[1..] = v[1..]; returns τ (0 when x[1..] = 0, H = I).
#[inline]
pub(super) fn householder(x: &mut [f64]) -> f64 {
    let (head, tail) = x.split_at_mut(1);
    let alpha = head[0];
    let sigma = dot(tail, tail);
    if sigma == 0.0 {
        return 0.0;
    }
    let mu = (alpha * alpha + sigma).sqrt();
    let beta = if alpha <= 0.0 { mu } else { -mu };
    let v0 = alpha - beta;
    let inv = 1.0 / v0;
    for t in tail.iter_mut() {
        *t *= inv;
    }
    head[0] = beta;
    (beta - alpha) / beta
}

/// y ← (I − τ·v·vᵀ)·y, v and y of the same length (v\[0\] = 1 for a Householder vector).
#[inline]
pub(super) fn apply_reflector(v: &[f64], tau: f64, y: &mut [f64]) {
    if tau == 0.0 {
        return;
    }
    let w = tau * dot(v, y);
    axpy(-w, v, y);
}

/// Apply H = I − τ·v·vᵀ from the left to rows `row0..row0 + v.len()`, columns `cols` of the
/// row-major buffer `a` with row stride `ld`: w = τ·vᵀA (four rows per pass), then
/// A −= v·wᵀ, both along the rows. `w` is scratch of at least `cols.len()` entries.
pub(super) fn reflect_rows(
    v: &[f64],
    tau: f64,
    a: &mut [f64],
    ld: usize,
    row0: usize,
    cols: std::ops::Range<usize>,
    w: &mut [f64],
) {
    if tau == 0.0 || cols.is_empty() {
        return;
    }
    let nc = cols.len();
    let w = &mut w[..nc];
    w.fill(0.0);
    let row = |i: usize| (row0 + i) * ld + cols.start;
    let mut i = 0;
    while i + 4 <= v.len() {
        let (r0, r1, r2, r3) = (row(i), row(i + 1), row(i + 2), row(i + 3));
        let (v0, v1, v2, v3) = (v[i], v[i + 1], v[i + 2], v[i + 3]);
        for ((((wj, a0), a1), a2), a3) in w
            .iter_mut()
            .zip(&a[r0..r0 + nc])
            .zip(&a[r1..r1 + nc])
            .zip(&a[r2..r2 + nc])
            .zip(&a[r3..r3 + nc])
        {
            *wj += (v0 * a0 + v1 * a1) + (v2 * a2 + v3 * a3);
        }
        i += 4;
    }
    while i < v.len() {
        let r = row(i);
        axpy(v[i], &a[r..r + nc], w);
        i += 1;
    }
    for wj in w.iter_mut() {
        *wj *= tau;
    }
    for (i, vi) in v.iter().enumerate() {
        if *vi != 0.0 {
            let r = row(i);
            axpy(-vi, w, &mut a[r..r + nc]);
        }
    }
}

/// NaN when any entry is NaN or ±∞, else 0 (Σ (x − x) in eight independent lanes).
#[inline]
#[allow(clippy::eq_op, reason = "x − x is NaN exactly when x is NaN or ±∞")]
pub(super) fn nonfinite_marker(x: &[f64]) -> f64 {
    let mut acc = [0.0f64; 8];
    let chunks = x.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for l in 0..8 {
            acc[l] += c[l] - c[l];
        }
    }
    let mut s = acc.iter().sum::<f64>();
    for v in rest {
        s += v - v;
    }
    s
}

/// Factor the lower triangle of the column-major n×n `a` in place, A = L·Lᵀ.
///
/// A pivot must exceed `min_pivot` (and be finite); otherwise returns `Err(j)` for the first
/// failing column, with the buffer partially overwritten. The strict upper triangle is not read.
pub(super) fn cholesky_in_place(a: &mut [f64], n: usize, min_pivot: f64) -> Result<(), usize> {
    debug_assert!(a.len() >= n * n);
    for j in 0..n {
        let (done, rest) = a.split_at_mut(j * n);
        let col_j = &mut rest[j..n];
        // a[j.., j] −= L[j.., 0..j]·L[j, 0..j]ᵀ, column by column (left-looking)
        for k in 0..j {
            let ljk = done[j + k * n];
            if ljk != 0.0 {
                axpy(-ljk, &done[k * n + j..k * n + n], col_j);
            }
        }
        let d = col_j[0];
        if !(d > min_pivot && d.is_finite()) {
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

/// Solve U·x = b in place for the leading k×k upper triangle of the column-major buffer `u`
/// with `ld` rows (`x` holds b on entry; column-oriented, so every inner loop is contiguous).
#[inline]
pub(super) fn solve_upper(u: &[f64], ld: usize, k: usize, x: &mut [f64]) {
    for j in (0..k).rev() {
        let xj = x[j] / u[j + j * ld];
        x[j] = xj;
        if xj != 0.0 {
            axpy(-xj, &u[j * ld..j * ld + j], &mut x[..j]);
        }
    }
}

/// Givens rotation (c, s, r) with [c s; −s c]·[a; b] = [r; 0], r = hypot(a, b) ≥ 0.
#[inline]
pub(super) fn givens(a: f64, b: f64) -> (f64, f64, f64) {
    if b == 0.0 {
        if a >= 0.0 {
            (1.0, 0.0, a)
        } else {
            (-1.0, 0.0, -a)
        }
    } else {
        // no overflow guard (hypot): QP data are far from 1e154
        let r = (a * a + b * b).sqrt();
        (a / r, b / r, r)
    }
}

/// (x, y) ← (c·x + s·y, −s·x + c·y), elementwise.
#[inline]
pub(super) fn rotate(c: f64, s: f64, x: &mut [f64], y: &mut [f64]) {
    for (xi, yi) in x.iter_mut().zip(y.iter_mut()) {
        let (a, b) = (*xi, *yi);
        *xi = c * a + s * b;
        *yi = c * b - s * a;
    }
}

/// Two distinct columns `i < j` of a column-major buffer with `ld` rows, both mutable.
#[inline]
pub(super) fn two_columns(
    a: &mut [f64],
    ld: usize,
    i: usize,
    j: usize,
) -> (&mut [f64], &mut [f64]) {
    debug_assert!(i < j);
    let (left, right) = a.split_at_mut(j * ld);
    (&mut left[i * ld..(i + 1) * ld], &mut right[..ld])
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn householder_maps_x_to_beta_e1() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for n in [1, 2, 5, 13] {
            for sign in [1.0, -1.0] {
                let x: Vec<f64> = (0..n)
                    .map(|i| {
                        if i == 0 {
                            sign * 0.7
                        } else {
                            rng.random_range(-1.0..1.0)
                        }
                    })
                    .collect();
                let mut v = x.clone();
                let tau = householder(&mut v);
                let beta = v[0];
                let mut y = x.clone();
                let mut vf = v.clone();
                vf[0] = 1.0;
                apply_reflector(&vf, tau, &mut y);
                assert!((y[0] - beta).abs() < 1e-14);
                assert!(y[1..].iter().all(|t| t.abs() < 1e-14));
                let norm = x.iter().map(|t| t * t).sum::<f64>().sqrt();
                assert!((beta.abs() - norm).abs() < 1e-14);
                // H is an involution
                apply_reflector(&vf, tau, &mut y);
                assert!(y.iter().zip(&x).all(|(a, b)| (a - b).abs() < 1e-14));
            }
        }
    }

    #[test]
    fn cholesky_and_triangular_solves_reproduce_random_systems() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for n in [0, 1, 2, 7, 20] {
            let b = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
            let a = &b * b.transpose() + DMatrix::identity(n, n) * 0.1;
            let mut l = a.clone();
            cholesky_in_place(l.as_mut_slice(), n, 0.0).expect("SPD");
            let lower = DMatrix::from_fn(n, n, |i, j| if i >= j { l[(i, j)] } else { 0.0 });
            assert!((&lower * lower.transpose() - &a).norm() < 1e-12 * (1.0 + a.norm()));
            // U = Lᵀ stored as an upper triangle
            let u = lower.transpose();
            let rhs = DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0));
            let mut x = rhs.clone();
            solve_upper(u.as_slice(), n, n, x.as_mut_slice());
            assert!((&u * &x - &rhs).norm() < 1e-10);
        }
        let mut indefinite = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        assert_eq!(cholesky_in_place(indefinite.as_mut_slice(), 2, 0.0), Err(1));
    }

    #[test]
    fn givens_zeroes_the_second_entry() {
        for (a, b) in [(3.0, 4.0), (-1.0, 2.0), (0.0, -5.0), (-2.0, 0.0)] {
            let (c, s, r) = givens(a, b);
            assert!((c * a + s * b - r).abs() < 1e-14 && (c * b - s * a).abs() < 1e-14);
            assert!(r >= 0.0);
        }
        assert!(all_finite(&[1.0, -1e300]) && !all_finite(&[f64::NAN]));
    }
}
