//! Tracking objectives of the OSC: output `y(q)`, its Jacobian `J_y`, bias `J̇_y v` and the
//! commanded output acceleration of Diss. (3.17), `ÿ_cmd = ÿ_des + K_p (y_des - y) + K_d (ẏ_des - ẏ)`.
//!
//! Kinds (issue #4): translational (a point of a frame in the world, or relative to another
//! frame, e.g. the foot relative to the pelvis of Table 4.1; the difference vector is expressed
//! in world axes), rotational (frame orientation; the error is the rotation vector of
//! `R_des Rᵀ`, world axes), joint angles, centre of mass. Gains are per axis (diagonal, as
//! Tables 4.7 and 4.9). With `yaw_frame`, position/velocity errors and gains are expressed in
//! the robot's yaw frame (4.8.2) and rotated back to the world.

use crate::model::constraints::BodyPoint;
use crate::model::{jacobian, Data, Model};
use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, UnitQuaternion, Vector3};

/// What an objective tracks.
#[derive(Debug, Clone, PartialEq)]
pub enum ObjectiveKind {
    /// A point on a body, in the world or relative to a point on another body.
    Translational {
        /// The tracked point.
        point: BodyPoint,
        /// Reference points: `y = p - mean(p_ref)` (empty: the world origin).
        relative_to: Vec<BodyPoint>,
    },
    /// The orientation of a body (quaternion reference, world-frame rotation-vector error).
    Rotational {
        /// Body index (`None`: world, meaningless but harmless).
        body: Option<usize>,
        /// Rotation of the tracked frame in its body.
        r_bf: Matrix3<f64>,
    },
    /// Joint angles (one-dof joints) by velocity and position index.
    Joint {
        /// (q index, v index) per tracked joint.
        coords: Vec<(usize, usize)>,
    },
    /// The centre of mass.
    Com,
}

/// One tracking objective with its weights and gains (all per output dimension).
#[derive(Debug, Clone, PartialEq)]
pub struct Objective {
    /// Name, for configs and logs.
    pub name: String,
    /// What is tracked.
    pub kind: ObjectiveKind,
    /// Weight `W` per dimension.
    pub w: DVector<f64>,
    /// Proportional gain per dimension.
    pub kp: DVector<f64>,
    /// Derivative gain per dimension.
    pub kd: DVector<f64>,
    /// Express errors and gains in the yaw frame of this body (4.8.2), if set.
    pub yaw_frame: Option<usize>,
}

/// Desired output trajectory at one instant. For rotational objectives `y` holds the quaternion
/// `[w, x, y, z]` and `ydot`/`yddot` the world angular velocity and acceleration.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// Desired output.
    pub y: DVector<f64>,
    /// Desired output velocity.
    pub ydot: DVector<f64>,
    /// Desired output acceleration (feed-forward).
    pub yddot: DVector<f64>,
}

impl Reference {
    /// Holding `y` at rest: zero velocity and acceleration of the objective's dimension `dim`
    /// (3 for a rotation, whose `y` is a quaternion).
    pub fn at_rest(y: DVector<f64>, dim: usize) -> Self {
        Self {
            y,
            ydot: DVector::zeros(dim),
            yddot: DVector::zeros(dim),
        }
    }
}

/// An objective evaluated at the current state.
#[derive(Debug, Clone)]
pub struct Evaluated {
    /// Output dimension.
    pub dim: usize,
    /// Jacobian `J_y` (dim × nv).
    pub j: DMatrix<f64>,
    /// Bias `J̇_y v` (dim).
    pub jdot_v: DVector<f64>,
    /// The output `y` itself (the unit quaternion `[w, x, y, z]` for rotations).
    pub y: DVector<f64>,
    /// Output position error `y_des - y` (world or joint coordinates; rotation vector for
    /// rotations).
    pub err: DVector<f64>,
    /// Output velocity `ẏ = J_y v`.
    pub ydot: DVector<f64>,
}

impl Objective {
    /// Output dimension.
    pub fn dim(&self) -> usize {
        match &self.kind {
            ObjectiveKind::Joint { coords } => coords.len(),
            _ => 3,
        }
    }

    /// Size of the output `y`: 4 (a unit quaternion) for rotations, else [`Self::dim`].
    pub fn output_len(&self) -> usize {
        match &self.kind {
            ObjectiveKind::Rotational { .. } => 4,
            _ => self.dim(),
        }
    }

    /// An evaluation workspace sized for this objective in a model with `nv` velocities.
    pub fn workspace(&self, nv: usize) -> Evaluated {
        let dim = self.dim();
        Evaluated {
            dim,
            j: DMatrix::zeros(dim, nv),
            jdot_v: DVector::zeros(dim),
            y: DVector::zeros(self.output_len()),
            err: DVector::zeros(dim),
            ydot: DVector::zeros(dim),
        }
    }

    /// The output `y`, `J_y`, `J̇_y v` and `ẏ` at the state of `data` (velocity kinematics must
    /// be current); `out.err` is left alone.
    pub fn kinematics(
        &self,
        model: &Model,
        data: &Data,
        q: &DVector<f64>,
        v: &DVector<f64>,
        out: &mut Evaluated,
        scratch: &mut DMatrix<f64>,
    ) {
        let nv = model.nv;
        if out.j.nrows() != self.dim() || out.j.ncols() != nv || out.y.len() != self.output_len() {
            *out = self.workspace(nv);
        }
        match &self.kind {
            ObjectiveKind::Translational { point, relative_to } => {
                let mut y = point.position(data);
                point.jacobian(model, data, &mut out.j, 0);
                let mut jdv = point.jdot_v(data);
                let share = 1.0 / relative_to.len().max(1) as f64;
                for r in relative_to {
                    y -= r.position(data) * share;
                    r.jacobian(model, data, scratch, 0);
                    out.j -= scratch.rows(0, 3) * share;
                    jdv -= r.jdot_v(data) * share;
                }
                out.y.copy_from_slice(y.as_slice());
                out.jdot_v.copy_from_slice(jdv.as_slice());
            }
            ObjectiveKind::Rotational { body, r_bf } => {
                let r_wf = jacobian::body_rotation(data, *body) * r_bf;
                jacobian::rotational(model, data, *body, &mut out.j, 0);
                let jdv = jacobian::angular_jdot_v(data, *body);
                let uq =
                    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r_wf));
                out.y.copy_from_slice(&[uq.w, uq.i, uq.j, uq.k]);
                out.jdot_v.copy_from_slice(jdv.as_slice());
            }
            ObjectiveKind::Joint { coords } => {
                out.j.fill(0.0);
                for (k, &(iq, iv)) in coords.iter().enumerate() {
                    out.j[(k, iv)] = 1.0;
                    out.y[k] = q[iq];
                    out.jdot_v[k] = 0.0;
                }
            }
            ObjectiveKind::Com => {
                // J_com and J̇_com v as the mass-weighted body-COM point quantities.
                out.j.fill(0.0);
                let mut total = 0.0;
                let mut c = Vector3::zeros();
                let mut jdv = Vector3::zeros();
                for (i, b) in model.bodies.iter().enumerate() {
                    let m = b.inertia.m;
                    if m <= 0.0 {
                        continue;
                    }
                    let p = data.r_wb[i] * (b.inertia.h / m) + data.p_wb[i];
                    jacobian::translational(model, data, Some(i), &p, scratch, 0, 1.0);
                    out.j += scratch.rows(0, 3) * m;
                    jdv += jacobian::point_jdot_v(data, Some(i), &p) * m;
                    c += p * m;
                    total += m;
                }
                if total > 0.0 {
                    out.j /= total;
                    c /= total;
                    jdv /= total;
                }
                out.y.copy_from_slice(c.as_slice());
                out.jdot_v.copy_from_slice(jdv.as_slice());
            }
        }
        out.ydot.gemv(1.0, &out.j, v, 0.0);
    }

    /// Evaluates `J_y`, `J̇_y v`, the position error and `ẏ` at the state of `data`
    /// (velocity kinematics must be current) against `reference`.
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate(
        &self,
        model: &Model,
        data: &Data,
        q: &DVector<f64>,
        v: &DVector<f64>,
        reference: &Reference,
        out: &mut Evaluated,
        scratch: &mut DMatrix<f64>,
    ) {
        self.kinematics(model, data, q, v, out, scratch);
        self.error(reference, out);
    }

    /// The position error `out.err = y_des - y` of the output in `out.y` (the world-frame
    /// rotation vector of `R_des Rᵀ` for rotations).
    pub fn error(&self, reference: &Reference, out: &mut Evaluated) {
        if let ObjectiveKind::Rotational { .. } = self.kind {
            let (qd, y) = (&reference.y, &out.y);
            let des = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                qd[0], qd[1], qd[2], qd[3],
            ));
            let cur =
                UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(y[0], y[1], y[2], y[3]));
            // World-frame rotation vector of R_des Rᵀ (shortest way).
            let e = (des * cur.inverse()).scaled_axis();
            out.err.copy_from_slice(e.as_slice());
        } else {
            for k in 0..out.dim {
                out.err[k] = reference.y[k] - out.y[k];
            }
        }
    }

    /// The objective's own trajectory at a state of a reference motion: `y(q)`, `ẏ = J_y v`,
    /// `ÿ = J_y v̇ + J̇_y v` (Diss. 4.5.1: task-space targets from the full-order trajectory by
    /// forward kinematics). `data` must hold the velocity kinematics of `(q, v)`; `ev` and
    /// `scratch` are work space. For rotations `y` is the unit quaternion `[w, x, y, z]`.
    #[allow(clippy::too_many_arguments)]
    pub fn output_at(
        &self,
        model: &Model,
        data: &Data,
        q: &DVector<f64>,
        v: &DVector<f64>,
        vdot: &DVector<f64>,
        ev: &mut Evaluated,
        scratch: &mut DMatrix<f64>,
        out: &mut Reference,
    ) {
        self.kinematics(model, data, q, v, ev, scratch);
        out.y.copy_from(&ev.y);
        out.ydot.copy_from(&ev.ydot);
        out.yddot.gemv(1.0, &ev.j, vdot, 0.0);
        out.yddot += &ev.jdot_v;
    }

    /// Commanded output acceleration of Diss. (3.17) from an evaluation: `ÿ_des + K_p e +
    /// K_d ė` with `ė = ẏ_des - ẏ`, or `ė = vel_err` when the caller supplies the (projected)
    /// velocity error (Diss. (4.10)). `yaw` rotates errors and gains into the yaw frame.
    /// Written into `out` (resized to the output dimension if needed; no allocation once it
    /// has the right size).
    pub fn command_into(
        &self,
        ev: &Evaluated,
        reference: &Reference,
        vel_err: Option<&DVector<f64>>,
        kd_scale: f64,
        yaw: Option<&Matrix3<f64>>,
        out: &mut DVector<f64>,
    ) {
        let dim = ev.dim;
        if out.len() != dim {
            *out = DVector::zeros(dim);
        }
        let ed = |k: usize| match vel_err {
            Some(v) => v[k],
            None => reference.ydot[k] - ev.ydot[k],
        };
        if let (Some(r), 3) = (yaw, dim) {
            // Errors in yaw-frame coordinates, gains there, command back to the world.
            let e3 = r.transpose() * Vector3::new(ev.err[0], ev.err[1], ev.err[2]);
            let d3 = r.transpose() * Vector3::new(ed(0), ed(1), ed(2));
            let mut cmd = Vector3::zeros();
            for k in 0..3 {
                cmd[k] = self.kp[k] * e3[k] + kd_scale * self.kd[k] * d3[k];
            }
            let cmd = r * cmd;
            for k in 0..3 {
                out[k] = reference.yddot[k] + cmd[k];
            }
            return;
        }
        for k in 0..dim {
            out[k] = reference.yddot[k] + self.kp[k] * ev.err[k] + kd_scale * self.kd[k] * ed(k);
        }
    }
}

/// The yaw-only rotation of a body's orientation (heading frame), world from yaw frame.
pub fn yaw_rotation(data: &Data, body: usize) -> Matrix3<f64> {
    let r = data.r_wb[body];
    let yaw = r[(1, 0)].atan2(r[(0, 0)]);
    Rotation3::from_axis_angle(&Vector3::z_axis(), yaw).into_inner()
}
