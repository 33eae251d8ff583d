//! Robot files (`robots/<name>.toml`): the URDF a robot wraps plus what the URDF does not say:
//! base type, actuators, springs, loop closures, contact points, named frames and poses.
//!
//! Implements: the robot schema of issue #2 (section 2) with the model data of
//! `shared/reference/robots/FACTS.md`: actuator gear ratio ρ and rotor inertia I_rotor, whose
//! reflected inertia ρ² I_rotor is added to the mass-matrix diagonal (Diss. eq. 3.26-3.27,
//! Table 3.2); motor speed limits for the torque-speed curve (Diss. 3.4.3, motor speed =
//! ρ × joint velocity); actuator delay (Diss. 3.4.3); Cassie's leaf springs and four-bar loop
//! closures (Diss. ch. 4); contact points (Diss. 3.1.3).
//!
//! Units: SI (m, kg, s, rad, N m). Joints and frames are named as in the URDF; a "frame" is a URDF
//! link or a `[[frames]]` entry of this file.

use super::check::Checker;
use super::document::{kp, At, Document, KeyPath};
use super::error::ConfigError;
use super::urdf_names::{JointKind, UrdfNames};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Tolerance on |‖q‖ − 1| for quaternions written in config files.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// How the URDF root link is attached to the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaseKind {
    /// Six-DoF floating base (Diss. 3.1.1): q = [qw, qx, qy, qz, x, y, z] and
    /// v = [ωx, ωy, ωz, vx, vy, vz], both in the world frame.
    Floating,
    /// The root link is welded to the world (joints in the URDF may still move it).
    Fixed,
    /// Planar base added above the URDF root: q = [x, z, pitch] (translation along world x and z,
    /// rotation about world y), v = [vx, vz, ωy].
    Planar,
}

impl BaseKind {
    /// Names of the base position coordinates (`base_qw .. base_z` for a floating base).
    pub fn position_names(self) -> &'static [&'static str] {
        match self {
            BaseKind::Floating => &[
                "base_qw", "base_qx", "base_qy", "base_qz", "base_x", "base_y", "base_z",
            ],
            BaseKind::Fixed => &[],
            BaseKind::Planar => &["base_x", "base_z", "base_pitch"],
        }
    }

    /// Names of the base velocity coordinates (`base_wx .. base_vz` for a floating base).
    pub fn velocity_names(self) -> &'static [&'static str] {
        match self {
            BaseKind::Floating => &[
                "base_wx", "base_wy", "base_wz", "base_vx", "base_vy", "base_vz",
            ],
            BaseKind::Fixed => &[],
            BaseKind::Planar => &["base_vx", "base_vz", "base_wy"],
        }
    }
}

/// A motor driving one joint through a transmission.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuator {
    /// Actuator name (e.g. `hip_roll_left_motor`); inputs are ordered as the actuators are listed.
    pub name: String,
    /// The URDF joint it drives (revolute, continuous or prismatic).
    pub joint: String,
    /// Gear ratio ρ (motor speed / joint speed), > 0.
    pub gear_ratio: f64,
    /// Rotor inertia I_rotor on the motor side, kg m²; the reflected inertia is ρ² I_rotor
    /// (Diss. eq. 3.27). Give this or `reflected_inertia`, not both; neither means 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotor_inertia: Option<f64>,
    /// Reflected inertia ρ² I_rotor on the joint side, kg m² (Diss. Table 3.2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reflected_inertia: Option<f64>,
    /// Peak joint-side torque (or force for a prismatic joint), N m, > 0.
    pub u_max: f64,
    /// Lowest joint-side torque, N m; default `-u_max`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub u_min: Option<f64>,
    /// No-load motor speed of the torque-speed curve, rad/s on the **motor** side
    /// (Diss. 3.4.3: motor speed = ρ × joint velocity). None: no torque-speed limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub v_max: Option<f64>,
    /// Joint-side velocity limit, rad/s (e.g. the Panda's 2.175 rad/s). None: no limit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity_limit: Option<f64>,
    /// Constant delay between command and applied torque, s (Cassie: 0.006, Diss. 3.4.3).
    #[serde(default)]
    pub delay: f64,
}

impl Actuator {
    /// Reflected inertia added to the joint's mass-matrix diagonal, kg m² (Diss. eq. 3.26-3.27):
    /// ρ² I_rotor, or the given reflected inertia, or 0.
    pub fn reflected(&self) -> f64 {
        match (self.rotor_inertia, self.reflected_inertia) {
            (Some(rotor), _) => self.gear_ratio * self.gear_ratio * rotor,
            (None, Some(reflected)) => reflected,
            (None, None) => 0.0,
        }
    }

    /// Lowest joint-side torque, N m (`u_min`, default `-u_max`).
    pub fn torque_min(&self) -> f64 {
        self.u_min.unwrap_or(-self.u_max)
    }
}

/// A torsional (or linear) spring-damper on a joint: τ = −k (q − rest) − d q̇.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spring {
    /// The URDF joint (movable).
    pub joint: String,
    /// Stiffness k, N m/rad, >= 0.
    pub stiffness: f64,
    /// Viscous damping d, N m s/rad, >= 0. Replaces (is not added to) the URDF
    /// `<dynamics damping>` of this joint.
    #[serde(default)]
    pub damping: f64,
    /// Rest angle, rad.
    #[serde(default)]
    pub rest: f64,
}

/// A distance constraint |p_b − p_a| = length between points on two frames (Cassie's four-bar).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopClosure {
    /// Name (e.g. `achilles_left`).
    pub name: String,
    /// Frame of the first point.
    pub frame_a: String,
    /// First point in `frame_a`, m.
    pub point_a: [f64; 3],
    /// Frame of the second point.
    pub frame_b: String,
    /// Second point in `frame_b`, m.
    pub point_b: [f64; 3],
    /// Rod length, m, > 0.
    pub length: f64,
    /// Simulator spring stiffness along the rod, N/m (None: rigid constraint).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stiffness: Option<f64>,
    /// Simulator damping along the rod, N s/m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping: Option<f64>,
}

/// A contact point (a sphere of `radius` around `point`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Contact {
    /// Name (e.g. `toe_left_front`).
    pub name: String,
    /// Frame the point is fixed in.
    pub frame: String,
    /// Position in `frame`, m.
    pub point: [f64; 3],
    /// Sphere radius, m, >= 0.
    #[serde(default)]
    pub radius: f64,
}

/// A named frame fixed to a URDF link (e.g. the Panda's end effector).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NamedFrame {
    /// Name; must not be a URDF link name.
    pub name: String,
    /// The URDF link it is fixed to.
    pub parent: String,
    /// Origin in the parent link frame, m.
    pub xyz: [f64; 3],
    /// Orientation relative to the parent link, URDF roll-pitch-yaw, rad.
    #[serde(default)]
    pub rpy: [f64; 3],
}

/// The `[lcm]` table: channels, message types, rates and the name mapping of the robot's LCM
/// interface (issue #7; ecosystem.md §1.7), and its safety limits (`[lcm.safety]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LcmConfig {
    /// Channel of the robot's state.
    #[serde(default = "lcm_defaults::state_channel")]
    pub state_channel: String,
    /// Its message type (only `lcmt_robot_output`).
    #[serde(default = "lcm_defaults::state_type")]
    pub state_type: String,
    /// Channel of the torque commands.
    #[serde(default = "lcm_defaults::input_channel")]
    pub input_channel: String,
    /// Its message type (only `lcmt_robot_input`).
    #[serde(default = "lcm_defaults::input_type")]
    pub input_type: String,
    /// E-stop channel (`ctl.lcmt_supervisor_command`; any valid message trips safe mode).
    #[serde(default = "lcm_defaults::estop_channel")]
    pub estop_channel: String,
    /// Supervisor control channel (`ctl.lcmt_supervisor_command`, `command = "clear"`).
    #[serde(default = "lcm_defaults::control_channel")]
    pub control_channel: String,
    /// Channel of the controller's per-tick diagnostics (`lcmt_osc_output`, OSC controllers).
    #[serde(default = "lcm_defaults::diagnostics_channel")]
    pub diagnostics_channel: String,
    /// Channel of the tracked objects' poses (`lcmt_object_state`, one message per object,
    /// told apart by `object_name`): the `[[world.objects]]` a controller reads (the tray of
    /// the tray tasks), which the robot's own state does not carry.
    #[serde(default = "lcm_defaults::object_channel")]
    pub object_channel: String,
    /// Rate at which `serve-sim` publishes each object's state (Hz; the dissertation's
    /// motion capture gives the tray's pose at 10 Hz, 5.6.1).
    #[serde(default = "lcm_defaults::object_rate")]
    pub object_rate: f64,
    /// Rate at which `serve-sim` publishes the state (Hz); when it is above `1 / sim.dt`,
    /// serve-sim steps its simulator at `sim.dt / ceil(sim.dt × state_rate)` instead.
    #[serde(default = "lcm_defaults::state_rate")]
    pub state_rate: f64,
    /// Rate of the controller loop against the robot (Hz).
    #[serde(default = "lcm_defaults::control_rate")]
    pub control_rate: f64,
    /// Names in the messages that differ from the model's: message name -> coordinate name
    /// (`base_qw ..`, a joint, `<joint>dot`) or actuator name. Other names must match exactly.
    #[serde(default)]
    pub names: BTreeMap<String, String>,
    /// Safety supervisor limits.
    #[serde(default)]
    pub safety: SafetyConfig,
}

impl Default for LcmConfig {
    fn default() -> Self {
        Self {
            state_channel: lcm_defaults::state_channel(),
            state_type: lcm_defaults::state_type(),
            input_channel: lcm_defaults::input_channel(),
            input_type: lcm_defaults::input_type(),
            estop_channel: lcm_defaults::estop_channel(),
            control_channel: lcm_defaults::control_channel(),
            diagnostics_channel: lcm_defaults::diagnostics_channel(),
            object_channel: lcm_defaults::object_channel(),
            object_rate: lcm_defaults::object_rate(),
            state_rate: lcm_defaults::state_rate(),
            control_rate: lcm_defaults::control_rate(),
            names: BTreeMap::new(),
            safety: SafetyConfig::default(),
        }
    }
}

/// What the supervisor sends in safe mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SafeModeKind {
    /// Damping only: u = −damping × joint velocity.
    #[default]
    Damping,
    /// Zero torque.
    Zero,
}

/// The `[lcm.safety]` table (dairlib's input supervisor defaults).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyConfig {
    /// Joint-velocity limit, rad/s (dairlib: 20).
    #[serde(default = "lcm_defaults::max_joint_velocity")]
    pub max_joint_velocity: f64,
    /// Consecutive ticks over the limit that trip safe mode (dairlib: 10).
    #[serde(default = "lcm_defaults::velocity_trip_ticks")]
    pub velocity_trip_ticks: u32,
    /// Largest age of the state the controller acts on, s.
    #[serde(default = "lcm_defaults::timeout")]
    pub state_timeout: f64,
    /// Largest age of a torque command the robot (serve-sim) applies, s.
    #[serde(default = "lcm_defaults::timeout")]
    pub input_timeout: f64,
    /// Largest age of a tracked object's state the controller acts on, s (five frames of the
    /// 10 Hz motion capture).
    #[serde(default = "lcm_defaults::object_timeout")]
    pub object_timeout: f64,
    /// What safe mode sends.
    #[serde(default)]
    pub safe_mode: SafeModeKind,
    /// Damping of the safe mode, N m s/rad, one value for every actuator.
    #[serde(default = "lcm_defaults::damping")]
    pub damping: f64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            max_joint_velocity: lcm_defaults::max_joint_velocity(),
            velocity_trip_ticks: lcm_defaults::velocity_trip_ticks(),
            state_timeout: lcm_defaults::timeout(),
            input_timeout: lcm_defaults::timeout(),
            object_timeout: lcm_defaults::object_timeout(),
            safe_mode: SafeModeKind::Damping,
            damping: lcm_defaults::damping(),
        }
    }
}

mod lcm_defaults {
    pub fn state_channel() -> String {
        "ROBOT_STATE".into()
    }
    pub fn state_type() -> String {
        "lcmt_robot_output".into()
    }
    pub fn input_channel() -> String {
        "ROBOT_INPUT".into()
    }
    pub fn input_type() -> String {
        "lcmt_robot_input".into()
    }
    pub fn estop_channel() -> String {
        "CTL_ESTOP".into()
    }
    pub fn control_channel() -> String {
        "CTL_SUPERVISOR".into()
    }
    pub fn diagnostics_channel() -> String {
        "OSC_DEBUG".into()
    }
    pub fn object_channel() -> String {
        "OBJECT_STATE".into()
    }
    pub fn object_rate() -> f64 {
        10.0
    }
    pub fn object_timeout() -> f64 {
        0.5
    }
    pub fn state_rate() -> f64 {
        2000.0
    }
    pub fn control_rate() -> f64 {
        1000.0
    }
    pub fn max_joint_velocity() -> f64 {
        20.0
    }
    pub fn velocity_trip_ticks() -> u32 {
        10
    }
    pub fn timeout() -> f64 {
        0.02
    }
    pub fn damping() -> f64 {
        1.0
    }
}

/// A robot file, as written and, after loading, with resolved paths.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Robot name.
    pub name: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// The URDF, relative to this file as written; absolute after loading.
    pub urdf: PathBuf,
    /// How the URDF root is attached to the world.
    pub base: BaseKind,
    /// Actuators, in input order.
    #[serde(default)]
    pub actuators: Vec<Actuator>,
    /// Joint springs.
    #[serde(default)]
    pub springs: Vec<Spring>,
    /// Loop-closure distance constraints.
    #[serde(default)]
    pub loop_closures: Vec<LoopClosure>,
    /// Contact points.
    #[serde(default)]
    pub contacts: Vec<Contact>,
    /// Named frames of interest.
    #[serde(default)]
    pub frames: Vec<NamedFrame>,
    /// Named configurations: coordinate name (`base_qw .. base_z`, joint names) -> value.
    /// Coordinates not listed are 0 (the base quaternion defaults to identity).
    #[serde(default)]
    pub poses: BTreeMap<String, BTreeMap<String, f64>>,
    /// How the robot is reached over LCM (`ctl serve-sim`, `ctl run --endpoint`).
    #[serde(default)]
    pub lcm: LcmConfig,
    /// Absolute path of this file (set when loaded).
    #[serde(skip)]
    pub source: PathBuf,
    /// Text of the URDF (set when loaded).
    #[serde(skip)]
    pub urdf_text: String,
    /// Coordinate names (set when loaded).
    #[serde(skip)]
    pub(crate) names: CoordinateNames,
}

/// Position and velocity coordinate names and actuated joints of a loaded robot.
#[derive(Debug, Clone, Default)]
pub(crate) struct CoordinateNames {
    pub(crate) positions: Vec<String>,
    pub(crate) velocities: Vec<String>,
    pub(crate) actuated: Vec<String>,
    /// URDF position limits of the joints that have them.
    pub(crate) limits: BTreeMap<String, (f64, f64)>,
}

impl RobotConfig {
    /// Names of the generalized position coordinates: base coordinates, then the movable URDF
    /// joints in file order (the model may order them differently; map by name).
    pub fn position_names(&self) -> &[String] {
        &self.names.positions
    }

    /// Names of the generalized velocity coordinates (`base_wx ..`, `<joint>dot`).
    pub fn velocity_names(&self) -> &[String] {
        &self.names.velocities
    }

    /// A named pose with the defaults filled in: every position coordinate gets a value
    /// (listed value, identity quaternion for the base, else 0) and the quaternion is normalised.
    pub fn pose(&self, name: &str) -> Option<BTreeMap<String, f64>> {
        let listed = self.poses.get(name)?;
        Some(self.complete_configuration(listed))
    }

    /// Fills every position coordinate from `listed` (identity quaternion, else 0 by default)
    /// and normalises the base quaternion.
    pub fn complete_configuration(&self, listed: &BTreeMap<String, f64>) -> BTreeMap<String, f64> {
        let mut q: BTreeMap<String, f64> = self
            .names
            .positions
            .iter()
            .map(|n| (n.clone(), if n == "base_qw" { 1.0 } else { 0.0 }))
            .collect();
        let quat = ["base_qw", "base_qx", "base_qy", "base_qz"];
        if quat.iter().any(|k| listed.contains_key(*k)) {
            for k in quat {
                if let Some(v) = q.get_mut(k) {
                    *v = 0.0;
                }
            }
        }
        for (k, v) in listed {
            q.insert(k.clone(), *v);
        }
        if self.base == BaseKind::Floating {
            let norm = quat
                .iter()
                .map(|k| q.get(*k).copied().unwrap_or(0.0).powi(2))
                .sum::<f64>()
                .sqrt();
            if norm > 0.0 {
                for k in quat {
                    if let Some(v) = q.get_mut(k) {
                        *v /= norm;
                    }
                }
            }
        }
        q
    }
}

/// Loads and checks a robot document. Returns the robot (with resolved paths) if there are no
/// problems, and the located problems.
pub(crate) fn check(doc: &Document) -> (Option<RobotConfig>, Vec<ConfigError>) {
    let decoded = doc.decode::<RobotConfig>();
    let mut issues = decoded.issues;
    let mut resolved = None;
    if let Some(mut robot) = decoded.value {
        let mut c = Checker::new(decoded.poisoned);
        let urdf = read_urdf(doc, &robot.urdf, &mut c);
        check_fields(&robot, urdf.as_ref().map(|(_, _, n)| n), &mut c);
        issues.extend(c.into_issues());
        if let (true, Some((path, text, names))) = (issues.is_empty(), urdf) {
            robot.source = absolute(&doc.file);
            robot.urdf = path;
            robot.urdf_text = text;
            robot.names = coordinate_names(&robot, &names);
            resolved = Some(robot);
        }
    }
    (resolved, issues.iter().map(|i| doc.locate(i)).collect())
}

/// Resolves, reads and parses the URDF; records a problem at `urdf` if that fails.
fn read_urdf(doc: &Document, rel: &Path, c: &mut Checker) -> Option<(PathBuf, String, UrdfNames)> {
    let path = doc.dir.join(rel);
    let shown = rel.display();
    if rel.as_os_str().is_empty() {
        c.value(
            kp!["urdf"],
            "empty URDF path",
            "a path relative to this file",
        );
        return None;
    }
    if !path.is_file() {
        c.value(
            kp!["urdf"],
            format!("URDF file `{shown}` not found"),
            format!(
                "a file relative to this file's folder ({})",
                doc.dir.display()
            ),
        );
        return None;
    }
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) => {
            c.value(
                kp!["urdf"],
                format!("cannot read URDF `{shown}`: {e}"),
                "a readable URDF text file",
            );
            return None;
        }
    };
    match UrdfNames::parse(&text) {
        Ok(names) => Some((absolute(&path), text, names)),
        Err(e) => {
            c.value(
                kp!["urdf"],
                format!("cannot parse URDF `{shown}`: {e}"),
                "a valid URDF",
            );
            None
        }
    }
}

/// Absolute form of `path` (canonical if it exists).
pub(crate) fn absolute(path: &Path) -> PathBuf {
    std::fs::canonicalize(path)
        .or_else(|_| std::path::absolute(path))
        .unwrap_or_else(|_| path.to_path_buf())
}

fn coordinate_names(robot: &RobotConfig, urdf: &UrdfNames) -> CoordinateNames {
    let base = robot.base;
    let joints: Vec<&str> = urdf.movable_joints().collect();
    CoordinateNames {
        positions: base
            .position_names()
            .iter()
            .map(|s| (*s).to_owned())
            .chain(joints.iter().map(|j| (*j).to_owned()))
            .collect(),
        velocities: base
            .velocity_names()
            .iter()
            .map(|s| (*s).to_owned())
            .chain(joints.iter().map(|j| format!("{j}dot")))
            .collect(),
        actuated: robot.actuators.iter().map(|a| a.joint.clone()).collect(),
        limits: urdf.limits.clone(),
    }
}

/// Checks a movable joint name at `path`.
fn movable_joint(c: &mut Checker, path: KeyPath, name: &str, urdf: &UrdfNames) {
    match urdf.joint(name) {
        Some(JointKind::Movable) => {}
        Some(JointKind::Fixed) => c.value(
            path,
            format!("joint `{name}` is fixed in the URDF"),
            "a revolute, continuous or prismatic joint",
        ),
        Some(JointKind::Unsupported(t)) => c.value(
            path,
            format!("joint `{name}` has URDF type {t}, which ctl does not model"),
            "a revolute, continuous or prismatic joint",
        ),
        None => {
            c.known_name(
                path,
                At::Value,
                name,
                urdf.movable_joints(),
                ("joint", "a movable joint of the URDF"),
            );
        }
    }
}

fn check_fields(r: &RobotConfig, urdf: Option<&UrdfNames>, c: &mut Checker) {
    if r.name.trim().is_empty() {
        c.value(kp!["name"], "empty robot name", "a name");
    }

    // URDF joints ctl cannot model.
    if let Some(u) = urdf {
        for (name, kind) in &u.joints {
            if let JointKind::Unsupported(t) = kind {
                c.value(
                    kp!["urdf"],
                    format!("URDF joint `{name}` has type {t}, which ctl does not model"),
                    "fixed, revolute, continuous or prismatic joints (use `base` for the root)",
                );
            }
        }
    }

    // Frames: URDF links plus the named frames of this file.
    for (i, f) in r.frames.iter().enumerate() {
        let p = kp!["frames", i];
        if let Some(u) = urdf {
            if u.links.contains(&f.name) {
                c.value(
                    p.join("name"),
                    format!("frame name `{}` is already a URDF link", f.name),
                    "a name that is not a link name",
                );
            }
            c.known_name(
                p.join("parent"),
                At::Value,
                &f.parent,
                u.link_names(),
                ("link", "a link of the URDF"),
            );
        }
        c.all_finite(&p.join("xyz"), &f.xyz);
        c.all_finite(&p.join("rpy"), &f.rpy);
    }
    c.unique(
        &kp!["frames"],
        "name",
        r.frames.iter().map(|f| f.name.as_str()),
        "frame",
    );
    let named: Vec<&str> = r.frames.iter().map(|f| f.name.as_str()).collect();
    let frame_check = |c: &mut Checker, path: KeyPath, name: &str| {
        if let Some(u) = urdf {
            c.known_name(
                path,
                At::Value,
                name,
                u.link_names().chain(named.iter().copied()),
                ("frame", "a URDF link or a [[frames]] name"),
            );
        }
    };

    // Actuators (Diss. 3.4.2-3.4.3).
    for (i, a) in r.actuators.iter().enumerate() {
        let p = kp!["actuators", i];
        if let Some(u) = urdf {
            movable_joint(c, p.join("joint"), &a.joint, u);
        }
        c.positive(p.join("gear_ratio"), a.gear_ratio);
        if let Some(v) = a.rotor_inertia {
            c.non_negative(p.join("rotor_inertia"), v);
        }
        if let Some(v) = a.reflected_inertia {
            c.non_negative(p.join("reflected_inertia"), v);
            if a.rotor_inertia.is_some() {
                c.value(
                    p.join("reflected_inertia"),
                    "both rotor_inertia and reflected_inertia are given",
                    "one of them (reflected = gear_ratio² × rotor_inertia)",
                );
            }
        }
        c.positive(p.join("u_max"), a.u_max);
        if let Some(u_min) = a.u_min {
            c.finite(p.join("u_min"), u_min);
            if u_min > a.u_max {
                c.value(
                    p.join("u_min"),
                    format!("u_min = {u_min} is above u_max = {}", a.u_max),
                    "u_min <= u_max",
                );
            }
        }
        if let Some(v) = a.v_max {
            c.positive(p.join("v_max"), v);
        }
        if let Some(v) = a.velocity_limit {
            c.positive(p.join("velocity_limit"), v);
        }
        c.non_negative(p.join("delay"), a.delay);
    }
    c.unique(
        &kp!["actuators"],
        "name",
        r.actuators.iter().map(|a| a.name.as_str()),
        "actuator",
    );
    c.unique(
        &kp!["actuators"],
        "joint",
        r.actuators.iter().map(|a| a.joint.as_str()),
        "actuated joint",
    );

    // Springs.
    for (i, s) in r.springs.iter().enumerate() {
        let p = kp!["springs", i];
        if let Some(u) = urdf {
            movable_joint(c, p.join("joint"), &s.joint, u);
        }
        c.non_negative(p.join("stiffness"), s.stiffness);
        c.non_negative(p.join("damping"), s.damping);
        c.finite(p.join("rest"), s.rest);
    }
    c.unique(
        &kp!["springs"],
        "joint",
        r.springs.iter().map(|s| s.joint.as_str()),
        "spring joint",
    );

    // Loop closures.
    for (i, l) in r.loop_closures.iter().enumerate() {
        let p = kp!["loop_closures", i];
        frame_check(c, p.join("frame_a"), &l.frame_a);
        frame_check(c, p.join("frame_b"), &l.frame_b);
        c.all_finite(&p.join("point_a"), &l.point_a);
        c.all_finite(&p.join("point_b"), &l.point_b);
        c.positive(p.join("length"), l.length);
        if let Some(v) = l.stiffness {
            c.positive(p.join("stiffness"), v);
        }
        if let Some(v) = l.damping {
            c.non_negative(p.join("damping"), v);
        }
    }
    c.unique(
        &kp!["loop_closures"],
        "name",
        r.loop_closures.iter().map(|l| l.name.as_str()),
        "loop closure",
    );

    // Contacts.
    for (i, k) in r.contacts.iter().enumerate() {
        let p = kp!["contacts", i];
        frame_check(c, p.join("frame"), &k.frame);
        c.all_finite(&p.join("point"), &k.point);
        c.non_negative(p.join("radius"), k.radius);
    }
    c.unique(
        &kp!["contacts"],
        "name",
        r.contacts.iter().map(|k| k.name.as_str()),
        "contact",
    );

    check_lcm(r, urdf, c);

    // Poses: coordinate names and normalised quaternions (not with a placeholder base kind).
    if let (Some(u), false) = (urdf, c.is_poisoned(&kp!["base"])) {
        let names = coordinate_names(r, u);
        for (pose, coords) in &r.poses {
            check_configuration(
                c,
                &kp!["poses", pose],
                coords,
                &names,
                r.base,
                (
                    "coordinate",
                    "a position coordinate of the robot (base_qw .. base_z or a movable joint)",
                ),
            );
        }
    }
}

/// Checks a {coordinate = value} table at `path`: names among the robot's position coordinates,
/// finite values within the URDF joint limits and, for a floating base, a unit quaternion
/// (missing components count as 0, all missing = identity).
pub(crate) fn check_configuration(
    c: &mut Checker,
    path: &KeyPath,
    coords: &BTreeMap<String, f64>,
    names: &CoordinateNames,
    base: BaseKind,
    what: (&str, &str),
) {
    for (name, &v) in coords {
        let p = path.join(name);
        if c.known_name(
            p.clone(),
            At::Key,
            name,
            names.positions.iter().map(String::as_str),
            what,
        ) {
            c.finite(p.clone(), v);
            within_limits(c, p, name, v, names);
        }
    }
    check_quaternion(c, path, coords, base);
}

/// Requires joint value `v` to be within the URDF limits of `joint` (if it has any).
pub(crate) fn within_limits(
    c: &mut Checker,
    path: KeyPath,
    joint: &str,
    v: f64,
    names: &CoordinateNames,
) {
    if let Some(&(lo, hi)) = names.limits.get(joint) {
        let tol = 1e-9 * (1.0 + lo.abs().max(hi.abs()));
        if v < lo - tol || v > hi + tol {
            c.value(
                path,
                format!("{joint} = {v} is outside the URDF joint limits [{lo}, {hi}]"),
                "a value within the joint limits",
            );
        }
    }
}

/// Requires a unit base quaternion in `coords` if any component is listed.
pub(crate) fn check_quaternion(
    c: &mut Checker,
    path: &KeyPath,
    coords: &BTreeMap<String, f64>,
    base: BaseKind,
) {
    let quat = ["base_qw", "base_qx", "base_qy", "base_qz"];
    if base != BaseKind::Floating || !quat.iter().any(|k| coords.contains_key(*k)) {
        return;
    }
    let values: Vec<f64> = quat
        .iter()
        .map(|k| coords.get(*k).copied().unwrap_or(0.0))
        .collect();
    let norm = values.iter().map(|v| v * v).sum::<f64>().sqrt();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        let at = quat
            .iter()
            .find(|k| coords.contains_key(**k))
            .map_or_else(|| path.clone(), |k| path.join(*k));
        c.value(
            at,
            format!(
                "base quaternion [qw, qx, qy, qz] = [{}, {}, {}, {}] has norm {norm:.6}",
                values[0], values[1], values[2], values[3]
            ),
            format!("a unit quaternion (|norm - 1| <= {QUATERNION_NORM_TOLERANCE})"),
        );
    }
}

/// Checks the `[lcm]` table: channel names LCM can carry, supported message types, positive
/// rates and limits, and names mapped to existing coordinates or actuators.
fn check_lcm(r: &RobotConfig, urdf: Option<&UrdfNames>, c: &mut Checker) {
    let l = &r.lcm;
    for (key, ch) in [
        ("state_channel", &l.state_channel),
        ("input_channel", &l.input_channel),
        ("estop_channel", &l.estop_channel),
        ("control_channel", &l.control_channel),
        ("diagnostics_channel", &l.diagnostics_channel),
        ("object_channel", &l.object_channel),
    ] {
        if ch.is_empty() || ch.len() > 63 || ch.contains('\0') {
            c.value(
                kp!["lcm", key],
                format!("channel `{ch}` cannot be sent over LCM"),
                "1 to 63 bytes, no NUL",
            );
        }
    }
    for (key, ty, want) in [
        ("state_type", &l.state_type, "lcmt_robot_output"),
        ("input_type", &l.input_type, "lcmt_robot_input"),
    ] {
        if ty != want && *ty != format!("dairlib.{want}") {
            c.value(
                kp!["lcm", key],
                format!("unsupported message type `{ty}`"),
                want,
            );
        }
    }
    c.positive(kp!["lcm", "state_rate"], l.state_rate);
    c.positive(kp!["lcm", "control_rate"], l.control_rate);
    c.positive(kp!["lcm", "object_rate"], l.object_rate);
    let s = &l.safety;
    c.positive(
        kp!["lcm", "safety", "max_joint_velocity"],
        s.max_joint_velocity,
    );
    c.positive(kp!["lcm", "safety", "state_timeout"], s.state_timeout);
    c.positive(kp!["lcm", "safety", "input_timeout"], s.input_timeout);
    c.positive(kp!["lcm", "safety", "object_timeout"], s.object_timeout);
    c.non_negative(kp!["lcm", "safety", "damping"], s.damping);
    if s.velocity_trip_ticks == 0 {
        c.value(
            kp!["lcm", "safety", "velocity_trip_ticks"],
            "0 ticks",
            "at least 1",
        );
    }
    if let (Some(u), false) = (urdf, c.is_poisoned(&kp!["base"])) {
        let names = coordinate_names(r, u);
        let known: Vec<&str> = names
            .positions
            .iter()
            .chain(&names.velocities)
            .map(String::as_str)
            .chain(r.actuators.iter().map(|a| a.name.as_str()))
            .collect();
        for (from, target) in &l.names {
            c.known_name(
                kp!["lcm", "names", from.as_str()],
                At::Value,
                target,
                known.iter().copied(),
                (
                    "coordinate or actuator",
                    "a position or velocity coordinate or an actuator name",
                ),
            );
        }
    }
}
