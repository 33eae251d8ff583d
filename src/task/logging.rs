//! The run's MCAP log: which simulator signals go on which channel (ecosystem.md §2.5).
//!
//! `/time`, `/state` (q, v by coordinate name), `/torque/commanded`, `/torque/applied` (by
//! actuator name), `/contacts` (one entry per robot contact point: total force, position,
//! normal, signed distance, active flag), `/tf` (`foxglove.FrameTransforms`, world → every URDF
//! link, every 10 ms), `/joint_states`, `/events` (`foxglove.Log`) and `/robot_description`
//! (the URDF, also attached), so Foxglove's 3D panel shows the moving robot; with an OSC
//! controller also `/osc`, its per-tick diagnostics (dairlib's `lcmt_osc_output` as JSON:
//! every objective's y, y_des, errors, commanded and solved accelerations, costs; the QP's
//! solution), as the LCM endpoint logs them (with `solve_time` 0: the log holds no wall-clock
//! quantity, so the same task and seed give a bit-identical file).

use super::controller::TickDiagnostics;
use super::endpoint::{fill_osc_output, osc_output_layout, OSC_TOPIC};
use super::run::Observer;
use super::tray::PlanRecord;
use crate::endpoint::lcm::OscOutput;
use crate::log::{
    topics, Channel, ContactSample, Contacts, Description, Event, FrameTransforms, FramesLayout,
    JointSample, JointStates, Level, Log, LogError, NamedValues, NamedValuesLayout, Names,
    Recorder, RecorderOptions, RobotDescription, State, StateLayout, StateSample, Time, TimeSample,
};
use crate::log::{Json, JsonLayout};
use crate::model::jacobian;
use crate::sim::Simulator;
use nalgebra::{Isometry3, Vector3};
use std::path::Path;

/// Period of `/tf` and `/joint_states` (s).
pub const TF_PERIOD: f64 = 0.01;

/// The topic of the MPC's plans (the tray tasks' C3, [`PlanRecord`]), one message per plan.
pub const PLAN_TOPIC: &str = "/c3/plan";

/// The JSON Schema of [`PlanRecord`] (`ctl.C3Plan`).
pub fn plan_layout() -> Result<JsonLayout, LogError> {
    let num = serde_json::json!({"type": "number"});
    let xyz = serde_json::json!({
        "type": "object",
        "properties": {"x": num, "y": num, "z": num}
    });
    let wxyz = serde_json::json!({
        "type": "object",
        "properties": {"w": num, "x": num, "y": num, "z": num}
    });
    JsonLayout::new(
        "ctl.C3Plan",
        serde_json::json!({
            "type": "object",
            "properties": {
                "solve_started": num,
                "used_from": num,
                "target": {"type": "integer"},
                "target_state": {"type": "array", "items": num},
                "fallback": {"type": "boolean"},
                "consensus_residual": num,
                "knots": {
                    "type": "array",
                    "items": {
                        "type": "object",
                        "properties": {
                            "t": num,
                            "ee_position": xyz, "ee_velocity": xyz,
                            "tray_position": xyz, "tray_orientation": wxyz,
                            "tray_angular_velocity": xyz, "tray_velocity": xyz,
                            "force": xyz,
                            "normal_force": {"type": "object", "additionalProperties": num},
                            "normal_force_qp": {"type": "object", "additionalProperties": num}
                        }
                    }
                }
            }
        }),
    )
}

/// Observer that records a simulation into an MCAP file.
#[derive(Debug)]
pub struct RunLogger {
    rec: Option<Recorder>,
    time: Channel<Time>,
    state: Channel<State>,
    cmd: Channel<NamedValues>,
    applied: Channel<NamedValues>,
    contacts: Channel<Contacts>,
    tf: Channel<FrameTransforms>,
    joints: Channel<JointStates>,
    events: Channel<Log>,
    /// `/osc`, opened at the first controller tick with diagnostics.
    osc: Option<Channel<Json<OscOutput>>>,
    osc_msg: OscOutput,
    /// `/c3/plan`, opened at the first plan.
    plan: Option<Channel<Json<PlanRecord>>>,
    link_frames: Vec<usize>,
    joint_q: Vec<usize>,
    joint_v: Vec<usize>,
    samples: Vec<ContactSample>,
    poses: Vec<Isometry3<f64>>,
    buf_q: Vec<f64>,
    buf_v: Vec<f64>,
    /// First error, after which logging stops.
    pub error: Option<String>,
}

impl RunLogger {
    /// Creates `path` and registers the channels for `sim`'s world; `urdf` is the robot's URDF
    /// text and `config` the resolved task TOML (both attached).
    pub fn create(
        path: &Path,
        sim: &Simulator,
        urdf: &str,
        config: &str,
        mirror: Option<Box<dyn crate::log::recorder::Mirror>>,
    ) -> Result<Self, LogError> {
        let w = sim.world();
        let m = &w.model;
        let mut rec = Recorder::create(path, RecorderOptions::default())?;
        if let Some(mirror) = mirror {
            rec.set_mirror(mirror);
        }
        let time = rec.channel::<Time>(topics::TIME, ())?;
        let state =
            rec.channel::<State>(topics::STATE, StateLayout::new(&m.q_names, &m.v_names)?)?;
        let names: Vec<&str> = w.actuators.iter().map(|a| a.name.as_str()).collect();
        let cmd = rec.channel::<NamedValues>(
            topics::TORQUE_COMMANDED,
            NamedValuesLayout::torques(&names)?,
        )?;
        let applied = rec
            .channel::<NamedValues>(topics::TORQUE_APPLIED, NamedValuesLayout::torques(&names)?)?;
        let pnames: Vec<&str> = w.points.iter().map(|p| p.name.as_str()).collect();
        let contacts = rec.channel::<Contacts>(topics::CONTACTS, Names::new(&pnames)?)?;
        // Every URDF link frame (the first m.frames entries up to the added ones are links),
        // and the body frame of every free object (a frame named as its body, outside the URDF).
        let link_frames: Vec<usize> = (0..m.frames.len())
            .filter(|&f| {
                let fr = &m.frames[f];
                urdf.contains(&format!("name=\"{}\"", fr.name))
                    || fr.body.is_some_and(|b| m.bodies[b].name == fr.name)
            })
            .collect();
        let pairs: Vec<(&str, &str)> = link_frames
            .iter()
            .map(|&f| ("world", m.frames[f].name.as_str()))
            .collect();
        let tf = rec.channel_with_period::<FrameTransforms>(
            topics::TF,
            FramesLayout::new(&pairs)?,
            TF_PERIOD,
        )?;
        let (mut jn, mut joint_q, mut joint_v) = (Vec::new(), Vec::new(), Vec::new());
        for b in &m.bodies {
            if b.joint.nv() == 1 {
                jn.push(b.joint_name.as_str());
                joint_q.push(b.q_idx);
                joint_v.push(b.v_idx);
            }
        }
        let joints = rec.channel_with_period::<JointStates>(
            topics::JOINT_STATES,
            Names::new(&jn)?,
            TF_PERIOD,
        )?;
        let events = rec.channel::<Log>(topics::EVENTS, ())?;
        let desc = rec.channel::<RobotDescription>(topics::ROBOT_DESCRIPTION, ())?;
        rec.write(&desc, 0.0, Description::urdf(urdf))?;
        rec.attach("robot.urdf", "application/xml", urdf.as_bytes())?;
        // Attachments are written through: a disk that is already full shows here.
        rec.attach("resolved.toml", "application/toml", config.as_bytes())?;
        let n = link_frames.len();
        Ok(Self {
            rec: Some(rec),
            time,
            state,
            cmd,
            applied,
            contacts,
            tf,
            joints,
            events,
            osc: None,
            osc_msg: OscOutput::default(),
            plan: None,
            samples: vec![
                ContactSample {
                    active: false,
                    position: Vector3::zeros(),
                    normal: Vector3::z(),
                    force: Vector3::zeros(),
                    distance: 0.0,
                };
                w.points.len()
            ],
            poses: vec![Isometry3::identity(); n],
            buf_q: vec![0.0; joint_q.len()],
            buf_v: vec![0.0; joint_v.len()],
            link_frames,
            joint_q,
            joint_v,
            error: None,
        })
    }

    /// Writes an event at simulated time `t`.
    pub fn event(&mut self, t: f64, level: Level, text: &str) {
        if let Some(rec) = self.rec.as_mut() {
            if let Err(e) = rec.write(&self.events, t, Event::new(level, "ctl.run", text)) {
                self.error.get_or_insert(stopped(t, &e));
            }
        }
    }

    fn record(&mut self, sim: &Simulator, commanded: &[f64]) -> Result<(), LogError> {
        let Some(rec) = self.rec.as_mut() else {
            return Ok(());
        };
        let t = Plant::time(sim);
        let q = sim.q();
        let v = sim.v();
        rec.write(
            &self.time,
            t,
            TimeSample {
                step: sim.steps(),
                wall: 0.0,
            },
        )?;
        rec.write(
            &self.state,
            t,
            StateSample {
                q: q.as_slice(),
                v: v.as_slice(),
            },
        )?;
        rec.write(&self.cmd, t, commanded)?;
        rec.write(&self.applied, t, sim.applied_torques())?;
        let w = sim.world();
        for s in &mut self.samples {
            s.active = false;
            s.force = Vector3::zeros();
        }
        for c in sim.contacts() {
            if let Some(s) = self.samples.get_mut(c.source) {
                s.active = true;
                s.force += c.force;
                s.position = c.position;
                s.normal = c.normal;
                s.distance = c.phi;
            }
        }
        // Points not in contact report their nearest shape, not their last contact (the
        // query only for them: an active point's values are its contact's).
        for (i, s) in self.samples.iter_mut().enumerate() {
            if s.active {
                continue;
            }
            if let Some(g) = sim.nearest(i) {
                s.position = g.point;
                s.normal = g.normal;
                s.distance = g.phi;
            }
        }
        rec.write(&self.contacts, t, &self.samples)?;
        if rec.due(&self.tf, t)? {
            let d = sim.data();
            for (k, &f) in self.link_frames.iter().enumerate() {
                self.poses[k] = jacobian::frame_pose(&w.model, d, f);
            }
            rec.write(&self.tf, t, &self.poses)?;
            for (k, (&iq, &iv)) in self.joint_q.iter().zip(&self.joint_v).enumerate() {
                self.buf_q[k] = q[iq];
                self.buf_v[k] = v[iv];
            }
            rec.write(
                &self.joints,
                t,
                JointSample {
                    position: &self.buf_q,
                    velocity: Some(&self.buf_v),
                    effort: None,
                },
            )?;
        }
        Ok(())
    }

    /// Writes one tick's OSC diagnostics on `/osc` at simulated time `t`.
    pub fn write_osc(&mut self, t: f64, msg: &OscOutput) {
        let sink = (&mut self.rec, &mut self.error);
        write_json(sink, &mut self.osc, OSC_TOPIC, osc_output_layout, t, msg);
    }

    /// Writes a plan on `/c3/plan` at time `t` (when it was taken into use).
    pub fn write_plan(&mut self, t: f64, plan: &PlanRecord) {
        let sink = (&mut self.rec, &mut self.error);
        write_json(sink, &mut self.plan, PLAN_TOPIC, plan_layout, t, plan);
    }

    /// Finishes the file; returns the first error seen, if any.
    pub fn finish(&mut self) -> Option<String> {
        if let Some(rec) = self.rec.take() {
            if let Err(e) = rec.finish() {
                self.error.get_or_insert(format!("finishing the log: {e}"));
            }
        }
        self.error.clone()
    }
}

/// Writes `msg` at time `t` on the JSON channel in `channel`, opened on `topic` with `layout`
/// at the first message. Nothing once logging has stopped; the first error stops it.
fn write_json<T: serde::Serialize>(
    (rec, error): (&mut Option<Recorder>, &mut Option<String>),
    channel: &mut Option<Channel<Json<T>>>,
    topic: &str,
    layout: fn() -> Result<JsonLayout, LogError>,
    t: f64,
    msg: &T,
) {
    if error.is_some() {
        return;
    }
    let Some(rec) = rec.as_mut() else {
        return;
    };
    if let Err(e) = write_lazily(rec, channel, topic, layout, t, msg) {
        *error = Some(stopped(t, &e));
    }
}

/// The text of the error that stopped logging at simulated time `t`. The file keeps what was
/// written before (up to its last complete chunk) and reads back as unfinished.
pub(crate) fn stopped(t: f64, e: &LogError) -> String {
    format!("logging stopped at t = {t:.3} s: {e}")
}

/// Writes `msg` at time `t` on the JSON channel in `channel`, registering it on `topic` with
/// `layout` first if it is not open yet (a channel that only some controllers have, such as
/// `/osc` or `/c3/plan`).
pub(crate) fn write_lazily<T: serde::Serialize>(
    rec: &mut Recorder,
    channel: &mut Option<Channel<Json<T>>>,
    topic: &str,
    layout: fn() -> Result<JsonLayout, LogError>,
    t: f64,
    msg: &T,
) -> Result<(), LogError> {
    let ch = match channel {
        Some(ch) => ch,
        None => channel.insert(rec.channel::<Json<T>>(topic, layout()?)?),
    };
    rec.write(ch, t, msg)?;
    Ok(())
}

use crate::plant::Plant;

impl Observer for RunLogger {
    fn on_step(&mut self, sim: &Simulator, commanded: &[f64]) {
        if self.error.is_some() {
            return;
        }
        if let Err(e) = self.record(sim, commanded) {
            self.error = Some(stopped(Plant::time(sim), &e));
        }
    }

    fn on_tick(&mut self, t: f64, diag: &TickDiagnostics<'_>) {
        let mut msg = std::mem::take(&mut self.osc_msg);
        fill_osc_record(&mut msg, t, diag);
        self.write_osc(t, &msg);
        self.osc_msg = msg;
        if let Some(p) = diag.plan {
            self.write_plan(t, p);
        }
    }
}

/// The `/osc` message of a tick at simulated time `t`: [`fill_osc_output`] with the wall-clock
/// solve time left out, so that a task and seed give a bit-identical log (the summary has the
/// tick-time statistics; the LCM endpoint logs the measured times).
pub(crate) fn fill_osc_record(msg: &mut OscOutput, t: f64, diag: &TickDiagnostics<'_>) {
    fill_osc_output(msg, (t * 1e6).round() as i64, diag);
    msg.qp_output.solve_time = 0.0;
}
