//! The per-knot projection of C3 (c3.md §2.3, §3; the "MIQP" step of Diss. 5.5.1): given
//! ZW = z + w at one knot, find the closest point (in a diagonal weight U) of the knot's
//! complementarity set
//!
//! ```text
//! min_δ (δ − ZW)ᵀ U (δ − ZW)   s.t.  0 ≤ λ ⊥ E x + F λ + H u + c ≥ 0,   δ = [x; λ; u]
//! ```
//!
//! Three projections:
//! - [`Projection::Miqp`] — exact, the reference (DAIRLab/c3 `core/c3_miqp.cc` with Gurobi):
//!   the big-M MIQP of c3.md §2.3 (0 ≤ λ ≤ M(1 − b), 0 ≤ gap ≤ M b, variables in ±10⁴) solved
//!   to global optimality without Gurobi by **branch-and-bound over its QP relaxations**. The
//!   relaxation of b ∈ [0, 1] projected onto (λ_j, gap_j) is exactly {λ_j ≥ 0, gap_j ≥ 0,
//!   λ_j + gap_j ≤ M} (eliminate b_j = gap_j / M), so a node fixes, per pair, λ_j = 0 (b_j = 1),
//!   gap_j = 0 (b_j = 0) or leaves it relaxed; each node is a strictly convex QP whose optimum
//!   bounds every leaf below it. Its Hessian 2U is diagonal, so it is solved by
//!   [`crate::control::qp::DiagonalQp`] (Goldfarb–Idnani on δ itself, no factorisation): a
//!   child only fixes a pair that is strictly inside both bounds at its parent's optimum, so it
//!   continues from the parent's saved solver state and adds its new constraints (the tray
//!   bench's projections take 5-7x less time than solving each node from scratch with the
//!   general solver, which the enumeration reference below still uses). Depth-first,
//!   branching on the relaxed pair whose nearer side (λ_j = 0 or gap_j = 0) is farthest from
//!   the node's optimum in U's metric (unweighted min(λ_j, gap_j) compares newtons with m/s:
//!   one closed-loop tray solve needed 5934 nodes with it, 522 at most with this rule); a node
//!   is pruned when infeasible or not better than the incumbent. Warm start (Diss. 5.5.3):
//!   the previous solve's mode at the same (ADMM iteration, knot), shifted in time, chooses
//!   which child is explored first, so the first incumbent follows it (trying it as a separate
//!   fixed-mode QP first cost one more QP per projection and pruned nothing on the cartpole or
//!   the tray). The result is the global optimum (tests compare it with enumeration of all 2^m
//!   modes, [`project_miqp_enumerate`]).
//! - [`Projection::C3Plus`] — the closed form of c3.md §3.2 on z = [x; λ; u; η] with η the copy
//!   of the gap: per pair, λ = 0, η = max(η_c, 0) if √b·η_c > √a·λ_c, else λ = max(λ_c, 0),
//!   η = 0; x, u pass through.
//! - [`Projection::Qp`] — the convex relaxation C3QP of c3.md §3.1: U's λ block replaced by αF,
//!   plus ½(1 − α)λᵀFλ, subject to λ ≥ 0 and gap ≥ 0 (not complementary in general; needs F
//!   positive semidefinite, the symmetric part is used).
//!
//! Weights of exactly zero (the cartpole's U_u = 0: u is not in its constraints) make the QPs
//! only semidefinite; they are raised to 10⁻¹⁰·max U so each QP is strictly convex and a
//! variable the constraints do not involve keeps its value. The same regularised weights are
//! used by all three exact methods, so they agree with each other.

use super::lcs::LcsKnot;
use super::C3Error;
use crate::control::qp::{
    DenseQp, DiagonalQp, DiagonalQpState, DiagonalStatus, QpSettings, QpSolver, QpStatus,
};
use nalgebra::{DMatrix, DVector};
use std::rc::Rc;

/// Bound on every variable of the MIQP (c3.md §2.3, `kVariableBounds`).
pub const MIQP_VARIABLE_BOUND: f64 = 1e4;

/// Which projection the ADMM uses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Exact big-M MIQP by branch-and-bound, with the big-M constant.
    Miqp {
        /// M of 0 ≤ λ ≤ M(1 − b), 0 ≤ gap ≤ M b (reference default 1000).
        big_m: f64,
    },
    /// C3+ closed form (z extended by η, the gap copy).
    C3Plus,
    /// The QP relaxation C3QP with its α (reference default 0.01).
    Qp {
        /// α of c3.md §3.1, in (0, 1].
        alpha: f64,
    },
}

impl Projection {
    /// `miqp`, `c3plus` or `qp`.
    pub fn name(&self) -> &'static str {
        match self {
            Projection::Miqp { .. } => "miqp",
            Projection::C3Plus => "c3plus",
            Projection::Qp { .. } => "qp",
        }
    }
}

/// Complementarity mode of one pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Pair {
    Relaxed,
    /// λ_j = 0 (b_j = 1).
    LambdaZero,
    /// gap_j = 0 (b_j = 0).
    GapZero,
}

/// Result of an exact projection.
#[derive(Clone, Debug, PartialEq)]
pub struct MiqpResult {
    /// The projected point δ = [x; λ; u].
    pub delta: DVector<f64>,
    /// Weighted squared distance (δ − ZW)ᵀ U (δ − ZW) (regularised weights).
    pub objective: f64,
    /// Per pair: true if λ_j = 0 (b_j = 1), false if the gap is 0.
    pub mode: Vec<bool>,
    /// QP relaxations solved.
    pub nodes: usize,
}

/// Weights with zeros raised to 10⁻¹⁰·max (strict convexity; see the module docs).
pub(crate) fn regularised(w: &[f64]) -> Vec<f64> {
    let top = w.iter().copied().fold(0.0, f64::max).max(1e-300);
    w.iter().map(|&x| x.max(1e-10 * top)).collect()
}

/// Reusable workspace of the exact and the QP projection of one knot.
#[derive(Debug)]
pub struct KnotProjector {
    qp: DenseQp,
    solver: QpSolver,
    /// The MIQP's node QPs (resumed from the parent node's state).
    node: DiagonalQp,
    /// Previous solve's mode per ADMM iteration (MIQP warm start).
    pub(crate) modes: Vec<Option<Vec<bool>>>,
}

impl KnotProjector {
    /// A projector; `warm_start` turns on the QP solver's active-set warm start.
    pub fn new(warm_start: bool) -> Self {
        let settings = QpSettings {
            warm_start,
            ..QpSettings::default()
        };
        Self {
            qp: DenseQp::new(0, 0, 0),
            solver: QpSolver::new(settings).expect("default QP settings are valid"),
            node: DiagonalQp::new(),
            modes: Vec::new(),
        }
    }

    /// Fills the MIQP node QP's cost and rows (bounds set per node by [`Self::set_node`]): the
    /// generic QP solver's problem, used by the enumeration reference.
    fn setup_miqp(&mut self, knot: &LcsKnot, w: &[f64], zw: &DVector<f64>) {
        let (n, m, k) = knot.dims();
        let nz = n + m + k;
        self.qp.resize(nz, 0, 3 * m + nz);
        let qp = &mut self.qp;
        {
            let mut p = qp.P_mut();
            p.fill(0.0);
            for j in 0..nz {
                p[(j, j)] = 2.0 * w[j];
            }
        }
        {
            let mut q = qp.q_mut();
            for j in 0..nz {
                q[j] = -2.0 * w[j] * zw[j];
            }
        }
        let mut a = qp.A_in_mut();
        a.fill(0.0);
        miqp_rows(knot, |r, c, v| a[(r, c)] += v);
        for v in 0..nz {
            qp.l_mut()[3 * m + v] = -MIQP_VARIABLE_BOUND;
            qp.u_mut()[3 * m + v] = MIQP_VARIABLE_BOUND;
        }
    }

    /// Row bounds of a node.
    fn set_node(&mut self, c: &DVector<f64>, big_m: f64, pairs: &[Pair]) {
        let m = pairs.len();
        let (mut lo, mut hi) = (vec![0.0; 3 * m], vec![0.0; 3 * m]);
        node_bounds(c, big_m, pairs, |r, l, u| (lo[r], hi[r]) = (l, u));
        self.qp.l_mut().rows_mut(0, 3 * m).copy_from_slice(&lo);
        self.qp.u_mut().rows_mut(0, 3 * m).copy_from_slice(&hi);
    }

    /// The same node QP for the branch-and-bound's [`DiagonalQp`] (its Hessian 2U is
    /// diagonal); bounds per node by [`Self::set_node_diagonal`].
    fn setup_miqp_diagonal(&mut self, knot: &LcsKnot, w: &[f64], zw: &DVector<f64>) {
        let (n, m, k) = knot.dims();
        let nz = n + m + k;
        let h: Vec<f64> = w.iter().map(|&wj| 2.0 * wj).collect();
        let g: Vec<f64> = (0..nz).map(|j| -2.0 * w[j] * zw[j]).collect();
        self.node.reset(&h, &g, 3 * m + nz);
        let c = self.node.c_mut();
        miqp_rows(knot, |r, col, v| c[r * nz + col] += v);
        for v in 0..nz {
            self.node
                .set_bounds(3 * m + v, -MIQP_VARIABLE_BOUND, MIQP_VARIABLE_BOUND);
        }
    }

    /// Row bounds of a node of the [`DiagonalQp`].
    fn set_node_diagonal(&mut self, c: &DVector<f64>, big_m: f64, pairs: &[Pair]) {
        let node = &mut self.node;
        node_bounds(c, big_m, pairs, |r, l, u| node.set_bounds(r, l, u));
    }

    /// Solves the current node: Some((δ, weighted distance)) if solved.
    fn solve_node(&mut self, w: &[f64], zw: &DVector<f64>) -> Option<(DVector<f64>, f64)> {
        let sol = self.solver.solve(&self.qp);
        if sol.status != QpStatus::Solved {
            return None;
        }
        let d = sol.x.clone();
        let obj = (0..d.len()).map(|j| w[j] * (d[j] - zw[j]).powi(2)).sum();
        Some((d, obj))
    }

    /// Exact MIQP projection by branch-and-bound (module docs). `warm` is a mode whose sides
    /// the depth-first search explores first, so its first leaf is the warm mode's (or
    /// better) and becomes the incumbent without an extra QP.
    pub fn project_miqp(
        &mut self,
        knot: &LcsKnot,
        weights: &[f64],
        zw: &DVector<f64>,
        big_m: f64,
        warm: Option<&[bool]>,
    ) -> Result<MiqpResult, C3Error> {
        let (n, m, _) = knot.dims();
        let w = regularised(weights);
        self.setup_miqp_diagonal(knot, &w, zw);
        let mut nodes = 0;
        let mut best: Option<(DVector<f64>, f64)> = None;
        let scale = zw.amax().max(1.0);
        let tol = 1e-9 * scale;
        // Branching score (below): the weighted squared distance from the relaxed optimum to
        // the nearer side of a pair, λ_j = 0 (U_λj λ_j²) or gap_j = 0 (gap_j² / ‖r_j‖²_{U⁻¹}, r_j
        // the gap row [E F H]_j), which estimates how much the cheaper child's bound rises.
        let gap_metric: Vec<f64> = (0..m)
            .map(|j| {
                let e = (0..n).map(|c| knot.E[(j, c)].powi(2) / w[c]);
                let f = (0..m).map(|c| knot.F[(j, c)].powi(2) / w[n + c]);
                let h = (0..w.len() - n - m).map(|c| knot.H[(j, c)].powi(2) / w[n + m + c]);
                e.chain(f).chain(h).sum::<f64>().max(1e-300)
            })
            .collect();
        let sides = |d: &DVector<f64>, gap: &DVector<f64>, j: usize| {
            (w[n + j] * d[n + j].powi(2), gap[j].powi(2) / gap_metric[j])
        };
        // Each node carries its parent's solver state: the child only tightens bounds of
        // rows inactive there, so its solve continues from the parent's optimum.
        let mut stack: Vec<(Vec<Pair>, Option<Rc<DiagonalQpState>>)> =
            vec![(vec![Pair::Relaxed; m], None)];
        // A node's optimum and its gaps, in buffers kept across the nodes.
        let mut d = DVector::zeros(zw.len());
        let (mut gap, mut scratch) = (DVector::zeros(m), GapScratch::new(m));
        while let Some((pairs, parent)) = stack.pop() {
            self.set_node_diagonal(&knot.c, big_m, &pairs);
            nodes += 1;
            let status = match &parent {
                Some(state) => {
                    self.node.restore(state);
                    self.node.resume()
                }
                None => self.node.solve(),
            };
            if status != DiagonalStatus::Solved {
                continue;
            }
            d.copy_from_slice(self.node.x());
            let obj: f64 = (0..d.len()).map(|j| w[j] * (d[j] - zw[j]).powi(2)).sum();
            if let Some((_, b)) = &best {
                if obj >= *b - 1e-12 * b.abs().max(1e-300) {
                    continue;
                }
            }
            gap_into(knot, &d, &mut scratch, &mut gap);
            // Branch on the relaxed pair whose nearer side is farthest (the score above).
            let mut worst: Option<(usize, f64)> = None;
            for j in 0..m {
                if pairs[j] != Pair::Relaxed {
                    continue;
                }
                if d[n + j].min(gap[j]) > tol {
                    let (to_lambda, to_gap) = sides(&d, &gap, j);
                    let score = to_lambda.min(to_gap);
                    if worst.is_none_or(|(_, wv)| score > wv) {
                        worst = Some((j, score));
                    }
                }
            }
            match worst {
                None => best = Some((d.clone(), obj)),
                Some((j, _)) => {
                    let state = Some(Rc::new(self.node.save()));
                    let mut a = (pairs.clone(), state.clone());
                    let mut b = (pairs, state);
                    a.0[j] = Pair::LambdaZero;
                    b.0[j] = Pair::GapZero;
                    // Explore first the side the warm mode (else the nearer side) suggests.
                    let lambda_first = match warm {
                        Some(mo) if mo.len() == m => mo[j],
                        _ => {
                            let (to_lambda, to_gap) = sides(&d, &gap, j);
                            to_lambda <= to_gap
                        }
                    };
                    if lambda_first {
                        stack.push(b);
                        stack.push(a);
                    } else {
                        stack.push(a);
                        stack.push(b);
                    }
                }
            }
        }
        let Some((delta, objective)) = best else {
            return Err(C3Error::Projection(format!(
                "the big-M MIQP (M = {big_m}) has no feasible point"
            )));
        };
        let gap = gap_of(knot, &delta);
        let mode = (0..m).map(|j| delta[n + j].abs() <= gap[j].abs()).collect();
        Ok(MiqpResult {
            delta,
            objective,
            mode,
            nodes,
        })
    }

    /// The QP relaxation C3QP (c3.md §3.1).
    pub fn project_qp(
        &mut self,
        knot: &LcsKnot,
        weights: &[f64],
        zw: &DVector<f64>,
        alpha: f64,
    ) -> Result<DVector<f64>, C3Error> {
        let (n, m, k) = knot.dims();
        let nz = n + m + k;
        let w = regularised(weights);
        let fs: DMatrix<f64> = (&knot.F + knot.F.transpose()) * 0.5;
        let freg = 1e-10 * fs.amax().max(1e-300);
        self.qp.resize(nz, 0, 2 * m);
        let qp = &mut self.qp;
        {
            let mut p = qp.P_mut();
            p.fill(0.0);
            for j in (0..n).chain(n + m..nz) {
                p[(j, j)] = w[j];
            }
            for r in 0..m {
                for c in 0..m {
                    p[(n + r, n + c)] = fs[(r, c)];
                }
                p[(n + r, n + r)] += freg;
            }
        }
        {
            let lc = zw.rows(n, m);
            let flc = &fs * lc * alpha;
            let mut q = qp.q_mut();
            for j in (0..n).chain(n + m..nz) {
                q[j] = -w[j] * zw[j];
            }
            for r in 0..m {
                q[n + r] = -flc[r];
            }
        }
        {
            let mut a = qp.A_in_mut();
            a.fill(0.0);
            for j in 0..m {
                a[(j, n + j)] = 1.0;
                for c in 0..n {
                    a[(m + j, c)] = knot.E[(j, c)];
                }
                for c in 0..m {
                    a[(m + j, n + c)] = knot.F[(j, c)];
                }
                for c in 0..k {
                    a[(m + j, n + m + c)] = knot.H[(j, c)];
                }
            }
        }
        for j in 0..m {
            qp.l_mut()[j] = 0.0;
            qp.u_mut()[j] = f64::INFINITY;
            qp.l_mut()[m + j] = -knot.c[j];
            qp.u_mut()[m + j] = f64::INFINITY;
        }
        let sol = self.solver.solve(&self.qp);
        if sol.status != QpStatus::Solved {
            return Err(C3Error::Projection(format!(
                "QP projection: {:?} ({:?})",
                sol.status, sol.reason
            )));
        }
        Ok(sol.x.clone())
    }
}

/// The rows of the MIQP node QP (c3.md §2.3) as `add(row, column, value)` for δ = [x; λ; u]:
/// rows 0..m are λ_j, m..2m the gaps E x + F λ + H u (without c), 2m..3m λ_j + gap_j, then one
/// row per variable (its ±[`MIQP_VARIABLE_BOUND`] bound).
fn miqp_rows(knot: &LcsKnot, mut add: impl FnMut(usize, usize, f64)) {
    let (n, m, k) = knot.dims();
    for j in 0..m {
        add(j, n + j, 1.0);
        for c in 0..n {
            add(m + j, c, knot.E[(j, c)]);
            add(2 * m + j, c, knot.E[(j, c)]);
        }
        for c in 0..m {
            add(m + j, n + c, knot.F[(j, c)]);
            add(2 * m + j, n + c, knot.F[(j, c)]);
        }
        add(2 * m + j, n + j, 1.0);
        for c in 0..k {
            add(m + j, n + m + c, knot.H[(j, c)]);
            add(2 * m + j, n + m + c, knot.H[(j, c)]);
        }
    }
    for v in 0..n + m + k {
        add(3 * m + v, v, 1.0);
    }
}

/// The bounds of a node's first 3m rows ([`miqp_rows`]) as `set(row, lo, hi)`: per pair, a
/// relaxed pair has 0 ≤ λ_j, gap_j ≤ M and λ_j + gap_j ≤ M (the relaxation of b_j ∈ [0, 1]),
/// a fixed one λ_j = 0 or gap_j = 0 (the gap rows are offset by −c).
fn node_bounds(c: &DVector<f64>, big_m: f64, pairs: &[Pair], mut set: impl FnMut(usize, f64, f64)) {
    let m = pairs.len();
    for (j, p) in pairs.iter().enumerate() {
        let cj = c[j];
        let (lam, gap, sum) = match p {
            Pair::Relaxed => ((0.0, big_m), (0.0, big_m), big_m),
            Pair::LambdaZero => ((0.0, 0.0), (0.0, big_m), f64::INFINITY),
            Pair::GapZero => ((0.0, big_m), (0.0, 0.0), f64::INFINITY),
        };
        set(j, lam.0, lam.1);
        set(m + j, gap.0 - cj, gap.1 - cj);
        set(2 * m + j, f64::NEG_INFINITY, sum - cj);
    }
}

/// gap = E x + F λ + H u + c of δ = [x; λ; u].
fn gap_of(knot: &LcsKnot, d: &DVector<f64>) -> DVector<f64> {
    let m = knot.dims().1;
    let mut gap = DVector::zeros(m);
    gap_into(knot, d, &mut GapScratch::new(m), &mut gap);
    gap
}

/// The products E x, F λ and H u of [`gap_into`], kept between calls.
struct GapScratch {
    ex: DVector<f64>,
    fl: DVector<f64>,
    hu: DVector<f64>,
}

impl GapScratch {
    fn new(m: usize) -> Self {
        GapScratch {
            ex: DVector::zeros(m),
            fl: DVector::zeros(m),
            hu: DVector::zeros(m),
        }
    }
}

/// [`gap_of`] into `gap` without allocating, with the arithmetic of [`LcsKnot::gap`] (each
/// product whole, then ((E x + F λ) + H u) + c), so the values are the same to the bit.
fn gap_into(knot: &LcsKnot, d: &DVector<f64>, s: &mut GapScratch, gap: &mut DVector<f64>) {
    let (n, m, k) = knot.dims();
    knot.E.mul_to(&d.rows(0, n), &mut s.ex);
    knot.F.mul_to(&d.rows(n, m), &mut s.fl);
    knot.H.mul_to(&d.rows(n + m, k), &mut s.hu);
    for i in 0..m {
        gap[i] = s.ex[i] + s.fl[i] + s.hu[i] + knot.c[i];
    }
}

/// The MIQP projection by enumerating all 2^m modes (one QP each, big-M bounds and variable
/// bounds as in the MIQP): the brute-force reference of the tests, viable for small m only.
pub fn project_miqp_enumerate(
    knot: &LcsKnot,
    weights: &[f64],
    zw: &DVector<f64>,
    big_m: f64,
) -> Result<MiqpResult, C3Error> {
    let (_, m, _) = knot.dims();
    if m > 20 {
        return Err(C3Error::Setting(format!(
            "enumeration of 2^{m} modes is not viable"
        )));
    }
    let w = regularised(weights);
    let mut p = KnotProjector::new(false);
    p.setup_miqp(knot, &w, zw);
    let mut best: Option<MiqpResult> = None;
    for bits in 0u32..(1 << m) {
        let mode: Vec<bool> = (0..m).map(|j| bits >> j & 1 == 1).collect();
        let pairs: Vec<Pair> = mode
            .iter()
            .map(|&b| if b { Pair::LambdaZero } else { Pair::GapZero })
            .collect();
        p.set_node(&knot.c, big_m, &pairs);
        if let Some((d, obj)) = p.solve_node(&w, zw) {
            if best.as_ref().is_none_or(|b| obj < b.objective) {
                best = Some(MiqpResult {
                    delta: d,
                    objective: obj,
                    mode,
                    nodes: 0,
                });
            }
        }
    }
    let mut best = best.ok_or_else(|| C3Error::Projection("no feasible mode".into()))?;
    best.nodes = 1 << m;
    Ok(best)
}

/// The C3+ closed-form projection (c3.md §3.2) of zw = [x; λ; u; η] with λ weights `a` and η
/// weights `b` (both ≥ 0, length m).
pub fn project_c3plus(
    zw: &DVector<f64>,
    n: usize,
    m: usize,
    k: usize,
    a: &[f64],
    b: &[f64],
) -> DVector<f64> {
    let mut d = zw.clone();
    for j in 0..m {
        let (lc, ec) = (zw[n + j], zw[n + m + k + j]);
        if b[j].sqrt() * ec > a[j].sqrt() * lc {
            d[n + j] = 0.0;
            d[n + m + k + j] = ec.max(0.0);
        } else {
            d[n + j] = lc.max(0.0);
            d[n + m + k + j] = 0.0;
        }
    }
    d
}
