//! The time-stepping simulator: one step of the discrete dynamics with SAP-style convex contact.
//!
//! Implements contact-sim.md §3 (following Castro et al., "An Unconstrained Convex Formulation of
//! Compliant Contact", 2022), in the order of MuJoCo's pipeline stages:
//! 1. kinematics at (q⁰, v⁰); `M(q⁰)` by CRBA with reflected inertia (Diss. 3.26); bias
//!    `C(q⁰, v⁰)` by RNEA (Diss. 3.2);
//! 2. actuation: delayed, torque-speed-saturated motor torques (Diss. 3.4.3), joint springs and
//!    damping treated implicitly: `A = M + δt D + δt² K`, `k̃ = τ - C - K(q - q_rest) - D v - δt K v`,
//!    free motion `v* = v⁰ + δt A⁻¹ k̃`;
//! 3. constraints: candidate contacts (closed-form geometry, [`super::geometry`]), loop-closure
//!    rods (compliant, dairlib's 1e6 N/m, 2e3 N s/m), joint limits (near-rigid, within the
//!    window of contact-sim.md §3.2);
//! 4. the convex step problem, solved by Newton with exact line search ([`super::sap`]);
//! 5. semi-implicit Euler on the manifold: `q ← q ⊕ δt v⁺` (Diss. 3.1).
//!
//! Known artefacts of the formulation (documented in [`super::sap`]): gliding of sliding SAP-cone
//! contacts by up to `(δt+τ_d) μ |v_t|` (use the lagged Hunt-Crossley law for sliding pairs),
//! stiction creep ≈ σ δt g (1e-5 m/s at 1 ms), damping at a distance before touch-down, and the
//! near-rigid floor softening stiff contacts. A step never fails: a solver that does not converge
//! returns its best iterate and the status is counted.

use super::actuator::DelayLine;
use super::geometry::{self, Shape};
use super::sap::{
    FrictionCone, Holonomic, HuntCrossley, Limit, SapParameters, SapProblem, SapSolver, SapStats,
};
use super::world::{ContactLaw, ContactParams, World};
use crate::model::constraints::BodyPoint;
use crate::model::{self, jacobian, Data};
use crate::plant::{Observation, Plant};
use nalgebra::{DMatrix, DVector, Isometry3, Vector3};

/// Errors building a simulator.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// Sizes or values of the world or the initial state are wrong.
    #[error("invalid simulation setup: {0}")]
    Setup(String),
}

/// One contact at the end of a step, for logs and checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactReport {
    /// Index of the contact point / cylinder pair source (see `name` lookups in [`Simulator`]).
    pub source: usize,
    /// Index of the obstacle (or `usize::MAX` for a body cylinder).
    pub target: usize,
    /// Contact point (world).
    pub position: Vector3<f64>,
    /// Normal from the obstacle into the body.
    pub normal: Vector3<f64>,
    /// Signed distance at the start of the step (m).
    pub phi: f64,
    /// Force on the body (world, N).
    pub force: Vector3<f64>,
}

/// Statistics of the last step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepStats {
    /// Newton iterations.
    pub iterations: usize,
    /// Whether the solver converged.
    pub converged: bool,
    /// Constraint rows in the problem.
    pub rows: usize,
    /// Largest penetration among contacts at the start of the step (m, >= 0).
    pub max_penetration: f64,
    /// Largest loop-closure error |φ| at the start of the step (m).
    pub max_rod_error: f64,
}

#[derive(Debug, Clone, Copy)]
struct Candidate {
    source: usize,
    target: usize,
    position: Vector3<f64>,
    normal: Vector3<f64>,
    frame: [Vector3<f64>; 3],
    rows: usize,
    phi: f64,
}

/// The simulator: a [`World`] and its state, advanced in steps of `world.dt`.
#[derive(Debug)]
pub struct Simulator {
    world: World,
    data: Data,
    q: DVector<f64>,
    v: DVector<f64>,
    t: f64,
    steps: u64,
    delay: DelayLine,
    actuator_names: Vec<String>,
    problem: SapProblem,
    solver: SapSolver,
    // Scratch.
    a_mat: DMatrix<f64>,
    tau: DVector<f64>,
    v_star: DVector<f64>,
    v_mid: DVector<f64>,
    jrow: DMatrix<f64>,
    jb: DMatrix<f64>,
    jc: DMatrix<f64>,
    candidates: Vec<Candidate>,
    contact_ids: Vec<Option<super::sap::ConstraintId>>,
    contacts: Vec<ContactReport>,
    applied: Vec<f64>,
    /// Per actuator, the simulated time (s) in which the torque-speed curve cut the command.
    speed_limited: Vec<f64>,
    external: Vec<(BodyPoint, Vector3<f64>)>,
    stats: StepStats,
    nonconverged: u64,
}

fn tangent_frame(n: &Vector3<f64>) -> [Vector3<f64>; 3] {
    let a = if n.y.abs() < 0.9 {
        Vector3::y()
    } else {
        Vector3::x()
    };
    let t1 = a.cross(n).normalize();
    let t2 = n.cross(&t1);
    [t1, t2, *n]
}

impl Simulator {
    /// A simulator of `world` starting at `(q0, v0)` at time 0.
    pub fn new(world: World, q0: DVector<f64>, v0: DVector<f64>) -> Result<Self, SimError> {
        let m = &world.model;
        if q0.len() != m.nq || v0.len() != m.nv {
            return Err(SimError::Setup(format!(
                "initial state has {} positions and {} velocities, the model {} and {}",
                q0.len(),
                v0.len(),
                m.nq,
                m.nv
            )));
        }
        if q0.iter().chain(v0.iter()).any(|x| !x.is_finite()) {
            return Err(SimError::Setup("initial state is not finite".into()));
        }
        if !(world.dt > 0.0 && world.dt.is_finite()) {
            return Err(SimError::Setup(format!(
                "time step {} must be > 0",
                world.dt
            )));
        }
        if world.damping.len() != m.nv {
            return Err(SimError::Setup(
                "damping must have one entry per velocity".into(),
            ));
        }
        let nv = m.nv;
        let max_rows = 3
            * (world.points.len() * (world.obstacles.len() + world.cylinders.len())
                + 16 * world.cylinders.len() * world.obstacles.len().max(1))
            + world.rods.len()
            + 2 * nv;
        let solver = SapSolver::new(nv, max_rows, SapParameters::default())
            .map_err(|e| SimError::Setup(e.to_string()))?;
        let mut q = q0;
        model::integrate::normalize(m, &mut q);
        Ok(Self {
            data: Data::new(m),
            delay: DelayLine::new(world.actuators.len(), world.delay),
            actuator_names: world.actuators.iter().map(|a| a.name.clone()).collect(),
            problem: SapProblem::with_capacity(nv, max_rows),
            solver,
            a_mat: DMatrix::zeros(nv, nv),
            tau: DVector::zeros(nv),
            v_star: DVector::zeros(nv),
            v_mid: DVector::zeros(nv),
            jrow: DMatrix::zeros(1, nv),
            jb: DMatrix::zeros(3, nv),
            jc: DMatrix::zeros(3, nv),
            candidates: Vec::new(),
            contact_ids: Vec::new(),
            contacts: Vec::new(),
            applied: vec![0.0; world.actuators.len()],
            speed_limited: vec![0.0; world.actuators.len()],
            external: Vec::new(),
            stats: StepStats::default(),
            nonconverged: 0,
            q,
            v: v0,
            t: 0.0,
            steps: 0,
            world,
        })
    }

    /// The world being simulated.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Configuration (nq).
    pub fn q(&self) -> &DVector<f64> {
        &self.q
    }

    /// Velocity (nv).
    pub fn v(&self) -> &DVector<f64> {
        &self.v
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Steps whose contact solve did not converge (the best iterate was used).
    pub fn nonconverged_steps(&self) -> u64 {
        self.nonconverged
    }

    /// Statistics of the last step.
    pub fn last_stats(&self) -> StepStats {
        self.stats
    }

    /// Contacts with a nonzero force in the last step.
    pub fn contacts(&self) -> &[ContactReport] {
        &self.contacts
    }

    /// The nearest shape to contact point `point` (index into `world().points`) at the state
    /// of the start of the last step: signed distance from the sphere's surface, normal into
    /// the point, and the contact point on the sphere. `None` when there is nothing to touch.
    pub fn nearest(&self, point: usize) -> Option<geometry::Contact> {
        let p = &self.world.points[point];
        let c = p.point.position(&self.data);
        point_shapes(&self.world, &self.data)
            .map(|(_, shape)| {
                let g = geometry::sphere_vs(&shape, &c, p.radius);
                geometry::Contact {
                    point: c - g.normal * p.radius,
                    ..g
                }
            })
            .min_by(|a, b| a.phi.total_cmp(&b.phi))
    }

    /// Torques applied in the last step (after delay and saturation), per actuator.
    pub fn applied_torques(&self) -> &[f64] {
        &self.applied
    }

    /// Per actuator (command order), the simulated time (s) so far in which the torque-speed
    /// curve, not the constant torque limit, cut the (delayed) command by more than 1 %.
    pub fn speed_limited_time(&self) -> &[f64] {
        &self.speed_limited
    }

    /// Kinematics workspace at the state of the start of the last step (for reporting).
    pub fn data(&self) -> &Data {
        &self.data
    }

    /// Sets the external forces (world, N) applied at body points from now on (replaces any).
    pub fn set_external_forces(&mut self, forces: &[(BodyPoint, Vector3<f64>)]) {
        self.external.clear();
        self.external.extend_from_slice(forces);
    }

    /// Recomputes kinematics at the current state (for queries between steps).
    pub fn update_kinematics(&mut self) {
        model::kinematics::forward_velocity(&self.world.model, &mut self.data, &self.q, &self.v);
    }

    fn collect_candidates(w: &World, d: &Data, candidates: &mut Vec<Candidate>) {
        candidates.clear();
        let dt = w.dt;
        let margin = |vn: f64| 0.002f64.max(2.0 * dt * vn.abs());
        for (pi, p) in w.points.iter().enumerate() {
            let c = p.point.position(d);
            let vel = p.point.velocity(d);
            for (target, shape) in point_shapes(w, d) {
                let g = geometry::sphere_vs(&shape, &c, p.radius);
                if g.phi < margin(vel.dot(&g.normal)) {
                    candidates.push(Candidate {
                        source: pi,
                        target,
                        position: c - g.normal * p.radius,
                        normal: g.normal,
                        frame: tangent_frame(&g.normal),
                        rows: 3,
                        phi: g.phi,
                    });
                }
            }
        }
        // Cylinders against obstacles: a patch of points when an end face lies flat on the
        // obstacle, otherwise the support point.
        for (ci, cyl) in w.cylinders.iter().enumerate() {
            let pose = body_pose(d, cyl.body) * cyl.pose;
            for (oi, o) in w.obstacles.iter().enumerate() {
                let src = w.points.len() + ci;
                for g in cylinder_patch(&o.shape, &pose, cyl.radius, cyl.half_length) {
                    if g.phi < 0.002 {
                        candidates.push(Candidate {
                            source: src,
                            target: oi,
                            position: g.point,
                            normal: g.normal,
                            frame: tangent_frame(&g.normal),
                            rows: 3,
                            phi: g.phi,
                        });
                    }
                }
            }
        }
    }

    /// Advances one step of `world.dt`.
    pub fn step(&mut self) {
        let nv = self.world.model.nv;
        let dt = self.world.dt;
        let m = &self.world.model;
        // 1. Kinematics and dynamics at (q⁰, v⁰).
        model::kinematics::forward_velocity(m, &mut self.data, &self.q, &self.v);
        model::crba::crba_at(m, &mut self.data);
        model::rnea::rnea_at(m, &mut self.data, &self.v, None, true);
        // 2. Actuation, springs and damping.
        self.tau.fill(0.0);
        let u = self.delay.output(self.t);
        for (k, a) in self.world.actuators.iter().enumerate() {
            let ua = a.motor.saturate(u[k], self.v[a.v_idx]); // Diss. 3.4.3
            if ua.abs() < 0.99 * u[k].abs().min(a.motor.u_max) {
                self.speed_limited[k] += dt;
            }
            self.applied[k] = ua;
            self.tau[a.v_idx] += ua;
        }
        for (bp, f) in &self.external {
            let p = bp.position(&self.data);
            jacobian::translational(m, &self.data, bp.body, &p, &mut self.jb, 0, 1.0);
            self.tau += self.jb.tr_mul(f);
        }
        self.a_mat.copy_from(&self.data.mass);
        for k in 0..nv {
            let dmp = self.world.damping[k];
            self.a_mat[(k, k)] += dt * dmp;
            self.tau[k] -= self.data.tau[k] + dmp * self.v[k];
        }
        for s in &self.world.springs {
            self.a_mat[(s.v_idx, s.v_idx)] += dt * dt * s.stiffness;
            self.tau[s.v_idx] -=
                s.stiffness * (self.q[s.q_idx] - s.rest) + dt * s.stiffness * self.v[s.v_idx];
        }
        // v* = v⁰ + δt A⁻¹ k̃. The velocity-product (Coriolis, centrifugal) terms are then
        // re-evaluated at the mean of v⁰ and this predictor (one more RNEA), which removes the
        // secular energy gain of evaluating them at v⁰ alone.
        let chol = self.a_mat.clone().cholesky();
        self.v_star.copy_from(&self.tau);
        match &chol {
            Some(ch) => ch.solve_mut(&mut self.v_star),
            None => self.v_star.fill(0.0),
        }
        self.v_star *= dt;
        self.v_star += &self.v;
        self.tau += &self.data.tau; // back to τ without the bias C(q⁰, v⁰)
        self.v_mid.copy_from(&self.v);
        self.v_mid += &self.v_star;
        self.v_mid *= 0.5;
        model::rnea::rnea_at(m, &mut self.data, &self.v_mid, None, true);
        self.tau -= &self.data.tau;
        self.v_star.copy_from(&self.tau);
        match &chol {
            Some(ch) => ch.solve_mut(&mut self.v_star),
            None => self.v_star.fill(0.0),
        }
        self.v_star *= dt;
        self.v_star += &self.v;
        if self
            .problem
            .reset(dt, &self.a_mat, &self.v_star, &self.v)
            .is_err()
        {
            // Non-finite state: keep the state (a step cannot fail) and count it.
            self.nonconverged += 1;
            self.t += dt;
            self.steps += 1;
            return;
        }
        // 3. Constraints.
        let mut stats = StepStats::default();
        for r in &self.world.rods {
            let g0 = r.distance.phi(&self.data);
            stats.max_rod_error = stats.max_rod_error.max(g0.abs());
            r.distance
                .jacobian(m, &self.data, &mut self.jrow, 0, &mut self.jb);
            let tau_r = if r.stiffness.is_finite() && r.stiffness > 0.0 {
                r.damping / r.stiffness
            } else {
                0.0
            };
            let c = Holonomic::new(g0, r.stiffness, tau_r);
            let _ = self.problem.add_constraint(c, &self.jrow);
        }
        if self.world.joint_limits {
            for k in 0..nv {
                let lim = m.limits[k];
                if !(lim.lower.is_finite() || lim.upper.is_finite()) {
                    continue;
                }
                let b = &m.bodies[m.v_body[k]];
                let qk = self.q[b.q_idx];
                let window = 2.0 * dt * self.v[k].abs().max(self.v_star[k].abs()) + 1e-3;
                self.jrow.fill(0.0);
                if lim.lower.is_finite() && qk - lim.lower < window {
                    self.jrow[(0, k)] = 1.0;
                    let _ = self
                        .problem
                        .add_constraint(Limit::near_rigid(qk - lim.lower, dt), &self.jrow);
                }
                if lim.upper.is_finite() && lim.upper - qk < window {
                    self.jrow[(0, k)] = -1.0;
                    let _ = self
                        .problem
                        .add_constraint(Limit::near_rigid(lim.upper - qk, dt), &self.jrow);
                }
            }
        }
        Self::collect_candidates(&self.world, &self.data, &mut self.candidates);
        let mut contact_ids = std::mem::take(&mut self.contact_ids);
        contact_ids.clear();
        for c in &mut self.candidates {
            stats.max_penetration = stats.max_penetration.max(-c.phi);
            let w = &self.world;
            // Relative velocity Jacobian: J = R_WCᵀ (J_B(point) - J_A(point)).
            let (body_b, body_a, params, friction) = if c.source < w.points.len() {
                let p = &w.points[c.source];
                let (body_a, params) = if c.target < w.obstacles.len() {
                    (None, w.obstacles[c.target].params)
                } else {
                    let cyl = &w.cylinders[c.target - w.obstacles.len()];
                    (Some(cyl.body), cyl.params)
                };
                (
                    p.point.body,
                    body_a,
                    params,
                    p.friction.unwrap_or(params.friction),
                )
            } else {
                let cyl = &w.cylinders[c.source - w.points.len()];
                let params = w.obstacles[c.target].params;
                (Some(cyl.body), None, params, params.friction)
            };
            jacobian::translational(m, &self.data, body_b, &c.position, &mut self.jb, 0, 1.0);
            if body_a.is_some() {
                jacobian::translational(m, &self.data, body_a, &c.position, &mut self.jc, 0, 1.0);
                self.jb -= &self.jc;
            }
            // Rows [t1, t2, n]; a tangent row that is identically zero (planar robots) is
            // dropped, giving the 2-D cone [t, n].
            for (r, axis) in c.frame.iter().enumerate() {
                let row = axis.transpose() * &self.jb;
                self.jc.set_row(r, &row);
            }
            let t2_zero = self.jc.row(1).amax() < 1e-12;
            if t2_zero {
                c.rows = 2;
                let n_row = self.jc.row(2).into_owned();
                self.jc.set_row(1, &n_row);
            }
            let jmat = self.jc.rows(0, c.rows);
            let id = match params.law {
                ContactLaw::Cone => self.problem.add_constraint(
                    FrictionCone::new(c.phi, params.stiffness, params.dissipation, friction),
                    &jmat,
                ),
                ContactLaw::HuntCrossley => self.problem.add_constraint(
                    HuntCrossley::new(c.phi, params.stiffness, params.dissipation, friction),
                    &jmat,
                ),
            };
            contact_ids.push(id.ok());
        }
        // 4. Solve, warm-started from the previous step's velocity.
        let out: SapStats = self.solver.solve(&self.problem);
        stats.iterations = out.iterations;
        stats.converged = out.converged;
        stats.rows = self.problem.num_rows();
        if !out.converged {
            self.nonconverged += 1;
        }
        let v_next = self.solver.velocity().clone();
        // Contact forces for reports: f = R_WC γ / δt.
        self.contacts.clear();
        for (c, id) in self.candidates.iter().zip(contact_ids.iter()) {
            let Some(id) = id else { continue };
            let g = self.solver.impulse(*id);
            let (gt1, gt2, gn) = if c.rows == 2 {
                (g[0], 0.0, g[1])
            } else {
                (g[0], g[1], g[2])
            };
            let f = (c.frame[0] * gt1 + c.frame[1] * gt2 + c.frame[2] * gn) / dt;
            if f.norm() > 0.0 {
                self.contacts.push(ContactReport {
                    source: c.source,
                    target: c.target,
                    position: c.position,
                    normal: c.normal,
                    phi: c.phi,
                    force: f,
                });
            }
        }
        self.contact_ids = contact_ids;
        // 5. Integrate on the manifold.
        if v_next.iter().all(|x| x.is_finite()) {
            self.v.copy_from(&v_next);
            model::integrate::integrate_in_place(m, &mut self.q, &self.v, dt);
            model::integrate::normalize(m, &mut self.q);
        } else {
            self.nonconverged += 1;
        }
        self.stats = stats;
        self.t += dt;
        self.steps += 1;
    }
}

/// The shapes a contact point can touch at the kinematics `d`, each with its candidate target
/// index: the static obstacles, then the body cylinders (index `obstacles.len() + k`).
fn point_shapes<'a>(w: &'a World, d: &'a Data) -> impl Iterator<Item = (usize, Shape)> + 'a {
    let cylinders = w.cylinders.iter().map(|cyl| Shape::Cylinder {
        pose: body_pose(d, cyl.body) * cyl.pose,
        radius: cyl.radius,
        half_length: cyl.half_length,
    });
    w.obstacles
        .iter()
        .map(|o| o.shape)
        .chain(cylinders)
        .enumerate()
}

fn body_pose(d: &Data, body: usize) -> Isometry3<f64> {
    let rot = nalgebra::Rotation3::from_matrix_unchecked(d.r_wb[body]);
    Isometry3::from_parts(
        nalgebra::Translation3::from(d.p_wb[body]),
        nalgebra::UnitQuaternion::from_rotation_matrix(&rot),
    )
}

/// Contact points of a cylinder against an obstacle: when an end face lies (within 5°) flat on
/// a half-space or a box face, the vertices of the contact patch (on a box face: the face
/// corners inside the end disk, the points where the disk's rim crosses the face edges and the
/// 8 rim points that lie over the face; on a half-space: 8 rim points); otherwise the single
/// support point.
fn cylinder_patch(
    shape: &Shape,
    pose: &Isometry3<f64>,
    radius: f64,
    half_length: f64,
) -> Vec<geometry::Contact> {
    let axis = pose.rotation * Vector3::z();
    let flat = 5f64.to_radians().cos();
    let mut out = Vec::new();
    let single = || {
        geometry::cylinder_vs(shape, pose, radius, half_length)
            .into_iter()
            .collect()
    };
    match shape {
        Shape::HalfSpace { p, n } => {
            let along = axis.dot(n);
            if along.abs() < flat {
                return single();
            }
            // The end face facing the half-space: centre c, in-plane axes e1, e2.
            let c = pose.translation.vector - axis * (half_length * along.signum());
            let e1 = (pose.rotation * Vector3::x()).normalize();
            let e2 = axis.cross(&e1);
            for k in 0..8 {
                let th = k as f64 * std::f64::consts::FRAC_PI_4;
                let x = c + (e1 * th.cos() + e2 * th.sin()) * radius;
                let phi = n.dot(&(x - p));
                out.push(geometry::Contact {
                    phi,
                    normal: *n,
                    point: x - n * (phi * 0.5),
                });
            }
            out
        }
        Shape::Box { pose: bp, half } => {
            // The box face the cylinder is on (largest separation along a face normal).
            let face = geometry::cylinder_box_face(bp, half, pose, radius, half_length);
            let n = face.contact.normal;
            let along = axis.dot(&n);
            if along.abs() < flat {
                return single();
            }
            let k = face.axis;
            let (i, j) = ((k + 1) % 3, (k + 2) % 3);
            let face_c = bp.translation.vector + n * half[k];
            let ei = bp.rotation * Vector3::ith(i, 1.0);
            let ej = bp.rotation * Vector3::ith(j, 1.0);
            // End face of the cylinder facing the box.
            let c = pose.translation.vector - axis * (half_length * along.signum());
            // Disk centre projected into face coordinates.
            let dc = c - face_c;
            let (cx, cy) = (dc.dot(&ei), dc.dot(&ej));
            let (hx, hy) = (half[i], half[j]);
            let mut pts: Vec<(f64, f64)> = Vec::new();
            let inside = |x: f64, y: f64| (x - cx).powi(2) + (y - cy).powi(2) <= radius * radius;
            for (x, y) in [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)] {
                if inside(x, y) {
                    pts.push((x, y));
                }
            }
            // Rectangle edges against the circle.
            for &y in &[-hy, hy] {
                let dy = y - cy;
                if dy.abs() <= radius {
                    let s = (radius * radius - dy * dy).sqrt();
                    for x in [cx - s, cx + s] {
                        if x.abs() <= hx {
                            pts.push((x, y));
                        }
                    }
                }
            }
            for &x in &[-hx, hx] {
                let dx = x - cx;
                if dx.abs() <= radius {
                    let s = (radius * radius - dx * dx).sqrt();
                    for y in [cy - s, cy + s] {
                        if y.abs() <= hy {
                            pts.push((x, y));
                        }
                    }
                }
            }
            // Rim points over the face (all 8 when the disk lies inside it). Without them a
            // disk crossing one edge of a large face would rest on that edge alone, and a
            // disk off the face (near a corner, where no side face separates better) would
            // get phantom contacts from a rim drawn outside the face.
            for k in 0..8 {
                let th = k as f64 * std::f64::consts::FRAC_PI_4;
                let (x, y) = (cx + radius * th.cos(), cy + radius * th.sin());
                if x.abs() <= hx && y.abs() <= hy {
                    pts.push((x, y));
                }
            }
            for (x, y) in pts {
                let on_face = face_c + ei * x + ej * y;
                // The cylinder's end-face point above it, along the face normal.
                let h = (c - on_face).dot(&axis) / along;
                let phi = h;
                out.push(geometry::Contact {
                    phi,
                    normal: n,
                    point: on_face + n * (phi * 0.5),
                });
            }
            out
        }
        Shape::Cylinder { .. } => out,
    }
}

impl Plant for Simulator {
    fn time(&self) -> f64 {
        self.t
    }

    fn q_names(&self) -> &[String] {
        &self.world.model.q_names
    }

    fn v_names(&self) -> &[String] {
        &self.world.model.v_names
    }

    fn actuator_names(&self) -> &[String] {
        &self.actuator_names
    }

    fn observe(&self) -> Observation {
        Observation {
            t: self.t,
            q: self.q.clone(),
            v: self.v.clone(),
        }
    }

    fn command(&mut self, u: &[f64]) {
        self.delay.push(self.t, u);
    }

    fn advance_to(&mut self, t: f64) {
        while self.t + 0.5 * self.world.dt < t {
            self.step();
        }
    }
}

/// Contact parameters used when a task gives none: stiff, critically damped point contact.
pub const DEFAULT_CONTACT: ContactParams = ContactParams {
    stiffness: 2e5,
    dissipation: 0.01,
    friction: 0.8,
    law: ContactLaw::Cone,
};

#[cfg(test)]
mod tests {
    use super::*;

    fn support(y: f64) -> Shape {
        Shape::Box {
            pose: Isometry3::translation(0.8, y, 0.455),
            half: Vector3::new(0.2, 0.01, 0.024),
        }
    }

    #[test]
    fn tray_on_a_thin_support_touches_at_the_clipped_rectangle() {
        // The tray of tasks/tray_rest.toml resting on one support: the disk crosses both long
        // edges of the top face, giving 2 corners and 2 edge crossings, all at phi = 0.
        let tray = Isometry3::translation(0.7, 0.0, 0.490);
        let pts = cylinder_patch(&support(0.15), &tray, 0.228, 0.011);
        assert_eq!(pts.len(), 4, "{pts:?}");
        for c in &pts {
            assert!(c.phi.abs() < 1e-12, "{c:?}");
            assert!((c.normal - Vector3::z()).norm() < 1e-12);
            assert!((c.point.z - 0.479).abs() < 1e-12);
            assert!((0.6 - 1e-12..=1.0).contains(&c.point.x), "{c:?}");
            assert!((0.14 - 1e-12..=0.16 + 1e-12).contains(&c.point.y), "{c:?}");
            assert!((c.point.xy() - tray.translation.vector.xy()).norm() <= 0.228 + 1e-12);
        }
    }

    #[test]
    fn disk_over_one_edge_of_a_large_face_is_supported_by_its_rim_too() {
        // A table top [-0.5, 0.5]^2 and a disk centred 0.05 m inside its +x edge: besides the
        // two edge crossings, the rim points over the table carry it, so the patch surrounds
        // the centre instead of being the edge alone.
        let table = Shape::Box {
            pose: Isometry3::translation(0.0, 0.0, -0.05),
            half: Vector3::new(0.5, 0.5, 0.05),
        };
        let disk = Isometry3::translation(0.45, 0.0, 0.011);
        let pts = cylinder_patch(&table, &disk, 0.228, 0.011);
        let xs: Vec<f64> = pts.iter().map(|c| c.point.x).collect();
        assert!(xs.iter().any(|&x| x < 0.45 - 0.2), "{xs:?}");
        assert!(xs.iter().all(|&x| x <= 0.5 + 1e-12), "{xs:?}");
        assert_eq!(pts.len(), 2 + 5, "{pts:?}"); // 2 crossings + 5 rim points with x <= 0.5
    }

    #[test]
    fn disk_beside_a_face_corner_gets_no_phantom_contact() {
        // The disk's projection misses the top face diagonally beyond a corner, slightly below
        // the face plane; the top face still has the largest separation, but there is no
        // overlap, so no contact point.
        let disk = Isometry3::translation(0.8 + 0.2 + 0.04, 0.15 + 0.01 + 0.04, 0.479 + 0.0105);
        let pts = cylinder_patch(&support(0.15), &disk, 0.05, 0.011);
        assert!(pts.is_empty(), "{pts:?}");
    }
}
