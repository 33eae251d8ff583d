//! One impact-invariant projection at Cassie size (controller model, nv = 18): a single-foot
//! landing with J_λ = both feet + both loop closures (14 rows), J_h = stance foot + loops
//! (8 rows), J_y = pelvis pose, swing foot, toe and hip yaw angles (12 rows). `update` is one OSC
//! tick's share: Cholesky of M, M⁻¹J_λᵀ, the constrained least squares (4.4)-(4.6) and the
//! projected error (4.7)-(4.12).

#![allow(non_snake_case)]

use criterion::{criterion_group, criterion_main, Criterion};
use ctl::control::osc::impact_invariant::{
    Capacity, ImpactInput, ImpactInvariant, ImpactSettings, ImpactTiming,
};
use ctl::model::constraints::{BodyPoint, Distance};
use ctl::model::{crba, jacobian, kinematics, Data};
use nalgebra::{DMatrix, DVector, Vector3};
use rand::{Rng, SeedableRng};
use std::hint::black_box;

type Case = (
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    DVector<f64>,
    DVector<f64>,
);

fn cases() -> Vec<Case> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let robot = ctl::config::load_robot(root.join("robots/cassie_fixed_springs.toml")).unwrap();
    let m = ctl::task::build_model(&robot).unwrap();
    let mut d = Data::new(&m);
    let mut q = m.neutral();
    for (name, x) in robot.pose("standing").unwrap() {
        q[m.q_index(&name).unwrap()] = x;
    }
    let p =
        |f: &str, x: f64, y: f64, z: f64| BodyPoint::new(&m, f, &Vector3::new(x, y, z)).unwrap();
    let toes = [
        p("toe_left", -0.0457, 0.112, 0.0),
        p("toe_left", 0.088, 0.0, 0.0),
        p("toe_right", -0.0457, 0.112, 0.0),
        p("toe_right", 0.088, 0.0, 0.0),
    ];
    let loops = [
        Distance {
            a: p("thigh_left", 0.0, 0.0, 0.045),
            b: p("heel_spring_left", 0.11877, -0.01, 0.0),
            length: 0.5012,
        },
        Distance {
            a: p("thigh_right", 0.0, 0.0, -0.045),
            b: p("heel_spring_right", 0.11877, -0.01, 0.0),
            length: 0.5012,
        },
    ];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    (0..32)
        .map(|_| {
            let v = DVector::from_fn(18, |_, _| rng.random_range(-1.0..1.0));
            kinematics::forward_velocity(&m, &mut d, &q, &v);
            let M = crba::crba_at(&m, &mut d).clone();
            let mut J_l = DMatrix::zeros(14, 18);
            let mut scratch = DMatrix::zeros(3, 18);
            for (i, t) in toes.iter().enumerate() {
                t.jacobian(&m, &d, &mut J_l, 3 * i);
            }
            for (i, l) in loops.iter().enumerate() {
                l.jacobian(&m, &d, &mut J_l, 12 + i, &mut scratch);
            }
            let J_h = J_l.rows(6, 8).into_owned();
            let mut J_y = DMatrix::zeros(12, 18);
            jacobian::frame(&m, &d, m.frame_id("pelvis").unwrap(), &mut J_y, 0);
            toes[1].jacobian(&m, &d, &mut J_y, 6);
            for r in 0..3 {
                let rel = J_y.row(6 + r) - J_y.row(3 + r);
                J_y.set_row(6 + r, &rel);
            }
            for (r, j) in ["toe_left", "hip_yaw_left", "hip_yaw_right"]
                .iter()
                .enumerate()
            {
                J_y[(9 + r, m.joint_v_index(j).unwrap())] = 1.0;
            }
            let err = DVector::from_fn(12, |_, _| rng.random_range(-1.0..1.0));
            (M, J_y, J_l, J_h, v, err)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let xs = cases();
    let capacity = Capacity {
        nv: 18,
        max_ny: 12,
        max_nlambda: 14,
        max_nh: 8,
    };
    let mut ii = ImpactInvariant::new(ImpactSettings::default(), capacity).unwrap();
    let mut g = c.benchmark_group("impact_invariant");
    for (name, nh) in [("cassie_update", 8), ("cassie_update_no_jh", 0)] {
        let mut i = 0usize;
        g.bench_function(name, |b| {
            b.iter(|| {
                i = (i + 1) % xs.len();
                let (M, J_y, J_l, J_h, v, err) = &xs[i];
                let input = ImpactInput {
                    mass: M.as_view(),
                    j_y: J_y.as_view(),
                    j_lambda: J_l.as_view(),
                    j_h: J_h.rows(0, nh),
                    v: v.as_view(),
                    ydot_err: err.as_view(),
                };
                let status = ii.update(&ImpactTiming::at(1.0, 1.0), &input).unwrap();
                black_box((status, ii.ydot_error()[0]));
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
