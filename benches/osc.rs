//! One OSC tick (kinematics + dynamics + objectives + QP build + dense QP solve, warm-started)
//! for Cassie standing (`tasks/cassie_stand.toml`: 4 toe contacts with soft no-slip, 2 loop
//! closures, pelvis position + orientation; 54 variables) and for the Panda (7 joints, an
//! end-effector position objective and a joint-2 objective, no contacts; the tray OSC's shape
//! without the force term). Compare with perf-anchors.md §3 (OSQP 119 µs at dairlib's
//! tolerance, ProxQP 68-79 µs, clarabel ~400 µs on the 42-variable Cassie QP alone).

use criterion::{criterion_group, criterion_main, Criterion};
use ctl::control::osc::objective::{Objective, ObjectiveKind, Reference};
use ctl::control::osc::qp::OscQpSolver;
use ctl::control::osc::{Osc, OscActuator, OscSettings, TickInput};
use ctl::model::constraints::BodyPoint;
use ctl::plant::Plant;
use ctl::task::controller::Controller;
use nalgebra::{DVector, Vector3};
use std::hint::black_box;

fn cassie(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/cassie_stand.toml");
    let task = ctl::config::load_task(&path, &[]).expect("task");
    let m = ctl::task::build_sim_model(&task).expect("model");
    let (q, v) = ctl::task::initial_state(&task, &m).expect("state");
    let world = ctl::task::build_world(&task, m).expect("world");
    let acts: Vec<String> = task
        .robot
        .actuators
        .iter()
        .map(|a| a.name.clone())
        .collect();
    let mut ctrl = ctl::task::osc::build(&task, &world.model.q_names, &world.model.v_names, &acts)
        .expect("osc");
    let sim = ctl::sim::Simulator::new(world, q, v).expect("sim");
    let mut obs = sim.observe();
    let mut k = 0u64;
    c.bench_function("osc_tick_cassie_standing", |b| {
        b.iter(|| {
            // A slowly changing state so the warm start sees realistic changes.
            k += 1;
            obs.v[0] = 1e-3 * ((k % 100) as f64 - 50.0);
            black_box(ctrl.tick(&obs)[0]);
        })
    });
}

fn panda(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/panda.toml");
    let robot = ctl::config::load_robot(&path).expect("robot");
    let m = ctl::task::build_model(&robot).expect("model");
    let ee = BodyPoint::new(&m, "panda_link7", &Vector3::new(0.0, 0.0, 0.107)).expect("frame");
    let j2 = m.joint_body("panda_joint2").expect("joint");
    let objectives = vec![
        Objective {
            name: "end_effector".into(),
            kind: ObjectiveKind::Translational {
                point: ee,
                relative_to: Vec::new(),
            },
            w: DVector::from_element(3, 10.0),
            kp: DVector::from_element(3, 100.0),
            kd: DVector::from_element(3, 20.0),
            yaw_frame: None,
        },
        Objective {
            name: "elbow".into(),
            kind: ObjectiveKind::Joint {
                coords: vec![(m.bodies[j2].q_idx, m.bodies[j2].v_idx)],
            },
            w: DVector::from_element(1, 1.0),
            kp: DVector::from_element(1, 50.0),
            kd: DVector::from_element(1, 10.0),
            yaw_frame: None,
        },
    ];
    let acts: Vec<OscActuator> = robot
        .actuators
        .iter()
        .map(|a| OscActuator {
            v_idx: m.joint_v_index(&a.joint).expect("joint"),
            u_min: -a.u_max,
            u_max: a.u_max,
            motor: None,
        })
        .collect();
    let settings = OscSettings {
        w_input: 1e-6,
        w_accel: DVector::from_element(m.nv, 1e-4),
        w_lambda: 1e-5,
        mu: 0.6,
        w_soft_constraint: None,
        torque_speed_bounds: false,
    };
    let mut q = m.neutral();
    for (name, x) in robot.pose("home").unwrap_or_default() {
        if let Ok(i) = m.q_index(&name) {
            q[i] = x;
        }
    }
    let mut v = DVector::zeros(m.nv);
    let mut osc = Osc::new(m, settings, objectives, vec![], vec![], acts);
    let input = TickInput {
        references: vec![
            Some(Reference {
                y: DVector::from_vec(vec![0.55, 0.0, 0.45]),
                ydot: DVector::zeros(3),
                yddot: DVector::zeros(3),
            }),
            Some(Reference {
                y: DVector::from_vec(vec![q[1]]),
                ydot: DVector::zeros(1),
                yddot: DVector::zeros(1),
            }),
        ],
        weight_scale: vec![1.0; 2],
        kd_scale: vec![1.0; 2],
        vel_err: vec![None; 2],
        contacts_active: vec![],
        lambda_des: vec![],
    };
    let mut solver = OscQpSolver::new().expect("solver");
    let mut k = 0u64;
    c.bench_function("osc_tick_panda", |b| {
        b.iter(|| {
            k += 1;
            v[0] = 1e-3 * ((k % 100) as f64 - 50.0);
            osc.update(&q, &v, &input);
            osc.build(&v, &input);
            let x = solver.solve(&mut osc.qp).expect("solved");
            black_box(osc.read_solution(x.as_slice(), &input)[0]);
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(300))
        .measurement_time(std::time::Duration::from_secs(2)).sample_size(30);
    targets = cassie, panda
}
criterion_main!(benches);
