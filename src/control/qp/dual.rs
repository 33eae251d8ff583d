//! The Goldfarb–Idnani dual active-set method on the reduced, inequality-only QP
//!
//!   minimise ½wᵀHw + gᵀw  subject to  lo_k ≤ c_kᵀw ≤ hi_k  (k = 0..m),
//!
//! H symmetric positive definite (nz × nz), C row-major (m × nz).
//!
//! Implements D. Goldfarb and A. Idnani, "A numerically stable dual method for solving strictly
//! convex quadratic programs", Math. Programming 27 (1983) 1–33, in the J/R form of its §4 (the
//! form of Powell's ZQPCVX and of quadprog/eiquadprog): with H = L·Lᵀ and J = L⁻ᵀ·Q, the
//! active normals N satisfy Jᵀ·N = [R; 0] (R upper triangular). One side of a two-sided row is
//! one constraint nᵀw ≥ b: the lower side is (c_k, lo_k), the upper side (−c_k, −hi_k).
//! Stationarity is H·w + g = N·u with u ≥ 0.
//!
//! The iteration starts from the unconstrained minimum w = −H⁻¹g (u empty, dual feasible) and
//! adds the most violated constraint with a primal–dual step; a partial step drops the active
//! constraint whose multiplier reaches zero first (GI steps 2a–2c). A warm start (this file's
//! addition, after the "hot start" of Schmid & Biegler 1994) first adds the previous active set
//! as equalities, skipping rows that are linearly dependent on the ones already in, computes
//! the equality-constrained minimiser and its multipliers in closed form, and drops the most
//! negative multiplier until all are ≥ 0 — which restores GI's invariant (w optimal for its
//! active set, u ≥ 0) from where the main loop continues.
//!
//! [`super::DiagonalQp`] uses the same iteration on a QP with a diagonal H, without the
//! equality elimination: it starts from J = H^(-1/2) ([`DualActiveSet::start_diagonal`]) and
//! continues a saved state after bounds change ([`DualActiveSet::state_holds`],
//! [`DualActiveSet::iterate`]).

use super::dense::{axpy, cholesky_in_place, dot, givens, rotate, solve_upper, two_columns};
use super::elimination::resize;
use super::solution::Bound;

/// The reduced inequality QP (borrowed from the solver's workspace).
pub(super) struct ReducedQp<'a> {
    /// Variables nz.
    pub nz: usize,
    /// H (nz × nz, column-major, lower triangle read); overwritten by its Cholesky factor.
    pub H: &'a mut [f64],
    /// g (nz).
    pub g: &'a [f64],
    /// C (m × nz, row-major).
    pub C: &'a [f64],
    /// Lower bounds (m; −∞ allowed).
    pub lo: &'a [f64],
    /// Upper bounds (m; +∞ allowed).
    pub hi: &'a [f64],
    /// Feasibility tolerance per row (m).
    pub tol: &'a [f64],
    /// Rows that are a unit vector: `unit[k] = i + 1` when row k is eᵢᵀ, 0 otherwise; empty
    /// when not known. Only the search for the most violated row reads it (as wᵢ instead of a
    /// dot product).
    pub unit: &'a [usize],
}

/// How the dual iteration ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum DualOutcome {
    Solved,
    MaxIterations,
    /// Row k cannot be satisfied together with the active set.
    Infeasible(usize),
    NotPositiveDefinite,
    Breakdown,
}

/// Workspace and result of the dual method.
#[derive(Debug, Default)]
pub(super) struct DualActiveSet {
    nz: usize,
    J: Vec<f64>,
    R: Vec<f64>,
    d: Vec<f64>,
    dz: Vec<f64>,
    r: Vec<f64>,
    t: Vec<f64>,
    /// Solution w (nz).
    pub w: Vec<f64>,
    /// Active constraints (row, side), in factorisation order.
    pub active: Vec<(usize, Bound)>,
    /// Their multipliers u ≥ 0.
    pub mult: Vec<f64>,
    rhs: Vec<f64>,
    is_active: Vec<bool>,
    /// Active-set changes of the last solve.
    pub iterations: usize,
    /// Warm-start constraints kept after the independence check and the dual repair.
    pub warm_kept: usize,
}

/// A copy of the whole state; `clone_from` reuses the buffers (a branch-and-bound restores a
/// saved state at every node).
impl Clone for DualActiveSet {
    fn clone(&self) -> Self {
        let mut c = Self::default();
        c.clone_from(self);
        c
    }

    fn clone_from(&mut self, o: &Self) {
        self.nz = o.nz;
        for (a, b) in [
            (&mut self.J, &o.J),
            (&mut self.R, &o.R),
            (&mut self.d, &o.d),
            (&mut self.dz, &o.dz),
            (&mut self.r, &o.r),
            (&mut self.t, &o.t),
            (&mut self.w, &o.w),
            (&mut self.mult, &o.mult),
            (&mut self.rhs, &o.rhs),
        ] {
            a.clone_from(b);
        }
        self.active.clone_from(&o.active);
        self.is_active.clone_from(&o.is_active);
        self.iterations = o.iterations;
        self.warm_kept = o.warm_kept;
    }
}

/// Below this ‖J₂ᵀn‖²/‖Jᵀn‖² a constraint counts as dependent on the active ones (main loop).
const DEPENDENT: f64 = 1e-20;
/// The stricter threshold for warm-start rows, which are optional (keeps R well conditioned).
const WARM_DEPENDENT: f64 = 1e-12;

impl DualActiveSet {
    /// Solve `qp`, first adding `warm` (rows with their sides) when it is not empty.
    pub(super) fn solve(
        &mut self,
        qp: ReducedQp<'_>,
        warm: &[(usize, Bound)],
        max_iterations: usize,
    ) -> DualOutcome {
        let nz = qp.nz;
        self.clear(nz, qp.lo.len());

        // H = L·Lᵀ, J = L⁻ᵀ (upper triangular)
        let max_diag = (0..nz).map(|i| qp.H[i + i * nz]).fold(0.0, f64::max);
        if cholesky_in_place(qp.H, nz, 1e-14 * max_diag).is_err() {
            return DualOutcome::NotPositiveDefinite;
        }
        let L = &*qp.H;
        self.J.fill(0.0);
        for c in 0..nz {
            let x = &mut self.J[c * nz..(c + 1) * nz];
            x[c] = 1.0 / L[c + c * nz];
            for i in (0..c).rev() {
                let s = dot(&L[i * nz + i + 1..i * nz + c + 1], &x[i + 1..c + 1]);
                x[i] = -s / L[i + i * nz];
            }
        }

        // warm start (or none): the minimiser over a dual-feasible active set
        self.warm_start(&qp, warm);
        self.iterate(&qp, max_iterations)
    }

    /// Empty active set and workspace for `nz` variables and `m` rows.
    fn clear(&mut self, nz: usize, m: usize) {
        self.nz = nz;
        self.iterations = 0;
        self.warm_kept = 0;
        self.active.clear();
        self.mult.clear();
        resize(&mut self.J, nz * nz);
        resize(&mut self.R, nz * nz);
        for v in [
            &mut self.d,
            &mut self.dz,
            &mut self.r,
            &mut self.t,
            &mut self.w,
            &mut self.rhs,
        ] {
            resize(v, nz);
        }
        self.is_active.clear();
        self.is_active.resize(m, false);
    }

    /// Starts at the unconstrained minimiser of a QP whose Hessian is the diagonal `h` (all
    /// entries > 0; `qp.H` is not read): J = diag(1/√hᵢ), no Cholesky factorisation. Then
    /// [`Self::iterate`] solves it. False if an entry of `h` is not positive.
    pub(super) fn start_diagonal(&mut self, qp: &ReducedQp<'_>, h: &[f64]) -> bool {
        let nz = qp.nz;
        self.clear(nz, qp.lo.len());
        if !h.iter().all(|&v| v > 0.0 && v.is_finite()) || h.len() != nz {
            return false;
        }
        self.J.fill(0.0);
        for (i, &v) in h.iter().enumerate() {
            self.J[i + i * nz] = 1.0 / v.sqrt();
        }
        self.equality_minimiser(qp);
        true
    }

    /// True when every active constraint holds with equality (within 10× its row's
    /// tolerance) at the current point for `qp`'s bounds: the state is then still GI's
    /// invariant for `qp` (its point optimal for its active set, multipliers ≥ 0) and
    /// [`Self::iterate`] may continue from it after bounds of inactive rows changed.
    pub(super) fn state_holds(&self, qp: &ReducedQp<'_>) -> bool {
        let nz = self.nz;
        if qp.nz != nz || self.is_active.len() != qp.lo.len() {
            return false;
        }
        self.active
            .iter()
            .all(|&(k, side)| match side_data(qp, k, side) {
                Some((sign, b)) => {
                    let v = sign * dot(&qp.C[k * nz..(k + 1) * nz], &self.w) - b;
                    v.abs() <= 10.0 * qp.tol[k]
                }
                None => false,
            })
    }

    /// The GI main loop from the current state (a dual-feasible active set and its
    /// minimiser), until no row is violated. `iterations` counts on from its current value.
    pub(super) fn iterate(&mut self, qp: &ReducedQp<'_>, max_iterations: usize) -> DualOutcome {
        let nz = qp.nz;
        let m = qp.lo.len();
        loop {
            // step 1: the most violated constraint
            let mut best: Option<(usize, Bound)> = None;
            let mut worst = 0.0;
            for k in 0..m {
                if self.is_active[k] {
                    continue;
                }
                let v = match qp.unit.get(k) {
                    Some(&i) if i > 0 => self.w[i - 1],
                    _ => dot(&qp.C[k * nz..(k + 1) * nz], &self.w),
                };
                let below = qp.lo[k] - v;
                if below > qp.tol[k] && below > worst {
                    worst = below;
                    best = Some((k, Bound::Lower));
                }
                let above = v - qp.hi[k];
                if above > qp.tol[k] && above > worst {
                    worst = above;
                    best = Some((k, Bound::Upper));
                }
            }
            let Some((p, side)) = best else {
                return DualOutcome::Solved;
            };
            let Some((sign, b)) = side_data(qp, p, side) else {
                return DualOutcome::Breakdown;
            };
            let cp = &qp.C[p * nz..(p + 1) * nz];
            let mut u_p = 0.0;
            loop {
                if self.iterations >= max_iterations {
                    return DualOutcome::MaxIterations;
                }
                self.iterations += 1;
                // step 2a: primal direction dz = J₂J₂ᵀn and dual direction r = R⁻¹J₁ᵀn
                self.compute_d(cp, sign);
                let q = self.active.len();
                self.dz.fill(0.0);
                for j in q..nz {
                    axpy(self.d[j], &self.J[j * nz..(j + 1) * nz], &mut self.dz);
                }
                self.r[..q].copy_from_slice(&self.d[..q]);
                solve_upper(&self.R, nz, q, &mut self.r);
                // step 2b: partial (dual) step t₁ and full (primal) step t₂
                let mut t1 = f64::INFINITY;
                let mut drop = usize::MAX;
                for i in 0..q {
                    if self.r[i] > 0.0 {
                        let ratio = self.mult[i] / self.r[i];
                        if ratio < t1 {
                            t1 = ratio;
                            drop = i;
                        }
                    }
                }
                let d2 = dot(&self.d[q..], &self.d[q..]);
                let slack = sign * dot(cp, &self.w) - b;
                let t2 = if d2 > DEPENDENT * dot(&self.d, &self.d) {
                    (-slack / d2).max(0.0)
                } else {
                    f64::INFINITY
                };
                let t = t1.min(t2);
                // step 2c
                if t == f64::INFINITY {
                    return DualOutcome::Infeasible(p);
                }
                for i in 0..q {
                    self.mult[i] -= t * self.r[i];
                }
                u_p += t;
                if t2 == f64::INFINITY {
                    // dual step only: drop, then retry the same constraint
                    self.mult[drop] = 0.0;
                    self.drop_constraint(drop);
                    continue;
                }
                axpy(t, &self.dz, &mut self.w);
                if t2 <= t1 {
                    // full step: p joins the active set
                    if !self.add_constraint() {
                        return DualOutcome::Breakdown;
                    }
                    self.active.push((p, side));
                    self.mult.push(u_p);
                    self.is_active[p] = true;
                    break;
                }
                // partial step: the blocking constraint leaves
                self.mult[drop] = 0.0;
                self.drop_constraint(drop);
            }
        }
    }

    /// Add the warm-start rows as equalities (skipping those out of range, at an infinite
    /// bound, or dependent on the rows already in), then compute the equality-constrained
    /// minimiser and drop the most negative multiplier until all are ≥ 0. With no warm rows
    /// this is the unconstrained minimiser w = −H⁻¹g.
    fn warm_start(&mut self, qp: &ReducedQp<'_>, warm: &[(usize, Bound)]) {
        let (nz, m) = (self.nz, qp.lo.len());
        for &(k, side) in warm {
            if k >= m || self.is_active[k] || self.active.len() >= nz {
                continue;
            }
            let (sign, _) = match side_data(qp, k, side) {
                Some(v) => v,
                None => continue,
            };
            self.compute_d(&qp.C[k * nz..(k + 1) * nz], sign);
            let q = self.active.len();
            let tail = dot(&self.d[q..], &self.d[q..]);
            let total = dot(&self.d, &self.d);
            if !(tail > WARM_DEPENDENT * total) {
                continue;
            }
            if !self.add_constraint() {
                continue;
            }
            self.active.push((k, side));
            self.mult.push(0.0);
            self.is_active[k] = true;
        }
        loop {
            self.equality_minimiser(qp);
            // dual repair: drop the most negative multiplier until all are ≥ 0
            let mut worst = None;
            let mut most = 0.0;
            for (i, &u) in self.mult.iter().enumerate() {
                if u < most {
                    most = u;
                    worst = Some(i);
                }
            }
            match worst {
                Some(i) => {
                    self.drop_constraint(i);
                    self.iterations += 1;
                }
                None => break,
            }
        }
        self.warm_kept = self.active.len();
    }

    /// d = Jᵀ·n with n = sign·c.
    fn compute_d(&mut self, c: &[f64], sign: f64) {
        let nz = self.nz;
        for (j, dj) in self.d.iter_mut().enumerate() {
            *dj = sign * dot(&self.J[j * nz..(j + 1) * nz], c);
        }
    }

    /// Add the constraint whose d = Jᵀn is in `self.d`: rotate d[q..] onto d\[q\] (the same
    /// rotations on J's columns), then R[..=q, q] = d[..=q]. False when d[q..] vanishes.
    fn add_constraint(&mut self) -> bool {
        let nz = self.nz;
        let q = self.active.len();
        for j in (q + 1..nz).rev() {
            let (c, s, r) = givens(self.d[j - 1], self.d[j]);
            if s == 0.0 && c == 1.0 {
                continue;
            }
            self.d[j - 1] = r;
            self.d[j] = 0.0;
            let (a, b) = two_columns(&mut self.J, nz, j - 1, j);
            rotate(c, s, a, b);
        }
        if q >= nz || self.d[q] == 0.0 {
            return false;
        }
        self.R[q * nz..q * nz + q + 1].copy_from_slice(&self.d[..q + 1]);
        true
    }

    /// Remove active constraint `i`: delete R's column i, restore the triangle with Givens
    /// rotations on rows (j, j+1), applied to J's columns too.
    fn drop_constraint(&mut self, i: usize) {
        let nz = self.nz;
        let q = self.active.len();
        let (k, _) = self.active.remove(i);
        self.mult.remove(i);
        self.is_active[k] = false;
        for j in i..q - 1 {
            self.R
                .copy_within((j + 1) * nz..(j + 1) * nz + j + 2, j * nz);
        }
        for j in i..q - 1 {
            let (c, s, r) = givens(self.R[j + j * nz], self.R[j + 1 + j * nz]);
            self.R[j + j * nz] = r;
            self.R[j + 1 + j * nz] = 0.0;
            for col in j + 1..q - 1 {
                let (a, b) = (self.R[j + col * nz], self.R[j + 1 + col * nz]);
                self.R[j + col * nz] = c * a + s * b;
                self.R[j + 1 + col * nz] = c * b - s * a;
            }
            let (a, b) = two_columns(&mut self.J, nz, j, j + 1);
            rotate(c, s, a, b);
        }
    }

    /// The minimiser of ½wᵀHw + gᵀw with every active constraint an equality nᵀw = b, and its
    /// multipliers: v₁ = R⁻ᵀb, w = J₁v₁ − J₂J₂ᵀg, u = R⁻¹(v₁ + J₁ᵀg).
    fn equality_minimiser(&mut self, qp: &ReducedQp<'_>) {
        let nz = self.nz;
        let q = self.active.len();
        for (i, &(k, side)) in self.active.iter().enumerate() {
            self.rhs[i] = side_data(qp, k, side).map_or(0.0, |(_, b)| b);
        }
        // v₁ = R⁻ᵀb
        for j in 0..q {
            let s = dot(&self.R[j * nz..j * nz + j], &self.rhs[..j]);
            self.rhs[j] = (self.rhs[j] - s) / self.R[j + j * nz];
        }
        for j in 0..nz {
            self.t[j] = dot(&self.J[j * nz..(j + 1) * nz], qp.g);
        }
        self.w.fill(0.0);
        for j in 0..nz {
            let coef = if j < q { self.rhs[j] } else { -self.t[j] };
            axpy(coef, &self.J[j * nz..(j + 1) * nz], &mut self.w);
        }
        for j in 0..q {
            self.mult[j] = self.rhs[j] + self.t[j];
        }
        solve_upper(&self.R, nz, q, &mut self.mult);
    }
}

/// (sign, b) of row k's side as nᵀw ≥ b with n = sign·c_k; None when that bound is infinite.
fn side_data(qp: &ReducedQp<'_>, k: usize, side: Bound) -> Option<(f64, f64)> {
    match side {
        Bound::Lower if qp.lo[k] > f64::NEG_INFINITY => Some((1.0, qp.lo[k])),
        Bound::Upper if qp.hi[k] < f64::INFINITY => Some((-1.0, -qp.hi[k])),
        _ => None,
    }
}
