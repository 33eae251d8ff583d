//! The QP step of C3 (c3.md §2.2, [`super::qp_step`]) solved by a Riccati recursion: the
//! problem is an optimal-control problem — per knot the state x_i and w_i = [λ_i; u_i], the
//! dynamics x_{i+1} = A_i x_i + [D_i B_i] w_i + d_i, x_0 fixed, a cost quadratic per knot —
//! so its equality-constrained part is solved exactly in O(N) by the discrete-time Riccati
//! recursion (backward: cost-to-go V_i(x) = xᵀP_i x + 2p_iᵀx, feedback w_i = K_i x_i + k_i;
//! forward: roll out). C3+'s gap copy η_i = E_i x_i + F_i λ_i + H_i u_i + c_i is substituted
//! into its consensus term, and a pinned λ₀ (H₀ ≡ 0) leaves only u_0 free at knot 0.
//!
//! The inequalities (input bounds on every knot, state bounds on knots 1..N−1, c3.md §8.3) are
//! handled by the dual active-set method of Goldfarb & Idnani (Math. Prog. 27, 1983) in its
//! range-space form: starting from the unconstrained optimum, the most violated bound is added;
//! the primal step direction is the Riccati response to that bound's normal (a solve of the
//! same recursion with only the linear terms changed, O(N)) minus the responses of the active
//! bounds weighted by the small Schur complement S = A_W Z A_Wᵀ; bounds whose multipliers
//! would turn negative are dropped on the way. Every iterate is dual feasible and the method
//! ends at the exact optimum (or reports infeasibility). No warm start: a solve is a few
//! hundred microseconds at tray size, and the result does not depend on one.
//!
//! With λ ≥ 0 (`C3Options::lambda_nonnegative`) a hundred or more bounds bind at once, and
//! adding them one by one costs tens of milliseconds; those problems are solved first by the
//! primal-dual active set of [`pdas`] (the whole set updated per iteration, warm-started from
//! the last solve's), which hands a non-converged solve to the dual active set above.
//!
//! The recursion needs each knot's Hessian in w (after adding the cost-to-go) to be positive
//! definite — true whenever R ≻ 0 and the λ consensus weight is > 0 (C3's case); otherwise it
//! reports [`RiccatiError::NotConvex`] and [`super::qp_step`] falls back to the dense solver.

use super::lcs::Lcs;
use super::solver::{C3Costs, C3Options};
use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

mod pdas;

/// Why the Riccati QP step did not solve.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub(crate) enum RiccatiError {
    /// A knot's Hessian in (λ, u) is not positive definite.
    #[error("knot {0}: the Hessian in (λ, u) is not positive definite")]
    NotConvex(usize),
    /// The bounds cannot be met.
    #[error("the bounds are infeasible")]
    Infeasible,
    /// The active-set iteration limit was reached.
    #[error("active-set iteration limit reached")]
    MaxIterations,
}

/// A bound on one variable: σ·y[var] ≥ σ·bound (σ = +1 lower, −1 upper).
#[derive(Clone, Copy, Debug)]
struct Bound {
    knot: usize,
    /// Index in the knot's y = [x; λ; u] (x_N: knot N, x only).
    var: usize,
    sigma: f64,
    value: f64,
}

/// The per-solve data and the factorisation.
#[derive(Debug, Default)]
pub(crate) struct RiccatiQp {
    n: usize,
    m: usize,
    k: usize,
    horizon: usize,
    eta: bool,
    a: Vec<DMatrix<f64>>,
    bw: Vec<DMatrix<f64>>,
    d: Vec<DVector<f64>>,
    ev: Vec<DMatrix<f64>>,
    c: Vec<DVector<f64>>,
    q: Vec<DMatrix<f64>>,
    r: Vec<DMatrix<f64>>,
    x_des: Vec<DVector<f64>>,
    u_bar: Vec<DVector<f64>>,
    x0: DVector<f64>,
    lambda0: Option<DVector<f64>>,
    bounds: Vec<Bound>,
    // Factorisation (depends on G).
    p_mat: Vec<DMatrix<f64>>,
    hwx: Vec<DMatrix<f64>>,
    gain: Vec<DMatrix<f64>>,
    chol: Vec<Option<Cholesky<f64, Dyn>>>,
    /// Knot-0 Hessian in w (for the pinned λ₀ case) and the u-block factor.
    hww0: DMatrix<f64>,
    chol_u0: Option<Cholesky<f64, Dyn>>,
    /// Solve by the primal-dual active set ([`pdas`]) first: with λ ≥ 0 bounds.
    pdas: bool,
    /// The last primal-dual active set (the next solve's start).
    pdas_active: Vec<bool>,
    /// Primal-dual solves that did not converge and were finished by the dual active set.
    pub(crate) pdas_fallbacks: usize,
}

/// A trajectory: y_i = [x_i; λ_i; u_i] for i < N, and x_N.
type Traj = (Vec<DVector<f64>>, DVector<f64>);

impl RiccatiQp {
    /// Copies the problem data of one solve (same arguments as the dense step's setup).
    pub(crate) fn setup(
        &mut self,
        lcs: &Lcs,
        costs: &C3Costs,
        opts: &C3Options,
        x0: &DVector<f64>,
        lambda0: Option<&DVector<f64>>,
        u_prev: Option<&[DVector<f64>]>,
    ) {
        let (n, m, k) = lcs.dims();
        let nn = lcs.horizon();
        self.n = n;
        self.m = m;
        self.k = k;
        self.horizon = nn;
        self.eta = opts.projection == super::Projection::C3Plus;
        self.a = lcs.knots().iter().map(|kn| kn.A.clone()).collect();
        self.bw = lcs
            .knots()
            .iter()
            .map(|kn| {
                let mut b = DMatrix::zeros(n, m + k);
                b.view_mut((0, 0), (n, m)).copy_from(&kn.D);
                b.view_mut((0, m), (n, k)).copy_from(&kn.B);
                b
            })
            .collect();
        self.d = lcs.knots().iter().map(|kn| kn.d.clone()).collect();
        if self.eta {
            self.ev = lcs
                .knots()
                .iter()
                .map(|kn| {
                    let mut e = DMatrix::zeros(m, n + m + k);
                    e.view_mut((0, 0), (m, n)).copy_from(&kn.E);
                    e.view_mut((0, n), (m, m)).copy_from(&kn.F);
                    e.view_mut((0, n + m), (m, k)).copy_from(&kn.H);
                    e
                })
                .collect();
            self.c = lcs.knots().iter().map(|kn| kn.c.clone()).collect();
        }
        self.q = costs.q.clone();
        self.r = costs.r.clone();
        self.x_des = costs.x_des.clone();
        self.u_bar = match u_prev {
            Some(u) => u.to_vec(),
            None => vec![DVector::zeros(k); nn],
        };
        self.x0 = x0.clone();
        self.lambda0 = lambda0.cloned();
        self.bounds.clear();
        self.pdas = opts.lambda_nonnegative;
        if !opts.warm_start {
            self.pdas_active.clear();
        }
        let mut push = |knot: usize, var: usize, lo: Option<f64>, hi: Option<f64>| {
            if let Some(l) = lo.filter(|l| l.is_finite()) {
                self.bounds.push(Bound {
                    knot,
                    var,
                    sigma: 1.0,
                    value: l,
                });
            }
            if let Some(h) = hi.filter(|h| h.is_finite()) {
                self.bounds.push(Bound {
                    knot,
                    var,
                    sigma: -1.0,
                    value: h,
                });
            }
        };
        for i in 0..nn {
            for c in 0..k {
                push(
                    i,
                    n + m + c,
                    opts.u_min.as_ref().map(|v| v[c]),
                    opts.u_max.as_ref().map(|v| v[c]),
                );
            }
        }
        for i in 1..nn {
            for c in 0..n {
                push(
                    i,
                    c,
                    opts.x_min.as_ref().map(|v| v[c]),
                    opts.x_max.as_ref().map(|v| v[c]),
                );
            }
        }
        if opts.lambda_nonnegative {
            for i in 0..nn {
                for c in 0..m {
                    push(i, n + c, Some(0.0), None);
                }
            }
        }
    }

    /// Knot i's Hessian blocks (Hxx, Hwx, Hww) of yᵀHy without the cost-to-go, for the
    /// consensus weights g (diagonal over z).
    fn knot_hessian(
        &self,
        i: usize,
        g: &DVector<f64>,
    ) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let (n, m, k) = (self.n, self.m, self.k);
        let p = m + k;
        let mut hxx = self.q[i].clone();
        for j in 0..n {
            hxx[(j, j)] += g[j];
        }
        let mut hww = DMatrix::zeros(p, p);
        hww.view_mut((m, m), (k, k)).copy_from(&self.r[i]);
        for j in 0..p {
            hww[(j, j)] += g[n + j];
        }
        let mut hwx = DMatrix::zeros(p, n);
        if self.eta {
            let ge = g.rows(n + m + k, m);
            let ev = &self.ev[i];
            let mut gev = ev.clone();
            for r in 0..m {
                gev.row_mut(r).scale_mut(ge[r]);
            }
            let full = ev.transpose() * gev;
            hxx += full.view((0, 0), (n, n));
            hwx += full.view((n, 0), (p, n));
            hww += full.view((n, n), (p, p));
        }
        (hxx, hwx, hww)
    }

    /// Knot i's linear terms (hx, hw) of 2hᵀy for targets t (over z) and weights g.
    fn knot_linear(
        &self,
        i: usize,
        g: &DVector<f64>,
        t: &DVector<f64>,
    ) -> (DVector<f64>, DVector<f64>) {
        let (n, m, k) = (self.n, self.m, self.k);
        let mut hx = -(&self.q[i] * &self.x_des[i]);
        for j in 0..n {
            hx[j] -= g[j] * t[j];
        }
        let mut hw = DVector::zeros(m + k);
        hw.rows_mut(m, k)
            .copy_from(&(-(&self.r[i] * &self.u_bar[i])));
        for j in 0..m + k {
            hw[j] -= g[n + j] * t[n + j];
        }
        if self.eta {
            let ge = g.rows(n + m + k, m);
            let te = t.rows(n + m + k, m);
            let rhs = DVector::from_fn(m, |r, _| ge[r] * (self.c[i][r] - te[r]));
            let full = self.ev[i].transpose() * rhs;
            hx += full.rows(0, n);
            hw += full.rows(n, m + k);
        }
        (hx, hw)
    }

    /// Backward pass of the matrices for weights g.
    fn factor(&mut self, g: &DVector<f64>) -> Result<(), RiccatiError> {
        let nn = self.horizon;
        let (m, k) = (self.m, self.k);
        self.p_mat = vec![DMatrix::zeros(0, 0); nn + 1];
        self.hwx = vec![DMatrix::zeros(0, 0); nn];
        self.gain = vec![DMatrix::zeros(0, 0); nn];
        self.chol = vec![None; nn];
        self.p_mat[nn] = self.q[nn].clone();
        for i in (0..nn).rev() {
            let (hxx, hwx, hww) = self.knot_hessian(i, g);
            let pn = &self.p_mat[i + 1];
            let pa = pn * &self.a[i];
            let pb = pn * &self.bw[i];
            let hxx = hxx + self.a[i].transpose() * &pa;
            let hwx = hwx + self.bw[i].transpose() * &pa;
            let mut hww = hww + self.bw[i].transpose() * &pb;
            hww = (&hww + hww.transpose()) * 0.5;
            if i == 0 && self.lambda0.is_some() {
                let huu = hww.view((m, m), (k, k)).into_owned();
                self.chol_u0 = Some(Cholesky::new(huu).ok_or(RiccatiError::NotConvex(0))?);
                self.hww0 = hww;
                self.hwx[0] = hwx;
                continue;
            }
            let ch = Cholesky::new(hww.clone()).ok_or(RiccatiError::NotConvex(i))?;
            let gain = -ch.solve(&hwx);
            let mut p = hxx + hwx.transpose() * &gain;
            p = (&p + p.transpose()) * 0.5;
            self.p_mat[i] = p;
            self.gain[i] = gain;
            self.hwx[i] = hwx;
            self.chol[i] = Some(ch);
            if i == 0 {
                self.hww0 = hww;
            }
        }
        Ok(())
    }

    /// The minimiser for per-knot linear terms (hx_i, hw_i), terminal linear term p_N, offsets
    /// d (if `affine`) and x0 / λ₀ (if `affine`, else zero).
    fn solve_linear(
        &self,
        hx: &[DVector<f64>],
        hw: &[DVector<f64>],
        p_n: &DVector<f64>,
        affine: bool,
    ) -> Traj {
        let nn = self.horizon;
        let (n, m, k) = (self.n, self.m, self.k);
        let mut ff: Vec<DVector<f64>> = vec![DVector::zeros(0); nn];
        let mut hw0 = DVector::zeros(m + k);
        let mut p = p_n.clone();
        for i in (0..nn).rev() {
            let s = if affine {
                &self.p_mat[i + 1] * &self.d[i] + &p
            } else {
                p.clone()
            };
            let hxx = &hx[i] + self.a[i].transpose() * &s;
            let hww = &hw[i] + self.bw[i].transpose() * &s;
            if i == 0 {
                hw0 = hww.clone();
            }
            if let Some(ch) = &self.chol[i] {
                let kk = -ch.solve(&hww);
                p = hxx + self.hwx[i].transpose() * &kk;
                ff[i] = kk;
            }
        }
        let mut x = if affine {
            self.x0.clone()
        } else {
            DVector::zeros(n)
        };
        let mut ys = Vec::with_capacity(nn);
        for (i, kk) in ff.iter().enumerate() {
            let w = if i == 0 && self.lambda0.is_some() {
                let l0 = if affine {
                    self.lambda0.clone().expect("pinned")
                } else {
                    DVector::zeros(m)
                };
                // u minimises the knot-0 quadratic with x0 and λ₀ fixed.
                let g_u = (&self.hwx[0] * &x + &hw0).rows(m, k).into_owned()
                    + self.hww0.view((m, 0), (k, m)) * &l0;
                let u = -self.chol_u0.as_ref().expect("factored").solve(&g_u);
                let mut w = DVector::zeros(m + k);
                w.rows_mut(0, m).copy_from(&l0);
                w.rows_mut(m, k).copy_from(&u);
                w
            } else {
                &self.gain[i] * &x + kk
            };
            let mut y = DVector::zeros(n + m + k);
            y.rows_mut(0, n).copy_from(&x);
            y.rows_mut(n, m + k).copy_from(&w);
            let mut xn = &self.a[i] * &x + &self.bw[i] * &w;
            if affine {
                xn += &self.d[i];
            }
            ys.push(y);
            x = xn;
        }
        (ys, x)
    }

    fn value(traj: &Traj, b: &Bound) -> f64 {
        let v = if b.knot < traj.0.len() {
            traj.0[b.knot][b.var]
        } else {
            traj.1[b.var]
        };
        b.sigma * v
    }

    /// The response to a unit push along bound b's normal: the minimiser with linear term
    /// −½σ e_var and homogeneous dynamics (Z a_b).
    fn response(&self, b: &Bound) -> Traj {
        let nn = self.horizon;
        let (n, m, k) = (self.n, self.m, self.k);
        let mut hx = vec![DVector::zeros(n); nn];
        let mut hw = vec![DVector::zeros(m + k); nn];
        let mut p_n = DVector::zeros(n);
        if b.knot == nn {
            p_n[b.var] = -0.5 * b.sigma;
        } else if b.var < n {
            hx[b.knot][b.var] = -0.5 * b.sigma;
        } else {
            hw[b.knot][b.var - n] = -0.5 * b.sigma;
        }
        self.solve_linear(&hx, &hw, &p_n, false)
    }

    /// Solves with consensus weights g and targets t; returns z_i (with η_i for C3+) and x_N.
    pub(crate) fn solve(
        &mut self,
        g: &DVector<f64>,
        t: &[DVector<f64>],
    ) -> Result<(Vec<DVector<f64>>, DVector<f64>), RiccatiError> {
        let pdas = if self.pdas {
            let mut active = std::mem::take(&mut self.pdas_active);
            let y = self.solve_pdas(g, t, &mut active);
            if y.is_ok() {
                self.pdas_active = active;
            } else {
                self.pdas_fallbacks += 1;
            }
            y.ok()
        } else {
            None
        };
        let (n, m, k) = (self.n, self.m, self.k);
        let y = match pdas {
            Some(y) => y,
            None => {
                self.factor(g)?;
                let nn = self.horizon;
                let (hx, hw): (Vec<_>, Vec<_>) =
                    (0..nn).map(|i| self.knot_linear(i, g, &t[i])).unzip();
                let p_n = -(&self.q[nn] * &self.x_des[nn]);
                let mut y = self.solve_linear(&hx, &hw, &p_n, true);
                self.active_set(&mut y)?;
                y
            }
        };
        let z =
            y.0.iter()
                .enumerate()
                .map(|(i, yi)| {
                    if self.eta {
                        let mut z = DVector::zeros(n + 2 * m + k);
                        z.rows_mut(0, n + m + k).copy_from(yi);
                        let eta = &self.ev[i] * yi + &self.c[i];
                        z.rows_mut(n + m + k, m).copy_from(&eta);
                        z
                    } else {
                        yi.clone()
                    }
                })
                .collect();
        Ok((z, y.1))
    }

    /// Goldfarb–Idnani dual active set over the bounds (module docs).
    fn active_set(&self, y: &mut Traj) -> Result<(), RiccatiError> {
        let nb = self.bounds.len();
        if nb == 0 {
            return Ok(());
        }
        let scale = self
            .bounds
            .iter()
            .map(|b| b.value.abs())
            .fold(1.0, f64::max);
        let tol = 1e-10 * scale;
        let mut responses: Vec<Option<Traj>> = vec![None; nb];
        let mut active: Vec<usize> = Vec::new();
        let mut mult: Vec<f64> = Vec::new();
        let slack = |y: &Traj, j: usize| {
            Self::value(y, &self.bounds[j]) - self.bounds[j].sigma * self.bounds[j].value
        };
        let axpy = |y: &mut Traj, s: f64, r: &Traj| {
            for (a, b) in y.0.iter_mut().zip(&r.0) {
                a.axpy(s, b, 1.0);
            }
            y.1.axpy(s, &r.1, 1.0);
        };
        for _outer in 0..(4 * nb + 10) {
            // Most violated bound not in the active set.
            let mut p = None;
            let mut worst = -tol;
            for j in 0..nb {
                if active.contains(&j) {
                    continue;
                }
                let s = slack(y, j);
                if s < worst {
                    worst = s;
                    p = Some(j);
                }
            }
            let Some(p) = p else {
                return Ok(());
            };
            let mut mu_p = 0.0;
            loop {
                for &j in active.iter().chain(std::iter::once(&p)) {
                    if responses[j].is_none() {
                        responses[j] = Some(self.response(&self.bounds[j]));
                    }
                }
                let rp = responses[p].as_ref().expect("computed");
                let na = active.len();
                // ρ = S⁻¹ A_W r_p, S = A_W R_W.
                let rho = if na > 0 {
                    let s = DMatrix::from_fn(na, na, |a, b| {
                        Self::value(
                            responses[active[b]].as_ref().expect("computed"),
                            &self.bounds[active[a]],
                        )
                    });
                    let rhs = DVector::from_fn(na, |a, _| Self::value(rp, &self.bounds[active[a]]));
                    let s = (&s + s.transpose()) * 0.5;
                    match Cholesky::new(s.clone()) {
                        Some(ch) => ch.solve(&rhs),
                        None => s.lu().solve(&rhs).ok_or(RiccatiError::Infeasible)?,
                    }
                } else {
                    DVector::zeros(0)
                };
                // Primal direction z = r_p − R_W ρ.
                let mut z = rp.clone();
                for (a, &j) in active.iter().enumerate() {
                    axpy(&mut z, -rho[a], responses[j].as_ref().expect("computed"));
                }
                let cp = Self::value(&z, &self.bounds[p]);
                let sp = slack(y, p);
                let t1 = if cp > 1e-14 * scale.max(1.0) {
                    -sp / cp
                } else {
                    f64::INFINITY
                };
                let mut t2 = f64::INFINITY;
                let mut block = None;
                for a in 0..na {
                    if rho[a] > 1e-14 {
                        let r = mult[a] / rho[a];
                        if r < t2 {
                            t2 = r;
                            block = Some(a);
                        }
                    }
                }
                if !t1.is_finite() && !t2.is_finite() {
                    return Err(RiccatiError::Infeasible);
                }
                let tstep = t1.min(t2);
                if t1.is_finite() {
                    axpy(y, tstep, &z);
                }
                for a in 0..na {
                    mult[a] -= tstep * rho[a];
                }
                mu_p += tstep;
                if t2 < t1 {
                    let a = block.expect("blocking bound");
                    active.remove(a);
                    mult.remove(a);
                    if slack(y, p) >= -tol {
                        // Satisfied after the partial step: p joins with its multiplier.
                        active.push(p);
                        mult.push(mu_p);
                        break;
                    }
                } else {
                    active.push(p);
                    mult.push(mu_p);
                    break;
                }
            }
        }
        Err(RiccatiError::MaxIterations)
    }
}
