//! The Cassie running controller (Diss. 4.6, `reference = "run"`): the variable-timing FSM
//! {LS, LF, RS, RF} ([`RunningFsm`], (4.18)-(4.19)), a SLIP-like pelvis height (4.20), Raibert
//! footsteps (4.21) reached by a swing-foot quadratic with retraction (4.6.2), tracked by the
//! OSC with the objectives of Fig. 4.14, the gains of Table 4.9 and the impact-invariant
//! projection around every touchdown (4.3, Table 4.8: T = 0.05 s, τ = 0.005 s) in one of the
//! three modes of 4.3.1.
//!
//! * **Objectives per state** (4.6.3, Fig. 4.14; fixed here, the task's `[controller.osc.states]`
//!   must be empty): LS `[L_SLIP, y_R, ψ, φ_R, β_R]` with the left toe contacts, RS mirrored,
//!   LF / RF `[y_L, y_R, ψ, β_L, β_R, φ_L, φ_R]` without contacts. The loop closures are
//!   always constraints.
//! * **L_SLIP** is `pelvis_position` of the gains file measured from the stance foot's toe frame
//!   origin (re-pointed at every touchdown); only its vertical component has weight (Table 4.9).
//!   Target `l`, target velocity 0: `ÿ = K_p (l − y) + K_d (0 − ẏ)`; with
//!   `slip_derivative = "as_printed"` the derivative gain is negated, `ÿ = K_p (l − y) + K_d ẏ`
//!   as (4.20) is printed.
//! * **Pelvis orientation ψ**: "the identity quaternion" in the yaw frame, i.e. level at the
//!   current yaw (K_p yaw = 0 in Table 4.9 makes the yaw free); the desired angular velocity is
//!   the commanded yaw rate about z (turning, 4.6.3).
//! * **Feet** `y_L`, `y_R` (foot relative to the pelvis): during a leg's swing (liftoff to its
//!   predicted touchdown) the quadratic of [`SwingFoot`] from its position at liftoff to the
//!   Raibert target (recomputed every tick from the pelvis velocity and the command), built in
//!   the pelvis yaw frame and rotated to the world. Their weight ramps linearly from 0.5 to 4
//!   times the gains file's over the swing ("across the duration of the trajectory", 4.8.2),
//!   so in flight the landing foot has priority over the one that just lifted off.
//! * **Hip yaw** β: 0 (with `stance_hip_yaw = true` also the stance leg's, as dairlib's
//!   deployed controller does; off by default, as Diss. 4.6.3 lists). **Toe** φ: the toe angle that makes the foot level (front and rear toe
//!   points at one height), one Newton step on the foot pitch per tick.
//! * **Yaw frame** (4.8.2): every translational and the rotational objective computes errors
//!   and applies gains in the pelvis yaw frame.
//! * **Projection**: around the touchdown nearest in time (the FSM's previous or next one), `J_λ`
//!   stacks the landing foot's two toe points and the loop closures, `J_h` the loop closures.
//!
//! Metrics (`summary.json` → `controller`): per touchdown of a foot (FSM stance entry), the
//! errors of that foot's objectives on the last tick before it (foot forward / lateral / vertical
//! in the yaw frame, hip yaw, toe: the quantities of Table 4.4), averaged as absolute values;
//! achieved vs commanded forward speed and yaw rate (means over the run after the first stride;
//! the yaw rate also over the ticks with a yaw-rate command (`turning`); for the speed also a 10 Hz
//! series of the stride-averaged pelvis speed for the Fig. 4.15 analogue); stance and flight
//! durations; time with a knee motor command at its torque bound; OSC tick times. All of them
//! stop at `fall_time`, the first tick with the pelvis less than the task's
//! `[success].min_base_height` (default 0.5 m) above the lower toe frame or tilted more than
//! 45 deg, so that a fallen robot's flailing does not enter the averages.

use super::controller::Controller;
use super::osc::{solve_to_plant, ImpactProjection};
use super::{build_model, CoordinateMap, TaskError};
use crate::config::{LoadedTask, RelativeTo};
use crate::control::fsm::running::{PelvisMeasure, RunState, RunTiming, RunningFsm};
use crate::control::osc::impact_invariant::{Capacity, ImpactInvariant, ImpactMode, ImpactTiming};
use crate::control::osc::objective::{yaw_rotation, ObjectiveKind, Reference};
use crate::control::osc::qp::OscQpSolver;
use crate::control::osc::{Osc, TickInput};
use crate::model::constraints::BodyPoint;
use crate::model::Model;
use crate::plant::Observation;
use crate::reference::command::{CommandKnot, CommandSchedule};
use crate::reference::raibert::Raibert;
use crate::reference::swing_foot::SwingFoot;
use nalgebra::{DMatrix, DVector, Matrix3, UnitQuaternion, Vector2, Vector3};

/// Objective names the running controller needs in `[controller.osc].objectives`.
pub const OBJECTIVES: [&str; 8] = [
    "pelvis_position",
    "pelvis_orientation",
    "foot_left",
    "foot_right",
    "hip_yaw_left",
    "hip_yaw_right",
    "toe_left",
    "toe_right",
];

/// Foot weight multiplier at liftoff and at touchdown (Diss. 4.8.2).
const FOOT_WEIGHT_RAMP: (f64, f64) = (0.5, 4.0);

/// Fraction of the knee motors' bound above which a command counts as saturated.
const SATURATED: f64 = 0.999;

/// Indices of the objectives by role.
#[derive(Debug, Clone, Copy)]
struct Roles {
    pelvis: usize,
    orientation: usize,
    foot: [usize; 2],
    hip_yaw: [usize; 2],
    toe: [usize; 2],
}

/// Errors of one foot at one touchdown (Table 4.4 quantities).
#[derive(Debug, Clone, Copy, Default)]
struct TouchdownError {
    /// Foot position error (yaw frame: forward, lateral, vertical), m.
    foot: [f64; 3],
    hip_yaw: f64,
    toe: f64,
}

/// The running controller.
#[derive(Debug)]
pub struct RunController {
    osc: Osc,
    fsm: RunningFsm,
    roles: Roles,
    raibert: Raibert,
    command: CommandSchedule,
    swing: [SwingFoot; 2],
    clearance: f64,
    fraction: f64,
    /// Toe frame origins (stance foot of L_SLIP) and the front / rear toe points per foot.
    toe_origin: [BodyPoint; 2],
    toe_points: [[BodyPoint; 2]; 2],
    /// Indices in `osc.contacts` of each foot's contact points.
    foot_contacts: [Vec<usize>; 2],
    toe_v: [usize; 2],
    toe_q: [usize; 2],
    toe_limits: [(f64, f64); 2],
    pelvis_body: usize,
    map: CoordinateMap,
    q: DVector<f64>,
    v: DVector<f64>,
    input: TickInput,
    impact: ImpactInvariant,
    mode: ImpactMode,
    window: f64,
    /// The projection's buffers (J_λ: the landing foot's 2 toe points + rods, J_h: the rods).
    projection: ImpactProjection,
    j3: DMatrix<f64>,
    to_plant: Vec<Option<usize>>,
    u: Vec<f64>,
    dt_tick: f64,
    first: bool,
    // Metrics.
    knees: Option<(usize, usize)>,
    knee_bounds: (f64, f64),
    knee_saturated_time: f64,
    last_err: [TouchdownError; 2],
    touchdown_errors: Vec<(f64, usize, TouchdownError)>,
    stance_durations: Vec<f64>,
    flight_durations: Vec<f64>,
    /// (t, commanded vx, measured vx in the yaw frame, commanded yaw rate, measured yaw rate)
    /// every tick.
    speeds: Vec<(f64, f64, f64, f64, f64)>,
    /// First time the pelvis was less than `fall_height` above the lower toe frame, or tilted
    /// more than 45 deg (metrics stop there).
    fall_time: Option<f64>,
    fall_height: f64,
    failures: u64,
    tick_times: super::timing::TickTimes,
    qp: OscQpSolver,
    /// Track the stance leg's hip yaw too (`[controller.osc.run].stance_hip_yaw`).
    stance_hip_yaw: bool,
}

/// Builds the running controller of `task` for a plant with coordinates `q_names`, `v_names`
/// and actuators `actuators` (plant order, (name, joint)).
pub fn build(
    task: &LoadedTask,
    q_names: &[String],
    v_names: &[String],
    actuators: &[(String, String)],
) -> Result<RunController, TaskError> {
    let setup = TaskError::Setup;
    let (cfg, g) = super::osc::osc_sections(task)?;
    let run = cfg
        .run
        .as_ref()
        .ok_or_else(|| setup("reference = \"run\" needs [controller.osc.run]".into()))?;
    let gait = task
        .gains
        .as_ref()
        .and_then(|x| x.gait.as_ref())
        .ok_or_else(|| {
            setup("the running controller needs the gains file's [gait] (Table 4.8)".into())
        })?;
    if !cfg.states.is_empty() {
        return Err(setup(
            "reference = \"run\": the active objectives per state are those of Diss. Fig. 4.14; \
             remove [controller.osc.states]"
                .into(),
        ));
    }
    let robot = task.controller_model();
    let m: Model = build_model(robot)?;
    let merr = |e: crate::model::ModelError| setup(format!("{}: {e}", robot.source.display()));
    let find = |name: &str| {
        cfg.objectives
            .iter()
            .position(|o| o == name)
            .ok_or_else(|| {
                setup(format!(
                    "reference = \"run\" needs objective `{name}` in [controller.osc].objectives (all of {})",
                    OBJECTIVES.join(", ")
                ))
            })
    };
    let roles = Roles {
        pelvis: find(OBJECTIVES[0])?,
        orientation: find(OBJECTIVES[1])?,
        foot: [find(OBJECTIVES[2])?, find(OBJECTIVES[3])?],
        hip_yaw: [find(OBJECTIVES[4])?, find(OBJECTIVES[5])?],
        toe: [find(OBJECTIVES[6])?, find(OBJECTIVES[7])?],
    };
    // L_SLIP starts measured from the left toe; re-pointed at every touchdown.
    let mut cfg_l = cfg.clone();
    cfg_l.relative_to.insert(
        OBJECTIVES[0].to_string(),
        RelativeTo::One("toe_left".into()),
    );
    let mut objectives = super::osc::build_objectives(&m, robot, &cfg_l, g)?;
    if !matches!(
        objectives[roles.pelvis].kind,
        ObjectiveKind::Translational { .. }
    ) {
        return Err(setup(
            "objective `pelvis_position` must be translational".into(),
        ));
    }
    let pelvis_frame = m.frame_id("pelvis").map_err(merr)?;
    let pelvis_body = m.frames[pelvis_frame]
        .body
        .ok_or_else(|| setup("the pelvis is not a body".into()))?;
    for o in objectives.iter_mut() {
        o.yaw_frame = Some(pelvis_body);
    }
    if run.slip_derivative == "as_printed" {
        let kd = &mut objectives[roles.pelvis].kd;
        kd.neg_mut();
    }
    let contacts = super::osc::build_contacts(&m, robot, &cfg.contacts)?;
    let holonomic = super::osc::build_loop_closures(&m, robot)?;
    let mut foot_contacts = [Vec::new(), Vec::new()];
    let mut toe_points: [Vec<BodyPoint>; 2] = [Vec::new(), Vec::new()];
    for (i, name) in cfg.contacts.iter().enumerate() {
        let c = robot.contacts.iter().find(|c| &c.name == name);
        let leg = match c.map(|c| c.frame.as_str()) {
            Some("toe_left") => 0,
            Some("toe_right") => 1,
            _ => {
                return Err(setup(format!(
                    "contact `{name}`: the running controller's contacts must be on toe_left / toe_right"
                )))
            }
        };
        foot_contacts[leg].push(i);
        toe_points[leg].push(contacts[i]);
    }
    if foot_contacts.iter().any(|f| f.len() != 2) {
        return Err(setup(
            "the running controller needs two contact points per foot (front, rear)".into(),
        ));
    }
    let toe = |f: &str| BodyPoint::new(&m, f, &Vector3::zeros()).map_err(merr);
    let toe_origin = [toe("toe_left")?, toe("toe_right")?];
    let toe_v = [
        m.joint_v_index("toe_left").map_err(merr)?,
        m.joint_v_index("toe_right").map_err(merr)?,
    ];
    let toe_q = [
        m.bodies[m.joint_body("toe_left").map_err(merr)?].q_idx,
        m.bodies[m.joint_body("toe_right").map_err(merr)?].q_idx,
    ];
    let toe_limits = [
        (m.limits[toe_v[0]].lower, m.limits[toe_v[0]].upper),
        (m.limits[toe_v[1]].lower, m.limits[toe_v[1]].upper),
    ];

    let timing = RunTiming {
        stance: gait.stance_duration,
        flight: gait.flight_duration,
        stance_variance: gait.stance_duration_variance,
        flight_variance: gait.flight_duration_variance,
        pelvis_height: gait.pelvis_height,
    };
    let start = RunState::from_name(&run.start_state)
        .ok_or_else(|| setup(format!("unknown start_state `{}`", run.start_state)))?;
    let mut fsm = RunningFsm::new(timing, start, 0.0).map_err(|e| setup(e.to_string()))?;
    if let Some(d) = run.start_duration {
        fsm.set_first_duration(d)
            .map_err(|e| setup(e.to_string()))?;
    }
    let command = CommandSchedule::new(
        run.command
            .iter()
            .map(|k| CommandKnot {
                t: k.t,
                vx: k.vx,
                vy: k.vy,
                yaw_rate: k.yaw_rate,
            })
            .collect(),
    )
    .map_err(|e| setup(format!("[controller.osc.run].command: {e}")))?;
    let raibert = Raibert {
        stance_duration: gait.stance_duration,
        kx: gait.raibert_kx,
        ky: gait.raibert_ky,
        lateral_offset: gait.footstep_lateral_offset,
        pelvis_height: gait.pelvis_height,
    };

    // Impact handling: T = 0 is the controller without projection.
    let (impact_settings, window) = super::osc::impact_settings(g, cfg)?;
    let mode = impact_settings.mode;
    let nv = m.nv;
    let ny: usize = objectives.iter().map(|o| o.dim()).sum();
    let nh = holonomic.len();
    let nl = 6 + nh;
    let impact = ImpactInvariant::new(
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
    let knee = |j: &str| actuators.iter().position(|(_, joint)| joint == j);
    let knees = knee("knee_left").zip(knee("knee_right"));
    let knee_bounds = knees
        .and_then(|(l, _)| to_plant[l].map(|i| (acts[i].u_min, acts[i].u_max)))
        .unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
    let settings = super::osc::osc_settings(g, cfg, nv);
    let map = CoordinateMap::new(q_names, v_names, &m)?;
    let nobj = objectives.len();
    let nc = contacts.len();
    let swing = SwingFoot {
        t0: 0.0,
        tf: 1.0,
        start: Vector3::zeros(),
        clearance: gait.foot_clearance,
        fraction: run.swing_waypoint_fraction,
    };
    Ok(RunController {
        q: DVector::zeros(m.nq),
        v: DVector::zeros(nv),
        osc: Osc::new(m, settings, objectives, contacts, holonomic, acts),
        fsm,
        roles,
        raibert,
        command,
        swing: [swing; 2],
        clearance: gait.foot_clearance,
        fraction: run.swing_waypoint_fraction,
        toe_origin,
        toe_points: [
            [toe_points[0][0], toe_points[0][1]],
            [toe_points[1][0], toe_points[1][1]],
        ],
        foot_contacts,
        toe_v,
        toe_q,
        toe_limits,
        pelvis_body,
        map,
        input: TickInput {
            references: vec![None; nobj],
            weight_scale: vec![1.0; nobj],
            kd_scale: vec![1.0; nobj],
            vel_err: vec![None; nobj],
            contacts_active: vec![false; nc],
            lambda_des: vec![],
        },
        impact,
        mode,
        window,
        projection: ImpactProjection::new(nv, ny, 2, nh),
        j3: DMatrix::zeros(3, nv),
        to_plant,
        u: vec![0.0; actuators.len()],
        dt_tick: 1.0 / cfg.rate,
        first: true,
        knees,
        knee_bounds,
        knee_saturated_time: 0.0,
        last_err: [TouchdownError::default(); 2],
        touchdown_errors: Vec::new(),
        stance_durations: Vec::new(),
        flight_durations: Vec::new(),
        speeds: Vec::new(),
        fall_time: None,
        fall_height: task
            .task
            .success
            .as_ref()
            .map_or(0.5, |c| c.min_base_height),
        failures: 0,
        tick_times: super::timing::TickTimes::new(),
        qp: OscQpSolver::new().map_err(|e| setup(e.to_string()))?,
        stance_hip_yaw: run.stance_hip_yaw,
    })
}

fn set_ref(slot: &mut Option<Reference>, y: &[f64], ydot: &[f64], yddot: &[f64]) {
    let r = slot.get_or_insert_with(|| Reference {
        y: DVector::zeros(y.len()),
        ydot: DVector::zeros(ydot.len()),
        yddot: DVector::zeros(yddot.len()),
    });
    r.y.copy_from_slice(y);
    r.ydot.copy_from_slice(ydot);
    r.yddot.copy_from_slice(yddot);
}

impl RunController {
    /// The FSM.
    pub fn fsm(&self) -> &RunningFsm {
        &self.fsm
    }

    /// Number of touchdowns so far.
    pub fn touchdowns(&self) -> u64 {
        self.fsm.touchdowns()
    }

    /// The pelvis yaw rotation (world from yaw frame) at the last kinematics update.
    fn yaw(&self) -> Matrix3<f64> {
        yaw_rotation(self.osc.data(), self.pelvis_body)
    }

    fn pelvis_measure(&self) -> PelvisMeasure {
        let d = self.osc.data();
        let p = BodyPoint {
            body: Some(self.pelvis_body),
            p_b: Vector3::zeros(),
        };
        let pz = p.position(d).z;
        PelvisMeasure {
            height_above_foot: [
                pz - self.toe_origin[0].position(d).z,
                pz - self.toe_origin[1].position(d).z,
            ],
            vz: self.v[5],
        }
    }

    /// Foot `leg` relative to the pelvis in the yaw frame.
    fn foot_in_yaw(&self, leg: usize, r: &Matrix3<f64>) -> Vector3<f64> {
        let d = self.osc.data();
        let p = BodyPoint {
            body: Some(self.pelvis_body),
            p_b: Vector3::zeros(),
        };
        r.transpose() * (self.toe_origin[leg].position(d) - p.position(d))
    }

    /// The toe angle that levels foot `leg` (one Newton step on the foot pitch).
    fn level_toe(&mut self, leg: usize) -> f64 {
        let d = self.osc.data();
        let [a, b] = self.toe_points[leg];
        // Front and rear toe points (larger x in the toe frame is the front).
        let (front, rear) = if a.p_b.x > b.p_b.x { (a, b) } else { (b, a) };
        let delta = front.position(d) - rear.position(d);
        let horiz = (delta.x * delta.x + delta.y * delta.y).sqrt();
        let theta = delta.z.atan2(horiz);
        front.jacobian(&self.osc.model, d, &mut self.j3, 0);
        let dfz = self.j3[(2, self.toe_v[leg])];
        rear.jacobian(&self.osc.model, d, &mut self.j3, 0);
        let drz = self.j3[(2, self.toe_v[leg])];
        let n2 = delta.norm_squared().max(1e-12);
        let dtheta = (dfz - drz) * horiz / n2;
        let phi = self.q[self.toe_q[leg]];
        let target = if dtheta.abs() > 1e-6 {
            phi - theta / dtheta
        } else {
            phi
        };
        let (lo, hi) = self.toe_limits[leg];
        target.clamp(lo, hi)
    }

    fn tick_inner(&mut self, obs: &Observation) {
        let t = obs.t;
        self.map.apply(&obs.q, &obs.v, &mut self.q, &mut self.v);
        // Kinematics and dynamics at the measured state (objectives evaluated below, once
        // their references are known).
        self.osc.update_model(&self.q, &self.v);
        let r = self.yaw();
        let measure = self.pelvis_measure();
        let phase = self.fsm.advance(t, &measure);
        if self.fall_time.is_none()
            && (measure.height_above_foot[0].max(measure.height_above_foot[1]) < self.fall_height
                || self.osc.data().r_wb[self.pelvis_body][(2, 2)] < std::f64::consts::FRAC_1_SQRT_2)
        {
            self.fall_time = Some(t);
        }
        let state = phase.state;

        if self.first {
            // Legs already swinging at the start: a swing from here to the predicted touchdown
            // without the clearance bump (the start pose is not a liftoff).
            for leg in 0..2 {
                if self.fsm.is_swinging(leg) {
                    let (_, tf) = self.fsm.swing_interval(leg);
                    self.swing[leg] = SwingFoot {
                        t0: t,
                        tf,
                        start: self.foot_in_yaw(leg, &r),
                        clearance: if state.is_stance() {
                            self.clearance
                        } else {
                            0.0
                        },
                        fraction: self.fraction,
                    };
                }
            }
        } else if phase.switched {
            let leg = state.leg();
            if state.is_stance() {
                // Touchdown of `leg`: its last errors, L_SLIP measured from it.
                if self.fall_time.is_none() {
                    self.touchdown_errors
                        .push((phase.entered_at, leg, self.last_err[leg]));
                }
                if let ObjectiveKind::Translational { relative_to, .. } =
                    &mut self.osc.objectives[self.roles.pelvis].kind
                {
                    relative_to.clear();
                    relative_to.push(self.toe_origin[leg]);
                }
                if self.fall_time.is_none() {
                    self.stance_durations
                        .push(phase.leaves_at - phase.entered_at);
                }
            } else {
                // Liftoff of `leg`: its swing starts here.
                let (t0, tf) = self.fsm.swing_interval(leg);
                self.swing[leg] = SwingFoot {
                    t0,
                    tf,
                    start: self.foot_in_yaw(leg, &r),
                    clearance: self.clearance,
                    fraction: self.fraction,
                };
                if self.fall_time.is_none() {
                    self.flight_durations
                        .push(phase.leaves_at - phase.entered_at);
                }
            }
        }
        if self.first {
            if state.is_stance() {
                if let ObjectiveKind::Translational { relative_to, .. } =
                    &mut self.osc.objectives[self.roles.pelvis].kind
                {
                    relative_to.clear();
                    relative_to.push(self.toe_origin[state.leg()]);
                }
            }
            self.first = false;
        }

        // Commands in the yaw frame.
        let (vx_des, vy_des, yaw_rate) = self.command.at(t);
        let v_yaw = r.transpose() * Vector3::new(self.v[3], self.v[4], self.v[5]);
        if self.fall_time.is_none() {
            self.speeds.push((t, vx_des, v_yaw.x, yaw_rate, self.v[2]));
        }
        let v2 = Vector2::new(v_yaw.x, v_yaw.y);
        let vd = Vector2::new(vx_des, vy_des);

        // References and active objectives (Fig. 4.14).
        let ro = self.roles;
        for slot in self.input.references.iter_mut() {
            *slot = None;
        }
        for w in self.input.weight_scale.iter_mut() {
            *w = 1.0;
        }
        let stance_leg = state.is_stance().then(|| state.leg());
        // ψ: level at the current yaw, yaw rate commanded.
        let yaw = r[(1, 0)].atan2(r[(0, 0)]);
        let qd = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
        set_ref(
            &mut self.input.references[ro.orientation],
            &[qd.w, qd.i, qd.j, qd.k],
            &[0.0, 0.0, yaw_rate],
            &[0.0, 0.0, 0.0],
        );
        if let Some(leg) = stance_leg {
            // L_SLIP: vertical target l (x, y carry no weight; their targets are the current
            // values so that nothing is asked of them).
            let d = self.osc.data();
            let p = BodyPoint {
                body: Some(self.pelvis_body),
                p_b: Vector3::zeros(),
            };
            let rel = p.position(d) - self.toe_origin[leg].position(d);
            set_ref(
                &mut self.input.references[ro.pelvis],
                &[rel.x, rel.y, self.raibert.pelvis_height],
                &[0.0; 3],
                &[0.0; 3],
            );
        }
        for leg in 0..2 {
            if stance_leg == Some(leg) {
                if self.stance_hip_yaw {
                    set_ref(
                        &mut self.input.references[ro.hip_yaw[leg]],
                        &[0.0],
                        &[0.0],
                        &[0.0],
                    );
                }
                continue;
            }
            let s = &mut self.swing[leg];
            // Keep the predicted touchdown current (durations change at switches).
            s.tf = self.fsm.swing_interval(leg).1.max(s.t0 + 1e-3);
            let target = self.raibert.footstep(leg, &v2, &vd);
            let smp = s.eval(&target, t);
            let (y, yd, ydd) = (r * smp.y, r * smp.ydot, r * smp.yddot);
            set_ref(
                &mut self.input.references[ro.foot[leg]],
                y.as_slice(),
                yd.as_slice(),
                ydd.as_slice(),
            );
            let prog = ((t - s.t0) / (s.tf - s.t0)).clamp(0.0, 1.0);
            self.input.weight_scale[ro.foot[leg]] =
                FOOT_WEIGHT_RAMP.0 + (FOOT_WEIGHT_RAMP.1 - FOOT_WEIGHT_RAMP.0) * prog;
            set_ref(
                &mut self.input.references[ro.hip_yaw[leg]],
                &[0.0],
                &[0.0],
                &[0.0],
            );
            let phi = self.level_toe(leg);
            set_ref(
                &mut self.input.references[ro.toe[leg]],
                &[phi],
                &[0.0],
                &[0.0],
            );
        }
        for (i, a) in self.input.contacts_active.iter_mut().enumerate() {
            *a = stance_leg.is_some_and(|leg| self.foot_contacts[leg].contains(&i));
        }
        self.osc.evaluate(&self.q, &self.v, &self.input);

        // Errors of the swinging feet (for the touchdown metrics).
        for leg in 0..2 {
            if stance_leg == Some(leg) {
                continue;
            }
            let ev = &self.osc.evaluations();
            let e = r.transpose() * Vector3::from_column_slice(ev[ro.foot[leg]].err.as_slice());
            self.last_err[leg] = TouchdownError {
                foot: [e.x, e.y, e.z],
                hip_yaw: ev[ro.hip_yaw[leg]].err[0],
                toe: ev[ro.toe[leg]].err[0],
            };
        }

        // Impact-invariant projection around the nearest touchdown.
        let t_impact = self.fsm.nearest_touchdown(t);
        let landing_leg = match self.fsm.previous_touchdown() {
            Some(p) if p == t_impact => state.leg(),
            _ => self.fsm.next_touchdown_leg(),
        };
        let timing = ImpactTiming {
            t,
            t_impact: Some(t_impact),
            distance: None,
        };
        self.projection.apply(
            &self.osc,
            &mut self.impact,
            &timing,
            &self.toe_points[landing_leg],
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
        if let Some((l, rk)) = self.knees {
            let (lo, hi) = self.knee_bounds;
            let sat = |x: f64| x >= SATURATED * hi || x <= SATURATED * lo;
            if self.fall_time.is_none() && (sat(self.u[l]) || sat(self.u[rk])) {
                self.knee_saturated_time += self.dt_tick;
            }
        }
    }

    /// Mean absolute touchdown errors over the touchdowns at or after `from` (s).
    fn touchdown_summary(&self, from: f64) -> serde_json::Value {
        let sel: Vec<&TouchdownError> = self
            .touchdown_errors
            .iter()
            .filter(|(t, _, _)| *t >= from)
            .map(|(_, _, e)| e)
            .collect();
        let n = sel.len().max(1) as f64;
        let mean =
            |f: &dyn Fn(&TouchdownError) -> f64| sel.iter().map(|e| f(e).abs()).sum::<f64>() / n;
        serde_json::json!({
            "count": sel.len(),
            "foot_forward_m": mean(&|e| e.foot[0]),
            "foot_lateral_m": mean(&|e| e.foot[1]),
            "foot_vertical_m": mean(&|e| e.foot[2]),
            "hip_yaw_rad": mean(&|e| e.hip_yaw),
            "toe_rad": mean(&|e| e.toe),
        })
    }

    /// Mean commanded and achieved forward speed and yaw rate over ticks with `t >= from`.
    fn speed_summary(&self, from: f64) -> [f64; 4] {
        let sel: Vec<_> = self.speeds.iter().filter(|s| s.0 >= from).collect();
        let n = sel.len().max(1) as f64;
        [
            sel.iter().map(|s| s.1).sum::<f64>() / n,
            sel.iter().map(|s| s.2).sum::<f64>() / n,
            sel.iter().map(|s| s.3).sum::<f64>() / n,
            sel.iter().map(|s| s.4).sum::<f64>() / n,
        ]
    }

    /// The speed series for the Fig. 4.15 analogue: every 0.1 s, the command and the pelvis
    /// forward speed averaged over the preceding stride (0.78 s nominal: two steps).
    fn speed_series(&self) -> Vec<[f64; 3]> {
        let stride = 2.0 * (self.fsm.timing().stance + self.fsm.timing().flight);
        let mut out = Vec::new();
        let Some(last) = self.speeds.last() else {
            return out;
        };
        let mut t = 0.1;
        let mut lo = 0;
        let mut sum = 0.0;
        let mut hi = 0;
        while t <= last.0 + 1e-9 {
            while hi < self.speeds.len() && self.speeds[hi].0 <= t {
                sum += self.speeds[hi].2;
                hi += 1;
            }
            while lo < hi && self.speeds[lo].0 < t - stride {
                sum -= self.speeds[lo].2;
                lo += 1;
            }
            let cmd = self.speeds[hi.saturating_sub(1)].1;
            if hi > lo {
                out.push([t, cmd, sum / (hi - lo) as f64]);
            }
            t += 0.1;
        }
        out
    }
}

fn stats(x: &[f64]) -> serde_json::Value {
    if x.is_empty() {
        return serde_json::json!(null);
    }
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let min = x.iter().copied().fold(f64::INFINITY, f64::min);
    let max = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    serde_json::json!({ "count": x.len(), "mean": mean, "min": min, "max": max })
}

impl Controller for RunController {
    fn tick(&mut self, obs: &Observation) -> &[f64] {
        let start = std::time::Instant::now();
        self.tick_inner(obs);
        self.tick_times.record(start.elapsed().as_secs_f64());
        &self.u
    }

    fn report(&self) -> Option<serde_json::Value> {
        // Skip the first stride (the start from the initial pose).
        let from = 2.0 * (self.fsm.timing().stance + self.fsm.timing().flight);
        let [cmd, got, yaw_cmd, yaw_got] = self.speed_summary(from);
        // Yaw-rate tracking while a yaw rate is commanded (run_turn).
        let turning: Vec<_> = self
            .speeds
            .iter()
            .filter(|s| s.0 >= from && s.3.abs() > 1e-9)
            .collect();
        let nt = turning.len().max(1) as f64;
        Some(serde_json::json!({
            "impact_mode": format!("{:?}", self.mode),
            "impact_window": self.window,
            "touchdowns": self.fsm.touchdowns(),
            "fall_time": self.fall_time,
            "metrics_until": self.fall_time.unwrap_or(self.speeds.last().map_or(0.0, |s| s.0)),
            "touchdown_errors": self.touchdown_summary(from),
            "touchdown_list": self.touchdown_errors.iter().map(|(t, leg, e)| {
                serde_json::json!([t, leg, e.foot[0], e.foot[1], e.foot[2], e.hip_yaw, e.toe])
            }).collect::<Vec<_>>(),
            "commanded_speed_mean": cmd,
            "achieved_speed_mean": got,
            "commanded_yaw_rate_mean": yaw_cmd,
            "achieved_yaw_rate_mean": yaw_got,
            "turning": {
                "seconds": turning.len() as f64 * self.dt_tick,
                "commanded_yaw_rate_mean": turning.iter().map(|s| s.3).sum::<f64>() / nt,
                "achieved_yaw_rate_mean": turning.iter().map(|s| s.4).sum::<f64>() / nt,
            },
            "speed_from": from,
            "speed_series": self.speed_series(),
            "stance_duration": stats(&self.stance_durations),
            "flight_duration": stats(&self.flight_durations),
            "knee_saturated_time": self.knee_saturated_time,
            "qp_failures": self.failures,
            "qp_fallbacks_to_clarabel": self.qp.fallbacks,
            "osc_tick": self.tick_times.stats(),
        }))
    }
}
