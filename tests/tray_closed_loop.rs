//! The tray tasks' pipeline (src/task/tray.rs) in the simulator, on `tasks/tray_retrieve.toml`'s
//! world (arm + plate end effector + tray on its supports):
//! - the Franka OSC of Diss. (5.13)-(5.15) alone tracks a moving end-effector target (the MPC
//!   switched off), holds the plate level, and does not disturb the tray;
//! - its force term ‖λ − λ_ee‖²_W has the sign and size of a feed-forward: asked to exert 5 N
//!   upward with nothing on the plate, the plate rises above its reference by about
//!   5 N / (m_eff k_p);
//! - the closed loop (C3 beside the OSC, modeled latency) runs without solver failures.

use ctl::config::load_task;
use ctl::plant::Plant;
use ctl::sim::Simulator;
use ctl::task::controller::Controller;
use ctl::task::{build_sim_model, build_world, initial_state, tray};
use nalgebra::Vector3;

#[path = "support/cli_run.rs"]
mod cli_run;

fn task_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/tray_retrieve.toml")
}

/// `tasks/tray_retrieve.toml` with Diss. Table 5.3 itself (`gains/tray_c3.toml`) instead of the
/// re-tuned gains the task uses, and `overrides`: the tests below that pin the behaviour of the
/// dissertation's parameters.
fn table_5_3_task(overrides: &[(String, String)]) -> ctl::config::LoadedTask {
    let gains = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("gains/tray_c3.toml");
    let mut ov = vec![(
        "gains".to_owned(),
        format!("{:?}", gains.display().to_string()),
    )];
    ov.extend_from_slice(overrides);
    load_task(task_path(), &ov).expect("task loads")
}

/// Result of an OSC-only run.
struct Tracking {
    /// Largest position error after the settling time (m) and its largest z component (signed).
    max_err: f64,
    mean_err_z: f64,
    max_orientation_err: f64,
    tray_displacement: f64,
    failures: u64,
}

/// `tasks/tray_retrieve.toml`'s controller and simulator at the task's initial state, and the
/// plant's position coordinate names.
fn controller_and_sim() -> (tray::TrayController, Simulator, Vec<String>) {
    let task = table_5_3_task(&[]);
    let m = build_sim_model(&task).expect("model");
    let (q0, v0) = initial_state(&task, &m).expect("initial state");
    let world = build_world(&task, m).expect("world");
    let acts: Vec<String> = world.actuators.iter().map(|a| a.name.clone()).collect();
    let (qn, vn) = (world.model.q_names.clone(), world.model.v_names.clone());
    let ctrl = tray::build(&task, &qn, &vn, &acts).expect("controller");
    let sim = Simulator::new(world, q0, v0).expect("sim");
    (ctrl, sim, qn)
}

/// Runs the controller on `trajectory` for `duration` s; errors counted after 0.3 s.
fn track(trajectory: tray::EeTrajectory, duration: f64) -> Tracking {
    let (mut ctrl, mut sim, qn) = controller_and_sim();
    let q0 = sim.q().clone();
    ctrl.track(trajectory);
    let iq = qn.iter().position(|n| n == "tray_x").expect("tray_x");
    let tray0 = Vector3::new(q0[iq], q0[iq + 1], q0[iq + 2]);
    let (mut max_err, mut sum_z, mut n, mut max_rot, mut disp) = (0.0f64, 0.0, 0, 0.0f64, 0.0f64);
    let steps = (duration / 1e-3).round() as usize;
    for _ in 0..steps {
        let obs = sim.observe();
        let u = ctrl.tick(&obs).to_vec();
        if obs.t >= 0.3 {
            let (r, p) = ctrl.ee_reference_and_position().expect("reference");
            max_err = max_err.max((r - p).norm());
            sum_z += p.z - r.z;
            n += 1;
            max_rot = max_rot.max(ctrl.orientation_error().expect("orientation objective"));
        }
        sim.command(&u);
        sim.step();
        let q = sim.q();
        disp = disp.max((Vector3::new(q[iq], q[iq + 1], q[iq + 2]) - tray0).norm());
    }
    let rep = ctrl.report().expect("report");
    Tracking {
        max_err,
        mean_err_z: sum_z / n as f64,
        max_orientation_err: max_rot,
        tray_displacement: disp,
        failures: rep["qp_failures"].as_u64().unwrap(),
    }
}

/// A figure-of-eight-like path below the tray: ±5 cm in x and ±3 cm in y at 0.5 Hz (peak speed
/// 0.16 m/s), 2 cm down and back, starting at the home plate position.
fn moving_target(force: Vector3<f64>) -> tray::EeTrajectory {
    let p0 = Vector3::new(0.5534, -0.0017, 0.4518);
    let w = std::f64::consts::PI;
    Box::new(move |t: f64| {
        let s = t.min(1.0); // ramp the amplitude in over the first second
        let p = p0
            + Vector3::new(
                -0.05 * s * (w * t).sin(),
                0.03 * s * (2.0 * w * t).sin(),
                -0.01 * s * (1.0 - (w * t).cos()),
            );
        let ds = if t < 1.0 { 1.0 } else { 0.0 };
        let v = Vector3::new(
            -0.05 * (s * w * (w * t).cos() + ds * (w * t).sin()),
            0.03 * (s * 2.0 * w * (2.0 * w * t).cos() + ds * (2.0 * w * t).sin()),
            -0.01 * (s * w * (w * t).sin() + ds * (1.0 - (w * t).cos())),
        );
        (p, v, force)
    })
}

#[test]
fn osc_tracks_a_moving_end_effector_target() {
    let r = track(moving_target(Vector3::zeros()), 3.0);
    println!(
        "max error {:.4} m, mean z error {:.5} m, orientation {:.4} rad, tray moved {:.5} m",
        r.max_err, r.mean_err_z, r.max_orientation_err, r.tray_displacement
    );
    assert_eq!(r.failures, 0);
    assert!(r.max_err < 0.01, "tracking error {} m", r.max_err);
    assert!(
        r.max_orientation_err < 0.02,
        "plate tilt {} rad",
        r.max_orientation_err
    );
    assert!(
        r.tray_displacement < 1e-3,
        "tray moved {} m",
        r.tray_displacement
    );
}

#[test]
fn force_objective_is_a_feed_forward_with_the_right_sign() {
    let still = |f: Vector3<f64>| -> tray::EeTrajectory {
        Box::new(move |_t| (Vector3::new(0.5534, -0.0017, 0.44), Vector3::zeros(), f))
    };
    let zero = track(still(Vector3::zeros()), 1.0);
    let up = track(still(Vector3::new(0.0, 0.0, 5.0)), 1.0);
    println!(
        "mean z error: no force {:.5} m, 5 N up {:.5} m",
        zero.mean_err_z, up.mean_err_z
    );
    assert!(zero.mean_err_z.abs() < 5e-4, "{}", zero.mean_err_z);
    // Nothing resists the 5 N the OSC believes it pushes against, so the plate rises until the
    // position feedback k_p·e (times the plate's effective mass, a few kg) balances it:
    // 5 N / (m_eff · 400 s⁻²) is a few millimetres.
    assert!(
        up.mean_err_z > 1e-3 && up.mean_err_z < 0.03,
        "z error with the 5 N target: {} m",
        up.mean_err_z
    );
}

/// `tasks/tray_retrieve.toml` with Table 5.3 for `duration` s with `overrides`, no files written.
fn run_task(overrides: &[(&str, &str)], duration: f64) -> ctl::task::run::Summary {
    let ov: Vec<(String, String)> = overrides
        .iter()
        .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
        .collect();
    let task = table_5_3_task(&ov);
    let s = run_completed(&task, duration);
    assert_eq!(s.nonconverged_steps, 0);
    s
}

/// `task` for `duration` s, no files written; it must run to the end.
fn run_completed(task: &ctl::config::LoadedTask, duration: f64) -> ctl::task::run::Summary {
    let opts = ctl::task::run::RunOptions {
        duration: Some(duration),
    };
    let (s, _) = ctl::task::run::simulate(task, &opts, &mut ()).expect("runs");
    assert_eq!(s.ending, ctl::task::run::Ending::Completed, "{s:#?}");
    s
}

#[test]
fn closed_loop_replans_on_the_simulated_clock_without_failures() {
    let s = run_task(&[], 1.0);
    let c = s.controller.as_ref().expect("controller report");
    println!("{}", serde_json::to_string_pretty(c).unwrap());
    assert_eq!(c["qp_failures"], 0);
    assert_eq!(c["mpc"]["errors"], 0);
    // One solve per 25 ms of modeled latency, back to back: 40 in 1 s (the one started at
    // 0.975 s is still pending at the end), independent of the host's speed.
    let solves = c["mpc"]["solves"].as_u64().unwrap();
    let used = c["mpc"]["plans_used"].as_u64().unwrap();
    assert_eq!(solves, 40, "solves");
    assert_eq!(used, 39, "plans used");
    assert!((c["mpc"]["filtered_solve_time"].as_f64().unwrap() - 0.025).abs() < 1e-12);
    // The OSC follows the plan's q_ee(t) within a centimetre (RMS).
    assert!(c["ee_tracking_error_m"]["rms"].as_f64().unwrap() < 0.01);
    // The tray stays on its supports / the plate: not dropped, not flipped.
    let tray = &s.objects[0];
    assert!(tray.max_tilt_deg < 15.0, "tilt {}", tray.max_tilt_deg);
    assert!(
        tray.final_position[2] > 0.48 && tray.final_position[2] < 0.53,
        "{:?}",
        tray.final_position
    );
}

#[test]
fn a_plan_is_not_used_before_its_solve_has_finished() {
    // With a modeled latency of 0.2 s, the first plan exists only from t = 0.2 s: until then
    // the OSC holds the initial plate position and no second solve has started.
    let s = run_task(&[("controller.osc.tray.solve_latency", "0.2")], 0.15);
    let c = s.controller.as_ref().expect("controller report");
    assert_eq!(c["mpc"]["solves"], 1);
    assert_eq!(c["mpc"]["plans_used"], 0);
    assert!(c["ee_tracking_error_m"]["max"].as_f64().unwrap() < 1e-3);
    let s = run_task(&[("controller.osc.tray.solve_latency", "0.2")], 0.25);
    let c = s.controller.as_ref().expect("controller report");
    assert_eq!(c["mpc"]["solves"], 2);
    assert_eq!(c["mpc"]["plans_used"], 1);
}

/// The run log carries every plan the OSC took into use on `/c3/plan` (`ctl.C3Plan`), stamped
/// with the time it was taken: its solve's start one modeled latency earlier, its N knots dt
/// apart from the start plus the filtered solve time, the end-effector force inside the input
/// bounds, and per named contact the plan's normal forces (the projection's, so never negative:
/// the committed gains end on the projection) beside the final QP's. The first plan starts at
/// the measured initial state. Each records its target state, and `ctl inspect tray-plan
/// --from-log` solves again from a logged plan's x0 and target.
#[test]
fn the_run_log_records_every_plan_on_c3_plan() {
    let mut task = load_task(task_path(), &[]).expect("task loads");
    task.task.duration = 0.3;
    let dir = std::env::temp_dir().join(format!("ctl-plan-log-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let summary = ctl::task::folder::run_in_folder(&task, &dir, &mut (), None).unwrap();
    let c = summary.controller.as_ref().expect("controller report");
    let used = c["mpc"]["plans_used"].as_u64().unwrap() as usize;
    let log = ctl::log::read_log(dir.join("run.mcap")).unwrap();
    assert_eq!(log.channel("/c3/plan").unwrap().schema_name, "ctl.C3Plan");
    let msgs = ctl::log::read_messages(dir.join("run.mcap"), "/c3/plan").unwrap();
    assert_eq!(msgs.len(), used, "one message per plan used");
    assert_eq!(used, 11, "back to back every 25 ms, the first at 25 ms");
    let names = [
        "ee_0",
        "ee_1",
        "ee_2",
        "support_0",
        "support_1",
        "support_2",
        "support_3",
    ];
    let f = |v: &serde_json::Value| v.as_f64().expect("a number");
    let floats = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array().expect("an array").iter().map(f).collect()
    };
    for (i, m) in msgs.iter().enumerate() {
        let p = &m.value;
        let (started, from) = (f(&p["solve_started"]), f(&p["used_from"]));
        assert!(
            (m.log_time as f64 * 1e-9 - from).abs() < 1e-6,
            "stamped when used"
        );
        assert!(
            (from - (i + 1) as f64 * 0.025).abs() < 1e-9,
            "plan {i} used at {from}"
        );
        assert!((from - started - 0.025).abs() < 1e-9, "the modeled latency");
        assert_eq!(p["target"], 0);
        assert_eq!(p["fallback"], false);
        assert!(f(&p["consensus_residual"]) >= 0.0);
        let knots = p["knots"].as_array().unwrap();
        assert_eq!(knots.len(), 5);
        for (k, kn) in knots.iter().enumerate() {
            let t = started + 0.025 + 0.075 * k as f64;
            assert!((f(&kn["t"]) - t).abs() < 1e-9, "knot {k} at {}", kn["t"]);
            let u = &kn["force"];
            assert!(f(&u["x"]).abs() <= 10.0 + 1e-6 && f(&u["y"]).abs() <= 10.0 + 1e-6);
            assert!((-1e-6..=30.0 + 1e-6).contains(&f(&u["z"])), "{u}");
            for key in ["normal_force", "normal_force_qp"] {
                let nf = kn[key].as_object().unwrap();
                let keys: Vec<&str> = nf.keys().map(String::as_str).collect();
                assert_eq!(keys, names, "{key}");
                assert!(nf.values().all(|v| f(v).is_finite()));
            }
            assert!(
                kn["normal_force"]
                    .as_object()
                    .unwrap()
                    .values()
                    .all(|v| f(v) >= -1e-9),
                "the projection's forces are not negative: {}",
                kn["normal_force"]
            );
        }
    }
    let k0 = &msgs[0].value["knots"][0];
    let (ee, tray) = (&k0["ee_position"], &k0["tray_position"]);
    let home = [0.5535, -0.0017, 0.4518];
    for (a, (b, c)) in ["x", "y", "z"]
        .iter()
        .zip(home.iter().zip([0.7, 0.0, 0.49]))
    {
        assert!((f(&ee[a]) - b).abs() < 2e-3, "ee {a}: {}", ee[a]);
        assert!((f(&tray[a]) - c).abs() < 1e-3, "tray {a}: {}", tray[a]);
    }
    assert!(f(&k0["tray_orientation"]["w"]) > 0.9999);
    // Every plan records its target state: target 1 of the task (Table 5.1, z + 5 mm).
    let mut target1 = vec![0.0; 19];
    target1[..10].copy_from_slice(&[0.45, 0.0, 0.475, 1.0, 0.0, 0.0, 0.0, 0.45, 0.0, 0.49]);
    for m in &msgs {
        assert_eq!(floats(&m.value["target_state"]), target1);
    }

    // `ctl inspect tray-plan --from-log` solves again from the x0 and toward the target of the
    // first plan that started at or after --at, and applies --x0 changes on top.
    let inspect = |extra: &[&str]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_ctl"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args([
                "inspect",
                "tray-plan",
                "gains/tray_c3_sim.toml",
                "--from-log",
            ])
            .arg(&dir)
            .args(extra)
            .output()
            .expect("ctl runs");
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stdout).into_owned(),
            err,
        )
    };
    let (code, out, err) = inspect(&["--at", "0.09", "--x0", "tray_vx=0.01"]);
    assert_eq!(code, Some(0), "{err}");
    let out: serde_json::Value = serde_json::from_str(&out).expect("json");
    let chosen = msgs
        .iter()
        .map(|m| &m.value)
        .find(|p| f(&p["solve_started"]) >= 0.09)
        .expect("a plan after 0.09 s");
    assert!((f(&chosen["solve_started"]) - 0.1).abs() < 1e-9);
    assert_eq!(out["logged"]["solve_started"], chosen["solve_started"]);
    let k = &chosen["knots"][0];
    let mut want: Vec<f64> = Vec::new();
    for (field, keys) in [
        ("ee_position", &["x", "y", "z"][..]),
        ("tray_orientation", &["w", "x", "y", "z"][..]),
        ("tray_position", &["x", "y", "z"][..]),
        ("ee_velocity", &["x", "y", "z"][..]),
        ("tray_angular_velocity", &["x", "y", "z"][..]),
        ("tray_velocity", &["x", "y", "z"][..]),
    ] {
        want.extend(keys.iter().map(|c| f(&k[field][c])));
    }
    want[16] = 0.01; // the --x0 change
    assert_eq!(floats(&out["x0"]), want);
    assert_eq!(floats(&out["target_state"]), target1);
    // The re-solved plan starts at that x0 and moves the end effector within its bounds.
    assert_eq!(floats(&out["knots"][0]["x"]), want);
    let (code, _, err) = inspect(&["--at", "5"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("no plan started at or after 5 s"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `tasks/tray_retrieve.toml` for `duration` s with the C3+ consensus weights w_Gλ = w_Gη
/// replaced by `g_lambda`; the tray's distance to target 1 at the end and its closest approach.
fn retrieve_progress(g_lambda: f64, duration: f64) -> (f64, f64) {
    let mut task = table_5_3_task(&[]);
    let c3 = task
        .gains
        .as_mut()
        .and_then(|g| g.c3.as_mut())
        .expect("[c3] gains");
    c3.w_g.lambda = g_lambda;
    c3.w_g.eta = Some(g_lambda);
    let s = run_completed(&task, duration);
    let c = s.controller.as_ref().expect("controller report");
    assert_eq!(c["qp_failures"], 0);
    assert_eq!(c["mpc"]["errors"], 0);
    assert_eq!(c["mpc"]["fallback_plans"], 0);
    let t = &c["tray"];
    // Target 1 is not reached in this time, so the later targets were never given.
    assert_eq!(t["targets_reached"], 0);
    for later in 1..4 {
        assert!(
            t["targets"][later]["given_at"].is_null(),
            "{}",
            t["targets"]
        );
        assert!(
            t["targets"][later]["min_distance"].is_null(),
            "{}",
            t["targets"]
        );
    }
    (
        t["final_position_error"].as_f64().unwrap(),
        t["targets"][0]["min_distance"].as_f64().unwrap(),
    )
}

#[test]
fn closed_loop_pulls_the_tray_toward_the_first_target() {
    // Target 1 of Table 5.1 is 0.25 m from the initial tray. With the consensus weight of the
    // C3+ QP step raised to 100 (docs/studies/tray/README.md: with Table 5.3's 10 the QP's plan
    // pulls the tray with contact forces the projection does not keep, and the arm runs the
    // other way), the plan drags the tray more than 10 cm toward the robot within 0.6 s and it
    // stays there on the plate (measured: 0.134 m left; 0.132 with the simulator's old
    // three-point plate). A sign error in the contact
    // Jacobians, the plan-to-OSC map or the force feed-forward stops this progress. The
    // weight is a narrow optimum (30 and 60 leave the tray where it is, 150 gets to 0.184 m),
    // so a legitimate change of the plans can also move this figure: re-measure then.
    let (end, closest) = retrieve_progress(100.0, 0.6);
    println!("w_Glambda 100, 0.6 s: closest approach {closest:.3} m, at the end {end:.3} m");
    assert!(closest < 0.15, "closest approach {closest} m");
    assert!(end < 0.16, "distance at the end {end} m");
}

#[test]
fn the_lcs_and_the_simulator_agree_that_the_first_plan_does_not_move_the_tray() {
    // One-step check of the MPC model against the SAP simulator at the Table 5.1 initial state
    // (docs/studies/tray/README.md): the first plan's input u_0 applied to the LCS (its LCP
    // solved with Lemke) leaves the tray within a few mm over the 75 ms knot, and the simulator
    // running the plan does the same. The plan's own knot-1 state moves the tray 9 cm toward
    // the robot, with negative ray forces and a complementarity violation: that plan is the
    // QP relaxation after 2 ADMM iterations, not an LCS trajectory. The dynamics rows are
    // met exactly.
    let (mut ctrl, mut sim, qn) = controller_and_sim();
    let iq = qn.iter().position(|n| n == "tray_x").expect("tray_x");
    let obs = sim.observe();
    let u = ctrl.tick(&obs).to_vec();
    sim.command(&u);
    sim.step();
    let (x0, mpc) = ctrl.last_solve().expect("a solve at t = 0");
    let x0 = x0.clone();
    let plan = mpc.c3().plan().clone();
    let lcs = mpc.lcs_at(&x0).expect("LCS");
    let k0 = lcs.knot(0);
    let lambda = k0.solve_lcp(&x0, &plan.u[0]).expect("Lemke");
    let x1 = k0.next(&x0, &lambda, &plan.u[0]);
    let tray_step =
        |x: &nalgebra::DVector<f64>| Vector3::new(x[7] - x0[7], x[8] - x0[8], x[9] - x0[9]).norm();
    assert!(
        tray_step(&x1) < 0.004,
        "LCS moves the tray {}",
        tray_step(&x1)
    );
    // The plan's dynamics rows hold exactly.
    for i in 0..plan.u.len() - 1 {
        let r = lcs.knot(i).next(&plan.x[i], &plan.lambda[i], &plan.u[i]);
        assert!((r - &plan.x[i + 1]).amax() < 1e-9, "knot {i}");
    }
    let q = sim.q();
    let p0 = Vector3::new(q[iq], q[iq + 1], q[iq + 2]);
    for _ in 0..75 {
        let obs = sim.observe();
        let u = ctrl.tick(&obs).to_vec();
        sim.command(&u);
        sim.step();
    }
    let q = sim.q();
    let moved = (Vector3::new(q[iq], q[iq + 1], q[iq + 2]) - p0).norm();
    assert!(moved < 0.004, "the simulator moves the tray {moved}");
}

/// The tasks' own, re-tuned gains (gains/tray_c3_sim.toml; docs/studies/tray/README.md): from
/// the Table 5.1 start the plate slides the tray off its supports and reaches target 1 (within
/// 5 cm of [0.45, 0, 0.49]), which Table 5.3 itself never does in this simulator (closest 0.25
/// m, the start). Measured at the unperturbed start: reached at 9.1 s (and the later targets at
/// 10.6, 13.6 and 14.5 s); over 60 perturbed seed-loop trials 57 reach it (docs/studies/tray/
/// README.md, "Twelfth round"). The closed loop is sensitive to
/// small changes (the gait of strokes differs), so a legitimate change of the plans can move
/// this time: re-measure with the sweep then.
#[test]
fn the_re_tuned_retrieval_reaches_the_first_target() {
    let task = load_task(task_path(), &[]).expect("task loads");
    let s = run_completed(&task, 12.0);
    let c = s.controller.as_ref().expect("controller report");
    assert_eq!(c["mpc"]["errors"], 0);
    assert_eq!(c["mpc"]["fallback_plans"], 0);
    let t = &c["tray"];
    let at = t["targets"][0]["reached_at"].as_f64();
    assert!(at.is_some_and(|a| a < 12.0), "{}", t["targets"]);
}

/// The whole sequence of `tasks/tray_retrieve.toml`, end to end, on one perturbed start (seed
/// 42: tray shifted by up to 1 cm and 0.05 rad, as in the sweeps): retrieve (C3+), hold 0.5
/// s, lift (MIQP), hold 3 s, carry over the supports (MIQP), place back on them (C3+), without
/// dropping the tray; the lift where the retrieve left the tray, the carry and the place
/// keeping the plate's offset (`xy`). Measured: all four targets, at 6.0, 7.4, 10.8 and 12.1 s,
/// target 1 within 1.4 cm, the place within 1.3 cm (with the place's written plate target
/// [0.6, 0]: 12.6 s and 3.6 cm). 56 of 60 perturbed trials complete within the task's 30 s
/// (docs/studies/tray/README.md, "Sixteenth round"), so this seed is one of the successes, not
/// a typical run (before the place kept the offset it also completed with 3, 12 and 24 points
/// on the simulated plate). Like the test above it moves with any change of the plans and must
/// then be re-picked from a seed loop.
#[test]
fn a_perturbed_retrieval_completes_the_table_5_1_sequence() {
    let ov = vec![
        ("sim.seed".to_owned(), "42".to_owned()),
        (
            "initial.noise".to_owned(),
            "{ object_xy = 0.01, object_yaw = 0.05 }".to_owned(),
        ),
    ];
    let task = load_task(task_path(), &ov).expect("task loads");
    let s = run_completed(&task, 16.0);
    let c = s.controller.as_ref().expect("controller report");
    assert_eq!(c["mpc"]["errors"], 0);
    // The lift and the carry ran on the MIQP solver.
    let projections = &c["mpc"]["target_projections"];
    assert_eq!(
        projections,
        &serde_json::json!(["c3plus", "miqp", "miqp", "c3plus"])
    );
    // Every solve is counted under the projection it ran with, and both ran.
    let by = &c["mpc"]["solve_wall_ms_by_projection"];
    let count = |p: &str| by[p]["solves"].as_u64().unwrap();
    assert!(count("c3plus") > 0 && count("miqp") > 0, "{by}");
    assert_eq!(
        count("c3plus") + count("miqp"),
        c["mpc"]["solves"].as_u64().unwrap()
    );
    let t = &c["tray"];
    assert!(t["dropped_at"].is_null(), "{t}");
    assert_eq!(t["targets_reached"], 4, "{t}");
    assert_eq!(t["success"], true, "{t}");
    let place = t["targets"][3]["min_distance"].as_f64().unwrap();
    assert!(place < 0.05, "{t}");
    // The lift (xy = "in_place") was given where the retrieve left the tray, not at Table
    // 5.1's written [0.45, 0]: near target 1 (the start is 25 cm from it), though not always
    // within its 5 cm ball, since target 1's idle time runs from the tray's first entry (in
    // the study's 60-seed loop 40 of 57 lifts are given 5-12 cm from it; this seed's within 5
    // cm, but with the tray tilt weight at Table 5.3's 1, 13 cm, eighteenth round).
    // Its plate target is the plate's position then, behind the tray; both at the written
    // heights.
    let xyz = |k: usize, what: &str| -> Vec<f64> {
        let v = t["targets"][k][what].as_array().unwrap();
        v.iter().map(|x| x.as_f64().unwrap()).collect()
    };
    let (lift, lift_ee) = (xyz(1, "tray"), xyz(1, "ee"));
    assert!(
        ((lift[0] - 0.45).powi(2) + lift[1].powi(2)).sqrt() < 0.15,
        "{t}"
    );
    assert!(
        lift[0] != 0.45 && lift[2] == 0.605 && lift_ee[2] == 0.590,
        "{t}"
    );
    assert!(lift_ee[0] < lift[0], "{t}");
    // The carry (xy = "keep_offset"): the tray's target as written, the plate's keeps the
    // tray's offset on it at the lift's end, inside the workspace x in [0.4, 0.6].
    let (carry, carry_ee) = (xyz(2, "tray"), xyz(2, "ee"));
    assert_eq!(carry, vec![0.60, 0.0, 0.605]);
    assert!(
        carry_ee[0] < 0.60 && carry_ee[0] >= 0.4 && carry_ee[2] == 0.590,
        "{t}"
    );
    // The place (xy = "keep_offset"): the tray's target as written; the plate's is Table 5.1's
    // [0.6, 0] moved by the tray's offset on the plate when the place is given, so it is not
    // the written y, and its x is inside the workspace (at most 0.6).
    let (place, place_ee) = (xyz(3, "tray"), xyz(3, "ee"));
    assert_eq!(place, vec![0.70, 0.0, 0.490]);
    assert!(
        place_ee[0] <= 0.60 && place_ee[0] >= 0.4 && place_ee[2] == 0.475,
        "{t}"
    );
    assert!(place_ee[1] != 0.0 && place_ee[1].abs() <= 0.1, "{t}");
}

/// `tasks/tray_rotate.toml` (Diss. 5.7.6, re-tuned gains/tray_wall_c3_sim.toml) turns the tray
/// back from +45 and from -45 deg against the wall, keeping it on the plate. Measured: final
/// errors 3.7 deg (+45) and 1.1 deg (-45); over 60 perturbed trials 58 final errors are below
/// 10 deg (sweeps/tray_rotate_trials.toml; the others 11.5 and 26.8 deg). With Table 5.4 it
/// stays at 45 deg.
#[test]
fn the_re_tuned_rotation_turns_the_tray_back_in_both_directions() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/tray_rotate.toml");
    for yaw in ["0.78", "-0.78"] {
        let ov = vec![("world.objects[0].rpy".to_owned(), format!("[0, 0, {yaw}]"))];
        let task = load_task(&path, &ov).expect("task loads");
        let s = run_completed(&task, 20.0);
        let c = s.controller.as_ref().expect("controller report");
        assert_eq!(c["mpc"]["errors"], 0);
        let t = &c["tray"];
        let angle = t["final_orientation_error_deg"].as_f64().unwrap();
        let z = t["final_tray_position"][2].as_f64().unwrap();
        eprintln!(
            "yaw {yaw}: final angle {angle:.1} deg, position error {}",
            t["final_position_error"]
        );
        assert!(angle < 10.0, "yaw {yaw}: {t}");
        assert!(z > 0.45, "yaw {yaw}: the tray fell ({t})");
    }
}

/// Against a robot (`Controller::use_wall_clock`) the MPC runs in a thread of its own: from the
/// same measured state its first plan is the inline solve's, knot for knot; it is not taken
/// before the fixed `solve_latency` (25 ms) after the solve's start, so its knots carry the
/// inline plan's times; and no second solve starts before then. The task's own gains.
#[test]
fn the_threaded_mpc_gives_the_inline_plan_on_the_inline_timing() {
    let task = load_task(task_path(), &[]).expect("task loads");
    let (inline, threaded, taken_at) = first_plans(&task);
    assert!(taken_at >= 0.025 - 1e-9, "taken at {taken_at}");
    let r = threaded.report().unwrap();
    let over = r["mpc"]["solves_over_latency"].as_u64().unwrap();
    let (t_in, x_in, _) = inline.active_plan().unwrap();
    let (t_th, _, _) = threaded.active_plan().unwrap();
    println!("threaded plan taken at {taken_at} s, first knot at {t_th} s (inline {t_in} s), {over} solves over the latency");
    if over == 0 {
        assert!((t_th - t_in).abs() < 1e-12, "{t_th} vs {t_in}");
    } else {
        assert!(t_th > t_in, "{t_th} vs {t_in}");
    }
    // A first target with its own projection: the thread solves with that target's solver, as
    // inline (and not with the task's C3+, whose plan differs).
    let ov = [(
        "controller.osc.tray.targets.0.projection".to_owned(),
        "\"miqp\"".to_owned(),
    )];
    let task = load_task(task_path(), &ov).expect("task loads");
    let (inline_miqp, _, _) = first_plans(&task);
    let (_, x_miqp, _) = inline_miqp.active_plan().unwrap();
    let d = x_in
        .iter()
        .zip(x_miqp)
        .map(|(a, b)| (a - b).amax())
        .fold(0.0, f64::max);
    assert!(d > 1e-4, "the MIQP plan is the C3+ one ({d})");
}

/// `task`'s tray controller inline and in its own thread, ticked on the same state (only the
/// clock moves, 1 ms per tick and about 1 ms of wall time) until each has taken its first plan;
/// both, and the time the threaded one took it. Checks that both took the same plan after one
/// solve each.
fn first_plans(
    task: &ctl::config::LoadedTask,
) -> (tray::TrayController, tray::TrayController, f64) {
    let m = build_sim_model(task).expect("model");
    let (q0, v0) = initial_state(task, &m).expect("initial state");
    let world = build_world(task, m).expect("world");
    let acts: Vec<String> = world.actuators.iter().map(|a| a.name.clone()).collect();
    let (qn, vn) = (world.model.q_names.clone(), world.model.v_names.clone());
    let mut inline = tray::build(task, &qn, &vn, &acts).expect("controller");
    let mut threaded = tray::build(task, &qn, &vn, &acts).expect("controller");
    threaded.use_wall_clock();
    assert!(threaded.threaded() && !inline.threaded());
    let sim = Simulator::new(world, q0, v0).expect("sim");
    let mut obs = sim.observe();
    let mut taken_at = None;
    let start = std::time::Instant::now();
    for k in 0..5000 {
        obs.t = k as f64 * 1e-3;
        // The inline controller stops at its first plan (a slow threaded solve, e.g. MIQP's,
        // takes its first plan later).
        if inline.plans_used() == 0 {
            inline.tick(&obs);
        }
        threaded.tick(&obs);
        if threaded.plans_used() > 0 {
            taken_at = Some(obs.t);
            break;
        }
        // About real time: the thread's solve takes a few ms of wall time.
        std::thread::sleep(std::time::Duration::from_millis(1));
        assert!(
            start.elapsed().as_secs() < 30,
            "no threaded plan after 30 s"
        );
    }
    let taken_at = taken_at.expect("a threaded plan");
    assert_eq!(inline.plans_used(), 1);
    let r = threaded.report().unwrap();
    assert_eq!(r["mpc"]["solves"], 1, "a second solve started early");
    let (_, x_in, u_in) = inline.active_plan().unwrap();
    let (_, x_th, u_th) = threaded.active_plan().unwrap();
    assert_eq!(x_in.len(), x_th.len());
    for (a, b) in x_in.iter().zip(x_th) {
        assert!(
            (a - b).amax() < 1e-12,
            "states differ by {}",
            (a - b).amax()
        );
    }
    for (a, b) in u_in.iter().zip(u_th) {
        assert!(
            (a - b).amax() < 1e-12,
            "inputs differ by {}",
            (a - b).amax()
        );
    }
    (inline, threaded, taken_at)
}

/// `[sim.object_tracking]` reaches the controller: the tray (Table 5.3's plans leave it on its
/// supports) is pushed 4 N along x for 0.2 s and slides. With exact sensing the controller's
/// tray is the simulator's; with a 1 Hz tracker, sampled at t = 0 only in this 0.8 s run, the
/// controller still sees the tray where it started (x = 0.7), while it has slid away.
#[test]
fn object_tracking_is_what_the_controller_sees() {
    let push = "[{frame = \"tray\", force = [4.0, 0, 0], start = 0.1, duration = 0.2}]";
    let tray_x = |s: &ctl::task::run::Summary| {
        let c = s.controller.as_ref().expect("controller report");
        let seen = c["tray"]["final_tray_position"][0].as_f64().unwrap();
        (seen, s.objects[0].final_position[0])
    };
    let (rest_seen, rest_true) = tray_x(&run_task(&[], 0.8));
    let (exact_seen, exact_true) = tray_x(&run_task(&[("perturbations", push)], 0.8));
    let (held_seen, held_true) = tray_x(&run_task(
        &[
            ("perturbations", push),
            ("sim.object_tracking", "{ rate = 1, pose_only = true }"),
        ],
        0.8,
    ));
    println!(
        "tray x seen / true: at rest {rest_seen:.4} / {rest_true:.4}, pushed {exact_seen:.4} / \
         {exact_true:.4}, pushed with 1 Hz tracking {held_seen:.4} / {held_true:.4}"
    );
    assert!(exact_true - rest_true > 0.01, "the push slides the tray");
    // The last control tick is 1 ms before the end of the run.
    assert!((exact_seen - exact_true).abs() < 1e-3);
    assert!((rest_seen - rest_true).abs() < 1e-3);
    assert!(held_true - rest_true > 0.01, "the push slides the tray");
    // The t = 0 sample: the tray's start, x = 0.7 in tasks/tray_retrieve.toml.
    assert!((held_seen - 0.7).abs() < 1e-9, "held at the t = 0 sample");
}

/// `ctl plot-tray` (the analogue of Diss. Figs. 5.9 / 5.11) samples a tray run's log: its CSV has
/// a row every `--every` seconds and one at the last message; the tray's last row is the
/// summary's final position (the last control tick is one step before the last `/state`); the
/// tray starts level (angle 0 from neutral); the targets are the summary's; the end effector
/// starts at the arm's home plate centre and its reference (the plan's q_ee(t)) is logged from
/// the first tick. A dropped tray is shown to 0.1 s after the drop. A run folder without a tray
/// report, or without its log, is refused with a message naming the file.
#[test]
fn plot_tray_samples_the_run_log() {
    use std::process::Command;
    let (dir, run_dir) = cli_run::short_run("ctl-plot-tray", &task_path(), "1.0");
    let exe = cli_run::exe();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("summary.json")).unwrap())
            .unwrap();
    let t = &summary["controller"]["tray"];
    let v3 = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    // `ctl plot-tray RUN --every 0.05 --csv ..`: the CSV's text.
    let csv = dir.join("t.csv");
    let plot_csv = || {
        let o = Command::new(exe)
            .arg("plot-tray")
            .arg(&run_dir)
            .args(["--every", "0.05", "--csv"])
            .arg(&csv)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read_to_string(&csv).unwrap()
    };
    let text = plot_csv();
    let png = run_dir.join("tray.png");
    assert_eq!(&std::fs::read(&png).unwrap()[..4], b"\x89PNG");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 17);
    assert_eq!(&header[..4], &["t", "tray_x", "tray_y", "tray_z"]);
    assert_eq!(&header[7..10], &["ee_x", "ee_y", "ee_z"]);
    assert_eq!(header[16], "tray_angle_deg");
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    // 0.001, 0.051, ..., 0.951 and the last message at 1.0.
    assert_eq!(rows.len(), 21, "{} rows", rows.len());
    for w in rows.windows(2) {
        assert!(w[1][0] > w[0][0], "times increase: {} {}", w[0][0], w[1][0]);
    }
    assert!((rows.last().unwrap()[0] - 1.0).abs() < 1e-9);
    let last = rows.last().unwrap();
    for (c, f) in v3(&t["final_tray_position"]).iter().enumerate() {
        assert!(
            (last[1 + c] - f).abs() < 1e-3,
            "tray {c}: {} vs {f}",
            last[1 + c]
        );
    }
    // The tray starts level (neutral) and stays nearly so in the first second.
    assert!(
        rows[0][16].abs() < 0.1 && last[16] < 5.0,
        "{} {}",
        rows[0][16],
        last[16]
    );
    let (tray_target, ee_target) = (v3(&t["targets"][0]["tray"]), v3(&t["targets"][0]["ee"]));
    for r in &rows {
        for c in 0..3 {
            assert!((r[4 + c] - tray_target[c]).abs() < 1e-6);
            assert!((r[13 + c] - ee_target[c]).abs() < 1e-6);
            assert!(
                r[10 + c].is_finite(),
                "the reference is logged from the start"
            );
        }
    }
    // The home pose's plate centre (tasks/tray_retrieve.toml: [0.553, -0.002, 0.452]).
    let home = [0.553, -0.002, 0.452];
    for c in 0..3 {
        assert!(
            (rows[0][7 + c] - home[c]).abs() < 1e-3,
            "{:?}",
            &rows[0][7..10]
        );
    }
    // A dropped tray is shown to 0.1 s after its drop, not through its fall.
    let mut dropped = summary.clone();
    dropped["controller"]["tray"]["dropped_at"] = serde_json::json!(0.3);
    std::fs::write(run_dir.join("summary.json"), dropped.to_string()).unwrap();
    let times: Vec<f64> = plot_csv()
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(times.len(), 8, "0.001 .. 0.351: {times:?}");
    assert!(times.iter().all(|&t| t <= 0.4));
    // The error `ctl plot-tray` gives for a folder.
    let refused = |folder: &std::path::Path| {
        let o = Command::new(exe)
            .arg("plot-tray")
            .arg(folder)
            .output()
            .unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    // Not a tray run: no controller.tray.
    let other = dir.join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("summary.json"), r#"{"controller": {}}"#).unwrap();
    let err = refused(&other);
    assert!(
        err.contains("summary.json") && err.contains("controller.tray.targets"),
        "{err}"
    );
    // The tray report without its log.
    std::fs::copy(run_dir.join("summary.json"), other.join("summary.json")).unwrap();
    let err = refused(&other);
    assert!(err.contains("run.mcap"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
