//! Preallocated workspace for the algorithms of [`super`]. Each algorithm documents which fields
//! it reads and writes; nothing here allocates after [`Data::new`].

use super::spatial::{Inertia, Transform, Vec6};
use super::Model;
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Vector3};

/// Workspace and results of the rigid-body algorithms for one [`Model`].
#[derive(Debug, Clone)]
pub struct Data {
    /// `X_{i,λ(i)}`: parent-to-body transform of each body (kinematics).
    pub x_up: Vec<Transform>,
    /// `X_{i,0}`: world-to-body transform of each body (kinematics).
    pub x_world: Vec<Transform>,
    /// Rotation `R_WB` of each body (kinematics).
    pub r_wb: Vec<Matrix3<f64>>,
    /// Origin `p_WB` of each body in the world (kinematics).
    pub p_wb: Vec<Vector3<f64>>,
    /// Motion subspace columns in body coordinates, one per velocity coordinate (kinematics).
    pub s_body: Vec<Vec6>,
    /// Motion subspace columns in world coordinates, one per velocity coordinate (kinematics).
    pub s_world: Vec<Vec6>,
    /// Body spatial velocities in body coordinates (kinematics with v).
    pub vel: Vec<Vec6>,
    /// Body spatial bias accelerations (v̇ = 0), body coordinates (kinematics with v).
    pub acc_bias: Vec<Vec6>,
    /// Joint bias `c_J` per body (kinematics with v).
    pub c_joint: Vec<Vec6>,
    /// Body spatial velocities in world coordinates (kinematics with v).
    pub vel_world: Vec<Vec6>,
    /// Body spatial bias accelerations in world coordinates (kinematics with v).
    pub acc_bias_world: Vec<Vec6>,
    /// Scratch: body accelerations (RNEA, ABA).
    pub acc: Vec<Vec6>,
    /// Scratch: body forces (RNEA), articulated bias forces (ABA).
    pub force: Vec<Vec6>,
    /// Scratch: composite rigid-body inertias (CRBA).
    pub composite: Vec<Inertia>,
    /// Scratch: articulated-body inertias (ABA).
    pub art: Vec<Matrix6<f64>>,
    /// Scratch: `U = I^A S` columns per velocity coordinate (ABA).
    pub u_cols: Vec<Vec6>,
    /// Scratch: `D⁻¹` for 6-dof joints (ABA), per body.
    pub dinv6: Vec<Matrix6<f64>>,
    /// Scratch: `u = τ - Sᵀ p^A` per velocity coordinate (ABA).
    pub u_vec: DVector<f64>,
    /// Scratch: `D⁻¹` for one-dof joints, per velocity coordinate (ABA).
    pub dinv1: DVector<f64>,
    /// Mass matrix (CRBA), nv × nv, reflected inertia included.
    pub mass: DMatrix<f64>,
    /// Generalized forces (RNEA output), nv.
    pub tau: DVector<f64>,
    /// Generalized accelerations (ABA output), nv.
    pub vdot: DVector<f64>,
}

impl Data {
    /// Allocates a workspace for `model`.
    pub fn new(model: &Model) -> Self {
        let nb = model.bodies.len();
        let nv = model.nv;
        Self {
            x_up: vec![Transform::identity(); nb],
            x_world: vec![Transform::identity(); nb],
            r_wb: vec![Matrix3::identity(); nb],
            p_wb: vec![Vector3::zeros(); nb],
            s_body: vec![Vec6::zeros(); nv],
            s_world: vec![Vec6::zeros(); nv],
            vel: vec![Vec6::zeros(); nb],
            acc_bias: vec![Vec6::zeros(); nb],
            c_joint: vec![Vec6::zeros(); nb],
            vel_world: vec![Vec6::zeros(); nb],
            acc_bias_world: vec![Vec6::zeros(); nb],
            acc: vec![Vec6::zeros(); nb],
            force: vec![Vec6::zeros(); nb],
            composite: vec![Inertia::zero(); nb],
            art: vec![Matrix6::zeros(); nb],
            u_cols: vec![Vec6::zeros(); nv],
            dinv6: vec![Matrix6::zeros(); nb],
            u_vec: DVector::zeros(nv),
            dinv1: DVector::zeros(nv),
            mass: DMatrix::zeros(nv, nv),
            tau: DVector::zeros(nv),
            vdot: DVector::zeros(nv),
        }
    }
}
