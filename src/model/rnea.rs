//! Recursive Newton-Euler algorithm: inverse dynamics, the bias `C(q, v)` and gravity.
//!
//! Implements: RBDA Table 5.1 (RNEA) for the manipulator equation Diss. (3.2),
//! `τ = M(q) v̇ + C(q, v)` with `C` including gravity, plus `I_RI v̇` on the actuated joints for
//! the reflected inertia of Diss. (3.26) so that RNEA and [`super::crba`] agree. Gravity enters
//! as a fictitious base acceleration `-g`.
//!
//! Output: `data.tau` (nv).

use super::kinematics::forward_joints;
use super::spatial::{cross_force, cross_motion, vec6, Vec6};
use super::{Data, Model};
use nalgebra::{DVector, Vector3};

/// Generalized forces `τ = M v̇ + C(q, v)` at `(q, v, v̇)`. Runs the joint kinematics first.
pub fn rnea<'a>(
    model: &Model,
    data: &'a mut Data,
    q: &DVector<f64>,
    v: &DVector<f64>,
    vdot: &DVector<f64>,
) -> &'a DVector<f64> {
    forward_joints(model, data, q);
    rnea_at(model, data, v, Some(vdot), true)
}

/// The bias `C(q, v)` (Coriolis, centrifugal and gravity terms; `τ` at v̇ = 0).
pub fn bias<'a>(
    model: &Model,
    data: &'a mut Data,
    q: &DVector<f64>,
    v: &DVector<f64>,
) -> &'a DVector<f64> {
    forward_joints(model, data, q);
    rnea_at(model, data, v, None, true)
}

/// The generalized gravity force `g(q)` (`τ` at v = 0, v̇ = 0).
pub fn gravity<'a>(model: &Model, data: &'a mut Data, q: &DVector<f64>) -> &'a DVector<f64> {
    forward_joints(model, data, q);
    let v = DVector::zeros(model.nv);
    rnea_at(model, data, &v, None, true)
}

/// RNEA at the configuration of the last joint (or position) kinematics call. `vdot = None` means zero;
/// `with_gravity = false` leaves gravity out.
pub fn rnea_at<'a>(
    model: &Model,
    data: &'a mut Data,
    v: &DVector<f64>,
    vdot: Option<&DVector<f64>>,
    with_gravity: bool,
) -> &'a DVector<f64> {
    let g = if with_gravity {
        model.gravity
    } else {
        Vector3::zeros()
    };
    let a_world = vec6(&Vector3::zeros(), &(-g));
    // Forward pass: velocities, accelerations, body forces.
    for (i, b) in model.bodies.iter().enumerate() {
        let mut vj = Vec6::zeros();
        let mut aj = Vec6::zeros();
        for k in b.v_idx..b.v_idx + b.joint.nv() {
            vj += data.s_body[k] * v[k];
            if let Some(vd) = vdot {
                aj += data.s_body[k] * vd[k];
            }
        }
        let cj = if b.joint.nv() == 6 {
            // Floating base bias, see joint.rs: c_J = [0; -ω_B × v_B].
            vec6(
                &Vector3::zeros(),
                &(-super::spatial::ang(&vj).cross(&super::spatial::lin(&vj))),
            )
        } else {
            Vec6::zeros()
        };
        let x = &data.x_up[i];
        let (vp, ap) = match b.parent {
            Some(p) => (x.apply_motion(&data.vel[p]), x.apply_motion(&data.acc[p])),
            None => (Vec6::zeros(), x.apply_motion(&a_world)),
        };
        let vi = vp + vj;
        let ai = ap + aj + cj + cross_motion(&vi, &vj);
        data.vel[i] = vi;
        data.acc[i] = ai;
        let iv = b.inertia.mul_motion(&vi);
        data.force[i] = b.inertia.mul_motion(&ai) + cross_force(&vi, &iv);
    }
    // Backward pass: project onto joints, accumulate into parents.
    for i in (0..model.bodies.len()).rev() {
        let b = &model.bodies[i];
        let f = data.force[i];
        for k in b.v_idx..b.v_idx + b.joint.nv() {
            data.tau[k] = data.s_body[k].dot(&f);
        }
        if let Some(p) = b.parent {
            let fp = data.x_up[i].inv_apply_force(&f);
            data.force[p] += fp;
        }
    }
    // Diss. (3.26): reflected inertia acts on the joint acceleration.
    if let Some(vd) = vdot {
        for k in 0..model.nv {
            data.tau[k] += model.armature[k] * vd[k];
        }
    }
    &data.tau
}
