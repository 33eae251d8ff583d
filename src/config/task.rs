//! Task files (`tasks/<name>.toml`): which robot (and controller model and gains), how long,
//! simulator settings, the world, the initial state and the controller.
//!
//! Implements: the task schema of issue #2 (section 2), with free objects
//! (`[[world.objects]]`), per-box contact laws and `[[perturbations]]` from issue #3 (the tray
//! of Diss. ch. 5, contact-sim.md §2 point 4). Later issues add pipeline sections
//! (FSM, references, OSC, C3) as new `[controller]` kinds. Simulator time step default 1 ms
//! (Diss. 3.4.1). Paths are relative to the task file, or to the current folder when given
//! with `--set`. The resolved task serializes back to TOML ([`LoadedTask::resolved_toml`]) so a
//! run can be reproduced.

use super::check::Checker;
use super::document::{kp, At, Document, KeyPath};
use super::error::ConfigError;
use super::gains::GainsConfig;
use super::loader::{join_normalized, Loader};
use super::robot::{absolute, check_configuration, check_quaternion, within_limits, RobotConfig};
use super::values::PerJoint;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A task file, as written and, after loading, with absolute paths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskConfig {
    /// Task name.
    pub name: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Robot file the simulator uses.
    pub robot: PathBuf,
    /// Robot file the controller uses (e.g. Cassie with fixed springs); default `robot`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller_robot: Option<PathBuf>,
    /// Gains file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gains: Option<PathBuf>,
    /// Simulated duration, s, > 0.
    pub duration: f64,
    /// Simulator settings.
    #[serde(default)]
    pub sim: SimSettings,
    /// The world the robot is in.
    #[serde(default)]
    pub world: WorldConfig,
    /// Initial state.
    #[serde(default)]
    pub initial: InitialState,
    /// The controller.
    #[serde(default)]
    pub controller: ControllerConfig,
    /// External pushes (`[[perturbations]]`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub perturbations: Vec<Perturbation>,
    /// What counts as success (`[success]`); without it the summary reports none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub success: Option<SuccessConfig>,
    /// Absolute path of this file (set when loaded).
    #[serde(skip)]
    pub source: PathBuf,
}

/// Simulator settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimSettings {
    /// Time step, s, > 0 (default 0.001, Diss. 3.4.1).
    #[serde(default = "default_dt")]
    pub dt: f64,
    /// Random seed.
    #[serde(default)]
    pub seed: u64,
    /// Apply the actuators' torque-speed curves (Diss. 3.4.3; default true). `false` keeps only
    /// the constant torque limits, e.g. to separate the curve's effect in a study.
    #[serde(default = "yes")]
    pub torque_speed: bool,
    /// How the controller observes the free `[[world.objects]]` (`[sim.object_tracking]`):
    /// absent, their exact state every tick; else as a motion-capture system reports them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object_tracking: Option<ObjectTracking>,
}

/// `[sim.object_tracking]`: the free objects' pose (and twist) sampled at `rate` and held in
/// between, as a motion-capture system gives them (Diss. 5.6.1: AprilTags at 10 Hz), the
/// in-process counterpart of serve-sim's `lcmt_object_state` at `lcm.object_rate`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectTracking {
    /// Sampling rate (Hz), > 0.
    pub rate: f64,
    /// Poses only: the twist is the finite difference of the last two samples (as the robot
    /// link computes it for pose-only trackers).
    #[serde(default)]
    pub pose_only: bool,
}

fn default_dt() -> f64 {
    0.001
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            dt: default_dt(),
            seed: 0,
            torque_speed: true,
            object_tracking: None,
        }
    }
}

/// The world: a ground plane z = 0, fixed boxes and free objects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldConfig {
    /// Whether there is a ground plane at z = 0 (default true).
    #[serde(default = "yes")]
    pub ground: bool,
    /// Ground friction coefficient, > 0 (default 0.8, the five-link simulation's value).
    #[serde(default = "default_mu")]
    pub mu: f64,
    /// Fixed boxes.
    #[serde(default)]
    pub boxes: Vec<WorldBox>,
    /// Free rigid bodies (the tray), simulated together with the robot.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub objects: Vec<WorldObject>,
    /// Contact normal stiffness, N/m, > 0 (default 1e6: about 0.1 mm of penetration per toe
    /// for a standing Cassie and under 2 mm at a 1 m/s landing; contact-sim.md §3.10).
    #[serde(default = "default_stiffness")]
    pub contact_stiffness: f64,
    /// Contact dissipation time constant τ_d, s, >= 0 (default 0.002: small, because a SAP
    /// contact brakes an approaching body from (δt + τ_d)·|v_n| above the surface;
    /// contact-sim.md §3.3).
    #[serde(default = "default_dissipation")]
    pub contact_dissipation: f64,
}

fn default_stiffness() -> f64 {
    1e6
}

fn default_dissipation() -> f64 {
    0.002
}

fn yes() -> bool {
    true
}

fn default_mu() -> f64 {
    0.8
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            ground: true,
            mu: default_mu(),
            boxes: Vec::new(),
            objects: Vec::new(),
            contact_stiffness: default_stiffness(),
            contact_dissipation: default_dissipation(),
        }
    }
}

/// A box fixed in the world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldBox {
    /// Name.
    pub name: String,
    /// Full side lengths [x, y, z], m, > 0.
    pub size: [f64; 3],
    /// Centre position, m, world frame.
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Orientation, URDF roll-pitch-yaw, rad.
    #[serde(default)]
    pub rpy: [f64; 3],
    /// Friction coefficient, > 0 (default: the world's `mu`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mu: Option<f64>,
    /// Contact law of whatever touches the box (default `cone`; `hunt_crossley` for surfaces
    /// that something slides on, such as the tray's supports: contact-sim.md §3.4.2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub law: Option<ContactLawKind>,
    /// Contact normal stiffness, N/m, > 0 (default: the world's `contact_stiffness`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness: Option<f64>,
    /// Contact dissipation, >= 0: the dissipation time τ_d in s for `law = "cone"` (default:
    /// the world's `contact_dissipation`), the Hunt-Crossley dissipation d in s/m for
    /// `law = "hunt_crossley"` (default [`DEFAULT_HUNT_CROSSLEY_DISSIPATION`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dissipation: Option<f64>,
}

/// Hunt-Crossley dissipation d used when a `hunt_crossley` contact gives none, s/m (dairlib's
/// tray model uses 10; the contact force is k·x·(1 + d·ẋ)).
pub const DEFAULT_HUNT_CROSSLEY_DISSIPATION: f64 = 10.0;

/// Contact law of a pair, as named in config (contact-sim.md §2 point 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactLawKind {
    /// The SAP friction cone: best at impacts (feet); glides while sliding.
    #[default]
    Cone,
    /// The lagged Hunt-Crossley law: no gliding (sliding contacts, the tray).
    HuntCrossley,
}

/// Shape of a free object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectShape {
    /// Solid cylinder along the object's local z axis (`radius`, `length`); touches the
    /// obstacles (a patch of points when an end face lies flat) and the robot's contact points.
    Cylinder,
    /// Solid box (`size`); its 8 corners touch the obstacles and body cylinders.
    Box,
}

/// A free rigid body in the world (`[[world.objects]]`). Its coordinates are
/// `<name>_qw, <name>_qx, <name>_qy, <name>_qz, <name>_x, <name>_y, <name>_z` and
/// `<name>_wx .. <name>_vz` (angular and linear velocity of its centre, world frame); its body
/// frame is called `name`, with the origin at the centre of mass.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldObject {
    /// Name (also the name of its frame); not a frame of the robot.
    pub name: String,
    /// `"cylinder"` or `"box"`.
    pub shape: ObjectShape,
    /// Mass, kg, > 0.
    pub mass: f64,
    /// Cylinder radius, m, > 0 (cylinders only, required).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// Cylinder length along its axis (local z), m, > 0 (cylinders only, required).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length: Option<f64>,
    /// Box full side lengths [x, y, z], m, > 0 (boxes only, required).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<[f64; 3]>,
    /// Principal moments of inertia about the centre [ixx, iyy, izz] in the object's axes,
    /// kg m², > 0 and satisfying the triangle inequality (default: a uniform solid of the shape).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia: Option<[f64; 3]>,
    /// Initial position of the centre, m, world frame.
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Initial orientation, URDF roll-pitch-yaw, rad.
    #[serde(default)]
    pub rpy: [f64; 3],
    /// Initial velocity [wx, wy, wz, vx, vy, vz]: angular velocity (rad/s) and velocity of the
    /// centre (m/s), both in the world frame (default 0).
    #[serde(default)]
    pub v: [f64; 6],
    /// Friction coefficient, > 0, against the robot's contact points touching it (e.g. the end
    /// effector; default: the world's `mu`). Against obstacles, the obstacle's `mu` applies.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mu: Option<f64>,
    /// Contact law of the robot's points touching it (default `cone`). Against obstacles, the
    /// obstacle's law and parameters apply.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub law: Option<ContactLawKind>,
    /// Contact normal stiffness, N/m, > 0 (default: the world's `contact_stiffness`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness: Option<f64>,
    /// Contact dissipation, >= 0, in the units of `law` (as for boxes; same defaults).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dissipation: Option<f64>,
}

/// An external force on a body point during a time window (`[[perturbations]]`), e.g. a push
/// on Cassie's pelvis. It acts on the simulation steps that start at t with
/// `start <= t < start + duration`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Perturbation {
    /// A frame of the simulated robot (URDF link or `[[frames]]` name) or a world object's name.
    pub frame: String,
    /// Point of application in `frame`, m (default its origin).
    #[serde(default)]
    pub point: [f64; 3],
    /// Force [fx, fy, fz], N, world axes.
    pub force: [f64; 3],
    /// When it starts, s, >= 0.
    pub start: f64,
    /// How long it lasts, s, > 0.
    pub duration: f64,
}

/// Initial state of the simulated robot.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialState {
    /// A pose of the robot file to start from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<String>,
    /// Position coordinates (`base_z`, joint names), on top of `pose`; unlisted ones are 0
    /// (identity base quaternion).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub q: BTreeMap<String, f64>,
    /// Velocity coordinates (`base_vz`, `<joint>dot`); unlisted ones are 0.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub v: BTreeMap<String, f64>,
    /// Seeded random perturbation of the initial state (`sim.seed`), for repeated trials.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise: Option<InitialNoise>,
}

/// Zero-mean Gaussian perturbations of the initial state, drawn from `sim.seed` (seed 0 and
/// zero deviations leave the state unchanged).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialNoise {
    /// Standard deviation added to every velocity coordinate of the robot (m/s, rad/s), >= 0.
    #[serde(default)]
    pub v: f64,
    /// Standard deviation of a horizontal shift of the floating base (m), >= 0.
    #[serde(default)]
    pub base_xy: f64,
    /// Standard deviation of a horizontal shift of every free `[[world.objects]]` body (m),
    /// >= 0 (e.g. the tray's initial position for repeated tray trials, Diss. 5.7.1).
    #[serde(default)]
    pub object_xy: f64,
    /// Standard deviation of a rotation of every free object about the world z axis (rad), >= 0.
    #[serde(default)]
    pub object_yaw: f64,
}

/// When a run counts as a success (`summary.json`'s `success`): only the listed contact points
/// touched anything, the floating base stayed above `min_base_height` over the lowest of them,
/// and no joint went past its URDF limit by more than `max_limit_overshoot`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuccessConfig {
    /// Robot `[[contacts]]` that may touch the world (the feet); any other contact point that
    /// carries force is a failure.
    pub feet: Vec<String>,
    /// Lowest allowed height of the floating base above the lowest foot point (m), > 0.
    pub min_base_height: f64,
    /// Largest allowed excursion past a joint's position limit (rad or m), >= 0.
    #[serde(default = "default_limit_overshoot")]
    pub max_limit_overshoot: f64,
    /// Largest allowed tilt of the floating base from upright (deg), > 0.
    #[serde(default = "default_max_tilt")]
    pub max_tilt_deg: f64,
    /// Largest allowed horizontal speed of the floating base at the end of the run (m/s), > 0:
    /// a robot still drifting or stepping at the end has not stabilised.
    #[serde(default = "default_final_speed")]
    pub max_final_speed: f64,
    /// Time (s) from which the criteria are checked (default 0).
    #[serde(default)]
    pub from: f64,
}

fn default_max_tilt() -> f64 {
    45.0
}

fn default_final_speed() -> f64 {
    0.3
}

fn default_limit_overshoot() -> f64 {
    0.02
}

/// Which controller runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// Zero torque.
    #[default]
    None,
    /// Joint PD to a target pose (`[controller.joint_pd]`).
    JointPd,
    /// Operational space controller (`[controller.osc]`, objectives and weights from the gains
    /// file).
    Osc,
}

/// The controller section.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// Which controller.
    #[serde(default)]
    pub kind: ControllerKind,
    /// Settings of the joint PD controller.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_pd: Option<JointPdConfig>,
    /// Settings of the operational space controller.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub osc: Option<OscControllerConfig>,
}

/// The OSC of a task: which of the gains file's objectives and which contact points are
/// active, and how the references are made.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OscControllerConfig {
    /// Names of `[[osc.objectives]]` of the gains file to track.
    pub objectives: Vec<String>,
    /// Contact points (robot `[[contacts]]` names) held in no-slip contact.
    #[serde(default)]
    pub contacts: Vec<String>,
    /// Controller rate, Hz, > 0 (default 1000).
    #[serde(default = "default_rate")]
    pub rate: f64,
    /// References: `"hold"` holds every objective's output at its value in the initial state;
    /// `"gait"` tracks the periodic walking gait of `trajectory` (five-link biped, Diss. 4.4).
    #[serde(default = "default_reference")]
    pub reference: String,
    /// Trajectory file (`ctl-trajectory` JSON) for `reference = "gait"`, relative to the task.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trajectory: Option<String>,
    /// Impact handling (Diss. 4.3.1): `"invariant"` (default), `"default"`, `"no_derivative"`.
    #[serde(default = "default_impact_mode")]
    pub impact_mode: String,
    /// Added to the swing foot's initial vertical velocity (m/s) through the swing leg's joints
    /// (Diss. 4.4.1 perturbs it by 0.1 m/s so contact comes ~5 ms late).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub swing_foot_vz_perturbation: Option<f64>,
    /// Override of the gains file's `W_λ` (contact-force regularisation), >= 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub w_lambda: Option<f64>,
    /// Bound the OSC's torques by the controller robot's torque-speed curves at the measured
    /// joint velocities (Diss. 3.4.3); off by default, as in the dissertation's controllers.
    #[serde(default)]
    pub torque_speed_bounds: bool,
    /// Which model the objectives' outputs `y`, `ẏ` are measured on: `"controller"` (default,
    /// the controller's model, e.g. Cassie with fixed springs) or `"robot"` (the robot's full
    /// model at the full measured state, spring deflections included, as dairlib's OSC does;
    /// the QP's Jacobians stay the controller model's).
    #[serde(default = "default_output_model")]
    pub output_model: String,
    /// Override of the gains file's soft no-slip weight, >= 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub w_soft_constraint: Option<f64>,
    /// Override of the gains file's projection window T (s, >= 0; 0 = no projection).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub impact_window: Option<f64>,
    /// Override of the gains file's blend time constant τ (s, > 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub impact_tau: Option<f64>,
    /// Shift (s) of the FSM's switch into the landing state from the reference's nominal
    /// impact time (Diss. 4.5.2 perturbs it in [-0.025, 0.025] s); the projection window is
    /// centred on the shifted switch.
    #[serde(default)]
    pub landing_offset: f64,
    /// Preview (s, >= 0) of the jumping controller's FLIGHT targets: in FLIGHT the objectives
    /// track the reference at `t + flight_preview` (held at the impact time), so the leg tuck is
    /// commanded that much earlier. Default 0 (Diss. 4.5: the reference at `t`); see
    /// tasks/box_jump.toml for why the box jump uses it.
    #[serde(default)]
    pub flight_preview: f64,
    /// Per objective (by name): measure a translational objective from these frames (their
    /// origins' midpoint) instead of the gains file's `relative_to`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub relative_to: BTreeMap<String, crate::config::RelativeTo>,
    /// Per FSM state (by name): the active objectives and contacts. A state not listed uses
    /// all of `objectives` and `contacts`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub states: BTreeMap<String, OscStateConfig>,
    /// The running controller's settings (`reference = "run"`, Diss. 4.6).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<RunControllerConfig>,
    /// The tray tasks' C3 MPC beside the Franka OSC (`reference = "tray"`, Diss. 5.5).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tray: Option<TrayControllerConfig>,
}

/// `[controller.osc.tray]`: the tray MPC in closed loop (Diss. 5.5.3-5.5.4, 5.6): the targets
/// in sequence, the solve-latency model on the simulated clock, the latency compensation of
/// eq. (5.12) and the end-effector force objective of eq. (5.13). The C3 parameters and the
/// MPC model are the gains file's `[c3]` (Tables 5.3/5.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrayControllerConfig {
    /// Name of the tray in `[[world.objects]]` (default `"tray"`).
    #[serde(default = "default_tray_object")]
    pub object: String,
    /// Targets in sequence (Diss. Table 5.1); the next is given once this one's `idle` time has
    /// passed on the `idle_timer`. At least one.
    pub targets: Vec<TrayTargetConfig>,
    /// When a target's idle time starts (default `"first_reach"`).
    #[serde(default, skip_serializing_if = "IdleTimer::is_first_reach")]
    pub idle_timer: IdleTimer,
    /// Distance of the tray from its target position that counts as reached (m, > 0; Diss.
    /// 5.6.1: 5 cm).
    #[serde(default = "default_reach_radius")]
    pub reach_radius: f64,
    /// If set, reaching a target also needs the tray's orientation within this angle of the
    /// target's (deg, > 0; the rotation task of Diss. 5.7.6).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reach_angle_deg: Option<f64>,
    /// Projection of C3: `"c3plus"` (default), `"qp"` or `"miqp"`.
    #[serde(default = "default_projection")]
    pub projection: String,
    /// Modeled solve latency (s, > 0): a plan enters the loop this long after the state it was
    /// solved from was measured (architecture.md, "Time").
    #[serde(default = "default_solve_latency")]
    pub solve_latency: f64,
    /// Use each solve's measured wall time as its latency instead (host-dependent runs).
    #[serde(default)]
    pub measured_latency: bool,
    /// α of the filtered solve time τ̄ ← (1 − α) t + α τ̄ (dairlib's tray value 0.95), in [0, 1).
    #[serde(default = "default_filter_alpha")]
    pub solve_time_filter_alpha: f64,
    /// Start each solve from the previous plan's end-effector state at τ̄ (eq. 5.12).
    #[serde(default = "default_true")]
    pub predict_ee: bool,
    /// Saturation of the prediction (m/s², > 0): the predicted end-effector position stays
    /// within a·dt² and its velocity within a·dt of the measured (dt: the planning step;
    /// dairlib's tray controller: 10).
    #[serde(default = "default_prediction_accel")]
    pub prediction_max_accel: f64,
    /// Track the plan's end-effector force (the ‖λ − λ_ee‖²_W term of eq. 5.13).
    #[serde(default = "default_true")]
    pub force_objective: bool,
    /// W of eq. (5.13) (1/N², > 0), on each force component.
    #[serde(default = "default_w_force")]
    pub w_force: f64,
}

/// One target of the tray task (Diss. Table 5.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrayTargetConfig {
    /// Tray position (m, world).
    pub tray: [f64; 3],
    /// End-effector position (m, world).
    pub ee: [f64; 3],
    /// Tray orientation as a quaternion [w, x, y, z] (default identity).
    #[serde(default = "default_identity_quat")]
    pub tray_quaternion: [f64; 4],
    /// How long the tray must stay within reach before the next target is given (s, >= 0).
    #[serde(default)]
    pub idle: f64,
    /// C3's projection while this target is given (default: the task's `projection`). Each
    /// projection used has a solver of its own, with its own warm starts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub projection: Option<String>,
    /// Where the target's x, y come from when it is given (default `"given"`); not for the
    /// first target, which is given at the start.
    #[serde(default, skip_serializing_if = "TargetXy::is_given")]
    pub xy: TargetXy,
}

/// When a tray target's idle time starts (`idle_timer` of `[controller.osc.tray]`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IdleTimer {
    /// When the tray first comes within reach of the target; leaving the reach does not stop
    /// or restart it. Table 5.1's idle time "indicates how long the robot must remain at the
    /// target before the next target is given"; the reference implementation
    /// (dairlib's `PlateBalancingTargetGenerator`) starts the time at the first entry and gives
    /// the next target once it has passed, wherever the tray is then.
    #[default]
    FirstReach,
    /// Each time the tray comes within reach; leaving the reach restarts it, so the tray must
    /// stay within reach for the whole idle time (this project's reading before 2026-12-18).
    WithinReach,
}

impl IdleTimer {
    /// Whether this is the default, `first_reach`.
    pub fn is_first_reach(&self) -> bool {
        *self == IdleTimer::FirstReach
    }
}

/// Where a tray target's horizontal coordinates come from (`xy` of a target). Neither is in
/// the dissertation: both let a target follow where the previous one left the tray on the
/// plate (docs/studies/tray/README.md, "Tenth round").
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetXy {
    /// `tray` and `ee` as written.
    #[default]
    Given,
    /// The tray's and the end effector's x, y are where they are when the target is given
    /// (the end effector's within the MPC's workspace); only z comes from `tray` and `ee`
    /// (lift the tray where it sits). The written x, y are not used.
    InPlace,
    /// The tray's x, y as written; the end effector's x, y keep their offset from the tray's
    /// when the target is given, within the MPC's workspace (carry the tray where it sits on
    /// the plate). The written `ee` x, y are not used.
    KeepOffset,
}

impl TargetXy {
    /// Whether the x, y are the written ones.
    pub fn is_given(&self) -> bool {
        *self == TargetXy::Given
    }
}

fn default_tray_object() -> String {
    "tray".into()
}
fn default_reach_radius() -> f64 {
    0.05
}
fn default_projection() -> String {
    "c3plus".into()
}
fn default_solve_latency() -> f64 {
    0.025
}
fn default_filter_alpha() -> f64 {
    0.95
}
fn default_true() -> bool {
    true
}
fn default_prediction_accel() -> f64 {
    10.0
}
fn default_w_force() -> f64 {
    1.0
}
fn default_identity_quat() -> [f64; 4] {
    [1.0, 0.0, 0.0, 0.0]
}

/// `[controller.osc.run]`: the running controller's commands and the choices the dissertation
/// leaves open (Diss. 4.6; the gait parameters are the gains file's `[gait]`, Table 4.8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunControllerConfig {
    /// FSM state at t = 0: `"ls"`, `"lf"`, `"rs"` or `"rf"` (default `"rf"`: in the air, the
    /// left foot about to land).
    #[serde(default = "default_run_start")]
    pub start_state: String,
    /// Duration of the start state, s, > 0 (default: its nominal duration).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_duration: Option<f64>,
    /// Command schedule: knots `{ t, vx, vy, yaw_rate }` (pelvis yaw frame, m/s, rad/s),
    /// piecewise linear, held outside; two knots at one time make a step. At least one.
    pub command: Vec<CommandKnotConfig>,
    /// Swing-foot waypoint fraction f of `y_ft,1 = y_ft,0 + f (y_ft,2 - y_ft,0) + [0, 0, d]`
    /// (Diss. 4.6.2 prints 0.8; 0.85, the default, gives swing-leg retraction), in (0, 1].
    #[serde(default = "default_waypoint_fraction")]
    pub swing_waypoint_fraction: f64,
    /// Sign of the L_SLIP derivative term: `"damping"` (default, `K_d (0 - ydot)`, the OSC's
    /// law (3.17)) or `"as_printed"` (`+K_d ydot` as eq. (4.20) is printed: energy injection).
    #[serde(default = "default_slip_damping")]
    pub slip_derivative: String,
    /// Also track the stance leg's hip yaw to 0 (default false: Diss. 4.6.3 lists only the
    /// swing leg's β in stance; dairlib's deployed running controller tracks both hip yaws in
    /// every state, which anchors the pelvis yaw to the stance foot and so also stops turning).
    #[serde(default)]
    pub stance_hip_yaw: bool,
}

/// One knot of `[controller.osc.run].command`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandKnotConfig {
    /// Time, s.
    pub t: f64,
    /// Desired forward velocity, m/s.
    #[serde(default)]
    pub vx: f64,
    /// Desired lateral velocity, m/s.
    #[serde(default)]
    pub vy: f64,
    /// Desired yaw rate, rad/s.
    #[serde(default)]
    pub yaw_rate: f64,
}

fn default_run_start() -> String {
    "rf".into()
}

fn default_waypoint_fraction() -> f64 {
    0.85
}

fn default_slip_damping() -> String {
    "damping".into()
}

/// Objectives and contacts active in one FSM state (Diss. 3.3.3, Fig. 4.9).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OscStateConfig {
    /// Names among `[controller.osc].objectives`.
    #[serde(default)]
    pub objectives: Vec<String>,
    /// Names among `[controller.osc].contacts`.
    #[serde(default)]
    pub contacts: Vec<String>,
}

fn default_rate() -> f64 {
    1000.0
}

fn default_reference() -> String {
    "hold".into()
}

fn default_output_model() -> String {
    "controller".into()
}

fn default_impact_mode() -> String {
    "invariant".into()
}

/// Joint PD on the actuated joints: u = kp (q_target − q) − kd q̇, clipped to the actuator limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointPdConfig {
    /// Stiffness, N m/rad: one number for every actuated joint or `{ joint = value }`.
    pub kp: PerJoint,
    /// Damping, N m s/rad: one number for every actuated joint or `{ joint = value }`.
    pub kd: PerJoint,
    /// A pose of the controller robot file giving the target angles.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<String>,
    /// Target angles (rad) by actuated joint, on top of `pose`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub target: BTreeMap<String, f64>,
}

/// A task with the files it references loaded.
#[derive(Debug, Clone)]
pub struct LoadedTask {
    /// The task (paths absolute, overrides applied).
    pub task: TaskConfig,
    /// The simulated robot.
    pub robot: RobotConfig,
    /// The controller's robot, if different from `robot`.
    pub controller_robot: Option<RobotConfig>,
    /// The gains, if the task names a gains file.
    pub gains: Option<GainsConfig>,
}

impl LoadedTask {
    /// The robot the controller uses (`controller_robot`, else `robot`).
    pub fn controller_model(&self) -> &RobotConfig {
        self.controller_robot.as_ref().unwrap_or(&self.robot)
    }

    /// Initial position of every coordinate of `robot` (pose, then `q`; normalised quaternion).
    pub fn initial_configuration(&self) -> BTreeMap<String, f64> {
        self.robot
            .complete_configuration(&merged_initial(&self.task.initial, &self.robot))
    }

    /// Initial velocity of every velocity coordinate of `robot` (unlisted ones 0).
    pub fn initial_velocity(&self) -> BTreeMap<String, f64> {
        let mut v: BTreeMap<String, f64> = self
            .robot
            .velocity_names()
            .iter()
            .map(|n| (n.clone(), 0.0))
            .collect();
        v.extend(self.task.initial.v.iter().map(|(k, x)| (k.clone(), *x)));
        v
    }

    /// Joint PD targets for the actuated joints of the controller robot, rad.
    pub fn joint_pd_targets(&self) -> Option<BTreeMap<String, f64>> {
        let pd = self.task.controller.joint_pd.as_ref()?;
        let model = self.controller_model();
        let pose = pd
            .pose
            .as_ref()
            .and_then(|p| model.pose(p))
            .unwrap_or_default();
        Some(
            model
                .actuators
                .iter()
                .map(|a| {
                    let t = pd
                        .target
                        .get(&a.joint)
                        .or_else(|| pose.get(&a.joint))
                        .copied()
                        .unwrap_or(0.0);
                    (a.joint.clone(), t)
                })
                .collect(),
        )
    }

    /// The resolved task as TOML (absolute paths, overrides applied), for `runs/<id>/`.
    pub fn resolved_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(&self.task)
    }
}

/// The initial coordinates listed by the pose and `q` together (`q` wins).
fn merged_initial(initial: &InitialState, robot: &RobotConfig) -> BTreeMap<String, f64> {
    let mut listed = initial
        .pose
        .as_ref()
        .and_then(|p| robot.poses.get(p))
        .cloned()
        .unwrap_or_default();
    let quat = ["base_qw", "base_qx", "base_qy", "base_qz"];
    if quat.iter().any(|k| initial.q.contains_key(*k)) {
        for k in quat {
            listed.remove(k);
        }
    }
    listed.extend(initial.q.iter().map(|(k, v)| (k.clone(), *v)));
    listed
}

/// Resolves a path key: relative to the task file, or to the current folder if set by `--set`.
fn resolve(doc: &Document, key: &str, rel: &Path) -> PathBuf {
    if doc.is_overridden(&kp![key]) {
        join_normalized(Path::new("."), rel)
    } else {
        join_normalized(&doc.dir, rel)
    }
}

/// Loads and checks a task document and the files it references.
pub(crate) fn check(doc: &Document, loader: &mut Loader) -> (Option<LoadedTask>, Vec<ConfigError>) {
    let decoded = doc.decode::<TaskConfig>();
    let mut issues = decoded.issues;
    let mut resolved = None;
    if let Some(mut task) = decoded.value {
        let mut c = Checker::new(decoded.poisoned);
        check_plain_fields(&task, &mut c);

        // Referenced files.
        let robot = reference(&mut c, doc, "robot", &task.robot, |p| loader.robot(p));
        let controller_robot = task
            .controller_robot
            .as_ref()
            .map(|rel| reference(&mut c, doc, "controller_robot", rel, |p| loader.robot(p)));
        let gains = task
            .gains
            .as_ref()
            .map(|rel| reference(&mut c, doc, "gains", rel, |p| loader.gains(p)));

        if let Some(robot) = &robot {
            check_initial(&task.initial, robot, &mut c);
            check_against_robot(&task, robot, &mut c);
            if let Some(sc) = &task.success {
                check_success(sc, robot, &mut c);
            }
        }
        let controller_model = match &controller_robot {
            Some(r) => r.as_ref(),
            None => robot.as_ref(),
        };
        if let Some(model) = controller_model {
            check_controller(&task.controller, model, &mut c);
            if let Some(Some(g)) = &gains {
                if let Some(gr) = &g.robot {
                    if *gr != model.source {
                        c.value(
                            kp!["gains"],
                            format!(
                                "the gains are for robot file `{}`, but the controller robot is `{}`",
                                gr.display(),
                                model.source.display()
                            ),
                            "gains written for the controller robot",
                        );
                    }
                }
            }
        }

        issues.extend(c.into_issues());
        let refs_ok = robot.is_some()
            && controller_robot.as_ref().is_none_or(Option::is_some)
            && gains.as_ref().is_none_or(Option::is_some);
        if issues.is_empty() && refs_ok {
            if let Some(robot) = robot {
                task.source = absolute(&doc.file);
                task.robot.clone_from(&robot.source);
                let controller_robot = controller_robot.flatten();
                task.controller_robot = controller_robot.as_ref().map(|r| r.source.clone());
                let gains = gains.flatten();
                task.gains = gains.as_ref().map(|g| g.source.clone());
                resolved = Some(LoadedTask {
                    task,
                    robot,
                    controller_robot,
                    gains,
                });
            }
        }
    }
    (resolved, issues.iter().map(|i| doc.locate(i)).collect())
}

/// Records a broken reference at `key`; returns the loaded value if it is fine.
/// Loads the file that `key` names (`rel`, resolved by [`resolve`]) with `load`, reporting
/// its problem at `key`. A missing file given by `--set` as a relative path gets the hint that
/// such a path is relative to the current folder.
fn reference<T>(
    c: &mut Checker,
    doc: &Document,
    key: &str,
    rel: &Path,
    load: impl FnOnce(&Path) -> Result<T, super::loader::RefProblem>,
) -> Option<T> {
    let path = resolve(doc, key, rel);
    match load(&path) {
        Ok(v) => Some(v),
        Err((msg, mut expected)) => {
            if doc.is_overridden(&kp![key]) && rel.is_relative() && !path.is_file() {
                let here = std::env::current_dir()
                    .map(|d| format!(" ({})", d.display()))
                    .unwrap_or_default();
                expected = format!("a `--set` path relative to the current folder{here}");
            } else if rel.is_absolute() && !path.is_file() {
                expected = "an existing file at that absolute path".to_owned();
            }
            c.value(kp![key], msg, expected);
            None
        }
    }
}

fn check_plain_fields(t: &TaskConfig, c: &mut Checker) {
    if t.name.trim().is_empty() {
        c.value(kp!["name"], "empty task name", "a name");
    }
    c.positive(kp!["duration"], t.duration);
    c.positive(kp!["sim", "dt"], t.sim.dt);
    if let Some(o) = &t.sim.object_tracking {
        c.positive(kp!["sim", "object_tracking", "rate"], o.rate);
    }
    if t.sim.dt > 0.0 && t.duration > 0.0 && t.sim.dt > t.duration {
        c.value(
            kp!["sim", "dt"],
            format!(
                "dt = {} is longer than the duration {}",
                t.sim.dt, t.duration
            ),
            "dt <= duration",
        );
    }
    c.positive(kp!["world", "mu"], t.world.mu);
    c.positive(kp!["world", "contact_stiffness"], t.world.contact_stiffness);
    c.non_negative(
        kp!["world", "contact_dissipation"],
        t.world.contact_dissipation,
    );
    let boxes = kp!["world", "boxes"];
    c.unique(
        &boxes,
        "name",
        t.world.boxes.iter().map(|b| b.name.as_str()),
        "box",
    );
    for (i, b) in t.world.boxes.iter().enumerate() {
        let p = boxes.join(i);
        for (j, &s) in b.size.iter().enumerate() {
            c.positive(p.join("size").join(j), s);
        }
        c.all_finite(&p.join("xyz"), &b.xyz);
        c.all_finite(&p.join("rpy"), &b.rpy);
        check_contact_params(c, &p, b.mu, b.stiffness, b.dissipation);
    }
    check_objects(&t.world.objects, c);
    // The tray controller's object is one of the world's free bodies (its pose is the plant's
    // `<object>_qw ..` coordinates, simulated or received over LCM).
    let tray = t.controller.osc.as_ref().filter(|o| o.reference == "tray");
    if let Some(tray) = tray.and_then(|o| o.tray.as_ref()) {
        c.known_name(
            kp!["controller", "osc", "tray", "object"],
            At::Value,
            &tray.object,
            t.world.objects.iter().map(|o| o.name.as_str()),
            ("object", "a [[world.objects]] name"),
        );
    }
    let pp = kp!["perturbations"];
    for (i, x) in t.perturbations.iter().enumerate() {
        let p = pp.join(i);
        c.all_finite(&p.join("point"), &x.point);
        c.all_finite(&p.join("force"), &x.force);
        c.non_negative(p.join("start"), x.start);
        c.positive(p.join("duration"), x.duration);
    }
    if t.controller.kind == ControllerKind::JointPd && t.controller.joint_pd.is_none() {
        c.value(
            kp!["controller", "kind"],
            "kind = \"joint_pd\" but there is no [controller.joint_pd] section",
            "[controller.joint_pd] with kp, kd and a pose or target",
        );
    }
}

/// Optional per-surface contact parameters: mu > 0, stiffness > 0, dissipation >= 0.
fn check_contact_params(
    c: &mut Checker,
    p: &KeyPath,
    mu: Option<f64>,
    stiffness: Option<f64>,
    dissipation: Option<f64>,
) {
    if let Some(mu) = mu {
        c.positive(p.join("mu"), mu);
    }
    if let Some(k) = stiffness {
        c.positive(p.join("stiffness"), k);
    }
    if let Some(d) = dissipation {
        c.non_negative(p.join("dissipation"), d);
    }
}

/// Shape keys of an object and whether each is given.
type ShapeKeys<'a> = &'a [(&'a str, bool)];

/// The shape keys of `[[world.objects]]`: each shape's own keys present and positive, the
/// other shape's keys absent; mass and inertia positive; finite poses and velocities.
fn check_objects(objects: &[WorldObject], c: &mut Checker) {
    let list = kp!["world", "objects"];
    c.unique(
        &list,
        "name",
        objects.iter().map(|o| o.name.as_str()),
        "object",
    );
    for (i, o) in objects.iter().enumerate() {
        let p = list.join(i);
        if o.name.trim().is_empty() {
            c.value(p.join("name"), "empty object name", "a name");
        }
        c.positive(p.join("mass"), o.mass);
        let (needed, foreign): (ShapeKeys, ShapeKeys) = match o.shape {
            ObjectShape::Cylinder => (
                &[
                    ("radius", o.radius.is_some()),
                    ("length", o.length.is_some()),
                ],
                &[("size", o.size.is_some())],
            ),
            ObjectShape::Box => (
                &[("size", o.size.is_some())],
                &[
                    ("radius", o.radius.is_some()),
                    ("length", o.length.is_some()),
                ],
            ),
        };
        let shape = match o.shape {
            ObjectShape::Cylinder => "cylinder",
            ObjectShape::Box => "box",
        };
        for &(key, present) in needed {
            if !present {
                c.value(
                    p.join("shape"),
                    format!("a {shape} object needs `{key}`"),
                    format!("`{key}` in this [[world.objects]] entry"),
                );
            }
        }
        for &(key, present) in foreign {
            if present {
                c.value(
                    p.join(key),
                    format!("`{key}` does not apply to a {shape}"),
                    match o.shape {
                        ObjectShape::Cylinder => "`radius` and `length` for a cylinder",
                        ObjectShape::Box => "`size` for a box",
                    },
                );
            }
        }
        if let Some(r) = o.radius {
            c.positive(p.join("radius"), r);
        }
        if let Some(l) = o.length {
            c.positive(p.join("length"), l);
        }
        if let Some(size) = &o.size {
            for (j, &x) in size.iter().enumerate() {
                c.positive(p.join("size").join(j), x);
            }
        }
        if let Some(inertia) = &o.inertia {
            let ip = p.join("inertia");
            for (j, &x) in inertia.iter().enumerate() {
                c.positive(ip.join(j), x);
            }
            let [a, b, d] = *inertia;
            if a > 0.0 && b > 0.0 && d > 0.0 && (a + b < d || b + d < a || a + d < b) {
                c.value(
                    ip,
                    format!(
                        "principal moments [{a}, {b}, {d}] violate the triangle inequality (no rigid body has them)"
                    ),
                    "each moment <= the sum of the other two",
                );
            }
        }
        c.all_finite(&p.join("xyz"), &o.xyz);
        c.all_finite(&p.join("rpy"), &o.rpy);
        c.all_finite(&p.join("v"), &o.v);
        check_contact_params(c, &p, o.mu, o.stiffness, o.dissipation);
    }
}

/// Object names against the robot (frame names, coordinate names) and perturbation frames
/// against the robot's frames and the objects.
fn check_against_robot(t: &TaskConfig, robot: &RobotConfig, c: &mut Checker) {
    let links: Vec<String> = super::urdf_names::UrdfNames::parse(&robot.urdf_text)
        .map(|u| u.link_names().map(str::to_owned).collect())
        .unwrap_or_default();
    let frames: Vec<&str> = links
        .iter()
        .map(String::as_str)
        .chain(robot.frames.iter().map(|f| f.name.as_str()))
        .collect();
    let list = kp!["world", "objects"];
    for (i, o) in t.world.objects.iter().enumerate() {
        let p = list.join(i).join("name");
        if frames.contains(&o.name.as_str()) {
            c.value(
                p,
                format!(
                    "object name `{}` is a frame of robot `{}`",
                    o.name, robot.name
                ),
                "a name that is not a link or frame of the robot",
            );
            continue;
        }
        let q = ["qw", "qx", "qy", "qz", "x", "y", "z"];
        let v = ["wx", "wy", "wz", "vx", "vy", "vz"];
        let clash = q
            .iter()
            .map(|s| format!("{}_{s}", o.name))
            .find(|n| robot.position_names().contains(n))
            .or_else(|| {
                v.iter()
                    .map(|s| format!("{}_{s}", o.name))
                    .find(|n| robot.velocity_names().contains(n))
            });
        if let Some(n) = clash {
            c.value(
                p,
                format!(
                    "object `{}` would have coordinate `{n}`, which robot `{}` already has",
                    o.name, robot.name
                ),
                "a name whose coordinates <name>_qw .. <name>_vz are new",
            );
        }
    }
    let among = format!(
        "a link or [[frames]] name of robot `{}` or a [[world.objects]] name",
        robot.name
    );
    for (i, x) in t.perturbations.iter().enumerate() {
        c.known_name(
            kp!["perturbations", i, "frame"],
            At::Value,
            &x.frame,
            frames
                .iter()
                .copied()
                .chain(t.world.objects.iter().map(|o| o.name.as_str())),
            ("frame", &among),
        );
    }
}

fn check_initial(init: &InitialState, robot: &RobotConfig, c: &mut Checker) {
    let p = kp!["initial"];
    if let Some(pose) = &init.pose {
        c.known_name(
            p.join("pose"),
            At::Value,
            pose,
            robot.poses.keys().map(String::as_str),
            (
                "pose",
                &format!("a [poses.<name>] of robot file `{}`", robot.name),
            ),
        );
    }
    check_configuration(
        c,
        &p.join("q"),
        &init.q,
        &robot.names,
        robot.base,
        (
            "coordinate",
            "a position coordinate of the robot (base_qw .. base_z or a movable joint)",
        ),
    );
    for (name, &v) in &init.v {
        let vp = p.join("v").join(name);
        if c.known_name(
            vp.clone(),
            At::Key,
            name,
            robot.velocity_names().iter().map(String::as_str),
            (
                "velocity coordinate",
                "a velocity coordinate of the robot (base_wx .. base_vz or <joint>dot)",
            ),
        ) {
            c.finite(vp, v);
        }
    }
    if let Some(n) = &init.noise {
        c.non_negative(p.join("noise").join("v"), n.v);
        c.non_negative(p.join("noise").join("base_xy"), n.base_xy);
        c.non_negative(p.join("noise").join("object_xy"), n.object_xy);
        c.non_negative(p.join("noise").join("object_yaw"), n.object_yaw);
    }
    // The quaternion the pose and `q` give together must be a unit quaternion.
    if init.pose.is_some() {
        check_quaternion(c, &p.join("q"), &merged_initial(init, robot), robot.base);
    }
}

fn check_success(sc: &SuccessConfig, robot: &RobotConfig, c: &mut Checker) {
    let p = kp!["success"];
    for (i, f) in sc.feet.iter().enumerate() {
        c.known_name(
            p.join("feet").join(i),
            At::Value,
            f,
            robot.contacts.iter().map(|x| x.name.as_str()),
            (
                "contact point",
                &format!("a [[contacts]] name of robot `{}`", robot.name),
            ),
        );
    }
    c.positive(p.join("min_base_height"), sc.min_base_height);
    c.non_negative(p.join("max_limit_overshoot"), sc.max_limit_overshoot);
    c.positive(p.join("max_tilt_deg"), sc.max_tilt_deg);
    c.positive(p.join("max_final_speed"), sc.max_final_speed);
    c.finite(p.join("from"), sc.from);
}

fn check_tray(tray: Option<&TrayControllerConfig>, p: &KeyPath, c: &mut Checker) {
    let Some(t) = tray else {
        c.value(
            p.join("reference"),
            "reference = \"tray\" needs a [controller.osc.tray] section",
            "[controller.osc.tray] with targets = [{ tray = [..], ee = [..] }]",
        );
        return;
    };
    let tp = p.join("tray");
    if t.targets.is_empty() {
        c.value(
            tp.join("targets"),
            "no targets",
            "at least one { tray = [x, y, z], ee = [x, y, z] }",
        );
    }
    for (i, g) in t.targets.iter().enumerate() {
        let gp = tp.join("targets").join(i);
        for (k, x) in g.tray.iter().enumerate() {
            c.finite(gp.join("tray").join(k), *x);
        }
        for (k, x) in g.ee.iter().enumerate() {
            c.finite(gp.join("ee").join(k), *x);
        }
        let n2: f64 = g.tray_quaternion.iter().map(|x| x * x).sum();
        if !(n2.is_finite() && (n2.sqrt() - 1.0).abs() < 1e-3) {
            c.value(
                gp.join("tray_quaternion"),
                format!("|q| = {:.4}", n2.sqrt()),
                "a unit quaternion [w, x, y, z]",
            );
        }
        c.non_negative(gp.join("idle"), g.idle);
        if let Some(p) = &g.projection {
            check_projection(gp.join("projection"), p, c);
        }
        if i == 0 && !g.xy.is_given() {
            c.value(
                gp.join("xy"),
                "the first target is given at the start, before the tray has been moved",
                "xy = \"given\" (the default) for the first target",
            );
        }
    }
    c.positive(tp.join("reach_radius"), t.reach_radius);
    if let Some(a) = t.reach_angle_deg {
        c.positive(tp.join("reach_angle_deg"), a);
    }
    check_projection(tp.join("projection"), &t.projection, c);
    c.positive(tp.join("solve_latency"), t.solve_latency);
    let a = t.solve_time_filter_alpha;
    if !(0.0..1.0).contains(&a) {
        c.value(
            tp.join("solve_time_filter_alpha"),
            format!("solve_time_filter_alpha = {a}"),
            "in [0, 1)",
        );
    }
    c.positive(tp.join("prediction_max_accel"), t.prediction_max_accel);
    c.positive(tp.join("w_force"), t.w_force);
}

/// A C3 projection name of the tray controller at `path`.
fn check_projection(path: KeyPath, name: &str, c: &mut Checker) {
    if !["c3plus", "qp", "miqp"].contains(&name) {
        c.value(
            path,
            format!("unknown projection `{name}`"),
            "\"c3plus\", \"qp\" or \"miqp\"",
        );
    }
}

fn check_run(run: Option<&RunControllerConfig>, p: &KeyPath, c: &mut Checker) {
    let Some(run) = run else {
        c.value(
            p.join("reference"),
            "reference = \"run\" needs a [controller.osc.run] section",
            "[controller.osc.run] with command = [{ t = 0.0, vx = 1.0 }]",
        );
        return;
    };
    let rp = p.join("run");
    if !["ls", "lf", "rs", "rf"].contains(&run.start_state.as_str()) {
        c.value(
            rp.join("start_state"),
            format!("unknown state `{}`", run.start_state),
            "\"ls\", \"lf\", \"rs\" or \"rf\"",
        );
    }
    if !["damping", "as_printed"].contains(&run.slip_derivative.as_str()) {
        c.value(
            rp.join("slip_derivative"),
            format!("unknown value `{}`", run.slip_derivative),
            "\"damping\" or \"as_printed\"",
        );
    }
    if let Some(d) = run.start_duration {
        c.positive(rp.join("start_duration"), d);
    }
    let f = run.swing_waypoint_fraction;
    if !(f > 0.0 && f <= 1.0) {
        c.value(
            rp.join("swing_waypoint_fraction"),
            format!("swing_waypoint_fraction = {f}"),
            "in (0, 1]",
        );
    }
    if run.command.is_empty() {
        c.value(
            rp.join("command"),
            "the command schedule is empty",
            "at least one knot { t, vx, vy, yaw_rate }",
        );
    }
    for (i, k) in run.command.iter().enumerate() {
        let kp = rp.join("command").join(i);
        c.finite(kp.join("t"), k.t);
        c.finite(kp.join("vx"), k.vx);
        c.finite(kp.join("vy"), k.vy);
        c.finite(kp.join("yaw_rate"), k.yaw_rate);
        if i > 0 && k.t < run.command[i - 1].t {
            c.value(
                kp.join("t"),
                format!(
                    "t = {} is before the previous knot's {}",
                    k.t,
                    run.command[i - 1].t
                ),
                "knot times in non-decreasing order",
            );
        }
    }
}

fn check_controller(ctrl: &ControllerConfig, model: &RobotConfig, c: &mut Checker) {
    if let Some(osc) = &ctrl.osc {
        let p = kp!["controller", "osc"];
        c.positive(p.join("rate"), osc.rate);
        if let Some(w) = osc.w_lambda {
            c.non_negative(p.join("w_lambda"), w);
        }
        if let Some(w) = osc.w_soft_constraint {
            c.non_negative(p.join("w_soft_constraint"), w);
        }
        let names: Vec<&str> = model.contacts.iter().map(|x| x.name.as_str()).collect();
        for (i, name) in osc.contacts.iter().enumerate() {
            c.known_name(
                p.join("contacts").join(i),
                At::Value,
                name,
                names.iter().copied(),
                (
                    "contact point",
                    &format!("a [[contacts]] name of robot `{}`", model.name),
                ),
            );
        }
        if !["hold", "gait", "jump", "run", "tray"].contains(&osc.reference.as_str()) {
            c.value(
                p.join("reference"),
                format!("unknown reference `{}`", osc.reference),
                "\"hold\", \"gait\", \"jump\", \"run\" or \"tray\"",
            );
        }
        if osc.reference == "run" {
            check_run(osc.run.as_ref(), &p, c);
        }
        if osc.reference == "tray" {
            check_tray(osc.tray.as_ref(), &p, c);
        }
        if !["hold", "run", "tray"].contains(&osc.reference.as_str()) && osc.trajectory.is_none() {
            c.value(
                p.join("reference"),
                format!(
                    "reference = \"{}\" needs a `trajectory` file",
                    osc.reference
                ),
                "trajectory = \"trajectories/<name>.json\"",
            );
        }
        if let Some(w) = osc.impact_window {
            c.non_negative(p.join("impact_window"), w);
        }
        if let Some(t) = osc.impact_tau {
            c.positive(p.join("impact_tau"), t);
        }
        c.finite(p.join("landing_offset"), osc.landing_offset);
        c.non_negative(p.join("flight_preview"), osc.flight_preview);
        for name in osc.relative_to.keys() {
            c.known_name(
                p.join("relative_to").join(name.as_str()),
                At::Key,
                name,
                osc.objectives.iter().map(String::as_str),
                ("objective", "a name of [controller.osc].objectives"),
            );
        }
        for (state, sc) in &osc.states {
            let sp = p.join("states").join(state.as_str());
            for (i, o) in sc.objectives.iter().enumerate() {
                c.known_name(
                    sp.join("objectives").join(i),
                    At::Value,
                    o,
                    osc.objectives.iter().map(String::as_str),
                    ("objective", "a name of [controller.osc].objectives"),
                );
            }
            for (i, o) in sc.contacts.iter().enumerate() {
                c.known_name(
                    sp.join("contacts").join(i),
                    At::Value,
                    o,
                    osc.contacts.iter().map(String::as_str),
                    ("contact", "a name of [controller.osc].contacts"),
                );
            }
        }
        if !["controller", "robot"].contains(&osc.output_model.as_str()) {
            c.value(
                p.join("output_model"),
                format!("unknown output model `{}`", osc.output_model),
                "\"controller\" or \"robot\"",
            );
        }
        if !["invariant", "default", "no_derivative"].contains(&osc.impact_mode.as_str()) {
            c.value(
                p.join("impact_mode"),
                format!("unknown impact mode `{}`", osc.impact_mode),
                "\"invariant\", \"default\" or \"no_derivative\"",
            );
        }
    }
    if ctrl.kind == ControllerKind::Osc && ctrl.osc.is_none() {
        c.value(
            kp!["controller", "kind"],
            "kind = \"osc\" but there is no [controller.osc] section",
            "[controller.osc] with objectives and contacts",
        );
    }
    let Some(pd) = &ctrl.joint_pd else { return };
    let p = kp!["controller", "joint_pd"];
    let actuated = &model.names.actuated;
    let among = format!("an actuated joint of robot `{}`", model.name);
    let what = ("joint", among.as_str());
    for (key, gains) in [("kp", &pd.kp), ("kd", &pd.kd)] {
        match gains {
            PerJoint::All(x) => c.non_negative(p.join(key), *x),
            PerJoint::Each(m) => {
                for (joint, &x) in m {
                    let jp = p.join(key).join(joint);
                    if c.known_name(
                        jp.clone(),
                        At::Key,
                        joint,
                        actuated.iter().map(String::as_str),
                        what,
                    ) {
                        c.non_negative(jp, x);
                    }
                }
            }
        }
    }
    if let Some(pose) = &pd.pose {
        c.known_name(
            p.join("pose"),
            At::Value,
            pose,
            model.poses.keys().map(String::as_str),
            (
                "pose",
                &format!("a [poses.<name>] of robot file `{}`", model.name),
            ),
        );
    }
    for (joint, &x) in &pd.target {
        let jp = p.join("target").join(joint);
        if c.known_name(
            jp.clone(),
            At::Key,
            joint,
            actuated.iter().map(String::as_str),
            what,
        ) {
            c.finite(jp.clone(), x);
            within_limits(c, jp, joint, x, &model.names);
        }
    }
    if pd.pose.is_none() {
        let missing: Vec<&str> = actuated
            .iter()
            .filter(|j| pd.kp.get(j).is_some_and(|k| k != 0.0) && !pd.target.contains_key(*j))
            .map(String::as_str)
            .collect();
        if !missing.is_empty() {
            c.value(
                p.clone(),
                format!("no target angle for {}", missing.join(", ")),
                "a `pose` or a `target` entry for every joint with kp > 0",
            );
        }
    }
}
