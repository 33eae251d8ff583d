//! Configuration-space kinematics: `q̇ = N(q) v` and integration of q on the manifold.
//!
//! Implements: Diss. (3.1). For the floating base with world-frame angular velocity ω, the
//! quaternion derivative is `q̇_quat = ½ [0; ω] ⊗ q_quat` and one step of length h multiplies the
//! quaternion on the left by `exp(ω h / 2)`; positions integrate with the world-frame `ṗ`.

use super::joint::JointKind;
use super::Model;
use nalgebra::{DMatrix, DVector, Quaternion, UnitQuaternion, Vector3};

/// `q ⊕ v h`: integrates the configuration `q` with constant velocity `v` for time `h`,
/// writing the result into `out` (which may not alias `q`).
pub fn integrate(
    model: &Model,
    q: &DVector<f64>,
    v: &DVector<f64>,
    h: f64,
    out: &mut DVector<f64>,
) {
    out.copy_from(q);
    integrate_in_place(model, out, v, h);
}

/// `q ← q ⊕ v h` in place.
pub fn integrate_in_place(model: &Model, q: &mut DVector<f64>, v: &DVector<f64>, h: f64) {
    for b in &model.bodies {
        let (iq, iv) = (b.q_idx, b.v_idx);
        match b.joint {
            JointKind::Floating => {
                let w = Vector3::new(v[iv], v[iv + 1], v[iv + 2]);
                let quat = UnitQuaternion::from_quaternion(Quaternion::new(
                    q[iq],
                    q[iq + 1],
                    q[iq + 2],
                    q[iq + 3],
                ));
                let next = UnitQuaternion::from_scaled_axis(w * h) * quat;
                q[iq] = next.w;
                q[iq + 1] = next.i;
                q[iq + 2] = next.j;
                q[iq + 3] = next.k;
                for c in 0..3 {
                    q[iq + 4 + c] += h * v[iv + 3 + c];
                }
            }
            _ => q[iq] += h * v[iv],
        }
    }
}

/// `v` such that `q0 ⊕ v = q1` (the inverse of [`integrate`] with h = 1).
pub fn difference(model: &Model, q0: &DVector<f64>, q1: &DVector<f64>) -> DVector<f64> {
    let mut v = DVector::zeros(model.nv);
    for b in &model.bodies {
        let (iq, iv) = (b.q_idx, b.v_idx);
        match b.joint {
            JointKind::Floating => {
                let a = UnitQuaternion::from_quaternion(Quaternion::new(
                    q0[iq],
                    q0[iq + 1],
                    q0[iq + 2],
                    q0[iq + 3],
                ));
                let c = UnitQuaternion::from_quaternion(Quaternion::new(
                    q1[iq],
                    q1[iq + 1],
                    q1[iq + 2],
                    q1[iq + 3],
                ));
                let w = (c * a.inverse()).scaled_axis();
                for k in 0..3 {
                    v[iv + k] = w[k];
                    v[iv + 3 + k] = q1[iq + 4 + k] - q0[iq + 4 + k];
                }
            }
            _ => v[iv] = q1[iq] - q0[iq],
        }
    }
    v
}

/// `q̇ = N(q) v`, Diss. (3.1).
pub fn qdot(model: &Model, q: &DVector<f64>, v: &DVector<f64>) -> DVector<f64> {
    n_matrix(model, q) * v
}

/// The nq × nv matrix `N(q)` of Diss. (3.1).
pub fn n_matrix(model: &Model, q: &DVector<f64>) -> DMatrix<f64> {
    let mut n = DMatrix::zeros(model.nq, model.nv);
    for b in &model.bodies {
        let (iq, iv) = (b.q_idx, b.v_idx);
        match b.joint {
            JointKind::Floating => {
                let (w, x, y, z) = (q[iq], q[iq + 1], q[iq + 2], q[iq + 3]);
                // ½ [0; ω] ⊗ q: rows (qw, qx, qy, qz), columns (ωx, ωy, ωz).
                let rows = [[-x, -y, -z], [w, z, -y], [-z, w, x], [y, -x, w]];
                for (r, row) in rows.iter().enumerate() {
                    for (c, val) in row.iter().enumerate() {
                        n[(iq + r, iv + c)] = 0.5 * val;
                    }
                }
                for k in 0..3 {
                    n[(iq + 4 + k, iv + 3 + k)] = 1.0;
                }
            }
            _ => n[(iq, iv)] = 1.0,
        }
    }
    n
}

/// Normalises every floating-base quaternion of `q` in place; returns the largest deviation of
/// a quaternion norm from 1 before normalisation.
pub fn normalize(model: &Model, q: &mut DVector<f64>) -> f64 {
    let mut worst: f64 = 0.0;
    for b in &model.bodies {
        if b.joint == JointKind::Floating {
            let iq = b.q_idx;
            let n = (0..4).map(|k| q[iq + k] * q[iq + k]).sum::<f64>().sqrt();
            worst = worst.max((n - 1.0).abs());
            if n > 0.0 {
                for k in 0..4 {
                    q[iq + k] /= n;
                }
            }
        }
    }
    worst
}
