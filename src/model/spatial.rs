//! Featherstone spatial algebra on nalgebra fixed-size types, angular first.
//!
//! Implements: Featherstone, *Rigid Body Dynamics Algorithms* (RBDA) ch. 2: motion vectors
//! `[ω; v]`, force vectors `[n; f]`, Plücker transforms and rigid-body spatial inertias.
//!
//! Notation: a [`Transform`] `X_CP` maps spatial vectors expressed in frame P (parent) into
//! frame C (child); Featherstone writes it ᶜX_P. It is stored as the rotation `E` (P axes to C
//! axes, i.e. `R_PC^T`) and the position `r` of C's origin in P coordinates, so that
//! `X = [E 0; -E r× E]` on motion vectors.

use nalgebra::{Isometry3, Matrix3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};

/// Spatial motion or force vector, angular part first (rows 0..3), linear part last (3..6).
pub type Vec6 = Vector6<f64>;

/// Skew-symmetric cross-product matrix `[a]×` with `[a]× b = a × b`.
#[inline]
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Angular part of a spatial vector.
#[inline]
pub fn ang(m: &Vec6) -> Vector3<f64> {
    Vector3::new(m[0], m[1], m[2])
}

/// Linear part of a spatial vector.
#[inline]
pub fn lin(m: &Vec6) -> Vector3<f64> {
    Vector3::new(m[3], m[4], m[5])
}

/// Builds a spatial vector from its angular and linear parts.
#[inline]
pub fn vec6(a: &Vector3<f64>, l: &Vector3<f64>) -> Vec6 {
    Vec6::new(a.x, a.y, a.z, l.x, l.y, l.z)
}

/// Motion cross product `m × n` (RBDA eq. 2.31, `crm(m) n`).
#[inline]
pub fn cross_motion(m: &Vec6, n: &Vec6) -> Vec6 {
    let (w, v) = (ang(m), lin(m));
    let (nw, nv) = (ang(n), lin(n));
    vec6(&w.cross(&nw), &(w.cross(&nv) + v.cross(&nw)))
}

/// Force cross product `m ×* f` (RBDA eq. 2.32, `crf(m) f`).
#[inline]
pub fn cross_force(m: &Vec6, f: &Vec6) -> Vec6 {
    let (w, v) = (ang(m), lin(m));
    let (n, fl) = (ang(f), lin(f));
    vec6(&(w.cross(&n) + v.cross(&fl)), &w.cross(&fl))
}

/// Plücker transform `X_CP` from frame P coordinates to frame C coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// Rotation from P axes to C axes (`R_PC^T`).
    pub e: Matrix3<f64>,
    /// Position of C's origin expressed in P.
    pub r: Vector3<f64>,
}

impl Default for Transform {
    fn default() -> Self {
        Self::identity()
    }
}

impl Transform {
    /// The identity transform.
    pub fn identity() -> Self {
        Self {
            e: Matrix3::identity(),
            r: Vector3::zeros(),
        }
    }

    /// Transform for a frame C whose pose in P is `X_PC` (rotation `R_PC`, origin `p_PC`).
    pub fn from_pose(rotation_pc: &Matrix3<f64>, p_pc: &Vector3<f64>) -> Self {
        Self {
            e: rotation_pc.transpose(),
            r: *p_pc,
        }
    }

    /// Transform from an isometry giving the pose of C in P.
    pub fn from_isometry(x_pc: &Isometry3<f64>) -> Self {
        Self::from_pose(
            &x_pc.rotation.to_rotation_matrix().into_inner(),
            &x_pc.translation.vector,
        )
    }

    /// The pose of C in P as rotation `R_PC` and origin `p_PC`.
    pub fn rotation_pc(&self) -> Matrix3<f64> {
        self.e.transpose()
    }

    /// The pose of C in P as an isometry.
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let rot = nalgebra::Rotation3::from_matrix_unchecked(self.e.transpose());
        Isometry3::from_parts(
            Translation3::from(self.r),
            UnitQuaternion::from_rotation_matrix(&rot),
        )
    }

    /// Composition `X_CA = X_CP * X_PA` (`self` is `X_CP`, `other` is `X_PA`).
    #[inline]
    pub fn compose(&self, other: &Transform) -> Transform {
        // E_CA = E_CP E_PA; r_CA (origin of C in A) = r_PA + E_PA^T r_CP.
        Transform {
            e: self.e * other.e,
            r: other.r + other.e.transpose() * self.r,
        }
    }

    /// Inverse transform `X_PC`.
    #[inline]
    pub fn inverse(&self) -> Transform {
        Transform {
            e: self.e.transpose(),
            r: -(self.e * self.r),
        }
    }

    /// `X m` on a motion vector.
    #[inline]
    pub fn apply_motion(&self, m: &Vec6) -> Vec6 {
        let w = ang(m);
        let v = lin(m);
        vec6(&(self.e * w), &(self.e * (v - self.r.cross(&w))))
    }

    /// `X⁻¹ m` on a motion vector (C coordinates to P coordinates).
    #[inline]
    pub fn inv_apply_motion(&self, m: &Vec6) -> Vec6 {
        let et = self.e.transpose();
        let w = et * ang(m);
        vec6(&w, &(et * lin(m) + self.r.cross(&w)))
    }

    /// `X* f` on a force vector (P coordinates to C coordinates).
    #[inline]
    pub fn apply_force(&self, f: &Vec6) -> Vec6 {
        let fl = lin(f);
        vec6(&(self.e * (ang(f) - self.r.cross(&fl))), &(self.e * fl))
    }

    /// `Xᵀ f = (X*)⁻¹ f` on a force vector (C coordinates to P coordinates).
    #[inline]
    pub fn inv_apply_force(&self, f: &Vec6) -> Vec6 {
        let et = self.e.transpose();
        let fl = et * lin(f);
        vec6(&(et * ang(f) + self.r.cross(&fl)), &fl)
    }

    /// The 6 × 6 matrix acting on motion vectors.
    pub fn motion_matrix(&self) -> Matrix6<f64> {
        let mut x = Matrix6::zeros();
        let erx = -self.e * skew(&self.r);
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.e);
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.e);
        x.fixed_view_mut::<3, 3>(3, 0).copy_from(&erx);
        x
    }

    /// Maps a point given in P coordinates into C coordinates.
    #[inline]
    pub fn apply_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.e * (p - self.r)
    }

    /// Maps a point given in C coordinates into P coordinates.
    #[inline]
    pub fn inv_apply_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.e.transpose() * p + self.r
    }
}

/// Rigid-body spatial inertia about the frame origin: mass `m`, first moment `h = m c` and
/// rotational inertia `ibar` about the origin (RBDA eq. 2.63, `I = [Ī, h×; h×ᵀ, m 1]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    /// Mass (kg).
    pub m: f64,
    /// First moment of mass `m c` (kg m), c the centre of mass.
    pub h: Vector3<f64>,
    /// Rotational inertia about the frame origin (kg m²).
    pub ibar: Matrix3<f64>,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::zero()
    }
}

impl Inertia {
    /// A massless body.
    pub fn zero() -> Self {
        Self {
            m: 0.0,
            h: Vector3::zeros(),
            ibar: Matrix3::zeros(),
        }
    }

    /// From mass, centre of mass `c` and rotational inertia `i_com` about the centre of mass,
    /// all in the body frame.
    pub fn from_com(m: f64, c: &Vector3<f64>, i_com: &Matrix3<f64>) -> Self {
        let cx = skew(c);
        Self {
            m,
            h: c * m,
            ibar: i_com - cx * cx * m,
        }
    }

    /// Sum of two inertias expressed in the same frame.
    #[inline]
    pub fn add(&self, o: &Inertia) -> Inertia {
        Inertia {
            m: self.m + o.m,
            h: self.h + o.h,
            ibar: self.ibar + o.ibar,
        }
    }

    /// `I m` for a motion vector `m`, giving a momentum (force-like) vector.
    #[inline]
    pub fn mul_motion(&self, mv: &Vec6) -> Vec6 {
        let w = ang(mv);
        let v = lin(mv);
        vec6(
            &(self.ibar * w + self.h.cross(&v)),
            &(v * self.m - self.h.cross(&w)),
        )
    }

    /// The inertia expressed in the parent frame P, given `x = X_CP` (self in C coordinates):
    /// `Xᵀ I X` computed in closed form (RBDA eq. 2.66).
    #[inline]
    pub fn transform_to_parent(&self, x: &Transform) -> Inertia {
        let et = x.e.transpose();
        let hy = et * self.h; // first moment, rotated into P axes, about C's origin
        let rx = skew(&x.r);
        let hyx = skew(&hy);
        let ibar = et * self.ibar * x.e - rx * rx * self.m - rx * hyx - hyx * rx;
        Inertia {
            m: self.m,
            h: hy + x.r * self.m,
            ibar,
        }
    }

    /// The 6 × 6 matrix form.
    pub fn matrix(&self) -> Matrix6<f64> {
        let mut i = Matrix6::zeros();
        let hx = skew(&self.h);
        i.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.ibar);
        i.fixed_view_mut::<3, 3>(0, 3).copy_from(&hx);
        i.fixed_view_mut::<3, 3>(3, 0).copy_from(&hx.transpose());
        i.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * self.m));
        i
    }
}

/// `Xᵀ A X` for a general symmetric 6 × 6 (articulated) inertia `A` in C coordinates and
/// `x = X_CP`: the same inertia expressed in P coordinates (RBDA eq. 2.66 for general inertias).
#[inline]
pub fn transform_matrix_to_parent(a: &Matrix6<f64>, x: &Transform) -> Matrix6<f64> {
    // Blocks of A: [A11 A12; A21 A22]. X = [E 0; -E r× E] =: [E 0; B E] with B = -E r×.
    // Xᵀ A X = [Eᵀ Bᵀ; 0 Eᵀ] [A11 A12; A21 A22] [E 0; B E]
    let e = &x.e;
    let et = e.transpose();
    let a11 = a.fixed_view::<3, 3>(0, 0).into_owned();
    let a12 = a.fixed_view::<3, 3>(0, 3).into_owned();
    let a21 = a.fixed_view::<3, 3>(3, 0).into_owned();
    let a22 = a.fixed_view::<3, 3>(3, 3).into_owned();
    // In rotated coordinates first: A' = Rot^T A Rot with Rot = diag(E, E).
    let b11 = et * a11 * e;
    let b12 = et * a12 * e;
    let b21 = et * a21 * e;
    let b22 = et * a22 * e;
    // Then the translation part: X_trans = [1 0; -r× 1]; X_transᵀ A' X_trans with (-r×)ᵀ = r×.
    let rx = skew(&x.r);
    // [1 r×; 0 1] [B11 B12; B21 B22] [1 0; -r× 1]
    let c11 = b11 + rx * b21; // top-left of left product
    let c12 = b12 + rx * b22;
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(c11 - c12 * rx));
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&c12);
    out.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(b21 - b22 * rx));
    out.fixed_view_mut::<3, 3>(3, 3).copy_from(&b22);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    fn sample() -> Transform {
        let rot = Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner();
        Transform::from_pose(&rot, &Vector3::new(0.2, -0.5, 0.9))
    }

    #[test]
    fn transform_matches_matrix_form() {
        let x = sample();
        let m = Vec6::new(0.1, 0.2, -0.3, 1.0, -2.0, 0.5);
        let xm = x.motion_matrix();
        assert!((x.apply_motion(&m) - xm * m).norm() < 1e-12);
        let xinv = xm.try_inverse().unwrap();
        assert!((x.inv_apply_motion(&m) - xinv * m).norm() < 1e-12);
        // X* = X^{-T}.
        assert!((x.apply_force(&m) - xinv.transpose() * m).norm() < 1e-12);
        assert!((x.inv_apply_force(&m) - xm.transpose() * m).norm() < 1e-12);
        assert!((x.inverse().motion_matrix() - xinv).norm() < 1e-12);
    }

    #[test]
    fn compose_matches_matrix_product() {
        let a = sample();
        let rot = Rotation3::from_euler_angles(-0.4, 0.2, 2.0).into_inner();
        let b = Transform::from_pose(&rot, &Vector3::new(-1.0, 0.3, 0.1));
        let ab = a.compose(&b);
        assert!((ab.motion_matrix() - a.motion_matrix() * b.motion_matrix()).norm() < 1e-12);
    }

    #[test]
    fn inertia_transform_matches_matrix_form() {
        let i = Inertia::from_com(
            2.5,
            &Vector3::new(0.1, -0.2, 0.05),
            &Matrix3::new(0.3, 0.01, 0.02, 0.01, 0.2, -0.03, 0.02, -0.03, 0.4),
        );
        let x = sample();
        let xm = x.motion_matrix();
        let expect = xm.transpose() * i.matrix() * xm;
        assert!((i.transform_to_parent(&x).matrix() - expect).norm() < 1e-12);
        assert!((transform_matrix_to_parent(&i.matrix(), &x) - expect).norm() < 1e-12);
        let m = Vec6::new(0.1, 0.2, -0.3, 1.0, -2.0, 0.5);
        assert!((i.mul_motion(&m) - i.matrix() * m).norm() < 1e-12);
    }

    #[test]
    fn cross_products_match_definitions() {
        let m = Vec6::new(0.1, 0.2, -0.3, 1.0, -2.0, 0.5);
        let n = Vec6::new(-0.5, 0.4, 0.3, 0.2, 0.1, -0.7);
        // crf(m) = -crm(m)^T.
        let mut crm = Matrix6::zeros();
        for k in 0..6 {
            let mut e = Vec6::zeros();
            e[k] = 1.0;
            crm.set_column(k, &cross_motion(&m, &e));
        }
        assert!((cross_force(&m, &n) + crm.transpose() * n).norm() < 1e-12);
    }
}
