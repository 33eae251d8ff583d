//! The QP step of the C3 ADMM (c3.md §2.2; Diss. eq. 5.5–5.6, 5.10–5.11 without the
//! complementarity 5.7–5.9), with the G-weighted consensus term:
//!
//! ```text
//! min  Σ_{i=0..N} (x_i − x_des,i)ᵀQ_i(x_i − x_des,i) + Σ_{i<N} (u_i − ū_i)ᵀR_i(u_i − ū_i)
//!      + Σ_{i<N} (z_i − t_i)ᵀ G (z_i − t_i)
//! s.t. x_0 = x0,  x_{i+1} = A_i x_i + D_i λ_i + B_i u_i + d_i,
//!      [C3+] η_i = E_i x_i + F_i λ_i + H_i u_i + c_i,
//!      [H₀ ≡ 0] λ_0 = LCP solution at x0,
//!      u_min ≤ u_i ≤ u_max (i < N),  x_min ≤ x_i ≤ x_max (i = 1..N−1 only, c3.md §8.3)
//! ```
//!
//! with t = δ − w (t = δ in the final QP of C3+). Solved by the dense warm-started
//! Goldfarb–Idnani solver of [`crate::control::qp`] (null-space elimination of the dynamics,
//! then the dual active set on the bounds). One solver per sub-problem — each ADMM iteration's
//! QP and the final QP — so each keeps its own warm start (its active set, Diss. 5.5.3), shifted
//! in time by the knots elapsed between solves ([`QpStep::shift_warm`]).

use super::lcs::Lcs;
use super::riccati::{RiccatiError, RiccatiQp};
use super::solver::{C3Costs, C3Options, QpBackend};
use super::C3Error;
use crate::control::qp::{ActiveConstraint, DenseQp, QpSettings, QpSolver, QpStatus};
use nalgebra::{DMatrix, DVector};

/// The assembled QP step and its solvers.
#[derive(Debug)]
pub(crate) struct QpStep {
    pub(crate) n: usize,
    pub(crate) m: usize,
    pub(crate) k: usize,
    pub(crate) horizon: usize,
    /// Size of one knot's z: n + m + k (+ m with η).
    pub(crate) nz: usize,
    eta: bool,
    pub(crate) qp: DenseQp,
    p_base: DMatrix<f64>,
    q_base: DVector<f64>,
    solvers: Vec<QpSolver>,
    u_rows: bool,
    x_rows: bool,
    l_rows: bool,
    backend: QpBackend,
    riccati: RiccatiQp,
    /// The last setup's data, for assembling the dense QP only when it is needed.
    pending: Option<Box<Pending>>,
    dense_ready: bool,
    /// Riccati solves that fell back to the dense solver.
    pub(crate) fallbacks: usize,
}

/// Arguments of [`QpStep::setup`], kept for a lazy dense assembly.
#[derive(Debug)]
struct Pending {
    lcs: Lcs,
    costs: C3Costs,
    opts: C3Options,
    x0: DVector<f64>,
    lambda0: Option<DVector<f64>>,
    u_prev: Option<Vec<DVector<f64>>>,
}

/// One QP step's solution: z per knot and x_N.
#[derive(Clone, Debug)]
pub(crate) struct QpOut {
    pub(crate) z: Vec<DVector<f64>>,
    pub(crate) x_n: DVector<f64>,
}

impl QpStep {
    pub(crate) fn new(lcs: &Lcs, opts: &C3Options) -> Self {
        let (n, m, k) = lcs.dims();
        let horizon = lcs.horizon();
        let eta = opts.projection == super::Projection::C3Plus;
        let nz = n + m + k + if eta { m } else { 0 };
        let settings = QpSettings {
            warm_start: opts.warm_start,
            ..QpSettings::default()
        };
        let solvers = (0..=opts.admm_iterations)
            .map(|_| QpSolver::new(settings).expect("default QP settings are valid"))
            .collect();
        Self {
            n,
            m,
            k,
            horizon,
            nz,
            eta,
            qp: DenseQp::new(0, 0, 0),
            p_base: DMatrix::zeros(0, 0),
            q_base: DVector::zeros(0),
            solvers,
            u_rows: opts.u_min.is_some() || opts.u_max.is_some(),
            x_rows: opts.x_min.is_some() || opts.x_max.is_some(),
            l_rows: opts.lambda_nonnegative,
            backend: opts.qp_backend,
            riccati: RiccatiQp::default(),
            pending: None,
            dense_ready: false,
            fallbacks: 0,
        }
    }

    /// Primal-dual active-set solves (λ ≥ 0) that the dual active set had to finish.
    pub(crate) fn pdas_fallbacks(&self) -> usize {
        self.riccati.pdas_fallbacks
    }

    fn nvar(&self) -> usize {
        self.horizon * self.nz + self.n
    }

    /// Prepares one Solve: the Riccati data (assembling the dense QP only if it is needed), or
    /// the dense QP.
    pub(crate) fn setup(
        &mut self,
        lcs: &Lcs,
        costs: &C3Costs,
        opts: &C3Options,
        x0: &DVector<f64>,
        lambda0: Option<&DVector<f64>>,
        u_prev: Option<&[DVector<f64>]>,
    ) {
        match self.backend {
            QpBackend::Dense => self.setup_dense(lcs, costs, opts, x0, lambda0, u_prev),
            QpBackend::Riccati => {
                self.riccati.setup(lcs, costs, opts, x0, lambda0, u_prev);
                self.pending = Some(Box::new(Pending {
                    lcs: lcs.clone(),
                    costs: costs.clone(),
                    opts: opts.clone(),
                    x0: x0.clone(),
                    lambda0: lambda0.cloned(),
                    u_prev: u_prev.map(<[DVector<f64>]>::to_vec),
                }));
                self.dense_ready = false;
            }
        }
    }

    /// Assembles the dense QP of the last [`QpStep::setup`] if it is not yet.
    pub(crate) fn ensure_dense(&mut self) {
        if self.backend == QpBackend::Dense || self.dense_ready {
            return;
        }
        if let Some(p) = self.pending.take() {
            self.setup_dense(
                &p.lcs,
                &p.costs,
                &p.opts,
                &p.x0,
                p.lambda0.as_ref(),
                p.u_prev.as_deref(),
            );
            self.pending = Some(p);
            self.dense_ready = true;
        }
    }

    /// Assembles constraints and the target/input-change part of the cost for one Solve.
    pub(crate) fn setup_dense(
        &mut self,
        lcs: &Lcs,
        costs: &C3Costs,
        opts: &C3Options,
        x0: &DVector<f64>,
        lambda0: Option<&DVector<f64>>,
        u_prev: Option<&[DVector<f64>]>,
    ) {
        let (n, m, k, nn, nz) = (self.n, self.m, self.k, self.horizon, self.nz);
        let nv = self.nvar();
        let m_eq = n + nn * n + if self.eta { nn * m } else { 0 } + lambda0.map_or(0, |_| m);
        let m_in = if self.u_rows { nn * k } else { 0 }
            + if self.l_rows { nn * m } else { 0 }
            + if self.x_rows {
                nn.saturating_sub(1) * n
            } else {
                0
            };
        self.qp.resize(nv, m_eq, m_in);
        let xi = |i: usize| i * nz;
        // Equalities.
        {
            let mut a = self.qp.A_eq_mut();
            a.fill(0.0);
            for r in 0..n {
                a[(r, r)] = 1.0;
            }
            for i in 0..nn {
                let kn = lcs.knot(i);
                let row = n + i * n;
                let next = if i + 1 < nn { xi(i + 1) } else { nn * nz };
                for r in 0..n {
                    for c in 0..n {
                        a[(row + r, xi(i) + c)] = kn.A[(r, c)];
                    }
                    for c in 0..m {
                        a[(row + r, xi(i) + n + c)] = kn.D[(r, c)];
                    }
                    for c in 0..k {
                        a[(row + r, xi(i) + n + m + c)] = kn.B[(r, c)];
                    }
                    a[(row + r, next + r)] = -1.0;
                }
            }
            let mut row = n + nn * n;
            if self.eta {
                for i in 0..nn {
                    let kn = lcs.knot(i);
                    for r in 0..m {
                        for c in 0..n {
                            a[(row + r, xi(i) + c)] = kn.E[(r, c)];
                        }
                        for c in 0..m {
                            a[(row + r, xi(i) + n + c)] = kn.F[(r, c)];
                        }
                        for c in 0..k {
                            a[(row + r, xi(i) + n + m + c)] = kn.H[(r, c)];
                        }
                        a[(row + r, xi(i) + n + m + k + r)] = -1.0;
                    }
                    row += m;
                }
            }
            if lambda0.is_some() {
                for r in 0..m {
                    a[(row + r, n + r)] = 1.0;
                }
            }
        }
        {
            let mut b = self.qp.b_eq_mut();
            for r in 0..n {
                b[r] = x0[r];
            }
            for i in 0..nn {
                let kn = lcs.knot(i);
                for r in 0..n {
                    b[n + i * n + r] = -kn.d[r];
                }
            }
            let mut row = n + nn * n;
            if self.eta {
                for i in 0..nn {
                    for r in 0..m {
                        b[row + r] = -lcs.knot(i).c[r];
                    }
                    row += m;
                }
            }
            if let Some(l0) = lambda0 {
                for r in 0..m {
                    b[row + r] = l0[r];
                }
            }
        }
        // Bounds.
        {
            let mut row = 0;
            let mut a = self.qp.A_in_mut();
            a.fill(0.0);
            if self.u_rows {
                for i in 0..nn {
                    for c in 0..k {
                        a[(row, xi(i) + n + m + c)] = 1.0;
                        row += 1;
                    }
                }
            }
            if self.x_rows {
                for i in 1..nn {
                    for c in 0..n {
                        a[(row, xi(i) + c)] = 1.0;
                        row += 1;
                    }
                }
            }
            if self.l_rows {
                for i in 0..nn {
                    for c in 0..m {
                        a[(row, xi(i) + n + c)] = 1.0;
                        row += 1;
                    }
                }
            }
        }
        {
            let m_in = self.qp.m_in();
            let mut l = vec![0.0; m_in];
            let mut u = vec![0.0; m_in];
            let mut row = 0;
            if self.u_rows {
                for _ in 0..nn {
                    for c in 0..k {
                        l[row] = opts.u_min.as_ref().map_or(f64::NEG_INFINITY, |v| v[c]);
                        u[row] = opts.u_max.as_ref().map_or(f64::INFINITY, |v| v[c]);
                        row += 1;
                    }
                }
            }
            if self.x_rows {
                for _ in 1..nn {
                    for c in 0..n {
                        l[row] = opts.x_min.as_ref().map_or(f64::NEG_INFINITY, |v| v[c]);
                        u[row] = opts.x_max.as_ref().map_or(f64::INFINITY, |v| v[c]);
                        row += 1;
                    }
                }
            }
            if self.l_rows {
                for _ in 0..nn * m {
                    l[row] = 0.0;
                    u[row] = f64::INFINITY;
                    row += 1;
                }
            }
            self.qp.l_mut().copy_from_slice(&l);
            self.qp.u_mut().copy_from_slice(&u);
        }
        // Cost without G (Drake convention: Hessian 2Q, gradient −2Q x_des).
        self.p_base.resize_mut(nv, nv, 0.0);
        self.p_base.fill(0.0);
        self.q_base.resize_vertically_mut(nv, 0.0);
        self.q_base.fill(0.0);
        for i in 0..=nn {
            let base = if i < nn { xi(i) } else { nn * nz };
            let qi = &costs.q[i];
            let g = qi * &costs.x_des[i] * -2.0;
            for r in 0..n {
                for c in 0..n {
                    self.p_base[(base + r, base + c)] = 2.0 * qi[(r, c)];
                }
                self.q_base[base + r] = g[r];
            }
        }
        for i in 0..nn {
            let base = xi(i) + n + m;
            let ri = &costs.r[i];
            for r in 0..k {
                for c in 0..k {
                    self.p_base[(base + r, base + c)] = 2.0 * ri[(r, c)];
                }
            }
            if let Some(up) = u_prev {
                let g = ri * &up[i] * -2.0;
                for r in 0..k {
                    self.q_base[base + r] = g[r];
                }
            }
        }
    }

    /// Solves the QP of sub-problem `slot` with consensus weights `g` (diagonal, size nz,
    /// already ρ-scaled and masked) and targets `t` (one per knot).
    pub(crate) fn solve(
        &mut self,
        slot: usize,
        g: &DVector<f64>,
        t: &[DVector<f64>],
    ) -> Result<QpOut, C3Error> {
        if self.backend == QpBackend::Riccati {
            match self.riccati.solve(g, t) {
                Ok((z, x_n)) => return Ok(QpOut { z, x_n }),
                Err(RiccatiError::Infeasible) => {
                    return Err(C3Error::Qp("the bounds are infeasible".into()))
                }
                Err(_) => {
                    self.fallbacks += 1;
                    self.ensure_dense();
                }
            }
        }
        self.solve_dense(slot, g, t)
    }

    /// [`QpStep::solve`] with the dense solver (after [`QpStep::ensure_dense`]).
    pub(crate) fn solve_dense(
        &mut self,
        slot: usize,
        g: &DVector<f64>,
        t: &[DVector<f64>],
    ) -> Result<QpOut, C3Error> {
        let (nn, nz) = (self.horizon, self.nz);
        {
            let mut p = self.qp.P_mut();
            p.copy_from(&self.p_base);
            for i in 0..nn {
                for j in 0..nz {
                    p[(i * nz + j, i * nz + j)] += 2.0 * g[j];
                }
            }
        }
        {
            let mut q = self.qp.q_mut();
            q.copy_from(&self.q_base);
            for i in 0..nn {
                for j in 0..nz {
                    q[i * nz + j] -= 2.0 * g[j] * t[i][j];
                }
            }
        }
        let sol = self.solvers[slot].solve(&self.qp);
        if sol.status != QpStatus::Solved {
            return Err(C3Error::Qp(format!("{:?} ({:?})", sol.status, sol.reason)));
        }
        let x = &sol.x;
        Ok(QpOut {
            z: (0..nn).map(|i| x.rows(i * nz, nz).into_owned()).collect(),
            x_n: x.rows(nn * nz, self.n).into_owned(),
        })
    }

    /// Shifts every sub-problem's warm active set by `shift` knots (knot i takes knot
    /// i + shift's bound rows of the previous solve; rows shifted out are dropped).
    pub(crate) fn shift_warm(&mut self, shift: usize) {
        if shift == 0 {
            return;
        }
        let (n, k, nn) = (self.n, self.k, self.horizon);
        let u_count = if self.u_rows { nn * k } else { 0 };
        let x_count = if self.x_rows {
            nn.saturating_sub(1) * n
        } else {
            0
        };
        for s in &mut self.solvers {
            let active: Vec<ActiveConstraint> = s
                .solution()
                .active_set
                .iter()
                .filter_map(|a| {
                    // The λ ≥ 0 rows (after the state rows) start cold.
                    if a.row >= u_count + x_count {
                        return None;
                    }
                    let row = if a.row < u_count {
                        let (i, c) = (a.row / k, a.row % k);
                        (i >= shift).then(|| (i - shift) * k + c)?
                    } else {
                        let r = a.row - u_count;
                        let (i, c) = (r / n, r % n);
                        (i >= shift).then(|| u_count + (i - shift) * n + c)?
                    };
                    Some(ActiveConstraint { row, ..*a })
                })
                .collect();
            s.set_warm_start(&active);
        }
    }
}
