//! Frame and point Jacobians (world-aligned) and their bias terms `J̇ v`.
//!
//! Implements: the kinematic Jacobian of Diss. 3.1.3 (`ṗ = J v`) and the bias `J̇ v` of
//! Diss. (3.3) for points rigidly attached to bodies. Rows are world-aligned: for a point P on
//! body B, the translational rows give the velocity of P in world axes, the rotational rows the
//! angular velocity of B in world axes. `J̇ v` is the classical acceleration of P (and the angular
//! acceleration of B) at v̇ = 0.
//!
//! Requires [`super::kinematics::forward_position`] (Jacobians) or
//! [`super::kinematics::forward_velocity`] (`J̇ v`) to have run on the same state.

use super::spatial::{ang, lin};
use super::{Data, Model};
use nalgebra::{DMatrix, Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

/// Position in the world of a point `p_b` given in the coordinates of `body` (`None`: world).
#[inline]
pub fn point_world(data: &Data, body: Option<usize>, p_b: &Vector3<f64>) -> Vector3<f64> {
    match body {
        Some(b) => data.r_wb[b] * p_b + data.p_wb[b],
        None => *p_b,
    }
}

/// Rotation `R_WB` of `body` (`None`: identity).
#[inline]
pub fn body_rotation(data: &Data, body: Option<usize>) -> Matrix3<f64> {
    body.map_or_else(Matrix3::identity, |b| data.r_wb[b])
}

/// Pose `X_WF` of frame `frame` in the world.
pub fn frame_pose(model: &Model, data: &Data, frame: usize) -> Isometry3<f64> {
    let f = &model.frames[frame];
    let x_wb = match f.body {
        Some(b) => {
            let rot = nalgebra::Rotation3::from_matrix_unchecked(data.r_wb[b]);
            Isometry3::from_parts(
                Translation3::from(data.p_wb[b]),
                UnitQuaternion::from_rotation_matrix(&rot),
            )
        }
        None => Isometry3::identity(),
    };
    x_wb * f.x_bf
}

/// Position in the world of the point `p_f` given in frame `frame`.
#[inline]
pub fn frame_point(model: &Model, data: &Data, frame: usize, p_f: &Vector3<f64>) -> Vector3<f64> {
    let f = &model.frames[frame];
    point_world(
        data,
        f.body,
        &(f.x_bf * nalgebra::Point3::from(*p_f)).coords,
    )
}

/// Position of `p_f` (frame coordinates) in the coordinates of the frame's body.
#[inline]
pub fn frame_point_in_body(model: &Model, frame: usize, p_f: &Vector3<f64>) -> Vector3<f64> {
    (model.frames[frame].x_bf * nalgebra::Point3::from(*p_f)).coords
}

/// Writes the 3 × nv translational Jacobian of the world point `p_w` rigidly attached to `body`
/// into rows `row..row+3` of `out` (which must have nv columns), scaled by `scale`.
pub fn translational(
    model: &Model,
    data: &Data,
    body: Option<usize>,
    p_w: &Vector3<f64>,
    out: &mut DMatrix<f64>,
    row: usize,
    scale: f64,
) {
    debug_assert_eq!(out.ncols(), model.nv);
    out.rows_mut(row, 3).fill(0.0);
    let mut cur = body;
    while let Some(b) = cur {
        let bd = &model.bodies[b];
        for k in bd.v_idx..bd.v_idx + bd.joint.nv() {
            let s = &data.s_world[k];
            let col = lin(s) + ang(s).cross(p_w);
            out[(row, k)] = scale * col.x;
            out[(row + 1, k)] = scale * col.y;
            out[(row + 2, k)] = scale * col.z;
        }
        cur = bd.parent;
    }
}

/// Writes the 3 × nv rotational Jacobian of `body` (world-aligned angular velocity) into rows
/// `row..row+3` of `out`.
pub fn rotational(
    model: &Model,
    data: &Data,
    body: Option<usize>,
    out: &mut DMatrix<f64>,
    row: usize,
) {
    out.rows_mut(row, 3).fill(0.0);
    let mut cur = body;
    while let Some(b) = cur {
        let bd = &model.bodies[b];
        for k in bd.v_idx..bd.v_idx + bd.joint.nv() {
            let s = &data.s_world[k];
            out[(row, k)] = s[0];
            out[(row + 1, k)] = s[1];
            out[(row + 2, k)] = s[2];
        }
        cur = bd.parent;
    }
}

/// Writes the 6 × nv Jacobian of frame `frame` (rows: angular, then linear velocity of the
/// frame origin; world-aligned) into rows `row..row+6` of `out`.
pub fn frame(model: &Model, data: &Data, frame: usize, out: &mut DMatrix<f64>, row: usize) {
    let f = &model.frames[frame];
    let p_w = point_world(data, f.body, &f.x_bf.translation.vector);
    rotational(model, data, f.body, out, row);
    translational(model, data, f.body, &p_w, out, row + 3, 1.0);
}

/// Velocity (world axes) of the world point `p_w` rigidly attached to `body`.
#[inline]
pub fn point_velocity(data: &Data, body: Option<usize>, p_w: &Vector3<f64>) -> Vector3<f64> {
    match body {
        Some(b) => {
            let vw = &data.vel_world[b];
            lin(vw) + ang(vw).cross(p_w)
        }
        None => Vector3::zeros(),
    }
}

/// Angular velocity (world axes) of `body`.
#[inline]
pub fn angular_velocity(data: &Data, body: Option<usize>) -> Vector3<f64> {
    body.map_or_else(Vector3::zeros, |b| ang(&data.vel_world[b]))
}

/// `J̇ v` of the point `p_w` on `body`: its classical acceleration at v̇ = 0 (world axes).
#[inline]
pub fn point_jdot_v(data: &Data, body: Option<usize>, p_w: &Vector3<f64>) -> Vector3<f64> {
    match body {
        Some(b) => {
            let vw = &data.vel_world[b];
            let aw = &data.acc_bias_world[b];
            let w = ang(vw);
            let vp = lin(vw) + w.cross(p_w);
            lin(aw) + ang(aw).cross(p_w) + w.cross(&vp)
        }
        None => Vector3::zeros(),
    }
}

/// `J̇ v` of the rotational Jacobian of `body`: its angular acceleration at v̇ = 0 (world axes).
#[inline]
pub fn angular_jdot_v(data: &Data, body: Option<usize>) -> Vector3<f64> {
    body.map_or_else(Vector3::zeros, |b| ang(&data.acc_bias_world[b]))
}
