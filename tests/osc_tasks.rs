//! OSC tasks end to end in the simulator (issue #4 studies).
//!
//! - `tasks/cassie_stand.toml`: Cassie (springs in the sim, fixed-spring controller model)
//!   stands 10 s under the OSC with Table 4.7's pelvis gains, recovers from a 0.2 s, 50 N
//!   lateral push at 3 s, and its pelvis returns within 2 cm.
//! - `tasks/rabbit_walk.toml`: the five-link biped walks its gait for 1 s in all three impact
//!   modes; Fig. 4.8's orderings (see the test for which come out and which does not).

use ctl::task::run::{simulate, Ending, RunOptions, Summary};

fn run(task: &str, sets: &[(&str, &str)]) -> (Summary, ctl::sim::Simulator) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tasks")
        .join(task);
    let sets: Vec<(String, String)> = sets
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    let task = ctl::config::load_task(&path, &sets).expect("task loads");
    simulate(&task, &RunOptions::default(), &mut ()).expect("runs")
}

#[test]
fn cassie_stands_under_the_osc_and_recovers_from_a_lateral_push() {
    let (s, _) = run("cassie_stand.toml", &[]);
    assert_eq!(s.ending, Ending::Completed);
    assert_eq!(s.steps, 10_000);
    assert!(
        s.min_base_height.unwrap() > 0.9,
        "sank to {:?}",
        s.min_base_height
    );
    assert!(
        s.max_base_tilt_deg.unwrap() < 10.0,
        "tilted {:?}",
        s.max_base_tilt_deg
    );
    let p = s.final_base_position.unwrap();
    // The pelvis reference is its initial position (0, 0, 0.977).
    assert!(
        (p[0] * p[0] + p[1] * p[1]).sqrt() < 0.02,
        "pelvis ended at {p:?}"
    );
    assert!((p[2] - 0.977).abs() < 0.02, "pelvis height {p:?}");
    assert_eq!(s.controller.as_ref().unwrap()["qp_failures"], 0);
    // The push did something: the robot is the same but the contact forces carried it.
    assert!(
        s.max_contact_slip < 0.01,
        "feet slid {}",
        s.max_contact_slip
    );
}

/// Diss. 4.4 / Fig. 4.8: the five-link walk in the three impact modes of 4.3.1, with the
/// 0.1 m/s swing-foot perturbation. Asserted, for the perturbed (first) impact:
/// - the touchdown comes 3-9 ms after the nominal impact (the text: "approximately 5 ms");
/// - Fig. 4.8 in the OSC's error `ẏ_des − ẏ_proj` (dairlib's logged `error_ydot`, which the
///   IROS 2021 script plotting this study draws): invariant < default on the impacting leg,
///   invariant < no_derivative on the non-impacting leg;
/// - in the raw error `q̇_des − q̇`: invariant < no_derivative on the non-impacting leg (the
///   projection keeps control authority there), also over both impact windows;
/// - the default controller's feedback on the post-impact reference while the foot is still in
///   the air makes an impacting-leg torque spike over 3x the invariant controller's (Diss.
///   (4.2), the controller-induced disturbance).
///
/// Not asserted because it does not come out: invariant < default on the impacting leg in the
/// raw error. That RMS is dominated by the ~6 ms between the nominal impact and the touchdown
/// where the reference is post-impact and the robot is not (~2.5 rad/s for every mode), and the
/// default controller lowers it there by accelerating the airborne swing leg towards the
/// post-impact velocity (measured: default 0.553, invariant 0.569, no_derivative 0.590 rad/s).
#[test]
fn rabbit_walk_reproduces_fig_4_8_orderings() {
    let mut first = Vec::new();
    let mut all = Vec::new();
    for mode in ["invariant", "default", "no_derivative"] {
        let (s, sim) = run("rabbit_walk.toml", &[("controller.osc.impact_mode", mode)]);
        assert_eq!(s.ending, Ending::Completed, "{mode}");
        let c = s.controller.unwrap();
        assert_eq!(c["qp_failures"], 0, "{mode}");
        assert!(c["window_ticks"].as_u64().unwrap() >= 200, "{mode}: {c}");
        // Still walking: hip height above 0.7 m, and forward progress.
        let q = sim.q();
        assert!(q[1] > 0.7, "{mode}: hip at {}", q[1]);
        assert!(q[0] > 0.2, "{mode}: walked only {} m", q[0]);
        let imp = c["impacts"][0].clone();
        assert_eq!(imp["leg"], "right", "{mode}: {imp}");
        let late = imp["touchdown_after_nominal_ms"].as_f64().unwrap();
        assert!(
            (3.0..9.0).contains(&late),
            "{mode}: touchdown {late} ms after nominal"
        );
        first.push(imp);
        all.push(c);
    }
    let f = |i: usize, key: &str| first[i][key].as_f64().unwrap();
    let (inv, def, nod) = (0, 1, 2);
    let osc_hit = "rms_osc_velocity_error_impacting_leg";
    let osc_other = "rms_osc_velocity_error_non_impacting_leg";
    assert!(
        f(inv, osc_hit) < 0.5 * f(def, osc_hit),
        "impacting leg, OSC error: invariant {} vs default {}",
        f(inv, osc_hit),
        f(def, osc_hit)
    );
    assert!(
        f(inv, osc_other) < f(nod, osc_other),
        "non-impacting leg, OSC error: invariant {} vs no_derivative {}",
        f(inv, osc_other),
        f(nod, osc_other)
    );
    let raw_other = "rms_joint_velocity_error_non_impacting_leg";
    assert!(
        f(inv, raw_other) < f(nod, raw_other),
        "non-impacting leg: invariant {} vs no_derivative {}",
        f(inv, raw_other),
        f(nod, raw_other)
    );
    let a = |i: usize| all[i][raw_other].as_f64().unwrap();
    assert!(a(inv) < a(nod), "all windows: {} vs {}", a(inv), a(nod));
    let torque = "max_abs_torque_impacting_leg";
    assert!(
        f(def, torque) > 3.0 * f(inv, torque),
        "impacting-leg torque: default {} vs invariant {}",
        f(def, torque),
        f(inv, torque)
    );
}

#[test]
fn inspect_osc_qp_writes_the_tick_qp_and_both_solvers_agree_on_it() {
    use ctl::control::qp::{solve_reference, DenseQp, QpSettings, QpSolver, QpStatus};
    use nalgebra::{DMatrix, DVector};
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_ctl"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["inspect", "osc-qp", "tasks/cassie_stand.toml", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let d: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (n, meq, min) = (
        d["n"].as_u64().unwrap() as usize,
        d["n_eq"].as_u64().unwrap() as usize,
        d["n_in"].as_u64().unwrap() as usize,
    );
    // Cassie standing: v̇ 18, u 10, λ 12, λ_h 2, slack 12; dynamics 18 + loops 2 + no-slip 12.
    assert_eq!((n, meq, min), (54, 32, 30));
    let mat = |v: &serde_json::Value, r: usize, c: usize| {
        DMatrix::from_fn(r, c, |i, j| v[i][j].as_f64().unwrap())
    };
    let vec = |v: &serde_json::Value, k: usize| {
        DVector::from_fn(k, |i, _| {
            let x = v[i].as_f64().unwrap();
            if x.abs() >= 1e30 {
                x.signum() * f64::INFINITY
            } else {
                x
            }
        })
    };
    let qp = DenseQp::from_parts(
        mat(&d["P"], n, n),
        vec(&d["q"], n),
        mat(&d["A_eq"], meq, n),
        vec(&d["b_eq"], meq),
        mat(&d["A_in"], min, n),
        vec(&d["l"], min),
        vec(&d["u"], min),
    )
    .unwrap();
    let mut solver = QpSolver::new(QpSettings::default()).unwrap();
    let ours = solver.solve(&qp).clone();
    assert_eq!(ours.status, QpStatus::Solved);
    let reference = solve_reference(&qp);
    let rel = (ours.objective - reference.objective).abs() / reference.objective.abs().max(1.0);
    assert!(
        rel < 1e-6,
        "objective {} vs clarabel {}",
        ours.objective,
        reference.objective
    );
    assert!(qp.max_violation(&ours.x, 1e20) < 1e-8);
}

/// `torque_speed_bounds = true` narrows the OSC's input bounds (3.25) to the motor's
/// torque-speed curve (Diss. 3.4.3) at the measured joint velocity: a knee moving at 6 rad/s
/// (motor at 96 of 136 rad/s no-load) may use 2 * 195.2 * (1 - 96 / 136.136) = 114.9 N m, and
/// without the option the full 195.2 N m.
#[test]
fn torque_speed_bounds_narrow_the_input_bounds_at_speed() {
    let bound = |on: &str| {
        let task = ctl::config::load_task(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/cassie_stand.toml"),
            &[(
                "controller.osc.torque_speed_bounds".to_string(),
                on.to_string(),
            )],
        )
        .unwrap();
        let m = ctl::task::build_sim_model(&task).unwrap();
        let (q0, mut v0) = ctl::task::initial_state(&task, &m).unwrap();
        v0[m.joint_v_index("knee_left").unwrap()] = 6.0;
        let world = ctl::task::build_world(&task, m).unwrap();
        let acts: Vec<String> = task
            .robot
            .actuators
            .iter()
            .map(|a| a.name.clone())
            .collect();
        let mut c = ctl::task::osc::build(&task, &world.model.q_names, &world.model.v_names, &acts)
            .unwrap();
        let sim = ctl::sim::Simulator::new(world, q0, v0).unwrap();
        use ctl::plant::Plant;
        use ctl::task::controller::Controller;
        c.tick(&sim.observe());
        let qp = &c.osc().qp;
        let nu = c.osc().actuators.len();
        let knee = task
            .controller_model()
            .actuators
            .iter()
            .position(|a| a.name == "knee_left_motor")
            .unwrap();
        let row = qp.u_in.len() - nu + knee;
        (qp.l_in[row], qp.u_in[row])
    };
    let (lo, hi) = bound("true");
    let lim = 2.0 * 195.2 * (1.0 - 16.0 * 6.0 / 136.136);
    assert!(
        (hi - lim).abs() < 1e-9 && (lo + lim).abs() < 1e-9,
        "{lo} {hi} vs {lim}"
    );
    let (lo, hi) = bound("false");
    assert!(
        (hi - 195.2).abs() < 1e-9 && (lo + 195.2).abs() < 1e-9,
        "{lo} {hi}"
    );
}

/// The task's `impact_window` reaches every OSC controller, the walking one included (it used
/// to read only the gains' window): T = 0 is the controller without projection, any other T is
/// reported as set, and the jumping and running controllers agree.
#[test]
fn the_task_impact_window_overrides_the_gains_in_every_osc_controller() {
    for (task, mode) in [
        ("rabbit_walk.toml", "invariant"),
        ("jump.toml", "invariant"),
        ("run.toml", "no_derivative"),
    ] {
        for (window, expect_mode) in [("0.0", "Default"), ("0.03", "")] {
            let (s, _) = run(
                task,
                &[
                    ("duration", "0.01"),
                    ("controller.osc.impact_mode", mode),
                    ("controller.osc.impact_window", window),
                ],
            );
            let c = s.controller.expect("the OSC reports");
            assert_eq!(c["impact_window"].as_f64(), window.parse().ok(), "{task}");
            let reported = c["impact_mode"].as_str().unwrap().to_string();
            if expect_mode.is_empty() {
                assert_ne!(reported, "Default", "{task}: T > 0 keeps {mode}");
            } else {
                assert_eq!(reported, expect_mode, "{task}: T = 0 is no projection");
            }
        }
    }
}
