//! Closed-form contact geometry of the tray LCS (c3.md §1.3, §7.2; Diss. Fig. 5.4): signed
//! distance, unit normal (from body B to body A) and witness points for
//!
//! - a sphere (the end-effector and support contact points, radius 1 mm) vs the tray, a solid
//!   cylinder of radius R and half-length h about its body z axis ([`sphere_cylinder`]);
//! - the tray cylinder vs an axis-aligned box (the wall of Diss. 5.7.6, [`cylinder_box`]).
//!
//! Sphere–cylinder is exact: outside the cylinder the closest surface point is on a cap disk,
//! the side or a rim circle and n = (p − closest)/‖·‖; inside, φ = −min(R − ρ, h − z, h + z)
//! with the normal of the nearest face. Cylinder–box separates along the box face normals: for
//! each face f with outward normal n_f, φ_f = n_f·(s_f − p_f) with s_f the cylinder's support
//! point in −n_f; φ = max_f φ_f. This is the exact signed distance whenever the closest
//! features are a box face and a cylinder rim or cap point that projects onto that face (the
//! wall task: the tray edge against the wall's large face) and a lower bound otherwise (c3.md
//! §7.2 leaves the general case to GJK).
//!
//! Also the quaternion helpers of the LCS state (Drake convention [w, x, y, z], world-frame ω):
//! the rotation matrix, N(q) (q̇ = N(q) ω) and its left inverse N⁺ = 4 N(q̂)ᵀ (c3.md §1.8).

use nalgebra::{Matrix3, Matrix4x3, UnitQuaternion, Vector3, Vector4};

/// Signed distance, normal and witness points of one geometry pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairGeometry {
    /// Signed distance (m), negative in penetration.
    pub phi: f64,
    /// Unit normal from B to A (world).
    pub normal: Vector3<f64>,
    /// Witness point on A (world).
    pub on_a: Vector3<f64>,
    /// Witness point on B (world).
    pub on_b: Vector3<f64>,
}

/// A cylinder posed in the world: centre, rotation (body z = axis), radius, half-length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cylinder {
    /// Centre (world).
    pub center: Vector3<f64>,
    /// Body-to-world rotation.
    pub rotation: Matrix3<f64>,
    /// Radius (m).
    pub radius: f64,
    /// Half of the length along the body z axis (m).
    pub half_length: f64,
}

/// Sphere (A: centre, radius) vs cylinder (B).
pub fn sphere_cylinder(center: &Vector3<f64>, radius: f64, cyl: &Cylinder) -> PairGeometry {
    let r = &cyl.rotation;
    let pb = r.transpose() * (center - cyl.center);
    let (rr, h) = (cyl.radius, cyl.half_length);
    let rho = (pb.x * pb.x + pb.y * pb.y).sqrt();
    // Radial unit vector in the body frame (any when on the axis).
    let radial = if rho > 1e-12 {
        Vector3::new(pb.x / rho, pb.y / rho, 0.0)
    } else {
        Vector3::x()
    };
    let sz = if pb.z >= 0.0 { 1.0 } else { -1.0 };
    let (closest_b, normal_b, dist) = if rho <= rr && pb.z.abs() <= h {
        // Inside: nearest face.
        let (d_side, d_cap) = (rr - rho, h - pb.z.abs());
        if d_cap <= d_side {
            (
                Vector3::new(pb.x, pb.y, sz * h),
                Vector3::new(0.0, 0.0, sz),
                -d_cap,
            )
        } else {
            (radial * rr + Vector3::z() * pb.z, radial, -d_side)
        }
    } else if rho <= rr {
        // Above or below a cap.
        (
            Vector3::new(pb.x, pb.y, sz * h),
            Vector3::new(0.0, 0.0, sz),
            pb.z.abs() - h,
        )
    } else if pb.z.abs() <= h {
        // Beside the side wall.
        (radial * rr + Vector3::z() * pb.z, radial, rho - rr)
    } else {
        // Nearest to a rim circle.
        let c = radial * rr + Vector3::z() * (sz * h);
        let d = pb - c;
        let dn = d.norm();
        (c, d / dn, dn)
    };
    let normal = r * normal_b;
    let on_b = cyl.center + r * closest_b;
    PairGeometry {
        phi: dist - radius,
        normal,
        on_a: center - normal * radius,
        on_b,
    }
}

/// The point of the cylinder farthest along `dir` (world): the rim point (or, for `dir` along
/// the axis, the cap centre).
pub fn cylinder_support(cyl: &Cylinder, dir: &Vector3<f64>) -> Vector3<f64> {
    let axis = cyl.rotation.column(2).into_owned();
    let along = dir.dot(&axis);
    let perp = dir - axis * along;
    let pn = perp.norm();
    let radial = if pn > 1e-12 * dir.norm().max(1e-300) {
        perp / pn * cyl.radius
    } else {
        Vector3::zeros()
    };
    let cap = if along > 0.0 {
        cyl.half_length
    } else if along < 0.0 {
        -cyl.half_length
    } else {
        0.0
    };
    cyl.center + radial + axis * cap
}

/// An axis-aligned box: centre and half-sizes (world).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AaBox {
    /// Centre (world).
    pub center: Vector3<f64>,
    /// Half-sizes along x, y, z.
    pub half: Vector3<f64>,
}

/// Cylinder (A) vs axis-aligned box (B), separating along the box face normals (module docs).
pub fn cylinder_box(cyl: &Cylinder, bx: &AaBox) -> PairGeometry {
    let mut best: Option<PairGeometry> = None;
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            let mut n = Vector3::zeros();
            n[axis] = sign;
            let face = bx.center[axis] + sign * bx.half[axis];
            let s = cylinder_support(cyl, &(-n));
            let phi = sign * (s[axis] - face);
            if best.is_none_or(|b| phi > b.phi) {
                let mut on_b = s;
                on_b[axis] = face;
                for o in 0..3 {
                    if o != axis {
                        on_b[o] =
                            on_b[o].clamp(bx.center[o] - bx.half[o], bx.center[o] + bx.half[o]);
                    }
                }
                best = Some(PairGeometry {
                    phi,
                    normal: n,
                    on_a: s,
                    on_b,
                });
            }
        }
    }
    best.expect("six faces")
}

/// Unit quaternion [w, x, y, z] (normalised) of a raw 4-vector.
pub fn unit_quaternion(q: &Vector4<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// Body-to-world rotation of a raw [w, x, y, z] (normalised first).
pub fn rotation(q: &Vector4<f64>) -> Matrix3<f64> {
    unit_quaternion(q).to_rotation_matrix().into_inner()
}

/// N(q): q̇ = N(q) ω for a world-frame ω (c3.md §1.8).
pub fn quat_rate_map(q: &Vector4<f64>) -> Matrix4x3<f64> {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    Matrix4x3::new(-x, -y, -z, w, z, -y, -z, w, x, y, -x, w) * 0.5
}

/// `[a]×`, the cross-product matrix.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}
