//! Forward kinematics: body poses, motion subspaces, velocities and bias accelerations.
//!
//! Implements: RBDA ch. 3-4 (recursive kinematics, `v_i = X_i v_λ + S_i q̇_i`,
//! `a_i = X_i a_λ + S_i v̇_i + c_J + v_i × S_i q̇_i`) with the floating base of Diss. 3.1.1
//! (see [`super::joint`]).
//!
//! Outputs (in [`Data`]): `x_up`, `x_world`, `r_wb`, `p_wb`, `s_body`, `s_world` from
//! [`forward_position`]; additionally `vel`, `acc_bias`, `c_joint`, `vel_world`, `acc_bias_world`
//! (bias accelerations at v̇ = 0) from [`forward_velocity`].

use super::joint::{self, JointKind};
use super::spatial::{ang, cross_motion, lin, vec6, Transform, Vec6};
use super::{Data, Model};
use nalgebra::{DVector, Vector3};

/// Joint transforms `x_up` and body-frame motion subspaces `s_body` only (what CRBA, RNEA and
/// ABA need; no world poses).
pub fn forward_joints(model: &Model, data: &mut Data, q: &DVector<f64>) {
    debug_assert_eq!(q.len(), model.nq);
    for (i, body) in model.bodies.iter().enumerate() {
        let xj = match body.joint {
            JointKind::Floating => {
                let (r, p) = joint::floating_pose(&q.as_slice()[body.q_idx..body.q_idx + 7]);
                let xj = Transform::from_pose(&r, &p);
                // S = diag(Rᵀ, Rᵀ) in body coordinates.
                for k in 0..3 {
                    let c = xj.e.column(k).into_owned();
                    data.s_body[body.v_idx + k] = vec6(&c, &Vector3::zeros());
                    data.s_body[body.v_idx + 3 + k] = vec6(&Vector3::zeros(), &c);
                }
                xj
            }
            ref kind => {
                data.s_body[body.v_idx] = joint::subspace_1dof(kind);
                joint::joint_transform_1dof(kind, q[body.q_idx])
            }
        };
        data.x_up[i] = xj.compose(&body.x_tree);
    }
}

/// Poses and motion subspaces for configuration `q` (length nq): [`forward_joints`] plus world
/// poses `x_world`, `r_wb`, `p_wb` and world motion subspaces `s_world`.
pub fn forward_position(model: &Model, data: &mut Data, q: &DVector<f64>) {
    forward_joints(model, data, q);
    for (i, body) in model.bodies.iter().enumerate() {
        let x_up = data.x_up[i];
        data.x_world[i] = match body.parent {
            Some(p) => x_up.compose(&data.x_world[p]),
            None => x_up,
        };
        let xw = &data.x_world[i];
        data.r_wb[i] = xw.e.transpose();
        data.p_wb[i] = xw.r;
        for k in body.v_idx..body.v_idx + body.joint.nv() {
            data.s_world[k] = xw.inv_apply_motion(&data.s_body[k]);
        }
    }
}

/// [`forward_position`] plus body velocities and bias accelerations (v̇ = 0) for `(q, v)`.
pub fn forward_velocity(model: &Model, data: &mut Data, q: &DVector<f64>, v: &DVector<f64>) {
    forward_position(model, data, q);
    for (i, body) in model.bodies.iter().enumerate() {
        let nvj = body.joint.nv();
        let mut vj = Vec6::zeros();
        for k in 0..nvj {
            vj += data.s_body[body.v_idx + k] * v[body.v_idx + k];
        }
        let cj = match body.joint {
            // c_J = [0; -ω_B × v_B] (see joint.rs).
            JointKind::Floating => vec6(&Vector3::zeros(), &(-ang(&vj).cross(&lin(&vj)))),
            _ => Vec6::zeros(),
        };
        data.c_joint[i] = cj;
        let (vp, ap) = match body.parent {
            Some(p) => (
                data.x_up[i].apply_motion(&data.vel[p]),
                data.x_up[i].apply_motion(&data.acc_bias[p]),
            ),
            None => (Vec6::zeros(), Vec6::zeros()),
        };
        let vi = vp + vj;
        data.vel[i] = vi;
        data.acc_bias[i] = ap + cj + cross_motion(&vi, &vj);
        let xw = &data.x_world[i];
        data.vel_world[i] = xw.inv_apply_motion(&vi);
        data.acc_bias_world[i] = xw.inv_apply_motion(&data.acc_bias[i]);
    }
}
