//! Tests of the tray LCS (Diss. §5.4.1): contact geometry and Jacobians against finite
//! differences, the quaternion maps, the linearisation against the nonlinear step, and the
//! LCS's one-step prediction (its LCP solved with Lemke) against an independently solved rigid
//! Anitescu step: the velocity v⁺ of Anitescu's time-stepping is the unique minimiser of
//! ½(v − v_free)ᵀM(v − v_free) s.t. φ/dt + (J_n + μJ_t,j) v ≥ 0 (its KKT conditions are the
//! LCS rows of c3.md §1.4), solved here with Clarabel from M, f and the contact Jacobians,
//! without any of the LCS matrices D, E, F, H, c.

use super::contact_geometry::*;
use super::lcs_factory::{contact_frame, ContactModel};
use super::tray::{tray_target, TrayModel, NQ, NU, NV, NX};
use crate::control::qp::{solve_reference, DenseQp, QpStatus};
use nalgebra::{DMatrix, DVector, Matrix3, UnitQuaternion, Vector3, Vector4};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const G: f64 = 9.81;

/// Table 5.2 numbers and the contact points of c3.md §7.1 (supports on the 0.479 m tops of
/// `tasks/tray_rest.toml`).
pub(crate) fn model() -> TrayModel {
    let (m, r, l) = (1.0, 0.228, 0.022);
    let ixx = m * (3.0 * r * r + l * l) / 12.0;
    TrayModel {
        ee_mass: 0.37,
        tray_mass: m,
        tray_inertia: Vector3::new(ixx, ixx, m * r * r / 2.0),
        tray_radius: r,
        tray_half_length: l / 2.0,
        ee_points: vec![
            Vector3::new(0.0725, 0.0, 0.004),
            Vector3::new(-0.03625, 0.06278, 0.004),
            Vector3::new(-0.03625, -0.06278, 0.004),
        ],
        support_points: vec![
            Vector3::new(0.6, 0.15, 0.478),
            Vector3::new(0.7, 0.15, 0.478),
            Vector3::new(0.6, -0.15, 0.478),
            Vector3::new(0.7, -0.15, 0.478),
        ],
        point_radius: 0.001,
        wall: None,
        mu_ee: 0.6,
        mu_supports: 0.1,
        mu_wall: 1.0,
        friction_directions: 2,
        contact_model: ContactModel::Anitescu,
        gravity: G,
        contact_cutoff: None,
    }
}

/// A state: ee position, tray quaternion, tray position, velocities.
fn state(ee: [f64; 3], quat: UnitQuaternion<f64>, tray: [f64; 3], v: [f64; 9]) -> DVector<f64> {
    let mut x = DVector::zeros(NX);
    x.rows_mut(0, 3).copy_from_slice(&ee);
    x[3] = quat.w;
    x[4] = quat.i;
    x[5] = quat.j;
    x[6] = quat.k;
    x.rows_mut(7, 3).copy_from_slice(&tray);
    x.rows_mut(NQ, NV).copy_from_slice(&v);
    x
}

/// Positions after moving along v for time h exactly (quaternion by the exponential map).
fn advance(q: &DVector<f64>, v: &DVector<f64>, h: f64) -> DVector<f64> {
    let mut out = q.clone();
    for i in 0..3 {
        out[i] += h * v[i];
        out[7 + i] += h * v[6 + i];
    }
    let w = Vector3::new(v[3], v[4], v[5]);
    let cur = unit_quaternion(&Vector4::new(q[3], q[4], q[5], q[6]));
    let next = UnitQuaternion::from_scaled_axis(w * h) * cur;
    out[3] = next.w;
    out[4] = next.i;
    out[5] = next.j;
    out[6] = next.k;
    out
}

fn rand_unit(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if v.norm() > 0.1 && v.norm() < 1.0 {
            return v.normalize();
        }
    }
}

#[test]
fn contact_frame_is_drakes_make_from_one_vector() {
    let r = contact_frame(&Vector3::new(0.0, 0.0, 1.0));
    assert!((r.column(1) - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-15);
    assert!((r.column(2) - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-15);
    let r = contact_frame(&Vector3::new(0.0, 0.0, -1.0));
    assert!((r.column(1) - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-15);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..50 {
        let n = rand_unit(&mut rng);
        let r = contact_frame(&n);
        assert!((r.transpose() * r - Matrix3::identity()).amax() < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        assert!((r.column(0) - n).norm() < 1e-15);
    }
}

#[test]
fn sphere_cylinder_distance_normal_and_witnesses() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let (rr, h, rad) = (0.228, 0.011, 0.001);
    for trial in 0..400 {
        let rot =
            UnitQuaternion::from_scaled_axis(rand_unit(&mut rng) * rng.random_range(0.0..0.6));
        let cyl = Cylinder {
            center: Vector3::new(0.6, 0.05, 0.49),
            rotation: rot.to_rotation_matrix().into_inner(),
            radius: rr,
            half_length: h,
        };
        // Body-frame points in every regime: inside, above/below caps, beside, near the rim.
        let pb = Vector3::new(
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.04..0.04),
        );
        let p = cyl.center + cyl.rotation * pb;
        let g = sphere_cylinder(&p, rad, &cyl);
        // Witnesses: A's is the sphere point along −n; their difference is φ n.
        assert!(
            (g.on_a - g.on_b - g.normal * g.phi).norm() < 1e-12,
            "trial {trial}"
        );
        assert!((g.normal.norm() - 1.0).abs() < 1e-12);
        // B's witness is on the cylinder surface.
        let wb = cyl.rotation.transpose() * (g.on_b - cyl.center);
        let rho = (wb.x * wb.x + wb.y * wb.y).sqrt();
        assert!(rho <= rr + 1e-12 && wb.z.abs() <= h + 1e-12);
        assert!((rho - rr).abs() < 1e-12 || (wb.z.abs() - h).abs() < 1e-12);
        // The distance is the true (signed) distance: ∇φ = n away from the medial set.
        let fd = |e: Vector3<f64>| {
            let s = 1e-7;
            (sphere_cylinder(&(p + e * s), rad, &cyl).phi
                - sphere_cylinder(&(p - e * s), rad, &cyl).phi)
                / (2.0 * s)
        };
        let grad = Vector3::new(fd(Vector3::x()), fd(Vector3::y()), fd(Vector3::z()));
        let inside = g.phi + rad < 0.0;
        let (d_side, d_cap) = (rr - (pb.x * pb.x + pb.y * pb.y).sqrt(), h - pb.z.abs());
        if !inside || (d_side - d_cap).abs() > 1e-5 {
            assert!(
                (grad - g.normal).norm() < 1e-5,
                "trial {trial}: {grad} vs {}",
                g.normal
            );
        }
        // Outside, φ + r is the distance to the nearest of many sampled surface points.
        // (Grid: 1 mm along the rim, 1.1 mm radially, 2.2 mm axially; every 4th trial.)
        if !inside && trial % 4 == 0 {
            let mut best = f64::INFINITY;
            for i in 0..1440 {
                let th = std::f64::consts::TAU * i as f64 / 1440.0;
                for j in 0..=10 {
                    let z = -h + 2.0 * h * j as f64 / 10.0;
                    let s = Vector3::new(rr * th.cos(), rr * th.sin(), z);
                    best = best.min((s - pb).norm());
                }
                for j in 0..=200 {
                    let rj = rr * j as f64 / 200.0;
                    for z in [-h, h] {
                        best =
                            best.min((Vector3::new(rj * th.cos(), rj * th.sin(), z) - pb).norm());
                    }
                }
            }
            assert!(
                g.phi + rad <= best + 1e-12 && best - (g.phi + rad) < 1.2e-3,
                "trial {trial}: {} vs sampled {best}, {pb}",
                g.phi + rad
            );
        }
    }
}

#[test]
fn cylinder_box_matches_sampled_rim_against_the_wall() {
    // Wall of Diss. 5.7.6: inner face at y = 0.26.
    let wall = AaBox {
        center: Vector3::new(0.6, 0.285, 0.35),
        half: Vector3::new(0.25, 0.025, 0.35),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for trial in 0..100 {
        let yaw = rng.random_range(-1.0..1.0);
        let tilt = rng.random_range(-0.3..0.3);
        let rot = UnitQuaternion::from_euler_angles(tilt, 0.5 * tilt, yaw);
        let cyl = Cylinder {
            center: Vector3::new(0.55, rng.random_range(0.0..0.06), 0.485),
            rotation: rot.to_rotation_matrix().into_inner(),
            radius: 0.228,
            half_length: 0.011,
        };
        let g = cylinder_box(&cyl, &wall);
        // Brute force: the largest y over both rims.
        let mut ymax = f64::NEG_INFINITY;
        for i in 0..20000 {
            let th = std::f64::consts::TAU * i as f64 / 20000.0;
            for z in [-0.011, 0.011] {
                let p =
                    cyl.center + cyl.rotation * Vector3::new(0.228 * th.cos(), 0.228 * th.sin(), z);
                ymax = ymax.max(p.y);
            }
        }
        assert!(
            (g.phi - (0.26 - ymax)).abs() < 1e-6,
            "trial {trial}: {} vs {}",
            g.phi,
            0.26 - ymax
        );
        assert!((g.normal - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-15);
        assert!((g.on_b.y - 0.26).abs() < 1e-15);
    }
}

#[test]
fn quaternion_maps_match_the_exponential_map() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let m = model();
    for _ in 0..50 {
        let quat =
            UnitQuaternion::from_scaled_axis(rand_unit(&mut rng) * rng.random_range(0.0..3.0));
        let x = state([0.5, 0.0, 0.45], quat, [0.7, 0.0, 0.49], [0.0; 9]);
        let q = x.rows(0, NQ).into_owned();
        let (n, np) = m.velocity_maps(&q);
        assert!((&np * &n - DMatrix::<f64>::identity(NV, NV)).amax() < 1e-12);
        let v = DVector::from_fn(NV, |_, _| rng.random_range(-1.0..1.0));
        let h = 1e-6;
        let fd = (advance(&q, &v, h) - advance(&q, &v, -h)) / (2.0 * h);
        assert!((&n * &v - &fd).amax() < 1e-8, "{}", (&n * &v - fd).amax());
        // N⁺ recovers v from q̇.
        assert!((&np * &fd - &v).amax() < 1e-7);
    }
}

/// Body-fixed world positions of a contact's two witness points after moving by v for h.
fn witness_motion(
    m: &TrayModel,
    q: &DVector<f64>,
    v: &DVector<f64>,
    c: usize,
    h: f64,
) -> Vector3<f64> {
    let contacts = m.contacts(q);
    let g = contacts[c].geometry;
    let cyl = m.tray_cylinder(q);
    let q2 = advance(q, v, h);
    let cyl2 = m.tray_cylinder(&q2);
    let on_tray = |p: &Vector3<f64>| {
        cyl2.center + cyl2.rotation * (cyl.rotation.transpose() * (p - cyl.center))
    };
    let ne = m.ee_points.len();
    let ns = m.support_points.len();
    let ee_shift = Vector3::new(q2[0] - q[0], q2[1] - q[1], q2[2] - q[2]);
    if c < ne {
        (g.on_a + ee_shift) - on_tray(&g.on_b)
    } else if c < ne + ns {
        g.on_a - on_tray(&g.on_b)
    } else {
        on_tray(&g.on_a) - g.on_b
    }
}

#[test]
fn contact_jacobians_match_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut m = model();
    m.wall = Some(AaBox {
        center: Vector3::new(0.6, 0.285, 0.35),
        half: Vector3::new(0.25, 0.025, 0.35),
    });
    for trial in 0..40 {
        let quat = UnitQuaternion::from_euler_angles(
            rng.random_range(-0.2..0.2),
            rng.random_range(-0.2..0.2),
            rng.random_range(-1.0..1.0),
        );
        let x = state(
            [
                rng.random_range(0.5..0.7),
                rng.random_range(-0.05..0.05),
                rng.random_range(0.44..0.48),
            ],
            quat,
            [
                rng.random_range(0.6..0.7),
                rng.random_range(-0.02..0.02),
                0.49,
            ],
            [0.0; 9],
        );
        let q = x.rows(0, NQ).into_owned();
        let v = DVector::from_fn(NV, |_, _| rng.random_range(-1.0..1.0));
        let contacts = m.contacts(&q);
        assert_eq!(contacts.len(), 8);
        for (c, ct) in contacts.iter().enumerate() {
            let h = 1e-6;
            let fd =
                (witness_motion(&m, &q, &v, c, h) - witness_motion(&m, &q, &v, c, -h)) / (2.0 * h);
            let jv = &ct.j_rel * &v;
            assert!((jv - fd).amax() < 1e-7, "trial {trial} contact {c}");
            // φ̇ = n·J_rel v (away from feature switches).
            let dphi = (m.contacts(&advance(&q, &v, h))[c].geometry.phi
                - m.contacts(&advance(&q, &v, -h))[c].geometry.phi)
                / (2.0 * h);
            let jn = ct
                .geometry
                .normal
                .dot(&Vector3::from_iterator((&ct.j_rel * &v).iter().copied()));
            assert!(
                (dphi - jn).abs() < 1e-5,
                "trial {trial} contact {c}: {dphi} vs {jn}"
            );
        }
    }
}

/// The semi-implicit Euler step of the nonlinear model without contact, with the velocity map
/// N frozen at `q_star` (as the LCS does, c3.md §8.12).
fn free_step(
    m: &TrayModel,
    x: &DVector<f64>,
    u: &DVector<f64>,
    dt: f64,
    q_star: &DVector<f64>,
) -> DVector<f64> {
    let q = x.rows(0, NQ).into_owned();
    let v = x.rows(NQ, NV).into_owned();
    let vn = &v + m.accelerations(&q, &v, u) * dt;
    let (n, _) = m.velocity_maps(q_star);
    let mut out = DVector::zeros(NX);
    out.rows_mut(0, NQ).copy_from(&(&q + &n * &vn * dt));
    out.rows_mut(NQ, NV).copy_from(&vn);
    out
}

#[test]
fn linearization_matches_the_nonlinear_step() {
    let m = model();
    let dt = 0.075;
    let quat = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.7);
    // Far from any contact and spinning: the gyroscopic terms enter A.
    let x = state(
        [0.5, 0.0, 0.30],
        quat,
        [0.7, 0.0, 1.0],
        [0.1, 0.0, -0.2, 2.0, -1.0, 3.0, 0.1, 0.2, 0.3],
    );
    let lcs = m.lcs(&x, 5, dt).unwrap();
    let k = lcs.knot(0);
    let qs = x.rows(0, NQ).into_owned();
    let u = DVector::from_vec(vec![1.0, -2.0, 5.0]);
    let lam = DVector::zeros(k.D.ncols());
    // Exact at the linearisation point.
    assert!((k.next(&x, &lam, &u) - free_step(&m, &x, &u, dt, &qs)).amax() < 1e-10);
    // First order around it: the error shrinks quadratically.
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let dir = DVector::from_fn(NX, |_, _| rng.random_range(-1.0..1.0));
    let err = |e: f64| {
        let xe = &x + &dir * e;
        (k.next(&xe, &lam, &u) - free_step(&m, &xe, &u, dt, &qs)).amax()
    };
    let (e1, e2) = (err(1e-3), err(5e-4));
    assert!(e1 < 1e-5 && e2 < e1 / 3.0, "{e1} {e2}");
    // The gaps are all positive (no contact), so Lemke returns λ = 0 and the step is free.
    let (xn, l) = lcs.simulate(&x, &u).unwrap();
    assert!(l.amax() == 0.0);
    assert!((xn - free_step(&m, &x, &u, dt, &qs)).amax() < 1e-10);
}

/// Anitescu's v⁺ from M, f and the contact Jacobians alone (module docs), with Clarabel.
fn anitescu_reference(m: &TrayModel, x: &DVector<f64>, u: &DVector<f64>, dt: f64) -> DVector<f64> {
    let q = x.rows(0, NQ).into_owned();
    let v = x.rows(NQ, NV).into_owned();
    let mass = m.mass_matrix(&q);
    let v_free = &v + m.accelerations(&q, &v, u) * dt;
    let contacts = m.contact_jacobians(x);
    let rows: usize = contacts.len() * 4;
    let mut qp = DenseQp::new(NV, 0, rows);
    qp.P_mut().copy_from(&mass);
    qp.q_mut().copy_from(&(-(&mass * &v_free)));
    let mut r = 0;
    for c in &contacts {
        let rf = contact_frame(&c.normal);
        let (t1, t2) = (rf.column(1).into_owned(), rf.column(2).into_owned());
        for t in [t1, -t1, t2, -t2] {
            let dir = c.normal + t * c.mu;
            let row = dir.transpose() * &c.j_rel;
            qp.A_in_mut().row_mut(r).copy_from(&row);
            qp.l_mut()[r] = -c.phi / dt;
            r += 1;
        }
    }
    let sol = solve_reference(&qp);
    assert_eq!(sol.status, QpStatus::Solved);
    sol.x
}

/// The LCS step (Lemke) vs the reference: v⁺ and q⁺ = q + dt N v⁺.
fn check_step(
    m: &TrayModel,
    x: &DVector<f64>,
    u: &DVector<f64>,
    dt: f64,
    what: &str,
) -> (DVector<f64>, DVector<f64>) {
    let lcs = m.lcs(x, 1, dt).unwrap();
    let (xn, lam) = lcs.simulate(x, u).unwrap();
    let v_ref = anitescu_reference(m, x, u, dt);
    let vn = xn.rows(NQ, NV).into_owned();
    assert!(
        (&vn - &v_ref).amax() < 1e-6,
        "{what}: LCS v⁺ {vn} vs reference {v_ref}"
    );
    let (n, _) = m.velocity_maps(&x.rows(0, NQ).into_owned());
    let q_ref = x.rows(0, NQ) + &n * &v_ref * dt;
    assert!((xn.rows(0, NQ) - q_ref).amax() < 1e-7, "{what}");
    // The scaled LCS (scale_lcs) predicts the same step.
    let (scaled, s) = lcs.scaled();
    let (xs, ls) = scaled.simulate(x, u).unwrap();
    assert!((&xs - &xn).amax() < 1e-7, "{what}: scaled step");
    assert!(s > 0.0 && ls.iter().all(|&l| l >= 0.0));
    (xn, lam)
}

/// Tray resting on the supports at (0.65, 0), EE points touching its bottom.
fn resting(v: [f64; 9], ee_dz: f64) -> DVector<f64> {
    state(
        [0.65, 0.0, 0.474 + ee_dz],
        UnitQuaternion::identity(),
        [0.65, 0.0, 0.490],
        v,
    )
}

#[test]
fn one_step_prediction_resting() {
    let m = model();
    for dt in [0.005, 0.075] {
        // The end effector carries its weight and pushes the tray up with 2 N.
        let u = DVector::from_vec(vec![0.0, 0.0, 0.37 * G + 2.0]);
        let x = resting([0.0; 9], 0.0);
        let (xn, lam) = check_step(&m, &x, &u, dt, "resting");
        // Everything stays at rest; the supports carry 9.81 − 2 N, the end effector 2 N.
        assert!(xn.rows(NQ, NV).amax() < 1e-9, "{}", xn.rows(NQ, NV));
        assert!((xn.rows(0, NQ) - x.rows(0, NQ)).amax() < 1e-10);
        let ee: f64 = lam.rows(0, 12).sum();
        let sup: f64 = lam.rows(12, 16).sum();
        assert!(
            (ee - 2.0).abs() < 1e-6 && (sup - (G - 2.0)).abs() < 1e-6,
            "{ee} {sup}"
        );
    }
}

#[test]
fn one_step_prediction_sliding() {
    let m = model();
    for dt in [0.005, 0.075] {
        // Sliding along +x at 0.3 m/s on the supports, end effector 1 cm below (no contact),
        // carrying its weight.
        let u = DVector::from_vec(vec![0.0, 0.0, 0.37 * G]);
        let x = resting([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 0.0, 0.0], -0.01);
        let (xn, lam) = check_step(&m, &x, &u, dt, "sliding");
        // Anitescu's relaxation: the active pyramid edge makes v_z⁺ = μ v_x⁺ (the tray lifts at
        // μ times its sliding speed) and the friction impulse is μ times the normal impulse
        // m(g dt + v_z⁺), so v_x⁺ = (v_x − μ g dt)/(1 + μ²) exactly.
        let mu = 0.1;
        let vx = (0.3 - mu * G * dt) / (1.0 + mu * mu);
        assert!(
            (xn[NQ + 6] - vx).abs() < 1e-9,
            "dt {dt}: {} vs {vx}",
            xn[NQ + 6]
        );
        assert!((xn[NQ + 8] - mu * vx).abs() < 1e-9);
        assert!(xn.rows(NQ + 3, 3).amax() < 1e-9, "no rotation");
        assert!(lam.rows(0, 12).amax() == 0.0);
        // The end effector is free.
        assert!(xn.rows(NQ, 3).amax() < 1e-12);
    }
}

#[test]
fn one_step_prediction_separating() {
    let m = model();
    for dt in [0.005, 0.075] {
        // Touching, but the end effector drops away at 0.2 m/s with no force: it is free and the
        // tray rests on its supports.
        let u = DVector::zeros(NU);
        let x = resting([0.0, 0.0, -0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0.0);
        let (xn, lam) = check_step(&m, &x, &u, dt, "separating");
        assert!(lam.rows(0, 12).amax() < 1e-9, "{}", lam.rows(0, 12));
        assert!((xn[NQ + 2] - (-0.2 - G * dt)).abs() < 1e-9);
        assert!(xn.rows(NQ + 3, 6).amax() < 1e-9);
        // And a tray thrown up off the supports leaves them freely.
        let x = resting([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], -0.01);
        let (xn, lam) = check_step(&m, &x, &u, dt, "tray thrown up");
        assert!(lam.amax() < 1e-9);
        assert!((xn[NQ + 8] - (1.0 - G * dt)).abs() < 1e-9);
    }
}

#[test]
fn one_step_prediction_tilted_with_the_end_effector_pushing_sideways() {
    // A generic configuration: tray tilted 3°, end effector under it pushing up and sideways.
    let m = model();
    let quat = UnitQuaternion::from_euler_angles(0.05, 0.02, 0.3);
    let mut x = state(
        [0.62, 0.01, 0.47],
        quat,
        [0.65, 0.0, 0.491],
        [0.05, -0.02, 0.1, 0.0, 0.1, 0.0, 0.02, 0.0, -0.05],
    );
    // Put the nearest end-effector point just touching.
    let phi = m.contacts(&x.rows(0, NQ).into_owned())[..3]
        .iter()
        .map(|c| c.geometry.phi)
        .fold(f64::INFINITY, f64::min);
    x[2] += phi;
    let u = DVector::from_vec(vec![3.0, -1.0, 8.0]);
    for dt in [0.005, 0.075] {
        check_step(&m, &x, &u, dt, "tilted");
    }
}

#[test]
fn stewart_trinkle_rests_and_counts() {
    let mut m = model();
    m.contact_model = ContactModel::StewartTrinkle;
    assert_eq!(m.num_lambda(), 2 * 7 + 28);
    let u = DVector::from_vec(vec![0.0, 0.0, 0.37 * G + 2.0]);
    let x = resting([0.0; 9], 0.0);
    let lcs = m.lcs(&x, 1, 0.01).unwrap();
    let (xn, lam) = lcs.simulate(&x, &u).unwrap();
    assert!(xn.rows(NQ, NV).amax() < 1e-9, "{}", xn.rows(NQ, NV));
    let normals = lam.rows(7, 7);
    assert!((normals.rows(0, 3).sum() - 2.0).abs() < 1e-6);
    assert!((normals.rows(3, 4).sum() - (G - 2.0)).abs() < 1e-6);
    // Sliding: the tangential force of a sliding contact is μ λ_n (maximum dissipation).
    let x = resting([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 0.0, 0.0], -0.01);
    let u = DVector::from_vec(vec![0.0, 0.0, 0.37 * G]);
    let lcs = m.lcs(&x, 1, 0.01).unwrap();
    let (xn, lam) = lcs.simulate(&x, &u).unwrap();
    let lt: f64 = lam.rows(14, 28).sum();
    let ln: f64 = lam.rows(7, 7).sum();
    assert!(
        (lt - 0.1 * ln).abs() < 1e-6 * ln.max(1.0),
        "{lt} vs {}",
        0.1 * ln
    );
    assert!((ln - G).abs() < 1e-6, "{ln}");
    assert!(
        (xn[NQ + 6] - (0.3 - 0.1 * G * 0.01)).abs() < 1e-6,
        "{}",
        xn[NQ + 6]
    );
    assert!(xn[NQ + 8].abs() < 1e-9, "no lift-off");
}

#[test]
fn a_contact_beyond_the_cutoff_carries_no_force() {
    let pairs = ContactModel::StewartTrinkle.pairs_of(3, 7, 2);
    assert_eq!(pairs, vec![3, 10, 26, 27, 28, 29]);
    assert_eq!(
        ContactModel::Anitescu.pairs_of(3, 7, 2),
        vec![12, 13, 14, 15]
    );
    let (free, mut cut) = (model(), model());
    cut.contact_cutoff = Some(0.05);
    // On the supports, every contact is within the cutoff: the same LCS.
    let x = resting([0.0; 9], 0.0);
    assert_eq!(
        free.lcs(&x, 1, 0.075).unwrap(),
        cut.lcs(&x, 1, 0.075).unwrap()
    );
    // Lifted 11.5 cm above the supports on the plate, sliding a little.
    let v = [0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.05, 0.0, 0.1];
    let x = state(
        [0.45, 0.0, 0.589],
        UnitQuaternion::identity(),
        [0.45, 0.0, 0.605],
        v,
    );
    let u = DVector::from_vec(vec![0.5, 0.0, 0.37 * G + G + 1.0]);
    let (a, b) = (
        free.lcs(&x, 1, 0.075).unwrap(),
        cut.lcs(&x, 1, 0.075).unwrap(),
    );
    let (ka, kb) = (a.knot(0), b.knot(0));
    // The plate's 12 rays are untouched (apart from the support forces' coupling in F), the
    // supports' 16 act on nothing and are their own gap.
    assert_eq!(ka.D.columns(0, 12), kb.D.columns(0, 12));
    assert_eq!(ka.E.rows(0, 12), kb.E.rows(0, 12));
    assert_eq!(ka.H.rows(0, 12), kb.H.rows(0, 12));
    assert_eq!(ka.c.rows(0, 12), kb.c.rows(0, 12));
    assert_eq!(ka.F.view((0, 0), (12, 12)), kb.F.view((0, 0), (12, 12)));
    assert!(ka.D.columns(12, 16).amax() > 0.0);
    assert_eq!(kb.D.columns(12, 16).amax(), 0.0);
    assert_eq!(kb.F.view((12, 12), (16, 16)), DMatrix::identity(16, 16));
    assert_eq!(kb.F.view((0, 12), (12, 16)).amax(), 0.0);
    assert_eq!(kb.c.rows(12, 16).amax(), 0.0);
    // The far supports carry nothing in the true LCS either, so its step is unchanged.
    let (xa, la) = a.simulate(&x, &u).unwrap();
    let (xb, lb) = b.simulate(&x, &u).unwrap();
    assert!(la.rows(12, 16).amax() < 1e-12 && lb.rows(12, 16).amax() == 0.0);
    assert!((&xa - &xb).amax() < 1e-12, "{}", &xa - &xb);
    assert!(la.rows(0, 12).sum() > 1.0, "the plate carries the tray");
}

#[test]
fn tray_target_flips_the_hemisphere_and_sets_the_angular_velocity() {
    let des = state(
        [0.55, 0.0, 0.469],
        UnitQuaternion::identity(),
        [0.55, 0.0, 0.485],
        [0.0; 9],
    );
    let cur_q = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_4);
    let mut cur = state([0.55, 0.0, 0.469], cur_q, [0.55, 0.02, 0.485], [0.0; 9]);
    // The same rotation with the other sign.
    for i in 3..7 {
        cur[i] = -cur[i];
    }
    let t = tray_target(&cur, &des, Some(2.0));
    assert!(
        (t[3] + 1.0).abs() < 1e-15,
        "flipped to the current hemisphere"
    );
    let w = t.rows(NQ + 3, 3);
    assert!(
        (w - Vector3::new(0.0, 0.0, -2.0 * std::f64::consts::FRAC_PI_4)).amax() < 1e-12,
        "{w}"
    );
    // Without a gain the velocity target is kept.
    let t = tray_target(&cur, &des, None);
    assert!(t.rows(NQ, NV).amax() == 0.0);
}
