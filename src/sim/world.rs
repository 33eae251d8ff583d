//! The simulated world as plain data: one multibody model (the robot and any free objects), the
//! static obstacles, the contact primitives attached to bodies, loop closures, springs, joint
//! limits and actuators. Built by the task layer from config; the simulator knows no config.

use super::actuator::Motor;
use super::geometry::Shape;
use crate::model::constraints::{BodyPoint, Distance};
use crate::model::Model;
use nalgebra::Isometry3;

/// Contact law and parameters of a pair (contact-sim.md §3.3, §3.10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactParams {
    /// Normal stiffness k (N/m).
    pub stiffness: f64,
    /// Dissipation time τ_d (s) for the SAP cone; Hunt-Crossley dissipation d (s/m) for
    /// [`ContactLaw::HuntCrossley`].
    pub dissipation: f64,
    /// Coulomb friction coefficient μ.
    pub friction: f64,
    /// Which impulse law.
    pub law: ContactLaw,
}

/// Impulse law of a contact pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContactLaw {
    /// SAP friction cone (feet; best at impacts).
    Cone,
    /// Lagged Hunt-Crossley (sliding contacts: no gliding artefact).
    HuntCrossley,
}

/// A static obstacle (ground, box, support, wall).
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// Name (for logs).
    pub name: String,
    /// Geometry in the world.
    pub shape: Shape,
    /// Contact parameters against anything that touches it.
    pub params: ContactParams,
}

/// A sphere (radius 0: a point) rigidly attached to a body, tested against every obstacle and
/// every body cylinder.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactPoint {
    /// Name (for logs).
    pub name: String,
    /// Centre of the sphere.
    pub point: BodyPoint,
    /// Sphere radius (m).
    pub radius: f64,
    /// Override of the obstacle's friction for this point.
    pub friction: Option<f64>,
}

/// A solid cylinder rigidly attached to a body (the tray), tested against obstacles; contact
/// points touch it with `params`.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyCylinder {
    /// Name (for logs).
    pub name: String,
    /// Body index.
    pub body: usize,
    /// Pose of the cylinder centre in the body (axis = local z).
    pub pose: Isometry3<f64>,
    /// Radius (m).
    pub radius: f64,
    /// Half length (m).
    pub half_length: f64,
    /// Contact parameters against contact points.
    pub params: ContactParams,
}

/// A compliant rod (loop closure) between two body points.
#[derive(Debug, Clone, PartialEq)]
pub struct Rod {
    /// Name (for logs).
    pub name: String,
    /// The distance constraint.
    pub distance: Distance,
    /// Stiffness (N/m); `f64::INFINITY` = near-rigid.
    pub stiffness: f64,
    /// Damping (N s/m).
    pub damping: f64,
}

/// A torsional joint spring.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spring {
    /// Position index of the joint.
    pub q_idx: usize,
    /// Velocity index of the joint.
    pub v_idx: usize,
    /// Stiffness (N m/rad).
    pub stiffness: f64,
    /// Rest angle (rad).
    pub rest: f64,
}

/// An actuator on a one-dof joint.
#[derive(Debug, Clone, PartialEq)]
pub struct Actuator {
    /// Name (for logs and commands).
    pub name: String,
    /// Velocity index of the driven joint.
    pub v_idx: usize,
    /// Motor limits.
    pub motor: Motor,
}

/// Everything the simulator needs.
#[derive(Debug, Clone)]
pub struct World {
    /// The multibody model (robot plus free objects).
    pub model: Model,
    /// Static obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Spheres/points on bodies.
    pub points: Vec<ContactPoint>,
    /// Cylinders on bodies.
    pub cylinders: Vec<BodyCylinder>,
    /// Loop closures.
    pub rods: Vec<Rod>,
    /// Joint springs (their damping is in `damping`).
    pub springs: Vec<Spring>,
    /// Viscous damping per velocity coordinate (N m s/rad), treated implicitly.
    pub damping: Vec<f64>,
    /// Actuators, in command order.
    pub actuators: Vec<Actuator>,
    /// Constant command delay (s).
    pub delay: f64,
    /// Enforce the URDF joint position limits.
    pub joint_limits: bool,
    /// Time step (s).
    pub dt: f64,
}
