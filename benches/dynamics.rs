//! Per-call cost of the rigid-body algorithms for Cassie (springs, nv = 22) and the Panda (nv = 7),
//! on 64 random states, comparable with `shared/design/perf-anchors.md` section 1 (Pinocchio).
//! `osc_bundle` = velocity kinematics + CRBA + bias + 6-row Jacobian and J̇v of 5 (Cassie) or
//! 2 (Panda) frames, the kinematics and dynamics of one OSC tick.

use criterion::{criterion_group, criterion_main, Criterion};
use ctl::model::{self, BaseKind, Data, Model};
use nalgebra::{DMatrix, DVector};
use std::hint::black_box;

fn load(urdf: &str, base: BaseKind) -> Model {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("robots/urdf")
        .join(urdf);
    model::urdf::from_urdf_file(&path, base).expect("robot URDF")
}

fn states(m: &Model) -> Vec<(DVector<f64>, DVector<f64>, DVector<f64>)> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    (0..64)
        .map(|_| {
            let mut q = DVector::from_fn(m.nq, |_, _| rng.random_range(-1.0..1.0));
            model::integrate::normalize(m, &mut q);
            let v = DVector::from_fn(m.nv, |_, _| rng.random_range(-2.0..2.0));
            let t = DVector::from_fn(m.nv, |_, _| rng.random_range(-10.0..10.0));
            (q, v, t)
        })
        .collect()
}

fn bench_robot(c: &mut Criterion, name: &str, m: &Model, frames: &[&str]) {
    let mut d = Data::new(m);
    let xs = states(m);
    let fids: Vec<usize> = frames
        .iter()
        .map(|f| m.frame_id(f).expect("frame"))
        .collect();
    let mut jac = DMatrix::zeros(6 * fids.len(), m.nv);
    let mut g = c.benchmark_group(name);
    let mut i = 0usize;
    let mut next = || {
        i = (i + 1) % xs.len();
        &xs[i]
    };
    g.bench_function("fk_position", |b| {
        b.iter(|| {
            let (q, _, _) = next();
            model::kinematics::forward_position(m, &mut d, q);
            black_box(d.p_wb[0]);
        })
    });
    g.bench_function("fk_velocity", |b| {
        b.iter(|| {
            let (q, v, _) = next();
            model::kinematics::forward_velocity(m, &mut d, q, v);
            black_box(d.acc_bias[0]);
        })
    });
    g.bench_function("frame_jacobians", |b| {
        b.iter(|| {
            let (q, _, _) = next();
            model::kinematics::forward_position(m, &mut d, q);
            for (k, &f) in fids.iter().enumerate() {
                model::jacobian::frame(m, &d, f, &mut jac, 6 * k);
            }
            black_box(jac[(0, 0)]);
        })
    });
    g.bench_function("crba", |b| {
        b.iter(|| {
            let (q, _, _) = next();
            black_box(model::crba::crba(m, &mut d, q)[(0, 0)]);
        })
    });
    g.bench_function("rnea", |b| {
        b.iter(|| {
            let (q, v, t) = next();
            black_box(model::rnea::rnea(m, &mut d, q, v, t)[0]);
        })
    });
    g.bench_function("aba", |b| {
        b.iter(|| {
            let (q, v, t) = next();
            black_box(model::aba::aba(m, &mut d, q, v, t)[0]);
        })
    });
    g.bench_function("osc_bundle", |b| {
        b.iter(|| {
            let (q, v, _) = next();
            model::kinematics::forward_velocity(m, &mut d, q, v);
            model::crba::crba_at(m, &mut d);
            model::rnea::rnea_at(m, &mut d, v, None, true);
            let mut acc = 0.0;
            for (k, &f) in fids.iter().enumerate() {
                model::jacobian::frame(m, &d, f, &mut jac, 6 * k);
                let fr = &m.frames[f];
                let p = model::jacobian::point_world(&d, fr.body, &fr.x_bf.translation.vector);
                acc += model::jacobian::point_jdot_v(&d, fr.body, &p).x;
                acc += model::jacobian::angular_jdot_v(&d, fr.body).x;
            }
            black_box(acc);
        })
    });
    g.finish();
}

fn dynamics(c: &mut Criterion) {
    let cassie = load("cassie_v2_dynamic_motions.urdf", BaseKind::Floating);
    let frames = [
        "pelvis",
        "toe_left",
        "toe_right",
        "thigh_left",
        "heel_spring_left",
    ];
    bench_robot(c, "cassie_nv22", &cassie, &frames);
    let cassie18 = load("cassie_fixed_springs.urdf", BaseKind::Floating);
    bench_robot(c, "cassie_nv18", &cassie18, &frames);
    let panda = load("panda_arm.urdf", BaseKind::Fixed);
    bench_robot(c, "panda", &panda, &["panda_link7", "panda_link8"]);
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(300))
        .measurement_time(std::time::Duration::from_secs(1)).sample_size(30);
    targets = dynamics
}
criterion_main!(benches);
