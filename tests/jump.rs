//! The Cassie jumping controller (Diss. 4.5) end to end: task-space targets from the DIRCON
//! trajectory by forward kinematics, the FSM's landing switch, a real jump in the simulator, and
//! the Fig. 4.11 property (the impact-invariant projection lowers the knee torque right after
//! landing).

use ctl::config::load_task;
use ctl::task::jump;
use ctl::task::run::{simulate, RunOptions};
use ctl::task::{build_sim_model, build_world};
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Runs without writing a run folder.
const DRY: RunOptions = RunOptions { duration: None };

/// The summary of a run of `t` without a run folder.
fn dry_run(t: &ctl::config::LoadedTask) -> ctl::task::run::Summary {
    simulate(t, &DRY, &mut ()).expect("the task runs").0
}

fn set(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
    pairs
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect()
}

fn controller(task: &str, sets: &[(&str, &str)]) -> jump::JumpController {
    let t = load_task(root().join("tasks").join(task), &set(sets)).expect("task loads");
    let m = build_sim_model(&t).unwrap();
    let w = build_world(&t, m).unwrap();
    let acts: Vec<(String, String)> = t
        .robot
        .actuators
        .iter()
        .map(|a| (a.name.clone(), a.joint.clone()))
        .collect();
    jump::build(&t, &w.model.q_names, &w.model.v_names, &acts).expect("controller builds")
}

/// The targets' velocities and accelerations are the time derivatives of their positions
/// (central differences at the interior knots of each mode), for every objective of Table 4.1.
/// At the knots only: the DIRCON file's position and velocity splines agree there exactly
/// (q̇ = v), but between its 8 knots per mode they differ by up to 20% (the toe joint in the
/// long jump's flight).
#[test]
fn targets_from_forward_kinematics_are_consistent_in_time() {
    let mut c = controller("long_jump.toml", &[]);
    let traj = c.trajectory().clone();
    let h = 1e-5;
    let mut checked = 0;
    for md in traj.modes() {
        let knots = md.times();
        for &t in &knots[1..knots.len() - 1] {
            let (a, b, mid) = (
                c.references_at(t - h),
                c.references_at(t + h),
                c.references_at(t),
            );
            for ((name, ra), ((_, rb), (_, rm))) in a.iter().zip(b.iter().zip(&mid)) {
                let (ny, nd) = (rm.y.len(), rm.ydot.len());
                if ny == nd {
                    for d in 0..nd {
                        let fd = (rb.y[d] - ra.y[d]) / (2.0 * h);
                        assert!(
                            (fd - rm.ydot[d]).abs() < 1e-3 * (1.0 + rm.ydot[d].abs()),
                            "{name}[{d}] at {t}: dy/dt {fd} vs ydot {}",
                            rm.ydot[d]
                        );
                    }
                }
                for d in 0..nd {
                    let fd = (rb.ydot[d] - ra.ydot[d]) / (2.0 * h);
                    assert!(
                        (fd - rm.yddot[d]).abs() < 5e-3 * (1.0 + rm.yddot[d].abs()),
                        "{name}[{d}] at {t}: d(ydot)/dt {fd} vs yddot {}",
                        rm.yddot[d]
                    );
                }
                checked += 1;
            }
        }
    }
    assert!(checked >= 6 * 3 * 8, "checked {checked}");
}

/// The FSM switches FLIGHT -> LAND at the trajectory's impact plus `landing_offset`, and that
/// switch is the impact the projection is centred on.
#[test]
fn landing_offset_moves_the_landing_switch_and_the_projection() {
    let c0 = controller("long_jump.toml", &[]);
    let impact = *c0.trajectory().impact_times().last().unwrap();
    assert_eq!(c0.landing_time(), impact);
    let c = controller(
        "long_jump.toml",
        &[("controller.osc.landing_offset", "0.02")],
    );
    assert!((c.landing_time() - (impact + 0.02)).abs() < 1e-12);
    let fsm = c.fsm();
    let land = fsm.state_id("land").unwrap();
    assert_eq!(
        fsm.phase_at(impact + 0.019).state,
        fsm.state_id("flight").unwrap()
    );
    assert_eq!(fsm.phase_at(impact + 0.021).state, land);
    assert!((fsm.nearest_impact(impact).unwrap() - (impact + 0.02)).abs() < 1e-12);
}

/// An offset that moves the landing switch out of the flight phase is refused at build time.
#[test]
fn an_offset_past_the_flight_phase_is_an_error() {
    let t = load_task(
        root().join("tasks/jump.toml"),
        &set(&[("controller.osc.landing_offset", "-0.5")]),
    )
    .unwrap();
    let err = simulate(&t, &DRY, &mut ()).unwrap_err();
    assert!(err.to_string().contains("landing_offset"), "{err}");
}

/// The basic jump succeeds in simulation: it leaves the ground, lands within 30 ms of the
/// nominal switch, stays on its feet (only the toes touch, base high and slow at the end), and
/// the feet land within 0.2 m of the reference's landing position. With the projection (T =
/// 0.05 s) the combined knee torque in the 50 ms after the landing switch is lower than without
/// it (T = 0), the effect Fig. 4.11 shows.
#[test]
fn the_jump_lands_and_the_projection_lowers_the_knee_spike() {
    let run = |window: &str| {
        let t = load_task(
            root().join("tasks/jump.toml"),
            &set(&[
                ("controller.osc.impact_window", window),
                ("duration", "1.8"),
            ]),
        )
        .unwrap();
        dry_run(&t)
    };
    let s = run("0.05");
    let ok = s.success.as_ref().unwrap();
    assert!(ok.ok, "{:?}", ok.reasons);
    let f = s.flight.unwrap();
    let c = s.controller.as_ref().unwrap();
    let switch = c["landing_switch_time"].as_f64().unwrap();
    let td = f.touchdown.unwrap();
    assert!(
        f.liftoff > 0.3 && (td - switch).abs() < 0.03,
        "{f:?} vs {switch}"
    );
    assert!(c["landing_feet_error_xy"].as_f64().unwrap() < 0.2, "{c}");
    assert_eq!(c["qp_failures"].as_u64(), Some(0));
    // The reference swings the legs faster than the hip motors' no-load speed at take-off: the
    // plant's curve cuts their commands, and the run says so.
    let hips = s
        .torque_speed_limited
        .iter()
        .filter(|(n, t)| n.starts_with("hip_pitch") && *t > 0.02)
        .count();
    assert_eq!(hips, 2, "{:?}", s.torque_speed_limited);
    let cost = c["input_cost"].as_f64().unwrap();
    assert!(cost > 0.0 && cost.is_finite());
    let with = c["knee_torque_peak_after_landing"].as_f64().unwrap();
    let s0 = run("0");
    let c0 = s0.controller.as_ref().unwrap();
    assert_eq!(c0["impact_mode"], "Default");
    let without = c0["knee_torque_peak_after_landing"].as_f64().unwrap();
    assert!(
        with < without,
        "knee peak with projection {with} vs without {without}"
    );
}

/// The feasibility check of the reference against the plant's torque-speed curve (Diss. 3.4.3):
/// the box jump's DIRCON push-off asks the knees for 90 N m at 8.3 rad/s (t = 0.171 s), where
/// the curve leaves 8 N m; without the curve (v_max removed) nothing is reported, and every
/// reported knot really is above the curve.
#[test]
fn reference_torque_speed_violations_are_found() {
    let t = load_task(root().join("tasks/box_jump.toml"), &[]).expect("task loads");
    let traj = ctl::reference::trajectory::Trajectory::load(
        &root().join("tasks/trajectories/cassie_box_jump.json"),
    )
    .unwrap();
    let v = jump::torque_speed_violations(&traj, &t.robot);
    let knee = v
        .iter()
        .find(|x| x.actuator == "knee_left_motor" && (x.t - 0.171).abs() < 1e-3)
        .expect("the knee's push-off knot is infeasible");
    assert!(
        (knee.torque - 90.0).abs() < 1.0 && knee.limit < 10.0,
        "{knee:?}"
    );
    for x in &v {
        assert!(x.torque.abs() > x.limit + 1.0, "{x:?}");
    }
    let mut ideal = t.robot.clone();
    for a in &mut ideal.actuators {
        a.v_max = None;
    }
    assert!(jump::torque_speed_violations(&traj, &ideal).is_empty());
}

/// With the controller's own model as the plant (rigid springs, no torque-speed curve; the
/// 6 ms delay kept) the box jump lands on the box and stays up with the dissertation's gains
/// (gains/cassie_jump.toml, Tables 4.6/4.7) and no flight preview: the controller reproduces
/// the DIRCON jump there. On the issue's plant the same controller falls (the trajectory asks for
/// more knee speed than the motor curve gives); see the next test.
#[test]
fn the_box_jump_succeeds_on_the_controller_model() {
    let rigid = root().join("robots/cassie_fixed_springs.toml");
    let rigid = rigid.to_str().unwrap();
    let table = root().join("gains/cassie_jump.toml");
    let t = load_task(
        root().join("tasks/box_jump.toml"),
        &set(&[
            ("robot", rigid),
            ("gains", table.to_str().unwrap()),
            ("controller.osc.flight_preview", "0"),
            ("sim.torque_speed", "false"),
            ("duration", "1.6"),
        ]),
    )
    .unwrap();
    let s = dry_run(&t);
    let ok = s.success.as_ref().unwrap();
    assert!(ok.ok, "{:?}", ok.reasons);
    let f = s.flight.unwrap();
    assert!(f.touchdown.is_some(), "{f:?}");
    assert!(s.torque_speed_limited.is_empty(), "no curve, no cut");
    let c = s.controller.as_ref().unwrap();
    assert!(c["landing_feet_error_xy"].as_f64().unwrap() < 0.05, "{c}");
    // The feet reach their targets relative to the pelvis by the landing switch (within 3 cm
    // forward; on the issue's plant they are 19 cm short, the hip and knee motors at their
    // no-load speed).
    let feet = c["flight_end_foot_errors"].as_array().unwrap();
    assert_eq!(feet.len(), 2, "{c}");
    for e in feet {
        let x = e["error"][0].as_f64().unwrap();
        assert!(x.abs() < 0.03, "{e}");
    }
    assert_eq!(
        c["reference_torque_speed_violations"], 0,
        "the curve is off"
    );
}

/// `tasks/box_jump.toml` as committed, on the issue's plant (leaf springs, 6 ms delay, the
/// torque-speed curve): the robot jumps onto the 0.5 m box and is on its feet there 1 s after
/// the landing (success), its pelvis ends within 0.1 m of the reference's final pelvis (on the
/// box top, z about 1.2 m, not in front of it) and the feet land within 0.1 m of the reference.
/// It needs the box-jump gains (stiffer flight-foot z row) and the 0.05 s flight preview.
#[test]
fn the_box_jump_lands_on_the_box_on_the_issues_plant() {
    let t = load_task(root().join("tasks/box_jump.toml"), &[]).unwrap();
    assert_eq!(t.task.sim.dt, 0.001);
    assert!(t.task.sim.torque_speed, "the curve is on");
    let s = dry_run(&t);
    let ok = s.success.as_ref().unwrap();
    assert!(ok.ok, "{:?}", ok.reasons);
    let f = s.flight.unwrap();
    assert!(f.liftoff > 0.15 && f.touchdown.is_some(), "{f:?}");
    let c = s.controller.as_ref().unwrap();
    let pelvis: Vec<f64> = c["final_pelvis_error"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!(pelvis.iter().all(|e| e.abs() < 0.1), "{c}");
    assert!(c["landing_feet_error_xy"].as_f64().unwrap() < 0.1, "{c}");
    assert_eq!(c["qp_failures"].as_u64(), Some(0));
}

/// A negative flight preview is refused with an error naming the field.
#[test]
fn a_negative_flight_preview_is_an_error() {
    let err = load_task(
        root().join("tasks/box_jump.toml"),
        &set(&[("controller.osc.flight_preview", "-0.01")]),
    )
    .unwrap_err();
    assert!(err.to_string().contains("flight_preview"), "{err}");
}
