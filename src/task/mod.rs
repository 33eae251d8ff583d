//! Assembles runnable pieces from validated config: the controller's and the simulator's
//! [`Model`]s, the simulated [`World`], the initial state, the coordinate map between the two
//! models, and the controller; [`run`] drives them and writes the run folder.
//!
//! This is the only layer that sees both config types and the simulator/controllers
//! (architecture.md: config → models → pipeline → plant → log).

pub mod c3;
pub mod controller;
pub mod endpoint;
pub mod folder;
pub mod jump;
pub mod logging;
pub mod osc;
pub mod run;
pub mod running;
pub mod timing;
pub mod tray;
pub mod tray_thread;
pub mod walk;

use crate::config::{self, ContactLawKind, LoadedTask, ObjectShape, RobotConfig, WorldConfig};
use crate::model::constraints::{BodyPoint, Distance};
use crate::model::{self, samples, BaseKind, Model};
use crate::sim::actuator::Motor;
use crate::sim::geometry::Shape;
use crate::sim::world::{
    Actuator, BodyCylinder, ContactLaw, ContactParams, ContactPoint, Obstacle, Rod, Spring, World,
};
use nalgebra::{DVector, Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

/// Errors assembling a task (config that validated but cannot be built, e.g. a URDF the model
/// builder rejects).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TaskError {
    /// The model could not be built.
    #[error("{file}: {source}")]
    Model {
        /// The robot TOML.
        file: String,
        /// What went wrong.
        source: model::ModelError,
    },
    /// Anything else that makes the task impossible to assemble.
    #[error("{0}")]
    Setup(String),
}

fn model_err(robot: &RobotConfig) -> impl Fn(model::ModelError) -> TaskError + '_ {
    move |source| TaskError::Model {
        file: robot.source.display().to_string(),
        source,
    }
}

fn iso(xyz: &[f64; 3], rpy: &[f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

/// Builds the rigid-body model of a robot file: URDF tree, base, reflected inertia of every
/// actuator (Diss. 3.26-3.27) and the named frames.
pub fn build_model(robot: &RobotConfig) -> Result<Model, TaskError> {
    let base = match robot.base {
        config::BaseKind::Floating => BaseKind::Floating,
        config::BaseKind::Fixed => BaseKind::Fixed,
        config::BaseKind::Planar => BaseKind::Planar,
    };
    let mut m = model::urdf::from_urdf_str(&robot.urdf_text, base).map_err(model_err(robot))?;
    for a in &robot.actuators {
        m.set_armature(&a.joint, a.reflected())
            .map_err(model_err(robot))?;
    }
    for f in &robot.frames {
        m.add_frame(&f.name, &f.parent, iso(&f.xyz, &f.rpy))
            .map_err(model_err(robot))?;
    }
    Ok(m)
}

/// The simulator's model of a task: the robot ([`build_model`]) followed by one free body per
/// `[[world.objects]]` entry (coordinates `<name>_qw .. <name>_z`, `<name>_wx .. <name>_vz`).
pub fn build_sim_model(task: &LoadedTask) -> Result<Model, TaskError> {
    let mut m = build_model(&task.robot)?;
    for o in &task.task.world.objects {
        let body = samples::free_body(&o.name, o.mass, &object_inertia(o));
        samples::append(&mut m, &body).map_err(|e| TaskError::Setup(e.to_string()))?;
    }
    Ok(m)
}

/// Rotational inertia of an object about its centre: as given, else a uniform solid.
fn object_inertia(o: &config::WorldObject) -> Matrix3<f64> {
    if let Some(i) = o.inertia {
        return Matrix3::from_diagonal(&Vector3::from(i));
    }
    match o.shape {
        ObjectShape::Cylinder => {
            samples::cylinder_inertia(o.mass, o.radius.unwrap_or(0.0), o.length.unwrap_or(0.0))
        }
        ObjectShape::Box => {
            samples::box_inertia(o.mass, &Vector3::from(o.size.unwrap_or_default()))
        }
    }
}

/// Contact parameters of a surface from its optional keys and the world defaults.
fn surface_params(
    w: &WorldConfig,
    law: Option<ContactLawKind>,
    mu: Option<f64>,
    stiffness: Option<f64>,
    dissipation: Option<f64>,
) -> ContactParams {
    let law = law.unwrap_or_default();
    ContactParams {
        stiffness: stiffness.unwrap_or(w.contact_stiffness),
        dissipation: dissipation.unwrap_or(match law {
            ContactLawKind::Cone => w.contact_dissipation,
            ContactLawKind::HuntCrossley => config::DEFAULT_HUNT_CROSSLEY_DISSIPATION,
        }),
        friction: mu.unwrap_or(w.mu),
        law: match law {
            ContactLawKind::Cone => ContactLaw::Cone,
            ContactLawKind::HuntCrossley => ContactLaw::HuntCrossley,
        },
    }
}

/// Builds the simulated world of a task around the simulator's model `m`
/// ([`build_sim_model`]: the robot and the objects).
pub fn build_world(task: &LoadedTask, m: Model) -> Result<World, TaskError> {
    let t = &task.task;
    let r = &task.robot;
    let err = model_err(r);
    let params = |mu: f64| surface_params(&t.world, None, Some(mu), None, None);
    let mut obstacles = Vec::new();
    if t.world.ground {
        obstacles.push(Obstacle {
            name: "ground".into(),
            shape: Shape::HalfSpace {
                p: Vector3::zeros(),
                n: Vector3::z(),
            },
            params: params(t.world.mu),
        });
    }
    for b in &t.world.boxes {
        obstacles.push(Obstacle {
            name: b.name.clone(),
            shape: Shape::Box {
                pose: iso(&b.xyz, &b.rpy),
                half: Vector3::new(b.size[0], b.size[1], b.size[2]) * 0.5,
            },
            params: surface_params(&t.world, b.law, b.mu, b.stiffness, b.dissipation),
        });
    }
    let mut points = Vec::new();
    for c in &r.contacts {
        let p = Vector3::new(c.point[0], c.point[1], c.point[2]);
        points.push(ContactPoint {
            name: c.name.clone(),
            point: BodyPoint::new(&m, &c.frame, &p).map_err(&err)?,
            radius: c.radius,
            friction: None,
        });
    }
    // Objects: cylinders as body cylinders, boxes by their 8 corners.
    let mut cylinders = Vec::new();
    for o in &t.world.objects {
        let obj_err = |e: model::ModelError| TaskError::Setup(format!("object `{}`: {e}", o.name));
        match o.shape {
            ObjectShape::Cylinder => {
                let f = m.frame_id(&o.name).map_err(obj_err)?;
                let body = m.frames[f]
                    .body
                    .ok_or_else(|| TaskError::Setup(format!("object `{}` has no body", o.name)))?;
                cylinders.push(BodyCylinder {
                    name: o.name.clone(),
                    body,
                    pose: Isometry3::identity(),
                    radius: o.radius.unwrap_or(0.0),
                    half_length: 0.5 * o.length.unwrap_or(0.0),
                    params: surface_params(&t.world, o.law, o.mu, o.stiffness, o.dissipation),
                });
            }
            ObjectShape::Box => {
                let half = Vector3::from(o.size.unwrap_or_default()) * 0.5;
                for k in 0..8 {
                    let corner = Vector3::new(
                        if k & 1 == 0 { -half.x } else { half.x },
                        if k & 2 == 0 { -half.y } else { half.y },
                        if k & 4 == 0 { -half.z } else { half.z },
                    );
                    points.push(ContactPoint {
                        name: format!("{}_corner{k}", o.name),
                        point: BodyPoint::new(&m, &o.name, &corner).map_err(obj_err)?,
                        radius: 0.0,
                        friction: None,
                    });
                }
            }
        }
    }
    let mut rods = Vec::new();
    for l in &r.loop_closures {
        let pa = Vector3::new(l.point_a[0], l.point_a[1], l.point_a[2]);
        let pb = Vector3::new(l.point_b[0], l.point_b[1], l.point_b[2]);
        rods.push(Rod {
            name: l.name.clone(),
            distance: Distance {
                a: BodyPoint::new(&m, &l.frame_a, &pa).map_err(&err)?,
                b: BodyPoint::new(&m, &l.frame_b, &pb).map_err(&err)?,
                length: l.length,
            },
            stiffness: l.stiffness.unwrap_or(f64::INFINITY),
            damping: l.damping.unwrap_or(0.0),
        });
    }
    // URDF joint damping, replaced by a spring's own damping where one is given.
    let mut damping: Vec<f64> = m.limits.iter().map(|l| l.damping).collect();
    let mut springs = Vec::new();
    for s in &r.springs {
        let b = m.joint_body(&s.joint).map_err(&err)?;
        let body = &m.bodies[b];
        damping[body.v_idx] = s.damping;
        springs.push(Spring {
            q_idx: body.q_idx,
            v_idx: body.v_idx,
            stiffness: s.stiffness,
            rest: s.rest,
        });
    }
    let mut actuators = Vec::new();
    let mut delay: f64 = 0.0;
    for a in &r.actuators {
        delay = delay.max(a.delay);
        actuators.push(Actuator {
            name: a.name.clone(),
            v_idx: m.joint_v_index(&a.joint).map_err(&err)?,
            motor: Motor {
                gear_ratio: a.gear_ratio,
                u_max: a.u_max,
                v_max: a.v_max.filter(|_| t.sim.torque_speed),
            },
        });
    }
    Ok(World {
        model: m,
        obstacles,
        points,
        cylinders,
        rods,
        springs,
        damping,
        actuators,
        delay,
        joint_limits: true,
        dt: t.sim.dt,
    })
}

/// Initial (q, v) of the simulated robot and the world's objects in the order of `m`'s
/// coordinates (`m` from [`build_sim_model`]).
pub fn initial_state(
    task: &LoadedTask,
    m: &Model,
) -> Result<(DVector<f64>, DVector<f64>), TaskError> {
    let mut q = m.neutral();
    for (name, x) in task.initial_configuration() {
        let i = m.q_index(&name).map_err(model_err(&task.robot))?;
        q[i] = x;
    }
    let mut v = DVector::zeros(m.nv);
    for (name, x) in task.initial_velocity() {
        let i = m.v_index(&name).map_err(model_err(&task.robot))?;
        v[i] = x;
    }
    for o in &task.task.world.objects {
        let missing = |e: model::ModelError| {
            TaskError::Setup(format!(
                "object `{}` is not in the model (build it with build_sim_model): {e}",
                o.name
            ))
        };
        let iq = m.q_index(&format!("{}_qw", o.name)).map_err(missing)?;
        let iv = m.v_index(&format!("{}_wx", o.name)).map_err(missing)?;
        let r = UnitQuaternion::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]);
        let pose = [r.w, r.i, r.j, r.k, o.xyz[0], o.xyz[1], o.xyz[2]];
        for (k, x) in pose.iter().enumerate() {
            q[iq + k] = *x;
        }
        for (k, x) in o.v.iter().enumerate() {
            v[iv + k] = *x;
        }
    }
    model::integrate::normalize(m, &mut q);
    Ok((q, v))
}

/// Maps measured states of one model (the plant's) to another (the controller's) by
/// coordinate name. Coordinates the controller has but the plant lacks are an error; plant
/// coordinates the controller lacks (e.g. Cassie's springs) are dropped.
#[derive(Debug, Clone)]
pub struct CoordinateMap {
    q_from: Vec<usize>,
    v_from: Vec<usize>,
}

impl CoordinateMap {
    /// The map from coordinates named `plant_q`, `plant_v` to those of `to`.
    pub fn new(plant_q: &[String], plant_v: &[String], to: &Model) -> Result<Self, TaskError> {
        let find =
            |names: &[String], want: &[String], kind: &str| -> Result<Vec<usize>, TaskError> {
                let missing: Vec<&String> = want.iter().filter(|w| !names.contains(w)).collect();
                if !missing.is_empty() {
                    return Err(TaskError::Setup(format!(
                    "the plant has no {kind} coordinate(s) {} that the controller model `{}` needs",
                    missing.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", "),
                    to.name
                )));
                }
                Ok(want
                    .iter()
                    .filter_map(|w| names.iter().position(|n| n == w))
                    .collect())
            };
        Ok(Self {
            q_from: find(plant_q, &to.q_names, "position")?,
            v_from: find(plant_v, &to.v_names, "velocity")?,
        })
    }

    /// Writes the controller's (q, v) from the plant's.
    pub fn apply(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
        q_out: &mut DVector<f64>,
        v_out: &mut DVector<f64>,
    ) {
        for (k, &i) in self.q_from.iter().enumerate() {
            q_out[k] = q[i];
        }
        for (k, &i) in self.v_from.iter().enumerate() {
            v_out[k] = v[i];
        }
    }
}
