//! Code-built models: a free rigid body (objects such as the tray, test boxes and spheres), a
//! planar double pendulum, and [`append`] to put several trees into one world model.

use super::joint::JointKind;
use super::spatial::{Inertia, Transform};
use super::{Body, Frame, JointLimits, Model};
use nalgebra::{DVector, Isometry3, Matrix3, Vector3};

const FREE: JointLimits = JointLimits {
    lower: f64::NEG_INFINITY,
    upper: f64::INFINITY,
    effort: f64::INFINITY,
    velocity: f64::INFINITY,
    damping: 0.0,
};

/// A single free-floating rigid body called `name` with mass `m` and rotational inertia
/// `i_com` about its centre of mass, which is the body origin. Coordinates `<name>_qw ..
/// <name>_z`, `<name>_wx .. <name>_vz`.
pub fn free_body(name: &str, m: f64, i_com: &Matrix3<f64>) -> Model {
    let body = Body {
        name: name.to_string(),
        joint_name: name.to_string(),
        parent: None,
        joint: JointKind::Floating,
        x_tree: Transform::identity(),
        inertia: Inertia::from_com(m, &Vector3::zeros(), i_com),
        q_idx: 0,
        v_idx: 0,
    };
    let q_names = ["qw", "qx", "qy", "qz", "x", "y", "z"]
        .iter()
        .map(|c| format!("{name}_{c}"));
    let v_names = ["wx", "wy", "wz", "vx", "vy", "vz"]
        .iter()
        .map(|c| format!("{name}_{c}"));
    Model {
        name: name.to_string(),
        bodies: vec![body],
        frames: vec![Frame {
            name: name.to_string(),
            body: Some(0),
            x_bf: Isometry3::identity(),
        }],
        nq: 7,
        nv: 6,
        q_names: q_names.collect(),
        v_names: v_names.collect(),
        armature: DVector::zeros(6),
        limits: vec![FREE; 6],
        gravity: Vector3::new(0.0, 0.0, -9.81),
        v_body: vec![0; 6],
    }
}

/// Inertia of a solid box of mass `m` and full side lengths `size` about its centre.
pub fn box_inertia(m: f64, size: &Vector3<f64>) -> Matrix3<f64> {
    let (x, y, z) = (size.x * size.x, size.y * size.y, size.z * size.z);
    Matrix3::from_diagonal(&Vector3::new(y + z, x + z, x + y)) * (m / 12.0)
}

/// Inertia of a solid cylinder (axis z) of mass `m`, radius `r`, length `l` about its centre.
pub fn cylinder_inertia(m: f64, r: f64, l: f64) -> Matrix3<f64> {
    let ixx = m * (3.0 * r * r + l * l) / 12.0;
    Matrix3::from_diagonal(&Vector3::new(ixx, ixx, 0.5 * m * r * r))
}

/// A planar double pendulum (two links of length `l` and mass `m`, point masses at the tips,
/// revolute joints about y) hanging from the world origin: joints `shoulder`, `elbow`.
pub fn double_pendulum(m: f64, l: f64) -> Model {
    let tip = Inertia::from_com(m, &Vector3::new(0.0, 0.0, -l), &Matrix3::zeros());
    let axis = Vector3::y();
    let link = |name: &str, joint: &str, parent: Option<usize>, z: f64, idx: usize| Body {
        name: name.to_string(),
        joint_name: joint.to_string(),
        parent,
        joint: JointKind::Revolute { axis },
        x_tree: Transform::from_pose(&Matrix3::identity(), &Vector3::new(0.0, 0.0, z)),
        inertia: tip,
        q_idx: idx,
        v_idx: idx,
    };
    let bodies = vec![
        link("upper", "shoulder", None, 0.0, 0),
        link("lower", "elbow", Some(0), -l, 1),
    ];
    Model {
        name: "double_pendulum".into(),
        frames: bodies
            .iter()
            .enumerate()
            .map(|(i, b)| Frame {
                name: b.name.clone(),
                body: Some(i),
                x_bf: Isometry3::identity(),
            })
            .collect(),
        bodies,
        nq: 2,
        nv: 2,
        q_names: vec!["shoulder".into(), "elbow".into()],
        v_names: vec!["shoulderdot".into(), "elbowdot".into()],
        armature: DVector::zeros(2),
        limits: vec![FREE; 2],
        gravity: Vector3::new(0.0, 0.0, -9.81),
        v_body: vec![0, 1],
    }
}

/// Appends the trees of `other` to `base` (a world of several robots and objects). Coordinates,
/// bodies and frames of `other` come after those of `base`; names must not collide.
pub fn append(base: &mut Model, other: &Model) -> Result<(), super::ModelError> {
    for n in &other.q_names {
        if base.q_names.contains(n) {
            return Err(super::ModelError::Structure(format!(
                "cannot add `{}` to `{}`: coordinate `{n}` exists in both",
                other.name, base.name
            )));
        }
    }
    let (nb, nq, nv) = (base.bodies.len(), base.nq, base.nv);
    for b in &other.bodies {
        let mut b = b.clone();
        b.parent = b.parent.map(|p| p + nb);
        b.q_idx += nq;
        b.v_idx += nv;
        base.bodies.push(b);
    }
    for f in &other.frames {
        let mut f = f.clone();
        f.body = f.body.map(|b| b + nb);
        base.frames.push(f);
    }
    base.q_names.extend(other.q_names.iter().cloned());
    base.v_names.extend(other.v_names.iter().cloned());
    base.limits.extend(other.limits.iter().copied());
    base.v_body.extend(other.v_body.iter().map(|b| b + nb));
    let mut arm = DVector::zeros(nv + other.nv);
    arm.rows_mut(0, nv).copy_from(&base.armature);
    arm.rows_mut(nv, other.nv).copy_from(&other.armature);
    base.armature = arm;
    base.nq += other.nq;
    base.nv += other.nv;
    Ok(())
}
