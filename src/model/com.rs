//! Centre of mass of the whole tree and its Jacobian.
//!
//! `p_com = Σ m_i c_i / Σ m_i` and `J_com = Σ m_i J_{c_i} / Σ m_i`, computed per velocity
//! coordinate from subtree masses and first moments (one backward pass).
//!
//! Requires [`super::kinematics::forward_position`] on the same state.

use super::spatial::{ang, lin};
use super::{Data, Model};
use nalgebra::{DMatrix, Vector3};

/// Centre of mass in the world (m).
pub fn com(model: &Model, data: &Data) -> Vector3<f64> {
    let mut mass = 0.0;
    let mut moment = Vector3::zeros();
    for (i, b) in model.bodies.iter().enumerate() {
        mass += b.inertia.m;
        moment += data.r_wb[i] * b.inertia.h + data.p_wb[i] * b.inertia.m;
    }
    if mass > 0.0 {
        moment / mass
    } else {
        Vector3::zeros()
    }
}

/// Centre of mass (m) and its 3 × nv Jacobian written into rows `row..row+3` of `out`.
/// `sub_mass`/`sub_moment` are scratch buffers with one entry per body.
pub fn com_jacobian(
    model: &Model,
    data: &Data,
    out: &mut DMatrix<f64>,
    row: usize,
    sub_mass: &mut [f64],
    sub_moment: &mut [Vector3<f64>],
) -> Vector3<f64> {
    let nb = model.bodies.len();
    for (i, b) in model.bodies.iter().enumerate() {
        sub_mass[i] = b.inertia.m;
        sub_moment[i] = data.r_wb[i] * b.inertia.h + data.p_wb[i] * b.inertia.m;
    }
    for i in (0..nb).rev() {
        if let Some(p) = model.bodies[i].parent {
            sub_mass[p] += sub_mass[i];
            let m = sub_moment[i];
            sub_moment[p] += m;
        }
    }
    let total: f64 = model.bodies.iter().map(|b| b.inertia.m).sum();
    let inv = if total > 0.0 { 1.0 / total } else { 0.0 };
    out.rows_mut(row, 3).fill(0.0);
    for (i, b) in model.bodies.iter().enumerate() {
        for k in b.v_idx..b.v_idx + b.joint.nv() {
            let s = &data.s_world[k];
            let col = (lin(s) * sub_mass[i] + ang(s).cross(&sub_moment[i])) * inv;
            out[(row, k)] = col.x;
            out[(row + 1, k)] = col.y;
            out[(row + 2, k)] = col.z;
        }
    }
    let mut moment = Vector3::zeros();
    for (i, b) in model.bodies.iter().enumerate() {
        if b.parent.is_none() {
            moment += sub_moment[i];
        }
    }
    moment * inv
}
