//! Joint models: the joint transform `X_J(q)`, motion subspace `S(q)` and bias `c_J` of each kind.
//!
//! Implements: RBDA ch. 4 (`jcalc`) for revolute and prismatic joints, and the floating base of
//! Diss. 3.1.1 with q = [qw, qx, qy, qz, x, y, z] and v = [ω_W; ṗ_W] (world-frame angular
//! velocity and world-frame velocity of the base origin). For the floating base, in body
//! coordinates `S = diag(Rᵀ, Rᵀ)` and `c_J = [0; -ω_B × v_B]`, so the spatial acceleration of the
//! body is `a_B = S v̇ + c_J` with v̇ the plain time derivative of v.

use super::spatial::{Transform, Vec6};
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// Kind of a joint between a body and its parent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointKind {
    /// Rotation about a unit axis given in the joint (= child) frame; nq = nv = 1.
    Revolute {
        /// Unit axis in the child frame.
        axis: Vector3<f64>,
    },
    /// Translation along a unit axis given in the joint frame; nq = nv = 1.
    Prismatic {
        /// Unit axis in the child frame.
        axis: Vector3<f64>,
    },
    /// Free-floating base: nq = 7 (quaternion wxyz, position), nv = 6 (world ω, world ṗ).
    Floating,
}

impl JointKind {
    /// Number of configuration coordinates.
    pub fn nq(&self) -> usize {
        match self {
            JointKind::Floating => 7,
            _ => 1,
        }
    }

    /// Number of velocity coordinates.
    pub fn nv(&self) -> usize {
        match self {
            JointKind::Floating => 6,
            _ => 1,
        }
    }
}

/// Unit quaternion from q = [qw, qx, qy, qz] (normalised on the way in).
#[inline]
pub fn quat_from_slice(q: &[f64]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// Joint transform `X_J = X_CJ` (from the joint's predecessor frame to the child frame) for a
/// one-dof joint at position `qi`.
#[inline]
pub fn joint_transform_1dof(kind: &JointKind, qi: f64) -> Transform {
    match kind {
        JointKind::Revolute { axis } => {
            let rot =
                nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(*axis), qi);
            Transform {
                e: rot.into_inner().transpose(),
                r: Vector3::zeros(),
            }
        }
        JointKind::Prismatic { axis } => Transform {
            e: Matrix3::identity(),
            r: axis * qi,
        },
        JointKind::Floating => Transform::identity(),
    }
}

/// Motion subspace column of a one-dof joint (constant in the child frame).
#[inline]
pub fn subspace_1dof(kind: &JointKind) -> Vec6 {
    match kind {
        JointKind::Revolute { axis } => Vec6::new(axis.x, axis.y, axis.z, 0.0, 0.0, 0.0),
        JointKind::Prismatic { axis } => Vec6::new(0.0, 0.0, 0.0, axis.x, axis.y, axis.z),
        JointKind::Floating => Vec6::zeros(),
    }
}

/// Floating joint: rotation matrix `R_WB` and position from q = [qw, qx, qy, qz, x, y, z].
#[inline]
pub fn floating_pose(q: &[f64]) -> (Matrix3<f64>, Vector3<f64>) {
    let r = quat_from_slice(&q[0..4]).to_rotation_matrix().into_inner();
    (r, Vector3::new(q[4], q[5], q[6]))
}
