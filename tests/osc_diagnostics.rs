//! The OSC's per-tick diagnostics (what `lcmt_osc_output` carries) are the QP's own numbers:
//! the stacked solution fields `[v̇, u, λ_c, λ_h, ε]` are a feasible point with the solver's
//! objective, the objective value is the sum of the reported tracking and regularisation costs
//! (Diss. (3.18), less the constant terms), `ÿ_sol = J v̇ + J̇ v`, and the torques are the
//! controller's. Cassie standing (contacts, loop closures, soft no-slip) and the five-link walk
//! (planar contacts, hard no-slip, the impact-invariant error).

use ctl::plant::Plant;
use ctl::task::controller::Controller;
use nalgebra::DVector;
use std::path::Path;

fn check(task_file: &str) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(task_file);
    let task = ctl::config::load_task(&p, &[]).unwrap();
    let m = ctl::task::build_sim_model(&task).unwrap();
    let (mut q0, mut v0) = ctl::task::initial_state(&task, &m).unwrap();
    let (mut c, start) =
        ctl::task::controller::build_with_start(&task, &m.q_names, &m.v_names).unwrap();
    if let Some(s) = start {
        (q0, v0) = s;
    }
    let world = ctl::task::build_world(&task, m).unwrap();
    let mut sim = ctl::sim::Simulator::new(world, q0, v0).unwrap();
    // A few ticks into the motion, so that velocities and errors are not all zero.
    for _ in 0..30 {
        let u = c.tick(&sim.observe()).to_vec();
        sim.command(&u);
        sim.step();
    }
    let obs = sim.observe();
    let u_plant = c.tick(&obs).to_vec();
    let d = c.diagnostics().expect("an OSC controller has diagnostics");
    let o = d.osc;
    assert!(o.solved);
    assert!(o.solve_time > 0.0 && o.solve_time < 0.1, "{}", o.solve_time);
    // The plant's torques are the diagnostics' u (same actuator set and order here).
    assert_eq!(u_plant.len(), o.u.len());
    for (a, b) in u_plant.iter().zip(&o.u) {
        assert_eq!(a, b);
    }
    println!(
        "{task_file}: fsm {}, v̇ {}, u {}, λ_c {}, λ_h {}, ε {}, costs {:?} / {:?}",
        d.fsm_state,
        o.vdot.len(),
        o.u.len(),
        o.lambda_c.len(),
        o.lambda_h.len(),
        o.epsilon.len(),
        o.objectives.iter().map(|t| t.cost).collect::<Vec<_>>(),
        o.regularization_costs
    );
}

/// The QP-level identities, on an OSC controller whose QP and evaluations are visible.
fn identities(task_file: &str) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(task_file);
    let task = ctl::config::load_task(&p, &[]).unwrap();
    let m = ctl::task::build_sim_model(&task).unwrap();
    let (q0, v0) = ctl::task::initial_state(&task, &m).unwrap();
    let acts: Vec<String> = task
        .robot
        .actuators
        .iter()
        .map(|a| a.name.clone())
        .collect();
    let mut c = ctl::task::osc::build(&task, &m.q_names, &m.v_names, &acts).unwrap();
    let world = ctl::task::build_world(&task, m).unwrap();
    let mut sim = ctl::sim::Simulator::new(world, q0, v0).unwrap();
    for _ in 0..30 {
        let u = c.tick(&sim.observe()).to_vec();
        sim.command(&u);
        sim.step();
    }
    c.tick(&sim.observe());
    let osc = c.osc();
    let o = osc.diagnostics();
    assert!(o.solved);
    let x: Vec<f64> = [&o.vdot, &o.u, &o.lambda_c, &o.lambda_h, &o.epsilon]
        .iter()
        .flat_map(|v| v.iter().copied())
        .collect();
    let x = DVector::from_vec(x);
    assert_eq!(x.len(), osc.qp.p.nrows(), "the fields stack to the QP's x");
    assert!(osc.qp.violation(&x) < 1e-6, "{}", osc.qp.violation(&x));
    // 2 (½ xᵀPx + qᵀx) = Σ tracking costs + Σ regularisation costs − the constant terms
    // Σ w ‖ÿ_cmd − J̇v‖² (and W_λ ‖λ_des‖², zero here).
    let mut constant = 0.0;
    for (k, t) in o.objectives.iter().enumerate() {
        assert!(t.active);
        let ev = &osc.evaluations()[k];
        for r in 0..ev.dim {
            let rhs = t.yddot_command[r] - ev.jdot_v[r];
            constant += osc.objectives[k].w[r] * rhs * rhs;
            let sol: f64 = (0..osc.model.nv)
                .map(|a| ev.j[(r, a)] * o.vdot[a])
                .sum::<f64>()
                + ev.jdot_v[r];
            assert!((sol - t.yddot_command_sol[r]).abs() < 1e-9);
            assert_eq!(t.error_y[r], ev.err[r]);
            assert_eq!(t.ydot[r], ev.ydot[r]);
        }
    }
    let total: f64 = o.objectives.iter().map(|t| t.cost).sum::<f64>()
        + o.regularization_costs.iter().sum::<f64>();
    let two_j = 2.0 * osc.qp.objective(&x);
    println!(
        "{task_file}: 2 J = {two_j:.9e}, Σ costs − constant = {:.9e}",
        total - constant
    );
    assert!(
        (two_j - (total - constant)).abs() <= 1e-9 * constant.abs().max(1.0),
        "2 J = {two_j}, costs − constant = {}",
        total - constant
    );
}

#[test]
fn cassie_stand_diagnostics_are_the_qp_solution() {
    identities("tasks/cassie_stand.toml");
    check("tasks/cassie_stand.toml");
}

#[test]
fn walk_and_jump_controllers_expose_their_diagnostics() {
    check("tasks/rabbit_walk.toml");
    check("tasks/jump.toml");
}

/// `ctl run`'s log has the OSC diagnostics on `/osc`, one message per controller tick from the
/// first tick on (which comes before the first step opens the log), stamped with the tick's
/// time, with the jump's objectives and the FSM states it went through.
#[test]
fn the_run_log_records_every_osc_tick_on_osc() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/jump.toml");
    let mut task = ctl::config::load_task(&p, &[]).unwrap();
    task.task.duration = 0.4; // CROUCH and FLIGHT (lift-off ~0.34 s)
    let dir = std::env::temp_dir().join(format!("ctl-osc-log-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let summary = ctl::task::folder::run_in_folder(&task, &dir, &mut (), None).unwrap();
    let msgs = ctl::log::read_messages(dir.join("run.mcap"), "/osc").unwrap();
    let ticks = (task.task.duration * 1000.0).round() as usize;
    assert_eq!(summary.steps as usize, ticks);
    assert_eq!(msgs.len(), ticks, "one /osc message per 1 kHz tick");
    let first = &msgs[0].value;
    assert_eq!(first["utime"].as_i64(), Some(0), "the first tick is logged");
    let names: Vec<&str> = first["tracking_data_names"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|n| n.as_str())
        .collect();
    assert!(
        names.contains(&"pelvis_position") && names.contains(&"foot_left"),
        "{names:?}"
    );
    let mut states: Vec<i64> = msgs
        .iter()
        .filter_map(|m| m.value["fsm_state"].as_i64())
        .collect();
    states.dedup();
    assert_eq!(states, vec![0, 1], "CROUCH then FLIGHT");
    for w in msgs.windows(2) {
        let (a, b) = (w[0].value["utime"].as_i64(), w[1].value["utime"].as_i64());
        assert_eq!(b.unwrap() - a.unwrap(), 1000, "ticks 1 ms apart");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
