//! `ctl inspect tray-plan GAINS.toml --x0 .. --target ..`: one open-loop C3 plan of the tray
//! MPC (Diss. §5.4–5.5) from a gains file with a `[c3.model]` section — the LCS linearised at
//! x0, the Table 5.3/5.4 costs, the 5.7.6 target handling — printed as JSON: per knot the
//! time and the plan's state, input and total normal force per contact (the plan C3 returns,
//! z_sol: with `end_on_qp_step = false` u and λ come from the last projection, so λ is
//! complementary), the final QP's values (`*_qp`: λ there is not constrained to be ≥ 0 and is
//! consistent with the rest only as far as the ADMM has converged), and the solve statistics. States are
//! given by the names of `[c3.lcs]` on top of the zero state with an identity tray quaternion
//! (`ee_x=0.55,ee_z=0.45,tray_x=0.7,tray_z=0.49`) or as all 19 values. With `--problem` the
//! instance itself is printed too (the unscaled LCS at x0, which the MPC repeats over the
//! horizon, the costs, bounds and ADMM options), so that an independent implementation can
//! solve it: `tools/c3_osqp_check.py` does, with OSQP as the reference does (c3.md §2.2).
//! With `--repeat N` the MPC solves N times from x0, each solve warm-started from the one before
//! (unshifted, as the closed loop's 25 ms between solves against 75 ms knots) and its input
//! change penalised against it: the plan the closed loop settles on at a state it does not
//! leave (`repeat` and the last solve are printed).
//!
//! `--from-log RUN.mcap --at T` takes x0 and the target from a run's log instead: the first
//! plan on `/c3/plan` that started at or after T (knot 0 is the solve's x₀, after eq. 5.12's
//! prediction; `target_state` its x_des). `--x0` / `--target` then change single coordinates
//! of those. The plan is solved again cold (or `--repeat`ed), not warm-started as in the run,
//! so it can differ from the logged one; `logged` in the output has the logged plan's solve
//! time, target and consensus residual for comparison.

use super::inspect::parse_vec;
use crate::config;
use crate::control::c3::tray::NX;
use crate::control::c3::{Lcs, Projection, C3};
use crate::log::read_messages;
use crate::task::c3::tray_mpc_shifted;
use crate::task::logging::PLAN_TOPIC;
use crate::task::tray::PlanRecord;
use nalgebra::{DMatrix, DVector};
use serde::Deserialize;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The arguments of `ctl inspect tray-plan`.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// The gains TOML (e.g. gains/tray_c3.toml).
    pub gains: PathBuf,
    /// Initial state: `name=value,..` over [c3.lcs] names on the zero state with an
    /// identity tray quaternion, or all 19 values. With --from-log: changes to the logged
    /// state.
    #[arg(long, allow_hyphen_values = true)]
    pub x0: Option<String>,
    /// Target state, the same forms (with --from-log: changes to the logged target).
    #[arg(long, allow_hyphen_values = true)]
    pub target: Option<String>,
    /// A run's log (`run.mcap`, or its run folder): solve again from the x0 and toward the
    /// target of the first plan on /c3/plan that started at or after --at.
    #[arg(long)]
    pub from_log: Option<PathBuf>,
    /// Simulated time (s) for --from-log.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub at: f64,
    /// Projection: c3plus, qp or miqp.
    #[arg(long, default_value = "c3plus")]
    pub projection: String,
    /// Also print the problem itself (`problem`: the unscaled LCS at x0, the costs, bounds
    /// and ADMM options) and each knot's QP λ, so another C3 implementation can solve the
    /// same instance (tools/c3_osqp_check.py).
    #[arg(long)]
    pub problem: bool,
    /// Solve N times from x0, each warm-started from the one before and its input change
    /// penalised against it (the plan the closed loop settles on at a standstill); prints
    /// the last.
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
}

/// The first plan in the log at `path` (a run folder means its `run.mcap`) that started at or
/// after `at`, with its x0 (knot 0's state) and target state.
fn logged_plan(path: &Path, at: f64) -> Result<(DVector<f64>, DVector<f64>, PlanRecord), String> {
    let file = if path.is_dir() {
        path.join("run.mcap")
    } else {
        path.to_path_buf()
    };
    let msgs = read_messages(&file, PLAN_TOPIC).map_err(|e| e.to_string())?;
    if msgs.is_empty() {
        return Err(format!("{}: no plans on {PLAN_TOPIC}", file.display()));
    }
    let started = |m: &serde_json::Value| m["solve_started"].as_f64();
    let Some(m) = msgs
        .iter()
        .map(|m| &m.value)
        .find(|v| started(v).is_some_and(|s| s >= at))
    else {
        let last = msgs
            .iter()
            .filter_map(|m| started(&m.value))
            .fold(f64::NAN, f64::max);
        return Err(format!(
            "{}: no plan started at or after {at} s (the last started at {last} s)",
            file.display()
        ));
    };
    let bad = |what: &str| format!("{}: plan at {:?} s: {what}", file.display(), started(m));
    let plan = PlanRecord::deserialize(m).map_err(|e| bad(&e.to_string()))?;
    let Some(k0) = plan.knots.first() else {
        return Err(bad("no knots"));
    };
    let x = k0.state();
    if plan.target_state.is_empty() {
        return Err(bad(
            "no target_state (a log of an older ctl): give the whole --target instead",
        ));
    }
    if plan.target_state.len() != NX {
        return Err(bad(&format!(
            "target_state has {} values, the tray LCS {NX}",
            plan.target_state.len()
        )));
    }
    let target = DVector::from_column_slice(&plan.target_state);
    Ok((x, target, plan))
}

/// Runs `ctl inspect tray-plan`.
pub(super) fn run(args: &PlanArgs) -> ExitCode {
    let (gains, projection, problem, repeat) = (
        &args.gains,
        args.projection.as_str(),
        args.problem,
        args.repeat,
    );
    let g = match config::load_gains(gains) {
        Ok(g) => g,
        Err(e) => {
            eprint!("{}", config::render_all(&e));
            return ExitCode::from(2);
        }
    };
    let Some(c3g) = g.c3 else {
        eprintln!("error: {} has no [c3] section", gains.display());
        return ExitCode::from(2);
    };
    let projection = match projection {
        "c3plus" => Projection::C3Plus,
        "qp" => Projection::Qp { alpha: 0.01 },
        "miqp" => Projection::Miqp { big_m: 1000.0 },
        other => {
            eprintln!("error: --projection `{other}`: expected c3plus, qp or miqp");
            return ExitCode::from(2);
        }
    };
    let names: Vec<String> = c3g
        .lcs
        .positions
        .iter()
        .chain(&c3g.lcs.velocities)
        .cloned()
        .collect();
    if names.len() != NX {
        eprintln!(
            "error: [c3.lcs] names {} coordinates, the tray LCS has {NX}",
            names.len()
        );
        return ExitCode::from(2);
    }
    let mut base = DVector::zeros(NX);
    base[3] = 1.0;
    let (mut x, mut xd) = (base.clone(), base);
    let mut logged = None;
    if let Some(path) = &args.from_log {
        match logged_plan(path, args.at) {
            Ok((x_log, xd_log, plan)) => {
                (x, xd) = (x_log, xd_log);
                logged = Some(json!({
                    "path": path.display().to_string(),
                    "solve_started": plan.solve_started,
                    "target": plan.target,
                    "consensus_residual": plan.consensus_residual,
                }));
            }
            Err(e) => {
                eprintln!("error: --from-log: {e}");
                return ExitCode::from(2);
            }
        }
    }
    for (what, text, v) in [
        ("--x0", &args.x0, &mut x),
        ("--target", &args.target, &mut xd),
    ] {
        let Some(text) = text else {
            if logged.is_none() {
                eprintln!("error: {what} is needed (or --from-log)");
                return ExitCode::from(2);
            }
            continue;
        };
        if let Err(e) = parse_vec(text, &names, v) {
            eprintln!("error: {what}: {e}");
            return ExitCode::from(2);
        }
    }
    let x_des_given = xd.clone();
    if repeat == 0 {
        eprintln!("error: --repeat 0: at least one solve");
        return ExitCode::from(2);
    }
    let shift = (repeat > 1).then_some(0);
    let mut mpc = match tray_mpc_shifted(&c3g, projection, xd, shift) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    for _ in 1..repeat {
        if let Err(e) = mpc.solve(&x) {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    }
    let plan = match mpc.solve(&x) {
        Ok(p) => p.clone(),
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let model = mpc.model();
    let m = model.num_lambda();
    let normal = |l: &DVector<f64>| model.normal_forces(l.as_slice());
    let knots: Vec<_> = (0..plan.z.len())
        .map(|i| {
            let z = &plan.z[i];
            let mut k = json!({
                "t": i as f64 * c3g.dt,
                "x": z.rows(0, NX).as_slice(),
                "u": z.rows(NX + m, 3).as_slice(),
                "normal_force": normal(&z.rows(NX, m).into_owned()),
                "x_qp": plan.x[i].as_slice(),
                "u_qp": plan.u[i].as_slice(),
                "normal_force_qp": normal(&plan.lambda[i]),
            });
            if problem {
                k["lambda_qp"] = json!(plan.lambda[i].as_slice());
            }
            k
        })
        .collect();
    let s = mpc.c3().stats();
    let mut out = json!({
        "gains": gains.display().to_string(),
        "projection": projection.name(),
        "state_names": names,
        "horizon": c3g.n,
        "dt": c3g.dt,
        "repeat": repeat,
        "contacts": model.num_contacts(),
        "contact_names": model.contact_names(),
        "x_final": plan.x.last().map(|x| x.as_slice().to_vec()),
        "knots": knots,
        "fallback": plan.fallback,
        "solve_time_us": s.total_time * 1e6,
        "qp_time_us": s.qp_time * 1e6,
        "projection_time_us": s.projection_time * 1e6,
        "projection_nodes": s.projection_nodes,
        "consensus_residual": s.consensus_residual,
        "x0": x.as_slice(),
        "target_state": x_des_given.as_slice(),
    });
    if let Some(l) = logged {
        out["logged"] = l;
    }
    if problem {
        // The solver keeps the scaled LCS; the instance is written unscaled (the checker
        // scales it itself), so the LCS at x0 is built once more here.
        match mpc.lcs_at(&x) {
            Ok(lcs0) => out["problem"] = problem_json(&lcs0, mpc.c3(), &x),
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(2);
            }
        }
    }
    println!("{}", serde_json::to_string_pretty(&out).expect("json"));
    if plan.fallback {
        eprintln!(
            "warning: the solve failed ({:?}); the plan is the fallback",
            s.failure
        );
        return ExitCode::from(1);
    }
    ExitCode::SUCCESS
}

/// The instance of one solve: knot 0 of the unscaled LCS (the MPC repeats it over the
/// horizon), x0, the costs (diagonals; Q_N = Q), the bounds (null = none) and the options.
fn problem_json(lcs: &Lcs, c3: &C3, x0: &DVector<f64>) -> serde_json::Value {
    let rows = |a: &DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..a.nrows())
            .map(|r| a.row(r).iter().copied().collect())
            .collect()
    };
    let diag = |a: &DMatrix<f64>| -> Vec<f64> { a.diagonal().iter().copied().collect() };
    let bound = |b: &Option<DVector<f64>>| -> Option<Vec<Option<f64>>> {
        b.as_ref()
            .map(|v| v.iter().map(|x| x.is_finite().then_some(*x)).collect())
    };
    let k = lcs.knot(0);
    let (costs, o) = (c3.costs(), c3.options());
    json!({
        "horizon": lcs.horizon(),
        "A": rows(&k.A), "B": rows(&k.B), "D": rows(&k.D), "d": k.d.as_slice(),
        "E": rows(&k.E), "F": rows(&k.F), "H": rows(&k.H), "c": k.c.as_slice(),
        "x0": x0.as_slice(),
        "x_des": costs.x_des[0].as_slice(),
        "q": diag(&costs.q[0]),
        "r": diag(&costs.r[0]),
        "g": costs.g.as_slice(),
        "u": costs.u.as_slice(),
        "u_min": bound(&o.u_min), "u_max": bound(&o.u_max),
        "x_min": bound(&o.x_min), "x_max": bound(&o.x_max),
        "rho_scale": o.rho_scale,
        "admm_iterations": o.admm_iterations,
        "end_on_qp_step": o.end_on_qp_step,
        "scale_lcs": o.scale_lcs,
        "delta_gap_init": o.delta_gap_init,
        "scale": c3.lcs().1,
        "projection": o.projection.name(),
    })
}
