//! Rigid-body model: spatial algebra, URDF loading, kinematics, dynamics and constraints.
//!
//! The [`Model`] is the immutable description of a kinematic tree (bodies in topological order,
//! joints, inertias, frames, coordinate names); a [`Data`] holds the preallocated workspace that
//! the algorithms write into, so hot paths allocate nothing per call. One algorithm per file,
//! as in Pinocchio:
//!
//! | file | computes | implements |
//! |---|---|---|
//! | [`kinematics`] | body poses, velocities, bias accelerations, world motion subspaces | RBDA ch. 3-4 |
//! | [`jacobian`] | frame/point Jacobians (world-aligned) and `J̇ v` | Diss. 3.1.3 |
//! | [`crba`] | mass matrix `M(q)` with reflected inertia | Diss. (3.2), (3.26)-(3.27); RBDA ch. 6 |
//! | [`rnea`] | inverse dynamics, bias `C(q, v)`, gravity | Diss. (3.2); RBDA ch. 5 |
//! | [`aba`] | forward dynamics | RBDA ch. 7 |
//! | [`com`] | centre of mass and its Jacobian | |
//! | [`integrate`] | `q̇ = N(q) v`, integration on the manifold | Diss. (3.1) |
//! | [`constraints`] | loop closures `φ(q)`, `J_h`, `J̇_h v`; contact points | Diss. (3.3), (3.20) |
//! | [`impact`] | post-impact velocity | Diss. (3.4)-(3.8) |

#![allow(non_snake_case)]

pub mod aba;
pub mod com;
pub mod constraints;
pub mod crba;
pub mod data;
pub mod impact;
pub mod integrate;
pub mod jacobian;
pub mod joint;
pub mod kinematics;
pub mod motor;
pub mod rnea;
pub mod samples;
pub mod spatial;
pub mod urdf;

pub use data::Data;
pub use joint::JointKind;
pub use spatial::{Inertia, Transform, Vec6};

use nalgebra::{DVector, Isometry3, Vector3};

/// How the URDF's root link is attached to the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaseKind {
    /// Root link welded to the world.
    Fixed,
    /// Root link on a free-floating joint (quaternion + position, world-frame twist).
    Floating,
    /// Root link on a planar joint: x, z translation and pitch about y (positions `base_x`,
    /// `base_z`, `base_pitch`; velocities `base_vx`, `base_vz`, `base_wy`).
    Planar,
}

/// Errors building a model.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// The URDF text could not be parsed.
    #[error("cannot parse URDF: {0}")]
    Urdf(String),
    /// The URDF is structurally unusable.
    #[error("invalid URDF: {0}")]
    Structure(String),
    /// A name that was looked up does not exist.
    #[error("unknown {kind} `{name}`")]
    UnknownName {
        /// What was looked up (joint, frame, coordinate).
        kind: &'static str,
        /// The name.
        name: String,
    },
    /// A value given to the model is out of range.
    #[error("invalid value for {what}: {why}")]
    Value {
        /// What the value is for.
        what: String,
        /// Why it is rejected.
        why: String,
    },
}

/// One movable body of the tree and the joint that connects it to its parent.
#[derive(Debug, Clone)]
pub struct Body {
    /// Name of the URDF link that is this body's frame.
    pub name: String,
    /// Name of the joint between this body and its parent.
    pub joint_name: String,
    /// Parent body index (`None`: the world).
    pub parent: Option<usize>,
    /// Joint kind.
    pub joint: JointKind,
    /// `X_JP`: from parent body coordinates to the joint frame at zero joint position.
    pub x_tree: Transform,
    /// Spatial inertia in body coordinates (fixed-joint children merged in).
    pub inertia: Inertia,
    /// First configuration index of this joint.
    pub q_idx: usize,
    /// First velocity index of this joint.
    pub v_idx: usize,
}

/// Joint properties from the URDF for a one-dof joint, indexed by velocity coordinate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limit (rad or m), `-inf` if none.
    pub lower: f64,
    /// Upper position limit (rad or m), `+inf` if none.
    pub upper: f64,
    /// Effort limit (N m or N), `inf` if none or a placeholder.
    pub effort: f64,
    /// Velocity limit (rad/s or m/s), `inf` if none or a placeholder.
    pub velocity: f64,
    /// Viscous damping (N m s/rad).
    pub damping: f64,
}

/// A named frame rigidly attached to a body (or to the world).
#[derive(Debug, Clone)]
pub struct Frame {
    /// Name (URDF link name, or a name given in the robot TOML).
    pub name: String,
    /// Body the frame is attached to (`None`: the world).
    pub body: Option<usize>,
    /// Pose of the frame in the body frame.
    pub x_bf: Isometry3<f64>,
}

/// Immutable description of a kinematic tree.
#[derive(Debug, Clone)]
pub struct Model {
    /// Robot name.
    pub name: String,
    /// Bodies in topological order (every parent before its children).
    pub bodies: Vec<Body>,
    /// Named frames: every URDF link, then any added frames.
    pub frames: Vec<Frame>,
    /// Number of configuration coordinates.
    pub nq: usize,
    /// Number of velocity coordinates.
    pub nv: usize,
    /// Configuration coordinate names (length nq).
    pub q_names: Vec<String>,
    /// Velocity coordinate names (length nv).
    pub v_names: Vec<String>,
    /// Reflected rotor inertia `ρ² I_rotor` added to `M_ii` (length nv), Diss. (3.26)-(3.27).
    pub armature: DVector<f64>,
    /// URDF joint properties per velocity coordinate (floating-base entries unlimited).
    pub limits: Vec<JointLimits>,
    /// Gravity in the world frame (m/s²).
    pub gravity: Vector3<f64>,
    /// For each velocity index, the body whose joint owns it.
    pub v_body: Vec<usize>,
}

impl Model {
    /// Index of the frame called `name`.
    pub fn frame_id(&self, name: &str) -> Result<usize, ModelError> {
        self.frames
            .iter()
            .position(|f| f.name == name)
            .ok_or_else(|| ModelError::UnknownName {
                kind: "frame",
                name: name.to_string(),
            })
    }

    /// Index of the body whose joint is called `name`.
    pub fn joint_body(&self, name: &str) -> Result<usize, ModelError> {
        self.bodies
            .iter()
            .position(|b| b.joint_name == name)
            .ok_or_else(|| ModelError::UnknownName {
                kind: "joint",
                name: name.to_string(),
            })
    }

    /// Position index of a configuration coordinate by name.
    pub fn q_index(&self, name: &str) -> Result<usize, ModelError> {
        self.q_names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| ModelError::UnknownName {
                kind: "position coordinate",
                name: name.to_string(),
            })
    }

    /// Velocity index of a velocity coordinate by name.
    pub fn v_index(&self, name: &str) -> Result<usize, ModelError> {
        self.v_names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| ModelError::UnknownName {
                kind: "velocity coordinate",
                name: name.to_string(),
            })
    }

    /// Velocity index of the (one-dof) joint called `name`.
    pub fn joint_v_index(&self, name: &str) -> Result<usize, ModelError> {
        let b = self.joint_body(name)?;
        Ok(self.bodies[b].v_idx)
    }

    /// Total mass (kg).
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.inertia.m).sum()
    }

    /// The neutral configuration: identity quaternions, zero positions and joint angles.
    pub fn neutral(&self) -> DVector<f64> {
        let mut q = DVector::zeros(self.nq);
        for b in &self.bodies {
            if b.joint == JointKind::Floating {
                q[b.q_idx] = 1.0;
            }
        }
        q
    }

    /// Sets the reflected inertia of the one-dof joint `joint` (kg m²).
    pub fn set_armature(&mut self, joint: &str, value: f64) -> Result<(), ModelError> {
        if !(value.is_finite() && value >= 0.0) {
            return Err(ModelError::Value {
                what: format!("reflected inertia of `{joint}`"),
                why: format!("{value} is not a finite value >= 0"),
            });
        }
        let iv = self.joint_v_index(joint)?;
        self.armature[iv] = value;
        Ok(())
    }

    /// Adds a named frame attached to the frame `parent` at pose `x_pf` relative to it.
    pub fn add_frame(
        &mut self,
        name: &str,
        parent: &str,
        x_pf: Isometry3<f64>,
    ) -> Result<usize, ModelError> {
        let p = self.frame_id(parent)?;
        let parent = &self.frames[p];
        let frame = Frame {
            name: name.to_string(),
            body: parent.body,
            x_bf: parent.x_bf * x_pf,
        };
        self.frames.push(frame);
        Ok(self.frames.len() - 1)
    }

    /// True when body `anc` is `b` or one of its ancestors.
    pub fn is_ancestor(&self, anc: usize, b: usize) -> bool {
        let mut cur = Some(b);
        while let Some(c) = cur {
            if c == anc {
                return true;
            }
            cur = self.bodies[c].parent;
        }
        false
    }
}
