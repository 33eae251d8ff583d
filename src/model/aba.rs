//! Articulated-body algorithm: forward dynamics `v̇ = M⁻¹ (τ - C)`.
//!
//! Implements: RBDA Table 7.1 (ABA) for Diss. (3.2) without contact forces, with the reflected
//! inertia of Diss. (3.26) added to each joint's `D = Sᵀ I^A S` so that the result equals
//! `M⁻¹ (τ - C)` for the `M` of [`super::crba`]. Six-dof (floating) joints use a 6 × 6 `D`.
//!
//! Output: `data.vdot` (nv).

use super::kinematics::forward_joints;
use super::spatial::{ang, cross_force, cross_motion, lin, transform_matrix_to_parent, vec6, Vec6};
use super::{Data, Model};
use nalgebra::{DVector, Matrix6, Vector3, Vector6};

/// Forward dynamics at `(q, v, τ)`. Runs the joint kinematics first.
pub fn aba<'a>(
    model: &Model,
    data: &'a mut Data,
    q: &DVector<f64>,
    v: &DVector<f64>,
    tau: &DVector<f64>,
) -> &'a DVector<f64> {
    forward_joints(model, data, q);
    aba_at(model, data, v, tau)
}

/// Forward dynamics at the configuration of the last joint (or position) kinematics call.
pub fn aba_at<'a>(
    model: &Model,
    data: &'a mut Data,
    v: &DVector<f64>,
    tau: &DVector<f64>,
) -> &'a DVector<f64> {
    let nb = model.bodies.len();
    // Pass 1: velocities, bias accelerations c_i, and initial articulated quantities.
    for (i, b) in model.bodies.iter().enumerate() {
        let mut vj = Vec6::zeros();
        for k in b.v_idx..b.v_idx + b.joint.nv() {
            vj += data.s_body[k] * v[k];
        }
        let vp = match b.parent {
            Some(p) => data.x_up[i].apply_motion(&data.vel[p]),
            None => Vec6::zeros(),
        };
        let vi = vp + vj;
        let cj = if b.joint.nv() == 6 {
            vec6(&Vector3::zeros(), &(-ang(&vj).cross(&lin(&vj))))
        } else {
            Vec6::zeros()
        };
        data.vel[i] = vi;
        data.c_joint[i] = cj + cross_motion(&vi, &vj);
        data.art[i] = b.inertia.matrix();
        let iv = b.inertia.mul_motion(&vi);
        data.force[i] = cross_force(&vi, &iv);
    }
    // Pass 2: articulated-body inertias and bias forces, leaves to root.
    for i in (0..nb).rev() {
        let b = &model.bodies[i];
        let ia = data.art[i];
        let pa = data.force[i];
        let (ia_a, pa_a) = if b.joint.nv() == 1 {
            let k = b.v_idx;
            let s = data.s_body[k];
            let u = ia * s;
            let d = s.dot(&u) + model.armature[k];
            let dinv = 1.0 / d;
            let uu = tau[k] - s.dot(&pa);
            data.u_cols[k] = u;
            data.dinv1[k] = dinv;
            data.u_vec[k] = uu;
            let ia_a = ia - u * u.transpose() * dinv;
            let pa_a = pa + ia_a * data.c_joint[i] + u * (uu * dinv);
            (ia_a, pa_a)
        } else {
            let mut s = Matrix6::zeros();
            for c in 0..6 {
                s.set_column(c, &data.s_body[b.v_idx + c]);
            }
            let u = ia * s;
            let mut d = s.transpose() * u;
            for c in 0..6 {
                d[(c, c)] += model.armature[b.v_idx + c];
            }
            let dinv = d.try_inverse().unwrap_or_else(Matrix6::zeros);
            let mut uu = Vector6::zeros();
            for c in 0..6 {
                uu[c] = tau[b.v_idx + c] - s.column(c).dot(&pa);
                data.u_cols[b.v_idx + c] = u.column(c).into_owned();
                data.u_vec[b.v_idx + c] = uu[c];
            }
            data.dinv6[i] = dinv;
            let ud = u * dinv;
            let ia_a = ia - ud * u.transpose();
            let pa_a = pa + ia_a * data.c_joint[i] + ud * uu;
            (ia_a, pa_a)
        };
        if let Some(p) = b.parent {
            let x = data.x_up[i];
            data.art[p] += transform_matrix_to_parent(&ia_a, &x);
            data.force[p] += x.inv_apply_force(&pa_a);
        }
    }
    // Pass 3: accelerations, root to leaves. Gravity as a base acceleration -g.
    let a_world = vec6(&Vector3::zeros(), &(-model.gravity));
    for i in 0..nb {
        let b = &model.bodies[i];
        let x = &data.x_up[i];
        let ap = match b.parent {
            Some(p) => x.apply_motion(&data.acc[p]),
            None => x.apply_motion(&a_world),
        };
        let mut ai = ap + data.c_joint[i];
        if b.joint.nv() == 1 {
            let k = b.v_idx;
            let qdd = data.dinv1[k] * (data.u_vec[k] - data.u_cols[k].dot(&ai));
            data.vdot[k] = qdd;
            ai += data.s_body[k] * qdd;
        } else {
            let mut rhs = Vector6::zeros();
            for c in 0..6 {
                rhs[c] = data.u_vec[b.v_idx + c] - data.u_cols[b.v_idx + c].dot(&ai);
            }
            let qdd = data.dinv6[i] * rhs;
            for c in 0..6 {
                data.vdot[b.v_idx + c] = qdd[c];
                ai += data.s_body[b.v_idx + c] * qdd[c];
            }
        }
        data.acc[i] = ai;
    }
    &data.vdot
}
