//! The Cassie jumping controller (Diss. 4.5): a time-based FSM CROUCH / FLIGHT / LAND at the
//! reference trajectory's mode switch times, OSC objectives whose targets are the objectives'
//! own outputs along the full-order DIRCON trajectory (forward kinematics, 4.5.1: pelvis
//! position and orientation, feet relative to the pelvis, hip yaw and toe angles of Table 4.1),
//! per-state active objectives and contacts (Fig. 4.9), the loop closures always, and the
//! impact-invariant projection (Diss. (4.4)-(4.12)) around the landing, in one of the three
//! modes of 4.3.1.
//!
//! * **Targets.** At time `t` the trajectory's state `(q, v, v̇)` (cubic Hermite per mode, in
//!   the controller model's coordinates, quaternion normalised) is pushed through the
//!   controller model's kinematics; each objective's reference is `y(q)`, `J_y v`,
//!   `J_y v̇ + J̇_y v` ([`Objective::output_at`]). After the trajectory's end the final state
//!   is held with zero velocity.
//! * **Timing.** The FSM switches FLIGHT → LAND at the trajectory's impact time plus
//!   `landing_offset` (the transition-time perturbation of 4.5.2); the projection's window is
//!   centred on that switch. `impact_window = 0` is the controller without projection.
//! * **Flight preview** (`flight_preview`, default 0, not in the dissertation): in FLIGHT the
//!   targets are the reference's at `t + flight_preview`, held at the impact time, so a leg
//!   tuck that the motors' torque-speed curve makes slower than the reference starts earlier
//!   (the box jump, tasks/box_jump.toml).
//! * **Projection.** `J_y` stacks the objectives active at the tick, `J_λ` the 4 toe points
//!   (all contacts after landing) and the loop closures, `J_h` the loop closures (active before
//!   and after, footnote 5).
//! * **Metrics** (`summary.json` → `controller`): the input cost `J_u = ∫ uᵀ W_u u dt` of Diss.
//!   (4.17) over the whole run (commanded torques, `W_u` of the gains file); the peak combined
//!   knee motor torque `|u_knee_left + u_knee_right|` within ±50 ms of the landing switch, and
//!   within the 50 ms after it (Fig. 4.11); the final feet-midpoint and pelvis position errors against the reference's final
//!   state; OSC tick times.

use super::controller::Controller;
use super::osc::{solve_to_plant, ImpactProjection};
use super::{build_model, CoordinateMap, TaskError};
use crate::config::LoadedTask;
use crate::config::RobotConfig;
use crate::control::fsm::{Fsm, FsmSpec};
use crate::control::osc::impact_invariant::{Capacity, ImpactInvariant, ImpactMode, ImpactTiming};
use crate::control::osc::objective::{Evaluated, Objective, ObjectiveKind, Reference};
use crate::control::osc::qp::OscQpSolver;
use crate::control::osc::{Osc, TickInput};
use crate::model::constraints::BodyPoint;
use crate::model::{kinematics, Data, Model};
use crate::plant::Observation;
use crate::reference::trajectory::{StateMap, StateSample, Trajectory};
use crate::sim::actuator::Motor;
use nalgebra::{DMatrix, DVector, Vector3};

/// Half-width of the window around the landing switch in which the knee torque peak is taken
/// (Fig. 4.11), s.
const KNEE_WINDOW: f64 = 0.05;

/// The jumping controller.
#[derive(Debug)]
pub struct JumpController {
    osc: Osc,
    traj: Trajectory,
    traj_map: StateMap,
    sample: StateSample,
    ref_data: Data,
    ref_q: DVector<f64>,
    ref_v: DVector<f64>,
    ref_vdot: DVector<f64>,
    /// Evaluation workspace per objective, at the reference state.
    ref_evals: Vec<Evaluated>,
    ref_scratch: DMatrix<f64>,
    /// Every objective's reference at the current tick (also for inactive ones).
    refs: Vec<Reference>,
    fsm: Fsm,
    /// Per FSM state id: which objectives / contacts are active.
    state_objectives: Vec<Vec<bool>>,
    state_contacts: Vec<Vec<bool>>,
    map: CoordinateMap,
    /// Outputs measured on the robot's full model (`output_model = "robot"`).
    robot_outputs: Option<super::osc::RobotOutputs>,
    q: DVector<f64>,
    v: DVector<f64>,
    input: TickInput,
    impact: ImpactInvariant,
    landing: f64,
    /// The FSM entry of the flight phase (the one that ends at the landing switch), also its
    /// trajectory mode index.
    flight_entry: usize,
    /// The trajectory's (last) impact time, s.
    impact_time: f64,
    /// Preview of the FLIGHT targets (`flight_preview`), s.
    flight_preview: f64,
    /// The projection's buffers (J_λ: the 4 toe points + rods, J_h: the rods).
    projection: ImpactProjection,
    to_plant: Vec<Option<usize>>,
    u: Vec<f64>,
    mode: ImpactMode,
    window: f64,
    dt_tick: f64,
    w_input: f64,
    input_cost: f64,
    /// Plant actuator indices of the two knee motors.
    knees: Option<(usize, usize)>,
    knee_peak: f64,
    knee_peak_time: f64,
    knee_peak_after: f64,
    /// Toe frames (feet midpoint) and pelvis, for the landing errors.
    toes: [BodyPoint; 2],
    pelvis: BodyPoint,
    feet_error: Vector3<f64>,
    /// The objectives tracking a foot relative to the pelvis in FLIGHT (name, index).
    foot_objectives: Vec<(String, usize)>,
    /// Their errors `y_des - y` on the last FLIGHT tick, i.e. at the landing switch.
    flight_end_errors: Vec<[f64; 3]>,
    pelvis_error: Vector3<f64>,
    ref_feet_final: Vector3<f64>,
    ref_pelvis_final: Vector3<f64>,
    /// Knots where the reference's input exceeds the plant's torque-speed curve.
    infeasible: Vec<TorqueSpeedViolation>,
    failures: u64,
    tick_times: super::timing::TickTimes,
    qp: OscQpSolver,
}

/// Builds the jumping controller of `task` (kind "osc", reference "jump") for a plant with
/// coordinates `q_names`, `v_names` and actuators `actuators` (plant order, (name, joint)).
pub fn build(
    task: &LoadedTask,
    q_names: &[String],
    v_names: &[String],
    actuators: &[(String, String)],
) -> Result<JumpController, TaskError> {
    let setup = TaskError::Setup;
    let (cfg, g) = super::osc::osc_sections(task)?;
    let (file, traj) = super::osc::load_trajectory(task, cfg)?;
    let robot = task.controller_model();
    let m: Model = build_model(robot)?;
    let merr = |e: crate::model::ModelError| setup(format!("{}: {e}", robot.source.display()));
    let objectives = super::osc::build_objectives(&m, robot, cfg, g)?;
    let contacts = super::osc::build_contacts(&m, robot, &cfg.contacts)?;
    let holonomic = super::osc::build_loop_closures(&m, robot)?;

    // The FSM: the trajectory's modes, the landing switch shifted by `landing_offset`.
    let names: Vec<&str> = traj.modes().iter().map(|md| md.name.as_str()).collect();
    let mut switches = traj.switch_times().to_vec();
    let impact = *traj
        .impact_times()
        .last()
        .ok_or_else(|| setup(format!("trajectory `{file}` has no impact")))?;
    let landing = impact + cfg.landing_offset;
    let k_land = switches
        .iter()
        .position(|&s| s == impact)
        .ok_or_else(|| setup("the impact is not a mode switch".into()))?;
    switches[k_land] = landing;
    if switches.windows(2).any(|w| w[1] <= w[0]) || switches.first().is_some_and(|&s| s <= 0.0) {
        return Err(setup(format!(
            "landing_offset {} s moves the landing switch outside the flight phase",
            cfg.landing_offset
        )));
    }
    let mut spec = FsmSpec::from_switch_times(&names, traj.start_time(), &switches, None, None);
    spec.states[k_land + 1].impact_on_entry = true;
    let fsm = Fsm::new(&spec).map_err(|e| setup(e.to_string()))?;
    let mut state_objectives = Vec::new();
    let mut state_contacts = Vec::new();
    for state in fsm.state_names() {
        let (obj, con) = match cfg.states.get(state) {
            Some(s) => (
                cfg.objectives
                    .iter()
                    .map(|o| s.objectives.contains(o))
                    .collect(),
                cfg.contacts
                    .iter()
                    .map(|c| s.contacts.contains(c))
                    .collect(),
            ),
            None => (vec![true; objectives.len()], vec![true; contacts.len()]),
        };
        state_objectives.push(obj);
        state_contacts.push(con);
    }

    // Impact handling: T = 0 is the controller without projection.
    let (impact_settings, window) = super::osc::impact_settings(g, cfg)?;
    let mode = impact_settings.mode;
    let nv = m.nv;
    let ny: usize = objectives.iter().map(Objective::dim).sum();
    let nl = 3 * contacts.len() + holonomic.len();
    let nh = holonomic.len();
    let impact_ii = ImpactInvariant::new(
        impact_settings,
        Capacity {
            nv,
            max_ny: ny,
            max_nlambda: nl,
            max_nh: nh,
        },
    )
    .map_err(|e| setup(e.to_string()))?;

    let names: Vec<String> = actuators.iter().map(|(n, _)| n.clone()).collect();
    let (acts, to_plant) = super::osc::osc_actuators(robot, &m, &names)?;
    // Feet relative to the pelvis (Table 4.1 y_L, y_R): the relative point objectives of FLIGHT.
    let foot_objectives: Vec<(String, usize)> = objectives
        .iter()
        .enumerate()
        .filter(|(k, o)| {
            let relative = matches!(&o.kind, ObjectiveKind::Translational { relative_to, .. } if !relative_to.is_empty());
            relative && state_objectives[k_land][*k]
        })
        .map(|(k, o)| (o.name.clone(), k))
        .collect();
    let settings = super::osc::osc_settings(g, cfg, nv);
    let w_input = settings.w_input;
    let map = CoordinateMap::new(q_names, v_names, &m)?;
    let robot_outputs = super::osc::RobotOutputs::build(task, cfg, g, q_names, v_names)?;
    let traj_map = traj.state_map_for(&m).map_err(|e| setup(e.to_string()))?;
    let knee = |j: &str| actuators.iter().position(|(_, joint)| joint == j);
    let knees = knee("knee_left").zip(knee("knee_right"));
    let toe = |f: &str| BodyPoint::new(&m, f, &Vector3::zeros()).map_err(merr);
    let toes = [toe("toe_left")?, toe("toe_right")?];
    let pelvis = toe("pelvis")?;
    let refs = objectives
        .iter()
        .map(|o| Reference {
            y: DVector::zeros(o.output_len()),
            ydot: DVector::zeros(o.dim()),
            yddot: DVector::zeros(o.dim()),
        })
        .collect();

    let nobj = objectives.len();
    let nc = contacts.len();
    let sample = StateSample::new(&traj_map);
    let infeasible = if task.task.sim.torque_speed {
        torque_speed_violations(&traj, &task.robot)
    } else {
        Vec::new()
    };
    let mut c = JumpController {
        ref_data: Data::new(&m),
        ref_q: DVector::zeros(m.nq),
        ref_v: DVector::zeros(nv),
        ref_vdot: DVector::zeros(nv),
        ref_evals: objectives.iter().map(|o| o.workspace(nv)).collect(),
        ref_scratch: DMatrix::zeros(6, nv),
        refs,
        q: DVector::zeros(m.nq),
        v: DVector::zeros(nv),
        osc: Osc::new(m, settings, objectives, contacts, holonomic, acts),
        traj,
        traj_map,
        sample,
        fsm,
        state_objectives,
        state_contacts,
        map,
        robot_outputs,
        input: TickInput {
            references: vec![None; nobj],
            weight_scale: vec![1.0; nobj],
            kd_scale: vec![1.0; nobj],
            vel_err: vec![None; nobj],
            contacts_active: vec![false; nc],
            lambda_des: vec![],
        },
        impact: impact_ii,
        landing,
        flight_entry: k_land,
        impact_time: impact,
        flight_preview: cfg.flight_preview,
        projection: ImpactProjection::new(nv, ny, nc, nh),
        to_plant,
        u: vec![0.0; actuators.len()],
        mode,
        window,
        dt_tick: 1.0 / cfg.rate,
        w_input,
        input_cost: 0.0,
        knees,
        knee_peak: 0.0,
        knee_peak_time: f64::NAN,
        knee_peak_after: 0.0,
        toes,
        pelvis,
        feet_error: Vector3::zeros(),
        flight_end_errors: vec![[f64::NAN; 3]; foot_objectives.len()],
        foot_objectives,
        pelvis_error: Vector3::zeros(),
        ref_feet_final: Vector3::zeros(),
        ref_pelvis_final: Vector3::zeros(),
        failures: 0,
        infeasible,
        tick_times: super::timing::TickTimes::new(),
        qp: OscQpSolver::new().map_err(|e| setup(e.to_string()))?,
    };
    // The reference's final feet midpoint and pelvis position (landing errors).
    let t_end = c.traj.end_time();
    c.reference_state(t_end);
    let d = &c.ref_data;
    c.ref_feet_final = (c.toes[0].position(d) + c.toes[1].position(d)) * 0.5;
    c.ref_pelvis_final = c.pelvis.position(d);
    Ok(c)
}

impl JumpController {
    /// The landing switch time (nominal impact + offset), s.
    pub fn landing_time(&self) -> f64 {
        self.landing
    }

    /// The trajectory being tracked.
    pub fn trajectory(&self) -> &Trajectory {
        &self.traj
    }

    /// Every objective's reference (name, y, ẏ, ÿ) at time `t`, from the trajectory's state by
    /// forward kinematics (what the OSC tracks at `t` when the objective is active).
    pub fn references_at(&mut self, t: f64) -> Vec<(String, Reference)> {
        self.reference_state(t);
        let names = self.osc.objectives.iter().map(|o| o.name.clone());
        names.zip(self.refs.iter().cloned()).collect()
    }

    /// The FSM.
    pub fn fsm(&self) -> &Fsm {
        &self.fsm
    }

    /// The trajectory's state at `t` in the controller model (held after its end), its
    /// kinematics in `ref_data` and every objective's reference in `refs`.
    fn reference_state(&mut self, t: f64) {
        self.reference_state_in(t, None);
    }

    /// [`Self::reference_state`], evaluated in trajectory mode `mode` if given (clamped to its
    /// interval) instead of the mode active at `t`.
    fn reference_state_in(&mut self, t: f64, mode: Option<usize>) {
        let end = self.traj.end_time();
        match mode {
            Some(k) => {
                self.traj
                    .eval_state_in_mode(k, &self.traj_map, t.min(end), &mut self.sample)
            }
            None => self
                .traj
                .eval_state(&self.traj_map, t.min(end), &mut self.sample),
        }
        self.ref_q.copy_from(&self.sample.q);
        self.ref_v.copy_from(&self.sample.v);
        self.ref_vdot.copy_from(&self.sample.vdot);
        if t > end {
            self.ref_v.fill(0.0);
            self.ref_vdot.fill(0.0);
        }
        // Normalise the spline's quaternion (the controller model is floating).
        let n = self.ref_q.rows(0, 4).norm();
        if n > 0.0 {
            for k in 0..4 {
                self.ref_q[k] /= n;
            }
        }
        kinematics::forward_velocity(
            &self.osc.model,
            &mut self.ref_data,
            &self.ref_q,
            &self.ref_v,
        );
        for (k, o) in self.osc.objectives.iter().enumerate() {
            o.output_at(
                &self.osc.model,
                &self.ref_data,
                &self.ref_q,
                &self.ref_v,
                &self.ref_vdot,
                &mut self.ref_evals[k],
                &mut self.ref_scratch,
                &mut self.refs[k],
            );
        }
    }

    fn tick_inner(&mut self, obs: &Observation) {
        let t = obs.t;
        self.map.apply(&obs.q, &obs.v, &mut self.q, &mut self.v);
        let phase = self.fsm.advance(t, &[]);
        let state = phase.state.0;
        // In FLIGHT the targets may be taken `flight_preview` ahead, in the flight mode (held
        // at its end, the impact).
        if phase.entry == self.flight_entry && self.flight_preview > 0.0 {
            let t_ref = (t + self.flight_preview).min(self.impact_time);
            self.reference_state_in(t_ref, Some(self.flight_entry));
        } else {
            self.reference_state(t);
        }
        for k in 0..self.osc.objectives.len() {
            let active = self.state_objectives[state][k];
            match (&mut self.input.references[k], active) {
                (Some(r), true) => r.clone_from(&self.refs[k]),
                (slot, true) => *slot = Some(self.refs[k].clone()),
                (slot, false) => *slot = None,
            }
        }
        for (i, a) in self.state_contacts[state].iter().enumerate() {
            self.input.contacts_active[i] = *a;
        }
        self.osc.update(&self.q, &self.v, &self.input);
        if let Some(ro) = &mut self.robot_outputs {
            ro.apply(&mut self.osc, obs, &self.input);
        }

        // Impact-invariant projection around the landing switch.
        let timing = ImpactTiming {
            t,
            t_impact: self.fsm.nearest_impact(t),
            distance: None,
        };
        self.projection.apply(
            &self.osc,
            &mut self.impact,
            &timing,
            &self.osc.contacts,
            &self.v,
            &mut self.input,
        );

        self.osc.build(&self.v, &self.input);
        if !solve_to_plant(
            &mut self.osc,
            &mut self.qp,
            &self.input,
            &self.to_plant,
            &mut self.u,
        ) {
            self.failures += 1;
        }

        // Metrics.
        self.input_cost += self.w_input * self.u.iter().map(|x| x * x).sum::<f64>() * self.dt_tick;
        if let Some((l, r)) = self.knees {
            if (t - self.landing).abs() <= KNEE_WINDOW {
                let s = (self.u[l] + self.u[r]).abs();
                if s > self.knee_peak {
                    self.knee_peak = s;
                    self.knee_peak_time = t;
                }
                if t >= self.landing {
                    self.knee_peak_after = self.knee_peak_after.max(s);
                }
            }
        }
        if phase.entry == self.flight_entry {
            let diag = self.osc.diagnostics();
            for (e, (_, k)) in self.flight_end_errors.iter_mut().zip(&self.foot_objectives) {
                e.copy_from_slice(&diag.objectives[*k].error_y[..3]);
            }
        }
        let d = self.osc.data();
        let feet = (self.toes[0].position(d) + self.toes[1].position(d)) * 0.5;
        self.feet_error = feet - self.ref_feet_final;
        self.pelvis_error = self.pelvis.position(d) - self.ref_pelvis_final;
    }
}

impl Controller for JumpController {
    fn tick(&mut self, obs: &Observation) -> &[f64] {
        let start = std::time::Instant::now();
        self.tick_inner(obs);
        self.tick_times.record(start.elapsed().as_secs_f64());
        &self.u
    }

    fn report(&self) -> Option<serde_json::Value> {
        let f = |v: &Vector3<f64>| [v.x, v.y, v.z];
        Some(serde_json::json!({
            "impact_mode": format!("{:?}", self.mode),
            "impact_window": self.window,
            "landing_switch_time": self.landing,
            "input_cost": self.input_cost,
            "knee_torque_peak_at_landing": self.knee_peak,
            "knee_torque_peak_after_landing": self.knee_peak_after,
            "knee_torque_peak_time": if self.knee_peak_time.is_finite() { Some(self.knee_peak_time) } else { None },
            "landing_feet_error": f(&self.feet_error),
            "landing_feet_error_xy": (self.feet_error.x.powi(2) + self.feet_error.y.powi(2)).sqrt(),
            "final_pelvis_error": f(&self.pelvis_error),
            "flight_end_foot_errors": self.foot_objectives.iter().zip(&self.flight_end_errors).map(|((n, _), e)| serde_json::json!({ "objective": n, "error": e })).collect::<Vec<_>>(),
            "reference_torque_speed_violations": self.infeasible.len(),
            "reference_worst_torque_speed_violation": self.infeasible.iter().max_by(|a, b| (a.torque.abs() - a.limit).total_cmp(&(b.torque.abs() - b.limit))),
            "qp_failures": self.failures,
            "qp_fallbacks_to_clarabel": self.qp.fallbacks,
            "osc_tick": self.tick_times.stats(),
        }))
    }

    fn diagnostics(&self) -> Option<super::controller::TickDiagnostics<'_>> {
        let fsm_state = self.fsm.current().map_or(-1, |p| p.state.0 as i32);
        let osc = self.osc.diagnostics();
        Some(super::controller::TickDiagnostics {
            fsm_state,
            osc,
            plan: None,
        })
    }
}

/// A knot of the reference where its input asks a motor for more torque than the plant's
/// torque-speed curve (Diss. 3.4.3) gives at the reference's own joint velocity: the
/// trajectory (optimised without that curve) cannot be reproduced there, whatever the
/// controller does.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TorqueSpeedViolation {
    /// Knot time (s).
    pub t: f64,
    /// Actuator (robot TOML name).
    pub actuator: String,
    /// The reference's joint torque (N m).
    pub torque: f64,
    /// The curve's joint-side limit at `joint_velocity` (N m).
    pub limit: f64,
    /// The reference's joint velocity (rad/s).
    pub joint_velocity: f64,
}

/// Every input knot of `traj` that exceeds `robot`'s torque-speed curves by more than 1 N m
/// (actuators without `v_max` or missing from the trajectory are skipped).
pub fn torque_speed_violations(
    traj: &Trajectory,
    robot: &RobotConfig,
) -> Vec<TorqueSpeedViolation> {
    let mut out = Vec::new();
    for a in &robot.actuators {
        if a.v_max.is_none() {
            continue;
        }
        let Some(row) = traj.input_names().iter().position(|n| *n == a.name) else {
            continue;
        };
        let Ok(vel) = traj.coordinate(&format!("{}dot", a.joint)) else {
            continue;
        };
        let motor = Motor {
            gear_ratio: a.gear_ratio,
            u_max: a.u_max,
            v_max: a.v_max,
        };
        for (mi, mode) in traj.modes().iter().enumerate() {
            let Some(inputs) = mode.inputs() else {
                continue;
            };
            for (k, &t) in inputs.times().iter().enumerate() {
                let u = inputs.knot_value(row, k);
                let qd = traj.eval_in_mode(mi, vel, t).y;
                let limit = motor.torque_limit(qd);
                if u.abs() > limit + 1.0 {
                    out.push(TorqueSpeedViolation {
                        t,
                        actuator: a.name.clone(),
                        torque: u,
                        limit,
                        joint_velocity: qd,
                    });
                }
            }
        }
    }
    out
}

/// The trajectory's initial state in the plant's coordinates: every plant coordinate the
/// trajectory has (by name), the others 0 (Cassie's springs at rest), quaternion normalised.
pub fn initial_state(
    ctrl: &JumpController,
    q_names: &[String],
    v_names: &[String],
) -> (DVector<f64>, DVector<f64>) {
    let traj = &ctrl.traj;
    let t0 = traj.start_time();
    let mut q = DVector::zeros(q_names.len());
    let mut v = DVector::zeros(v_names.len());
    for (i, n) in q_names.iter().enumerate() {
        if let Ok(s) = traj.eval_named(n, t0) {
            q[i] = s.y;
        }
    }
    for (i, n) in v_names.iter().enumerate() {
        if let Ok(s) = traj.eval_named(n, t0) {
            v[i] = s.y;
        }
    }
    if let Some(iw) = q_names.iter().position(|n| n == "base_qw") {
        let n = q.rows(iw, 4).norm();
        if n > 0.0 {
            for k in 0..4 {
                q[iw + k] /= n;
            }
        }
    }
    (q, v)
}
