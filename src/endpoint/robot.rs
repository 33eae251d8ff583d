//! Both ends of the robot's LCM interface (Diss. 3.4.4, Fig. 3.1: "u in, x out"; ecosystem.md
//! §1.7): [`RobotLink`], the controller's end, which receives `lcmt_robot_output`, passes
//! commands through the [`Supervisor`] and publishes `lcmt_robot_input`; and [`RobotServer`],
//! the robot's end (what a hardware bridge or `ctl serve-sim` does), which publishes the state and
//! takes the newest torques, ignoring commands older than its own timeout.
//!
//! Names in the messages are matched to the model's coordinates and actuators by name, once,
//! on the first message, through an optional rename table (message name → model name); a
//! mismatch is a [`LinkError::Names`] listing every missing and unknown name. Later messages
//! must carry the same names, or they are rejected and counted.
//!
//! Objects the controller reads but the robot's state does not carry (the tray of Diss. ch. 5,
//! tracked by motion capture at 10 Hz, 5.6.1) come as `lcmt_object_state` on their own channel,
//! one message per object told apart by `object_name`; [`RobotLink`] writes each into the
//! plant coordinates of that object (a free body: 7 positions, 6 velocities), holds the newest
//! between messages, waits for the first of each before the first tick, and trips the
//! supervisor when one is older than its timeout. A message without velocities (a pose-only
//! tracker, as AprilTags are) gets the finite difference of the object's last two poses
//! ([`free_body_difference`] over their time stamps).
//!
//! [`RobotLink`] implements [`Plant`], so a pipeline can run against it as against the
//! simulator; time is the robot's clock (`utime`), as dairlib's controllers use it.

use super::lcm::{
    DecodeError, Lcm, LcmMessage, ObjectState, Received, RobotInput, RobotOutput,
    SupervisorCommand, TransportError,
};
use super::supervisor::{Rejection, Supervisor, SupervisorConfig};
use crate::model::integrate::free_body_difference;
use crate::plant::{Observation, Plant};
use nalgebra::DVector;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// A failure of the robot link.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LinkError {
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The names in a message do not match the model.
    #[error("{message} names do not match the model's {kind}s: missing {}; unknown {}",
        list(.missing), list(.unknown))]
    Names {
        /// Which message (`lcmt_robot_output`).
        message: &'static str,
        /// Which names (`position`, `velocity`, `actuator`).
        kind: &'static str,
        /// Model names the message lacks.
        missing: Vec<String>,
        /// Message names that are no model name.
        unknown: Vec<String>,
    },
    /// No state came in time.
    #[error("no valid state on `{channel}` within {waited:.1} s")]
    NoState {
        /// The state channel.
        channel: String,
        /// How long it waited (s).
        waited: f64,
    },
    /// No state of a tracked object came in time.
    #[error(
        "no valid `lcmt_object_state` of object `{object}` on `{channel}` within {waited:.1} s"
    )]
    NoObject {
        /// The object.
        object: String,
        /// The object channel.
        channel: String,
        /// How long it waited (s).
        waited: f64,
    },
}

fn list(v: &[String]) -> String {
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}

/// Channels, names and limits of a robot link.
#[derive(Debug, Clone)]
pub struct LinkConfig {
    /// Provider URL.
    pub url: String,
    /// State channel (`lcmt_robot_output`).
    pub state_channel: String,
    /// Command channel (`lcmt_robot_input`).
    pub input_channel: String,
    /// E-stop channel.
    pub estop_channel: String,
    /// Supervisor control channel.
    pub control_channel: String,
    /// The plant's position coordinates: the robot's (in `lcmt_robot_output`), then those of
    /// the tracked objects.
    pub q_names: Vec<String>,
    /// The plant's velocity coordinates, in the same order.
    pub v_names: Vec<String>,
    /// Actuators, in command order.
    pub actuator_names: Vec<String>,
    /// Per actuator, the index of its joint's velocity in `v_names`.
    pub actuated_v: Vec<usize>,
    /// Message name → model name, where they differ.
    pub renames: BTreeMap<String, String>,
    /// Channel of the tracked objects (`lcmt_object_state`).
    pub object_channel: String,
    /// The tracked objects (none for a robot alone).
    pub objects: Vec<TrackedObject>,
    /// Largest age of an object's state the controller may act on (s).
    pub object_timeout: f64,
}

/// An object whose state comes as `lcmt_object_state`: a free body of the plant.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TrackedObject {
    /// Its `object_name`.
    pub name: String,
    /// Plant index of its first position coordinate (`qw`; 7 in all).
    pub q_index: usize,
    /// Plant index of its first velocity coordinate (`wx`; 6 in all).
    pub v_index: usize,
}

/// How far an object's quaternion may be from unit norm before its message is rejected (the
/// accepted ones are normalized).
const OBJECT_QUATERNION_TOLERANCE: f64 = 1e-3;

/// Matches message names to model names; returns for each model name its message index.
fn match_names(
    message: &'static str,
    kind: &'static str,
    model: &[String],
    msg: &[String],
    renames: &BTreeMap<String, String>,
) -> Result<Vec<usize>, LinkError> {
    let mapped: Vec<&str> = msg
        .iter()
        .map(|n| renames.get(n).map_or(n.as_str(), String::as_str))
        .collect();
    let missing: Vec<String> = model
        .iter()
        .filter(|m| !mapped.contains(&m.as_str()))
        .cloned()
        .collect();
    let unknown: Vec<String> = msg
        .iter()
        .zip(&mapped)
        .filter(|(_, m)| !model.iter().any(|x| x == *m))
        .map(|(n, _)| n.clone())
        .collect();
    if !missing.is_empty() || !unknown.is_empty() {
        return Err(LinkError::Names {
            message,
            kind,
            missing,
            unknown,
        });
    }
    Ok(model
        .iter()
        .map(|m| mapped.iter().position(|x| x == m).unwrap_or(0))
        .collect())
}

/// Counters of a link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct LinkStats {
    /// Valid states received.
    pub states: u64,
    /// Commands published.
    pub commands: u64,
    /// E-stop messages.
    pub estops: u64,
    /// Supervisor commands.
    pub supervisor_commands: u64,
    /// Datagrams/messages the provider dropped.
    pub transport_dropped: u64,
    /// Valid object states received (every tracked object).
    pub object_states: u64,
    /// Object states of objects this link does not track (ignored).
    pub untracked_object_states: u64,
    /// Object velocities estimated from poses (messages without velocities).
    pub object_velocity_estimates: u64,
}

struct Agreed {
    position_names: Vec<String>,
    velocity_names: Vec<String>,
    q_from: Vec<usize>,
    v_from: Vec<usize>,
}

/// The controller's end of the robot link.
pub struct RobotLink {
    lcm: Lcm,
    cfg: LinkConfig,
    sup: Supervisor,
    rx: Received,
    msg: RobotOutput,
    agreed: Option<Agreed>,
    obs: Observation,
    state_at: Option<Instant>,
    state_utime: i64,
    obj_msg: ObjectState,
    object_at: Vec<Option<Instant>>,
    /// Per tracked object: the last pose and its time stamp (µs), for pose-only trackers.
    prev_pose: Vec<Option<(i64, [f64; 7])>>,
    joint_v: Vec<f64>,
    out: Vec<f64>,
    input: RobotInput,
    /// Counters.
    pub stats: LinkStats,
    /// The first error of [`Plant::command`] (which cannot return one).
    pub command_error: Option<String>,
}

impl std::fmt::Debug for RobotLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotLink")
            .field("url", &self.cfg.url)
            .field("stats", &self.stats)
            .finish()
    }
}

impl RobotLink {
    /// Opens the link.
    pub fn open(cfg: LinkConfig, supervisor: SupervisorConfig) -> Result<Self, LinkError> {
        let lcm = Lcm::new(&cfg.url)?;
        let sup = Supervisor::new(supervisor).map_err(|e| TransportError::Url(format!("{e}")))?;
        let n = cfg.actuator_names.len();
        Ok(Self {
            lcm,
            sup,
            rx: Received::default(),
            msg: RobotOutput::default(),
            agreed: None,
            obs: Observation {
                t: 0.0,
                q: DVector::zeros(cfg.q_names.len()),
                v: DVector::zeros(cfg.v_names.len()),
            },
            state_at: None,
            state_utime: 0,
            obj_msg: ObjectState::default(),
            object_at: vec![None; cfg.objects.len()],
            prev_pose: vec![None; cfg.objects.len()],
            joint_v: vec![0.0; n],
            out: vec![0.0; n],
            input: RobotInput {
                utime: 0,
                effort_names: cfg.actuator_names.clone(),
                efforts: vec![0.0; n],
            },
            stats: LinkStats::default(),
            command_error: None,
            cfg,
        })
    }

    /// The supervisor.
    pub fn supervisor(&self) -> &Supervisor {
        &self.sup
    }

    /// The supervisor, to change its state (tests, a local e-stop).
    pub fn supervisor_mut(&mut self) -> &mut Supervisor {
        &mut self.sup
    }

    /// Whether a valid state has been received.
    pub fn has_state(&self) -> bool {
        self.state_at.is_some()
    }

    /// Whether a valid state of every tracked object has been received.
    pub fn has_objects(&self) -> bool {
        self.object_at.iter().all(Option::is_some)
    }

    /// Age (s) of each tracked object's newest state, by this host's clock at receipt (`None`
    /// before the first), in [`LinkConfig::objects`] order.
    pub fn object_ages(&self) -> impl Iterator<Item = Option<f64>> + '_ {
        self.object_at
            .iter()
            .map(|t| t.map(|t| t.elapsed().as_secs_f64()))
    }

    /// Age of the newest state (s), by this host's clock at receipt.
    pub fn state_age(&self) -> Option<f64> {
        self.state_at.map(|t| t.elapsed().as_secs_f64())
    }

    /// The newest state's time stamp (µs).
    pub fn state_utime(&self) -> i64 {
        self.state_utime
    }

    /// The newest valid state.
    pub fn observation(&self) -> &Observation {
        &self.obs
    }

    /// The last command sent (after the supervisor).
    pub fn sent(&self) -> &[f64] {
        &self.out
    }

    fn on_state(&mut self) -> Result<bool, LinkError> {
        match self.msg.decode_into(&self.rx.data) {
            Ok(()) => {}
            Err(DecodeError::Fingerprint { .. }) => {
                self.sup.reject(Rejection::Fingerprint);
                return Ok(false);
            }
            Err(_) => {
                self.sup.reject(Rejection::Length);
                return Ok(false);
            }
        }
        let m = &self.msg;
        if self.agreed.is_none() {
            // The robot's coordinates come before the tracked objects'.
            let objects = &self.cfg.objects;
            let nq = objects.iter().map(|o| o.q_index).min();
            let nv = objects.iter().map(|o| o.v_index).min();
            let q_from = match_names(
                "lcmt_robot_output",
                "position",
                &self.cfg.q_names[..nq.unwrap_or(self.cfg.q_names.len())],
                &m.position_names,
                &self.cfg.renames,
            )?;
            let v_from = match_names(
                "lcmt_robot_output",
                "velocity",
                &self.cfg.v_names[..nv.unwrap_or(self.cfg.v_names.len())],
                &m.velocity_names,
                &self.cfg.renames,
            )?;
            self.agreed = Some(Agreed {
                position_names: m.position_names.clone(),
                velocity_names: m.velocity_names.clone(),
                q_from,
                v_from,
            });
        }
        let Some(a) = &self.agreed else {
            return Ok(false);
        };
        if m.position_names != a.position_names || m.velocity_names != a.velocity_names {
            self.sup.reject(Rejection::Names);
            return Ok(false);
        }
        if !m.position.iter().chain(&m.velocity).all(|x| x.is_finite()) {
            self.sup.reject(Rejection::NonFinite);
            return Ok(false);
        }
        for (k, &i) in a.q_from.iter().enumerate() {
            self.obs.q[k] = m.position[i];
        }
        for (k, &i) in a.v_from.iter().enumerate() {
            self.obs.v[k] = m.velocity[i];
        }
        self.obs.t = m.utime as f64 * 1e-6;
        self.state_utime = m.utime;
        self.state_at = Some(Instant::now());
        self.stats.states += 1;
        Ok(true)
    }

    /// An `lcmt_object_state`: written into the tracked object's coordinates if it is valid
    /// (7 positions with a unit quaternion, normalized; 6 velocities; all finite).
    fn on_object(&mut self) {
        let m = &mut self.obj_msg;
        match m.decode_into(&self.rx.data) {
            Ok(()) => {}
            Err(DecodeError::Fingerprint { .. }) => return self.sup.reject(Rejection::Fingerprint),
            Err(_) => return self.sup.reject(Rejection::Length),
        }
        let Some(k) = self
            .cfg
            .objects
            .iter()
            .position(|o| o.name == m.object_name)
        else {
            self.stats.untracked_object_states += 1;
            return;
        };
        // Six velocities, or none: a pose-only tracker (AprilTags), differentiated below.
        if m.position.len() != 7 || !(m.velocity.len() == 6 || m.velocity.is_empty()) {
            return self.sup.reject(Rejection::Length);
        }
        if !m.position.iter().chain(&m.velocity).all(|x| x.is_finite()) {
            return self.sup.reject(Rejection::NonFinite);
        }
        let norm = m.position[..4].iter().map(|x| x * x).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > OBJECT_QUATERNION_TOLERANCE {
            return self.sup.reject(Rejection::Quaternion);
        }
        let o = &self.cfg.objects[k];
        let mut pose = [0.0; 7];
        pose.copy_from_slice(&m.position);
        pose[..4].iter_mut().for_each(|x| *x /= norm);
        self.obs.q.rows_mut(o.q_index, 7).copy_from_slice(&pose);
        if m.velocity.is_empty() {
            // The finite difference over the last two frames; zero until there are two, and
            // the previous estimate for a repeated time stamp.
            if let Some((t0, p0)) = self.prev_pose[k] {
                if m.utime > t0 {
                    let dt = (m.utime - t0) as f64 * 1e-6;
                    let d = free_body_difference(&p0, &pose);
                    self.obs
                        .v
                        .rows_mut(o.v_index, 6)
                        .copy_from_slice(&d.map(|x| x / dt));
                    self.stats.object_velocity_estimates += 1;
                }
            }
        } else {
            self.obs
                .v
                .rows_mut(o.v_index, 6)
                .copy_from_slice(&m.velocity);
        }
        self.prev_pose[k] = Some((m.utime, pose));
        self.object_at[k] = Some(Instant::now());
        self.stats.object_states += 1;
    }

    fn on_message(&mut self) -> Result<bool, LinkError> {
        let ch = self.rx.channel.as_str();
        if ch == self.cfg.state_channel {
            return self.on_state();
        }
        if !self.cfg.objects.is_empty() && ch == self.cfg.object_channel {
            self.on_object();
            return Ok(false);
        }
        if ch == self.cfg.estop_channel {
            // Fail-safe: any message on the e-stop channel trips, valid or not.
            self.stats.estops += 1;
            let reason = SupervisorCommand::decode(&self.rx.data)
                .map(|c| c.reason)
                .unwrap_or_else(|e| format!("(undecodable e-stop message: {e})"));
            self.sup.estop(self.obs.t, &reason);
        } else if ch == self.cfg.control_channel {
            self.stats.supervisor_commands += 1;
            if let Ok(c) = SupervisorCommand::decode(&self.rx.data) {
                match c.command.as_str() {
                    "clear" => {
                        self.sup.clear(self.obs.t);
                    }
                    "estop" => self.sup.estop(self.obs.t, &c.reason),
                    _ => {}
                }
            }
        }
        Ok(false)
    }

    /// Takes every message waiting (never blocks); returns whether a new valid state came.
    pub fn poll(&mut self) -> Result<bool, LinkError> {
        let mut fresh = false;
        while self.lcm.recv(Duration::ZERO, &mut self.rx)? {
            fresh |= self.on_message()?;
        }
        self.stats.transport_dropped = self.lcm.dropped();
        Ok(fresh)
    }

    /// Waits at most `timeout` for a message and takes it and every other one waiting;
    /// returns whether a new valid state came.
    pub fn wait(&mut self, timeout: Duration) -> Result<bool, LinkError> {
        let mut fresh = false;
        if self.lcm.recv(timeout, &mut self.rx)? {
            fresh |= self.on_message()?;
        }
        Ok(self.poll()? || fresh)
    }

    /// Waits until the first valid state and the first of every tracked object (at most
    /// `timeout`).
    pub fn wait_for_state(&mut self, timeout: Duration) -> Result<(), LinkError> {
        let start = Instant::now();
        while !(self.has_state() && self.has_objects()) {
            let left = timeout.saturating_sub(start.elapsed());
            if left.is_zero() {
                let waited = timeout.as_secs_f64();
                if !self.has_state() {
                    return Err(LinkError::NoState {
                        channel: self.cfg.state_channel.clone(),
                        waited,
                    });
                }
                let k = self.object_at.iter().position(Option::is_none).unwrap_or(0);
                return Err(LinkError::NoObject {
                    object: self.cfg.objects[k].name.clone(),
                    channel: self.cfg.object_channel.clone(),
                    waited,
                });
            }
            self.wait(left.min(Duration::from_millis(50)))?;
        }
        Ok(())
    }

    /// Publishes `msg` on `channel` (the controller's diagnostics), reusing the link's buffer.
    pub fn publish<M: LcmMessage>(&mut self, channel: &str, msg: &M) -> Result<(), LinkError> {
        self.lcm.publish(channel, msg)?;
        Ok(())
    }

    /// Passes the controller's command `u` through the supervisor and publishes the result,
    /// stamped with the newest state's `utime`. Returns what was sent.
    pub fn send(&mut self, u: &[f64]) -> Result<&[f64], LinkError> {
        for (k, &i) in self.cfg.actuated_v.iter().enumerate() {
            self.joint_v[k] = self.obs.v[i];
        }
        // The first stale object trips safe mode (which latches).
        let timeout = self.cfg.object_timeout;
        let stale = self
            .object_ages()
            .map(|a| a.unwrap_or(f64::INFINITY))
            .enumerate()
            .find(|(_, age)| *age > timeout);
        if let Some((k, age)) = stale {
            self.sup
                .object_lost(self.obs.t, &self.cfg.objects[k].name, age);
        }
        let age = self.state_age();
        self.sup
            .filter(self.obs.t, age, &self.joint_v, u, &mut self.out);
        self.input.utime = self.state_utime;
        self.input.efforts.copy_from_slice(&self.out);
        self.lcm.publish(&self.cfg.input_channel, &self.input)?;
        self.stats.commands += 1;
        Ok(&self.out)
    }
}

impl Plant for RobotLink {
    fn time(&self) -> f64 {
        self.obs.t
    }
    fn q_names(&self) -> &[String] {
        &self.cfg.q_names
    }
    fn v_names(&self) -> &[String] {
        &self.cfg.v_names
    }
    fn actuator_names(&self) -> &[String] {
        &self.cfg.actuator_names
    }
    fn observe(&self) -> Observation {
        self.obs.clone()
    }
    fn command(&mut self, u: &[f64]) {
        if let Err(e) = self.send(u) {
            self.command_error.get_or_insert(e.to_string());
        }
    }
    /// Waits on the wall clock for a state stamped `t` or later, at most as long as the robot
    /// would need to get there plus the supervisor's state timeout.
    fn advance_to(&mut self, t: f64) {
        let limit =
            Duration::from_secs_f64((t - self.obs.t).max(0.0) + self.sup.config().state_timeout);
        let start = Instant::now();
        while self.obs.t < t && start.elapsed() < limit {
            if let Err(e) = self.wait(Duration::from_micros(200)) {
                self.command_error.get_or_insert(e.to_string());
                return;
            }
        }
    }
}

/// Channels and names of the robot's end.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// Provider URL.
    pub url: String,
    /// State channel.
    pub state_channel: String,
    /// Command channel.
    pub input_channel: String,
    /// Position coordinates published.
    pub q_names: Vec<String>,
    /// Velocity coordinates published.
    pub v_names: Vec<String>,
    /// Actuators.
    pub actuator_names: Vec<String>,
    /// Message name → model name, where they differ (published under the message names).
    pub renames: BTreeMap<String, String>,
    /// Largest age of a command that is applied (s).
    pub input_timeout: f64,
    /// Channel of the objects' states (`lcmt_object_state`).
    pub object_channel: String,
}

/// Counters of the robot's end.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct ServerStats {
    /// States published.
    pub states: u64,
    /// Object states published.
    pub object_states: u64,
    /// Valid commands received.
    pub commands: u64,
    /// Commands rejected (fingerprint, lengths, names, NaN/inf).
    pub rejected: u64,
    /// Datagrams/messages the provider dropped.
    pub transport_dropped: u64,
}

/// The robot's end: publishes `lcmt_robot_output`, takes `lcmt_robot_input`.
pub struct RobotServer {
    lcm: Lcm,
    cfg: ServerConfig,
    rx: Received,
    state: RobotOutput,
    object: ObjectState,
    input: RobotInput,
    agreed: Option<(Vec<String>, Vec<usize>)>,
    newest: Vec<f64>,
    newest_at: Option<Instant>,
    /// Counters.
    pub stats: ServerStats,
}

impl std::fmt::Debug for RobotServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotServer")
            .field("url", &self.cfg.url)
            .field("stats", &self.stats)
            .finish()
    }
}

impl RobotServer {
    /// Opens the robot's end.
    pub fn open(cfg: ServerConfig) -> Result<Self, LinkError> {
        let lcm = Lcm::new(&cfg.url)?;
        let back: BTreeMap<&str, &str> = cfg
            .renames
            .iter()
            .map(|(m, model)| (model.as_str(), m.as_str()))
            .collect();
        let out = |names: &[String]| -> Vec<String> {
            names
                .iter()
                .map(|n| back.get(n.as_str()).map_or(n.clone(), |m| (*m).to_string()))
                .collect()
        };
        let state = RobotOutput {
            utime: 0,
            position_names: out(&cfg.q_names),
            position: vec![0.0; cfg.q_names.len()],
            velocity_names: out(&cfg.v_names),
            velocity: vec![0.0; cfg.v_names.len()],
            effort_names: out(&cfg.actuator_names),
            effort: vec![0.0; cfg.actuator_names.len()],
            imu_accel: [0.0; 3],
        };
        Ok(Self {
            lcm,
            rx: Received::default(),
            input: RobotInput::default(),
            agreed: None,
            newest: vec![0.0; cfg.actuator_names.len()],
            newest_at: None,
            stats: ServerStats::default(),
            state,
            object: ObjectState::default(),
            cfg,
        })
    }

    /// Publishes the state at time `t` (s): positions, velocities (model order) and the
    /// applied actuator efforts.
    pub fn publish_state(
        &mut self,
        t: f64,
        q: &[f64],
        v: &[f64],
        effort: &[f64],
    ) -> Result<(), LinkError> {
        self.state.utime = (t * 1e6).round() as i64;
        self.state.position.copy_from_slice(q);
        self.state.velocity.copy_from_slice(v);
        self.state.effort.copy_from_slice(effort);
        self.lcm.publish(&self.cfg.state_channel, &self.state)?;
        self.stats.states += 1;
        Ok(())
    }

    /// Publishes the state of the free body `name` at time `t` (s): `q = [qw, qx, qy, qz, x,
    /// y, z]`, `v = [wx, wy, wz, vx, vy, vz]` (world frame), or `v` empty for a pose only.
    pub fn publish_object(
        &mut self,
        t: f64,
        name: &str,
        q: &[f64],
        v: &[f64],
    ) -> Result<(), LinkError> {
        self.object.utime = (t * 1e6).round() as i64;
        self.object.object_name.clear();
        self.object.object_name.push_str(name);
        self.object.position.clear();
        self.object.position.extend_from_slice(q);
        self.object.velocity.clear();
        self.object.velocity.extend_from_slice(v);
        self.lcm.publish(&self.cfg.object_channel, &self.object)?;
        self.stats.object_states += 1;
        Ok(())
    }

    fn on_input(&mut self) -> Result<bool, LinkError> {
        if self.input.decode_into(&self.rx.data).is_err() {
            self.stats.rejected += 1;
            return Ok(false);
        }
        if self.agreed.is_none() {
            let from = match_names(
                "lcmt_robot_input",
                "actuator",
                &self.cfg.actuator_names,
                &self.input.effort_names,
                &self.cfg.renames,
            )?;
            self.agreed = Some((self.input.effort_names.clone(), from));
        }
        let Some((names, from)) = &self.agreed else {
            return Ok(false);
        };
        if *names != self.input.effort_names || !self.input.efforts.iter().all(|x| x.is_finite()) {
            self.stats.rejected += 1;
            return Ok(false);
        }
        for (k, &i) in from.iter().enumerate() {
            self.newest[k] = self.input.efforts[i];
        }
        self.newest_at = Some(Instant::now());
        self.stats.commands += 1;
        Ok(true)
    }

    /// Waits at most `timeout` for messages, then takes every one waiting; returns whether a
    /// new valid command came.
    pub fn wait(&mut self, timeout: Duration) -> Result<bool, LinkError> {
        let mut fresh = false;
        let mut t = timeout;
        while self.lcm.recv(t, &mut self.rx)? {
            t = Duration::ZERO;
            if self.rx.channel == self.cfg.input_channel {
                fresh |= self.on_input()?;
            }
        }
        self.stats.transport_dropped = self.lcm.dropped();
        Ok(fresh)
    }

    /// The newest command if it is younger than the input timeout.
    pub fn torques(&self) -> Option<&[f64]> {
        self.newest_at
            .filter(|t| t.elapsed().as_secs_f64() <= self.cfg.input_timeout)
            .map(|_| self.newest.as_slice())
    }

    /// Whether any valid command has come.
    pub fn has_command(&self) -> bool {
        self.newest_at.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn name_mismatch_lists_missing_and_unknown() {
        let model = vec!["a".to_string(), "b".to_string(), "c".to_string()];
        let msg = vec!["B".to_string(), "a".to_string(), "x".to_string()];
        let mut ren = BTreeMap::new();
        ren.insert("B".to_string(), "b".to_string());
        let e = match_names("m", "position", &model, &msg, &ren).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("missing c; unknown x"), "{text}");
        let msg = vec!["c".to_string(), "B".to_string(), "a".to_string()];
        assert_eq!(
            match_names("m", "position", &model, &msg, &ren).unwrap(),
            vec![2, 1, 0]
        );
    }
}
