//! `model = "lcs"` tasks: C3 (crate::control::c3) in closed loop with the LCS it plans on as
//! the plant — each step the LCS's own LCP is solved with Lemke (c3.md §1.1,
//! `LCS::Simulate`), so the contact forces are the model's real complementarity physics.
//!
//! Per step: x ← measured state; plan = C3.solve(x) (c3.md §2.5); u = the plan's u at knot 0;
//! (x, λ) ← LCS step. This is the closed loop of the reference's end-to-end test (c3.md §5.2,
//! §5.3 test 4), with the pass criterion checked on the real trajectory (not a pre-zeroed buffer,
//! c3.md §8.7). The summary reports per-solve wall time (p50/p99/max, µs), ADMM iterations,
//! exact-projection nodes, fallbacks, wall-contact use and the final state.

use super::run::INTERRUPT;
use super::TaskError;
use crate::config::{
    BlockWeights, C3Gains, ContactModelName, CostMatrix, LcsTaskConfig, ProjectionName, Rows,
    TerminalCost,
};
use crate::control::c3::contact_geometry::AaBox;
use crate::control::c3::lcs_factory::ContactModel;
use crate::control::c3::tray::TrayModel;
use crate::control::c3::{dare, C3Costs, C3Options, Lcs, LcsKnot, Projection, TrayMpc, C3};
use crate::log::message::{NamedValues, NamedValuesLayout};
use crate::log::recorder::{Recorder, RecorderOptions};
use nalgebra::{DMatrix, DVector, Vector3};
use serde::Serialize;
use std::path::Path;
use std::sync::atomic::Ordering;

fn matrix(rows: &Rows, r: usize, c: usize) -> DMatrix<f64> {
    DMatrix::from_fn(r, c, |i, j| rows[i][j])
}

fn cost(m: &CostMatrix, n: usize) -> DMatrix<f64> {
    match m {
        CostMatrix::Diagonal(v) => DMatrix::from_diagonal(&DVector::from_column_slice(v)),
        CostMatrix::Full(r) => matrix(r, n, n),
    }
}

/// The LCS of a task (its one knot repeated over the horizon).
pub fn build_lcs(cfg: &LcsTaskConfig) -> Result<Lcs, TaskError> {
    let (n, m, k) = cfg.dims();
    let l = &cfg.lcs;
    let knot = LcsKnot {
        A: matrix(&l.A, n, n),
        B: matrix(&l.B, n, k),
        D: matrix(&l.D, n, m),
        d: DVector::from_column_slice(&l.d),
        E: matrix(&l.E, m, n),
        F: matrix(&l.F, m, m),
        H: matrix(&l.H, m, k),
        c: DVector::from_column_slice(&l.c),
    };
    Lcs::time_invariant(knot, cfg.cost.horizon as usize, l.dt)
        .map_err(|e| TaskError::Setup(format!("LCS: {e}")))
}

/// The C3 solver of a task: costs (Q_N from the DARE if asked), weights and options.
pub fn build_c3(cfg: &LcsTaskConfig, lcs: &Lcs) -> Result<C3, TaskError> {
    let (n, m, k) = cfg.dims();
    let nn = cfg.cost.horizon as usize;
    let q = cost(&cfg.cost.Q, n);
    let r = cost(&cfg.cost.R, k);
    let q_n = match &cfg.cost.QN {
        TerminalCost::Keyword(_) => dare(&lcs.knot(0).A, &lcs.knot(0).B, &q, &r)
            .map_err(|e| TaskError::Setup(format!("cost.QN = \"dare\": {e}")))?,
        TerminalCost::Matrix(mat) => cost(mat, n),
    };
    let o = &cfg.c3;
    let projection = match o.projection {
        ProjectionName::Miqp => Projection::Miqp { big_m: o.big_m },
        ProjectionName::C3plus => Projection::C3Plus,
        ProjectionName::Qp => Projection::Qp { alpha: o.qp_alpha },
    };
    let mut g = o.G.clone();
    let mut u = o.U.clone();
    if projection == Projection::C3Plus {
        g.extend(o.G_eta.clone().unwrap_or_else(|| vec![0.0; m]));
        u.extend(o.U_eta.clone().unwrap_or_else(|| vec![0.0; m]));
    }
    let x_des = cfg
        .cost
        .x_des
        .as_ref()
        .map_or_else(|| DVector::zeros(n), |v| DVector::from_column_slice(v));
    let costs = C3Costs::uniform(
        q,
        q_n,
        r,
        DVector::from_vec(g),
        DVector::from_vec(u),
        x_des,
        nn,
    );
    let vec = |v: &Option<Vec<f64>>| v.as_ref().map(|v| DVector::from_column_slice(v));
    let options = C3Options {
        admm_iterations: o.admm_iterations as usize,
        rho_scale: o.rho_scale,
        end_on_qp_step: o.end_on_qp_step,
        delta_x0: o.delta_x0,
        warm_start: o.warm_start,
        warm_start_shift: 1,
        projection,
        parallel: o.parallel,
        penalize_input_change: o.penalize_input_change,
        scale_lcs: o.scale_lcs,
        u_min: vec(&o.u_min),
        u_max: vec(&o.u_max),
        x_min: vec(&o.x_min),
        x_max: vec(&o.x_max),
        ..C3Options::default()
    };
    C3::new(lcs.clone(), costs, options).map_err(|e| TaskError::Setup(format!("C3: {e}")))
}

/// Percentiles of the solve times.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SolveTimes {
    /// Median (µs).
    pub p50_us: f64,
    /// 99th percentile (µs).
    pub p99_us: f64,
    /// Mean (µs).
    pub mean_us: f64,
    /// Largest (µs).
    pub max_us: f64,
    /// Solves per second at the median.
    pub rate_hz_p50: f64,
}

impl SolveTimes {
    fn from(mut t: Vec<f64>) -> Self {
        t.sort_by(f64::total_cmp);
        let pick = |p: f64| {
            if t.is_empty() {
                0.0
            } else {
                t[((p * (t.len() - 1) as f64).round() as usize).min(t.len() - 1)] * 1e6
            }
        };
        let p50 = pick(0.5);
        Self {
            p50_us: p50,
            p99_us: pick(0.99),
            mean_us: t.iter().sum::<f64>() / t.len().max(1) as f64 * 1e6,
            max_us: pick(1.0),
            rate_hz_p50: if p50 > 0.0 { 1e6 / p50 } else { 0.0 },
        }
    }
}

/// What an LCS run did (`summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct LcsSummary {
    /// Task name.
    pub task: String,
    /// `miqp`, `c3plus` or `qp`.
    pub projection: String,
    /// Completed, interrupted or fault (as in `ctl run`).
    pub ending: super::run::Ending,
    /// Steps simulated.
    pub steps: u64,
    /// LCS step (s).
    pub dt: f64,
    /// Simulated time (s).
    pub duration: f64,
    /// Wall time of the loop (s).
    pub wall_time: f64,
    /// C3 solves.
    pub solves: u64,
    /// Per-solve wall time.
    pub solve_time: SolveTimes,
    /// ADMM iterations per solve.
    pub admm_iterations: usize,
    /// Mean QP relaxations per solve of the exact projection (0 for the others).
    pub projection_nodes_mean: f64,
    /// Mean wall time per solve in the QP steps (µs).
    pub qp_step_mean_us: f64,
    /// Mean wall time per solve in the projections (µs).
    pub projection_mean_us: f64,
    /// Solves that returned the fallback plan.
    pub fallbacks: u64,
    /// First fallback's reason.
    pub first_failure: Option<String>,
    /// Steps on which the plant's LCP gave some λ_j > 0 (contact used), per pair.
    pub contact_steps: Vec<u64>,
    /// Largest plant λ per pair.
    pub max_lambda: Vec<f64>,
    /// The initial state.
    pub initial_state: Vec<f64>,
    /// The final state.
    pub final_state: Vec<f64>,
    /// max_j |x_j| at the end.
    pub final_max_abs: f64,
    /// Pass criterion met (if the task has one).
    pub success: Option<bool>,
    /// Step at which the state had been inside the box for `hold_steps` steps.
    pub success_step: Option<u64>,
    /// The run folder, if files were written.
    pub run_dir: Option<String>,
    /// Faults.
    pub faults: Vec<String>,
}

/// Writes the trajectory to an MCAP file (channels `/lcs/state`, `/lcs/input`, `/lcs/lambda`,
/// `/c3/solve`).
struct Log {
    rec: Recorder,
    x: crate::log::recorder::Channel<NamedValues>,
    u: crate::log::recorder::Channel<NamedValues>,
    l: crate::log::recorder::Channel<NamedValues>,
    s: crate::log::recorder::Channel<NamedValues>,
}

impl Log {
    fn create(path: &Path, n: usize, m: usize, k: usize) -> Result<Self, String> {
        let e = |e: crate::log::LogError| e.to_string();
        let names = |p: &str, c: usize| (0..c).map(|i| format!("{p}{i}")).collect::<Vec<_>>();
        let mut rec = Recorder::create(path, RecorderOptions::default()).map_err(e)?;
        let x = rec
            .channel(
                "/lcs/state",
                NamedValuesLayout::new("ctl.LcsState", "LCS state x", &names("x", n)).map_err(e)?,
            )
            .map_err(e)?;
        let u = rec
            .channel(
                "/lcs/input",
                NamedValuesLayout::new("ctl.LcsInput", "applied input u", &names("u", k))
                    .map_err(e)?,
            )
            .map_err(e)?;
        let l = rec
            .channel(
                "/lcs/lambda",
                NamedValuesLayout::new(
                    "ctl.LcsLambda",
                    "plant LCP solution λ",
                    &names("lambda", m),
                )
                .map_err(e)?,
            )
            .map_err(e)?;
        let s = rec
            .channel(
                "/c3/solve",
                NamedValuesLayout::new(
                    "ctl.C3Solve",
                    "C3 solve wall time (µs), ADMM iterations, projection nodes, fallback (0/1)",
                    &["time_us", "admm_iterations", "projection_nodes", "fallback"],
                )
                .map_err(e)?,
            )
            .map_err(e)?;
        Ok(Self { rec, x, u, l, s })
    }
}

/// Runs an LCS task; writes `run.mcap` under `dir` if given.
pub fn simulate_lcs(cfg: &LcsTaskConfig, dir: Option<&Path>) -> Result<LcsSummary, TaskError> {
    let (n, m, k) = cfg.dims();
    let lcs = build_lcs(cfg)?;
    let mut c3 = build_c3(cfg, &lcs)?;
    let mut log = match dir {
        Some(d) => Some(
            Log::create(&d.join("run.mcap"), n, m, k)
                .map_err(|e| TaskError::Setup(format!("run.mcap: {e}")))?,
        ),
        None => None,
    };
    let mut x = DVector::from_column_slice(&cfg.initial.x);
    let mut s = LcsSummary {
        task: cfg.name.clone(),
        projection: c3.options().projection.name().to_string(),
        ending: super::run::Ending::Completed,
        steps: 0,
        dt: lcs.dt(),
        duration: 0.0,
        wall_time: 0.0,
        solves: 0,
        solve_time: SolveTimes::from(Vec::new()),
        admm_iterations: c3.options().admm_iterations,
        projection_nodes_mean: 0.0,
        qp_step_mean_us: 0.0,
        projection_mean_us: 0.0,
        fallbacks: 0,
        first_failure: None,
        contact_steps: vec![0; m],
        max_lambda: vec![0.0; m],
        initial_state: x.iter().copied().collect(),
        final_state: Vec::new(),
        final_max_abs: 0.0,
        success: None,
        success_step: None,
        run_dir: dir.map(|d| d.display().to_string()),
        faults: Vec::new(),
    };
    let mut times = Vec::with_capacity(cfg.steps as usize);
    let mut nodes = 0usize;
    let (mut qp_time, mut proj_time) = (0.0, 0.0);
    let mut inside = 0u32;
    let start = std::time::Instant::now();
    let mut log_error = None;
    for step in 0..u64::from(cfg.steps) {
        if INTERRUPT.load(Ordering::Relaxed) {
            s.ending = super::run::Ending::Interrupted;
            s.faults.push(format!("interrupted at step {step}"));
            break;
        }
        let t = step as f64 * lcs.dt();
        let plan = c3
            .solve(&x)
            .map_err(|e| TaskError::Setup(format!("C3: {e}")))?;
        let u = plan.first_input(n, m, k);
        let fallback = plan.fallback;
        let st = c3.stats();
        times.push(st.total_time);
        nodes += st.projection_nodes;
        qp_time += st.qp_time;
        proj_time += st.projection_time;
        s.solves += 1;
        if fallback {
            s.fallbacks += 1;
            if s.first_failure.is_none() {
                s.first_failure = st.failure.clone();
            }
        }
        let (x_next, lambda) = match lcs.simulate(&x, &u) {
            Ok(r) => r,
            Err(e) => {
                s.ending = super::run::Ending::Fault;
                s.faults.push(format!("plant LCP at step {step}: {e}"));
                break;
            }
        };
        for j in 0..m {
            if lambda[j] > 1e-9 {
                s.contact_steps[j] += 1;
            }
            s.max_lambda[j] = s.max_lambda[j].max(lambda[j]);
        }
        if let Some(l) = log.as_mut() {
            let row = [
                st.total_time * 1e6,
                st.admm_iterations as f64,
                st.projection_nodes as f64,
                f64::from(u8::from(fallback)),
            ];
            let r = l
                .rec
                .write(&l.x, t, x.as_slice())
                .and_then(|_| l.rec.write(&l.u, t, u.as_slice()))
                .and_then(|_| l.rec.write(&l.l, t, lambda.as_slice()))
                .and_then(|_| l.rec.write(&l.s, t, &row));
            if let Err(e) = r {
                log_error.get_or_insert(e.to_string());
            }
        }
        x = x_next;
        s.steps = step + 1;
        if !x.iter().all(|v| v.is_finite()) {
            s.ending = super::run::Ending::Fault;
            s.faults
                .push(format!("non-finite state at step {}", step + 1));
            break;
        }
        if let Some(crit) = &cfg.success {
            if x.amax() <= crit.state_box {
                inside += 1;
                if inside >= crit.hold_steps && s.success_step.is_none() {
                    s.success_step = Some(step + 1);
                }
            } else {
                inside = 0;
            }
        }
    }
    s.wall_time = start.elapsed().as_secs_f64();
    s.duration = s.steps as f64 * lcs.dt();
    s.solve_time = SolveTimes::from(times);
    s.projection_nodes_mean = nodes as f64 / s.solves.max(1) as f64;
    s.qp_step_mean_us = qp_time / s.solves.max(1) as f64 * 1e6;
    s.projection_mean_us = proj_time / s.solves.max(1) as f64 * 1e6;
    s.final_state = x.iter().copied().collect();
    s.final_max_abs = x.amax();
    if cfg.success.is_some() {
        s.success = Some(s.success_step.is_some() && s.ending == super::run::Ending::Completed);
    }
    if let Some(l) = log {
        if let Err(e) = l.rec.finish() {
            log_error.get_or_insert(e.to_string());
        }
    }
    if let Some(e) = log_error {
        s.faults.push(format!("log error: {e}"));
    }
    Ok(s)
}

/// The tray MPC model of a gains file's `[c3.model]` (Diss. §5.4.1) with the friction of
/// `c3.mu` (`tray_ee`, `tray_supports`, `tray_wall`).
pub fn tray_model(g: &C3Gains) -> Result<TrayModel, TaskError> {
    let m = g
        .model
        .as_ref()
        .ok_or_else(|| TaskError::Setup("gains [c3] has no [c3.model] section".into()))?;
    let v3 = |p: &[f64; 3]| Vector3::new(p[0], p[1], p[2]);
    let (mass, r, l) = (m.tray_mass, m.tray_radius, m.tray_length);
    let uniform = Vector3::new(
        mass * (3.0 * r * r + l * l) / 12.0,
        mass * (3.0 * r * r + l * l) / 12.0,
        mass * r * r / 2.0,
    );
    let mu = |k: &str| g.mu.get(k).copied().unwrap_or(0.0);
    let model = TrayModel {
        ee_mass: m.ee_mass,
        tray_mass: mass,
        tray_inertia: m.tray_inertia.as_ref().map_or(uniform, v3),
        tray_radius: r,
        tray_half_length: l / 2.0,
        ee_points: m.ee_points.iter().map(v3).collect(),
        support_points: m.support_points.iter().map(v3).collect(),
        point_radius: m.point_radius,
        wall: m.wall.as_ref().map(|w| AaBox {
            center: v3(&w.center),
            half: v3(&w.size) / 2.0,
        }),
        mu_ee: mu("tray_ee"),
        mu_supports: mu("tray_supports"),
        mu_wall: mu("tray_wall"),
        friction_directions: m.friction_directions as usize,
        contact_model: match m.contact_model {
            ContactModelName::Anitescu => ContactModel::Anitescu,
            ContactModelName::StewartTrinkle => ContactModel::StewartTrinkle,
        },
        gravity: m.gravity,
        contact_cutoff: m.contact_cutoff,
    };
    model
        .check()
        .map_err(|e| TaskError::Setup(format!("[c3.model]: {e}")))?;
    Ok(model)
}

/// The costs of Diss. Tables 5.3/5.4 for `m` complementarity pairs: Q = blkdiag(Q_q, Q_v) at
/// every knot 0..N (Q_f = Q), R, G = blkdiag(w_Gx I, w_Gv I, w_Gλ I, w_Gu I) and U likewise
/// (w_Gv the velocity weight `v`, default w_Gx; C3+ adds the η block, weight `eta`, default the
/// λ weight), targets `x_des`.
pub fn tray_costs(g: &C3Gains, projection: Projection, m: usize, x_des: DVector<f64>) -> C3Costs {
    let qd: Vec<f64> = g
        .q_q
        .effective()
        .into_iter()
        .chain(g.q_v.effective())
        .collect();
    let (nq, nv) = (g.q_q.diag.len(), g.q_v.diag.len());
    let k = g.r.diag.len();
    let q = DMatrix::from_diagonal(&DVector::from_vec(qd));
    let r = DMatrix::from_diagonal(&DVector::from_vec(g.r.effective()));
    let blocks = |w: &BlockWeights| {
        let mut d: Vec<f64> = std::iter::repeat_n(w.x, nq)
            .chain(std::iter::repeat_n(w.v.unwrap_or(w.x), nv))
            .chain(std::iter::repeat_n(w.lambda, m))
            .chain(std::iter::repeat_n(w.u, k))
            .collect();
        if projection == Projection::C3Plus {
            d.extend(std::iter::repeat_n(w.eta.unwrap_or(w.lambda), m));
        }
        DVector::from_vec(d)
    };
    C3Costs::uniform(
        q.clone(),
        q,
        r,
        blocks(&g.w_g),
        blocks(&g.w_u),
        x_des,
        g.n as usize,
    )
}

/// The C3 options of a tray gains file: ρ, ADMM iterations, input bounds (all knots), the
/// end-effector workspace (knots 1..N−1), `end_on_qp_step`; the rest the reference defaults.
pub fn tray_options(g: &C3Gains, projection: Projection) -> C3Options {
    let n = g.q_q.diag.len() + g.q_v.diag.len();
    let (x_min, x_max) = match &g.workspace {
        Some(ws) => {
            let mut lo = DVector::from_element(n, f64::NEG_INFINITY);
            let mut hi = DVector::from_element(n, f64::INFINITY);
            for i in 0..3 {
                lo[i] = ws.ee_min[i];
                hi[i] = ws.ee_max[i];
            }
            (Some(lo), Some(hi))
        }
        None => (None, None),
    };
    C3Options {
        admm_iterations: g.admm_iterations as usize,
        rho_scale: g.rho,
        end_on_qp_step: g.end_on_qp_step,
        lambda_nonnegative: g.lambda_nonnegative,
        delta_gap_init: g.delta_gap_init,
        penalize_input_change: g.penalize_input_change,
        projection,
        u_min: Some(DVector::from_column_slice(&g.u_min)),
        u_max: Some(DVector::from_column_slice(&g.u_max)),
        x_min,
        x_max,
        ..C3Options::default()
    }
}

/// The tray MPC of a gains file with the given projection and target.
pub fn tray_mpc(
    g: &C3Gains,
    projection: Projection,
    x_des: DVector<f64>,
) -> Result<TrayMpc, TaskError> {
    tray_mpc_shifted(g, projection, x_des, None)
}

/// [`tray_mpc`] with the warm starts shifted by `warm_start_shift` knots between solves
/// (`None`: the reference default).
pub fn tray_mpc_shifted(
    g: &C3Gains,
    projection: Projection,
    x_des: DVector<f64>,
    warm_start_shift: Option<usize>,
) -> Result<TrayMpc, TaskError> {
    let model = tray_model(g)?;
    let (costs, options) = tray_solver(g, projection, &model, &x_des, warm_start_shift);
    TrayMpc::new(
        model,
        g.n as usize,
        g.dt,
        costs,
        options,
        x_des,
        g.orientation_gain,
    )
    .map_err(|e| TaskError::Setup(format!("tray C3: {e}")))
}

/// The costs ([`tray_costs`]) and options ([`tray_options`]) of one tray C3 solver for `model`,
/// with the warm starts shifted by `warm_start_shift` knots (`None`: the reference default).
pub fn tray_solver(
    g: &C3Gains,
    projection: Projection,
    model: &TrayModel,
    x_des: &DVector<f64>,
    warm_start_shift: Option<usize>,
) -> (C3Costs, C3Options) {
    let costs = tray_costs(g, projection, model.num_lambda(), x_des.clone());
    let mut options = tray_options(g, projection);
    if let Some(shift) = warm_start_shift {
        options.warm_start_shift = shift;
    }
    (costs, options)
}
