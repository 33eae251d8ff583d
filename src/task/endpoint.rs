//! A task against a robot process over LCM (Diss. 3.4.4, Fig. 3.1; 5.6; architecture.md,
//! "Plant" and "Time"; issue #7):
//!
//! - [`run_endpoint`] (`ctl run TASK --endpoint URL`): the task's controller on its own
//!   real-time clock at the robot's `lcm.control_rate`, on the newest state received
//!   ([`RobotLink`]), every command through the safety supervisor. The MCAP log records what
//!   was received (`/state`, robot time) and sent (`/torque/commanded`, `/torque/sent`), each
//!   tick's timing (`/timing`) and every fault and supervisor transition (`/events`). A
//!   controller with per-tick diagnostics (the OSC controllers,
//!   [`super::controller::Controller::diagnostics`]) publishes them each tick as
//!   `lcmt_osc_output` on the robot's `lcm.diagnostics_channel`, after the command, and the
//!   log records the same message as JSON on `/osc`. Interrupted (Ctrl-C, SIGTERM), it goes
//!   to safe mode (an e-stop: the robot's damping or zero torques) and sends that for
//!   [`SAFE_STOP`] of robot time before it stops, so the robot's last commands are safe ones.
//! - [`serve_sim`] (`ctl serve-sim TASK --endpoint URL`): the simulator as the robot process
//!   ([`RobotServer`]): real time (or `rate` × real time), state published at the robot's
//!   `lcm.state_rate` (2 kHz, as the issue and Cassie's state estimator), the newest torques
//!   applied through the simulator's modelled actuator delay, and zero torque once the newest
//!   command is older than `lcm.safety.input_timeout` (the robot side of the supervisor's
//!   rule). It holds the initial state, publishing it, until the first command arrives (a
//!   robot on its gantry).
//!
//!   **Objects.** Every free `[[world.objects]]` body is published as `lcmt_object_state` on
//!   `lcm.object_channel` at `lcm.object_rate` (10 Hz, the dissertation's motion capture,
//!   5.6.1; `ServeOptions::object_rate`), with or without its twist (`object_pose_only`), also
//!   while holding. [`run_endpoint`]'s plant is the robot's coordinates plus those of the
//!   objects its controller reads (`controller::tracked_objects`), filled from those messages
//!   (`RobotLink`), logged on `/objects` as received; a controller with a slow planner moves it
//!   off the loop (`Controller::use_wall_clock`).
//!
//!   **Publish rate and step.** Every published state is a new simulator state: when the
//!   state rate is above `1 / sim.dt`, serve-sim steps its simulator at
//!   `sim.dt / ceil(sim.dt × state_rate)` (0.5 ms for a 1 ms task at 2 kHz) and publishes after
//!   every step; otherwise it keeps `sim.dt` and publishes every `round(1 / (state_rate dt))`
//!   steps. A 1 ms task therefore runs with half the step over LCM than in-process (SAP's
//!   result converges with the step; the closed-loop tests bound the difference).
//!   The task's `[initial.noise]`, `[[perturbations]]` and `[success]` criteria apply as in
//!   the in-process run ([`super::run::StepMonitor`], the same code); `summary.json` reports
//!   the flight and the success criteria.
//!
//! Time in both is the robot's clock: serve-sim stamps states with simulated time, and the
//! controller uses the newest state's stamp, as dairlib's controllers do.

use super::controller::TickDiagnostics;
use super::run::{
    apply_initial_noise, Ending, FlightSummary, Observer, StepMonitor, SuccessSummary, INTERRUPT,
};
use super::{build_model, build_sim_model, build_world, controller, initial_state, TaskError};
use crate::config::{LoadedTask, SafeModeKind};
use crate::control::osc::diagnostics::REGULARIZATION_COST_NAMES;
use crate::endpoint::lcm::OscOutput;
use crate::endpoint::robot::{
    LinkConfig, LinkStats, RobotLink, RobotServer, ServerConfig, TrackedObject,
};
use crate::endpoint::supervisor::{Event as SupEvent, Rejections, SafeAction, SupervisorConfig};
use crate::log::{
    topics, Event, Json, JsonLayout, Level, Log, NamedValues, NamedValuesLayout, Recorder,
    RecorderOptions, State, StateLayout, StateSample,
};
use crate::plant::Plant;
use crate::sim::Simulator;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// Options of [`serve_sim`].
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Provider URL.
    pub url: String,
    /// Simulated seconds per wall-clock second (1: real time).
    pub rate: f64,
    /// Override of the task's duration (s).
    pub duration: Option<f64>,
    /// How long to hold the initial state waiting for the first command (s).
    pub wait_for_command: f64,
    /// Fault injection: the fraction of state messages not sent (seeded, `sim.seed`).
    pub drop_states: f64,
    /// Fault injection: extra delay of every state message (s).
    pub state_delay: f64,
    /// Fault injection: the fraction of object state messages not sent (seeded, `sim.seed`;
    /// a tracker losing sight of the object).
    pub drop_objects: f64,
    /// Rate of the objects' states (Hz), instead of the robot's `lcm.object_rate`.
    pub object_rate: Option<f64>,
    /// Publish the objects' poses without velocities, as a pose-only tracker (AprilTags) does.
    pub object_pose_only: bool,
}

impl ServeOptions {
    /// Real time, no injected faults, 30 s to wait for the first command.
    pub fn new(url: &str) -> Self {
        Self {
            url: url.to_string(),
            rate: 1.0,
            duration: None,
            wait_for_command: 30.0,
            drop_states: 0.0,
            state_delay: 0.0,
            drop_objects: 0.0,
            object_rate: None,
            object_pose_only: false,
        }
    }
}

/// How a served simulation went (`summary.json` of `ctl serve-sim`).
#[derive(Debug, Clone, Serialize)]
pub struct ServeSummary {
    /// Task name.
    pub task: String,
    /// How it ended.
    pub ending: Ending,
    /// Simulated time reached (s).
    pub duration: f64,
    /// Simulation steps.
    pub steps: u64,
    /// Simulation step used (s): the task's `sim.dt`, divided so that every published state is
    /// a new one (module docs).
    pub dt: f64,
    /// Wall time of the real-time loop (s).
    pub wall_time: f64,
    /// States published.
    pub states_published: u64,
    /// Object states published (`lcmt_object_state`, every free object at `lcm.object_rate`).
    pub object_states_published: u64,
    /// State publish rate actually used (Hz).
    pub state_rate: f64,
    /// Valid commands received.
    pub commands: u64,
    /// Commands rejected.
    pub commands_rejected: u64,
    /// Steps run with zero torque because the newest command was too old.
    pub input_timeout_steps: u64,
    /// Steps that started more than one step late on the wall clock.
    pub late_steps: u64,
    /// State messages dropped by fault injection.
    pub states_dropped: u64,
    /// Object state messages dropped by fault injection.
    pub object_states_dropped: u64,
    /// Final position coordinates, by name.
    pub final_q: std::collections::BTreeMap<String, f64>,
    /// Lowest floating-base height (m), if the robot has one.
    pub min_base_height: Option<f64>,
    /// Faults, in order.
    pub faults: Vec<String>,
    /// Why `run.mcap` is missing or incomplete (None: it is whole), as in `ctl run`'s summary.
    pub log_error: Option<String>,
    /// The longest phase with no robot contact point touching anything, if any.
    pub flight: Option<FlightSummary>,
    /// The task's `[success]` criteria, evaluated over the run (absent without `[success]`).
    pub success: Option<SuccessSummary>,
}

fn link_err(e: crate::endpoint::robot::LinkError) -> TaskError {
    TaskError::Setup(e.to_string())
}

/// Runs the task's simulation as a robot process on `opts.url` (see the module docs).
pub fn serve_sim(
    task: &LoadedTask,
    opts: &ServeOptions,
    observer: &mut dyn Observer,
) -> Result<(ServeSummary, Simulator), TaskError> {
    if !(opts.rate > 0.0 && opts.rate.is_finite()) {
        return Err(TaskError::Setup(format!("rate {} must be > 0", opts.rate)));
    }
    let object_rate = opts.object_rate.unwrap_or(task.robot.lcm.object_rate);
    if !(object_rate > 0.0 && object_rate.is_finite()) {
        return Err(TaskError::Setup(format!(
            "object rate {object_rate} must be > 0"
        )));
    }
    // Substeps so that every published state is a new one (module docs).
    let lcm = &task.robot.lcm;
    let substeps = ((task.task.sim.dt * lcm.state_rate - 1e-9).ceil() as u64).max(1);
    let mut fine = task.clone();
    fine.task.sim.dt = task.task.sim.dt / substeps as f64;
    let task = &fine;
    let m = build_sim_model(task)?;
    let (mut q0, mut v0) = initial_state(task, &m)?;
    let robot = build_model(&task.robot)?;
    let (nq, nv) = (robot.nq, robot.nv);
    if m.q_names[..nq] != robot.q_names[..] || m.v_names[..nv] != robot.v_names[..] {
        return Err(TaskError::Setup(
            "the simulator's model does not start with the robot's coordinates".into(),
        ));
    }
    if let (_, Some(start)) = controller::build_with_start(task, &m.q_names, &m.v_names)? {
        (q0, v0) = start;
    }
    let world = build_world(task, m)?;
    let robot_bodies = world.model.bodies.len() - task.task.world.objects.len();
    apply_initial_noise(task, &world.model, robot_bodies, &mut q0, &mut v0);
    let mut monitor = StepMonitor::new(task, &world, robot_bodies)?;
    let dt = world.dt;
    let floating = world
        .model
        .bodies
        .iter()
        .position(|b| b.joint == crate::model::JointKind::Floating);
    let base_z = floating.map(|b| world.model.bodies[b].q_idx + 6);
    let mut sim = Simulator::new(world, q0, v0).map_err(|e| TaskError::Setup(e.to_string()))?;
    let actuator_names: Vec<String> = task
        .robot
        .actuators
        .iter()
        .map(|a| a.name.clone())
        .collect();
    let mut server = RobotServer::open(ServerConfig {
        url: opts.url.clone(),
        state_channel: lcm.state_channel.clone(),
        input_channel: lcm.input_channel.clone(),
        q_names: robot.q_names.clone(),
        v_names: robot.v_names.clone(),
        actuator_names: actuator_names.clone(),
        renames: lcm.names.clone(),
        input_timeout: lcm.safety.input_timeout,
        object_channel: lcm.object_channel.clone(),
    })
    .map_err(link_err)?;
    let publish_every = ((1.0 / lcm.state_rate / dt).round() as u64).max(1);
    // Every free object, as a motion-capture system reports what it tracks: (name, q, v index).
    let objects: Vec<(String, usize, usize)> = sim.world().model.bodies[robot_bodies..]
        .iter()
        .map(|b| (b.name.clone(), b.q_idx, b.v_idx))
        .collect();
    let object_every = ((1.0 / object_rate / dt).round() as u64).max(1);
    let pose_only = opts.object_pose_only;
    let publish_objects = |server: &mut RobotServer, sim: &Simulator| {
        let (q, v) = (sim.q().as_slice(), sim.v().as_slice());
        for (name, iq, iv) in &objects {
            let v = if pose_only { &[][..] } else { &v[*iv..iv + 6] };
            server.publish_object(sim.time(), name, &q[*iq..iq + 7], v)?;
        }
        Ok::<(), crate::endpoint::robot::LinkError>(())
    };
    let duration = opts.duration.unwrap_or(task.task.duration);
    let n_steps = (duration / dt).round() as u64;
    let mut s = ServeSummary {
        task: task.task.name.clone(),
        ending: Ending::Completed,
        duration: 0.0,
        steps: 0,
        dt,
        wall_time: 0.0,
        states_published: 0,
        object_states_published: 0,
        state_rate: 1.0 / (publish_every as f64 * dt),
        commands: 0,
        commands_rejected: 0,
        input_timeout_steps: 0,
        late_steps: 0,
        states_dropped: 0,
        object_states_dropped: 0,
        final_q: Default::default(),
        min_base_height: None,
        faults: Vec::new(),
        log_error: None,
        flight: None,
        success: None,
    };
    let zeros = vec![0.0; actuator_names.len()];
    let mut commanded = zeros.clone();
    // Hold the initial state until the first command.
    let hold = Instant::now();
    let state_period = Duration::from_secs_f64(1.0 / lcm.state_rate);
    let mut next_publish = hold;
    let object_period = Duration::from_secs_f64(1.0 / object_rate);
    let mut next_object = hold;
    while !server.has_command() {
        if INTERRUPT.load(Ordering::Relaxed) {
            s.ending = Ending::Interrupted;
            return Ok((s, sim));
        }
        if hold.elapsed().as_secs_f64() > opts.wait_for_command {
            return Err(TaskError::Setup(format!(
                "no command on `{}` within {} s",
                lcm.input_channel, opts.wait_for_command
            )));
        }
        if Instant::now() >= next_publish {
            let (q, v) = (sim.q().clone(), sim.v().clone());
            server
                .publish_state(0.0, &q.as_slice()[..nq], &v.as_slice()[..nv], &zeros)
                .map_err(link_err)?;
            next_publish += state_period;
        }
        if Instant::now() >= next_object {
            publish_objects(&mut server, &sim).map_err(link_err)?;
            next_object += object_period;
        }
        server
            .wait(
                next_publish
                    .min(next_object)
                    .saturating_duration_since(Instant::now()),
            )
            .map_err(link_err)?;
    }
    // Fault injection (drop, delay) on the state messages.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(task.task.sim.seed);
    // Its own stream, so that dropping objects leaves the robot states' drops as they were.
    let mut object_rng = rand_chacha::ChaCha8Rng::seed_from_u64(task.task.sim.seed.wrapping_add(1));
    let delay = Duration::from_secs_f64(opts.state_delay.max(0.0));
    type Pending = (Instant, f64, Vec<f64>, Vec<f64>, Vec<f64>);
    let mut delayed: std::collections::VecDeque<Pending> = Default::default();
    let start = Instant::now();
    let mut timed_out = false;
    for k in 0..n_steps {
        if INTERRUPT.load(Ordering::Relaxed) {
            s.ending = Ending::Interrupted;
            s.faults
                .push(format!("interrupted at t = {:.3} s", sim.time()));
            break;
        }
        let due = start + Duration::from_secs_f64(k as f64 * dt / opts.rate);
        let now = Instant::now();
        if now > due + Duration::from_secs_f64(dt / opts.rate) {
            s.late_steps += 1;
        }
        // Take commands as they come until this step is due, then everything waiting.
        loop {
            let left = due.saturating_duration_since(Instant::now());
            server.wait(left).map_err(link_err)?;
            if left.is_zero() {
                break;
            }
        }
        match server.torques() {
            Some(u) => {
                commanded.copy_from_slice(u);
                if timed_out {
                    timed_out = false;
                    s.faults
                        .push(format!("commands resumed at t = {:.4} s", sim.time()));
                }
            }
            None => {
                commanded.copy_from_slice(&zeros);
                s.input_timeout_steps += 1;
                if !timed_out {
                    timed_out = true;
                    s.faults.push(format!(
                        "newest command older than {} s at t = {:.4} s: zero torque",
                        lcm.safety.input_timeout,
                        sim.time()
                    ));
                }
            }
        }
        sim.command(&commanded);
        monitor.before_step(k, dt, &mut sim);
        sim.step();
        sim.update_kinematics();
        monitor.after_step(&sim);
        observer.on_step(&sim, &commanded);
        if let Some(iz) = base_z {
            let z = sim.q()[iz];
            s.min_base_height = Some(s.min_base_height.map_or(z, |h: f64| h.min(z)));
        }
        if !sim.q().iter().chain(sim.v().iter()).all(|x| x.is_finite()) {
            s.ending = Ending::Fault;
            s.faults
                .push(format!("non-finite state at t = {:.4} s", sim.time()));
            break;
        }
        if (k + 1) % publish_every == 0 {
            // The last state is never dropped: it tells the controller the run is over.
            if rng.random::<f64>() < opts.drop_states && k + 1 < n_steps {
                s.states_dropped += 1;
            } else {
                let (q, v) = (sim.q(), sim.v());
                delayed.push_back((
                    Instant::now() + delay,
                    sim.time(),
                    q.as_slice()[..nq].to_vec(),
                    v.as_slice()[..nv].to_vec(),
                    sim.applied_torques().to_vec(),
                ));
            }
        }
        if (k + 1) % object_every == 0 {
            if object_rng.random::<f64>() < opts.drop_objects {
                s.object_states_dropped += 1;
            } else {
                publish_objects(&mut server, &sim).map_err(link_err)?;
            }
        }
        while delayed.front().is_some_and(|d| d.0 <= Instant::now()) {
            if let Some((_, t, q, v, u)) = delayed.pop_front() {
                server.publish_state(t, &q, &v, &u).map_err(link_err)?;
            }
        }
    }
    for (due, t, q, v, u) in delayed {
        std::thread::sleep(due.saturating_duration_since(Instant::now()));
        server.publish_state(t, &q, &v, &u).map_err(link_err)?;
    }
    s.wall_time = start.elapsed().as_secs_f64();
    s.steps = sim.steps();
    s.duration = sim.time();
    s.states_published = server.stats.states;
    s.object_states_published = server.stats.object_states;
    s.commands = server.stats.commands;
    s.commands_rejected = server.stats.rejected;
    s.final_q = robot
        .q_names
        .iter()
        .zip(sim.q().iter())
        .map(|(n, x)| (n.clone(), *x))
        .collect();
    (s.flight, s.success) = monitor.finish(s.ending);
    Ok((s, sim))
}

/// Options of [`run_endpoint`].
#[derive(Debug, Clone)]
pub struct EndpointOptions {
    /// Provider URL.
    pub url: String,
    /// Override of the task's duration (robot time, s).
    pub duration: Option<f64>,
    /// How long to wait for the first state (s).
    pub connect_timeout: f64,
    /// After the supervisor has tripped on a stale state, how long without any state before
    /// the run ends as a fault (s).
    pub lost_timeout: f64,
}

/// Percentiles of a sample (µs).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Percentiles {
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// Largest.
    pub max_us: f64,
}

fn percentiles(v: &mut [f64]) -> Percentiles {
    if v.is_empty() {
        return Percentiles::default();
    }
    v.sort_by(f64::total_cmp);
    let at = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize] * 1e6;
    Percentiles {
        p50_us: at(0.5),
        p99_us: at(0.99),
        max_us: at(1.0),
    }
}

/// How a run against a robot went (`summary.json` of `ctl run --endpoint`).
#[derive(Debug, Clone, Serialize)]
pub struct EndpointSummary {
    /// Task name.
    pub task: String,
    /// How it ended.
    pub ending: Ending,
    /// The provider URL.
    pub endpoint: String,
    /// Robot time of the last state (s).
    pub duration: f64,
    /// Control ticks.
    pub ticks: u64,
    /// Control rate (Hz).
    pub rate: f64,
    /// Wall time (s).
    pub wall_time: f64,
    /// Lateness of each tick's start behind its deadline.
    pub tick_jitter: Percentiles,
    /// Time from a tick's start to its command being sent.
    pub tick_compute: Percentiles,
    /// Ticks that ended after the next tick's deadline.
    pub deadline_misses: u64,
    /// Age of the state each tick used.
    pub state_age: Percentiles,
    /// Age of the oldest tracked object's newest state per tick (µs), when there are any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub object_state_age: Option<Percentiles>,
    /// Link counters.
    pub link: LinkStats,
    /// Rejected state messages by kind.
    pub rejected: Rejections,
    /// Ticks in which the supervisor clamped a torque.
    pub clamped_ticks: u64,
    /// Ticks in safe mode.
    pub safe_mode_ticks: u64,
    /// What tripped safe mode, if it did.
    pub safe_mode: Option<String>,
    /// Faults and supervisor transitions, in order.
    pub faults: Vec<String>,
    /// Why `run.mcap` is missing or incomplete (None: it is whole, or none was asked for).
    pub log_error: Option<String>,
    /// What the controller measured.
    pub controller: Option<serde_json::Value>,
    /// Diagnostics messages (`lcmt_osc_output`) published.
    pub diagnostics_published: u64,
}

fn set(dst: &mut Vec<f64>, src: &[f64]) {
    dst.clear();
    dst.extend_from_slice(src);
}

/// Channel of the OSC's per-tick diagnostics in the MCAP logs (`ctl run` and the endpoint).
pub const OSC_TOPIC: &str = "/osc";

/// The JSON layout of [`OSC_TOPIC`]: dairlib's `lcmt_osc_output` as JSON.
pub fn osc_output_layout() -> Result<JsonLayout, crate::log::LogError> {
    let num = serde_json::json!({"type": "number"});
    JsonLayout::new(
        "dairlib.lcmt_osc_output",
        serde_json::json!({
            "type": "object",
            "properties": {
                "utime": num, "fsm_state": num,
                "qp_output": {"type": "object"},
                "tracking_data_names": {"type": "array"},
                "tracking_costs": {"type": "array"},
                "regularization_costs": {"type": "array"},
                "regularization_cost_names": {"type": "array"},
                "tracking_data": {"type": "array"}
            }
        }),
    )
}

/// Copies a tick's diagnostics into an `lcmt_osc_output` stamped `utime` (µs), reusing the
/// message's buffers (no allocation once it has seen a tick of the same controller).
pub fn fill_osc_output(msg: &mut OscOutput, utime: i64, d: &TickDiagnostics<'_>) {
    let o = d.osc;
    msg.utime = utime;
    msg.fsm_state = d.fsm_state;
    let qp = &mut msg.qp_output;
    qp.solve_time = o.solve_time;
    set(&mut qp.u_sol, &o.u);
    set(&mut qp.lambda_c_sol, &o.lambda_c);
    set(&mut qp.lambda_h_sol, &o.lambda_h);
    set(&mut qp.dv_sol, &o.vdot);
    set(&mut qp.epsilon_sol, &o.epsilon);
    let n = o.objectives.len();
    msg.tracking_data_names.resize_with(n, String::new);
    msg.tracking_costs.resize(n, 0.0);
    msg.tracking_data.resize_with(n, Default::default);
    for (k, od) in o.objectives.iter().enumerate() {
        msg.tracking_data_names[k].clone_from(&od.name);
        msg.tracking_costs[k] = od.cost;
        let td = &mut msg.tracking_data[k];
        td.name.clone_from(&od.name);
        td.is_active = od.active;
        set(&mut td.y, &od.y);
        set(&mut td.y_des, &od.y_des);
        set(&mut td.error_y, &od.error_y);
        set(&mut td.ydot, &od.ydot);
        set(&mut td.ydot_des, &od.ydot_des);
        set(&mut td.error_ydot, &od.error_ydot);
        set(&mut td.yddot_des, &od.yddot_des);
        set(&mut td.yddot_command, &od.yddot_command);
        set(&mut td.yddot_command_sol, &od.yddot_command_sol);
    }
    set(&mut msg.regularization_costs, &o.regularization_costs);
    let names = &mut msg.regularization_cost_names;
    names.resize_with(REGULARIZATION_COST_NAMES.len(), String::new);
    for (dst, src) in names.iter_mut().zip(REGULARIZATION_COST_NAMES) {
        if dst != src {
            *dst = src.to_string();
        }
    }
}

/// One control tick, on `/timing`.
#[derive(Debug, Serialize)]
struct TickRecord {
    jitter_us: f64,
    compute_us: f64,
    state_age_us: f64,
    safe_mode: bool,
    deadline_miss: bool,
}

/// A tracked object's newest state, on `/objects` (in the tick that received it).
#[derive(Debug, Serialize)]
struct ObjectRecord {
    name: String,
    /// `[qw, qx, qy, qz, x, y, z]`.
    position: [f64; 7],
    /// `[wx, wy, wz, vx, vy, vz]`, world frame (differentiated for pose-only messages).
    velocity: [f64; 6],
    /// Age by this host's clock at the tick (µs).
    age_us: f64,
}

struct EndpointLog {
    rec: Recorder,
    objects: crate::log::Channel<Json<ObjectRecord>>,
    state: crate::log::Channel<State>,
    cmd: crate::log::Channel<NamedValues>,
    sent: crate::log::Channel<NamedValues>,
    timing: crate::log::Channel<Json<TickRecord>>,
    osc: crate::log::Channel<Json<OscOutput>>,
    /// `/c3/plan`, opened at the first plan.
    plan: Option<crate::log::Channel<Json<super::tray::PlanRecord>>>,
    events: crate::log::Channel<Log>,
}

impl EndpointLog {
    fn create(
        path: &Path,
        task: &LoadedTask,
        q: &[String],
        v: &[String],
        actuators: &[String],
        config: &str,
    ) -> Result<Self, crate::log::LogError> {
        let mut rec = Recorder::create(path, RecorderOptions::default())?;
        let state = rec.channel::<State>(topics::STATE, StateLayout::new(q, v)?)?;
        let cmd = rec.channel::<NamedValues>(
            topics::TORQUE_COMMANDED,
            NamedValuesLayout::torques(actuators)?,
        )?;
        let sent =
            rec.channel::<NamedValues>("/torque/sent", NamedValuesLayout::torques(actuators)?)?;
        let num = serde_json::json!({"type": "number"});
        let boolean = serde_json::json!({"type": "boolean"});
        let timing = rec.channel::<Json<TickRecord>>(
            "/timing",
            JsonLayout::new(
                "ctl.TickTiming",
                serde_json::json!({
                    "type": "object",
                    "properties": {
                        "jitter_us": num, "compute_us": num, "state_age_us": num,
                        "safe_mode": boolean, "deadline_miss": boolean
                    }
                }),
            )?,
        )?;
        let osc = rec.channel::<Json<OscOutput>>(OSC_TOPIC, osc_output_layout()?)?;
        let numbers = serde_json::json!({"type": "array", "items": num});
        let objects = rec.channel::<Json<ObjectRecord>>(
            "/objects",
            JsonLayout::new(
                "ctl.ObjectState",
                serde_json::json!({
                    "type": "object",
                    "properties": {
                        "name": {"type": "string"}, "position": numbers, "velocity": numbers,
                        "age_us": num
                    }
                }),
            )?,
        )?;
        let events = rec.channel::<Log>(topics::EVENTS, ())?;
        rec.attach(
            "robot.urdf",
            "application/xml",
            task.robot.urdf_text.as_bytes(),
        )?;
        // Attachments are written through: a disk that is already full stops the run here,
        // before the robot is controlled.
        rec.attach("resolved.toml", "application/toml", config.as_bytes())?;
        Ok(Self {
            rec,
            objects,
            state,
            cmd,
            sent,
            timing,
            osc,
            plan: None,
            events,
        })
    }

    fn event(&mut self, t: f64, level: Level, text: &str) -> Result<(), crate::log::LogError> {
        self.rec
            .write(&self.events, t, Event::new(level, "ctl.endpoint", text))
            .map(|_| ())
    }
}

/// The plant coordinates of a run against a robot: the robot's (`q_robot`, `v_robot`), then
/// those of each `[[world.objects]]` body the controller reads
/// ([`controller::tracked_objects`]), named as in the simulator (`tray_qw .. tray_vz`), with
/// where each object's coordinates start.
#[allow(clippy::type_complexity)]
fn endpoint_coordinates(
    task: &LoadedTask,
    q_robot: &[String],
    v_robot: &[String],
) -> Result<(Vec<String>, Vec<String>, Vec<TrackedObject>), TaskError> {
    let (mut q, mut v) = (q_robot.to_vec(), v_robot.to_vec());
    let wanted = controller::tracked_objects(task);
    if wanted.is_empty() {
        return Ok((q, v, Vec::new()));
    }
    let sim = build_sim_model(task)?;
    let mut objects = Vec::new();
    for name in wanted {
        let Some(b) = sim.bodies.iter().find(|b| b.name == name) else {
            return Err(TaskError::Setup(format!(
                "the controller reads object `{name}`, which is not in [[world.objects]]"
            )));
        };
        objects.push(TrackedObject {
            name,
            q_index: q.len(),
            v_index: v.len(),
        });
        q.extend_from_slice(&sim.q_names[b.q_idx..b.q_idx + 7]);
        v.extend_from_slice(&sim.v_names[b.v_idx..b.v_idx + 6]);
    }
    Ok((q, v, objects))
}

/// How long a run against a robot that is interrupted (Ctrl-C, SIGTERM) sends safe-mode
/// torques (the robot's `safe_action`, damping or zero) before it stops, in robot time (s).
pub const SAFE_STOP: f64 = 0.5;

/// Runs the task's controller against a robot process (see the module docs). `log` is the
/// MCAP file to write, if any; `config` the resolved task TOML attached to it.
pub fn run_endpoint(
    task: &LoadedTask,
    opts: &EndpointOptions,
    log: Option<&Path>,
    config: &str,
) -> Result<EndpointSummary, TaskError> {
    let m = build_model(&task.robot)?;
    let (q_names, v_names, link_objects) = endpoint_coordinates(task, &m.q_names, &m.v_names)?;
    let (mut ctrl, _) = controller::build_with_start(task, &q_names, &v_names)?;
    ctrl.use_wall_clock();
    let lcm = &task.robot.lcm;
    let acts = &task.robot.actuators;
    let actuator_names: Vec<String> = acts.iter().map(|a| a.name.clone()).collect();
    let actuated_v = acts
        .iter()
        .map(|a| m.joint_v_index(&a.joint))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| TaskError::Setup(e.to_string()))?;
    let safety = &lcm.safety;
    let mut link = RobotLink::open(
        LinkConfig {
            url: opts.url.clone(),
            state_channel: lcm.state_channel.clone(),
            input_channel: lcm.input_channel.clone(),
            estop_channel: lcm.estop_channel.clone(),
            control_channel: lcm.control_channel.clone(),
            q_names: q_names.clone(),
            v_names: v_names.clone(),
            actuator_names: actuator_names.clone(),
            actuated_v,
            renames: lcm.names.clone(),
            object_channel: lcm.object_channel.clone(),
            objects: link_objects.clone(),
            object_timeout: lcm.safety.object_timeout,
        },
        SupervisorConfig {
            u_min: acts.iter().map(|a| a.torque_min()).collect(),
            u_max: acts.iter().map(|a| a.u_max).collect(),
            max_joint_velocity: safety.max_joint_velocity,
            joint_velocity_limits: acts.iter().map(|a| a.velocity_limit).collect(),
            velocity_trip_ticks: safety.velocity_trip_ticks,
            state_timeout: safety.state_timeout,
            safe: match safety.safe_mode {
                SafeModeKind::Damping => SafeAction::Damping(vec![safety.damping; acts.len()]),
                SafeModeKind::Zero => SafeAction::Zero,
            },
        },
    )
    .map_err(link_err)?;
    let mut rec = match log {
        Some(p) => Some(
            EndpointLog::create(p, task, &q_names, &v_names, &actuator_names, config)
                .map_err(|e| TaskError::Setup(format!("log: {e}")))?,
        ),
        None => None,
    };
    link.wait_for_state(Duration::from_secs_f64(opts.connect_timeout))
        .map_err(link_err)?;
    let duration = opts.duration.unwrap_or(task.task.duration);
    let period = Duration::from_secs_f64(1.0 / lcm.control_rate);
    let mut s = EndpointSummary {
        task: task.task.name.clone(),
        ending: Ending::Completed,
        endpoint: opts.url.clone(),
        duration: 0.0,
        ticks: 0,
        rate: lcm.control_rate,
        wall_time: 0.0,
        tick_jitter: Percentiles::default(),
        tick_compute: Percentiles::default(),
        deadline_misses: 0,
        state_age: Percentiles::default(),
        object_state_age: None,
        link: LinkStats::default(),
        rejected: Rejections::default(),
        clamped_ticks: 0,
        safe_mode_ticks: 0,
        safe_mode: None,
        faults: Vec::new(),
        log_error: None,
        controller: None,
        diagnostics_published: 0,
    };
    let mut osc_msg = OscOutput::default();
    let (mut jitter, mut compute, mut ages) = (Vec::new(), Vec::new(), Vec::new());
    let mut object_ages = Vec::new();
    let mut commanded = vec![0.0; actuator_names.len()];
    let mut log_error: Option<String> = None;
    // Robot time at which an interrupted run stops, once interrupted.
    let mut stop_at: Option<f64> = None;
    let start = Instant::now();
    let mut next = start;
    let mut last_states = 0;
    let mut last_objects = 0;
    loop {
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        }
        let tick = Instant::now();
        let late = tick.saturating_duration_since(next).as_secs_f64();
        if let Err(e) = link.poll() {
            s.ending = Ending::Fault;
            s.faults.push(e.to_string());
            break;
        }
        let t = link.time();
        if INTERRUPT.load(Ordering::Relaxed) && stop_at.is_none() {
            // Ctrl-C / SIGTERM: safe mode (the robot's damping or zero torques), sent for
            // SAFE_STOP before the loop ends, so that the robot's last commands are safe ones
            // and not tracking torques it would hold until its own input timeout.
            s.ending = Ending::Interrupted;
            s.faults.push(format!("interrupted at t = {t:.3} s"));
            link.supervisor_mut()
                .estop(t, "interrupted (Ctrl-C or SIGTERM)");
            stop_at = Some(t + SAFE_STOP);
        }
        if t >= duration - 1e-9 || stop_at.is_some_and(|end| t >= end) {
            break;
        }
        let age = link.state_age().unwrap_or(f64::INFINITY);
        if age > opts.lost_timeout {
            s.ending = Ending::Fault;
            s.faults.push(format!(
                "no state for {age:.2} s: the robot process stopped?"
            ));
            break;
        }
        let u = ctrl.tick(link.observation());
        commanded.copy_from_slice(u);
        let sent = match link.send(&commanded) {
            Ok(x) => x.to_vec(),
            Err(e) => {
                s.ending = Ending::Fault;
                s.faults.push(e.to_string());
                break;
            }
        };
        let done = Instant::now();
        let took = (done - tick).as_secs_f64();
        next += period;
        let miss = done > next;
        if miss {
            s.deadline_misses += 1;
            next = done; // skip the missed ticks, no burst to catch up
        }
        let diag = ctrl.diagnostics();
        if let Some(d) = &diag {
            fill_osc_output(&mut osc_msg, link.state_utime(), d);
            if let Err(e) = link.publish(&lcm.diagnostics_channel, &osc_msg) {
                s.ending = Ending::Fault;
                s.faults.push(e.to_string());
                break;
            }
            s.diagnostics_published += 1;
        }
        s.ticks += 1;
        jitter.push(late);
        compute.push(took);
        ages.push(age);
        if let Some(a) = link.object_ages().flatten().reduce(f64::max) {
            object_ages.push(a);
        }
        let events: Vec<SupEvent> = link.supervisor_mut().take_events().collect();
        let safe = link.supervisor().safe_mode().is_some();
        for e in &events {
            let text = match e {
                SupEvent::Tripped { t, fault } => format!("safe mode at t = {t:.4} s: {fault}"),
                SupEvent::Cleared { t } => format!("safe mode cleared at t = {t:.4} s"),
                SupEvent::Ignored { t, what } => format!("at t = {t:.4} s: {what}"),
            };
            s.faults.push(text);
        }
        if let Some(r) = rec.as_mut() {
            let res = (|| -> Result<(), crate::log::LogError> {
                let obs = link.observation();
                if link.stats.object_states != last_objects {
                    for (o, age) in link_objects.iter().zip(link.object_ages()) {
                        let mut rec = ObjectRecord {
                            name: o.name.clone(),
                            position: [0.0; 7],
                            velocity: [0.0; 6],
                            age_us: age.unwrap_or(f64::INFINITY) * 1e6,
                        };
                        let (iq, iv) = (o.q_index, o.v_index);
                        rec.position.copy_from_slice(&obs.q.as_slice()[iq..iq + 7]);
                        rec.velocity.copy_from_slice(&obs.v.as_slice()[iv..iv + 6]);
                        r.rec.write(&r.objects, t, &rec)?;
                    }
                }
                if link.stats.states != last_states {
                    r.rec.write(
                        &r.state,
                        t,
                        StateSample {
                            q: obs.q.as_slice(),
                            v: obs.v.as_slice(),
                        },
                    )?;
                }
                r.rec.write(&r.cmd, t, &commanded[..])?;
                r.rec.write(&r.sent, t, &sent[..])?;
                r.rec.write(
                    &r.timing,
                    t,
                    &TickRecord {
                        jitter_us: late * 1e6,
                        compute_us: took * 1e6,
                        state_age_us: age * 1e6,
                        safe_mode: safe,
                        deadline_miss: miss,
                    },
                )?;
                if diag.is_some() {
                    r.rec.write(&r.osc, t, &osc_msg)?;
                }
                if let Some(p) = diag.as_ref().and_then(|d| d.plan) {
                    use super::logging::{plan_layout, write_lazily, PLAN_TOPIC};
                    write_lazily(&mut r.rec, &mut r.plan, PLAN_TOPIC, plan_layout, t, p)?;
                }
                let n = s.faults.len();
                for f in &s.faults[n - events.len()..] {
                    r.event(t, Level::Warning, f)?;
                }
                Ok(())
            })();
            if let Err(e) = res {
                // The first error stops logging, as in `ctl run` (the recorder, dropped,
                // finishes the file as far as it can); the control loop goes on.
                log_error.get_or_insert(super::logging::stopped(t, &e));
                rec = None;
            }
        }
        last_states = link.stats.states;
        last_objects = link.stats.object_states;
    }
    s.wall_time = start.elapsed().as_secs_f64();
    s.duration = link.time();
    s.tick_jitter = percentiles(&mut jitter);
    s.tick_compute = percentiles(&mut compute);
    s.state_age = percentiles(&mut ages);
    if !object_ages.is_empty() {
        s.object_state_age = Some(percentiles(&mut object_ages));
    }
    s.link = link.stats;
    let sup = link.supervisor();
    s.rejected = sup.rejected;
    s.clamped_ticks = sup.clamped_ticks;
    s.safe_mode_ticks = sup.safe_ticks;
    s.safe_mode = sup.safe_mode().map(|f| f.to_string());
    s.controller = ctrl.report();
    if let Some(mut r) = rec {
        let t = s.duration.max(0.0);
        let _ = r.event(t, Level::Info, &format!("run ended: {:?}", s.ending));
        if let Err(e) = r.rec.finish() {
            log_error.get_or_insert(format!("finishing the log: {e}"));
        }
    }
    s.log_error = log_error;
    Ok(s)
}
