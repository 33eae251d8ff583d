//! `ctl inspect model ROBOT.toml`: the model's sizes, coordinate names, M, C, gravity, centre of
//! mass and every named frame's pose and Jacobian at a given state, as text or JSON, to
//! cross-check against another library (mind conventions: q = [qw qx qy qz x y z ...],
//! v = [ω_W, v_W, ...], Jacobian rows [angular; linear], world-aligned).

use crate::config;
use crate::model::{self, Data};
use crate::task::build_model;
use nalgebra::{DMatrix, DVector};
use serde_json::json;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

/// `ctl inspect` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum InspectCommand {
    /// Rigid-body quantities of a robot file at a state.
    Model {
        /// The robot TOML.
        robot: PathBuf,
        /// Positions: all nq values in model order (`0.1,0.2,..`), or `name=value,..` on top of
        /// the neutral configuration (or of `--pose`).
        #[arg(long, allow_hyphen_values = true)]
        q: Option<String>,
        /// Velocities, the same two forms (`<joint>dot=value`, `base_wx=..`).
        #[arg(long, allow_hyphen_values = true)]
        v: Option<String>,
        /// Start from a named pose of the robot file.
        #[arg(long)]
        pose: Option<String>,
        /// Machine-readable output.
        #[arg(long)]
        json: bool,
    },
    /// The OSC quadratic program of a task's first control tick (at its initial state), as JSON:
    /// `minimize ½ xᵀPx + qᵀx s.t. A_eq x = b_eq, l ≤ A_in x ≤ u` (dense; ±inf written as ±1e30),
    /// so the same instance can be timed with other solvers.
    OscQp {
        /// The task TOML (with `[controller] kind = "osc"`).
        task: PathBuf,
        /// Kept for symmetry with `model`; the output is always JSON.
        #[arg(long)]
        json: bool,
    },
    /// One open-loop C3 plan of the tray MPC (gains with `[c3.model]`, Diss. §5.4–5.5) as JSON.
    TrayPlan(super::tray_plan::PlanArgs),
}

pub(super) fn parse_vec(
    text: &str,
    names: &[String],
    base: &mut DVector<f64>,
) -> Result<(), String> {
    if text.contains('=') {
        for item in text.split(',').filter(|s| !s.trim().is_empty()) {
            let (k, val) = item
                .split_once('=')
                .ok_or_else(|| format!("`{item}` is not name=value"))?;
            let k = k.trim();
            let i = names
                .iter()
                .position(|n| n == k)
                .ok_or_else(|| format!("unknown coordinate `{k}` (known: {})", names.join(", ")))?;
            base[i] = val
                .trim()
                .parse::<f64>()
                .map_err(|e| format!("`{val}`: {e}"))?;
        }
    } else {
        let vals: Result<Vec<f64>, _> = text.split(',').map(|s| s.trim().parse::<f64>()).collect();
        let vals = vals.map_err(|e| format!("`{text}`: {e}"))?;
        if vals.len() != names.len() {
            return Err(format!(
                "{} values given, the model has {}",
                vals.len(),
                names.len()
            ));
        }
        base.copy_from_slice(&vals);
    }
    Ok(())
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|r| m.row(r).iter().copied().collect())
        .collect()
}

/// Runs `ctl inspect`.
pub fn run(cmd: InspectCommand) -> ExitCode {
    let (robot, q, v, pose, json) = match cmd {
        InspectCommand::Model {
            robot,
            q,
            v,
            pose,
            json,
        } => (robot, q, v, pose, json),
        InspectCommand::OscQp { task, .. } => return osc_qp(&task),
        InspectCommand::TrayPlan(args) => return super::tray_plan::run(&args),
    };
    let cfg = match config::load_robot(&robot) {
        Ok(c) => c,
        Err(e) => {
            eprint!("{}", config::render_all(&e));
            return ExitCode::from(2);
        }
    };
    let m = match build_model(&cfg) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let mut qv = m.neutral();
    if let Some(p) = pose {
        let Some(vals) = cfg.pose(&p) else {
            eprintln!("error: {} has no pose `{p}`", robot.display());
            return ExitCode::from(2);
        };
        for (k, x) in vals {
            if let Ok(i) = m.q_index(&k) {
                qv[i] = x;
            }
        }
    }
    let mut vv = DVector::zeros(m.nv);
    if let Some(text) = q {
        if let Err(e) = parse_vec(&text, &m.q_names, &mut qv) {
            eprintln!("error: --q: {e}");
            return ExitCode::from(2);
        }
    }
    if let Some(text) = v {
        if let Err(e) = parse_vec(&text, &m.v_names, &mut vv) {
            eprintln!("error: --v: {e}");
            return ExitCode::from(2);
        }
    }
    model::integrate::normalize(&m, &mut qv);
    let mut d = Data::new(&m);
    let mass = model::crba::crba(&m, &mut d, &qv).clone();
    let c = model::rnea::bias(&m, &mut d, &qv, &vv).clone();
    let g = model::rnea::gravity(&m, &mut d, &qv).clone();
    model::kinematics::forward_velocity(&m, &mut d, &qv, &vv);
    let com = model::com::com(&m, &d);
    let mut jac = DMatrix::zeros(6, m.nv);
    let mut frames = Vec::new();
    for (fid, f) in m.frames.iter().enumerate() {
        let x = model::jacobian::frame_pose(&m, &d, fid);
        model::jacobian::frame(&m, &d, fid, &mut jac, 0);
        let r = x.rotation.to_rotation_matrix().into_inner();
        frames.push(json!({
            "name": f.name,
            "position": x.translation.vector.as_slice(),
            "rotation": (0..3).map(|i| r.row(i).iter().copied().collect::<Vec<_>>()).collect::<Vec<_>>(),
            "jacobian": rows(&jac),
        }));
    }
    if json {
        let out = json!({
            "robot": cfg.name, "nq": m.nq, "nv": m.nv, "total_mass": m.total_mass(),
            "q_names": m.q_names, "v_names": m.v_names,
            "q": qv.as_slice(), "v": vv.as_slice(),
            "mass_matrix": rows(&mass), "bias": c.as_slice(), "gravity": g.as_slice(),
            "com": com.as_slice(), "frames": frames,
            "conventions": "q = [qw qx qy qz x y z, joints]; v = [world angular, world linear, joints]; jacobian rows [angular; linear], world-aligned, at the frame origin; bias = C(q, v) with gravity",
        });
        return emit(&(serde_json::to_string_pretty(&out).unwrap_or_default() + "\n"));
    }
    let mut out = String::new();
    let _ = writeln!(
        out,
        "robot {} ({}): nq = {}, nv = {}, mass {:.4} kg",
        cfg.name,
        robot.display(),
        m.nq,
        m.nv,
        m.total_mass()
    );
    let _ = writeln!(
        out,
        "q: {}",
        m.q_names
            .iter()
            .zip(qv.iter())
            .map(|(n, x)| format!("{n}={x:.6}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    let _ = writeln!(
        out,
        "v: {}",
        m.v_names
            .iter()
            .zip(vv.iter())
            .map(|(n, x)| format!("{n}={x:.6}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    let _ = writeln!(
        out,
        "centre of mass: [{:.6}, {:.6}, {:.6}]",
        com.x, com.y, com.z
    );
    let _ = writeln!(
        out,
        "mass matrix M (reflected inertia included):\n{mass:.6}"
    );
    let _ = writeln!(out, "bias C(q, v) (gravity included): {:.6}", c.transpose());
    let _ = writeln!(out, "gravity g(q): {:.6}", g.transpose());
    for (fid, f) in m.frames.iter().enumerate() {
        let x = model::jacobian::frame_pose(&m, &d, fid);
        let p = x.translation.vector;
        let _ =
            writeln!(out,
            "frame {}: position [{:.6}, {:.6}, {:.6}] rotation (wxyz) [{:.6}, {:.6}, {:.6}, {:.6}]",
            f.name, p.x, p.y, p.z, x.rotation.w, x.rotation.i, x.rotation.j, x.rotation.k
        );
        model::jacobian::frame(&m, &d, fid, &mut jac, 0);
        let _ = writeln!(out, "  jacobian [angular; linear]:\n{jac:.6}");
    }
    emit(&out)
}

/// Writes `text` to stdout; a closed pipe (`| head`) is not an error.
fn emit(text: &str) -> ExitCode {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: writing output: {e}");
            ExitCode::from(2)
        }
    }
}

fn osc_qp(path: &std::path::Path) -> ExitCode {
    use crate::plant::Plant;
    use crate::task::controller::Controller;
    let task = match config::load_task(path, &[]) {
        Ok(t) => t,
        Err(e) => {
            eprint!("{}", config::render_all(&e));
            return ExitCode::from(2);
        }
    };
    let built = (|| -> Result<serde_json::Value, crate::task::TaskError> {
        let m = crate::task::build_sim_model(&task)?;
        let (q0, v0) = crate::task::initial_state(&task, &m)?;
        let world = crate::task::build_world(&task, m)?;
        let acts: Vec<String> = task
            .robot
            .actuators
            .iter()
            .map(|a| a.name.clone())
            .collect();
        let mut c =
            crate::task::osc::build(&task, &world.model.q_names, &world.model.v_names, &acts)?;
        let sim = crate::sim::Simulator::new(world, q0, v0)
            .map_err(|e| crate::task::TaskError::Setup(e.to_string()))?;
        c.tick(&sim.observe());
        let qp = &c.osc().qp;
        let fin = |x: f64| x.clamp(-1e30, 1e30);
        Ok(json!({
            "task": task.task.name,
            "form": "minimize 0.5 x^T P x + q^T x s.t. A_eq x = b_eq, l <= A_in x <= u; |bound| = 1e30 means unbounded",
            "layout": "x = [vdot (nv), u (nu), lambda_c (3 or 2 per active contact), lambda_h (nh), slack (soft no-slip)]",
            "n": qp.p.nrows(), "n_eq": qp.a_eq.nrows(), "n_in": qp.a_in.nrows(),
            "P": rows(&qp.p), "q": qp.q.as_slice(), "A_eq": rows(&qp.a_eq), "b_eq": qp.b_eq.as_slice(),
            "A_in": rows(&qp.a_in),
            "l": qp.l_in.iter().map(|&x| fin(x)).collect::<Vec<_>>(),
            "u": qp.u_in.iter().map(|&x| fin(x)).collect::<Vec<_>>(),
            "x": c.osc().torques().as_slice(),
        }))
    })();
    match built {
        Ok(v) => emit(&(serde_json::to_string_pretty(&v).unwrap_or_default() + "\n")),
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
