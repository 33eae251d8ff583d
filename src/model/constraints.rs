//! Holonomic constraints and contact points in terms of the model's frames.
//!
//! Implements: the loop-closure (distance) constraint used for Cassie's four-bar linkages,
//! `φ(q) = |p_a - p_b| - L` (Diss. 4.1 / FACTS: thigh point to heel-spring point, L = 0.5012 m),
//! with its Jacobian `J_h = nᵀ (J_a - J_b)` and bias
//! `J̇_h v = nᵀ (J̇_a v - J̇_b v) + (|Δv|² - (nᵀ Δv)²) / |Δp|`, used in Diss. (3.20); and contact
//! points `p = φ(q)` with `J_λ`, `J̇_λ v` of Diss. (3.3), (3.21).
//!
//! Requires [`super::kinematics::forward_velocity`] on the current state.

use super::jacobian;
use super::{Data, Model, ModelError};
use nalgebra::{DMatrix, Vector3};

/// A point rigidly attached to a frame, resolved to its body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyPoint {
    /// Body (`None`: the world).
    pub body: Option<usize>,
    /// The point in body coordinates.
    pub p_b: Vector3<f64>,
}

impl BodyPoint {
    /// The point `p_f` given in frame `frame` (by name).
    pub fn new(model: &Model, frame: &str, p_f: &Vector3<f64>) -> Result<Self, ModelError> {
        let f = model.frame_id(frame)?;
        Ok(Self {
            body: model.frames[f].body,
            p_b: jacobian::frame_point_in_body(model, f, p_f),
        })
    }

    /// Position in the world.
    #[inline]
    pub fn position(&self, data: &Data) -> Vector3<f64> {
        jacobian::point_world(data, self.body, &self.p_b)
    }

    /// Velocity in the world (requires velocity kinematics).
    #[inline]
    pub fn velocity(&self, data: &Data) -> Vector3<f64> {
        jacobian::point_velocity(data, self.body, &self.position(data))
    }

    /// `J̇ v` (requires velocity kinematics).
    #[inline]
    pub fn jdot_v(&self, data: &Data) -> Vector3<f64> {
        jacobian::point_jdot_v(data, self.body, &self.position(data))
    }

    /// Writes the 3 × nv translational Jacobian into rows `row..row+3` of `out`.
    #[inline]
    pub fn jacobian(&self, model: &Model, data: &Data, out: &mut DMatrix<f64>, row: usize) {
        let p = self.position(data);
        jacobian::translational(model, data, self.body, &p, out, row, 1.0);
    }
}

/// A distance (rod) constraint between two body points: `φ(q) = |p_a - p_b| - L`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Distance {
    /// First end point.
    pub a: BodyPoint,
    /// Second end point.
    pub b: BodyPoint,
    /// Rod length L (m).
    pub length: f64,
}

impl Distance {
    /// Constraint value `φ(q)` (m).
    pub fn phi(&self, data: &Data) -> f64 {
        (self.a.position(data) - self.b.position(data)).norm() - self.length
    }

    fn direction(&self, data: &Data) -> (Vector3<f64>, f64) {
        let d = self.a.position(data) - self.b.position(data);
        let n = d.norm();
        if n > 1e-12 {
            (d / n, n)
        } else {
            (Vector3::z(), 1e-12)
        }
    }

    /// Writes the 1 × nv Jacobian `J_h` into row `row` of `out`, using `scratch` (3 × nv).
    pub fn jacobian(
        &self,
        model: &Model,
        data: &Data,
        out: &mut DMatrix<f64>,
        row: usize,
        scratch: &mut DMatrix<f64>,
    ) {
        let (n, _) = self.direction(data);
        self.a.jacobian(model, data, scratch, 0);
        let ja = scratch.rows(0, 3).tr_mul(&n);
        self.b.jacobian(model, data, scratch, 0);
        let jb = scratch.rows(0, 3).tr_mul(&n);
        for k in 0..model.nv {
            out[(row, k)] = ja[k] - jb[k];
        }
    }

    /// Rate `φ̇ = J_h v` (m/s).
    pub fn phi_dot(&self, data: &Data) -> f64 {
        let (n, _) = self.direction(data);
        n.dot(&(self.a.velocity(data) - self.b.velocity(data)))
    }

    /// Bias `J̇_h v` (m/s²).
    pub fn jdot_v(&self, data: &Data) -> f64 {
        let (n, len) = self.direction(data);
        let dv = self.a.velocity(data) - self.b.velocity(data);
        let da = self.a.jdot_v(data) - self.b.jdot_v(data);
        let along = n.dot(&dv);
        n.dot(&da) + (dv.norm_squared() - along * along) / len
    }
}
