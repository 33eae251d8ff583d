//! Task files (`tasks/<name>.toml`): which robot (and controller model and gains), how long,
//! simulator settings, the world, the initial state and the controller.
//!
//! Implements: the task schema of issue #2 (section 2). Later issues add pipeline sections
//! (FSM, references, OSC, C3) as new `[controller]` kinds. Simulator time step default 1 ms
//! (Diss. 3.4.1). Paths are relative to the task file, or to the current folder when given
//! with `--set`. The resolved task serializes back to TOML ([`LoadedTask::resolved_toml`]) so a
//! run can be reproduced.

use super::check::Checker;
use super::document::{kp, At, Document};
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
}

fn default_dt() -> f64 {
    0.001
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            dt: default_dt(),
            seed: 0,
        }
    }
}

/// The world: a ground plane z = 0 and boxes.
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
    /// References: `"hold"` holds every objective's output at its value in the initial state.
    #[serde(default = "default_reference")]
    pub reference: String,
    /// Override of the gains file's `W_λ` (contact-force regularisation), >= 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub w_lambda: Option<f64>,
    /// Override of the gains file's soft no-slip weight, >= 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub w_soft_constraint: Option<f64>,
}

fn default_rate() -> f64 {
    1000.0
}

fn default_reference() -> String {
    "hold".into()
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
        let robot = reference(
            &mut c,
            "robot",
            loader.robot(&resolve(doc, "robot", &task.robot)),
        );
        let controller_robot = task.controller_robot.as_ref().map(|rel| {
            reference(
                &mut c,
                "controller_robot",
                loader.robot(&resolve(doc, "controller_robot", rel)),
            )
        });
        let gains = task
            .gains
            .as_ref()
            .map(|rel| reference(&mut c, "gains", loader.gains(&resolve(doc, "gains", rel))));

        if let Some(robot) = &robot {
            check_initial(&task.initial, robot, &mut c);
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
fn reference<T>(c: &mut Checker, key: &str, r: Result<T, (String, String)>) -> Option<T> {
    match r {
        Ok(v) => Some(v),
        Err((msg, expected)) => {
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
        if let Some(mu) = b.mu {
            c.positive(p.join("mu"), mu);
        }
    }
    if t.controller.kind == ControllerKind::JointPd && t.controller.joint_pd.is_none() {
        c.value(
            kp!["controller", "kind"],
            "kind = \"joint_pd\" but there is no [controller.joint_pd] section",
            "[controller.joint_pd] with kp, kd and a pose or target",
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
    // The quaternion the pose and `q` give together must be a unit quaternion.
    if init.pose.is_some() {
        check_quaternion(c, &p.join("q"), &merged_initial(init, robot), robot.base);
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
        if osc.reference != "hold" {
            c.value(
                p.join("reference"),
                format!("unknown reference `{}`", osc.reference),
                "\"hold\"",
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
