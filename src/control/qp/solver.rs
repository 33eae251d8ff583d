//! [`QpSolver`]: equality elimination, reduced problem, dual active set, recovery of x and of
//! the multipliers. Every buffer lives in the solver and is reused, so once it has seen the
//! largest shape a solve allocates nothing.

use nalgebra::DVector;

use super::dense::{axpy, dot, nonfinite_marker};
use super::dual::{DualActiveSet, DualOutcome, ReducedQp};
use super::elimination::{resize, resize_usize, Elimination};
use super::{
    ActiveConstraint, Bound, DenseQp, QpError, QpReason, QpSettings, QpSolution, QpStatus,
};

/// How an inequality row enters the solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RowKind {
    /// Both bounds infinite: ignored.
    Free,
    /// l = u (within tolerance): moved to the equalities, as column `m_eq + index`.
    Fixed(usize),
    /// A one- or two-sided inequality of the reduced problem, at this index.
    Inequality(usize),
}

/// Reusable buffers of one solve.
#[derive(Debug, Default)]
struct Workspace {
    kind: Vec<RowKind>,
    /// Reduced inequality index → A_in row.
    ineq_rows: Vec<usize>,
    /// Fixed index → A_in row.
    fixed_rows: Vec<usize>,
    /// A_in in compressed columns.
    col_ptr: Vec<usize>,
    rows: Vec<usize>,
    vals: Vec<f64>,
    /// A_in·x (m_in).
    ax: Vec<f64>,
    /// Nonzero row range [p_lo, p_hi) of each column of P.
    p_lo: Vec<usize>,
    p_hi: Vec<usize>,
    /// n-vectors.
    px: Vec<f64>,
    rho: Vec<f64>,
    /// m_eq-vector.
    r_eq: Vec<f64>,
    /// P·Z (n × nz).
    pz: Vec<f64>,
    /// Reduced Hessian (nz × nz) and gradient (nz).
    H: Vec<f64>,
    g: Vec<f64>,
    /// Reduced inequality rows (row-major, m × nz), bounds and tolerances.
    C: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    tol: Vec<f64>,
    /// Warm set in reduced indices.
    warm: Vec<(usize, Bound)>,
    /// Equality multipliers in elimination order (m_eq + fixed).
    y_all: Vec<f64>,
}

/// A dense QP solver for the OSC's QP shape, with preallocated workspace and warm starts.
///
/// See the [module documentation](super) for the formulation and the algorithm. Keep one
/// solver per QP stream: each solve warm-starts from the previous one's active set when
/// [`QpSettings::warm_start`] is on.
#[derive(Debug)]
pub struct QpSolver {
    settings: QpSettings,
    solution: QpSolution,
    ws: Workspace,
    elimination: Elimination,
    dual: DualActiveSet,
    warm: Vec<ActiveConstraint>,
}

impl QpSolver {
    /// A solver with validated `settings`.
    pub fn new(settings: QpSettings) -> Result<Self, QpError> {
        settings.validate()?;
        Ok(Self {
            settings,
            solution: QpSolution::new(),
            ws: Workspace::default(),
            elimination: Elimination::default(),
            dual: DualActiveSet::default(),
            warm: Vec::new(),
        })
    }

    /// The settings in use.
    pub fn settings(&self) -> &QpSettings {
        &self.settings
    }

    /// Replace the settings (validated first; the warm start is kept).
    pub fn set_settings(&mut self, settings: QpSettings) -> Result<(), QpError> {
        settings.validate()?;
        self.settings = settings;
        Ok(())
    }

    /// The result of the last solve.
    pub fn solution(&self) -> &QpSolution {
        &self.solution
    }

    /// Forget the previous active set (the next solve starts cold).
    pub fn clear_warm_start(&mut self) {
        self.warm.clear();
    }

    /// Start the next solve from this active set (e.g. a guess after a contact switch); rows
    /// out of range or at an infinite bound are ignored, the others verified as usual. Used
    /// only when [`QpSettings::warm_start`] is on (as is the previous solve's active set,
    /// which a solve that does not end `Solved` leaves in place).
    pub fn set_warm_start(&mut self, active: &[ActiveConstraint]) {
        self.warm.clear();
        self.warm.extend_from_slice(active);
    }

    /// Solve `qp`. Never panics on bad numbers: the outcome is the returned solution's
    /// [`QpStatus`] (and [`QpReason`]).
    pub fn solve(&mut self, qp: &DenseQp) -> &QpSolution {
        let (n, m_eq, m_in) = qp.shape();
        let sol = &mut self.solution;
        if sol.x.len() != n {
            sol.x = DVector::zeros(n);
        }
        if sol.y_eq.len() != m_eq {
            sol.y_eq = DVector::zeros(m_eq);
        }
        if sol.y_in.len() != m_in {
            sol.y_in = DVector::zeros(m_in);
        }
        sol.iterations = 0;
        sol.warm_start_kept = 0;
        sol.active_set.clear();
        let outcome = self.run(qp);
        let sol = &mut self.solution;
        match outcome {
            Ok(status) => {
                sol.status = status;
                sol.reason = None;
            }
            Err((status, reason)) => {
                sol.status = status;
                sol.reason = Some(reason);
            }
        }
        if sol.status == QpStatus::NumericalError || sol.status == QpStatus::Infeasible {
            sol.y_eq.fill(0.0);
            sol.y_in.fill(0.0);
            sol.active_set.clear();
        }
        // the next warm start: this active set, or the last good one after a failed solve
        if self.settings.warm_start && sol.status == QpStatus::Solved {
            self.warm.clear();
            self.warm.extend_from_slice(&sol.active_set);
        }
        &self.solution
    }

    /// The solve proper: Ok(status) when x and the multipliers are meaningful.
    fn run(&mut self, qp: &DenseQp) -> Result<QpStatus, (QpStatus, QpReason)> {
        let (n, m_eq, m_in) = qp.shape();
        let s = self.settings;
        let ws = &mut self.ws;
        let sol = &mut self.solution;
        let el = &mut self.elimination;
        let (P, A_eq, A_in) = (
            qp.P().as_slice(),
            qp.A_eq().as_slice(),
            qp.A_in().as_slice(),
        );
        let (q, b_eq, l, u) = (
            qp.q().as_slice(),
            qp.b_eq().as_slice(),
            qp.l().as_slice(),
            qp.u().as_slice(),
        );
        sol.x.fill(0.0);
        sol.objective = 0.0;
        sol.primal_residual = f64::INFINITY;
        sol.equality_rank = 0;

        // 1. inequality rows: free, fixed (l = u, moved to the equalities) or inequalities
        ws.classify(s, l, u)?;

        // 2. one pass over each matrix: A_in in compressed columns, [A_eq; fixed]ᵀ into the
        //    elimination (row-major), the column ranges of P; non-finite entries leave a NaN
        //    marker (checked before any arithmetic on the data)
        let mut marker = nonfinite_marker(q) + nonfinite_marker(b_eq);
        marker += ws.compress(A_in, n, m_in);
        let m_fix = ws.fixed_rows.len();
        let m_all = m_eq + m_fix;
        el.reset(n, m_all);
        for (i, row) in el.t.chunks_exact_mut(m_all.max(1)).take(n).enumerate() {
            row[..m_eq].copy_from_slice(&A_eq[i * m_eq..(i + 1) * m_eq]);
            for (f, &r) in ws.fixed_rows.iter().enumerate() {
                row[m_eq + f] = A_in[r + i * m_in];
            }
        }
        marker += nonfinite_marker(A_eq);
        marker += ws.p_ranges(P, n);
        if marker.is_nan() {
            return Err((QpStatus::NumericalError, QpReason::NonFiniteInput));
        }
        el.b[..m_eq].copy_from_slice(b_eq);
        for (f, &i) in ws.fixed_rows.iter().enumerate() {
            el.b[m_eq + f] = 0.5 * (l[i] + u[i]);
        }

        // 3. equality elimination: rank-revealing QR, x_p, consistency of the redundant rows, Z
        let rank = el.factor(s.rank_tolerance);
        sol.equality_rank = rank;
        el.particular_solution();
        let xp_norm = el.xp.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        equality_residual(A_eq, b_eq, &el.xp, &mut ws.r_eq);
        resize(&mut ws.ax, m_in);
        ws.csc_mul(&el.xp);
        for k in 0..m_all {
            let res = if k < m_eq {
                ws.r_eq[k]
            } else {
                ws.ax[ws.fixed_rows[k - m_eq]] - el.b[k]
            };
            let scale = el.b[k].abs().max(el.row_norm(k) * xp_norm);
            if !(res.abs() <= s.eps_abs + s.eps_rel * scale) {
                sol.x.as_mut_slice().copy_from_slice(&el.xp);
                return Err((
                    QpStatus::Infeasible,
                    QpReason::InconsistentEqualities { row: k },
                ));
            }
        }
        let nz = n - rank;
        el.null_basis();
        let Z = &el.z;

        // 4. reduced problem: g = Zᵀ(P·x_p + q), H = Zᵀ(P·Z), C = A_in·Z, shifted bounds (Z,
        //    P·Z and C row-major, so every update is an axpy along a row of length nz)
        resize(&mut ws.px, n);
        ws.p_mul(P, n, &el.xp);
        resize(&mut ws.g, nz);
        ws.g.fill(0.0);
        for i in 0..n {
            axpy(ws.px[i] + q[i], &Z[i * nz..(i + 1) * nz], &mut ws.g);
        }
        resize(&mut ws.pz, n * nz);
        ws.pz.fill(0.0);
        for j in 0..n {
            let zj = &Z[j * nz..(j + 1) * nz];
            for i in ws.p_lo[j]..ws.p_hi[j] {
                let p = P[i + j * n];
                if p != 0.0 {
                    axpy(p, zj, &mut ws.pz[i * nz..(i + 1) * nz]);
                }
            }
        }
        resize(&mut ws.H, nz * nz);
        ws.H.fill(0.0);
        for i in 0..n {
            let (zi, pzi) = (&Z[i * nz..(i + 1) * nz], &ws.pz[i * nz..(i + 1) * nz]);
            for a in 0..nz {
                if zi[a] != 0.0 {
                    // row a of H from column a on (the lower triangle, column-major)
                    axpy(zi[a], &pzi[a..], &mut ws.H[a * nz + a..(a + 1) * nz]);
                }
            }
        }
        for a in 0..nz {
            for b in a + 1..nz {
                ws.H[a + b * nz] = ws.H[b + a * nz];
            }
        }
        let m_red = ws.ineq_rows.len();
        resize(&mut ws.C, m_red * nz);
        ws.C.fill(0.0);
        for j in 0..n {
            for e in ws.col_ptr[j]..ws.col_ptr[j + 1] {
                if let RowKind::Inequality(k) = ws.kind[ws.rows[e]] {
                    let a = ws.vals[e];
                    axpy(a, &Z[j * nz..(j + 1) * nz], &mut ws.C[k * nz..(k + 1) * nz]);
                }
            }
        }
        for (k, &i) in ws.ineq_rows.iter().enumerate() {
            ws.lo[k] -= ws.ax[i];
            ws.hi[k] -= ws.ax[i];
        }

        // 5. dual active set, warm-started from the previous active set
        ws.warm.clear();
        if s.warm_start {
            for a in &self.warm {
                if a.row < m_in {
                    if let RowKind::Inequality(k) = ws.kind[a.row] {
                        ws.warm.push((k, a.bound));
                    }
                }
            }
        }
        let reduced = ReducedQp {
            nz,
            H: &mut ws.H,
            g: &ws.g,
            C: &ws.C,
            lo: &ws.lo,
            hi: &ws.hi,
            tol: &ws.tol,
            unit: &[],
        };
        let outcome = self.dual.solve(reduced, &ws.warm, s.max_iterations);
        sol.iterations = self.dual.iterations;
        sol.warm_start_kept = self.dual.warm_kept;
        let status = match outcome {
            DualOutcome::Solved => QpStatus::Solved,
            DualOutcome::MaxIterations => QpStatus::MaxIterations,
            DualOutcome::Infeasible(k) => {
                sol.x.as_mut_slice().copy_from_slice(&el.xp);
                let row = ws.ineq_rows[k];
                return Err((QpStatus::Infeasible, QpReason::InfeasibleInequality { row }));
            }
            DualOutcome::NotPositiveDefinite => {
                sol.x.as_mut_slice().copy_from_slice(&el.xp);
                return Err((QpStatus::NumericalError, QpReason::NotPositiveDefinite));
            }
            DualOutcome::Breakdown => {
                sol.x.as_mut_slice().copy_from_slice(&el.xp);
                return Err((QpStatus::NumericalError, QpReason::Breakdown));
            }
        };

        // 6. x = x_p + Z·w, inequality multipliers, then A_eqᵀ·y_eq = −(P·x + q + A_inᵀ·y_in)
        let x = sol.x.as_mut_slice();
        for (i, xi) in x.iter_mut().enumerate() {
            *xi = el.xp[i] + dot(&el.z[i * nz..(i + 1) * nz], &self.dual.w);
        }
        let y_in = sol.y_in.as_mut_slice();
        y_in.fill(0.0);
        for (&(k, bound), &mult) in self.dual.active.iter().zip(&self.dual.mult) {
            let row = ws.ineq_rows[k];
            y_in[row] = match bound {
                Bound::Lower => -mult,
                Bound::Upper => mult,
            };
            sol.active_set.push(ActiveConstraint { row, bound });
        }
        ws.p_mul(P, n, x);
        sol.objective = 0.5 * dot(x, &ws.px) + dot(q, x);
        resize(&mut ws.rho, n);
        for (r, (p, qi)) in ws.rho.iter_mut().zip(ws.px.iter().zip(q)) {
            *r = p + qi;
        }
        if !sol.active_set.is_empty() {
            for (j, r) in ws.rho.iter_mut().enumerate() {
                for e in ws.col_ptr[j]..ws.col_ptr[j + 1] {
                    *r += ws.vals[e] * y_in[ws.rows[e]];
                }
            }
        }
        resize(&mut ws.y_all, m_all);
        el.multipliers(&ws.rho, &mut ws.y_all);
        sol.y_eq.as_mut_slice().copy_from_slice(&ws.y_all[..m_eq]);
        for (f, &i) in ws.fixed_rows.iter().enumerate() {
            y_in[i] = ws.y_all[m_eq + f];
        }

        // 7. primal residual over every row
        equality_residual(A_eq, b_eq, x, &mut ws.r_eq);
        let mut worst = ws.r_eq.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        ws.csc_mul(x);
        for i in 0..m_in {
            if ws.kind[i] == RowKind::Free {
                continue;
            }
            let v = ws.ax[i];
            if l[i] > -s.infinity {
                worst = worst.max(l[i] - v);
            }
            if u[i] < s.infinity {
                worst = worst.max(v - u[i]);
            }
        }
        sol.primal_residual = worst;
        Ok(status)
    }
}

impl Workspace {
    /// Sort the inequality rows into free, fixed and inequality rows (bounds beyond
    /// `infinity` made infinite), with the tolerance of each; crossed bounds and NaN bounds
    /// end the solve.
    fn classify(
        &mut self,
        s: QpSettings,
        l: &[f64],
        u: &[f64],
    ) -> Result<(), (QpStatus, QpReason)> {
        self.kind.clear();
        self.ineq_rows.clear();
        self.fixed_rows.clear();
        self.lo.clear();
        self.hi.clear();
        self.tol.clear();
        for (i, (&li, &ui)) in l.iter().zip(u).enumerate() {
            if li.is_nan() || ui.is_nan() {
                return Err((QpStatus::NumericalError, QpReason::NonFiniteInput));
            }
            let lo = if li <= -s.infinity {
                f64::NEG_INFINITY
            } else {
                li
            };
            let hi = if ui >= s.infinity { f64::INFINITY } else { ui };
            if lo == f64::INFINITY || hi == f64::NEG_INFINITY {
                return Err((QpStatus::Infeasible, QpReason::CrossedBounds { row: i }));
            }
            let tol = s.row_tolerance(lo, hi);
            if lo > hi + tol {
                return Err((QpStatus::Infeasible, QpReason::CrossedBounds { row: i }));
            }
            let kind = if lo == f64::NEG_INFINITY && hi == f64::INFINITY {
                RowKind::Free
            } else if hi - lo <= tol {
                self.fixed_rows.push(i);
                RowKind::Fixed(self.fixed_rows.len() - 1)
            } else {
                self.ineq_rows.push(i);
                self.lo.push(lo);
                self.hi.push(hi);
                self.tol.push(tol);
                RowKind::Inequality(self.ineq_rows.len() - 1)
            };
            self.kind.push(kind);
        }
        Ok(())
    }

    /// A_in (m × n, column-major) in compressed columns; returns the NaN marker. Blocks of
    /// eight zeros (most of A_in) are skipped after one vectorised test.
    fn compress(&mut self, A_in: &[f64], n: usize, m: usize) -> f64 {
        self.col_ptr.clear();
        self.rows.clear();
        self.vals.clear();
        self.col_ptr.push(0);
        for j in 0..n {
            for_each_nonzero(&A_in[j * m..(j + 1) * m], |i, a| {
                self.rows.push(i);
                self.vals.push(a);
            });
            self.col_ptr.push(self.rows.len());
        }
        nonfinite_marker(A_in)
    }

    /// The nonzero row range [p_lo, p_hi) of every column of P (empty: p_lo = p_hi); returns
    /// the NaN marker.
    fn p_ranges(&mut self, P: &[f64], n: usize) -> f64 {
        resize_usize(&mut self.p_lo, n);
        resize_usize(&mut self.p_hi, n);
        for j in 0..n {
            let (mut lo, mut hi) = (usize::MAX, 0);
            for_each_nonzero(&P[j * n..(j + 1) * n], |i, _| {
                lo = lo.min(i);
                hi = i + 1;
            });
            self.p_lo[j] = lo.min(hi);
            self.p_hi[j] = hi;
        }
        nonfinite_marker(P)
    }

    /// px = P·x over the column ranges of P.
    fn p_mul(&mut self, P: &[f64], n: usize, x: &[f64]) {
        self.px.fill(0.0);
        for (j, &xj) in x.iter().enumerate().take(n) {
            let (lo, hi) = (self.p_lo[j], self.p_hi[j]);
            if xj != 0.0 && hi > lo {
                axpy(xj, &P[j * n + lo..j * n + hi], &mut self.px[lo..hi]);
            }
        }
    }

    /// ax = A_in·x (compressed columns).
    fn csc_mul(&mut self, x: &[f64]) {
        self.ax.fill(0.0);
        for (j, &xj) in x.iter().enumerate() {
            if xj != 0.0 {
                for e in self.col_ptr[j]..self.col_ptr[j + 1] {
                    self.ax[self.rows[e]] += self.vals[e] * xj;
                }
            }
        }
    }
}

/// Calls `f(i, x[i])` for every nonzero entry of `x` (±0 count as zero, NaN as nonzero),
/// testing blocks of eight with one OR over their bits first (most OSC entries are zero).
#[inline]
fn for_each_nonzero(x: &[f64], mut f: impl FnMut(usize, f64)) {
    let chunks = x.chunks_exact(8);
    let rest = chunks.remainder();
    for (c, chunk) in chunks.enumerate() {
        let mut bits = 0u64;
        for v in chunk {
            bits |= v.to_bits() << 1;
        }
        if bits != 0 {
            for (i, &v) in chunk.iter().enumerate() {
                if v != 0.0 {
                    f(c * 8 + i, v);
                }
            }
        }
    }
    let base = x.len() - rest.len();
    for (i, &v) in rest.iter().enumerate() {
        if v != 0.0 {
            f(base + i, v);
        }
    }
}

/// r = A_eq·x − b_eq (A_eq column-major, m × n).
fn equality_residual(A_eq: &[f64], b_eq: &[f64], x: &[f64], r: &mut Vec<f64>) {
    let m = b_eq.len();
    resize(r, m);
    for (ri, bi) in r.iter_mut().zip(b_eq) {
        *ri = -bi;
    }
    for (j, &xj) in x.iter().enumerate() {
        axpy(xj, &A_eq[j * m..(j + 1) * m], r);
    }
}
