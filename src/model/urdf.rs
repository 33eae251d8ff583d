//! URDF → [`Model`]: the only file that knows the URDF format.
//!
//! Every link becomes a frame. Links attached through `fixed` joints are merged into their
//! parent body (inertia lumped, frame kept), as Pinocchio and Drake do. Bodies are numbered
//! depth-first from the root, following the URDF's joint order among siblings. `continuous`
//! joints are plain angles (nq = nv = 1). The root link is welded to the world, put on a
//! floating joint, or on a planar (x, z, pitch) joint, per [`BaseKind`].

use super::joint::JointKind;
use super::spatial::{Inertia, Transform};
use super::{BaseKind, Body, Frame, JointLimits, Model, ModelError};
use nalgebra::{DVector, Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use std::collections::HashMap;

/// Placeholder magnitude at or above which a URDF limit means "no limit".
const PLACEHOLDER: f64 = 999.0;

fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let rot = Rotation3::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]);
    Isometry3::from_parts(
        Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

fn link_inertia(link: &urdf_rs::Link) -> Inertia {
    let inr = &link.inertial;
    let x = pose(&inr.origin);
    let i = &inr.inertia;
    let i_local = Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    );
    let r = x.rotation.to_rotation_matrix().into_inner();
    Inertia::from_com(
        inr.mass.value,
        &x.translation.vector,
        &(r * i_local * r.transpose()),
    )
}

fn unit_axis(joint: &urdf_rs::Joint) -> Result<Vector3<f64>, ModelError> {
    let a = Vector3::new(joint.axis.xyz[0], joint.axis.xyz[1], joint.axis.xyz[2]);
    let n = a.norm();
    if !(n.is_finite() && n > 1e-12) {
        return Err(ModelError::Structure(format!(
            "joint `{}` has a zero axis",
            joint.name
        )));
    }
    Ok(a / n)
}

fn limits_of(joint: &urdf_rs::Joint) -> JointLimits {
    let l = &joint.limit;
    let unlimited = |x: f64| {
        if x.abs() >= PLACEHOLDER {
            f64::INFINITY
        } else {
            x
        }
    };
    let (lower, upper) = match joint.joint_type {
        urdf_rs::JointType::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
        _ if l.lower.abs() >= PLACEHOLDER || l.upper.abs() >= PLACEHOLDER || l.lower >= l.upper => {
            (f64::NEG_INFINITY, f64::INFINITY)
        }
        _ => (l.lower, l.upper),
    };
    let effort = if l.effort > 0.0 {
        unlimited(l.effort)
    } else {
        f64::INFINITY
    };
    let velocity = if l.velocity > 0.0 {
        unlimited(l.velocity)
    } else {
        f64::INFINITY
    };
    JointLimits {
        lower,
        upper,
        effort,
        velocity,
        damping: joint.dynamics.as_ref().map_or(0.0, |d| d.damping),
    }
}

const UNLIMITED: JointLimits = JointLimits {
    lower: f64::NEG_INFINITY,
    upper: f64::INFINITY,
    effort: f64::INFINITY,
    velocity: f64::INFINITY,
    damping: 0.0,
};

struct Builder {
    bodies: Vec<Body>,
    frames: Vec<Frame>,
    q_names: Vec<String>,
    v_names: Vec<String>,
    limits: Vec<JointLimits>,
    v_body: Vec<usize>,
    nq: usize,
    nv: usize,
}

impl Builder {
    #[allow(clippy::too_many_arguments)]
    fn push_body(
        &mut self,
        name: &str,
        joint_name: &str,
        parent: Option<usize>,
        joint: JointKind,
        x_tree: Transform,
        inertia: Inertia,
        limits: JointLimits,
    ) -> usize {
        self.push_named(
            name, joint_name, None, parent, joint, x_tree, inertia, limits,
        )
    }

    /// As `push_body`, with the (q, v) coordinate names of a one-dof joint given explicitly.
    #[allow(clippy::too_many_arguments)]
    fn push_named(
        &mut self,
        name: &str,
        joint_name: &str,
        coords: Option<(&str, &str)>,
        parent: Option<usize>,
        joint: JointKind,
        x_tree: Transform,
        inertia: Inertia,
        limits: JointLimits,
    ) -> usize {
        let id = self.bodies.len();
        let (q_idx, v_idx) = (self.nq, self.nv);
        match joint {
            JointKind::Floating => {
                for c in ["qw", "qx", "qy", "qz", "x", "y", "z"] {
                    self.q_names.push(format!("{joint_name}_{c}"));
                }
                for c in ["wx", "wy", "wz", "vx", "vy", "vz"] {
                    self.v_names.push(format!("{joint_name}_{c}"));
                }
                for _ in 0..6 {
                    self.limits.push(UNLIMITED);
                    self.v_body.push(id);
                }
            }
            _ => {
                match coords {
                    Some((qn, vn)) => {
                        self.q_names.push(qn.to_string());
                        self.v_names.push(vn.to_string());
                    }
                    None => {
                        self.q_names.push(joint_name.to_string());
                        self.v_names.push(format!("{joint_name}dot"));
                    }
                }
                self.limits.push(limits);
                self.v_body.push(id);
            }
        }
        self.nq += joint.nq();
        self.nv += joint.nv();
        self.bodies.push(Body {
            name: name.to_string(),
            joint_name: joint_name.to_string(),
            parent,
            joint,
            x_tree,
            inertia,
            q_idx,
            v_idx,
        });
        id
    }
}

/// Builds a model from URDF text. `base` says how the root link is attached to the world.
pub fn from_urdf_str(text: &str, base: BaseKind) -> Result<Model, ModelError> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| ModelError::Urdf(e.to_string()))?;
    let links: HashMap<&str, &urdf_rs::Link> =
        robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    let mut has_parent: HashMap<&str, &str> = HashMap::new();
    for j in &robot.joints {
        if !links.contains_key(j.parent.link.as_str()) || !links.contains_key(j.child.link.as_str())
        {
            return Err(ModelError::Structure(format!(
                "joint `{}` connects unknown links `{}` -> `{}`",
                j.name, j.parent.link, j.child.link
            )));
        }
        if let Some(prev) = has_parent.insert(j.child.link.as_str(), j.name.as_str()) {
            return Err(ModelError::Structure(format!(
                "link `{}` is the child of two joints (`{prev}`, `{}`): loops must be given as \
                 loop closures in the robot TOML",
                j.child.link, j.name
            )));
        }
        children.entry(j.parent.link.as_str()).or_default().push(j);
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| !has_parent.contains_key(n))
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => {
            return Err(ModelError::Structure(
                "no root link (the joints form a cycle)".into(),
            ))
        }
        many => {
            return Err(ModelError::Structure(format!(
                "{} root links ({}); a URDF must be one tree",
                many.len(),
                many.join(", ")
            )))
        }
    };

    let mut b = Builder {
        bodies: Vec::new(),
        frames: Vec::new(),
        q_names: Vec::new(),
        v_names: Vec::new(),
        limits: Vec::new(),
        v_body: Vec::new(),
        nq: 0,
        nv: 0,
    };
    let root_inertia = link_inertia(links[root]);
    let root_body = match base {
        BaseKind::Fixed => None,
        BaseKind::Floating => Some(b.push_body(
            root,
            "base",
            None,
            JointKind::Floating,
            Transform::identity(),
            root_inertia,
            UNLIMITED,
        )),
        BaseKind::Planar => {
            let bx = b.push_named(
                "base_x_link",
                "base_x",
                Some(("base_x", "base_vx")),
                None,
                JointKind::Prismatic { axis: Vector3::x() },
                Transform::identity(),
                Inertia::zero(),
                UNLIMITED,
            );
            let bz = b.push_named(
                "base_z_link",
                "base_z",
                Some(("base_z", "base_vz")),
                Some(bx),
                JointKind::Prismatic { axis: Vector3::z() },
                Transform::identity(),
                Inertia::zero(),
                UNLIMITED,
            );
            Some(b.push_named(
                root,
                "base_pitch",
                Some(("base_pitch", "base_wy")),
                Some(bz),
                JointKind::Revolute { axis: Vector3::y() },
                Transform::identity(),
                root_inertia,
                UNLIMITED,
            ))
        }
    };
    b.frames.push(Frame {
        name: root.to_string(),
        body: root_body,
        x_bf: Isometry3::identity(),
    });

    // Depth-first walk: (link name, body it belongs to, pose of the link in that body).
    fn walk(
        link: &str,
        body: Option<usize>,
        x_bl: Isometry3<f64>,
        children: &HashMap<&str, Vec<&urdf_rs::Joint>>,
        links: &HashMap<&str, &urdf_rs::Link>,
        b: &mut Builder,
    ) -> Result<(), ModelError> {
        let Some(kids) = children.get(link) else {
            return Ok(());
        };
        for j in kids {
            let child = j.child.link.as_str();
            let x_lj = pose(&j.origin); // joint frame in the parent link
            let inertia = link_inertia(links[child]);
            match j.joint_type {
                urdf_rs::JointType::Fixed => {
                    let x_bc = x_bl * x_lj;
                    if let Some(bi) = body {
                        let lumped = inertia.transform_to_parent(&Transform::from_isometry(&x_bc));
                        b.bodies[bi].inertia = b.bodies[bi].inertia.add(&lumped);
                    }
                    b.frames.push(Frame {
                        name: child.to_string(),
                        body,
                        x_bf: x_bc,
                    });
                    walk(child, body, x_bc, children, links, b)?;
                }
                urdf_rs::JointType::Revolute
                | urdf_rs::JointType::Continuous
                | urdf_rs::JointType::Prismatic => {
                    let axis = unit_axis(j)?;
                    let kind = if matches!(j.joint_type, urdf_rs::JointType::Prismatic) {
                        JointKind::Prismatic { axis }
                    } else {
                        JointKind::Revolute { axis }
                    };
                    let x_bj = x_bl * x_lj;
                    let id = b.push_body(
                        child,
                        &j.name,
                        body,
                        kind,
                        Transform::from_isometry(&x_bj),
                        inertia,
                        limits_of(j),
                    );
                    b.frames.push(Frame {
                        name: child.to_string(),
                        body: Some(id),
                        x_bf: Isometry3::identity(),
                    });
                    walk(child, Some(id), Isometry3::identity(), children, links, b)?;
                }
                ref other => {
                    return Err(ModelError::Structure(format!(
                        "joint `{}` has unsupported type {other:?} (supported: fixed, revolute, \
                         continuous, prismatic; the floating/planar base is set in the robot TOML)",
                        j.name
                    )))
                }
            }
        }
        Ok(())
    }
    walk(
        root,
        root_body,
        Isometry3::identity(),
        &children,
        &links,
        &mut b,
    )?;

    let nv = b.nv;
    Ok(Model {
        name: robot.name.clone(),
        bodies: b.bodies,
        frames: b.frames,
        nq: b.nq,
        nv,
        q_names: b.q_names,
        v_names: b.v_names,
        armature: DVector::zeros(nv),
        limits: b.limits,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        v_body: b.v_body,
    })
}

/// Reads and builds a model from a URDF file.
pub fn from_urdf_file(path: &std::path::Path, base: BaseKind) -> Result<Model, ModelError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| ModelError::Urdf(format!("{}: {e}", path.display())))?;
    from_urdf_str(&text, base)
}
