//! Newton's method with an exact line search on the SAP cost, warm started from v⁰.
//!
//! Implements [SAP] §VIII (Newton, exact line search, convergence criteria) as written out in
//! contact-sim.md §3.5–§3.8:
//!
//! ```text
//! ℓ(v) = ½‖v − v*‖²_A + Σᵢ ℓᵢ(Jᵢv),   ∇ℓ = A(v − v*) − Jᵀγ,   H = A + Σᵢ JᵢᵀGᵢJᵢ ≻ 0
//! Δv = −H⁻¹∇ℓ;  α = argmin ℓ(v + αΔv) on (0, α_max];  v ← v + αΔv
//! stop: ‖D∇ℓ‖ ≤ ε_a + ε_r·max(‖DAv‖, ‖DJᵀγ‖), D = diag(A)^(−½)   (optimality, §3.7)
//!    or |Δℓ| < ε_c,a + ε_c,r·|ℓ| with α > ½                         (cost stall, Drake)
//! ```
//!
//! The start point is the lower-cost of v⁰ and v* (§3.8). The factor of H is reused while every
//! constraint keeps its region and a constant Gᵢ (stiction, inactive, bilateral, limit), so a
//! step that stays in those regions costs one factorisation. Each line-search trial costs
//! O(m) once Δvc = JΔv and AΔv are known (§3.6).
//!
//! Never fails: round-off that breaks positive definiteness is met with a diagonal shift of H,
//! then with a scaled gradient step; the iteration limit returns the last (lowest-cost) iterate;
//! non-finite input returns a finite fallback velocity. All of these are reported in
//! [`SapStats::status`].

use nalgebra::DVector;

use super::cone::ConeLaw;
use super::constraint::{Constraint, ConstraintMode, Law, LawEval};
use super::dense;
use super::holonomic::ScalarLaw;
use super::hunt_crossley::HuntCrossleyLaw;
use super::problem::{copy_lower, ConstraintId, Entry, SapProblem};
use super::settings::{DelassusEstimate, SapParameters};
use super::stats::{ConstraintInfo, SapStats, SapStatus, WarmStart};
use super::SapError;

/// The SAP solver with its workspace; reuse one per simulation (contact-sim.md §4: allocate
/// nothing per step). Results of the last solve are read with the accessors.
#[derive(Clone, Debug)]
pub struct SapSolver {
    params: SapParameters,
    nv: usize,
    dt: f64,
    // nv-sized
    v: DVector<f64>,
    dv: DVector<f64>,
    grad: DVector<f64>,
    r: DVector<f64>,
    Ar: DVector<f64>,
    p: DVector<f64>,
    Av_star: DVector<f64>,
    jt_gamma: DVector<f64>,
    inv_sqrt_diag: DVector<f64>,
    scratch: Vec<f64>,
    H: Vec<f64>,
    /// A made fully symmetric from its lower triangle, column-major
    A_sym: Vec<f64>,
    // 3 × nv scratch
    gj: Vec<f64>,
    /// L⁻¹·Jᵀ for the exact Delassus estimate, row-major nv × m
    delassus_x: Vec<f64>,
    // m-sized
    vc: Vec<f64>,
    dvc: Vec<f64>,
    gamma: Vec<f64>,
    force: Vec<f64>,
    // per constraint
    laws: Vec<Law>,
    evals: Vec<LawEval>,
    factored_modes: Vec<ConstraintMode>,
    info: Vec<ConstraintInfo>,
    layout: Vec<(usize, usize)>,
    momentum_cost: f64,
}

impl SapSolver {
    /// A solver for `nv` velocities and about `max_rows` constraint rows (both grow on demand).
    pub fn new(nv: usize, max_rows: usize, params: SapParameters) -> Result<Self, SapError> {
        params.validate()?;
        let mut s = Self {
            params,
            nv: 0,
            dt: 1e-3,
            v: DVector::zeros(0),
            dv: DVector::zeros(0),
            grad: DVector::zeros(0),
            r: DVector::zeros(0),
            Ar: DVector::zeros(0),
            p: DVector::zeros(0),
            Av_star: DVector::zeros(0),
            jt_gamma: DVector::zeros(0),
            inv_sqrt_diag: DVector::zeros(0),
            scratch: Vec::new(),
            H: Vec::new(),
            A_sym: Vec::new(),
            gj: Vec::new(),
            delassus_x: Vec::new(),
            vc: Vec::with_capacity(max_rows),
            dvc: Vec::with_capacity(max_rows),
            gamma: Vec::with_capacity(max_rows),
            force: Vec::with_capacity(max_rows),
            laws: Vec::with_capacity(max_rows),
            evals: Vec::with_capacity(max_rows),
            factored_modes: Vec::with_capacity(max_rows),
            info: Vec::with_capacity(max_rows),
            layout: Vec::with_capacity(max_rows),
            momentum_cost: 0.0,
        };
        s.resize_velocities(nv);
        Ok(s)
    }

    /// The settings.
    pub fn parameters(&self) -> &SapParameters {
        &self.params
    }

    /// Solve one step, warm started from the lower-cost of v⁰ and v* (contact-sim.md §3.8).
    pub fn solve(&mut self, problem: &SapProblem) -> SapStats {
        self.solve_impl(problem, None)
    }

    /// Solve one step starting from `guess` (nv); a guess of the wrong size or with non-finite
    /// entries is ignored and [`SapSolver::solve`]'s warm start used instead.
    pub fn solve_with_guess(&mut self, problem: &SapProblem, guess: &DVector<f64>) -> SapStats {
        let ok = guess.len() == problem.num_velocities() && guess.iter().all(|x| x.is_finite());
        self.solve_impl(problem, if ok { Some(guess) } else { None })
    }

    /// Next-step velocity v (nv) of the last solve.
    pub fn velocity(&self) -> &DVector<f64> {
        &self.v
    }

    /// Stacked impulses γ of all constraints (m, in `add_constraint` order) [N·s].
    pub fn impulses(&self) -> &[f64] {
        &self.gamma
    }

    /// Impulse γᵢ of one constraint in its local frame and row order [N·s]; empty for an unknown
    /// id.
    pub fn impulse(&self, id: ConstraintId) -> &[f64] {
        self.layout
            .get(id.0)
            .map_or(&[], |&(row, k)| &self.gamma[row..row + k])
    }

    /// Force γᵢ/δt of one constraint (mean force over the step) in its local frame \[N\]; empty
    /// for an unknown id.
    pub fn force(&self, id: ConstraintId) -> &[f64] {
        self.layout
            .get(id.0)
            .map_or(&[], |&(row, k)| &self.force[row..row + k])
    }

    /// Generalized constraint impulse Jᵀγ (nv) [N·s]; divide by δt for forces.
    pub fn generalized_impulse(&self) -> &DVector<f64> {
        &self.jt_gamma
    }

    /// Region and regularisation of one constraint.
    pub fn info(&self, id: ConstraintId) -> Option<ConstraintInfo> {
        self.info.get(id.0).copied()
    }

    // ---- set-up ----

    fn resize_velocities(&mut self, nv: usize) {
        if self.nv == nv && self.H.len() == nv * nv {
            return;
        }
        self.nv = nv;
        for x in [
            &mut self.v,
            &mut self.dv,
            &mut self.grad,
            &mut self.r,
            &mut self.Ar,
            &mut self.p,
            &mut self.Av_star,
            &mut self.jt_gamma,
            &mut self.inv_sqrt_diag,
        ] {
            *x = DVector::zeros(nv);
        }
        self.scratch = vec![0.0; nv];
        self.H = vec![0.0; nv * nv];
        self.A_sym = vec![0.0; nv * nv];
        self.gj = vec![0.0; 3 * nv];
    }

    fn resize_constraints(&mut self, problem: &SapProblem) {
        let (m, nc) = (problem.num_rows(), problem.num_constraints());
        for x in [
            &mut self.vc,
            &mut self.dvc,
            &mut self.gamma,
            &mut self.force,
        ] {
            x.clear();
            x.resize(m, 0.0);
        }
        self.laws.clear();
        self.laws.resize(nc, Law::Ignored);
        self.evals.clear();
        self.evals.resize(nc, LawEval::ZERO);
        self.factored_modes.clear();
        self.factored_modes.resize(nc, ConstraintMode::Ignored);
        self.info.clear();
        self.info.resize(nc, ConstraintInfo::IGNORED);
        self.layout.clear();
        self.layout
            .extend(problem.entries.iter().map(|e| (e.row, e.rows)));
    }

    /// Delassus scalars, regularisation and bias of every constraint (contact-sim.md §3.3).
    /// Returns false if A could not be factored (the diagonal estimate is then used).
    fn prepare(&mut self, problem: &SapProblem) -> bool {
        let (nv, dt) = (self.nv, self.dt);
        let A = problem.dynamics_matrix();
        let m = problem.num_rows();
        let mut a_spd = true;
        let mut exact = self.params.delassus == DelassusEstimate::Exact;
        if exact {
            // X = L⁻¹·Jᵀ for all m rows at once (X row-major nv × m), with the problem's factor
            // of A or a fresh one in the H buffer
            let L: &[f64] = match problem.dynamics_factor() {
                Some(L) => L,
                None => {
                    copy_lower(A, &mut self.H);
                    if dense::factor_in_place(&mut self.H, nv).is_ok() {
                        &self.H
                    } else {
                        a_spd = false;
                        exact = false;
                        &[]
                    }
                }
            };
            if exact {
                self.delassus_x.clear();
                self.delassus_x.resize(nv * m, 0.0);
                let X = &mut self.delassus_x;
                for e in &problem.entries {
                    for r in 0..e.rows {
                        for a in 0..e.ncols {
                            let c = problem.cols[e.col_offset + a];
                            X[c * m + e.row + r] = problem.values[e.value_offset + r * e.ncols + a];
                        }
                    }
                }
                dense::solve_lower_rows_in_place(L, nv, X, m);
            }
        }
        let v0 = problem.initial_velocity();
        for (i, e) in problem.entries.iter().enumerate() {
            let k = e.rows;
            // Wᵢ = Jᵢ·A⁻¹·Jᵢᵀ = XᵢᵀXᵢ (exact) or Jᵢ·diag(A)⁻¹·Jᵢᵀ
            let mut W = nalgebra::Matrix3::<f64>::zeros();
            if exact {
                for c in 0..nv {
                    let x = &self.delassus_x[c * m + e.row..c * m + e.row + k];
                    for r in 0..k {
                        for s in 0..=r {
                            W[(r, s)] += x[r] * x[s];
                        }
                    }
                }
                for r in 0..k {
                    for s in 0..r {
                        W[(s, r)] = W[(r, s)];
                    }
                }
            } else {
                for a in 0..e.ncols {
                    let c = problem.cols[e.col_offset + a];
                    let inv = 1.0 / A[(c, c)].max(f64::MIN_POSITIVE);
                    for r in 0..k {
                        for s in 0..k {
                            W[(r, s)] += problem.values[e.value_offset + r * e.ncols + a]
                                * problem.values[e.value_offset + s * e.ncols + a]
                                * inv;
                        }
                    }
                }
            }
            // unused rows/columns of W are zero, so its norm is ‖Wᵢ‖_F
            let w = W.norm() / k as f64;
            if !(w > 0.0 && w.is_finite()) {
                self.laws[i] = Law::Ignored;
                self.info[i] = ConstraintInfo::IGNORED;
                continue;
            }
            let (law, near_rigid, k_eff) = match &e.constraint {
                Constraint::FrictionCone(c) => {
                    let (l, rigid) = ConeLaw::new(c, k - 1, w, dt, self.params.soft_norm_tolerance);
                    let k_eff = 1.0 / (l.r_n() * dt * (dt + c.dissipation_time));
                    (Law::Cone(l), rigid, k_eff)
                }
                Constraint::HuntCrossley(c) => {
                    let vn0 = row_dot(problem, e, k - 1, v0.as_slice());
                    (
                        Law::HuntCrossley(HuntCrossleyLaw::new(c, k - 1, w, dt, vn0)),
                        false,
                        c.stiffness,
                    )
                }
                Constraint::Holonomic(c) => {
                    let (l, rigid) = ScalarLaw::new(
                        c.value,
                        c.stiffness,
                        c.dissipation_time,
                        c.beta,
                        c.bias,
                        w,
                        dt,
                    );
                    let k_eff = 1.0 / (l.r() * dt * (dt + c.dissipation_time));
                    (Law::Bilateral(l), rigid, k_eff)
                }
                Constraint::Limit(c) => {
                    let (l, rigid) = ScalarLaw::new(
                        c.distance,
                        c.stiffness,
                        c.dissipation_time,
                        c.beta,
                        0.0,
                        w,
                        dt,
                    );
                    let k_eff = 1.0 / (l.r() * dt * (dt + c.dissipation_time));
                    (Law::Unilateral(l), rigid, k_eff)
                }
            };
            self.laws[i] = law;
            self.info[i] = ConstraintInfo {
                mode: ConstraintMode::Inactive,
                delassus: w,
                near_rigid,
                effective_stiffness: k_eff,
            };
        }
        a_spd
    }

    // ---- the iteration ----

    fn solve_impl(&mut self, problem: &SapProblem, guess: Option<&DVector<f64>>) -> SapStats {
        self.resize_velocities(problem.num_velocities());
        self.resize_constraints(problem);
        self.dt = problem.time_step();
        let mut stats = SapStats {
            status: SapStatus::Converged,
            converged: false,
            iterations: 0,
            line_search_iterations: 0,
            factorizations: 0,
            hessian_shifts: 0,
            gradient_steps: 0,
            dynamics_matrix_not_spd: false,
            residual: 0.0,
            residual_scale: 0.0,
            cost: 0.0,
            warm_start: WarmStart::FreeMotion,
        };
        if !problem.is_finite() {
            return self.non_finite_fallback(problem, stats);
        }
        let nv = self.nv;
        let A = problem.dynamics_matrix();
        let v_star = problem.free_motion_velocity();

        // scaling D = diag(A)^(−½) and p* = A·v*
        for i in 0..nv {
            self.inv_sqrt_diag[i] = 1.0 / A[(i, i)].max(f64::MIN_POSITIVE).sqrt();
        }
        symmetric_from_lower(A, &mut self.A_sym);
        dense::symv(
            &self.A_sym,
            nv,
            v_star.as_slice(),
            self.Av_star.as_mut_slice(),
        );
        stats.dynamics_matrix_not_spd = !self.prepare(problem);

        // warm start: the lower-cost of v* and v⁰ (§3.8), or the caller's guess
        let mut ell;
        if let Some(g) = guess {
            self.v.copy_from(g);
            ell = self.evaluate(problem);
            stats.warm_start = WarmStart::Guess;
        } else {
            self.v.copy_from(v_star);
            let ell_star = self.evaluate(problem);
            self.v.copy_from(problem.initial_velocity());
            ell = self.evaluate(problem);
            stats.warm_start = WarmStart::InitialVelocity;
            if ell.partial_cmp(&ell_star) != Some(std::cmp::Ordering::Less) {
                self.v.copy_from(v_star);
                ell = self.evaluate(problem);
                stats.warm_start = WarmStart::FreeMotion;
            }
        }

        let mut factor_reusable = false;
        let mut cost_stalled = false;
        loop {
            // gradient and optimality test (§3.7)
            self.grad.copy_from(&self.Ar);
            self.grad -= &self.jt_gamma;
            let (res, scale) = self.residual();
            stats.residual = res;
            stats.residual_scale = scale;
            stats.cost = ell;
            if res <= self.params.abs_tolerance + self.params.rel_tolerance * scale {
                stats.status = SapStatus::Converged;
                break;
            }
            if cost_stalled {
                stats.status = SapStatus::CostStalled;
                break;
            }
            if stats.iterations >= self.params.max_iterations {
                stats.status = SapStatus::MaxIterations;
                break;
            }

            // search direction Δv = −H⁻¹∇ℓ, reusing the factor while H is unchanged (§3.6)
            let same_modes = self
                .evals
                .iter()
                .zip(&self.factored_modes)
                .all(|(e, m)| e.mode == *m);
            let reuse = factor_reusable && same_modes;
            let factor_ok = reuse || {
                let ok = self.factor_hessian(problem, &mut stats);
                factor_reusable = ok && self.evals.iter().all(|e| e.constant_hessian);
                for (m, e) in self.factored_modes.iter_mut().zip(&self.evals) {
                    *m = e.mode;
                }
                ok
            };
            let mut d0 = if factor_ok {
                self.newton_direction()
            } else {
                f64::NAN
            };
            if !is_descent(d0) && reuse {
                // a stale factor: refactor once before giving up on Newton
                factor_reusable = false;
                if self.factor_hessian(problem, &mut stats) {
                    d0 = self.newton_direction();
                }
            }
            if !is_descent(d0) {
                d0 = self.gradient_direction();
                stats.gradient_steps += 1;
                factor_reusable = false;
                if !is_descent(d0) {
                    // ∇ℓ = 0 to round-off but the optimality test failed: nothing left to gain
                    stats.status = SapStatus::NumericalFailure;
                    break;
                }
            }

            // exact line search (§3.6), then the update
            let (alpha, ls_iters) = self.line_search(problem, d0);
            stats.line_search_iterations += ls_iters;
            let ell_prev = ell;
            self.v.axpy(alpha, &self.dv, 1.0);
            ell = self.evaluate(problem);
            stats.iterations += 1;
            if !ell.is_finite() {
                self.v.axpy(-alpha, &self.dv, 1.0);
                ell = self.evaluate(problem);
                stats.cost = ell;
                stats.status = SapStatus::NumericalFailure;
                break;
            }
            let scale = 0.5 * (ell.abs() + ell_prev.abs());
            cost_stalled = (ell_prev - ell).abs()
                < self.params.cost_abs_tolerance + self.params.cost_rel_tolerance * scale
                && alpha > 0.5;
        }
        stats.converged = matches!(stats.status, SapStatus::Converged | SapStatus::CostStalled);
        self.finish();
        stats
    }

    /// Evaluate at the current v: r = v − v*, A·r, every law, γ, Jᵀγ; returns ℓ(v).
    fn evaluate(&mut self, problem: &SapProblem) -> f64 {
        self.r.copy_from(&self.v);
        self.r -= problem.free_motion_velocity();
        dense::symv(
            &self.A_sym,
            self.nv,
            self.r.as_slice(),
            self.Ar.as_mut_slice(),
        );
        self.momentum_cost = 0.5 * self.r.dot(&self.Ar);
        let mut cost = self.momentum_cost;
        self.jt_gamma.fill(0.0);
        for (i, e) in problem.entries.iter().enumerate() {
            let (row, k) = (e.row, e.rows);
            let vc = &mut self.vc[row..row + k];
            jacobian_times(problem, e, self.v.as_slice(), vc);
            let ev = &mut self.evals[i];
            self.laws[i].eval(vc, ev);
            self.gamma[row..row + k].copy_from_slice(&ev.gamma[..k]);
            cost += ev.cost;
            jacobian_transpose_add(problem, e, &ev.gamma[..k], self.jt_gamma.as_mut_slice());
        }
        cost
    }

    /// ‖D·∇ℓ‖ and max(‖D·A·v‖, ‖D·Jᵀγ‖) (contact-sim.md §3.7).
    fn residual(&self) -> (f64, f64) {
        let (mut g2, mut p2, mut j2) = (0.0, 0.0, 0.0);
        for i in 0..self.nv {
            let d = self.inv_sqrt_diag[i];
            g2 += (d * self.grad[i]).powi(2);
            p2 += (d * (self.Ar[i] + self.Av_star[i])).powi(2);
            j2 += (d * self.jt_gamma[i]).powi(2);
        }
        (g2.sqrt(), p2.sqrt().max(j2.sqrt()))
    }

    /// H = A + Σ JᵢᵀGᵢJᵢ (lower triangle) into `self.H` and factor it, shifting the diagonal
    /// if round-off breaks positive definiteness. Returns false if every attempt failed.
    fn factor_hessian(&mut self, problem: &SapProblem, stats: &mut SapStats) -> bool {
        let nv = self.nv;
        let A = problem.dynamics_matrix();
        let max_diag = (0..nv)
            .map(|i| A[(i, i)].abs())
            .fold(f64::MIN_POSITIVE, f64::max);
        let mut shift = 0.0;
        for _ in 0..8 {
            copy_lower(A, &mut self.H);
            for (e, ev) in problem.entries.iter().zip(&self.evals) {
                if ev.hessian.iter().any(|x| *x != 0.0) {
                    add_jtgj(problem, e, &ev.hessian, &mut self.H, nv, &mut self.gj);
                }
            }
            if shift > 0.0 {
                for i in 0..nv {
                    self.H[i + i * nv] += shift;
                }
            }
            stats.factorizations += 1;
            if dense::factor_in_place(&mut self.H, nv).is_ok() {
                return true;
            }
            stats.hessian_shifts += 1;
            shift = if shift == 0.0 {
                1e-12 * max_diag
            } else {
                100.0 * shift
            };
        }
        false
    }

    /// Δv = −H⁻¹∇ℓ with the current factor; returns ℓ′(0) = ∇ℓ·Δv.
    fn newton_direction(&mut self) -> f64 {
        self.dv.copy_from(&self.grad);
        self.dv.neg_mut();
        dense::solve_in_place(&self.H, self.nv, self.dv.as_mut_slice());
        let d0 = self.grad.dot(&self.dv);
        if d0.is_finite() {
            d0
        } else {
            f64::NAN
        }
    }

    /// Δv = −diag(A)⁻¹∇ℓ; returns ℓ′(0).
    fn gradient_direction(&mut self) -> f64 {
        for i in 0..self.nv {
            self.dv[i] = -self.grad[i] * self.inv_sqrt_diag[i] * self.inv_sqrt_diag[i];
        }
        self.grad.dot(&self.dv)
    }

    /// Exact line search: the root of ℓ′(α) on (0, α_max] by Newton's method safeguarded with
    /// bisection (contact-sim.md §3.6). `d0` = ℓ′(0) < 0. Returns α and the trial count.
    fn line_search(&mut self, problem: &SapProblem, d0: f64) -> (f64, usize) {
        // p = A·Δv, Δvc = J·Δv; ℓ_A(α) = ℓ_A(0) + α·a₁ + ½α²·a₂
        dense::symv(
            &self.A_sym,
            self.nv,
            self.dv.as_slice(),
            self.p.as_mut_slice(),
        );
        let a2 = self.dv.dot(&self.p);
        let a1 = self.p.dot(&self.r);
        for e in &problem.entries {
            jacobian_times(
                problem,
                e,
                self.dv.as_slice(),
                &mut self.dvc[e.row..e.row + e.rows],
            );
        }
        // ℓ″(0) from the Gᵢ at the current iterate
        let mut dd0 = a2;
        for (e, ev) in problem.entries.iter().zip(&self.evals) {
            dd0 += quad(&ev.hessian, &self.dvc[e.row..e.row + e.rows]);
        }

        let alpha_max = self.params.line_search_alpha_max;
        let mut iters = 1;
        let (d_max, _) = self.along_line(problem, alpha_max, a1, a2);
        if d_max <= 0.0 {
            return (alpha_max, iters);
        }
        let tol = self.params.line_search_tolerance * d0.abs();
        let (mut lo, mut hi) = (0.0, alpha_max);
        let mut alpha = -d0 / dd0;
        if !(alpha > 0.0 && alpha < alpha_max) {
            alpha = 0.5 * alpha_max;
        }
        let mut dx_old = alpha_max;
        while iters < self.params.line_search_max_iterations {
            let (d, dd) = self.along_line(problem, alpha, a1, a2);
            iters += 1;
            if d.abs() <= tol {
                break;
            }
            if d < 0.0 {
                lo = alpha;
            } else {
                hi = alpha;
            }
            // Newton on ℓ′, with bisection when it leaves the bracket or stalls
            let newton = alpha - d / dd;
            let next = if dd > 0.0
                && newton > lo
                && newton < hi
                && (newton - alpha).abs() < 0.5 * dx_old
            {
                newton
            } else {
                0.5 * (lo + hi)
            };
            dx_old = (next - alpha).abs();
            alpha = next;
            if hi - lo <= 1e-15 * alpha_max {
                break;
            }
        }
        (alpha, iters)
    }

    /// ℓ′(α) and ℓ″(α) along the search direction, O(m) (contact-sim.md §3.6).
    fn along_line(&self, problem: &SapProblem, alpha: f64, a1: f64, a2: f64) -> (f64, f64) {
        let (mut d, mut dd) = (a1 + alpha * a2, a2);
        let mut ev = LawEval::ZERO;
        let mut vc = [0.0; 3];
        for (i, e) in problem.entries.iter().enumerate() {
            if matches!(self.laws[i], Law::Ignored) {
                continue;
            }
            let (row, k) = (e.row, e.rows);
            let dvc = &self.dvc[row..row + k];
            for j in 0..k {
                vc[j] = self.vc[row + j] + alpha * dvc[j];
            }
            self.laws[i].eval(&vc[..k], &mut ev);
            d -= dvc
                .iter()
                .zip(&ev.gamma[..k])
                .map(|(a, b)| a * b)
                .sum::<f64>();
            dd += quad(&ev.hessian, dvc);
        }
        (d, dd)
    }

    /// Forces γ/δt and per-constraint modes from the last evaluation.
    fn finish(&mut self) {
        let inv_dt = 1.0 / self.dt;
        for (f, g) in self.force.iter_mut().zip(&self.gamma) {
            *f = g * inv_dt;
        }
        for (info, ev) in self.info.iter_mut().zip(&self.evals) {
            info.mode = ev.mode;
        }
    }

    fn non_finite_fallback(&mut self, problem: &SapProblem, mut stats: SapStats) -> SapStats {
        let finite = |x: &DVector<f64>| x.iter().all(|a| a.is_finite());
        if finite(problem.free_motion_velocity()) {
            self.v.copy_from(problem.free_motion_velocity());
            stats.warm_start = WarmStart::FreeMotion;
        } else if finite(problem.initial_velocity()) {
            self.v.copy_from(problem.initial_velocity());
            stats.warm_start = WarmStart::InitialVelocity;
        } else {
            self.v.fill(0.0);
        }
        self.gamma.fill(0.0);
        self.jt_gamma.fill(0.0);
        stats.status = SapStatus::NonFiniteInput;
        stats.residual = f64::NAN;
        stats.residual_scale = f64::NAN;
        stats.cost = f64::NAN;
        self.finish();
        stats
    }
}

/// ℓ′(0) < 0, false for NaN.
fn is_descent(d0: f64) -> bool {
    d0 < 0.0
}

// ---- compact-Jacobian kernels ----

/// vc = Jᵢ·x (k entries).
#[inline]
fn jacobian_times(problem: &SapProblem, e: &Entry, x: &[f64], vc: &mut [f64]) {
    let cols = &problem.cols[e.col_offset..e.col_offset + e.ncols];
    for (r, out) in vc.iter_mut().enumerate().take(e.rows) {
        let row = &problem.values[e.value_offset + r * e.ncols..e.value_offset + (r + 1) * e.ncols];
        *out = gather_dot(row, cols, x);
    }
}

/// Row r of Jᵢ times x.
#[inline]
fn row_dot(problem: &SapProblem, e: &Entry, r: usize, x: &[f64]) -> f64 {
    let cols = &problem.cols[e.col_offset..e.col_offset + e.ncols];
    let row = &problem.values[e.value_offset + r * e.ncols..e.value_offset + (r + 1) * e.ncols];
    gather_dot(row, cols, x)
}

/// Σₐ row[a]·x[cols[a]] with four accumulators.
#[inline]
fn gather_dot(row: &[f64], cols: &[usize], x: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (rc, cc) = (row.chunks_exact(4), cols.chunks_exact(4));
    let (rr, cr) = (rc.remainder(), cc.remainder());
    for (r, c) in rc.zip(cc) {
        for l in 0..4 {
            acc[l] += r[l] * x[c[l]];
        }
    }
    let mut s = (acc[0] + acc[2]) + (acc[1] + acc[3]);
    for (r, &c) in rr.iter().zip(cr) {
        s += r * x[c];
    }
    s
}

/// Fill the full symmetric column-major `S` from the lower triangle of A.
fn symmetric_from_lower(A: &nalgebra::DMatrix<f64>, S: &mut [f64]) {
    let n = A.nrows();
    let a = A.as_slice();
    for j in 0..n {
        for i in j..n {
            S[i + j * n] = a[i + j * n];
            S[j + i * n] = a[i + j * n];
        }
    }
}

/// out += Jᵢᵀ·γᵢ.
#[inline]
fn jacobian_transpose_add(problem: &SapProblem, e: &Entry, gamma: &[f64], out: &mut [f64]) {
    if gamma.iter().all(|g| *g == 0.0) {
        return;
    }
    for (r, g) in gamma.iter().enumerate() {
        let row = &problem.values[e.value_offset + r * e.ncols..e.value_offset + (r + 1) * e.ncols];
        for (j, &c) in row
            .iter()
            .zip(&problem.cols[e.col_offset..e.col_offset + e.ncols])
        {
            out[c] += j * g;
        }
    }
}

/// H (lower triangle, column-major) += JᵢᵀGᵢJᵢ over the constraint's non-zero columns.
fn add_jtgj(
    problem: &SapProblem,
    e: &Entry,
    G: &nalgebra::Matrix3<f64>,
    H: &mut [f64],
    nv: usize,
    gj: &mut [f64],
) {
    let (k, n) = (e.rows, e.ncols);
    if n == 0 {
        return;
    }
    let J = &problem.values[e.value_offset..e.value_offset + k * n];
    let cols = &problem.cols[e.col_offset..e.col_offset + n];
    // GJ (k × n, row-major)
    for r in 0..k {
        for a in 0..n {
            let mut s = 0.0;
            for q in 0..k {
                s += G[(r, q)] * J[q * n + a];
            }
            gj[r * n + a] = s;
        }
    }
    // H[cols[b], cols[a]] += Σᵣ J[r][b]·GJ[r][a] for b ≥ a; the columns are sorted, so this is
    // the lower triangle. A contiguous column set (a foot: base and leg) takes slice axpys.
    let contiguous = cols[n - 1] - cols[0] == n - 1;
    for a in 0..n {
        let ca = cols[a];
        let col = &mut H[ca * nv..(ca + 1) * nv];
        for r in 0..k {
            let s = gj[r * n + a];
            if s == 0.0 {
                continue;
            }
            let row = &J[r * n + a..(r + 1) * n];
            if contiguous {
                for (h, j) in col[ca..ca + (n - a)].iter_mut().zip(row) {
                    *h += s * j;
                }
            } else {
                for (&cb, j) in cols[a..].iter().zip(row) {
                    col[cb] += s * j;
                }
            }
        }
    }
}

/// xᵀ·G·x for the top-left k×k block, k = x.len().
#[inline]
fn quad(G: &nalgebra::Matrix3<f64>, x: &[f64]) -> f64 {
    let mut s = 0.0;
    for (i, xi) in x.iter().enumerate() {
        for (j, xj) in x.iter().enumerate() {
            s += xi * G[(i, j)] * xj;
        }
    }
    s
}
