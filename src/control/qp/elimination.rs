//! Equality elimination by the null-space method: a rank-revealing QR of A_eqᵀ.
//!
//! Implements Nocedal & Wright, *Numerical Optimization* (2nd ed.), §16.2 ("Null-space method")
//! with §15.3's orthogonal basis, on a Householder QR with column pivoting (Businger & Golub
//! 1965; Golub & Van Loan Alg. 5.4.1, with LAPACK `dgeqp3`'s norm downdating):
//!
//!   A_eqᵀ·Π = Q·[R₁₁ R₁₂; 0 0],   Q = [Q₁ Q₂] (n × r | n × (n − r)),
//!
//! r the numerical rank. Then x = x_p + Z·z with x_p = Q₁·R₁₁⁻ᵀ·(Πᵀb)[..r] and Z = Q₂
//! (orthonormal, A_eq·Z = 0). The rows left out (pivoted positions r..m) are redundant; the
//! caller checks that x_p satisfies them, which is how inconsistent equalities are detected.
//! Multipliers: A_eqᵀ·y = −ρ is solved as R₁₁·(Πᵀy)[..r] = −(Q₁ᵀρ), the redundant rows set
//! to 0 (the basic solution).
//!
//! Two departures from the textbook QR, both for speed on the OSC's sparse equalities:
//! - the equality rows are first scaled to unit norm (row equilibration; the feasible set is
//!   unchanged and the multipliers are scaled back), so norms compare rows fairly;
//! - pivoting is by threshold: among the columns whose remaining norm is at least
//!   [`PIVOT_THRESHOLD`] times the largest, the one with the shortest support (last nonzero
//!   variable) goes first. Constraints on few variables (no-slip, loop closure: v̇ only) are
//!   then eliminated first and their reflectors touch only rows k..bottom. Rank decisions
//!   still use the largest remaining norm.
//!
//! Layout: `t` is A_eqᵀ stored row-major (n × m, row i = variable i, so it is A_eq's own
//! column-major storage); the reflectors are kept contiguous (leading 1 included) in `v`; the
//! null-space basis `z` is row-major (n × (n − r)). Every inner loop is then an axpy along a
//! row.

use super::dense::{apply_reflector, axpy, dot, householder, reflect_rows};

/// Threshold of the pivot choice: a pivot column's remaining norm is at least this times the
/// largest one's.
pub(super) const PIVOT_THRESHOLD: f64 = 0.1;

/// A rank-revealing QR of the stacked equality rows, and what is derived from it.
#[derive(Debug, Default)]
pub(super) struct Elimination {
    n: usize,
    m: usize,
    rank: usize,
    /// n × m row-major: A_eqᵀ on entry, R (upper triangle) after [`Elimination::factor`].
    pub t: Vec<f64>,
    /// m: right-hand sides in row order.
    pub b: Vec<f64>,
    /// Reflector k: v[voff[k]..voff[k] + (vbot[k] − k)], acting on rows k..vbot[k].
    v: Vec<f64>,
    voff: Vec<usize>,
    vbot: Vec<usize>,
    tau: Vec<f64>,
    /// Column j of the factor is equality row `perm[j]`.
    perm: Vec<usize>,
    norms: Vec<f64>,
    norms0: Vec<f64>,
    /// Support bound (1 + last nonzero row) of each column.
    bottom: Vec<usize>,
    /// Row norms ‖aⱼ‖₂ and scales 1/‖aⱼ‖ of the equilibration (row order; scale 1 for a
    /// zero row).
    row_norms: Vec<f64>,
    scale: Vec<f64>,
    /// n × (n − r) null-space basis, row-major.
    pub z: Vec<f64>,
    /// Particular solution (n).
    pub xp: Vec<f64>,
    work: Vec<f64>,
}

impl Elimination {
    /// Size the buffers for n variables and m equality rows (no allocation once grown); `t`
    /// and `b` must then be filled.
    pub(super) fn reset(&mut self, n: usize, m: usize) {
        self.n = n;
        self.m = m;
        self.rank = 0;
        resize(&mut self.t, n * m);
        resize(&mut self.b, m);
        resize(&mut self.v, n * n.min(m));
        resize(&mut self.tau, n.min(m));
        resize_usize(&mut self.voff, n.min(m));
        resize_usize(&mut self.vbot, n.min(m));
        resize_usize(&mut self.perm, m);
        resize_usize(&mut self.bottom, m);
        resize(&mut self.norms, m);
        resize(&mut self.norms0, m);
        resize(&mut self.scale, m);
        resize(&mut self.row_norms, m);
        resize(&mut self.xp, n);
        resize(&mut self.work, n.max(m));
    }

    /// Numerical rank r of the last factorisation.
    #[cfg(test)]
    pub(super) fn rank(&self) -> usize {
        self.rank
    }

    /// Householder QR with threshold column pivoting of `t` (see the module header); stops
    /// when the largest remaining column norm of the unit-scaled columns is at most
    /// `rank_tolerance`. Returns the rank.
    pub(super) fn factor(&mut self, rank_tolerance: f64) -> usize {
        let (n, m) = (self.n, self.m);
        let t = &mut self.t;
        // column norms and supports, then unit scaling of every column (equality row)
        self.norms.fill(0.0);
        self.bottom.fill(0);
        for (i, row) in t.chunks_exact(m.max(1)).take(n).enumerate() {
            for ((nj, bj), a) in self.norms.iter_mut().zip(self.bottom.iter_mut()).zip(row) {
                *nj += a * a;
                *bj = if *a != 0.0 { i + 1 } else { *bj };
            }
        }
        for j in 0..m {
            let norm = self.norms[j].sqrt();
            self.row_norms[j] = norm;
            self.scale[j] = if norm > 0.0 { 1.0 / norm } else { 1.0 };
            self.norms[j] = if norm > 0.0 { 1.0 } else { 0.0 };
            self.norms0[j] = self.norms[j];
            self.perm[j] = j;
        }
        for row in t.chunks_exact_mut(m.max(1)).take(n) {
            for (a, s) in row.iter_mut().zip(&self.scale) {
                *a *= s;
            }
        }

        let kmax = n.min(m);
        self.rank = kmax;
        let threshold = PIVOT_THRESHOLD * PIVOT_THRESHOLD;
        let mut off = 0;
        for k in 0..kmax {
            // rank test on the largest remaining norm (recomputed exactly when it fails)
            let mut jmax = argmax(&self.norms[k..m]) + k;
            if !(self.norms[jmax].sqrt() > rank_tolerance) {
                exact_norms(t, n, m, k, &mut self.norms, &mut self.norms0);
                jmax = argmax(&self.norms[k..m]) + k;
                if !(self.norms[jmax].sqrt() > rank_tolerance) {
                    self.rank = k;
                    break;
                }
            }
            // threshold pivot: shortest support among the large enough columns (the downdated
            // norms are trusted as in LAPACK `dgeqp3`: one that lost eight digits to
            // cancellation was recomputed when it was downdated)
            let big = threshold * self.norms[jmax];
            let mut p = jmax;
            for j in k..m {
                if self.norms[j] >= big
                    && (self.bottom[j] < self.bottom[p]
                        || (self.bottom[j] == self.bottom[p] && self.norms[j] > self.norms[p]))
                {
                    p = j;
                }
            }
            if p != k {
                for row in t.chunks_exact_mut(m).take(n) {
                    row.swap(k, p);
                }
                self.perm.swap(k, p);
                self.norms.swap(k, p);
                self.norms0.swap(k, p);
                self.bottom.swap(k, p);
            }
            // reflector of column k on rows k..bot (gathered into v), applied to the right
            let bot = self.bottom[k].max(k + 1);
            let len = bot - k;
            let v = &mut self.v[off..off + len];
            for (idx, vi) in v.iter_mut().enumerate() {
                *vi = t[(k + idx) * m + k];
            }
            let tau = householder(v);
            t[k * m + k] = v[0];
            v[0] = 1.0;
            for i in k + 1..bot {
                t[i * m + k] = 0.0;
            }
            self.tau[k] = tau;
            self.voff[k] = off;
            self.vbot[k] = bot;
            off += len;
            reflect_rows(v, tau, t, m, k, k + 1..m, &mut self.work);
            // supports and norm downdates from row k
            for j in k + 1..m {
                if tau != 0.0 {
                    self.bottom[j] = self.bottom[j].max(bot);
                }
                let akj = t[k * m + j];
                let downdated = self.norms[j] - akj * akj;
                if downdated <= 1e-8 * self.norms0[j] {
                    self.norms[j] = column_norm2(t, n, m, k + 1, j);
                    self.norms0[j] = self.norms[j];
                } else {
                    self.norms[j] = downdated;
                }
            }
        }
        self.rank
    }

    /// ‖aₖ‖₂ of equality row k (row order), from the equilibration.
    pub(super) fn row_norm(&self, k: usize) -> f64 {
        self.row_norms[k]
    }

    /// Reflector k (leading 1 included) and the first row it acts on.
    fn reflector(&self, k: usize) -> &[f64] {
        &self.v[self.voff[k]..self.voff[k] + self.vbot[k] - k]
    }

    /// x_p = Q₁·R₁₁⁻ᵀ·(Πᵀb)[..r], the minimum-norm solution of the independent rows.
    pub(super) fn particular_solution(&mut self) {
        let (m, r) = (self.m, self.rank);
        let mut y = std::mem::take(&mut self.xp);
        y.fill(0.0);
        for (yj, &row) in y.iter_mut().zip(&self.perm[..r]) {
            *yj = self.b[row] * self.scale[row];
        }
        // R₁₁ᵀ·y = c, forward, with the updates along the rows of R
        for i in 0..r {
            let yi = y[i] / self.t[i * m + i];
            y[i] = yi;
            axpy(-yi, &self.t[i * m + i + 1..i * m + r], &mut y[i + 1..r]);
        }
        for k in (0..r).rev() {
            let bot = self.vbot[k];
            apply_reflector(self.reflector(k), self.tau[k], &mut y[k..bot]);
        }
        self.xp = y;
    }

    /// Z = Q₂ = Q·[0; I] (n × (n − r), row-major), by backward accumulation of the reflectors.
    pub(super) fn null_basis(&mut self) {
        let (n, r) = (self.n, self.rank);
        let nz = n - r;
        resize(&mut self.z, n * nz);
        self.z.fill(0.0);
        for c in 0..nz {
            self.z[(r + c) * nz + c] = 1.0;
        }
        let mut z = std::mem::take(&mut self.z);
        let mut work = std::mem::take(&mut self.work);
        for k in (0..r).rev() {
            reflect_rows(
                self.reflector(k),
                self.tau[k],
                &mut z,
                nz,
                k,
                0..nz,
                &mut work,
            );
        }
        self.z = z;
        self.work = work;
    }

    /// Equality multipliers y (m, row order) with A_eqᵀ·y = −ρ in the least-squares sense: the
    /// residual of ρ outside range(A_eqᵀ) is what the reduced problem left (zero at an optimum).
    pub(super) fn multipliers(&mut self, rho: &[f64], y: &mut [f64]) {
        let (n, m, r) = (self.n, self.m, self.rank);
        let mut w = std::mem::take(&mut self.work);
        for (wi, ri) in w[..n].iter_mut().zip(rho) {
            *wi = -ri;
        }
        for k in 0..r {
            let bot = self.vbot[k];
            apply_reflector(self.reflector(k), self.tau[k], &mut w[k..bot]);
        }
        // R₁₁·y = w[..r], backward, with dots along the rows of R
        for i in (0..r).rev() {
            let s = dot(&self.t[i * m + i + 1..i * m + r], &w[i + 1..r]);
            w[i] = (w[i] - s) / self.t[i * m + i];
        }
        y[..m].fill(0.0);
        for (wj, &row) in w.iter().zip(&self.perm[..r]) {
            y[row] = wj * self.scale[row];
        }
        self.work = w;
    }
}

/// ‖t[k.., j]‖² of the row-major n × m buffer `t` (four accumulators).
fn column_norm2(t: &[f64], n: usize, m: usize, k: usize, j: usize) -> f64 {
    let mut acc = [0.0; 4];
    for (c, i) in (k..n).enumerate() {
        let a = t[i * m + j];
        acc[c % 4] += a * a;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// Exact remaining norms² (rows k..) of columns k.., accumulated along the rows.
fn exact_norms(t: &[f64], n: usize, m: usize, k: usize, norms: &mut [f64], norms0: &mut [f64]) {
    norms[k..m].fill(0.0);
    for i in k..n {
        for (nj, a) in norms[k..m].iter_mut().zip(&t[i * m + k..(i + 1) * m]) {
            *nj += a * a;
        }
    }
    norms0[k..m].copy_from_slice(&norms[k..m]);
}

/// Index of the largest entry (0 for an empty or all-NaN slice).
fn argmax(x: &[f64]) -> usize {
    let mut best = 0;
    for (i, v) in x.iter().enumerate() {
        if *v > x[best] {
            best = i;
        }
    }
    best
}

/// Set the length of `v` (entries unspecified); allocates only when it grows past capacity.
pub(super) fn resize(v: &mut Vec<f64>, len: usize) {
    if v.len() != len {
        v.resize(len, 0.0);
    }
}

/// [`resize`] for index buffers.
pub(super) fn resize_usize(v: &mut Vec<usize>, len: usize) {
    if v.len() != len {
        v.resize(len, 0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Eliminate A·x = b (A is m × n; its column-major storage is t's row-major layout).
    fn eliminate(A: &DMatrix<f64>, b: &DVector<f64>) -> Elimination {
        let (m, n) = A.shape();
        let mut e = Elimination::default();
        e.reset(n, m);
        e.t.copy_from_slice(A.as_slice());
        e.b.copy_from_slice(b.as_slice());
        e.factor(1e-9);
        e.particular_solution();
        e.null_basis();
        e
    }

    fn basis(e: &Elimination, n: usize) -> DMatrix<f64> {
        let nz = n - e.rank();
        DMatrix::from_row_slice(n, nz, &e.z)
    }

    #[test]
    fn particular_solution_and_null_basis_of_a_rank_deficient_system() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (n, m) = (9, 6);
        // rows 4 and 5 repeat combinations of rows 0..4: rank 4; a few zeros for the supports
        let mut A = DMatrix::from_fn(m, n, |i, j| {
            if j > 5 + i {
                0.0
            } else {
                rng.random_range(-1.0..1.0)
            }
        });
        let r4 = A.row(0) * 2.0 - A.row(2);
        A.set_row(4, &r4);
        let r5 = A.row(1) + A.row(3) * 0.5;
        A.set_row(5, &r5);
        let x_true = DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0));
        let b = &A * &x_true;
        let mut e = eliminate(&A, &b);
        assert_eq!(e.rank(), 4);
        let xp = DVector::from_column_slice(&e.xp);
        assert!((&A * &xp - &b).amax() < 1e-12);
        let Z = basis(&e, n);
        assert!((&A * &Z).amax() < 1e-12);
        let ZtZ = Z.transpose() * &Z;
        assert!((ZtZ - DMatrix::identity(n - 4, n - 4)).amax() < 1e-12);
        // multipliers: for ρ = −Aᵀy₀, Aᵀy = Aᵀy₀
        let y0 = DVector::from_fn(m, |_, _| rng.random_range(-1.0..1.0));
        let rho = -(A.transpose() * &y0);
        let mut y = vec![0.0; m];
        e.multipliers(rho.as_slice(), &mut y);
        let y = DVector::from_vec(y);
        assert!((A.transpose() * (&y - &y0)).amax() < 1e-12);
    }

    #[test]
    fn rows_of_very_different_scales_keep_their_rank() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let (n, m) = (7, 4);
        let mut A = DMatrix::from_fn(m, n, |_, _| rng.random_range(-1.0..1.0));
        A.row_mut(0).scale_mut(1e6);
        A.row_mut(3).scale_mut(1e-6);
        let b = DVector::from_fn(m, |_, _| rng.random_range(-1.0..1.0));
        let e = eliminate(&A, &b);
        assert_eq!(e.rank(), 4);
        let xp = DVector::from_column_slice(&e.xp);
        // residuals relative to each row's scale (x_p is ~1e6 because of row 3)
        let r = &A * &xp - &b;
        for i in 0..m {
            let scale = b[i].abs() + A.row(i).norm() * xp.norm();
            assert!(r[i].abs() < 1e-14 * scale, "{r}");
        }
    }

    #[test]
    fn full_rank_square_and_empty_systems() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let A = DMatrix::from_fn(5, 5, |_, _| rng.random_range(-1.0..1.0));
        let b = DVector::from_fn(5, |_, _| rng.random_range(-1.0..1.0));
        let e = eliminate(&A, &b);
        assert_eq!(e.rank(), 5);
        assert!(e.z.is_empty());
        let xp = DVector::from_column_slice(&e.xp);
        assert!((&A * xp - &b).amax() < 1e-10);
        let e = eliminate(&DMatrix::zeros(0, 3), &DVector::zeros(0));
        assert_eq!(e.rank(), 0);
        assert_eq!(e.z, DMatrix::<f64>::identity(3, 3).as_slice());
        let e = eliminate(&DMatrix::zeros(2, 3), &DVector::zeros(2));
        assert_eq!(e.rank(), 0);
    }
}
