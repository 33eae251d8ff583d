//! Composite-rigid-body algorithm: the joint-space mass matrix `M(q)`.
//!
//! Implements: RBDA Table 6.2 (CRBA) for the `M(q)` of the manipulator equation Diss. (3.2),
//! with the reflected rotor inertia `I_RI,i = ρ_i² I_rotor,i` added on the actuated joints'
//! diagonal, Diss. (3.26)-(3.27).
//!
//! Output: `data.mass` (nv × nv, symmetric, both triangles filled).

use super::kinematics::forward_position;
use super::{Data, Model};
use nalgebra::{DMatrix, DVector};

/// Mass matrix at `q`, reflected inertia included. Runs position kinematics first.
pub fn crba<'a>(model: &Model, data: &'a mut Data, q: &DVector<f64>) -> &'a DMatrix<f64> {
    forward_position(model, data, q);
    crba_at(model, data)
}

/// Mass matrix at the configuration of the last position kinematics call.
pub fn crba_at<'a>(model: &Model, data: &'a mut Data) -> &'a DMatrix<f64> {
    for (i, b) in model.bodies.iter().enumerate() {
        data.composite[i] = b.inertia;
    }
    let m = &mut data.mass;
    for i in (0..model.bodies.len()).rev() {
        let bi = &model.bodies[i];
        let ic = data.composite[i];
        if let Some(p) = bi.parent {
            let moved = ic.transform_to_parent(&data.x_up[i]);
            data.composite[p] = data.composite[p].add(&moved);
        }
        for k in bi.v_idx..bi.v_idx + bi.joint.nv() {
            // F = I^C_i S_k, a force in body-i coordinates.
            let mut f = ic.mul_motion(&data.s_body[k]);
            for kk in bi.v_idx..bi.v_idx + bi.joint.nv() {
                m[(kk, k)] = data.s_body[kk].dot(&f);
            }
            let mut j = i;
            while let Some(p) = model.bodies[j].parent {
                f = data.x_up[j].inv_apply_force(&f);
                j = p;
                let bj = &model.bodies[j];
                for kk in bj.v_idx..bj.v_idx + bj.joint.nv() {
                    let h = data.s_body[kk].dot(&f);
                    m[(kk, k)] = h;
                    m[(k, kk)] = h;
                }
            }
        }
    }
    // Diss. (3.26): M_ii += I_RI,i.
    for k in 0..model.nv {
        m[(k, k)] += model.armature[k];
    }
    // Zero the entries between bodies on different branches (never written above).
    // They are zero by construction only if initialised; `Data::new` zero-fills and no
    // algorithm writes them, so nothing to do here.
    &data.mass
}
