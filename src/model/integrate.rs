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

/// The displacement `[θ a, Δp]` (world frame) from the free-body pose `p0` to `p1`, each
/// `[qw, qx, qy, qz, x, y, z]`: `q1 = exp(θ a) q0` by the shortest rotation (either quaternion
/// sign), `p1 = p0 + Δp`. Divided by a time step it is the twist `[ω, v]` that moves `p0` to `p1`
/// (a velocity estimate from two poses). Panics if a slice is shorter than 7.
pub fn free_body_difference(p0: &[f64], p1: &[f64]) -> [f64; 6] {
    let rot = |p: &[f64]| UnitQuaternion::from_quaternion(Quaternion::new(p[0], p[1], p[2], p[3]));
    let w = (rot(p1) * rot(p0).inverse()).scaled_axis();
    [w.x, w.y, w.z, p1[4] - p0[4], p1[5] - p0[5], p1[6] - p0[6]]
}

/// `v` such that `q0 ⊕ v = q1` (the inverse of [`integrate`] with h = 1).
pub fn difference(model: &Model, q0: &DVector<f64>, q1: &DVector<f64>) -> DVector<f64> {
    let mut v = DVector::zeros(model.nv);
    for b in &model.bodies {
        let (iq, iv) = (b.q_idx, b.v_idx);
        match b.joint {
            JointKind::Floating => {
                let d =
                    free_body_difference(&q0.as_slice()[iq..iq + 7], &q1.as_slice()[iq..iq + 7]);
                v.rows_mut(iv, 6).copy_from_slice(&d);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_body_difference_inverts_a_constant_twist() {
        use nalgebra::{UnitQuaternion, Vector3};
        let w = Vector3::new(0.3, -1.2, 2.0);
        let v = [0.5, -0.25, 0.1];
        let dt = 0.1;
        let q0 = UnitQuaternion::from_euler_angles(0.2, -0.4, 2.9);
        // World-frame ω: q1 = exp(ω dt) q0; negate q1 to check the double cover.
        let q1 = UnitQuaternion::from_scaled_axis(w * dt) * q0;
        let pose = |q: &UnitQuaternion<f64>, s: f64, x: [f64; 3]| {
            [s * q.w, s * q.i, s * q.j, s * q.k, x[0], x[1], x[2]]
        };
        let p0 = pose(&q0, 1.0, [0.7, 0.0, 0.49]);
        let x1 = [0.7 + v[0] * dt, v[1] * dt, 0.49 + v[2] * dt];
        for sign in [1.0, -1.0] {
            let est = free_body_difference(&p0, &pose(&q1, sign, x1)).map(|x| x / dt);
            for k in 0..3 {
                assert!((est[k] - w[k]).abs() < 1e-9, "{est:?}");
                assert!((est[3 + k] - v[k]).abs() < 1e-9, "{est:?}");
            }
        }
        assert_eq!(free_body_difference(&p0, &p0), [0.0; 6]);
    }
}
