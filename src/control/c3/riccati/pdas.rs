//! The bounded QP step of [`super::RiccatiQp`] by the primal-dual active-set method
//! (Hintermüller, Ito & Kunisch, SIAM J. Optim. 13(3), 2003), for problems with many bounds on
//! (λ, u) — the QP step with λ ≥ 0 (`C3Options::lambda_nonnegative`) bounds 28 forces per knot.
//!
//! The dual active set of the parent module adds one bound at a time and keeps a dense Schur
//! complement over all active bounds, so with 100+ active force bounds a solve costs tens of
//! milliseconds. Here the whole active set is updated at once instead:
//!
//! 1. With the active (λ, u) bounds held at their values, the remaining QP is equality
//!    constrained; its Riccati recursion runs over each knot's free components only (the held
//!    ones enter the offsets and linear terms). Active state bounds (c3.md §8.3, knots 1..N−1,
//!    a handful) are met exactly by the range-space correction of the parent module: the
//!    responses to their normals and a small Schur system for their multipliers.
//! 2. The multipliers of the held (λ, u) bounds are the reduced gradient of the Lagrangian in
//!    those components, from one backward adjoint (costate) pass over the solution.
//! 3. A bound becomes active where it is violated, and stays active where its multiplier is
//!    positive. When the set repeats, the point satisfies the KKT conditions of the QP, and
//!    since the QP is strictly convex it is the unique optimum that the dual active set finds.
//!
//! The method converges in a few iterations on these problems but is not guaranteed to (it can
//! cycle when the reduced Hessian is not an M-matrix), so the caller falls back to the dual
//! active set after [`MAX_ITERATIONS`]. The last active set is kept as the next solve's start
//! (the ADMM's QPs of one solve, and successive solves, differ little); the optimum does not
//! depend on it.

use super::{Bound, RiccatiError, RiccatiQp, Traj};
use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

/// Active-set updates before giving up (the caller then runs the dual active set).
pub(super) const MAX_ITERATIONS: usize = 30;

/// One solve's stage data: the Hessian and linear blocks of each knot's cost (without the
/// cost-to-go), for the consensus weights and targets of that solve.
struct Stage {
    hxx: Vec<DMatrix<f64>>,
    hwx: Vec<DMatrix<f64>>,
    hww: Vec<DMatrix<f64>>,
    hx: Vec<DVector<f64>>,
    hw: Vec<DVector<f64>>,
    p_n: DVector<f64>,
}

/// The Riccati factorisation with some (λ, u) components held fixed.
struct Reduced {
    /// Free components of each knot's w = [λ; u].
    free: Vec<Vec<usize>>,
    /// Held components and their values.
    held: Vec<Vec<(usize, f64)>>,
    /// Cost-to-go Hessians P_i (P_N = Q_N).
    p_mat: Vec<DMatrix<f64>>,
    /// Rows `free` of Hwx + BᵀP_{i+1}A.
    hfx: Vec<DMatrix<f64>>,
    /// Feedback on the free components: −H_ff⁻¹ H_fx.
    gain: Vec<DMatrix<f64>>,
    /// Factor of H_ff (None with no free component).
    chol: Vec<Option<Cholesky<f64, Dyn>>>,
}

impl RiccatiQp {
    fn stage(&self, g: &DVector<f64>, t: &[DVector<f64>]) -> Stage {
        let nn = self.horizon;
        let mut st = Stage {
            hxx: Vec::with_capacity(nn),
            hwx: Vec::with_capacity(nn),
            hww: Vec::with_capacity(nn),
            hx: Vec::with_capacity(nn),
            hw: Vec::with_capacity(nn),
            p_n: -(&self.q[nn] * &self.x_des[nn]),
        };
        for (i, ti) in t.iter().enumerate().take(nn) {
            let (hxx, hwx, hww) = self.knot_hessian(i, g);
            let (hx, hw) = self.knot_linear(i, g, ti);
            st.hxx.push(hxx);
            st.hwx.push(hwx);
            st.hww.push(hww);
            st.hx.push(hx);
            st.hw.push(hw);
        }
        st
    }

    /// The backward pass of the matrices with the components `held` fixed.
    fn factor_reduced(
        &self,
        st: &Stage,
        held: Vec<Vec<(usize, f64)>>,
    ) -> Result<Reduced, RiccatiError> {
        let nn = self.horizon;
        let p = self.m + self.k;
        let free: Vec<Vec<usize>> = held
            .iter()
            .map(|h| {
                (0..p)
                    .filter(|j| !h.iter().any(|&(c, _)| c == *j))
                    .collect()
            })
            .collect();
        let mut red = Reduced {
            free,
            held,
            p_mat: vec![DMatrix::zeros(0, 0); nn + 1],
            hfx: vec![DMatrix::zeros(0, 0); nn],
            gain: vec![DMatrix::zeros(0, 0); nn],
            chol: vec![None; nn],
        };
        red.p_mat[nn] = self.q[nn].clone();
        for i in (0..nn).rev() {
            let pn = &red.p_mat[i + 1];
            let pa = pn * &self.a[i];
            let hxx = &st.hxx[i] + self.a[i].transpose() * &pa;
            let hwx = &st.hwx[i] + self.bw[i].transpose() * &pa;
            let f = &red.free[i];
            let nf = f.len();
            let hfx = hwx.select_rows(f.iter());
            if nf == 0 {
                red.p_mat[i] = hxx;
                red.hfx[i] = hfx;
                red.gain[i] = DMatrix::zeros(0, self.n);
                continue;
            }
            let bf = self.bw[i].select_columns(f.iter());
            let hff = st.hww[i].select_rows(f.iter()).select_columns(f.iter())
                + bf.transpose() * (pn * &bf);
            let hff = (&hff + hff.transpose()) * 0.5;
            let ch = Cholesky::new(hff).ok_or(RiccatiError::NotConvex(i))?;
            let gain = -ch.solve(&hfx);
            let pm = hxx + hfx.transpose() * &gain;
            red.p_mat[i] = (&pm + pm.transpose()) * 0.5;
            red.gain[i] = gain;
            red.hfx[i] = hfx;
            red.chol[i] = Some(ch);
        }
        Ok(red)
    }

    /// The minimiser of the reduced problem for linear terms (hx, hw, p_N). With `affine` the
    /// offsets d, x0 and the held values act; without, all three are zero (a response).
    fn solve_reduced(
        &self,
        st: &Stage,
        red: &Reduced,
        hx: &[DVector<f64>],
        hw: &[DVector<f64>],
        p_n: &DVector<f64>,
        affine: bool,
    ) -> Traj {
        let nn = self.horizon;
        let (n, m, k) = (self.n, self.m, self.k);
        let mut ff: Vec<DVector<f64>> = vec![DVector::zeros(0); nn];
        let mut pv = p_n.clone();
        for i in (0..nn).rev() {
            let mut qx = hx[i].clone();
            let mut qw = hw[i].clone();
            // s = P_{i+1}·(offset of x_{i+1}) + p_{i+1}; a response has no offset.
            let s = if affine {
                let mut off = self.d[i].clone();
                for &(c, v) in &red.held[i] {
                    off.axpy(v, &self.bw[i].column(c), 1.0);
                    qx.axpy(v, &st.hwx[i].row(c).transpose(), 1.0);
                    qw.axpy(v, &st.hww[i].column(c), 1.0);
                }
                &red.p_mat[i + 1] * off + &pv
            } else {
                pv.clone()
            };
            qx += self.a[i].transpose() * &s;
            qw += self.bw[i].transpose() * &s;
            if let Some(ch) = &red.chol[i] {
                let qf =
                    DVector::from_iterator(red.free[i].len(), red.free[i].iter().map(|&c| qw[c]));
                let kf = -ch.solve(&qf);
                pv = qx + red.hfx[i].transpose() * &kf;
                ff[i] = kf;
            } else {
                pv = qx;
            }
        }
        let mut x = if affine {
            self.x0.clone()
        } else {
            DVector::zeros(n)
        };
        let mut ys = Vec::with_capacity(nn);
        for (i, kf) in ff.iter().enumerate() {
            let mut w = DVector::zeros(m + k);
            if affine {
                for &(c, v) in &red.held[i] {
                    w[c] = v;
                }
            }
            if !red.free[i].is_empty() {
                let wf = &red.gain[i] * &x + kf;
                for (a, &c) in red.free[i].iter().enumerate() {
                    w[c] = wf[a];
                }
            }
            let mut xn = &self.a[i] * &x + &self.bw[i] * &w;
            if affine {
                xn += &self.d[i];
            }
            let mut y = DVector::zeros(n + m + k);
            y.rows_mut(0, n).copy_from(&x);
            y.rows_mut(n, m + k).copy_from(&w);
            ys.push(y);
            x = xn;
        }
        (ys, x)
    }

    /// Half the gradient of the total cost (with the extra linear terms `hx`, `p_n`) in each
    /// knot's w, the state eliminated through the dynamics: one backward costate pass.
    fn reduced_gradient(
        &self,
        st: &Stage,
        y: &Traj,
        hx: &[DVector<f64>],
        p_n: &DVector<f64>,
    ) -> Vec<DVector<f64>> {
        let (n, m, k) = (self.n, self.m, self.k);
        let nn = self.horizon;
        let mut costate = &self.q[nn] * &y.1 + p_n;
        let mut grad = vec![DVector::zeros(m + k); nn];
        for i in (0..nn).rev() {
            let x = y.0[i].rows(0, n);
            let w = y.0[i].rows(n, m + k);
            grad[i] =
                &st.hwx[i] * x + &st.hww[i] * w + &st.hw[i] + self.bw[i].transpose() * &costate;
            costate = &st.hxx[i] * x
                + st.hwx[i].transpose() * w
                + &hx[i]
                + self.a[i].transpose() * &costate;
        }
        grad
    }

    /// The primal-dual active-set solve (module docs). `active` is the starting set (one flag
    /// per bound) and on success the optimum's.
    pub(super) fn solve_pdas(
        &self,
        g: &DVector<f64>,
        t: &[DVector<f64>],
        active: &mut Vec<bool>,
    ) -> Result<Traj, RiccatiError> {
        let nn = self.horizon;
        let (n, m) = (self.n, self.m);
        let nb = self.bounds.len();
        if active.len() != nb {
            *active = vec![false; nb];
        }
        let st = self.stage(g, t);
        let pinned =
            |b: &Bound| b.knot == 0 && b.var >= n && b.var < n + m && self.lambda0.is_some();
        let on_w = |b: &Bound| b.knot < nn && b.var >= n;
        let scale = self
            .bounds
            .iter()
            .map(|b| b.value.abs())
            .fold(1.0, f64::max);
        let tol = 1e-10 * scale;
        let mut mult = vec![0.0; nb];
        for _ in 0..MAX_ITERATIONS {
            // 1. Hold the active (λ, u) bounds; the pinned λ₀ is always held.
            let mut held: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nn];
            if let Some(l0) = &self.lambda0 {
                held[0].extend(l0.iter().enumerate().map(|(c, &v)| (c, v)));
            }
            for (j, b) in self.bounds.iter().enumerate() {
                if active[j] && on_w(b) && !pinned(b) {
                    let c = b.var - n;
                    if !held[b.knot].iter().any(|&(h, _)| h == c) {
                        held[b.knot].push((c, b.value));
                    }
                }
            }
            let red = self.factor_reduced(&st, held)?;
            let mut y = self.solve_reduced(&st, &red, &st.hx, &st.hw, &st.p_n, true);
            // Active state bounds: the range-space correction.
            let mut xa: Vec<usize> = (0..nb)
                .filter(|&j| active[j] && !on_w(&self.bounds[j]))
                .collect();
            let mut hx = st.hx.clone();
            let mut p_n = st.p_n.clone();
            if !xa.is_empty() {
                let zeros_w = vec![DVector::zeros(self.m + self.k); nn];
                let mut responses: Vec<Traj> = xa
                    .iter()
                    .map(|&j| {
                        let b = &self.bounds[j];
                        let mut rx = vec![DVector::zeros(n); nn];
                        let mut rp = DVector::zeros(n);
                        if b.knot == nn {
                            rp[b.var] = -0.5 * b.sigma;
                        } else {
                            rx[b.knot][b.var] = -0.5 * b.sigma;
                        }
                        self.solve_reduced(&st, &red, &rx, &zeros_w, &rp, false)
                    })
                    .collect();
                // The Schur matrix S = A_W R_W of the active state bounds. A bound the held
                // (λ, u) leave no freedom to meet (its response is zero, or a combination of
                // the others') is released for this iteration; it returns if still violated.
                let full = DMatrix::from_fn(xa.len(), xa.len(), |a, c| {
                    Self::value(&responses[c], &self.bounds[xa[a]])
                });
                let full = (&full + full.transpose()) * 0.5;
                let top = full.diagonal().amax();
                let mut kept: Vec<usize> = Vec::new();
                for a in 0..xa.len() {
                    let saa = full[(a, a)];
                    let pivot = if kept.is_empty() {
                        saa
                    } else {
                        let sk = full.select_rows(kept.iter()).select_columns(kept.iter());
                        let ska =
                            DVector::from_iterator(kept.len(), kept.iter().map(|&c| full[(c, a)]));
                        match Cholesky::new(sk) {
                            Some(ch) => saa - ska.dot(&ch.solve(&ska)),
                            None => 0.0,
                        }
                    };
                    if saa > 1e-12 * top && pivot > 1e-9 * saa {
                        kept.push(a);
                    } else {
                        active[xa[a]] = false;
                    }
                }
                let mut it = (0..xa.len()).map(|a| kept.contains(&a));
                responses.retain(|_| it.next().expect("same length"));
                xa = kept.iter().map(|&a| xa[a]).collect();
                let na = xa.len();
                let s = full.select_rows(kept.iter()).select_columns(kept.iter());
                let rhs = DVector::from_fn(na, |a, _| {
                    let b = &self.bounds[xa[a]];
                    b.sigma * b.value - Self::value(&y, b)
                });
                let s = (&s + s.transpose()) * 0.5;
                let mu = match Cholesky::new(s.clone()) {
                    Some(ch) => ch.solve(&rhs),
                    None => s.lu().solve(&rhs).ok_or(RiccatiError::Infeasible)?,
                };
                for (a, r) in responses.iter().enumerate() {
                    for (yi, ri) in y.0.iter_mut().zip(&r.0) {
                        yi.axpy(mu[a], ri, 1.0);
                    }
                    y.1.axpy(mu[a], &r.1, 1.0);
                    let b = &self.bounds[xa[a]];
                    mult[xa[a]] = mu[a];
                    if b.knot == nn {
                        p_n[b.var] -= 0.5 * b.sigma * mu[a];
                    } else {
                        hx[b.knot][b.var] -= 0.5 * b.sigma * mu[a];
                    }
                }
            }
            // 2. Multipliers of the held bounds from the Lagrangian's reduced gradient.
            let grad = self.reduced_gradient(&st, &y, &hx, &p_n);
            for (j, b) in self.bounds.iter().enumerate() {
                if on_w(b) {
                    mult[j] = if active[j] && !pinned(b) {
                        2.0 * b.sigma * grad[b.knot][b.var - n]
                    } else {
                        0.0
                    };
                } else if !active[j] {
                    mult[j] = 0.0;
                }
            }
            // 3. The new set.
            let mu_tol = 1e-9 * mult.iter().fold(1.0, |a: f64, v| a.max(v.abs()));
            let mut changed = false;
            for (j, b) in self.bounds.iter().enumerate() {
                if pinned(b) {
                    continue;
                }
                let now = if active[j] {
                    mult[j] > -mu_tol
                } else {
                    Self::value(&y, b) - b.sigma * b.value < -tol
                };
                changed |= now != active[j];
                active[j] = now;
            }
            if !changed {
                return Ok(y);
            }
        }
        Err(RiccatiError::MaxIterations)
    }
}
