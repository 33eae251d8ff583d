//! `output_model = "robot"` ([`MeasuredOutputs`]): the OSC's outputs `y`, `ẏ` measured on
//! Cassie's spring model at the full state while the QP stays on the fixed-spring model.

use ctl::control::osc::measured_outputs::MeasuredOutputs;
use ctl::control::osc::objective::{Objective, ObjectiveKind, Reference};
use ctl::control::osc::{Osc, OscSettings, TickInput};
use ctl::model::constraints::BodyPoint;
use ctl::model::{kinematics, Data, Model};
use nalgebra::{DVector, Vector3};

fn model(file: &str) -> Model {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let robot = ctl::config::load_robot(root.join("robots").join(file)).expect("robot loads");
    ctl::task::build_model(&robot).expect("model builds")
}

/// Foot relative to pelvis, pelvis orientation, left toe angle (Table 4.1 kinds) on `m`.
fn objectives(m: &Model) -> Vec<Objective> {
    let point = |f: &str| BodyPoint::new(m, f, &Vector3::zeros()).expect("frame");
    let body = |j: &str| m.joint_body(j).expect("joint");
    let toe = &m.bodies[body("toe_left")];
    let pelvis = m.frame_id("pelvis").expect("pelvis");
    let kinds = [
        ObjectiveKind::Translational {
            point: point("toe_left"),
            relative_to: vec![point("pelvis")],
        },
        ObjectiveKind::Rotational {
            body: m.frames[pelvis].body,
            r_bf: m.frames[pelvis]
                .x_bf
                .rotation
                .to_rotation_matrix()
                .into_inner(),
        },
        ObjectiveKind::Joint {
            coords: vec![(toe.q_idx, toe.v_idx)],
        },
    ];
    kinds
        .into_iter()
        .enumerate()
        .map(|(k, kind)| {
            let dim = if matches!(kind, ObjectiveKind::Joint { .. }) {
                1
            } else {
                3
            };
            Objective {
                name: format!("o{k}"),
                kind,
                w: DVector::repeat(dim, 1.0),
                kp: DVector::repeat(dim, 10.0),
                kd: DVector::repeat(dim, 1.0),
                yaw_frame: None,
            }
        })
        .collect()
}

/// A crouched, moving state of the spring model and the same state on the fixed model (springs
/// dropped), with knee spring deflection `dk` and rate `dk_dot`.
fn states(spr: &Model, fix: &Model, dk: f64, dk_dot: f64) -> [DVector<f64>; 4] {
    let joints = [
        ("hip_pitch_left", 0.6),
        ("knee_left", -1.4),
        ("ankle_joint_left", 1.6),
        ("toe_left", -1.5),
        ("hip_roll_left", 0.05),
        ("knee_joint_left", dk),
    ];
    let mut q = spr.neutral();
    let mut v = DVector::zeros(spr.nv);
    q[0] = (0.2f64).cos();
    q[2] = (0.2f64).sin(); // pelvis pitched 0.4 rad
    for (k, (name, val)) in joints.iter().enumerate() {
        let b = &spr.bodies[spr.joint_body(name).expect("joint")];
        q[b.q_idx] = *val;
        v[b.v_idx] = if *name == "knee_joint_left" {
            dk_dot
        } else {
            0.3 * (k as f64 + 1.0)
        };
    }
    v[1] = 0.7; // pitch rate
    v[3] = 0.5;
    let map = |names: &[String], from_names: &[String], x: &DVector<f64>| {
        DVector::from_iterator(
            names.len(),
            names.iter().map(|n| {
                let i = from_names.iter().position(|f| f == n).expect("shared name");
                x[i]
            }),
        )
    };
    let qf = map(&fix.q_names, &spr.q_names, &q);
    let vf = map(&fix.v_names, &spr.v_names, &v);
    [q, v, qf, vf]
}

fn osc(fix: &Model) -> Osc {
    let settings = OscSettings {
        w_input: 1e-6,
        w_accel: DVector::repeat(fix.nv, 1e-4),
        w_lambda: 1e-5,
        mu: 0.6,
        w_soft_constraint: None,
        torque_speed_bounds: false,
    };
    Osc::new(
        fix.clone(),
        settings,
        objectives(fix),
        vec![],
        vec![],
        vec![],
    )
}

fn input(n: usize) -> TickInput {
    let r = |len: usize, dim: usize| Reference {
        y: DVector::from_fn(len, |i, _| if len == 4 && i == 0 { 1.0 } else { 0.1 }),
        ydot: DVector::zeros(dim),
        yddot: DVector::zeros(dim),
    };
    TickInput {
        references: vec![Some(r(3, 3)), Some(r(4, 3)), Some(r(1, 1))],
        weight_scale: vec![1.0; n],
        kd_scale: vec![1.0; n],
        vel_err: vec![None; n],
        contacts_active: vec![],
        lambda_des: vec![],
    }
}

#[test]
fn with_springs_at_rest_the_robot_model_outputs_equal_the_controller_models() {
    let (spr, fix) = (model("cassie.toml"), model("cassie_fixed_springs.toml"));
    let [q, v, qf, vf] = states(&spr, &fix, 0.0, 0.0);
    let mut a = osc(&fix);
    let inp = input(3);
    a.update(&qf, &vf, &inp);
    let before: Vec<_> = a.evaluations().to_vec();
    let mut mo = MeasuredOutputs::new(spr.clone(), objectives(&spr));
    mo.apply(&mut a, &q, &v, &inp);
    for (b, e) in before.iter().zip(a.evaluations()) {
        assert!((&b.y - &e.y).amax() < 1e-12, "y {} vs {}", b.y, e.y);
        assert!(
            (&b.ydot - &e.ydot).amax() < 1e-12,
            "ydot {} vs {}",
            b.ydot,
            e.ydot
        );
        assert!((&b.err - &e.err).amax() < 1e-12);
        assert_eq!(b.j, e.j, "the Jacobian stays the controller model's");
    }
}

#[test]
fn a_deflected_knee_spring_moves_the_measured_foot_and_its_error() {
    let (spr, fix) = (model("cassie.toml"), model("cassie_fixed_springs.toml"));
    let (dk, dk_dot) = (-0.1, -2.0);
    let [q, v, qf, vf] = states(&spr, &fix, dk, dk_dot);
    let mut a = osc(&fix);
    let inp = input(3);
    a.update(&qf, &vf, &inp);
    let rigid = a.evaluations()[0].clone();
    let mut mo = MeasuredOutputs::new(spr.clone(), objectives(&spr));
    mo.apply(&mut a, &q, &v, &inp);
    let e = &a.evaluations()[0];

    // The spring model's own forward kinematics, computed independently.
    let mut d = Data::new(&spr);
    kinematics::forward_velocity(&spr, &mut d, &q, &v);
    let toe = BodyPoint::new(&spr, "toe_left", &Vector3::zeros()).expect("toe");
    let pelvis = BodyPoint::new(&spr, "pelvis", &Vector3::zeros()).expect("pelvis");
    let y = toe.position(&d) - pelvis.position(&d);
    assert!((Vector3::new(e.y[0], e.y[1], e.y[2]) - y).amax() < 1e-12);
    // 0.1 rad at the knee spring moves the toe by centimetres relative to the pelvis, and
    // the spring's rate shows in ẏ.
    let shift = (&e.y - &rigid.y).norm();
    assert!((0.02..0.1).contains(&shift), "foot moved {shift} m");
    assert!(
        (&e.ydot - &rigid.ydot).norm() > 0.2,
        "ẏ {} vs {}",
        e.ydot,
        rigid.ydot
    );
    // The error follows the measured output: y_des - y.
    let r = inp.references[0].as_ref().expect("reference");
    assert!((&e.err - (&r.y - &e.y)).amax() < 1e-12);
    // Orientation and the toe angle do not depend on the spring.
    for k in 1..3 {
        let (b, m) = (&mo_free(&fix, &qf, &vf, &inp)[k], &a.evaluations()[k]);
        assert!((&b.y - &m.y).amax() < 1e-12);
    }
}

fn mo_free(
    fix: &Model,
    qf: &DVector<f64>,
    vf: &DVector<f64>,
    inp: &TickInput,
) -> Vec<ctl::control::osc::objective::Evaluated> {
    let mut a = osc(fix);
    a.update(qf, vf, inp);
    a.evaluations().to_vec()
}
