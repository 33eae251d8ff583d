//! Physics tests of the SAP step on hand-built scenes (contact-sim.md §5, issue #3 tests 1–2).
//!
//! Every scene builds A and the Jacobians by hand (point mass, 6-DoF box, pendulum, chain),
//! integrates q with the returned velocities (semi-implicit Euler, contact-sim.md §3.9) and
//! asserts the physics with numbers. Scenes on a slope use a frame aligned with the plane
//! (x down the slope, z normal) and tilt gravity instead.

use nalgebra::{DMatrix, DVector, Matrix1x2, Matrix3, Rotation3, RowVector1, SMatrix, Vector3};

use super::*;

const DT: f64 = 1e-3;
const G: f64 = 9.81;
/// Delassus scalar of a 1 kg point contact, ‖I₃‖_F/3 = 1/√3 (Drake's rms norm).
const W_POINT: f64 = 0.577_350_269_189_625_8;

fn new_solver(nv: usize) -> SapSolver {
    SapSolver::new(nv, 12, SapParameters::default()).expect("default parameters are valid")
}

/// Gravity in the frame of a plane tilted by `theta_deg` (x down the slope, z normal).
fn tilted_gravity(theta_deg: f64) -> Vector3<f64> {
    let t = theta_deg.to_radians();
    Vector3::new(G * t.sin(), 0.0, -G * t.cos())
}

#[derive(Clone, Copy, Debug)]
enum Contact {
    Sap { k: f64, tau: f64, mu: f64 },
    HuntCrossley { k: f64, d: f64, mu: f64 },
}

impl Contact {
    fn constraint(self, phi: f64) -> Constraint {
        match self {
            Self::Sap { k, tau, mu } => FrictionCone::new(phi, k, tau, mu).into(),
            Self::HuntCrossley { k, d, mu } => HuntCrossley::new(phi, k, d, mu).into(),
        }
    }
}

/// A point mass m above the plane z = 0, in contact through one point (always in the problem).
struct PointMass {
    m: f64,
    p: Vector3<f64>,
    v: Vector3<f64>,
    gravity: Vector3<f64>,
    problem: SapProblem,
    solver: SapSolver,
}

impl PointMass {
    fn new(m: f64, p: Vector3<f64>, v: Vector3<f64>, gravity: Vector3<f64>) -> Self {
        Self {
            m,
            p,
            v,
            gravity,
            problem: SapProblem::with_capacity(3, 1),
            solver: new_solver(3),
        }
    }

    /// One step; returns the stats and the contact force [fₜ₁, fₜ₂, fₙ].
    fn step(&mut self, contact: Contact, push: Vector3<f64>) -> (SapStats, Vector3<f64>) {
        let A = DMatrix::identity(3, 3) * self.m;
        let v0 = DVector::from_column_slice(self.v.as_slice());
        let v_star =
            DVector::from_column_slice((self.v + DT * (self.gravity + push / self.m)).as_slice());
        self.problem.reset(DT, &A, &v_star, &v0).expect("sizes");
        let id = self
            .problem
            .add_constraint(contact.constraint(self.p.z), &Matrix3::identity())
            .expect("valid");
        let stats = self.solver.solve(&self.problem);
        self.v = Vector3::from_column_slice(self.solver.velocity().as_slice());
        self.p += DT * self.v;
        (stats, Vector3::from_column_slice(self.solver.force(id)))
    }
}

/// Iteration statistics over a run.
#[derive(Default, Debug)]
struct Counts {
    steps: usize,
    total: usize,
    max: usize,
    not_converged: usize,
}

impl Counts {
    fn add(&mut self, s: &SapStats) {
        assert!(
            s.status != SapStatus::NonFiniteInput && s.status != SapStatus::NumericalFailure,
            "{s:?}"
        );
        self.steps += 1;
        self.total += s.iterations;
        self.max = self.max.max(s.iterations);
        self.not_converged += usize::from(!s.converged);
    }
    fn mean(&self) -> f64 {
        self.total as f64 / self.steps.max(1) as f64
    }
}

// ---- 1. block on an incline (contact-sim.md §5 test 1; issue #3 test 1) ----

fn sap_default() -> Contact {
    Contact::Sap {
        k: 1e5,
        tau: 2.0 * (1.0_f64 / 1e5).sqrt(),
        mu: 0.5,
    }
}

/// Run a 1 kg point on a slope from rest at its static penetration; returns the slope-direction
/// positions and velocities every step.
fn run_point_on_slope(
    theta_deg: f64,
    contact: Contact,
    seconds: f64,
) -> (Vec<f64>, Vec<f64>, Counts) {
    let g = tilted_gravity(theta_deg);
    let mut pm = PointMass::new(1.0, Vector3::new(0.0, 0.0, g.z / 1e5), Vector3::zeros(), g);
    let (mut xs, mut vs, mut counts) = (vec![], vec![], Counts::default());
    for _ in 0..(seconds / DT).round() as usize {
        let (s, _) = pm.step(contact, Vector3::zeros());
        counts.add(&s);
        xs.push(pm.p.x);
        vs.push(pm.v.x);
        assert!(pm.v.y.abs() < 1e-12, "no lateral motion");
    }
    (xs, vs, counts)
}

#[test]
fn point_on_20_degree_slope_sticks() {
    for contact in [
        sap_default(),
        Contact::HuntCrossley {
            k: 1e5,
            d: 10.0,
            mu: 0.5,
        },
    ] {
        let (xs, vs, counts) = run_point_on_slope(20.0, contact, 2.0);
        let creep = vs[vs.len() - 1];
        eprintln!(
            "{contact:?}: 20° creep {creep:.3e} m/s, moved {:.3e} m in 2 s, {counts:?}",
            xs[xs.len() - 1]
        );
        assert!(xs[xs.len() - 1].abs() < 1e-3, "issue #3: < 1 mm over 2 s");
        assert_eq!(counts.not_converged, 0);
        assert!(
            counts.max <= 3 && counts.mean() <= 2.0,
            "sticking takes 1–2 Newton steps"
        );
        if let Contact::Sap { .. } = contact {
            // creep = σ·w·m·g·sinθ·δt with Drake's w = ‖W‖_F/3 = 1/(√3·m): 1.94e-6 m/s
            // (contact-sim.md §5 test 1 quotes 3.4e-6 for the scalar w = 1/m)
            let expect = 1e-3 * W_POINT * G * 20f64.to_radians().sin() * DT;
            assert!(
                (creep - expect).abs() < 0.05 * expect,
                "creep {creep:e} vs {expect:e}"
            );
        } else {
            // viscous stiction of the lagged model: μ·n⁰·vₜ/(vₜ² + v_s²)^½ = m·g·sinθ·δt with
            // n⁰ = m·g·cosθ·δt, i.e. vₜ = v_s·r/(1 − r²)^½, r = tanθ/μ: 1.06e-4 m/s
            let r = 20f64.to_radians().tan() / 0.5;
            let expect = 1e-4 * r / (1.0 - r * r).sqrt();
            assert!(
                (creep - expect).abs() < 0.05 * expect,
                "creep {creep:e} vs {expect:e}"
            );
        }
    }
}

#[test]
fn point_on_35_and_30_degree_slopes_slides_at_coulomb_acceleration() {
    for contact in [
        sap_default(),
        Contact::HuntCrossley {
            k: 1e5,
            d: 10.0,
            mu: 0.5,
        },
    ] {
        for theta in [30.0_f64, 35.0] {
            let (_, vs, counts) = run_point_on_slope(theta, contact, 1.0);
            let t = theta.to_radians();
            let expect = G * (t.sin() - 0.5 * t.cos());
            // mean acceleration from t = 0.1 s to 1 s
            let a = (vs[999] - vs[99]) / 0.9;
            eprintln!("{contact:?}: {theta}° a = {a:.5} (expect {expect:.5}), {counts:?}");
            assert!(
                (a - expect).abs() < 0.002 * expect,
                "within 0.2 % (issue: 2 %)"
            );
            assert_eq!(counts.not_converged, 0);
            assert!(counts.max <= 10);
        }
    }
}

// ---- a 6-DoF box with four corner contacts ----

/// A free rigid box, v = [ω_W, v_W] (architecture.md), contact through its 4 bottom corners.
struct Box6 {
    m: f64,
    inertia_body: Matrix3<f64>,
    corners: [Vector3<f64>; 4],
    p: Vector3<f64>,
    R: Rotation3<f64>,
    w: Vector3<f64>,
    v: Vector3<f64>,
    gravity: Vector3<f64>,
    problem: SapProblem,
    solver: SapSolver,
}

impl Box6 {
    /// The 0.2 × 0.2 × 0.05 m, 1 kg box of contact-sim.md §5 test 4, resting on z = 0.
    fn new(gravity: Vector3<f64>, k_corner: f64) -> Self {
        let (a, b, c, m) = (0.2, 0.2, 0.05, 1.0);
        let inertia_body =
            Matrix3::from_diagonal(&Vector3::new(b * b + c * c, a * a + c * c, a * a + b * b))
                * (m / 12.0);
        let corners = [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
            .map(|(sx, sy)| Vector3::new(sx * a / 2.0, sy * b / 2.0, -c / 2.0));
        // start at the static penetration of each corner, mg/(4k)
        let p = Vector3::new(0.0, 0.0, c / 2.0 - m * G / (4.0 * k_corner));
        Self {
            m,
            inertia_body,
            corners,
            p,
            R: Rotation3::identity(),
            w: Vector3::zeros(),
            v: Vector3::zeros(),
            gravity,
            problem: SapProblem::with_capacity(6, 4),
            solver: new_solver(6),
        }
    }

    fn step(&mut self, contact: Contact, force_at_com: Vector3<f64>) -> SapStats {
        let R = *self.R.matrix();
        let I_W = R * self.inertia_body * R.transpose();
        let mut A = DMatrix::zeros(6, 6);
        A.fixed_view_mut::<3, 3>(0, 0).copy_from(&I_W);
        A.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * self.m));
        // free motion: gyroscopic torque −ω×I·ω explicit, gravity and push
        let wdot =
            I_W.try_inverse().unwrap_or_else(Matrix3::identity) * (-self.w.cross(&(I_W * self.w)));
        let vdot = self.gravity + force_at_com / self.m;
        let mut v0 = DVector::zeros(6);
        let mut v_star = DVector::zeros(6);
        for i in 0..3 {
            v0[i] = self.w[i];
            v0[3 + i] = self.v[i];
            v_star[i] = self.w[i] + DT * wdot[i];
            v_star[3 + i] = self.v[i] + DT * vdot[i];
        }
        self.problem.reset(DT, &A, &v_star, &v0).expect("sizes");
        for r in self.corners {
            let r_W = R * r;
            let phi = self.p.z + r_W.z;
            // point Jacobian [−[r_W]×, I₃] with rows [x, y, z] = [t₁, t₂, n]
            let mut J = SMatrix::<f64, 3, 6>::zeros();
            J.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&(-r_W.cross_matrix()));
            J.fixed_view_mut::<3, 3>(0, 3)
                .copy_from(&Matrix3::identity());
            self.problem
                .add_constraint(contact.constraint(phi), &J)
                .expect("valid");
        }
        let stats = self.solver.solve(&self.problem);
        let v = self.solver.velocity();
        self.w = Vector3::new(v[0], v[1], v[2]);
        self.v = Vector3::new(v[3], v[4], v[5]);
        self.p += DT * self.v;
        self.R = Rotation3::new(DT * self.w) * self.R; // world-frame ω: left multiplication
        stats
    }
}

fn box_contact() -> Contact {
    // m_eff ≈ 1/w of a corner ≈ 0.25 kg: τ_d = 2(m_eff/k)^½
    Contact::Sap {
        k: 1e5,
        tau: 2.0 * (0.25_f64 / 1e5).sqrt(),
        mu: 0.5,
    }
}

#[test]
fn box_on_20_degree_slope_sticks_and_on_35_degrees_slides() {
    let mut bx = Box6::new(tilted_gravity(20.0), 1e5);
    let mut counts = Counts::default();
    let p_start = bx.p;
    for _ in 0..2000 {
        counts.add(&bx.step(box_contact(), Vector3::zeros()));
    }
    let moved = (bx.p - p_start).xy().norm();
    eprintln!(
        "box 20°: moved {moved:.3e} m in 2 s, tilt {:.2e} rad, {counts:?}",
        bx.R.angle()
    );
    assert!(
        moved < 1e-4,
        "issue #3: < 1 mm over 2 s; contact-sim: creep < 1e-5 m/s"
    );
    assert!(bx.R.angle() < 1e-3);
    assert_eq!(counts.not_converged, 0);

    let mut bx = Box6::new(tilted_gravity(35.0), 1e5);
    let mut counts = Counts::default();
    let mut vs = vec![];
    for _ in 0..1000 {
        counts.add(&bx.step(box_contact(), Vector3::zeros()));
        vs.push(bx.v.x);
    }
    let t = 35f64.to_radians();
    let expect = G * (t.sin() - 0.5 * t.cos());
    let a = (vs[999] - vs[99]) / 0.9;
    eprintln!("box 35°: a = {a:.5} (expect {expect:.5}), {counts:?}");
    assert!((a - expect).abs() < 0.02 * expect, "issue #3: within 2 %");
    assert!((a - expect).abs() < 0.005 * expect);
    assert!(bx.R.angle() < 1e-2, "slides without tumbling");
    assert_eq!(counts.not_converged, 0);
}

// ---- 2. sphere (point) drop (contact-sim.md §5 test 2; issue #3 test 2) ----

/// Drop a 1 kg point from `height`; returns (highest φ after the deepest point, final
/// penetration, first-impulse height, impact and rebound speeds, counts).
fn drop_point(height: f64, contact: Contact, seconds: f64) -> (f64, f64, f64, f64, f64, Counts) {
    let mut pm = PointMass::new(
        1.0,
        Vector3::new(0.0, 0.0, height),
        Vector3::zeros(),
        Vector3::new(0.0, 0.0, -G),
    );
    let mut counts = Counts::default();
    let (mut touched, mut first_impulse_at, mut v_impact, mut v_rebound) =
        (false, f64::NAN, 0.0, 0.0);
    let mut peak_after = f64::NEG_INFINITY;
    let mut bottomed = false;
    for _ in 0..(seconds / DT).round() as usize {
        let z_before = pm.p.z;
        let v_before = pm.v.z;
        let (s, f) = pm.step(contact, Vector3::zeros());
        counts.add(&s);
        if !touched && f.z > 0.0 {
            touched = true;
            first_impulse_at = z_before;
            v_impact = v_before;
        }
        if touched {
            bottomed |= pm.v.z >= 0.0;
            v_rebound = f64::max(v_rebound, pm.v.z);
        }
        if bottomed {
            peak_after = peak_after.max(pm.p.z);
        }
    }
    (
        peak_after,
        -pm.p.z,
        first_impulse_at,
        v_impact,
        v_rebound,
        counts,
    )
}

#[test]
fn sphere_dropped_from_half_a_metre_does_not_bounce_and_rests_at_mg_over_k() {
    let k = 1e5;
    let (peak, pen, first, v_in, v_out, counts) = drop_point(0.5, sap_default(), 2.0);
    let x_ss = G / k;
    eprintln!(
        "drop 0.5 m SAP: impact {v_in:.3} m/s, rebound {v_out:.2e} m/s, peak {peak:.2e} m, \
         penetration {pen:.4e} (mg/k = {x_ss:.4e}), first impulse at φ = {first:.4} m, {counts:?}"
    );
    assert!(peak + x_ss < 1e-3, "no bounce above 1 mm");
    assert!(
        v_out < 1e-6,
        "vₙ ≤ 1e-6 after impact (contact-sim.md §5 test 2)"
    );
    assert!(pen < 1e-3, "issue #3: penetration < 1 mm");
    assert!((pen - x_ss).abs() < 1e-9, "discrete equilibrium is exact");
    assert_eq!(counts.not_converged, 0);
    assert!(counts.max <= 20, "impact iterations bounded");
    // artefact: braking starts once φ⁰ < (δt + τ_d)·|vₙ| (before touch-down)
    let tau = 2.0 * (1.0_f64 / k).sqrt();
    assert!(first > 0.0 && first <= (DT + tau) * v_in.abs() + 1e-12);

    // the lagged Hunt–Crossley contact does not act at a distance, and does not bounce either
    let (peak, pen, first, _, v_out, counts) = drop_point(
        0.5,
        Contact::HuntCrossley {
            k,
            d: 10.0,
            mu: 0.5,
        },
        2.0,
    );
    eprintln!("drop 0.5 m HC: rebound {v_out:.2e} m/s, peak {peak:.2e}, penetration {pen:.4e}, first at {first:.2e}, {counts:?}");
    assert!(peak + x_ss < 1e-3 && pen < 1e-3 && (pen - x_ss).abs() < 1e-9);
    assert!(
        first < 3.2e-3 + 1e-12,
        "first impulse only when it penetrates within the step"
    );
    assert_eq!(counts.not_converged, 0);
}

#[test]
fn undamped_contact_restitution_matches_the_implicit_spring() {
    // τ_d = 0: e ≈ exp(−π·ω·δt/2) = 0.61 with ω = 316 rad/s (contact-sim.md §3.10, §5 test 2)
    let (_, _, _, v_in, v_out, _) = drop_point(
        0.1,
        Contact::Sap {
            k: 1e5,
            tau: 0.0,
            mu: 0.5,
        },
        0.3,
    );
    let e = v_out / v_in.abs();
    let predicted = (-std::f64::consts::PI * (1e5_f64).sqrt() * DT / 2.0).exp();
    eprintln!("τ_d = 0: impact {v_in:.3} m/s, restitution {e:.3} (predicted {predicted:.3})");
    assert!((v_in + (2.0 * G * 0.1).sqrt()).abs() < 0.01);
    assert!((e - 0.60).abs() < 0.03);
}

#[test]
fn near_rigid_contact_is_finite_and_as_stiff_as_the_step_allows() {
    let (peak, pen, _, _, _, counts) = drop_point(
        0.1,
        Contact::Sap {
            k: 1e10,
            tau: 0.0,
            mu: 0.5,
        },
        0.5,
    );
    // R_n = β²w/(4π²) ⇒ x ≈ m·g·δt²·R_n
    let expect = G * DT * DT * W_POINT / (4.0 * std::f64::consts::PI.powi(2));
    eprintln!(
        "near-rigid: penetration {pen:.3e} (expect {expect:.3e}), peak {peak:.2e}, {counts:?}"
    );
    assert!((pen - expect).abs() < 1e-3 * expect);
    assert!(peak < 2e-3, "near-rigid impacts stay close to inelastic");
    assert_eq!(counts.not_converged, 0);
}

// ---- 4. pushed box: stick–slip (contact-sim.md §5 test 4) ----

#[test]
fn pushed_box_sticks_until_mu_m_g_then_slides_and_stops() {
    let mut bx = Box6::new(Vector3::new(0.0, 0.0, -G), 1e5);
    let mut counts = Counts::default();
    let t_s = 0.5 * G / 2.0; // F = 2t reaches μmg = 4.905 N at 2.4525 s
    let x0 = bx.p.x;
    let mut x_at_ts = f64::NAN;
    let mut n = 0;
    while f64::from(n) * DT < t_s + 0.5 {
        let t = f64::from(n) * DT;
        counts.add(&bx.step(box_contact(), Vector3::new(2.0 * t, 0.0, 0.0)));
        n += 1;
        if x_at_ts.is_nan() && f64::from(n) * DT >= t_s {
            x_at_ts = bx.p.x - x0;
        }
    }
    let t = f64::from(n) * DT;
    let (v_expect, x_expect) = ((t - t_s).powi(2), (t - t_s).powi(3) / 3.0);
    eprintln!(
        "push: displacement at t_s {x_at_ts:.3e} m; at t = {t:.3}: v = {:.4} (expect {v_expect:.4}), \
         x = {:.4} (expect {x_expect:.4}); {counts:?}",
        bx.v.x,
        bx.p.x - x0
    );
    assert!(x_at_ts.abs() < 1e-5, "sticks before t_s (< 1e-5 m)");
    assert!((bx.v.x - v_expect).abs() < 0.01 * v_expect + 2e-3);
    assert!((bx.p.x - x0 - x_expect).abs() < 0.01 * x_expect + 2e-4);
    assert_eq!(counts.not_converged, 0);

    // release at 1 m/s: decelerates at μg, stops after 0.204 s and 0.102 m, then stays stuck
    let mut bx = Box6::new(Vector3::new(0.0, 0.0, -G), 1e5);
    bx.v.x = 1.0;
    let x0 = bx.p.x;
    let mut stop = None;
    let mut counts = Counts::default();
    for n in 1..=1000 {
        counts.add(&bx.step(box_contact(), Vector3::zeros()));
        if stop.is_none() && bx.v.x < 1e-3 {
            stop = Some((f64::from(n) * DT, bx.p.x - x0));
        }
        if n > 300 {
            assert!(
                bx.v.x.abs() < 1e-5,
                "stays stuck, no chatter: v = {}",
                bx.v.x
            );
        }
    }
    let (t_stop, x_stop) = stop.expect("stops");
    eprintln!("release: stops at {t_stop:.3} s after {x_stop:.4} m; {counts:?}");
    assert!((t_stop - 1.0 / (0.5 * G)).abs() < 3e-3);
    assert!((x_stop - 1.0 / (2.0 * 0.5 * G)).abs() < 2e-3);
}

// ---- 5. gliding (contact-sim.md §5 test 5) ----

/// Slide a 1 kg point on flat ground from `v_x`; returns (stop time, max height, min height).
fn slide(contact: Contact, v_x: f64) -> (f64, f64, f64) {
    let k = 1e5;
    let mut pm = PointMass::new(
        1.0,
        Vector3::new(0.0, 0.0, -G / k),
        Vector3::new(v_x, 0.0, 0.0),
        Vector3::new(0.0, 0.0, -G),
    );
    let (mut stop, mut zmax, mut zmin) = (f64::NAN, f64::NEG_INFINITY, f64::INFINITY);
    for n in 1..=600 {
        pm.step(contact, Vector3::zeros());
        zmax = zmax.max(pm.p.z);
        zmin = zmin.min(pm.p.z);
        if stop.is_nan() && pm.v.x <= 1e-6 {
            stop = f64::from(n) * DT;
        }
    }
    (stop, zmax, zmin)
}

#[test]
fn sap_cone_glides_while_sliding_and_lagged_hunt_crossley_does_not() {
    let x_ss = G / 1e5;
    let (stop, zmax, _) = slide(
        Contact::Sap {
            k: 1e5,
            tau: 0.0,
            mu: 0.5,
        },
        1.0,
    );
    eprintln!(
        "SAP slide from 1 m/s: stops at {stop:.3} s, hovers up to {:.3} mm",
        zmax * 1e3
    );
    assert!(
        (stop - 0.204).abs() < 2e-3,
        "stopping time is still μg-exact"
    );
    assert!(
        zmax > 0.3e-3 && zmax < 1.5e-3,
        "the documented artefact: hovering ≈ 1 mm"
    );

    let (stop, zmax, zmin) = slide(
        Contact::HuntCrossley {
            k: 1e5,
            d: 0.0,
            mu: 0.5,
        },
        1.0,
    );
    eprintln!("HC slide from 1 m/s: stops at {stop:.3} s, φ ∈ [{zmin:.4e}, {zmax:.4e}]");
    assert!((stop - 0.204).abs() < 3e-3);
    assert!(
        (zmax + x_ss).abs() < 1e-6 && (zmin + x_ss).abs() < 1e-6,
        "φ ≈ −mg/k throughout"
    );
}

// ---- 6. bilateral and limit constraints ----

/// A 1 kg point on a massless rod of length 1 m to a fixed pivot, swinging in the x–z plane
/// from horizontal. Returns the largest |‖p‖ − L| after the first 10 ms and the late-time drift
/// slope.
fn swing_pendulum(rod: impl Fn(f64) -> Holonomic, seconds: f64) -> (f64, f64, Counts) {
    let L = 1.0;
    let mut p: [f64; 2] = [L, 0.0];
    let mut v = [0.0, 0.0];
    let mut problem = SapProblem::new(2);
    let mut solver = new_solver(2);
    let mut counts = Counts::default();
    let (mut worst, mut late): (f64, Vec<(f64, f64)>) = (0.0, vec![]);
    let steps = (seconds / DT).round() as usize;
    for n in 0..steps {
        let d = (p[0] * p[0] + p[1] * p[1]).sqrt();
        let J = Matrix1x2::new(p[0] / d, p[1] / d);
        let A = DMatrix::identity(2, 2);
        let v0 = DVector::from_vec(v.to_vec());
        let v_star = DVector::from_vec(vec![v[0], v[1] - DT * G]);
        problem.reset(DT, &A, &v_star, &v0).expect("sizes");
        problem.add_constraint(rod(d - L), &J).expect("valid");
        let s = solver.solve(&problem);
        counts.add(&s);
        v = [solver.velocity()[0], solver.velocity()[1]];
        p = [p[0] + DT * v[0], p[1] + DT * v[1]];
        let err = ((p[0] * p[0] + p[1] * p[1]).sqrt() - L).abs();
        if n >= 10 {
            worst = worst.max(err);
        }
        if n >= steps / 2 {
            late.push((n as f64 * DT, err));
        }
    }
    // least-squares slope of the error over the second half
    let k = late.len() as f64;
    let (mt, me) = (
        late.iter().map(|x| x.0).sum::<f64>() / k,
        late.iter().map(|x| x.1).sum::<f64>() / k,
    );
    let slope = late.iter().map(|(t, e)| (t - mt) * (e - me)).sum::<f64>()
        / late.iter().map(|(t, _)| (t - mt).powi(2)).sum::<f64>();
    (worst, slope, counts)
}

#[test]
fn rod_constraint_drift_stays_below_1e_4_m() {
    // the Achilles-rod recipe k = 1e6 N/m, c = 2e3 N·s/m (τ = 2 ms): stretch ≈ F/k ≤ 3mg/k
    let (worst, slope, counts) = swing_pendulum(|g| Holonomic::new(g, 1e6, 2e-3), 10.0);
    eprintln!("rod k=1e6: max |g| = {worst:.3e} m, slope {slope:.2e} m/s, {counts:?}");
    assert!(worst < 1e-4, "issue #3: drift < 1e-4 m");
    // stretch F/k ≤ 3mg/k, plus the explicit-position drift δt·v²/(2L) per second held off
    // over the relaxation time δt + τ: at the bottom v² = 2gL
    let bound = 3.0 * G / 1e6 + (DT + 2e-3) * DT * (2.0 * G) / 2.0;
    assert!(worst < 1.05 * bound, "{worst:e} vs {bound:e}");
    assert!(slope < 1e-6, "no growth");
    assert_eq!(counts.not_converged, 0);
    assert!(
        counts.max <= 1,
        "a bilateral constraint is quadratic: one Newton step"
    );

    // near-rigid: what is left is the one-step curvature error of the explicit position update,
    // δt²·v²/(2L) with v² = 2gL at the bottom (9.8e-6 m), which no velocity-level constraint
    // linearised at q⁰ can remove (contact-sim.md §5 test 6 expected ≥ 10× smaller)
    let (worst_rigid, slope, _) = swing_pendulum(Holonomic::rigid, 10.0);
    eprintln!("rod k=∞: max |g| = {worst_rigid:.3e} m, slope {slope:.2e} m/s");
    assert!(worst_rigid < 1.01 * DT * DT * (2.0 * G) / 2.0);
    assert!(worst_rigid * 5.0 < worst, "near-rigid is ≥ 5× tighter");
    assert!(slope < 1e-7);
}

#[test]
fn rod_transmits_a_push_along_a_two_mass_chain() {
    // masses 1 kg and 3 kg on a line, joined by a 0.3 m rod; 4 N pushes the first
    let (m1, m2, L, F, k) = (1.0, 3.0, 0.3, 4.0, 1e6);
    let (mut x, mut v) = ([0.0, L], [0.0, 0.0]);
    let A = DMatrix::from_diagonal(&DVector::from_vec(vec![m1, m2]));
    let J = Matrix1x2::new(-1.0, 1.0); // g = x₂ − x₁ − L
    let mut problem = SapProblem::new(2);
    let mut solver = new_solver(2);
    let mut rod_force = 0.0;
    for _ in 0..1000 {
        let v_star = DVector::from_vec(vec![v[0] + DT * F / m1, v[1]]);
        problem
            .reset(DT, &A, &v_star, &DVector::from_vec(v.to_vec()))
            .expect("sizes");
        let id = problem
            .add_constraint(Holonomic::new(x[1] - x[0] - L, k, 2e-3), &J)
            .expect("valid");
        assert!(solver.solve(&problem).converged);
        v = [solver.velocity()[0], solver.velocity()[1]];
        x = [x[0] + DT * v[0], x[1] + DT * v[1]];
        rod_force = solver.force(id)[0];
    }
    let a = F / (m1 + m2);
    // compression γ < 0 pushes mass 2 forward: force on 2 is Jᵀ₂γ/δt = γ/δt
    eprintln!(
        "chain: v = {v:?}, rod force {rod_force:.5} (expect {:.5})",
        m2 * a
    );
    assert!((v[0] - a).abs() < 1e-3 * a && (v[1] - a).abs() < 1e-3 * a);
    assert!((rod_force - m2 * a).abs() < 1e-3 * m2 * a);
    assert!(
        ((x[1] - x[0] - L) + m2 * a / k).abs() < 1e-7,
        "compressed by F_rod/k"
    );
}

#[test]
fn joint_limit_stops_a_falling_joint_without_bounce() {
    // 1-DoF joint, inertia 0.1 kg·m², constant torque −2 N·m, lower limit at 0 from q = 0.1 rad
    let (I, tau) = (0.1, -2.0);
    let (mut q, mut v) = (0.1, 0.0);
    let A = DMatrix::from_element(1, 1, I);
    let mut problem = SapProblem::new(1);
    let mut solver = new_solver(1);
    let (mut q_min, mut torque, mut rebound) = (q, 0.0, 0.0_f64);
    let mut hit = false;
    for _ in 0..1000 {
        let v_star = DVector::from_element(1, v + DT * tau / I);
        problem
            .reset(DT, &A, &v_star, &DVector::from_element(1, v))
            .expect("sizes");
        let id = problem
            .add_constraint(Limit::near_rigid(q, DT), &RowVector1::new(1.0))
            .expect("valid");
        let s = solver.solve(&problem);
        assert!(s.converged && s.iterations <= 3);
        v = solver.velocity()[0];
        q += DT * v;
        q_min = q_min.min(q);
        hit |= solver.impulse(id)[0] > 0.0;
        if hit {
            rebound = rebound.max(v);
        }
        torque = solver.force(id)[0];
        assert!(solver.info(id).is_some_and(|i| i.near_rigid));
    }
    eprintln!(
        "limit: q_min = {q_min:.3e} rad, final torque {torque:.4}, rebound {rebound:.2e} rad/s"
    );
    assert!(q_min > -1e-5, "penetration of the limit < 1e-5 rad");
    assert!((torque + tau).abs() < 1e-6, "holds the load");
    assert!(rebound < 1e-3);
}

// ---- solver behaviour ----

/// A random SPD matrix with condition number about `cond`.
fn random_spd(n: usize, cond: f64, rng: &mut impl rand::Rng) -> DMatrix<f64> {
    let B = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
    let Q = B.qr().q();
    let d = DVector::from_fn(n, |i, _| cond.powf(i as f64 / (n.max(2) - 1) as f64));
    &Q * DMatrix::from_diagonal(&d) * Q.transpose()
}

#[test]
fn random_problems_converge_and_satisfy_momentum_balance_and_the_cone() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut counts = Counts::default();
    for trial in 0..300 {
        let nv = rng.random_range(1..=24);
        let A = random_spd(nv, 10f64.powf(rng.random_range(0.0..4.0)), &mut rng);
        let v_star = DVector::from_fn(nv, |_, _| rng.random_range(-2.0..2.0));
        let v0 = DVector::from_fn(nv, |_, _| rng.random_range(-2.0..2.0));
        let mut problem = SapProblem::new(nv);
        problem.reset(DT, &A, &v_star, &v0).expect("sizes");
        let mut ids = vec![];
        for _ in 0..rng.random_range(0..8) {
            let rows = if rng.random_bool(0.7) { 3 } else { 1 };
            let J = DMatrix::from_fn(rows, nv, |_, _| {
                if rng.random_bool(0.6) {
                    rng.random_range(-1.0..1.0)
                } else {
                    0.0
                }
            });
            let phi = rng.random_range(-2e-3..1e-3);
            let c: Constraint = match (rows, rng.random_range(0..2)) {
                (3, 0) => FrictionCone::new(
                    phi,
                    10f64.powf(rng.random_range(3.0..9.0)),
                    rng.random_range(0.0..0.01),
                    rng.random_range(0.0..1.0),
                )
                .into(),
                (3, _) => HuntCrossley::new(
                    phi,
                    10f64.powf(rng.random_range(3.0..7.0)),
                    rng.random_range(0.0..20.0),
                    rng.random_range(0.0..1.0),
                )
                .into(),
                (_, 0) => Holonomic::new(
                    phi,
                    10f64.powf(rng.random_range(3.0..12.0)),
                    rng.random_range(0.0..0.01),
                )
                .into(),
                _ => Limit::near_rigid(phi, DT).into(),
            };
            ids.push((problem.add_constraint(c, &J).expect("valid"), c, J));
        }
        let mut solver = new_solver(nv);
        let s = solver.solve(&problem);
        counts.add(&s);
        assert!(s.converged, "trial {trial}: {s:?}");
        let v = solver.velocity();
        assert!(v.iter().all(|x| x.is_finite()));
        // A(v − v*) = Σ Jᵢᵀγᵢ
        let mut jt = DVector::zeros(nv);
        for (id, c, J) in &ids {
            let g = DVector::from_column_slice(solver.impulse(*id));
            jt += J.transpose() * &g;
            if let Constraint::FrictionCone(fc) = c {
                let gt = (g[0] * g[0] + g[1] * g[1]).sqrt();
                assert!(
                    gt <= fc.friction * g[2] * (1.0 + 1e-9) + 1e-12,
                    "trial {trial}: outside the cone"
                );
            }
            if let Constraint::Limit(_) = c {
                assert!(g[0] >= 0.0);
            }
        }
        let lhs = &A * (v - &v_star);
        let scale = (&A * v).norm().max(jt.norm()).max(1e-12);
        assert!(
            (lhs - &jt).norm() <= 1e-5 * scale * (1.0 + A.norm()),
            "trial {trial}: momentum balance"
        );
        assert!((solver.generalized_impulse() - &jt).norm() <= 1e-9 * (1.0 + jt.norm()));
    }
    eprintln!(
        "random problems: {counts:?}, mean {:.2} iterations",
        counts.mean()
    );
    assert!(counts.max <= 30);
}

#[test]
fn degenerate_inputs_still_give_a_finite_velocity() {
    let A = DMatrix::identity(3, 3);
    let v_star = DVector::from_vec(vec![0.1, 0.0, -0.01]);
    let v0 = DVector::zeros(3);
    let mut problem = SapProblem::new(3);
    let mut solver = new_solver(3);

    // no constraints: v = v*, no Newton step
    problem.reset(DT, &A, &v_star, &v0).expect("sizes");
    let s = solver.solve(&problem);
    assert!(s.converged && s.iterations == 0 && solver.velocity() == &v_star);

    // an all-zero Jacobian: ignored
    let id = problem
        .add_constraint(FrictionCone::new(-1e-3, 1e5, 0.0, 0.5), &Matrix3::zeros())
        .expect("valid");
    let s = solver.solve(&problem);
    assert!(s.converged && solver.velocity() == &v_star);
    assert_eq!(
        solver.info(id).map(|i| i.mode),
        Some(ConstraintMode::Ignored)
    );
    assert_eq!(solver.impulse(id), &[0.0, 0.0, 0.0]);

    // huge and infinite stiffness: capped by the near-rigid floor
    for k in [1e20, f64::INFINITY] {
        problem.clear_constraints();
        let id = problem
            .add_constraint(FrictionCone::new(-1e-3, k, 0.0, 0.5), &Matrix3::identity())
            .expect("valid");
        let s = solver.solve(&problem);
        assert!(s.converged, "{s:?}");
        assert!(solver.velocity().iter().all(|x| x.is_finite()));
        assert!(solver.info(id).is_some_and(|i| i.near_rigid));
        assert!(solver.velocity()[2] > 0.0, "pushes the overlap apart");
    }

    // non-finite input: a status, and v = v⁰ when v* is the bad one
    let mut bad = v_star.clone();
    bad[1] = f64::NAN;
    problem.reset(DT, &A, &bad, &v0).expect("sizes");
    let s = solver.solve(&problem);
    assert_eq!(s.status, SapStatus::NonFiniteInput);
    assert!(!s.converged && solver.velocity() == &v0);

    // a massless direction covered by a constraint: H is still SPD
    let A0 = DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, 1.0, 0.0]));
    problem.reset(DT, &A0, &v_star, &v0).expect("sizes");
    problem
        .add_constraint(
            Holonomic::new(0.0, 1e6, 1e-3),
            &nalgebra::RowVector3::new(0.0, 0.0, 1.0),
        )
        .expect("valid");
    let s = solver.solve(&problem);
    assert!(s.converged && s.dynamics_matrix_not_spd, "{s:?}");
    assert!(solver.velocity().iter().all(|x| x.is_finite()));

    // an uncovered massless direction: shifted Hessian, finite v
    problem.clear_constraints();
    let s = solver.solve(&problem);
    assert!(solver.velocity().iter().all(|x| x.is_finite()), "{s:?}");

    // structural errors are errors
    assert!(matches!(
        problem.add_constraint(
            FrictionCone::new(0.0, 1e5, 0.0, 0.5),
            &DMatrix::<f64>::zeros(3, 4)
        ),
        Err(SapError::DimensionMismatch { .. })
    ));
    assert!(matches!(
        problem.add_constraint(Holonomic::new(0.0, 1e5, 0.0), &Matrix3::<f64>::identity()),
        Err(SapError::InvalidRows { .. })
    ));
    assert!(matches!(
        problem.add_constraint(
            FrictionCone::new(0.0, -1.0, 0.0, 0.5),
            &Matrix3::<f64>::identity()
        ),
        Err(SapError::InvalidParameter {
            name: "stiffness",
            ..
        })
    ));
    assert_eq!(problem.num_constraints(), 0, "nothing added on error");
}

#[test]
fn warm_start_from_the_solution_takes_no_newton_step() {
    let g = tilted_gravity(10.0);
    let mut pm = PointMass::new(1.0, Vector3::new(0.0, 0.0, g.z / 1e5), Vector3::zeros(), g);
    for _ in 0..50 {
        pm.step(sap_default(), Vector3::zeros());
    }
    let v = pm.solver.velocity().clone();
    let s = pm.solver.solve_with_guess(&pm.problem, &v);
    assert_eq!(
        (s.status, s.iterations, s.warm_start),
        (SapStatus::Converged, 0, WarmStart::Guess)
    );
    // and from v⁰ a quiescent sticking step needs at most one Newton step (contact-sim.md §3.8)
    let (s, _) = pm.step(sap_default(), Vector3::zeros());
    assert!(
        s.converged && s.iterations <= 1 && s.factorizations <= 1,
        "{s:?}"
    );
}

#[test]
fn diagonal_and_exact_delassus_agree_for_a_point_mass() {
    let g = tilted_gravity(35.0);
    let mut exact = PointMass::new(
        2.0,
        Vector3::new(0.0, 0.0, 2.0 * g.z / 1e5),
        Vector3::zeros(),
        g,
    );
    let mut diag = PointMass::new(2.0, exact.p, Vector3::zeros(), g);
    let params = SapParameters {
        delassus: DelassusEstimate::Diagonal,
        ..SapParameters::default()
    };
    diag.solver = SapSolver::new(3, 3, params).expect("valid");
    for _ in 0..100 {
        exact.step(sap_default(), Vector3::zeros());
        diag.step(sap_default(), Vector3::zeros());
    }
    assert!((exact.v - diag.v).norm() < 1e-12 && (exact.p - diag.p).norm() < 1e-12);
}

#[test]
fn planar_contact_rows_reproduce_the_spatial_slope() {
    // 2-row [t, n] contact on a planar point (nv = 2): same acceleration as the 3-D case
    let t = 35f64.to_radians();
    let mut problem = SapProblem::new(2);
    let mut solver = new_solver(2);
    let (mut p, mut v) = ([0.0, -G * t.cos() / 1e5], [0.0, 0.0]);
    let mut vs = vec![];
    let Contact::Sap { k, tau, mu } = sap_default() else {
        unreachable!()
    };
    for _ in 0..1000 {
        let v_star = DVector::from_vec(vec![v[0] + DT * G * t.sin(), v[1] - DT * G * t.cos()]);
        problem
            .reset(
                DT,
                &DMatrix::identity(2, 2),
                &v_star,
                &DVector::from_vec(v.to_vec()),
            )
            .expect("sizes");
        problem
            .add_constraint(
                FrictionCone::new(p[1], k, tau, mu),
                &nalgebra::Matrix2::identity(),
            )
            .expect("valid");
        assert!(solver.solve(&problem).converged);
        v = [solver.velocity()[0], solver.velocity()[1]];
        p = [p[0] + DT * v[0], p[1] + DT * v[1]];
        vs.push(v[0]);
    }
    // the Delassus scalar differs (‖I₂‖_F/2 vs ‖I₃‖_F/3), so compare the physics, not bits
    let (_, vs3, _) = run_point_on_slope(35.0, sap_default(), 1.0);
    let (a2, a3) = ((vs[999] - vs[99]) / 0.9, (vs3[999] - vs3[99]) / 0.9);
    assert!((a2 - a3).abs() < 1e-4 * a3, "{a2} vs {a3}");
}

#[test]
fn reset_with_impulse_matches_reset_with_v_star() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let nv = 9;
    let A = random_spd(nv, 1e3, &mut rng);
    let v0 = DVector::from_fn(nv, |_, _| rng.random_range(-1.0..1.0));
    let impulse = DVector::from_fn(nv, |_, _| rng.random_range(-0.1..0.1));
    let v_star = &v0 + A.clone().cholesky().expect("SPD").solve(&impulse);
    let J = DMatrix::from_fn(3, nv, |_, _| rng.random_range(-1.0..1.0));
    let (mut p1, mut p2) = (SapProblem::new(nv), SapProblem::new(nv));
    p1.reset(DT, &A, &v_star, &v0).expect("sizes");
    p2.reset_with_impulse(DT, &A, &v0, &impulse).expect("sizes");
    assert!((p1.free_motion_velocity() - p2.free_motion_velocity()).norm() < 1e-12);
    assert!(!p2.dynamics_regularized());
    for p in [&mut p1, &mut p2] {
        p.add_constraint(FrictionCone::new(-1e-3, 1e5, 1e-3, 0.5), &J)
            .expect("valid");
    }
    let (mut s1, mut s2) = (new_solver(nv), new_solver(nv));
    assert!(s1.solve(&p1).converged && s2.solve(&p2).converged);
    assert!((s1.velocity() - s2.velocity()).norm() < 1e-10);

    // a singular A is shifted for v*, and reported
    let A0 = DMatrix::from_diagonal(&DVector::from_fn(nv, |i, _| if i == 0 { 0.0 } else { 1.0 }));
    p2.reset_with_impulse(DT, &A0, &v0, &impulse)
        .expect("sizes");
    assert!(p2.dynamics_regularized());
    assert!(p2.free_motion_velocity().iter().all(|x| x.is_finite()));
}
