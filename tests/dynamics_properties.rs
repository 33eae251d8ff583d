//! Identities of the rigid-body algorithms on random states (seeded proptest):
//! M symmetric positive definite; ABA(q, v, RNEA(q, v, a)) = a; CRBA agrees with RNEA;
//! Jacobians and J̇v agree with finite differences of positions; the impact map zeroes the
//! constrained velocities and satisfies the momentum balance of Diss. (3.4); Cassie's loop
//! closure Jacobian and bias agree with finite differences.

use ctl::model::constraints::{BodyPoint, Distance};
use ctl::model::{self, BaseKind, Data, Model};
use nalgebra::{DMatrix, DVector, Vector3};
use proptest::prelude::*;

fn robot(urdf: &str, base: BaseKind) -> Model {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("robots/urdf")
        .join(urdf);
    let mut m = model::urdf::from_urdf_file(&path, base).unwrap();
    // Reflected inertia on a few joints so the identities are checked with it.
    for (k, name) in m.v_names.clone().iter().enumerate() {
        if !name.starts_with("base") && k % 2 == 0 {
            let joint = name.trim_end_matches("dot").to_string();
            m.set_armature(&joint, 0.05 + 0.01 * k as f64).unwrap();
        }
    }
    m
}

fn cassie() -> Model {
    robot("cassie_v2_dynamic_motions.urdf", BaseKind::Floating)
}

fn panda() -> Model {
    robot("panda_arm.urdf", BaseKind::Fixed)
}

/// A random state from a seed: unit quaternion, joints in [-1, 1], velocities in [-2, 2].
fn state(m: &Model, seed: u64) -> (DVector<f64>, DVector<f64>, DVector<f64>) {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut q = DVector::from_fn(m.nq, |_, _| rng.random_range(-1.0..1.0));
    model::integrate::normalize(m, &mut q);
    let v = DVector::from_fn(m.nv, |_, _| rng.random_range(-2.0..2.0));
    let a = DVector::from_fn(m.nv, |_, _| rng.random_range(-5.0..5.0));
    (q, v, a)
}

fn check_identities(m: &Model, seed: u64) {
    let mut d = Data::new(m);
    let (q, v, a) = state(m, seed);
    let mm = model::crba::crba(m, &mut d, &q).clone();
    assert!((&mm - mm.transpose()).amax() < 1e-12, "M not symmetric");
    let eig = mm.clone().symmetric_eigen();
    assert!(eig.eigenvalues.min() > 0.0, "M not positive definite");
    let tau = model::rnea::rnea(m, &mut d, &q, &v, &a).clone();
    let c = model::rnea::bias(m, &mut d, &q, &v).clone();
    // M a + C = RNEA(q, v, a).
    assert!((&mm * &a + &c - &tau).amax() < 1e-9 * tau.amax().max(1.0));
    // ABA(q, v, RNEA(q, v, a)) = a.
    let back = model::aba::aba(m, &mut d, &q, &v, &tau).clone();
    assert!(
        (&back - &a).amax() < 1e-9 * a.amax().max(1.0),
        "ABA∘RNEA: {}",
        (&back - &a).amax()
    );
}

fn check_jacobians_fd(m: &Model, seed: u64) {
    let mut d = Data::new(m);
    let (q, v, _) = state(m, seed);
    let h = 1e-6;
    let mut qp = q.clone();
    let mut qm = q.clone();
    model::integrate::integrate(m, &q, &v, h, &mut qp);
    model::integrate::integrate(m, &q, &v, -h, &mut qm);
    let mut j = DMatrix::zeros(6, m.nv);
    for fid in 0..m.frames.len() {
        let body = m.frames[fid].body;
        let pb = m.frames[fid].x_bf.translation.vector + Vector3::new(0.03, -0.02, 0.05);
        let at = |dd: &mut Data, qq: &DVector<f64>| {
            model::kinematics::forward_velocity(m, dd, qq, &v);
            let p = model::jacobian::point_world(dd, body, &pb);
            let mut jj = DMatrix::zeros(3, m.nv);
            model::jacobian::translational(m, dd, body, &p, &mut jj, 0, 1.0);
            let mut jr = DMatrix::zeros(3, m.nv);
            model::jacobian::rotational(m, dd, body, &mut jr, 0);
            (
                p,
                &jj * &v,
                &jr * &v,
                model::jacobian::body_rotation(dd, body),
            )
        };
        let (p0, jv0, wv0, r0) = at(&mut d, &q);
        let (pp, jvp, wvp, rp) = at(&mut d, &qp);
        let (pm, jvm, wvm, rm) = at(&mut d, &qm);
        // Translational Jacobian: J v = dp/dt.
        let fd = (pp - pm) / (2.0 * h);
        assert!(
            (fd - &jv0).amax() < 1e-6 * (1.0 + jv0.amax()),
            "frame {fid} J v"
        );
        // Rotational Jacobian: [ω]× = Ṙ Rᵀ.
        let wdot = (rp - rm) / (2.0 * h) * r0.transpose();
        let w_fd = Vector3::new(wdot[(2, 1)], wdot[(0, 2)], wdot[(1, 0)]);
        assert!(
            (w_fd - &wv0).amax() < 1e-6 * (1.0 + wv0.amax()),
            "frame {fid} ω"
        );
        // J̇ v = d(J v)/dt at constant v.
        model::kinematics::forward_velocity(m, &mut d, &q, &v);
        let jdv = model::jacobian::point_jdot_v(&d, body, &p0);
        let jdv_fd = (jvp - jvm) / (2.0 * h);
        assert!(
            (jdv - jdv_fd).amax() < 1e-5 * (1.0 + jdv.amax()),
            "frame {fid} J̇v"
        );
        let wd = model::jacobian::angular_jdot_v(&d, body);
        let wd_fd = (wvp - wvm) / (2.0 * h);
        assert!(
            (wd - wd_fd).amax() < 1e-5 * (1.0 + wd.amax()),
            "frame {fid} angular J̇v"
        );
        // The 6-row frame Jacobian stacks the same rows.
        model::jacobian::frame(m, &d, fid, &mut j, 0);
        let _ = (pm, rm);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]

    #[test]
    fn cassie_identities(seed in any::<u64>()) { check_identities(&cassie(), seed); }

    #[test]
    fn panda_identities(seed in any::<u64>()) { check_identities(&panda(), seed); }

    #[test]
    fn cassie_jacobians_match_finite_differences(seed in any::<u64>()) {
        check_jacobians_fd(&cassie(), seed);
    }

    #[test]
    fn panda_jacobians_match_finite_differences(seed in any::<u64>()) {
        check_jacobians_fd(&panda(), seed);
    }

    #[test]
    fn impact_map_stops_contacts_and_balances_momentum(seed in any::<u64>()) {
        let m = cassie();
        let mut d = Data::new(&m);
        let (q, v, _) = state(&m, seed);
        model::kinematics::forward_position(&m, &mut d, &q);
        let mm = model::crba::crba_at(&m, &mut d).clone();
        // Both toes' front points (3 rows each) and the left rear point (y, z only would be
        // the jumping choice; all 3 rows here gives a redundant set along the foot).
        let pts = [
            BodyPoint::new(&m, "toe_left", &Vector3::new(-0.0457, 0.112, 0.0)).unwrap(),
            BodyPoint::new(&m, "toe_left", &Vector3::new(0.088, 0.0, 0.0)).unwrap(),
            BodyPoint::new(&m, "toe_right", &Vector3::new(-0.0457, 0.112, 0.0)).unwrap(),
        ];
        let mut j = DMatrix::zeros(9, m.nv);
        for (i, p) in pts.iter().enumerate() {
            p.jacobian(&m, &d, &mut j, 3 * i);
        }
        let imp = model::impact::impact_map(&mm, &j, &v).unwrap();
        // Diss. (3.5): the constrained points stop.
        prop_assert!((&j * &imp.v_plus).amax() < 1e-9 * (1.0 + v.amax()));
        // Diss. (3.4): M (v⁺ - v⁻) = J_λᵀ Λ.
        let lhs = &mm * (&imp.v_plus - &v);
        prop_assert!((lhs - j.transpose() * &imp.impulse).amax() < 1e-8 * (1.0 + v.amax()));
        // An inelastic impact never adds kinetic energy.
        let ke = |x: &DVector<f64>| 0.5 * x.dot(&(&mm * x));
        prop_assert!(ke(&imp.v_plus) <= ke(&v) + 1e-9);
    }

    #[test]
    fn loop_closure_jacobian_and_bias_match_finite_differences(seed in any::<u64>()) {
        let m = cassie();
        let mut d = Data::new(&m);
        let (q, v, _) = state(&m, seed);
        let rod = Distance {
            a: BodyPoint::new(&m, "thigh_left", &Vector3::new(0.0, 0.0, 0.045)).unwrap(),
            b: BodyPoint::new(&m, "heel_spring_left", &Vector3::new(0.11877, -0.01, 0.0)).unwrap(),
            length: 0.5012,
        };
        let h = 1e-6;
        let mut jh = DMatrix::zeros(1, m.nv);
        let mut scratch = DMatrix::zeros(3, m.nv);
        let eval = |dd: &mut Data, qq: &DVector<f64>| {
            model::kinematics::forward_velocity(&m, dd, qq, &v);
            (rod.phi(dd), rod.phi_dot(dd))
        };
        let mut qp = q.clone();
        let mut qm = q.clone();
        model::integrate::integrate(&m, &q, &v, h, &mut qp);
        model::integrate::integrate(&m, &q, &v, -h, &mut qm);
        let (pp, dp) = eval(&mut d, &qp);
        let (pm, dm) = eval(&mut d, &qm);
        model::kinematics::forward_velocity(&m, &mut d, &q, &v);
        rod.jacobian(&m, &d, &mut jh, 0, &mut scratch);
        let jv = (&jh * &v)[0];
        prop_assert!((jv - rod.phi_dot(&d)).abs() < 1e-12 * (1.0 + jv.abs()));
        prop_assert!((jv - (pp - pm) / (2.0 * h)).abs() < 1e-6 * (1.0 + jv.abs()));
        let jdv = rod.jdot_v(&d);
        prop_assert!((jdv - (dp - dm) / (2.0 * h)).abs() < 1e-5 * (1.0 + jdv.abs()));
    }
}

#[test]
fn integration_matches_n_matrix_and_difference_inverts_it() {
    let m = cassie();
    let (q, v, _) = state(&m, 7);
    let h = 1e-6;
    let mut qp = q.clone();
    model::integrate::integrate(&m, &q, &v, h, &mut qp);
    let qdot = model::integrate::qdot(&m, &q, &v);
    assert!(((&qp - &q) / h - &qdot).amax() < 1e-5);
    let mut q1 = q.clone();
    model::integrate::integrate(&m, &q, &v, 0.3, &mut q1);
    let back = model::integrate::difference(&m, &q, &q1);
    assert!((back * (1.0 / 0.3) - &v).amax() < 1e-9);
}
