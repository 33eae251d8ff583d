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

/// Mass matrix at the configuration of the last [`forward_position`] call.
///
/// Works in world coordinates (RBDA 6.2 with all quantities expressed in the base frame):
/// composite inertias `I^C_i` are accumulated in world coordinates, so that
/// `M_{jk} = s_jᵀ I^C_i s_k` for every joint j on the path from body i (owning k) to the root
/// needs only dot products, no transforms.
pub fn crba_at<'a>(model: &Model, data: &'a mut Data) -> &'a DMatrix<f64> {
    for i in 0..model.bodies.len() {
        data.composite[i] = model.bodies[i]
            .inertia
            .transform_to_parent(&data.x_world[i]);
    }
    for i in (0..model.bodies.len()).rev() {
        if let Some(p) = model.bodies[i].parent {
            let c = data.composite[i];
            data.composite[p] = data.composite[p].add(&c);
        }
    }
    let m = &mut data.mass;
    for (i, bi) in model.bodies.iter().enumerate() {
        let ic = &data.composite[i];
        for k in bi.v_idx..bi.v_idx + bi.joint.nv() {
            // F = I^C_i s_k (world coordinates).
            let f = ic.mul_motion(&data.s_world[k]);
            for kk in bi.v_idx..bi.v_idx + bi.joint.nv() {
                m[(kk, k)] = data.s_world[kk].dot(&f);
            }
            let mut j = bi.parent;
            while let Some(p) = j {
                let bj = &model.bodies[p];
                for kk in bj.v_idx..bj.v_idx + bj.joint.nv() {
                    let h = data.s_world[kk].dot(&f);
                    m[(kk, k)] = h;
                    m[(k, kk)] = h;
                }
                j = bj.parent;
            }
        }
    }
    // Diss. (3.26): M_ii += I_RI,i.
    for k in 0..model.nv {
        m[(k, k)] += model.armature[k];
    }
    // Entries between bodies on different branches are never written: zero since Data::new.
    &data.mass
}
