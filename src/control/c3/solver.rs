//! The C3 solver: ADMM over the QP step and the per-knot projection (c3.md §2.4–2.7, the
//! consensus ADMM of Diss. 5.5.1), with warm starts (Diss. 5.5.3, c3.md §2.6).
//!
//! ```text
//! solve(x0):
//!   δ_i = [x0 if delta_x0 else 0; 0; 0], w_i = 0, G ← G₀
//!   for it in 0..admm_iterations:
//!      z = QP_it(G, δ − w)                       (qp_step.rs)
//!      δ_i = proj(U or G, z_i + w_i)  ∀ i        (projection.rs; rayon over knots)
//!      w_i ← (w_i + z_i − δ_i)/ρ,  G ← ρ G       (c3.md §2.4)
//!   z_f = QP_final(G, δ − w)   (C3+: δ)
//!   plan = z_f if end_on_qp_step else (u, λ, η from δ; x rolled out from z_f)
//! ```
//!
//! A failed QP (or a projection without a feasible point) gives the reference's fallback plan
//! (x_i = x0, λ_i = 0, u_i = 0) and is counted. λ of the plan is unscaled when `scale_lcs`.
//!
//! Warm starts: one QP solver per sub-problem (each ADMM iteration and the final QP) keeps its
//! own active set; the exact projection caches its mode per (ADMM iteration, knot); before each
//! solve both caches are shifted by [`C3Options::warm_start_shift`] knots, so knot i starts
//! from the previous solve's knot i + shift, the plan's prediction for the same time.

use super::lcs::Lcs;
use super::projection::{project_c3plus, KnotProjector, Projection};
use super::qp_step::{QpOut, QpStep};
use super::C3Error;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use std::time::Instant;

/// Options of the ADMM (c3.md §4.1 names in parentheses).
#[derive(Clone, Debug, PartialEq)]
pub struct C3Options {
    /// ADMM iterations per solve (`admm_iter`), ≥ 1.
    pub admm_iterations: usize,
    /// Growth of G per iteration (`rho_scale`; the dissertation's ρ), > 0.
    pub rho_scale: f64,
    /// Return the final QP's plan (true, as Diss. 5.5.1 says) or take u, λ from the last
    /// projection (false, the tray yamls).
    pub end_on_qp_step: bool,
    /// Initialise δ's state copies with x0 (`delta_option == 1`) instead of 0.
    pub delta_x0: bool,
    /// Warm-start the sub-problems from the previous solve (Diss. 5.5.3).
    pub warm_start: bool,
    /// Knots elapsed between consecutive solves, by which the warm starts are shifted.
    pub warm_start_shift: usize,
    /// The projection.
    pub projection: Projection,
    /// Project the knots in parallel (rayon). Results do not depend on it.
    pub parallel: bool,
    /// Penalise (u − u_prev) instead of u in the QP step (c3.md §8.1: a plain bool here).
    pub penalize_input_change: bool,
    /// Rescale λ by ‖A₀‖/‖D₀‖ (`scale_lcs`, c3.md §1.9).
    pub scale_lcs: bool,
    /// Input lower bounds (all knots), if any.
    pub u_min: Option<DVector<f64>>,
    /// Input upper bounds (all knots), if any.
    pub u_max: Option<DVector<f64>>,
    /// State lower bounds (knots 1..N−1), if any.
    pub x_min: Option<DVector<f64>>,
    /// State upper bounds (knots 1..N−1), if any.
    pub x_max: Option<DVector<f64>>,
    /// How the QP step is solved.
    pub qp_backend: QpBackend,
    /// Bound λ ≥ 0 in the QP step (not in the reference, whose QP has no bounds on λ, c3.md
    /// §2.2). λ ≥ 0 holds on the whole complementarity set, so this only tightens the convex
    /// relaxation the QP step solves: without it, the Anitescu rays of one contact can take
    /// opposite signs and give a tangential force with no normal force.
    pub lambda_nonnegative: bool,
    /// C3+ only: start the ADMM with δ's gap copies η at the gaps of x0 with no contact force,
    /// max(0, E x0 + c), instead of 0 (not in the reference, whose δ starts at zero). With a
    /// large w_Gη the first QP step is otherwise pulled toward closing every gap (η = 0: every
    /// contact touching), e.g. toward setting a lifted tray back on its supports.
    pub delta_gap_init: bool,
}

/// The solver of the QP step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum QpBackend {
    /// Riccati recursion + dual active set on the bounds (`riccati.rs`), falling back to the
    /// dense solver if a knot's Hessian is not positive definite.
    #[default]
    Riccati,
    /// The dense Goldfarb–Idnani solver over all knots at once (`qp_step.rs`).
    Dense,
}

impl Default for C3Options {
    /// The reference defaults (c3.md §4.1) with the exact MIQP projection, M = 1000.
    fn default() -> Self {
        Self {
            admm_iterations: 3,
            rho_scale: 10.0,
            end_on_qp_step: true,
            delta_x0: true,
            warm_start: true,
            warm_start_shift: 1,
            projection: Projection::Miqp { big_m: 1000.0 },
            parallel: true,
            penalize_input_change: true,
            scale_lcs: true,
            u_min: None,
            u_max: None,
            x_min: None,
            x_max: None,
            qp_backend: QpBackend::Riccati,
            lambda_nonnegative: false,
            delta_gap_init: false,
        }
    }
}

/// Costs of the MPC (c3.md §2.1): Q_0..Q_N, R_0..R_{N−1}, the diagonal consensus weights G and
/// projection weights U over one knot's z = [x; λ; u] (C3+: [x; λ; u; η]), and x_des,0..N.
#[derive(Clone, Debug, PartialEq)]
pub struct C3Costs {
    /// State costs, N + 1 (n × n).
    pub q: Vec<DMatrix<f64>>,
    /// Input costs, N (k × k).
    pub r: Vec<DMatrix<f64>>,
    /// diag(G).
    pub g: DVector<f64>,
    /// diag(U).
    pub u: DVector<f64>,
    /// Targets, N + 1.
    pub x_des: Vec<DVector<f64>>,
}

impl C3Costs {
    /// Q_i = Q (i < N), Q_N = `q_n`, R_i = R, the target `x_des` at every knot.
    pub fn uniform(
        q: DMatrix<f64>,
        q_n: DMatrix<f64>,
        r: DMatrix<f64>,
        g: DVector<f64>,
        u: DVector<f64>,
        x_des: DVector<f64>,
        horizon: usize,
    ) -> Self {
        let mut qs = vec![q; horizon];
        qs.push(q_n);
        Self {
            q: qs,
            r: vec![r; horizon],
            g,
            u,
            x_des: vec![x_des; horizon + 1],
        }
    }
}

/// The result of one solve.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct C3Plan {
    /// Final QP states x_0..x_N.
    pub x: Vec<DVector<f64>>,
    /// Final QP forces λ_0..λ_{N−1} (unscaled).
    pub lambda: Vec<DVector<f64>>,
    /// Final QP inputs u_0..u_{N−1}.
    pub u: Vec<DVector<f64>>,
    /// The plan z_sol per knot (c3.md §2.5 step 6; λ unscaled).
    pub z: Vec<DVector<f64>>,
    /// The last projection δ per knot (scaled λ).
    pub delta: Vec<DVector<f64>>,
    /// The scaled duals w per knot.
    pub w: Vec<DVector<f64>>,
    /// True if this is the fallback plan of a failed sub-problem.
    pub fallback: bool,
}

impl C3Plan {
    /// The input to apply now: the plan's u at knot 0.
    pub fn first_input(&self, n: usize, m: usize, k: usize) -> DVector<f64> {
        self.z[0].rows(n + m, k).into_owned()
    }
}

/// Counters and timings of one solve.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SolveStats {
    /// ADMM iterations run.
    pub admm_iterations: usize,
    /// QP relaxations of the exact projection (0 for the others).
    pub projection_nodes: usize,
    /// Wall time of the QP steps (s).
    pub qp_time: f64,
    /// Wall time of the projections (s).
    pub projection_time: f64,
    /// Wall time of the whole solve (s).
    pub total_time: f64,
    /// Why the fallback plan was used, if it was.
    pub failure: Option<String>,
    /// max_i ‖z_i − δ_i‖_∞ after the last projection (ADMM primal residual).
    pub consensus_residual: f64,
    /// QP steps of this solve the Riccati backend handed to the dense solver.
    pub qp_dense_fallbacks: usize,
    /// QP steps of this solve (λ ≥ 0) whose primal-dual active set did not converge and that
    /// the dual active set finished (`riccati/pdas.rs`).
    pub qp_pdas_fallbacks: usize,
}

/// The C3 contact-implicit MPC solver.
#[derive(Debug)]
pub struct C3 {
    pub(crate) lcs: Lcs,
    scale: f64,
    pub(crate) costs: C3Costs,
    pub(crate) options: C3Options,
    qp: QpStep,
    projectors: Vec<KnotProjector>,
    u_prev: Option<Vec<DVector<f64>>>,
    plan: C3Plan,
    stats: SolveStats,
    solves: usize,
}

impl C3 {
    /// A solver for `lcs` with `costs` and `options` (checked).
    pub fn new(lcs: Lcs, costs: C3Costs, options: C3Options) -> Result<Self, C3Error> {
        check_options(&options)?;
        let qp = QpStep::new(&lcs, &options);
        let mut c3 = Self {
            lcs: lcs.clone(),
            scale: 1.0,
            costs,
            qp,
            projectors: (0..lcs.horizon())
                .map(|_| KnotProjector::new(options.warm_start))
                .collect(),
            options,
            u_prev: None,
            plan: C3Plan::default(),
            stats: SolveStats::default(),
            solves: 0,
        };
        c3.check_costs()?;
        c3.update_lcs(lcs)?;
        Ok(c3)
    }

    fn check_costs(&self) -> Result<(), C3Error> {
        let (n, _, k) = self.lcs.dims();
        let nn = self.lcs.horizon();
        let c = &self.costs;
        let nz = self.qp.nz;
        let bad = |what: &str, expected: usize, got: usize| {
            Err(C3Error::Setting(format!(
                "{what}: expected {expected}, got {got}"
            )))
        };
        if c.q.len() != nn + 1 {
            return bad("number of Q matrices (N + 1)", nn + 1, c.q.len());
        }
        if c.r.len() != nn {
            return bad("number of R matrices (N)", nn, c.r.len());
        }
        if c.x_des.len() != nn + 1 {
            return bad("number of targets (N + 1)", nn + 1, c.x_des.len());
        }
        for q in &c.q {
            if q.shape() != (n, n) {
                return bad("Q rows and columns (n)", n, q.nrows().max(q.ncols()));
            }
        }
        for r in &c.r {
            if r.shape() != (k, k) {
                return bad("R rows and columns (k)", k, r.nrows().max(r.ncols()));
            }
        }
        for x in &c.x_des {
            if x.len() != n {
                return bad("target length (n)", n, x.len());
            }
        }
        if c.g.len() != nz {
            return bad("G diagonal length (size of z)", nz, c.g.len());
        }
        if c.u.len() != nz {
            return bad("U diagonal length (size of z)", nz, c.u.len());
        }
        if c.g
            .iter()
            .chain(c.u.iter())
            .any(|&x| !(x >= 0.0 && x.is_finite()))
        {
            return Err(C3Error::Setting(
                "G and U entries must be finite and >= 0".into(),
            ));
        }
        for (name, v, len) in [
            ("u_min", &self.options.u_min, k),
            ("u_max", &self.options.u_max, k),
            ("x_min", &self.options.x_min, n),
            ("x_max", &self.options.x_max, n),
        ] {
            if let Some(v) = v {
                if v.len() != len {
                    return bad(name, len, v.len());
                }
            }
        }
        Ok(())
    }

    /// Replaces the LCS (same dimensions and horizon), e.g. after a new linearisation.
    pub fn update_lcs(&mut self, lcs: Lcs) -> Result<(), C3Error> {
        if lcs.dims() != self.lcs.dims() || lcs.horizon() != self.lcs.horizon() {
            return Err(C3Error::Setting(format!(
                "new LCS has dimensions {:?} and horizon {}, expected {:?} and {}",
                lcs.dims(),
                lcs.horizon(),
                self.lcs.dims(),
                self.lcs.horizon()
            )));
        }
        (self.lcs, self.scale) = if self.options.scale_lcs {
            lcs.scaled()
        } else {
            (lcs, 1.0)
        };
        Ok(())
    }

    /// Replaces the targets x_des,0..N.
    pub fn set_target(&mut self, x_des: Vec<DVector<f64>>) -> Result<(), C3Error> {
        let old = std::mem::replace(&mut self.costs.x_des, x_des);
        if let Err(e) = self.check_costs() {
            self.costs.x_des = old;
            return Err(e);
        }
        Ok(())
    }

    /// The (scaled) LCS the solver works on and its λ scale s.
    pub fn lcs(&self) -> (&Lcs, f64) {
        (&self.lcs, self.scale)
    }

    /// The costs.
    pub fn costs(&self) -> &C3Costs {
        &self.costs
    }

    /// The options.
    pub fn options(&self) -> &C3Options {
        &self.options
    }

    /// The last plan.
    pub fn plan(&self) -> &C3Plan {
        &self.plan
    }

    /// Statistics of the last solve.
    pub fn stats(&self) -> &SolveStats {
        &self.stats
    }

    /// Size of one knot's z.
    pub fn z_size(&self) -> usize {
        self.qp.nz
    }

    /// Runs one solve from x0 (c3.md §2.5) and returns the plan. Never leaves a stale plan:
    /// a failure of a sub-problem gives the fallback plan and sets [`SolveStats::failure`].
    pub fn solve(&mut self, x0: &DVector<f64>) -> Result<&C3Plan, C3Error> {
        let (n, m, k) = self.lcs.dims();
        if x0.len() != n || !x0.iter().all(|v| v.is_finite()) {
            return Err(C3Error::Setting(format!(
                "x0 must have {n} finite entries, got {}",
                x0.len()
            )));
        }
        let start = Instant::now();
        self.stats = SolveStats::default();
        if self.options.warm_start && self.solves > 0 {
            self.shift_warm_starts();
        }
        let fallbacks = self.qp.fallbacks;
        let pdas_fallbacks = self.qp.pdas_fallbacks();
        let result = self.admm(x0);
        self.stats.qp_dense_fallbacks = self.qp.fallbacks - fallbacks;
        self.stats.qp_pdas_fallbacks = self.qp.pdas_fallbacks() - pdas_fallbacks;
        match result {
            Ok(()) => {}
            Err(e) => {
                self.stats.failure = Some(e.to_string());
                self.plan = fallback(x0, self.lcs.horizon(), n, m, k, self.qp.nz);
            }
        }
        self.solves += 1;
        self.stats.total_time = start.elapsed().as_secs_f64();
        Ok(&self.plan)
    }

    fn shift_warm_starts(&mut self) {
        let shift = self.options.warm_start_shift;
        self.qp.shift_warm(shift);
        if shift == 0 {
            return;
        }
        let nn = self.projectors.len();
        let old: Vec<Vec<Option<Vec<bool>>>> =
            self.projectors.iter().map(|p| p.modes.clone()).collect();
        for (i, p) in self.projectors.iter_mut().enumerate() {
            p.modes = old[(i + shift).min(nn - 1)].clone();
        }
    }

    fn admm(&mut self, x0: &DVector<f64>) -> Result<(), C3Error> {
        let (n, m, k) = self.lcs.dims();
        let nn = self.lcs.horizon();
        let nz = self.qp.nz;
        let opts = self.options.clone();
        let c3plus = opts.projection == Projection::C3Plus;
        // λ₀ pinned to the LCP solution when H₀ ≡ 0 (c3.md §2.2).
        let k0 = self.lcs.knot(0);
        let lambda0 = if k0.H.iter().all(|&h| h == 0.0) {
            Some(
                k0.solve_lcp(x0, &DVector::zeros(k))
                    .map_err(|e| C3Error::Qp(format!("pinning λ₀: {e}")))?,
            )
        } else {
            None
        };
        let u_prev = if opts.penalize_input_change {
            self.u_prev.clone()
        } else {
            None
        };
        self.qp.setup(
            &self.lcs,
            &self.costs,
            &opts,
            x0,
            lambda0.as_ref(),
            u_prev.as_deref(),
        );
        let mut g = self.costs.g.clone();
        if c3plus {
            // C3+: consensus on λ and η only (c3.md §3.2).
            for j in (0..n).chain(n + m..n + m + k) {
                g[j] = 0.0;
            }
        }
        let mut delta: Vec<DVector<f64>> = (0..nn)
            .map(|_| {
                let mut d = DVector::zeros(nz);
                if opts.delta_x0 {
                    d.rows_mut(0, n).copy_from(x0);
                }
                d
            })
            .collect();
        if c3plus && opts.delta_gap_init {
            for (i, d) in delta.iter_mut().enumerate() {
                let kn = self.lcs.knot(i);
                let gap = &kn.E * x0 + &kn.c;
                for j in 0..m {
                    d[n + m + k + j] = gap[j].max(0.0);
                }
            }
        }
        let mut w: Vec<DVector<f64>> = vec![DVector::zeros(nz); nn];
        let use_g_for_u = self.costs.u.iter().all(|&x| x == 0.0);
        for it in 0..opts.admm_iterations {
            let t: Vec<DVector<f64>> = delta.iter().zip(&w).map(|(d, w)| d - w).collect();
            let t0 = Instant::now();
            let out = self.qp.solve(it, &g, &t)?;
            self.stats.qp_time += t0.elapsed().as_secs_f64();
            let zw: Vec<DVector<f64>> = out.z.iter().zip(&w).map(|(z, w)| z + w).collect();
            let weights = if use_g_for_u {
                g.clone()
            } else {
                self.costs.u.clone()
            };
            let t1 = Instant::now();
            let (proj, nodes) = self.project(it, &zw, &weights)?;
            self.stats.projection_time += t1.elapsed().as_secs_f64();
            self.stats.projection_nodes += nodes;
            delta = proj;
            let mut res: f64 = 0.0;
            for i in 0..nn {
                res = res.max((&out.z[i] - &delta[i]).amax());
                w[i] = (&w[i] + &out.z[i] - &delta[i]) / opts.rho_scale;
            }
            self.stats.consensus_residual = res;
            g *= opts.rho_scale;
            self.stats.admm_iterations += 1;
        }
        let t: Vec<DVector<f64>> = if c3plus {
            delta.clone()
        } else {
            delta.iter().zip(&w).map(|(d, w)| d - w).collect()
        };
        let t0 = Instant::now();
        let fin = self.qp.solve(opts.admm_iterations, &g, &t)?;
        self.stats.qp_time += t0.elapsed().as_secs_f64();
        self.plan = self.assemble(x0, fin, delta, w);
        self.u_prev = Some(self.plan.u.clone());
        Ok(())
    }

    /// Projects every knot; returns δ and the QP relaxations solved.
    fn project(
        &mut self,
        it: usize,
        zw: &[DVector<f64>],
        weights: &DVector<f64>,
    ) -> Result<(Vec<DVector<f64>>, usize), C3Error> {
        let (n, m, k) = self.lcs.dims();
        let proj = self.options.projection;
        if proj == Projection::C3Plus {
            let a: Vec<f64> = weights.rows(n, m).iter().copied().collect();
            let b: Vec<f64> = weights.rows(n + m + k, m).iter().copied().collect();
            return Ok((
                zw.iter()
                    .map(|z| project_c3plus(z, n, m, k, &a, &b))
                    .collect(),
                0,
            ));
        }
        let w: Vec<f64> = weights.iter().copied().collect();
        let knots = self.lcs.knots();
        let warm = self.options.warm_start;
        let one = |(i, p): (usize, &mut KnotProjector)| -> Result<(DVector<f64>, usize), C3Error> {
            match proj {
                Projection::Miqp { big_m } => {
                    if p.modes.len() <= it {
                        p.modes.resize(it + 1, None);
                    }
                    let hint = if warm { p.modes[it].clone() } else { None };
                    let r = p.project_miqp(&knots[i], &w, &zw[i], big_m, hint.as_deref())?;
                    p.modes[it] = Some(r.mode);
                    Ok((r.delta, r.nodes))
                }
                Projection::Qp { alpha } => Ok((p.project_qp(&knots[i], &w, &zw[i], alpha)?, 1)),
                Projection::C3Plus => unreachable!("handled above"),
            }
        };
        let results: Vec<Result<(DVector<f64>, usize), C3Error>> = if self.options.parallel {
            self.projectors
                .par_iter_mut()
                .enumerate()
                .map(one)
                .collect()
        } else {
            self.projectors.iter_mut().enumerate().map(one).collect()
        };
        let mut out = Vec::with_capacity(results.len());
        let mut nodes = 0;
        for r in results {
            let (d, c) = r?;
            out.push(d);
            nodes += c;
        }
        Ok((out, nodes))
    }

    fn assemble(
        &self,
        x0: &DVector<f64>,
        fin: QpOut,
        delta: Vec<DVector<f64>>,
        w: Vec<DVector<f64>>,
    ) -> C3Plan {
        let (n, m, k) = self.lcs.dims();
        let nn = self.lcs.horizon();
        let s = self.scale;
        let mut x: Vec<DVector<f64>> = fin.z.iter().map(|z| z.rows(0, n).into_owned()).collect();
        x.push(fin.x_n.clone());
        let lambda_s: Vec<DVector<f64>> = fin.z.iter().map(|z| z.rows(n, m).into_owned()).collect();
        let u: Vec<DVector<f64>> = fin
            .z
            .iter()
            .map(|z| z.rows(n + m, k).into_owned())
            .collect();
        let mut z = if self.options.end_on_qp_step {
            fin.z.clone()
        } else {
            // c3.md §2.5 step 6: λ, u (and η) from δ, x rolled out from the final QP.
            let mut z = delta.clone();
            z[0].rows_mut(0, n).copy_from(x0);
            for i in 1..nn {
                let xi = if i == 1 { x0.clone() } else { x[i - 1].clone() };
                let next = self.lcs.knot(i - 1).next(&xi, &lambda_s[i - 1], &u[i - 1]);
                z[i].rows_mut(0, n).copy_from(&next);
            }
            z
        };
        for zi in &mut z {
            let mut l = zi.rows_mut(n, m);
            l *= s;
        }
        C3Plan {
            x,
            lambda: lambda_s.iter().map(|l| l * s).collect(),
            u,
            z,
            delta,
            w,
            fallback: false,
        }
    }
}

fn fallback(x0: &DVector<f64>, nn: usize, n: usize, m: usize, k: usize, nz: usize) -> C3Plan {
    let mut zi = DVector::zeros(nz);
    zi.rows_mut(0, n).copy_from(x0);
    C3Plan {
        x: vec![x0.clone(); nn + 1],
        lambda: vec![DVector::zeros(m); nn],
        u: vec![DVector::zeros(k); nn],
        z: vec![zi; nn],
        delta: vec![DVector::zeros(nz); nn],
        w: vec![DVector::zeros(nz); nn],
        fallback: true,
    }
}

fn check_options(o: &C3Options) -> Result<(), C3Error> {
    if o.admm_iterations == 0 {
        return Err(C3Error::Setting("admm_iterations must be >= 1".into()));
    }
    if !(o.rho_scale > 0.0 && o.rho_scale.is_finite()) {
        return Err(C3Error::Setting(format!(
            "rho_scale must be > 0, got {}",
            o.rho_scale
        )));
    }
    match o.projection {
        Projection::Miqp { big_m } if !(big_m > 0.0 && big_m.is_finite()) => {
            Err(C3Error::Setting(format!("big_m must be > 0, got {big_m}")))
        }
        Projection::Qp { alpha } if !(alpha > 0.0 && alpha <= 1.0) => Err(C3Error::Setting(
            format!("qp projection alpha must be in (0, 1], got {alpha}"),
        )),
        _ => Ok(()),
    }
}
