//! Closed-form contact geometry: signed distance, normal and witness points between the
//! primitives of the simulator's scenes.
//!
//! Pairs: sphere (or point, radius 0) vs half-space (the ground), vs box (the box-jump box, the
//! down-jump platform, tray supports and wall), vs cylinder (end-effector points vs the tray);
//! cylinder vs half-space and cylinder vs box (tray vs wall and supports: the cylinder's support
//! point, or for a tilted cylinder beside a face the deepest end-disk point over the face).
//! Convention: `normal` points from A (first argument's partner, the obstacle) into B (the
//! moving primitive); `phi < 0` means overlap; `point` is the contact point midway between the
//! witness points.

use nalgebra::{Isometry3, Point3, Vector3};

/// Result of a distance query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Signed distance (m), negative when overlapping.
    pub phi: f64,
    /// Unit normal from the obstacle A into the moving body B (world).
    pub normal: Vector3<f64>,
    /// Contact point (world), midway between the witness points.
    pub point: Vector3<f64>,
}

/// A static or moving primitive shape in world coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// Half-space `{x : nᵀ(x - p) <= 0}` with outward unit normal `n` through point `p`.
    HalfSpace {
        /// Point on the boundary plane.
        p: Vector3<f64>,
        /// Outward unit normal.
        n: Vector3<f64>,
    },
    /// Box with pose `pose` (centre and axes) and half extents.
    Box {
        /// Pose of the box centre in the world.
        pose: Isometry3<f64>,
        /// Half extents along the box axes (m).
        half: Vector3<f64>,
    },
    /// Solid cylinder along its local z axis.
    Cylinder {
        /// Pose of the cylinder centre in the world.
        pose: Isometry3<f64>,
        /// Radius (m).
        radius: f64,
        /// Half length along z (m).
        half_length: f64,
    },
}

/// Sphere of `radius` at world centre `c` against `shape`.
pub fn sphere_vs(shape: &Shape, c: &Vector3<f64>, radius: f64) -> Contact {
    let (phi_center, normal) = match shape {
        Shape::HalfSpace { p, n } => (n.dot(&(c - p)), *n),
        Shape::Box { pose, half } => {
            let local = pose.inverse_transform_point(&Point3::from(*c)).coords;
            let (d, n_local) = box_distance(&local, half);
            (d, pose.rotation * n_local)
        }
        Shape::Cylinder {
            pose,
            radius: r,
            half_length,
        } => {
            let local = pose.inverse_transform_point(&Point3::from(*c)).coords;
            let (d, n_local) = cylinder_distance(&local, *r, *half_length);
            (d, pose.rotation * n_local)
        }
    };
    let phi = phi_center - radius;
    // Witness on B: c - r n; on A: c - (phi_center) n; midpoint.
    let point = c - normal * ((radius + phi_center) * 0.5);
    Contact { phi, normal, point }
}

/// Signed distance from a point (box coordinates) to a box and the outward normal.
fn box_distance(p: &Vector3<f64>, half: &Vector3<f64>) -> (f64, Vector3<f64>) {
    let q = p.abs() - half;
    if q.x > 0.0 || q.y > 0.0 || q.z > 0.0 {
        let outside = Vector3::new(q.x.max(0.0), q.y.max(0.0), q.z.max(0.0));
        let d = outside.norm();
        let dir = Vector3::new(
            outside.x * p.x.signum(),
            outside.y * p.y.signum(),
            outside.z * p.z.signum(),
        );
        (d, dir / d)
    } else {
        // Inside: the nearest face.
        let mut axis = 0;
        for k in 1..3 {
            if q[k] > q[axis] {
                axis = k;
            }
        }
        let mut n = Vector3::zeros();
        n[axis] = if p[axis] >= 0.0 { 1.0 } else { -1.0 };
        (q[axis], n)
    }
}

/// Signed distance from a point (cylinder coordinates) to a solid z-cylinder and the normal.
fn cylinder_distance(p: &Vector3<f64>, r: f64, h: f64) -> (f64, Vector3<f64>) {
    let rho = (p.x * p.x + p.y * p.y).sqrt();
    let radial = if rho > 1e-12 {
        Vector3::new(p.x / rho, p.y / rho, 0.0)
    } else {
        Vector3::x()
    };
    let dr = rho - r;
    let dz = p.z.abs() - h;
    let zdir = Vector3::new(0.0, 0.0, if p.z >= 0.0 { 1.0 } else { -1.0 });
    if dr > 0.0 && dz > 0.0 {
        let v = radial * dr + zdir * dz;
        let d = v.norm();
        (d, v / d)
    } else if dr > dz {
        (dr, radial)
    } else {
        (dz, zdir)
    }
}

/// The point of a cylinder (pose, radius, half length) farthest along `dir`.
fn cylinder_support(
    pose: &Isometry3<f64>,
    radius: f64,
    half_length: f64,
    dir: &Vector3<f64>,
) -> Vector3<f64> {
    let axis = pose.rotation * Vector3::z();
    let along = axis.dot(dir);
    let radial = dir - axis * along;
    let rn = radial.norm();
    let mut s = pose.translation.vector + axis * (half_length * along.signum());
    if rn > 1e-12 {
        s += radial * (radius / rn);
    }
    s
}

/// A cylinder (pose, radius, half length) against a half-space or a box face: the deepest point
/// of the cylinder along the obstacle's normal (the support point), measured to the obstacle.
pub fn cylinder_vs(
    shape: &Shape,
    pose: &Isometry3<f64>,
    radius: f64,
    half_length: f64,
) -> Option<Contact> {
    let support = |dir: &Vector3<f64>| cylinder_support(pose, radius, half_length, dir);
    match shape {
        Shape::HalfSpace { n, .. } => {
            let s = support(&(-n));
            let c = sphere_vs(shape, &s, 0.0);
            Some(c)
        }
        Shape::Box { pose: bpose, half } => {
            let faces = box_faces(bpose, half, pose, radius, half_length);
            let face = sat_face(&faces);
            // The support point must lie over the face: a tilted disk whose lowest point is
            // beyond the face's edge (a tray overhanging a support's end, or tilted over a
            // narrow bar) would otherwise be held by the face's plane where there is no box.
            // Then every face is measured by the deepest end-disk point over it
            // (`deepest_over_face`; the support point where that lies over the face). A face
            // whose deepest point lies beyond the box's far side along that face's normal is
            // not touched (the disk passes beside the box there). Of the faces the disk
            // penetrates, the shallowest is the contact (SAT's rule: the way out of the box
            // is along it); if it penetrates none, the nearest. So a tray tilted across a
            // narrow bar rests on the bar's top face, where its rim crosses it, rather than on
            // the top face's plane beside the bar or pushed out through the bar's side. If no
            // part of a disk is over any face, the box touches the disk at the closest point
            // of the SAT face's rectangle to the support point, measured to the cylinder,
            // pushing along the cylinder's surface normal.
            if support_over_face(&face, bpose, half) {
                return Some(face.contact);
            }
            let (mut inside, mut outside): (Option<Contact>, Option<Contact>) = (None, None);
            for f in &faces {
                let c = if support_over_face(f, bpose, half) {
                    Some(f.contact)
                } else {
                    deepest_over_face(f, bpose, half, pose, radius, half_length)
                };
                let Some(c) = c else { continue };
                if c.phi > 0.0 {
                    if outside.is_none_or(|b| c.phi < b.phi) {
                        outside = Some(c);
                    }
                } else if c.phi >= -2.0 * half[f.axis] && inside.is_none_or(|b| c.phi > b.phi) {
                    inside = Some(c);
                }
            }
            if let Some(c) = inside.or(outside) {
                return Some(c);
            }
            let k = face.axis;
            let mut q = bpose
                .inverse_transform_point(&Point3::from(face.contact.point))
                .coords;
            for a in 0..3 {
                q[a] = if a == k {
                    half[a] * face.sign
                } else {
                    q[a].clamp(-half[a], half[a])
                };
            }
            let edge = bpose * Point3::from(q);
            let cyl = Shape::Cylinder {
                pose: *pose,
                radius,
                half_length,
            };
            let d = sphere_vs(&cyl, &edge.coords, 0.0);
            Some(Contact {
                phi: d.phi,
                normal: -d.normal,
                point: d.point,
            })
        }
        Shape::Cylinder { .. } => None,
    }
}

/// The deepest point of a cylinder's end disks that lies over a box face (inside the prism the
/// face rectangle sweeps along its normal), for a cylinder whose support point is beyond the
/// face. Such a disk (a tilted tray over a narrow support bar) touches the face where its rim
/// crosses over it, not at the face point nearest the support point, which can lie outside the
/// disk and leave the disk free to sink through the bar.
///
/// A linear height over (disk ∩ parallelogram) is least at the disk's extreme point, at a
/// parallelogram vertex inside the disk, or where an edge crosses the rim; all are evaluated
/// for both end disks. A rim point over the face pushes along the face normal; a face corner
/// inside the disk pushes along the cylinder's surface normal there (a box corner under the
/// tray's bottom face). `None` when no part of an end disk lies over the face.
fn deepest_over_face(
    face: &BoxFace,
    bpose: &Isometry3<f64>,
    half: &Vector3<f64>,
    pose: &Isometry3<f64>,
    radius: f64,
    half_length: f64,
) -> Option<Contact> {
    let k = face.axis;
    let (i, j) = ((k + 1) % 3, (k + 2) % 3);
    let n = face.contact.normal;
    let face_c = bpose.translation.vector + n * half[k];
    let ei = bpose.rotation * Vector3::ith(i, 1.0);
    let ej = bpose.rotation * Vector3::ith(j, 1.0);
    let (hx, hy) = (half[i], half[j]);
    let axis = pose.rotation * Vector3::z();
    let u = pose.rotation * Vector3::x();
    let w = axis.cross(&u);
    // In a disk's coordinates (a, b): face coordinates s = m (a, b) + s0, height along n
    // z = g·(a, b) + z0.
    let m = nalgebra::Matrix2::new(ei.dot(&u), ei.dot(&w), ej.dot(&u), ej.dot(&w));
    let g = nalgebra::Vector2::new(n.dot(&u), n.dot(&w));
    let tol = 1e-12;
    let r2 = radius * radius;
    let over = |s: &nalgebra::Vector2<f64>| s.x.abs() <= hx + tol && s.y.abs() <= hy + tol;
    // Both end disks share the map; a disk edge-on to the face has no corner inside it.
    let m_inv = m.try_inverse();
    // (height, point on the disk, face corner it lies over if any)
    let mut best: Option<(f64, Vector3<f64>, Option<Vector3<f64>>)> = None;
    for side in [-1.0, 1.0] {
        let c = pose.translation.vector + axis * (half_length * side);
        let d = c - face_c;
        let s0 = nalgebra::Vector2::new(d.dot(&ei), d.dot(&ej));
        let z0 = d.dot(&n);
        let mut consider = |ab: nalgebra::Vector2<f64>, corner: Option<Vector3<f64>>| {
            let z = g.dot(&ab) + z0;
            if best.is_none_or(|b| z < b.0) {
                best = Some((z, c + u * ab.x + w * ab.y, corner));
            }
        };
        // The disk's extreme point along −n.
        if g.norm() > tol {
            let ab = -g * (radius / g.norm());
            if over(&(m * ab + s0)) {
                consider(ab, None);
            }
        }
        // Face corners inside the disk.
        if let Some(mi) = m_inv {
            for (sx, sy) in [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)] {
                let ab = mi * (nalgebra::Vector2::new(sx, sy) - s0);
                if ab.norm_squared() <= r2 {
                    consider(ab, Some(face_c + ei * sx + ej * sy));
                }
            }
        }
        // Face edges crossing the rim: row `r` of m (a, b) + s0 = ±limit.
        for (row, limit, other, olimit) in [(0, hx, 1, hy), (1, hy, 0, hx)] {
            let coef = nalgebra::Vector2::new(m[(row, 0)], m[(row, 1)]);
            let cn = coef.norm();
            if cn <= tol {
                continue;
            }
            for sgn in [-1.0, 1.0] {
                let dist = (sgn * limit - s0[row]) / cn;
                if dist.abs() > radius {
                    continue;
                }
                let foot = coef * (dist / cn);
                let along = nalgebra::Vector2::new(-coef.y, coef.x) / cn;
                let chord = (r2 - dist * dist).max(0.0).sqrt();
                for t in [-chord, chord] {
                    let ab = foot + along * t;
                    let s = m * ab + s0;
                    if s[other].abs() <= olimit + tol {
                        consider(ab, None);
                    }
                }
            }
        }
    }
    let (z, p, corner) = best?;
    Some(match corner {
        None => Contact {
            phi: z,
            normal: n,
            point: p - n * (z * 0.5),
        },
        Some(v) => {
            let cyl = Shape::Cylinder {
                pose: *pose,
                radius,
                half_length,
            };
            let d = sphere_vs(&cyl, &v, 0.0);
            Contact {
                phi: d.phi,
                normal: -d.normal,
                point: d.point,
            }
        }
    })
}

/// The face of a box that a cylinder is against: local axis `axis`, side `sign` (±1), and the
/// cylinder's support point measured to that face's plane (`contact`, normal = the face's).
#[derive(Debug, Clone, Copy)]
pub struct BoxFace {
    /// Box-frame axis of the face normal (0, 1, 2).
    pub axis: usize,
    /// Side of the box along that axis (±1).
    pub sign: f64,
    /// The cylinder's support point against the face's plane.
    pub contact: Contact,
}

/// The face of a box (`pose`, half sizes `half`) a cylinder is against: SAT on the box's face
/// normals, the face with the largest separation of the cylinder's support point.
pub fn cylinder_box_face(
    bpose: &Isometry3<f64>,
    half: &Vector3<f64>,
    pose: &Isometry3<f64>,
    radius: f64,
    half_length: f64,
) -> BoxFace {
    sat_face(&box_faces(bpose, half, pose, radius, half_length))
}

/// The face with the largest separation (the first of equals, in `box_faces` order).
fn sat_face(faces: &[BoxFace; 6]) -> BoxFace {
    let mut best = faces[0];
    for f in &faces[1..] {
        if f.contact.phi > best.contact.phi {
            best = *f;
        }
    }
    best
}

/// The six faces of a box (axis 0-2, side −1 then +1), each with the cylinder's support point
/// measured to its plane.
fn box_faces(
    bpose: &Isometry3<f64>,
    half: &Vector3<f64>,
    pose: &Isometry3<f64>,
    radius: f64,
    half_length: f64,
) -> [BoxFace; 6] {
    std::array::from_fn(|i| {
        let (k, sgn) = (i / 2, if i % 2 == 0 { -1.0 } else { 1.0 });
        let n = bpose.rotation * Vector3::ith(k, sgn);
        let s = cylinder_support(pose, radius, half_length, &(-n));
        let face_p = bpose.translation.vector + n * half[k];
        let sep = n.dot(&(s - face_p));
        BoxFace {
            axis: k,
            sign: sgn,
            contact: Contact {
                phi: sep,
                normal: n,
                point: s - n * (sep * 0.5),
            },
        }
    })
}

/// Whether a face's support-point contact lies over the face's rectangle.
fn support_over_face(face: &BoxFace, bpose: &Isometry3<f64>, half: &Vector3<f64>) -> bool {
    let local = bpose
        .inverse_transform_point(&Point3::from(face.contact.point))
        .coords;
    (0..3).all(|a| a == face.axis || local[a].abs() <= half[a])
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn sphere_on_ground() {
        let g = Shape::HalfSpace {
            p: Vector3::zeros(),
            n: Vector3::z(),
        };
        let c = sphere_vs(&g, &Vector3::new(1.0, 2.0, 0.3), 0.1);
        assert!((c.phi - 0.2).abs() < 1e-15);
        assert_eq!(c.normal, Vector3::z());
        assert!((c.point.z - 0.1).abs() < 1e-15);
        let pen = sphere_vs(&g, &Vector3::new(0.0, 0.0, 0.05), 0.1);
        assert!((pen.phi + 0.05).abs() < 1e-15);
    }

    #[test]
    fn sphere_vs_rotated_box() {
        let pose = Isometry3::from_parts(
            Translation3::new(1.0, 0.0, 0.25),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5),
        );
        let b = Shape::Box {
            pose,
            half: Vector3::new(0.5, 0.5, 0.25),
        };
        // Above the top face.
        let c = sphere_vs(&b, &Vector3::new(1.1, 0.1, 0.8), 0.0);
        assert!((c.phi - 0.3).abs() < 1e-12 && (c.normal - Vector3::z()).norm() < 1e-12);
        // Inside, near the top face.
        let c = sphere_vs(&b, &Vector3::new(1.0, 0.0, 0.45), 0.0);
        assert!((c.phi + 0.05).abs() < 1e-12 && (c.normal - Vector3::z()).norm() < 1e-12);
        // Beyond a corner edge: distance to the edge.
        let corner = pose * Point3::new(0.5, 0.5, 0.25);
        let out = corner.coords + pose.rotation * Vector3::new(0.3, 0.4, 0.0);
        let c = sphere_vs(&b, &out, 0.0);
        assert!((c.phi - 0.5).abs() < 1e-12);
    }

    #[test]
    fn sphere_vs_cylinder_top_and_side() {
        let pose = Isometry3::translation(0.0, 0.0, 0.5);
        let cyl = Shape::Cylinder {
            pose,
            radius: 0.228,
            half_length: 0.011,
        };
        let c = sphere_vs(&cyl, &Vector3::new(0.1, 0.0, 0.5 - 0.011 - 0.02), 0.005);
        assert!((c.phi - 0.015).abs() < 1e-12);
        assert!((c.normal + Vector3::z()).norm() < 1e-12);
        let c = sphere_vs(&cyl, &Vector3::new(0.3, 0.0, 0.5), 0.0);
        assert!((c.phi - 0.072).abs() < 1e-12 && (c.normal - Vector3::x()).norm() < 1e-12);
    }

    #[test]
    fn cylinder_against_wall_and_ground() {
        let tray = Isometry3::translation(0.0, 0.0, 0.1);
        let ground = Shape::HalfSpace {
            p: Vector3::zeros(),
            n: Vector3::z(),
        };
        let c = cylinder_vs(&ground, &tray, 0.2, 0.01).unwrap();
        assert!((c.phi - 0.09).abs() < 1e-12);
        let wall = Shape::Box {
            pose: Isometry3::translation(0.0, 0.35, 0.1),
            half: Vector3::new(0.5, 0.1, 0.3),
        };
        let c = cylinder_vs(&wall, &tray, 0.2, 0.01).unwrap();
        assert!((c.phi - 0.05).abs() < 1e-12, "{}", c.phi);
        assert!((c.normal + Vector3::y()).norm() < 1e-12);
    }

    /// A tray tilted 10 deg whose lowest rim point is beyond a support's end: the face's plane
    /// there is not the box, so the contact is at the face's edge (x = 0.1), where the tilted
    /// disk is 2.8 cm above the face; lowered by 3.5 cm, it penetrates the edge by ~7 mm and
    /// is pushed up along its bottom face's normal, not by the face plane at x = -0.175.
    #[test]
    fn tilted_cylinder_overhanging_a_box_edge_touches_the_edge() {
        let (bpose, half) = (
            Isometry3::translation(0.3, 0.0, -0.05),
            Vector3::new(0.2, 0.2, 0.05),
        );
        let bx = Shape::Box { pose: bpose, half };
        let tilt = UnitQuaternion::from_euler_angles(0.0, -10f64.to_radians(), 0.0);
        let (r, h) = (0.228, 0.011);
        let above = Isometry3::from_parts(Translation3::new(0.05, 0.0, 0.03), tilt);
        // The lowest rim point is 2 cm below the top face's plane, 7.5 cm beyond the box.
        let sat = cylinder_box_face(&bpose, &half, &above, r, h).contact;
        assert!(sat.phi < -0.015, "{}", sat.phi);
        let c = cylinder_vs(&bx, &above, r, h).unwrap();
        assert!(c.phi > 0.02 && c.phi < 0.035, "{}", c.phi);
        let low = Isometry3::from_parts(Translation3::new(0.05, 0.0, -0.005), tilt);
        let c = cylinder_vs(&bx, &low, r, h).unwrap();
        assert!(c.phi < 0.0 && c.phi > -0.012, "{}", c.phi);
        assert!((c.point.x - 0.1).abs() < 0.01, "{:?}", c.point);
        // Pushed up along the disk's bottom normal (tilted 10 deg), not sideways.
        let up = tilt * Vector3::z();
        assert!((c.normal - up).norm() < 1e-9, "{:?}", c.normal);
        // Over the face, nothing changes: the support point's contact.
        let over = Isometry3::from_parts(Translation3::new(0.35, 0.0, 0.03), tilt);
        let (a, b) = (
            cylinder_vs(&bx, &over, r, h).unwrap(),
            cylinder_box_face(&bpose, &half, &over, r, h).contact,
        );
        assert_eq!(a.phi, b.phi);
    }

    /// A tray tilted 17 deg (far side down) over a narrow support bar: its lowest point (the
    /// rim at y = 0) lies beside the bar, so the bar touches the rim where it crosses over the
    /// bar's inner edge y = 0.14, pushing along the bar's top normal. The face point nearest
    /// the lowest point is outside the disk; taking it left the tray free to sink 7 cm into
    /// the bar.
    #[test]
    fn tilted_cylinder_over_a_narrow_bar_touches_where_its_rim_crosses_it() {
        let (bpose, half) = (
            Isometry3::translation(0.8, 0.15, 0.455),
            Vector3::new(0.2, 0.01, 0.024),
        );
        let bar = Shape::Box { pose: bpose, half };
        let (r, h, pitch) = (0.228, 0.011, 0.3f64);
        let bx = (r * r - 0.14f64 * 0.14).sqrt();
        // The rim point over the bar's inner edge, 2 mm into the top face z = 0.479.
        let zc = 0.479 - 0.002 + pitch.sin() * bx + pitch.cos() * h;
        let pose = Isometry3::from_parts(
            Translation3::new(0.66, 0.0, zc),
            UnitQuaternion::from_euler_angles(0.0, pitch, 0.0),
        );
        let rim = pose * Point3::new(bx, 0.14, -h);
        assert!((rim.z - 0.477).abs() < 1e-12 && rim.x > 0.6 && rim.x < 1.0);
        let c = cylinder_vs(&bar, &pose, r, h).unwrap();
        assert!((c.phi + 0.002).abs() < 1e-9, "{}", c.phi);
        assert!((c.normal - Vector3::z()).norm() < 1e-12, "{:?}", c.normal);
        assert!((c.point - (rim.coords + Vector3::z() * 0.001)).norm() < 1e-9);
        // Raised 1 cm: separated by 8 mm, still measured at the crossing.
        let up = Isometry3::from_parts(Translation3::new(0.66, 0.0, zc + 0.01), pose.rotation);
        let c = cylinder_vs(&bar, &up, r, h).unwrap();
        assert!((c.phi - 0.008).abs() < 1e-9, "{}", c.phi);
    }

    /// A tray tilted 10 deg (its near side down) resting across the near end of the right
    /// support bar (a state of a retrieve run, seed 18, t = 3.275 s). Its lowest point is far
    /// beside the bar, and plain SAT picks the bar's inner side face; measured at the deepest
    /// point over that face the tray would be 4.2 cm inside it and pushed sideways. The bar's
    /// top face, whose end corners lie under the tray's bottom, is the contact: the tray rests
    /// on it within a millimetre, pushed up.
    #[test]
    fn tilted_cylinder_across_a_bar_end_rests_on_its_top_face() {
        let (bpose, half) = (
            Isometry3::translation(0.8, -0.15, 0.455),
            Vector3::new(0.2, 0.01, 0.024),
        );
        let bar = Shape::Box { pose: bpose, half };
        let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            0.9960375870349636,
            0.0007225471849245283,
            -0.08856046482264485,
            -0.008102296559003368,
        ));
        let pose = Isometry3::from_parts(
            Translation3::new(0.541287654231039, 0.03809557255826077, 0.479592721518924),
            rot,
        );
        let sat = cylinder_box_face(&bpose, &half, &pose, 0.228, 0.011);
        assert_eq!(
            (sat.axis, sat.sign),
            (1, 1.0),
            "plain SAT: the inner side face"
        );
        let c = cylinder_vs(&bar, &pose, 0.228, 0.011).unwrap();
        assert!(c.phi.abs() < 1e-3, "{}", c.phi);
        assert!(c.normal.z > 0.95, "{:?}", c.normal);
        assert!((c.point.x - 0.6).abs() < 1e-3, "{:?}", c.point);
    }
}
