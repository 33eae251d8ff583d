//! Physics of the simulator, with numbers (issue: the simulator; contact-sim.md §5):
//! stick and slide on an incline, a drop without bounce, energy of a frictionless double
//! pendulum.

use ctl::model::constraints::BodyPoint;
use ctl::model::{samples, Model};
use ctl::sim::geometry::Shape;
use ctl::sim::world::{ContactLaw, ContactParams, ContactPoint, Obstacle, World};
use ctl::sim::Simulator;
use nalgebra::{DVector, Rotation3, UnitQuaternion, Vector3};

const G: f64 = 9.81;

fn world(model: Model, obstacles: Vec<Obstacle>, points: Vec<ContactPoint>) -> World {
    let nv = model.nv;
    World {
        model,
        obstacles,
        points,
        cylinders: vec![],
        rods: vec![],
        springs: vec![],
        damping: vec![0.0; nv],
        actuators: vec![],
        delay: 0.0,
        joint_limits: false,
        dt: 1e-3,
    }
}

fn cone(k: f64, tau_d: f64, mu: f64) -> ContactParams {
    ContactParams {
        stiffness: k,
        dissipation: tau_d,
        friction: mu,
        law: ContactLaw::Cone,
    }
}

/// A 1 kg box (0.2 x 0.2 x 0.1 m) resting with its 4 bottom corners on a plane tilted by
/// `theta` about y; returns the simulator and the down-slope unit vector.
fn incline(theta: f64, mu: f64) -> (Simulator, Vector3<f64>) {
    let size = Vector3::new(0.2, 0.2, 0.1);
    let model = samples::free_body("box", 1.0, &samples::box_inertia(1.0, &size));
    let rot = Rotation3::from_axis_angle(&Vector3::y_axis(), theta);
    let n = rot * Vector3::z();
    let ground = Obstacle {
        name: "slope".into(),
        shape: Shape::HalfSpace {
            p: Vector3::zeros(),
            n,
        },
        params: cone(1e5, 0.0, mu),
    };
    let mut points = vec![];
    for (i, (x, y)) in [(-0.1, -0.1), (0.1, -0.1), (0.1, 0.1), (-0.1, 0.1)]
        .iter()
        .enumerate()
    {
        points.push(ContactPoint {
            name: format!("corner{i}"),
            point: BodyPoint::new(&model, "box", &Vector3::new(*x, *y, -0.05)).unwrap(),
            radius: 0.0,
            friction: None,
        });
    }
    let mut q = DVector::zeros(7);
    let quat = UnitQuaternion::from_rotation_matrix(&rot);
    q[0] = quat.w;
    q[1] = quat.i;
    q[2] = quat.j;
    q[3] = quat.k;
    let c = n * 0.05; // corners just touching
    q[4] = c.x;
    q[5] = c.y;
    q[6] = c.z;
    let w = world(model, vec![ground], points);
    let down = rot * Vector3::x() * -theta.signum();
    (Simulator::new(w, q, DVector::zeros(6)).unwrap(), down)
}

fn position(sim: &Simulator) -> Vector3<f64> {
    Vector3::new(sim.q()[4], sim.q()[5], sim.q()[6])
}

#[test]
fn box_sticks_on_a_20_degree_slope() {
    let (mut sim, _) = incline(20f64.to_radians(), 0.5);
    for _ in 0..200 {
        sim.step(); // settle into the compliant contact
    }
    let p0 = position(&sim);
    for _ in 0..2000 {
        sim.step();
    }
    let moved = (position(&sim) - p0).norm();
    assert!(moved < 1e-3, "box crept {moved:e} m in 2 s");
    assert_eq!(sim.nonconverged_steps(), 0);
}

#[test]
fn box_slides_on_a_35_degree_slope_at_g_sin_minus_mu_cos() {
    let theta = 35f64.to_radians();
    let (mut sim, _) = incline(theta, 0.5);
    for _ in 0..100 {
        sim.step();
    }
    let v0 = Vector3::new(sim.v()[3], sim.v()[4], sim.v()[5]);
    let t = 0.5;
    for _ in 0..500 {
        sim.step();
    }
    let v1 = Vector3::new(sim.v()[3], sim.v()[4], sim.v()[5]);
    let a = (v1 - v0).norm() / t;
    let expect = G * (theta.sin() - 0.5 * theta.cos());
    assert!(
        (a - expect).abs() < 0.02 * expect,
        "a = {a}, expected {expect}"
    );
}

#[test]
fn sphere_dropped_from_half_a_metre_does_not_bounce_and_rests_shallow() {
    let r = 0.05;
    let m = 1.0;
    let model = samples::free_body(
        "ball",
        m,
        &(nalgebra::Matrix3::identity() * 0.4 * m * r * r),
    );
    let k = 1e5;
    let tau_d = 2.0 * (m / k).sqrt(); // critical damping (contact-sim.md §3.10)
    let ground = Obstacle {
        name: "ground".into(),
        shape: Shape::HalfSpace {
            p: Vector3::zeros(),
            n: Vector3::z(),
        },
        params: cone(k, tau_d, 0.8),
    };
    let point = ContactPoint {
        name: "ball".into(),
        point: BodyPoint::new(&model, "ball", &Vector3::zeros()).unwrap(),
        radius: r,
        friction: None,
    };
    let mut q = DVector::zeros(7);
    q[0] = 1.0;
    q[6] = 0.5 + r;
    let mut sim = Simulator::new(
        world(model, vec![ground], vec![point]),
        q,
        DVector::zeros(6),
    )
    .unwrap();
    let mut touched = false;
    let mut max_after = f64::NEG_INFINITY;
    let mut low = f64::INFINITY;
    for _ in 0..1500 {
        sim.step();
        let z = sim.q()[6] - r;
        if z < 1e-4 {
            touched = true;
        }
        if touched {
            max_after = max_after.max(z);
            low = low.min(z);
        }
    }
    assert!(touched);
    assert!(max_after < 1e-3, "bounced to {max_after} m");
    let rest = -(sim.q()[6] - r);
    assert!(rest > 0.0 && rest < 1e-3, "resting penetration {rest}");
    // Discrete equilibrium: penetration m g / k.
    assert!(
        (rest - m * G / k).abs() < 1e-6,
        "rest {rest} vs {}",
        m * G / k
    );
    assert!(low > -0.01);
}

/// Largest relative energy error of a frictionless double pendulum released from (1.2, -0.6)
/// rad, over 10 s at time step `dt`.
fn pendulum_energy_error(dt: f64) -> f64 {
    let model = samples::double_pendulum(1.0, 0.5);
    let mut q = DVector::zeros(2);
    q[0] = 1.2;
    q[1] = -0.6;
    let mut w = world(model.clone(), vec![], vec![]);
    w.dt = dt;
    let steps = (10.0 / dt).round() as usize;
    let mut sim = Simulator::new(w, q, DVector::zeros(2)).unwrap();
    let mut d = ctl::model::Data::new(&model);
    let mut energy = |sim: &Simulator| {
        let mm = ctl::model::crba::crba(&model, &mut d, sim.q()).clone();
        let ke = 0.5 * sim.v().dot(&(&mm * sim.v()));
        let pe = ctl::model::com::com(&model, &d).z * 2.0 * G;
        // Relative to the lowest potential (com at -0.75 m).
        ke + pe + 0.75 * 2.0 * G
    };
    let e0 = energy(&sim);
    let mut worst: f64 = 0.0;
    for _ in 0..steps {
        sim.step();
        worst = worst.max((energy(&sim) - e0).abs() / e0);
    }
    worst
}

/// The step is first order (semi-implicit Euler, contact-sim.md §3.9): its energy error is a
/// bounded oscillation of about ω δt / 2 (0.2 % at 1 ms for this pendulum), with no secular
/// drift thanks to the mid-step Coriolis evaluation (without it the error grows to 2.2 % in
/// 10 s at 1 ms). At 0.25 ms the energy holds within 0.1 % over 10 s.
#[test]
fn frictionless_double_pendulum_keeps_its_energy() {
    let fine = pendulum_energy_error(2.5e-4);
    assert!(fine < 1e-3, "relative energy error {fine} at 0.25 ms");
    let coarse = pendulum_energy_error(1e-3);
    assert!(coarse < 3e-3, "relative energy error {coarse} at 1 ms");
}
