//! `ctl run`: drive a task's controller against the simulator on one simulated clock and write
//! the run folder `runs/<task>-<UTC timestamp>/` with `run.mcap`, `summary.json` and the fully
//! resolved config (`resolved.toml`, plus the robot files it used), so a run can be reproduced
//! from its folder alone.

use super::{build_sim_model, build_world, controller, initial_state, TaskError};
use crate::config::LoadedTask;
use crate::model::constraints::BodyPoint;
use crate::model::JointKind;
use crate::plant::Plant;
use crate::sim::Simulator;
use nalgebra::{UnitQuaternion, Vector3};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Options of one run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Override of the task's duration (s).
    pub duration: Option<f64>,
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Ending {
    /// Ran for the whole duration.
    Completed,
    /// Stopped by the user (Ctrl-C); the log is complete up to that time.
    Interrupted,
    /// The state became non-finite.
    Fault,
}

/// What happened in a run (`summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Task name.
    pub task: String,
    /// How it ended.
    pub ending: Ending,
    /// Simulated time reached (s).
    pub duration: f64,
    /// Simulation steps.
    pub steps: u64,
    /// Time step (s).
    pub dt: f64,
    /// Wall-clock time of the simulation loop (s).
    pub wall_time: f64,
    /// Simulated seconds per wall-clock second.
    pub real_time_factor: f64,
    /// Mean wall time per simulation step (µs), controller and logging included.
    pub step_time_us: f64,
    /// Largest penetration of any contact (m).
    pub max_penetration: f64,
    /// Largest loop-closure error |φ| (m).
    pub max_loop_closure_error: f64,
    /// Largest horizontal distance a contact point slid while in contact (m).
    pub max_contact_slip: f64,
    /// Lowest height of the floating base (m), if the robot has one.
    pub min_base_height: Option<f64>,
    /// Largest tilt of the floating base from upright (deg), if any.
    pub max_base_tilt_deg: Option<f64>,
    /// Final position of the floating base (m), if any.
    pub final_base_position: Option<[f64; 3]>,
    /// Steps whose contact solve did not converge.
    pub nonconverged_steps: u64,
    /// Mean and largest Newton iterations per step.
    pub newton_iterations_mean: f64,
    /// Largest Newton iterations in a step.
    pub newton_iterations_max: usize,
    /// Per `[[world.objects]]` entry, in order: how far it moved and tilted.
    pub objects: Vec<ObjectSummary>,
    /// Faults, in order of occurrence.
    pub faults: Vec<String>,
    /// The run folder, if files were written.
    pub run_dir: Option<String>,
    /// Why the folder's `run.mcap` is missing or incomplete (a full disk, say): the first error
    /// of the log, with the simulated time logging stopped at. None when the log is whole, or
    /// when none was asked for.
    pub log_error: Option<String>,
    /// Per actuator whose command the torque-speed curve (Diss. 3.4.3) cut by more than 1 %:
    /// its name and the simulated time it was cut (s), longest first. Empty without the curve.
    pub torque_speed_limited: Vec<(String, f64)>,
    /// Per actuator with a `velocity_limit` in the robot file (the Panda's), in robot order: its
    /// joint's fastest speed and when it first exceeded the limit. The simulator does not
    /// enforce the limit; a real arm faults there (the endpoint's supervisor trips on it).
    pub joint_velocity_limits: Vec<VelocityLimitSummary>,
    /// The largest max_speed / limit over `joint_velocity_limits` (over 1: a limit was
    /// exceeded); None without velocity limits. A scalar for `ctl sweep` metrics.
    pub max_velocity_limit_ratio: Option<f64>,
    /// What the controller measured (tracking errors, solver statistics).
    pub controller: Option<serde_json::Value>,
    /// The longest phase with no robot contact point touching anything (jumps), if any.
    pub flight: Option<FlightSummary>,
    /// The task's `[success]` criteria, evaluated over the run (absent without `[success]`).
    pub success: Option<SuccessSummary>,
}

/// One actuator's joint speed against its robot-file `velocity_limit`.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct VelocityLimitSummary {
    /// Actuator name.
    pub actuator: String,
    /// The limit, rad/s (or m/s).
    pub limit: f64,
    /// Largest |joint velocity| over the run.
    pub max_speed: f64,
    /// First simulated time the speed exceeded the limit (s), if it did.
    pub first_exceeded_at: Option<f64>,
}

/// The longest flight phase of a run: all robot contact points free for at least 20 ms.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct FlightSummary {
    /// Last step with contact before the flight (s).
    pub liftoff: f64,
    /// First step with contact after it (s); `None` if the run ended in the air.
    pub touchdown: Option<f64>,
}

/// The outcome of the `[success]` criteria.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SuccessSummary {
    /// All criteria held and the run completed.
    pub ok: bool,
    /// Lowest height of the floating base above the lowest foot point while checked (m).
    pub min_base_height_above_feet: f64,
    /// Largest excursion past any joint position limit (rad or m).
    pub max_limit_overshoot: f64,
    /// Largest tilt of the floating base while checked (deg).
    pub max_tilt_deg: f64,
    /// Horizontal speed of the floating base at the end (m/s).
    pub final_speed: f64,
    /// The joint of that excursion.
    pub worst_limit_joint: Option<String>,
    /// Contact points other than the feet that carried force, with the first time.
    pub non_foot_contacts: Vec<(String, f64)>,
    /// Why it failed, in words (empty when `ok`).
    pub reasons: Vec<String>,
}

/// Tracks flight phases from the contact reports (a normal force above 1 N counts as contact).
#[derive(Debug, Default)]
struct FlightTracker {
    last_contact: Option<f64>,
    in_air_since: Option<f64>,
    best: Option<FlightSummary>,
}

impl FlightTracker {
    fn step(&mut self, sim: &Simulator, npoints: usize) {
        let t = sim.time();
        let touching = sim
            .contacts()
            .iter()
            .any(|c| c.source < npoints && c.force.dot(&c.normal) > 1.0);
        if touching {
            if let (Some(lo), Some(_)) = (self.last_contact, self.in_air_since) {
                let better = self
                    .best
                    .is_none_or(|b| b.touchdown.is_some_and(|td| t - lo > td - b.liftoff));
                if t - lo >= 0.02 && better {
                    self.best = Some(FlightSummary {
                        liftoff: lo,
                        touchdown: Some(t),
                    });
                }
            }
            self.last_contact = Some(t);
            self.in_air_since = None;
        } else if self.in_air_since.is_none() {
            self.in_air_since = Some(t);
        }
    }

    fn report(&self) -> Option<FlightSummary> {
        match (self.best, self.last_contact, self.in_air_since) {
            // Ended in the air after a long enough flight with no earlier one.
            (None, Some(lo), Some(a)) if a - lo >= 0.0 => Some(FlightSummary {
                liftoff: lo,
                touchdown: None,
            }),
            (b, _, _) => b,
        }
    }
}

/// Evaluates a task's `[success]` criteria step by step.
#[derive(Debug)]
struct SuccessCheck {
    from: f64,
    min_height: f64,
    max_overshoot: f64,
    max_tilt: f64,
    max_speed: f64,
    tilt: f64,
    speed: f64,
    /// Robot contact point index -> is a foot.
    is_foot: Vec<bool>,
    names: Vec<String>,
    lowest: f64,
    overshoot: f64,
    worst_joint: Option<String>,
    non_foot: Vec<(String, f64)>,
}

impl SuccessCheck {
    fn new(
        c: &crate::config::SuccessConfig,
        robot: &crate::config::RobotConfig,
    ) -> Result<Self, TaskError> {
        let names: Vec<String> = robot.contacts.iter().map(|c| c.name.clone()).collect();
        for f in &c.feet {
            if !names.contains(f) {
                return Err(TaskError::Setup(format!("success.feet: no contact `{f}`")));
            }
        }
        Ok(Self {
            from: c.from,
            min_height: c.min_base_height,
            max_overshoot: c.max_limit_overshoot,
            max_tilt: c.max_tilt_deg,
            max_speed: c.max_final_speed,
            tilt: 0.0,
            speed: 0.0,
            is_foot: names.iter().map(|n| c.feet.contains(n)).collect(),
            names,
            lowest: f64::INFINITY,
            overshoot: 0.0,
            worst_joint: None,
            non_foot: Vec::new(),
        })
    }

    fn step(&mut self, sim: &Simulator, floating: Option<usize>, npoints: usize) {
        let t = sim.time();
        if t < self.from - 1e-12 {
            return;
        }
        for c in sim.contacts() {
            if c.source < npoints
                && !self.is_foot[c.source]
                && c.force.dot(&c.normal) > 1.0
                && !self
                    .non_foot
                    .iter()
                    .any(|(n, _)| *n == self.names[c.source])
            {
                self.non_foot.push((self.names[c.source].clone(), t));
            }
        }
        let w = sim.world();
        if let Some(b) = floating {
            let (iq, iv) = (w.model.bodies[b].q_idx, w.model.bodies[b].v_idx);
            let q = sim.q();
            let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                q[iq],
                q[iq + 1],
                q[iq + 2],
                q[iq + 3],
            ));
            let up = (rot * Vector3::z()).z.clamp(-1.0, 1.0);
            self.tilt = self.tilt.max(up.acos().to_degrees());
            let v = sim.v();
            self.speed = v[iv + 3].hypot(v[iv + 4]);
            let z = q[iq + 6];
            let feet = w.points[..npoints]
                .iter()
                .zip(&self.is_foot)
                .filter(|(_, f)| **f)
                .map(|(p, _)| p.point.position(sim.data()).z)
                .fold(f64::INFINITY, f64::min);
            if feet.is_finite() {
                self.lowest = self.lowest.min(z - feet);
            }
        }
        let m = &w.model;
        for (k, lim) in m.limits.iter().enumerate() {
            let b = &m.bodies[m.v_body[k]];
            if b.joint == JointKind::Floating {
                continue;
            }
            let q = sim.q()[b.q_idx];
            let over = (lim.lower - q).max(q - lim.upper);
            if over > self.overshoot {
                self.overshoot = over;
                self.worst_joint = Some(m.v_names[k].trim_end_matches("dot").to_string());
            }
        }
    }

    fn report(self, ending: Ending) -> SuccessSummary {
        let mut reasons = Vec::new();
        if ending != Ending::Completed {
            reasons.push(format!("the run did not complete ({ending:?})"));
        }
        if self.lowest < self.min_height {
            reasons.push(format!(
                "the base came down to {:.3} m above the feet (min {:.3} m)",
                self.lowest, self.min_height
            ));
        }
        if self.overshoot > self.max_overshoot {
            reasons.push(format!(
                "a joint went {:.4} past its limit (max {:.4})",
                self.overshoot, self.max_overshoot
            ));
        }
        if self.tilt > self.max_tilt {
            reasons.push(format!(
                "the base tilted {:.1} deg (max {:.1})",
                self.tilt, self.max_tilt
            ));
        }
        if self.speed > self.max_speed {
            reasons.push(format!(
                "the base still moved at {:.2} m/s at the end (max {:.2})",
                self.speed, self.max_speed
            ));
        }
        for (n, t) in &self.non_foot {
            reasons.push(format!("`{n}` touched the world at t = {t:.3} s"));
        }
        SuccessSummary {
            ok: reasons.is_empty(),
            min_base_height_above_feet: self.lowest,
            max_limit_overshoot: self.overshoot,
            max_tilt_deg: self.tilt,
            final_speed: self.speed,
            worst_limit_joint: self.worst_joint,
            non_foot_contacts: self.non_foot,
            reasons,
        }
    }
}

/// The task's `[initial.noise]` (if any) applied to `(q, v)`, seeded with `sim.seed`; the
/// robot's bodies are the first `robot_bodies` of `m`.
pub(crate) fn apply_initial_noise(
    task: &LoadedTask,
    m: &crate::model::Model,
    robot_bodies: usize,
    q: &mut nalgebra::DVector<f64>,
    v: &mut nalgebra::DVector<f64>,
) {
    if let Some(n) = &task.task.initial.noise {
        perturb_initial_state(n, task.task.sim.seed, m, robot_bodies, q, v);
    }
}

/// What a simulated run applies and checks step by step, shared by [`simulate`] and
/// `serve-sim` ([`super::endpoint::serve_sim`]): the task's `[[perturbations]]` (external
/// forces), its `[success]` criteria and the flight phases.
#[derive(Debug)]
pub(crate) struct StepMonitor {
    /// Per perturbation: point, force, start, end.
    pushes: Vec<(BodyPoint, Vector3<f64>, f64, f64)>,
    active: Vec<bool>,
    now: Vec<bool>,
    forces: Vec<(BodyPoint, Vector3<f64>)>,
    success: Option<SuccessCheck>,
    /// Flight phases, tracked for a floating-base (legged) robot only: a fixed-base arm's
    /// contact points losing contact (the tray plate) is not a flight.
    flight: Option<FlightTracker>,
    floating: Option<usize>,
    npoints: usize,
}

impl StepMonitor {
    /// For `task` in `world`, whose first `robot_bodies` bodies are the robot's.
    pub(crate) fn new(
        task: &LoadedTask,
        world: &crate::sim::World,
        robot_bodies: usize,
    ) -> Result<Self, TaskError> {
        let pushes = task
            .task
            .perturbations
            .iter()
            .map(|p| {
                let at = BodyPoint::new(&world.model, &p.frame, &Vector3::from(p.point))
                    .map_err(|e| TaskError::Setup(format!("perturbation: {e}")))?;
                Ok((at, Vector3::from(p.force), p.start, p.start + p.duration))
            })
            .collect::<Result<Vec<_>, TaskError>>()?;
        let success = task
            .task
            .success
            .as_ref()
            .map(|c| SuccessCheck::new(c, &task.robot))
            .transpose()?;
        let floating = world.model.bodies[..robot_bodies]
            .iter()
            .position(|b| b.joint == JointKind::Floating);
        Ok(Self {
            active: vec![false; pushes.len()],
            now: vec![false; pushes.len()],
            forces: Vec::with_capacity(pushes.len()),
            pushes,
            success,
            flight: floating.is_some().then(FlightTracker::default),
            floating,
            npoints: task.robot.contacts.len(),
        })
    }

    /// Before step `k` (of length `dt`): the external forces of the perturbations acting on
    /// it. A perturbation acts on the steps whose start time `t = k dt` has `start <= t < end`
    /// (compared with a tolerance of 1e-6 dt, so that times on the step grid are exact).
    pub(crate) fn before_step(&mut self, k: u64, dt: f64, sim: &mut Simulator) {
        let t = k as f64 * dt;
        let eps = 1e-6 * dt;
        for (on, &(_, _, a, b)) in self.now.iter_mut().zip(&self.pushes) {
            *on = a - eps <= t && t < b - eps;
        }
        if self.now != self.active {
            self.forces.clear();
            self.forces.extend(
                self.pushes
                    .iter()
                    .zip(&self.now)
                    .filter(|(_, on)| **on)
                    .map(|(p, _)| (p.0, p.1)),
            );
            sim.set_external_forces(&self.forces);
            self.active.copy_from_slice(&self.now);
        }
    }

    /// After a step (the simulator's kinematics must be current): the success criteria and
    /// the flight tracker.
    pub(crate) fn after_step(&mut self, sim: &Simulator) {
        if let Some(sc) = &mut self.success {
            sc.step(sim, self.floating, self.npoints);
        }
        if let Some(f) = &mut self.flight {
            f.step(sim, self.npoints);
        }
    }

    /// The longest flight and the success criteria's outcome for a run that ended so.
    pub(crate) fn finish(self, ending: Ending) -> (Option<FlightSummary>, Option<SuccessSummary>) {
        (
            self.flight.and_then(|f| f.report()),
            self.success.map(|sc| sc.report(ending)),
        )
    }
}

/// Adds the seeded Gaussian noise of `[initial.noise]` to the robot's initial velocities, a
/// horizontal shift of its floating base, and a horizontal shift and a yaw rotation of every
/// free object (the floating bodies after the robot's; Box-Muller on a ChaCha stream from
/// `seed`, robot first, so adding object noise leaves the robot's draws unchanged).
fn perturb_initial_state(
    n: &crate::config::InitialNoise,
    seed: u64,
    m: &crate::model::Model,
    robot_bodies: usize,
    q: &mut nalgebra::DVector<f64>,
    v: &mut nalgebra::DVector<f64>,
) {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut gauss = move || {
        let u1: f64 = rng.random::<f64>().max(1e-300);
        let u2: f64 = rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    };
    for b in &m.bodies[..robot_bodies] {
        let (iq, iv) = (b.q_idx, b.v_idx);
        let nvb = match b.joint {
            JointKind::Floating => {
                q[iq + 4] += n.base_xy * gauss();
                q[iq + 5] += n.base_xy * gauss();
                6
            }
            _ => 1,
        };
        for k in 0..nvb {
            v[iv + k] += n.v * gauss();
        }
    }
    if n.object_xy == 0.0 && n.object_yaw == 0.0 {
        return;
    }
    for b in &m.bodies[robot_bodies..] {
        if b.joint != JointKind::Floating {
            continue;
        }
        let iq = b.q_idx;
        q[iq + 4] += n.object_xy * gauss();
        q[iq + 5] += n.object_xy * gauss();
        // A rotation about the world z axis applied before the object's own ([w, x, y, z]).
        let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), n.object_yaw * gauss());
        let rotated =
            yaw.quaternion() * nalgebra::Quaternion::new(q[iq], q[iq + 1], q[iq + 2], q[iq + 3]);
        q[iq] = rotated.w;
        q[iq + 1] = rotated.i;
        q[iq + 2] = rotated.j;
        q[iq + 3] = rotated.k;
    }
}

/// What a free object did in a run.
#[derive(Debug, Clone, Serialize)]
pub struct ObjectSummary {
    /// Object name.
    pub name: String,
    /// Final position of its centre (m).
    pub final_position: [f64; 3],
    /// Largest distance of its centre from the initial position (m).
    pub max_displacement: f64,
    /// Largest tilt: angle between its z axis and its initial z axis (deg).
    pub max_tilt_deg: f64,
}

/// Set by the Ctrl-C handler; the loop finishes the log cleanly and stops.
pub static INTERRUPT: AtomicBool = AtomicBool::new(false);

/// UTC timestamp `YYYYMMDDTHHMMSSZ` of now.
pub fn utc_stamp() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        (rem % 3600) / 60,
        rem % 60
    )
}

/// Per-step observer used by the loop (progress bars, logging).
pub trait Observer {
    /// Called after every simulation step.
    fn on_step(&mut self, sim: &Simulator, commanded: &[f64]);

    /// Called after every controller tick at time `t` with the controller's diagnostics (the
    /// OSC controllers have them), before the step that applies its torques.
    fn on_tick(&mut self, _t: f64, _diag: &super::controller::TickDiagnostics<'_>) {}
}

impl Observer for () {
    fn on_step(&mut self, _sim: &Simulator, _commanded: &[f64]) {}
}

/// Runs a loaded task in the simulator; `observer` sees every step.
pub fn simulate(
    task: &LoadedTask,
    opts: &RunOptions,
    observer: &mut dyn Observer,
) -> Result<(Summary, Simulator), TaskError> {
    let m = build_sim_model(task)?;
    let (mut q0, mut v0) = initial_state(task, &m)?;
    let world = build_world(task, m)?;
    let objects = &task.task.world.objects;
    // The robot's bodies come first, then one body per object.
    let robot_bodies = world.model.bodies.len() - objects.len();
    let actuators: Vec<(String, String)> = task
        .robot
        .actuators
        .iter()
        .map(|a| (a.name.clone(), a.joint.clone()))
        .collect();
    let (mut ctrl, start) =
        controller::build_with_start(task, &world.model.q_names, &world.model.v_names)?;
    if let Some((q, v)) = start {
        (q0, v0) = (q, v);
    }
    let dt = world.dt;
    let floating = world.model.bodies[..robot_bodies]
        .iter()
        .position(|b| b.joint == JointKind::Floating);
    apply_initial_noise(task, &world.model, robot_bodies, &mut q0, &mut v0);
    let mut monitor = StepMonitor::new(task, &world, robot_bodies)?;
    // Slip is reported for the robot's contact points (listed first), not objects' corners.
    let npoints = task.robot.contacts.len();
    let object_q: Vec<usize> = world.model.bodies[robot_bodies..]
        .iter()
        .map(|b| b.q_idx)
        .collect();
    let object_pose = |q: &nalgebra::DVector<f64>, iq: usize| {
        let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q[iq],
            q[iq + 1],
            q[iq + 2],
            q[iq + 3],
        ));
        (
            Vector3::new(q[iq + 4], q[iq + 5], q[iq + 6]),
            rot * Vector3::z(),
        )
    };
    let object_start: Vec<_> = object_q.iter().map(|&iq| object_pose(&q0, iq)).collect();
    let mut tracker = task.task.sim.object_tracking.map(|o| {
        let bodies = world.model.bodies[robot_bodies..]
            .iter()
            .map(|b| (b.q_idx, b.v_idx))
            .collect();
        crate::plant::ObjectTracker::new(o.rate, o.pose_only, bodies)
    });
    let mut sim = Simulator::new(world, q0, v0).map_err(|e| TaskError::Setup(e.to_string()))?;
    let duration = opts.duration.unwrap_or(task.task.duration);
    let n_steps = (duration / dt).round() as u64;
    let control_every = ((1e-3 / dt).round() as u64).max(1);

    let mut s = Summary {
        task: task.task.name.clone(),
        ending: Ending::Completed,
        duration: 0.0,
        steps: 0,
        dt,
        wall_time: 0.0,
        real_time_factor: 0.0,
        step_time_us: 0.0,
        max_penetration: 0.0,
        max_loop_closure_error: 0.0,
        max_contact_slip: 0.0,
        min_base_height: None,
        max_base_tilt_deg: None,
        final_base_position: None,
        nonconverged_steps: 0,
        newton_iterations_mean: 0.0,
        newton_iterations_max: 0,
        objects: objects
            .iter()
            .zip(&object_start)
            .map(|(o, (p, _))| ObjectSummary {
                name: o.name.clone(),
                final_position: [p.x, p.y, p.z],
                max_displacement: 0.0,
                max_tilt_deg: 0.0,
            })
            .collect(),
        faults: Vec::new(),
        run_dir: None,
        log_error: None,
        torque_speed_limited: Vec::new(),
        joint_velocity_limits: Vec::new(),
        max_velocity_limit_ratio: None,
        controller: None,
        flight: None,
        success: None,
    };
    // (summary, velocity index) per actuator with a velocity limit.
    let mut speed_limits: Vec<(VelocityLimitSummary, usize)> = task
        .robot
        .actuators
        .iter()
        .filter_map(|a| {
            let limit = a.velocity_limit?;
            let w = sim.world().actuators.iter().find(|w| w.name == a.name)?;
            Some((
                VelocityLimitSummary {
                    actuator: a.name.clone(),
                    limit,
                    max_speed: 0.0,
                    first_exceeded_at: None,
                },
                w.v_idx,
            ))
        })
        .collect();
    let mut slip = vec![0.0f64; npoints];
    let mut last_contact: Vec<Option<Vector3<f64>>> = vec![None; npoints];
    let mut iters_total = 0usize;
    let mut commanded = vec![0.0; actuators.len()];
    let start = Instant::now();
    for k in 0..n_steps {
        if INTERRUPT.load(Ordering::Relaxed) {
            s.ending = Ending::Interrupted;
            s.faults
                .push(format!("interrupted at t = {:.3} s", sim.time()));
            break;
        }
        if k % control_every == 0 {
            let mut obs = sim.observe();
            if let Some(tr) = tracker.as_mut() {
                tr.apply(&mut obs);
            }
            let u = ctrl.tick(&obs);
            commanded.copy_from_slice(u);
            sim.command(&commanded);
            if let Some(d) = ctrl.diagnostics() {
                observer.on_tick(obs.t, &d);
            }
        }
        monitor.before_step(k, dt, &mut sim);
        sim.step();
        let st = sim.last_stats();
        iters_total += st.iterations;
        s.newton_iterations_max = s.newton_iterations_max.max(st.iterations);
        s.max_penetration = s.max_penetration.max(st.max_penetration);
        s.max_loop_closure_error = s.max_loop_closure_error.max(st.max_rod_error);
        // Slip: horizontal travel of each contact point while it carries a normal force.
        let mut touching = vec![false; npoints];
        for c in sim.contacts() {
            if c.source < npoints && c.force.dot(&c.normal) > 1e-6 {
                touching[c.source] = true;
            }
        }
        sim.update_kinematics();
        for (i, t) in touching.iter().enumerate() {
            if *t {
                let p = sim.world().points[i].point.position(sim.data());
                if let Some(prev) = last_contact[i] {
                    let d = p - prev;
                    slip[i] += (d.x * d.x + d.y * d.y).sqrt();
                }
                last_contact[i] = Some(p);
            } else {
                last_contact[i] = None;
            }
        }
        if let Some(b) = floating {
            let iq = sim.world().model.bodies[b].q_idx;
            let q = sim.q();
            let z = q[iq + 6];
            s.min_base_height = Some(s.min_base_height.map_or(z, |h: f64| h.min(z)));
            let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                q[iq],
                q[iq + 1],
                q[iq + 2],
                q[iq + 3],
            ));
            let up = rot * Vector3::z();
            let tilt = up.z.clamp(-1.0, 1.0).acos().to_degrees();
            s.max_base_tilt_deg = Some(s.max_base_tilt_deg.map_or(tilt, |x: f64| x.max(tilt)));
            s.final_base_position = Some([q[iq + 4], q[iq + 5], z]);
        }
        for ((o, &iq), (p0, z0)) in s.objects.iter_mut().zip(&object_q).zip(&object_start) {
            let (p, z) = object_pose(sim.q(), iq);
            o.final_position = [p.x, p.y, p.z];
            o.max_displacement = o.max_displacement.max((p - p0).norm());
            let tilt = z.dot(z0).clamp(-1.0, 1.0).acos().to_degrees();
            o.max_tilt_deg = o.max_tilt_deg.max(tilt);
        }
        for (l, iv) in speed_limits.iter_mut() {
            let speed = sim.v()[*iv].abs();
            l.max_speed = l.max_speed.max(speed);
            if speed > l.limit && l.first_exceeded_at.is_none() {
                l.first_exceeded_at = Some(sim.time());
            }
        }
        monitor.after_step(&sim);
        observer.on_step(&sim, &commanded);
        if !sim.q().iter().chain(sim.v().iter()).all(|x| x.is_finite()) {
            s.ending = Ending::Fault;
            s.faults
                .push(format!("non-finite state at t = {:.4} s", sim.time()));
            break;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    s.steps = sim.steps();
    s.duration = sim.time();
    s.wall_time = wall;
    s.real_time_factor = if wall > 0.0 { s.duration / wall } else { 0.0 };
    s.step_time_us = if s.steps > 0 {
        wall / s.steps as f64 * 1e6
    } else {
        0.0
    };
    s.nonconverged_steps = sim.nonconverged_steps();
    s.newton_iterations_mean = if s.steps > 0 {
        iters_total as f64 / s.steps as f64
    } else {
        0.0
    };
    s.max_contact_slip = slip.iter().copied().fold(0.0, f64::max);
    s.torque_speed_limited = sim
        .world()
        .actuators
        .iter()
        .zip(sim.speed_limited_time())
        .filter(|(_, t)| **t > 0.0)
        .map(|(a, t)| (a.name.clone(), *t))
        .collect();
    s.torque_speed_limited
        .sort_by(|a, b| b.1.total_cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
    s.joint_velocity_limits = speed_limits.into_iter().map(|(l, _)| l).collect();
    s.max_velocity_limit_ratio = s
        .joint_velocity_limits
        .iter()
        .map(|l| l.max_speed / l.limit)
        .reduce(f64::max);
    s.controller = ctrl.report();
    (s.flight, s.success) = monitor.finish(s.ending);
    Ok((s, sim))
}

/// Makes `out/<task>-<stamp>/` (a suffix `-2`, `-3`.. if it exists) and returns it. The
/// folder is claimed with one `create_dir` per name, so runs started in the same second by
/// different processes get different folders (checking `exists()` first would let both take
/// the same one and overwrite each other's files).
pub fn make_run_dir(out: &Path, task: &str) -> std::io::Result<PathBuf> {
    if out.exists() && !out.is_dir() {
        // create_dir_all would only say "File exists".
        return Err(std::io::Error::new(
            std::io::ErrorKind::AlreadyExists,
            "it is a file, not a folder",
        ));
    }
    std::fs::create_dir_all(out)?;
    let stamp = utc_stamp();
    let mut dir = out.join(format!("{task}-{stamp}"));
    let mut n = 2;
    loop {
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                dir = out.join(format!("{task}-{stamp}-{n}"));
                n += 1;
            }
            Err(e) => return Err(e),
        }
    }
}
