//! The tray tasks' pipeline (Diss. ch. 5): the C3 MPC of the tray ([`TrayMpc`], Diss. 5.4-5.5,
//! Tables 5.3/5.4) re-planned from the measured simulator state, asynchronously beside the
//! 1 kHz Franka OSC of Diss. (5.13)-(5.15) that tracks its plan.
//!
//! - **State map** (5.4.1): the LCS state is the end-effector point (the plate centre, by
//!   forward kinematics of the controller's arm model: position and `J v`) and the tray pose and
//!   twist read by coordinate name from the plant (`<tray>_qw .. <tray>_vz`, world frame).
//! - **Asynchronous MPC on the simulated clock** (architecture.md, "Time"): a solve starts from
//!   the state measured at its start; its plan is used only from its end, `solve_latency` later
//!   (or its measured wall time with `measured_latency`); the next solve starts when the last one
//!   has finished (dairlib's tray controller runs C3 as fast as it can). The solve itself runs
//!   in the tick that starts it, so a run is deterministic.
//! - **Against a robot** (`ctl run --endpoint`, [`Controller::use_wall_clock`]): the MPC runs
//!   in a thread of its own (`super::tray_thread`), off the 1 kHz loop; a plan is taken at the
//!   first tick after its solve has finished and no earlier than `solve_latency` after the
//!   solve's start, so the plans keep the timing of the simulated clock whenever the solver is
//!   faster (`measured_latency`: as soon as it has finished). The tray's pose comes as
//!   `lcmt_object_state` (`crate::endpoint::robot`).
//! - **Latency compensation** (eq. 5.12, c3.md 6.2): with τ̄ the filtered average solve time
//!   (`τ̄ ← (1 − α) t + α τ̄`), a solve starts from the previous plan's state at `t + τ̄` for the
//!   end effector only (position and velocity), saturated to `a·dt²` / `a·dt` around the
//!   measured values, and only while the end effector moves (> 1 cm/s, as dairlib); the tray
//!   state is always the measured one.
//! - **Plan → trajectories** (5.5.4, c3.md 6.4): knots `t_i = t_start + τ̄ + i·dt`, i = 0..N−1,
//!   of the plan z_sol; the end-effector position q_ee(t) and force u_lcs(t) are first-order holds
//!   between them (held outside), ẏ_des the slope of q_ee(t), ÿ_des = 0.
//! - **OSC** (5.13)-(5.15): the gains file's objectives: a translational objective on the plate
//!   centre tracking q_ee(t), a rotational one holding the neutral orientation [1, 0, 0, 0], a
//!   joint objective holding `panda_joint2` ("elbow down") at its initial angle; torque limits;
//!   the reflected inertia of Table 3.2 is in the model's mass matrix ([`super::build_model`]).
//!   The force term ‖λ − λ_ee‖²_W: λ (3 decision variables appended to the OSC's QP) is the force
//!   the plate exerts on what it carries, world frame, so the arm's dynamics (5.14) read
//!   `M v̇ + C = u − J_eeᵀ λ`. The LCS's u_lcs drives the 0.37 kg plate point mass *including its
//!   weight*, while the arm model carries the plate's mass itself, so the target is
//!   `λ_ee = u_lcs − m_ee g e_z` (the plate's own inertia is the OSC's, through M).
//! - **Targets** (Table 5.1, 5.6.1): in sequence; a target counts as reached when the tray is
//!   within `reach_radius` of it; the next is given once its idle time has passed since the
//!   tray first came within reach (`idle_timer = "first_reach"`, the reference
//!   implementation's), or once the tray has stayed within reach for it (`"within_reach"`).
//!   A target's `xy` (this project's, not the dissertation's) may take its x, y when it is
//!   given: from where the tray and the plate are (`in_place`), or the plate's from the tray
//!   target plus the plate's offset from the tray (`keep_offset`) (`Target::resolve`).

use super::controller::Controller;
use super::osc::{build_objectives, osc_actuators, osc_sections, osc_settings};
use super::tray_thread::{MpcThread, SolveResult, SolvedPlan};
use super::{build_model, CoordinateMap, TaskError};
use crate::config::{IdleTimer, LoadedTask, TargetXy, TrayControllerConfig};
use crate::control::c3::tray::{TrayModel, NQ, NU, NX};
use crate::control::c3::tray_mpc::TrayMpc;
use crate::control::c3::Projection;
use crate::control::osc::objective::{ObjectiveKind, Reference};
use crate::control::osc::qp::{OscQpSolver, QpData};
use crate::control::osc::{Osc, TickInput};
use crate::model::constraints::BodyPoint;
use crate::plant::Observation;
use nalgebra::{DVector, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::time::Instant;

/// A plan as time-parameterised knots.
#[derive(Debug, Clone)]
struct TimedPlan {
    /// Time of knot 0 (s, simulated clock).
    t0: f64,
    /// Knot spacing (s).
    dt: f64,
    /// LCS state per knot (19).
    x: Vec<DVector<f64>>,
    /// u_lcs per knot (3).
    u: Vec<Vector3<f64>>,
    /// The plan as logged on `/c3/plan`.
    record: PlanRecord,
}

/// A vector (m, m/s, rad/s or N) as logged: named components, as Foxglove's messages have.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Xyz {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Xyz {
    fn of(v: &[f64]) -> Self {
        Xyz {
            x: v[0],
            y: v[1],
            z: v[2],
        }
    }
}

/// A unit quaternion as logged (Diss. 3.1.1 order w, x, y, z).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wxyz {
    pub w: f64,
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// One MPC plan as the run log's `/c3/plan` carries it, one message per plan, stamped with the
/// time the OSC took it into use. Foxglove plots its fields against time, e.g.
/// `/c3/plan.knots[1].tray_position.z` (where the plan puts the tray one knot ahead) beside
/// `/state.q.tray_z`, or `/c3/plan.knots[0].normal_force.ee_1`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanRecord {
    /// Simulated (or robot) time at which the solve started from its x₀ (s).
    pub solve_started: f64,
    /// Time from which the OSC tracks it (s).
    pub used_from: f64,
    /// Index of the target it was solved for (Diss. Table 5.1 order).
    pub target: usize,
    /// The MPC's target state x_des of that solve (19 values in the LCS order of Diss. 5.4.1,
    /// before the 5.7.6 quaternion handling): with knot 0's state (the solve's x₀), what
    /// `ctl inspect tray-plan --from-log` solves again. Empty in logs of older versions.
    #[serde(default)]
    pub target_state: Vec<f64>,
    /// True if a sub-problem failed and this is the solver's fallback plan.
    pub fallback: bool,
    /// max |z − δ| of the last ADMM iteration (λ scaled by `scale_lcs`): how far the QP's plan
    /// is from the complementarity set.
    pub consensus_residual: f64,
    /// Knots 0..N−1 (Diss. 5.5.4: knot 0 at `solve_started` + the filtered solve time).
    pub knots: Vec<PlanKnotRecord>,
}

/// One knot of a [`PlanRecord`]: the LCS state (Diss. 5.4.1), the end-effector force u_lcs the
/// OSC tracks as λ_ee (eq. 5.13) and each contact's planned normal force. With
/// `end_on_qp_step = false` the force and the contact forces are the last projection's, the
/// states the final QP's (c3.md 2.5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanKnotRecord {
    /// Knot time (s).
    pub t: f64,
    pub ee_position: Xyz,
    pub ee_velocity: Xyz,
    pub tray_position: Xyz,
    pub tray_orientation: Wxyz,
    /// World frame (rad/s).
    pub tray_angular_velocity: Xyz,
    pub tray_velocity: Xyz,
    /// u_lcs (N).
    pub force: Xyz,
    /// Per contact (`ee_0`.., `support_0`.., `wall`; N).
    pub normal_force: BTreeMap<String, f64>,
    /// The final QP's normal forces, the same contacts (N): the forces behind its states.
    pub normal_force_qp: BTreeMap<String, f64>,
}

impl PlanKnotRecord {
    /// The knot's LCS state (Diss. 5.4.1 order, `NX` values), the inverse of how
    /// [`PlanRecord`] writes it.
    pub fn state(&self) -> DVector<f64> {
        let mut x = DVector::zeros(NX);
        for (i, p) in [
            (0, &self.ee_position),
            (7, &self.tray_position),
            (NQ, &self.ee_velocity),
            (NQ + 3, &self.tray_angular_velocity),
            (NQ + 6, &self.tray_velocity),
        ] {
            x.fixed_rows_mut::<3>(i).copy_from_slice(&[p.x, p.y, p.z]);
        }
        let q = &self.tray_orientation;
        x.fixed_rows_mut::<4>(3)
            .copy_from_slice(&[q.w, q.x, q.y, q.z]);
        x
    }
}

impl PlanRecord {
    /// The record of the first `knots` knots of `solved`, the solve that started at `started`
    /// with its knot 0 at `t0` and knots `dt` apart (`times` = (started, t0, dt)), toward
    /// target `target.0` with target state `target.1`.
    fn new(
        model: &TrayModel,
        names: &[String],
        times: (f64, f64, f64),
        target: (usize, &DVector<f64>),
        solved: &SolvedPlan,
        knots: usize,
    ) -> Self {
        let (started, t0, dt) = times;
        let nl = model.num_lambda();
        let forces = |l: &[f64]| -> BTreeMap<String, f64> {
            names.iter().cloned().zip(model.normal_forces(l)).collect()
        };
        let knots = solved.z[..knots]
            .iter()
            .zip(&solved.lambda_qp)
            .enumerate()
            .map(|(i, (z, lambda_qp))| {
                let x = z.as_slice();
                PlanKnotRecord {
                    t: t0 + i as f64 * dt,
                    ee_position: Xyz::of(&x[0..3]),
                    ee_velocity: Xyz::of(&x[NQ..NQ + 3]),
                    tray_position: Xyz::of(&x[7..10]),
                    tray_orientation: Wxyz {
                        w: x[3],
                        x: x[4],
                        y: x[5],
                        z: x[6],
                    },
                    tray_angular_velocity: Xyz::of(&x[NQ + 3..NQ + 6]),
                    tray_velocity: Xyz::of(&x[NQ + 6..NQ + 9]),
                    force: Xyz::of(&x[NX + nl..NX + nl + NU]),
                    normal_force: forces(&x[NX..NX + nl]),
                    normal_force_qp: forces(lambda_qp.as_slice()),
                }
            })
            .collect();
        PlanRecord {
            solve_started: started,
            used_from: t0,
            target: target.0,
            target_state: target.1.as_slice().to_vec(),
            fallback: solved.fallback,
            consensus_residual: solved.consensus_residual,
            knots,
        }
    }
}

impl TimedPlan {
    /// Segment index and fraction of time `t` (clamped to the knots).
    fn locate(&self, t: f64) -> (usize, f64, bool) {
        let n = self.x.len();
        let s = (t - self.t0) / self.dt;
        if s <= 0.0 || n < 2 {
            return (0, 0.0, false);
        }
        if s >= (n - 1) as f64 {
            return (n - 2, 1.0, false);
        }
        let i = s.floor() as usize;
        (i, s - i as f64, true)
    }

    /// The state at `t` (first-order hold).
    fn state(&self, t: f64) -> DVector<f64> {
        if self.x.len() < 2 {
            return self.x[0].clone();
        }
        let (i, f, _) = self.locate(t);
        &self.x[i] * (1.0 - f) + &self.x[i + 1] * f
    }

    /// End-effector position and its slope at `t` (zero outside the knots).
    fn ee(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let p = |k: usize| Vector3::new(self.x[k][0], self.x[k][1], self.x[k][2]);
        if self.x.len() < 2 {
            return (p(0), Vector3::zeros());
        }
        let (i, f, inside) = self.locate(t);
        let slope = if inside {
            (p(i + 1) - p(i)) / self.dt
        } else {
            Vector3::zeros()
        };
        (p(i) * (1.0 - f) + p(i + 1) * f, slope)
    }

    /// u_lcs at `t` (first-order hold).
    fn force(&self, t: f64) -> Vector3<f64> {
        if self.u.len() < 2 {
            return self.u[0];
        }
        let (i, f, _) = self.locate(t);
        self.u[i] * (1.0 - f) + self.u[i + 1] * f
    }
}

/// How far below its start the tray must be to count as dropped (m): 15 cm, below the
/// supports and below the lowest plate position of both tasks' workspaces.
const DROP_DEPTH: f64 = 0.15;

/// One target of the sequence, in LCS coordinates.
#[derive(Debug, Clone)]
struct Target {
    /// The MPC's desired state; its tray position (entries 7..10) is what "reached" measures.
    x_des: DVector<f64>,
    idle: f64,
    /// The MPC's solver for it (its projection; [`TrayMpc::select`]).
    solver: usize,
    /// Where its x, y come from when it is given.
    xy: TargetXy,
}

impl Target {
    /// The tray's target position (m, world).
    fn tray(&self) -> Vector3<f64> {
        Vector3::new(self.x_des[7], self.x_des[8], self.x_des[9])
    }

    /// Fixes the x, y of a target given with the tray at `tray` and the end effector at `ee`
    /// (its `xy`); `ee_xy` bounds the end effector's (the MPC's workspace).
    fn resolve(&mut self, tray: &Vector3<f64>, ee: &Vector3<f64>, ee_xy: &[(f64, f64); 2]) {
        let written = self.tray();
        let (tray_xy, ee_xy_des) = match self.xy {
            TargetXy::Given => return,
            TargetXy::InPlace => ([tray.x, tray.y], [ee.x, ee.y]),
            TargetXy::KeepOffset => (
                [written.x, written.y],
                [written.x + ee.x - tray.x, written.y + ee.y - tray.y],
            ),
        };
        for i in 0..2 {
            self.x_des[7 + i] = tray_xy[i];
            self.x_des[i] = ee_xy_des[i].clamp(ee_xy[i].0, ee_xy[i].1);
        }
    }
}

/// The current target's idle time: when it started, and on which timer (`idle_timer`).
#[derive(Debug, Clone, Copy)]
struct IdleClock {
    timer: IdleTimer,
    /// When the idle time started; None while it has not.
    since: Option<f64>,
}

impl IdleClock {
    fn new(timer: IdleTimer) -> Self {
        Self { timer, since: None }
    }

    /// Advances the clock to `t` with the tray `within` reach of the current target or not;
    /// true once `idle` has passed (the next target is due).
    fn due(&mut self, t: f64, within: bool, idle: f64) -> bool {
        if within {
            self.since.get_or_insert(t);
        } else if self.timer == IdleTimer::WithinReach {
            self.since = None;
        }
        self.since.is_some_and(|since| t - since >= idle)
    }

    /// A new target: its idle time has not started.
    fn restart(&mut self) {
        self.since = None;
    }
}

/// Per-target record for the summary.
#[derive(Debug, Clone)]
struct TargetRecord {
    /// When the target was given (s); None while it has not been given.
    given_at: Option<f64>,
    /// First time the tray was within reach (s).
    reached_at: Option<f64>,
    /// Closest distance of the tray to the target position while it was current (m).
    min_distance: f64,
}

impl TargetRecord {
    /// A target given at `t`, not reached yet; `None`: not given yet.
    fn given(t: Option<f64>) -> Self {
        Self {
            given_at: t,
            reached_at: None,
            min_distance: f64::INFINITY,
        }
    }
}

/// The tray MPC + Franka OSC controller.
#[derive(Debug)]
pub struct TrayController {
    osc: Osc,
    qp: OscQpSolver,
    aug: QpData,
    map: CoordinateMap,
    q: DVector<f64>,
    v: DVector<f64>,
    input: TickInput,
    to_plant: Vec<Option<usize>>,
    u: Vec<f64>,
    /// Objective indices: end-effector position, orientation, joint.
    k_ee: usize,
    k_rot: Option<usize>,
    k_joint: Option<usize>,
    ee_point: BodyPoint,
    /// Plant indices of the tray's first position / velocity coordinate.
    tray_q: usize,
    tray_v: usize,
    /// Where the MPC is solved.
    planner: Planner,
    /// Threaded solves that took longer than the fixed `solve_latency`.
    solves_over_latency: u64,
    cfg: TrayControllerConfig,
    horizon: usize,
    plan_dt: f64,
    targets: Vec<Target>,
    current: usize,
    idle_clock: IdleClock,
    records: Vec<TargetRecord>,
    /// The MPC workspace's end-effector x and y ranges (m), for targets that keep the plate's
    /// offset from the tray.
    ee_xy_bounds: [(f64, f64); 2],
    started: bool,
    hold_ee: Vector3<f64>,
    /// The plan in use and the one being solved (with the time it becomes available).
    active: Option<TimedPlan>,
    pending: Option<(f64, TimedPlan)>,
    next_solve_at: f64,
    tau_bar: f64,
    // Statistics.
    /// Wall time (s) and solver (index into `projections`) of each solve.
    solve_wall: Vec<(f64, usize)>,
    /// The target of the solve in flight (its solver is that target's).
    solving_target: usize,
    /// The projection name of each of the MPC's solvers.
    projections: Vec<String>,
    plans_used: u64,
    mpc_errors: u64,
    mpc_fallbacks: u64,
    predictions: u64,
    prediction_saturated: u64,
    osc_failures: u64,
    /// Wall time of the OSC part of each tick (the MPC solves started in a tick excluded: they
    /// stand for the MPC's own process and are in `solve_wall`).
    tick_times: super::timing::TickTimes,
    /// The measured LCS state of the tick (a buffer kept across ticks).
    x_lcs: DVector<f64>,
    ee_err_sq: f64,
    ee_err_max: f64,
    force_err_sq: f64,
    ticks: u64,
    last_t: f64,
    last_tray: Vector3<f64>,
    last_tray_quat: [f64; 4],
    /// The tray's height at the first tick (m).
    start_z: Option<f64>,
    /// First time the tray was more than [`DROP_DEPTH`] below its start: dropped (off the
    /// supports and the plate, below anything the plate reaches).
    dropped_at: Option<f64>,
    first_error: Option<String>,
    /// A fixed end-effector trajectory instead of the MPC's (tests of the OSC alone).
    ee_override: Option<Override>,
    /// The LCS state the last solve started from (after eq. 5.12).
    last_x0: Option<DVector<f64>>,
    /// The MPC's model (the plate's weight, the plans' λ layout and contact forces) and its
    /// contact names.
    lcs_model: TrayModel,
    contact_names: Vec<String>,
    /// True in the tick in which the active plan was taken into use.
    plan_fresh: bool,
}

/// Where the tray controller's MPC is solved.
#[derive(Debug)]
enum Planner {
    /// Inline, on the simulated clock.
    Inline(Box<TrayMpc>),
    /// In its own thread, on the wall clock ([`Controller::use_wall_clock`]).
    Thread(MpcThread),
    /// Nowhere: the thread could not start or has stopped; the OSC keeps the last plan.
    Stopped,
}

/// A plan's knots ([`TrayController::active_plan`]): the first knot's time (s), the LCS states
/// and the inputs u_lcs.
pub type PlanKnots<'a> = (f64, &'a [DVector<f64>], &'a [Vector3<f64>]);

/// An end-effector trajectory for [`TrayController::track`]: time (s) to position (m), velocity
/// (m/s) and the force target λ_ee (N, what the plate exerts on what it carries).
pub type EeTrajectory = Box<dyn Fn(f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) + Send>;

struct Override(EeTrajectory);

impl std::fmt::Debug for Override {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Override(..)")
    }
}

/// Rotation angle (deg) between the quaternion `q` and the tray quaternion of the LCS state
/// `x_des` (entries 3..7), either hemisphere.
fn quat_angle_deg(q: &[f64; 4], x_des: &DVector<f64>) -> f64 {
    let dot = (q[0] * x_des[3] + q[1] * x_des[4] + q[2] * x_des[5] + q[3] * x_des[6]).abs();
    (2.0 * dot.clamp(-1.0, 1.0).acos()).to_degrees()
}

fn parse_projection(name: &str) -> Result<Projection, TaskError> {
    match name {
        "c3plus" => Ok(Projection::C3Plus),
        "qp" => Ok(Projection::Qp { alpha: 0.01 }),
        "miqp" => Ok(Projection::Miqp { big_m: 1000.0 }),
        other => Err(TaskError::Setup(format!(
            "controller.osc.tray.projection: unknown `{other}`"
        ))),
    }
}

/// Builds the tray controller of `task` for a plant with coordinates `q_names`, `v_names` and
/// actuators `actuators` (plant order, names).
pub fn build(
    task: &LoadedTask,
    q_names: &[String],
    v_names: &[String],
    actuators: &[String],
) -> Result<TrayController, TaskError> {
    let setup = TaskError::Setup;
    let (cfg, g) = osc_sections(task)?;
    let tcfg = cfg
        .tray
        .clone()
        .ok_or_else(|| setup("reference = \"tray\" needs [controller.osc.tray]".into()))?;
    let c3g = task
        .gains
        .as_ref()
        .and_then(|g| g.c3.as_ref())
        .ok_or_else(|| setup("reference = \"tray\" needs a gains file with [c3]".into()))?;
    let robot = task.controller_model();
    let m = build_model(robot)?;
    let objectives = build_objectives(&m, robot, cfg, g)?;
    let k_ee = objectives
        .iter()
        .position(|o| matches!(o.kind, ObjectiveKind::Translational { .. }))
        .ok_or_else(|| {
            setup("the tray OSC needs a translational (end-effector) objective".into())
        })?;
    let ee_point = match &objectives[k_ee].kind {
        ObjectiveKind::Translational { point, relative_to } if relative_to.is_empty() => *point,
        _ => {
            return Err(setup(format!(
                "objective `{}`: the end-effector objective must be in the world",
                objectives[k_ee].name
            )))
        }
    };
    let k_rot = objectives
        .iter()
        .position(|o| matches!(o.kind, ObjectiveKind::Rotational { .. }));
    let k_joint = objectives
        .iter()
        .position(|o| matches!(o.kind, ObjectiveKind::Joint { .. }));
    let (osc_acts, to_plant) = osc_actuators(robot, &m, actuators)?;
    let settings = osc_settings(g, cfg, m.nv);
    let map = CoordinateMap::new(q_names, v_names, &m)?;
    let obj = &tcfg.object;
    let find = |names: &[String], n: String| {
        names.iter().position(|x| *x == n).ok_or_else(|| {
            setup(format!(
                "controller.osc.tray.object: the plant has no `{n}`"
            ))
        })
    };
    let tray_q = find(q_names, format!("{obj}_qw"))?;
    let tray_v = find(v_names, format!("{obj}_wx"))?;
    // The projections in use, the task's first: one C3 solver each.
    let mut projections: Vec<&str> = vec![tcfg.projection.as_str()];
    for t in &tcfg.targets {
        if let Some(p) = t.projection.as_deref() {
            if !projections.contains(&p) {
                projections.push(p);
            }
        }
    }
    let targets: Vec<Target> = tcfg
        .targets
        .iter()
        .map(|t| {
            let mut x = DVector::zeros(NX);
            x.fixed_rows_mut::<3>(0).copy_from_slice(&t.ee);
            x.fixed_rows_mut::<4>(3).copy_from_slice(&t.tray_quaternion);
            x.fixed_rows_mut::<3>(7).copy_from_slice(&t.tray);
            let name = t.projection.as_deref().unwrap_or(&tcfg.projection);
            Target {
                x_des: x,
                idle: t.idle,
                solver: projections.iter().position(|p| *p == name).unwrap_or(0),
                xy: t.xy,
            }
        })
        .collect();
    let first = targets
        .first()
        .ok_or_else(|| setup("controller.osc.tray.targets is empty".into()))?;
    // The warm starts are shifted by the knots that elapse between solves (c3.md 2.6): one solve
    // per `solve_latency` (25 ms) against 75 ms knots is round(1/3) = 0 knots, not the solver's
    // default 1.
    let model = super::c3::tray_model(c3g)?;
    let period = if tcfg.measured_latency {
        0.0
    } else {
        tcfg.solve_latency
    };
    let shift = Some((period / c3g.dt).round() as usize);
    let solver = |name: &str, model: &TrayModel| -> Result<_, TaskError> {
        let projection = parse_projection(name)?;
        Ok(super::c3::tray_solver(
            c3g,
            projection,
            model,
            &first.x_des,
            shift,
        ))
    };
    let (costs, options) = solver(projections[0], &model)?;
    let mut mpc = TrayMpc::new(
        model,
        c3g.n as usize,
        c3g.dt,
        costs,
        options,
        first.x_des.clone(),
        c3g.orientation_gain,
    )
    .map_err(|e| setup(format!("tray C3: {e}")))?;
    for name in &projections[1..] {
        let (costs, options) = solver(name, mpc.model())?;
        mpc.add_solver(costs, options)
            .map_err(|e| setup(format!("tray C3 ({name}): {e}")))?;
    }
    mpc.select(first.solver)
        .map_err(|e| setup(format!("tray C3: {e}")))?;
    let projection_names: Vec<String> = projections.iter().map(|p| p.to_string()).collect();
    let (lcs_model, contact_names) = (mpc.model().clone(), mpc.model().contact_names());
    let (nq, nv, nobj) = (m.nq, m.nv, objectives.len());
    let input = TickInput {
        references: vec![None; nobj],
        weight_scale: vec![1.0; nobj],
        kd_scale: vec![1.0; nobj],
        vel_err: vec![None; nobj],
        contacts_active: vec![],
        lambda_des: vec![],
    };
    let ntargets = targets.len();
    let ee_xy_bounds = match &c3g.workspace {
        Some(ws) => [(ws.ee_min[0], ws.ee_max[0]), (ws.ee_min[1], ws.ee_max[1])],
        None => [(f64::NEG_INFINITY, f64::INFINITY); 2],
    };
    Ok(TrayController {
        osc: Osc::new(m, settings, objectives, vec![], vec![], osc_acts),
        qp: OscQpSolver::new().map_err(|e| setup(e.to_string()))?,
        aug: QpData::default(),
        map,
        q: DVector::zeros(nq),
        v: DVector::zeros(nv),
        input,
        u: vec![0.0; actuators.len()],
        to_plant,
        k_ee,
        k_rot,
        k_joint,
        ee_point,
        tray_q,
        tray_v,
        horizon: c3g.n as usize,
        plan_dt: c3g.dt,
        planner: Planner::Inline(Box::new(mpc)),
        solves_over_latency: 0,
        idle_clock: IdleClock::new(tcfg.idle_timer),
        cfg: tcfg,
        targets,
        current: 0,
        records: vec![TargetRecord::given(None); ntargets],
        ee_xy_bounds,
        started: false,
        hold_ee: Vector3::zeros(),
        active: None,
        pending: None,
        next_solve_at: 0.0,
        tau_bar: 0.0,
        solve_wall: Vec::new(),
        solving_target: 0,
        projections: projection_names,
        plans_used: 0,
        mpc_errors: 0,
        mpc_fallbacks: 0,
        predictions: 0,
        prediction_saturated: 0,
        osc_failures: 0,
        tick_times: super::timing::TickTimes::new(),
        x_lcs: DVector::zeros(NX),
        ee_err_sq: 0.0,
        ee_err_max: 0.0,
        force_err_sq: 0.0,
        ticks: 0,
        last_t: 0.0,
        last_tray: Vector3::zeros(),
        last_tray_quat: [1.0, 0.0, 0.0, 0.0],
        start_z: None,
        dropped_at: None,
        first_error: None,
        ee_override: None,
        last_x0: None,
        lcs_model,
        contact_names,
        plan_fresh: false,
    })
}

impl TrayController {
    /// The measured LCS state (Diss. 5.4.1 order) from the plant observation, with the arm's
    /// kinematics of the last [`Osc::update_model`], into `x` (length `NX`).
    fn lcs_state(&self, obs: &Observation, x: &mut DVector<f64>) {
        let d = self.osc.data();
        let p = self.ee_point.position(d);
        let pv = self.ee_point.velocity(d);
        x.fixed_rows_mut::<3>(0).copy_from(&p);
        for k in 0..7 {
            x[3 + k] = obs.q[self.tray_q + k];
        }
        x.fixed_rows_mut::<3>(NQ).copy_from(&pv);
        for k in 0..6 {
            x[NQ + 3 + k] = obs.v[self.tray_v + k];
        }
    }

    /// Eq. (5.12): the end-effector part of `x` replaced by the active plan's state at `t + τ̄`,
    /// saturated around the measured values.
    fn predict(&mut self, t: f64, x: &mut DVector<f64>) {
        let Some(plan) = &self.active else { return };
        if !self.cfg.predict_ee || self.tau_bar <= 0.0 {
            return;
        }
        let v_ee = x.fixed_rows::<3>(NQ).norm();
        if v_ee <= 0.01 {
            return;
        }
        let xp = plan.state(t + self.tau_bar);
        let a = self.cfg.prediction_max_accel;
        let (dp, dv) = (a * self.plan_dt * self.plan_dt, a * self.plan_dt);
        let mut saturated = false;
        for (i, lim) in [
            (0, dp),
            (1, dp),
            (2, dp),
            (NQ, dv),
            (NQ + 1, dv),
            (NQ + 2, dv),
        ] {
            let c = xp[i].clamp(x[i] - lim, x[i] + lim);
            saturated |= c != xp[i];
            x[i] = c;
        }
        self.predictions += 1;
        if saturated {
            self.prediction_saturated += 1;
        }
    }

    /// Starts a solve at time `t` from the measured LCS state `x`: inline, with its latency
    /// modeled, or in the MPC's thread.
    fn start_solve(&mut self, t: f64, mut x: DVector<f64>) {
        self.predict(t, &mut x);
        self.last_x0 = Some(x.clone());
        self.solving_target = self.current;
        let mpc = match &mut self.planner {
            Planner::Inline(mpc) => mpc,
            Planner::Thread(th) => {
                let target = &self.targets[self.current];
                if !th.start(t, x, target.x_des.clone(), target.solver) {
                    // The thread has ended (its solver panicked): no more plans; the OSC
                    // keeps tracking the last one.
                    self.planner = Planner::Stopped;
                    self.mpc_errors += 1;
                    self.first_error
                        .get_or_insert(format!("t = {t:.3} s: the C3 thread stopped"));
                }
                return;
            }
            Planner::Stopped => return,
        };
        let wall = Instant::now();
        let result = match mpc.solve(&x) {
            Ok(_) => Ok(SolvedPlan::of(mpc)),
            Err(e) => Err(e.to_string()),
        };
        let elapsed = wall.elapsed().as_secs_f64();
        let latency = if self.cfg.measured_latency {
            elapsed.max(1e-4)
        } else {
            self.cfg.solve_latency
        };
        self.finish_solve(t, elapsed, latency, result);
    }

    /// Takes a threaded solve that has finished by `t`. With `measured_latency` its plan is
    /// available from now; else from `solve_latency` after its start, as on the simulated
    /// clock (the plan timing the gains were tuned with), or from now if it took longer.
    fn poll_thread(&mut self, t: f64) {
        let Planner::Thread(th) = &mut self.planner else {
            return;
        };
        let Some((started, done)) = th.poll() else {
            return;
        };
        let took = (t - started).max(1e-4);
        let latency = if self.cfg.measured_latency {
            took
        } else {
            if took > self.cfg.solve_latency {
                self.solves_over_latency += 1;
            }
            took.max(self.cfg.solve_latency)
        };
        self.finish_solve(started, done.wall, latency, done.result);
    }

    /// The bookkeeping of a solve that started at `t`, took `wall` s of wall time and whose
    /// plan is available `latency` s after `t`: the filtered solve time τ̄, the next solve's
    /// time and the plan, time-parameterised from `t + τ̄` (5.5.4).
    fn finish_solve(&mut self, t: f64, wall: f64, latency: f64, result: SolveResult) {
        self.solve_wall
            .push((wall, self.targets[self.solving_target].solver));
        let alpha = self.cfg.solve_time_filter_alpha;
        self.tau_bar = if self.tau_bar <= 0.0 {
            latency
        } else {
            (1.0 - alpha) * latency + alpha * self.tau_bar
        };
        self.next_solve_at = t + latency;
        match result {
            Ok(solved) => {
                if solved.fallback {
                    self.mpc_fallbacks += 1;
                }
                let z = &solved.z;
                let nl = self.lcs_model.num_lambda();
                let knots = self.horizon.min(z.len());
                let plan = TimedPlan {
                    t0: t + self.tau_bar,
                    dt: self.plan_dt,
                    x: z[..knots]
                        .iter()
                        .map(|z| z.rows(0, NX).into_owned())
                        .collect(),
                    u: z[..knots]
                        .iter()
                        .map(|z| Vector3::new(z[NX + nl], z[NX + nl + 1], z[NX + nl + 2]))
                        .collect(),
                    record: PlanRecord::new(
                        &self.lcs_model,
                        &self.contact_names,
                        (t, t + self.tau_bar, self.plan_dt),
                        (
                            self.solving_target,
                            &self.targets[self.solving_target].x_des,
                        ),
                        &solved,
                        knots,
                    ),
                };
                debug_assert_eq!(NU, 3);
                self.pending = Some((t + latency, plan));
            }
            Err(e) => {
                self.mpc_errors += 1;
                if self.first_error.is_none() {
                    self.first_error = Some(format!("t = {t:.3} s: {e}"));
                }
            }
        }
    }

    /// Target bookkeeping at time `t` with the tray at `p`, orientation `quat` ([w, x, y, z]).
    fn update_target(&mut self, t: f64, p: &Vector3<f64>, quat: &[f64; 4]) {
        let tg = &self.targets[self.current];
        let dist = (p - tg.tray()).norm();
        let angle = quat_angle_deg(quat, &tg.x_des);
        let rec = &mut self.records[self.current];
        rec.min_distance = rec.min_distance.min(dist);
        let turned = self.cfg.reach_angle_deg.is_none_or(|a| angle <= a);
        let within = dist <= self.cfg.reach_radius && turned;
        if within && rec.reached_at.is_none() {
            rec.reached_at = Some(t);
        }
        if self.idle_clock.due(t, within, tg.idle) && self.current + 1 < self.targets.len() {
            self.current += 1;
            self.idle_clock.restart();
            self.records[self.current] = TargetRecord::given(Some(t));
            let ee = self.ee_point.position(self.osc.data());
            self.targets[self.current].resolve(p, &ee, &self.ee_xy_bounds);
            // Neither call fails: build checked the target's length and solver index.
            // The MPC's thread takes both with each solve.
            if let Planner::Inline(mpc) = &mut self.planner {
                let target = &self.targets[self.current];
                let _ = mpc.set_target(target.x_des.clone());
                let _ = mpc.select(target.solver);
            }
        }
    }

    fn tick_inner(&mut self, obs: &Observation) {
        let t = obs.t;
        self.plan_fresh = false;
        self.map.apply(&obs.q, &obs.v, &mut self.q, &mut self.v);
        // Kinematics first: the LCS state and the references come from them; the objectives
        // are evaluated once the references are set.
        self.osc.update_model(&self.q, &self.v);
        if !self.started {
            self.started = true;
            self.hold_ee = self.ee_point.position(self.osc.data());
            for k in 0..self.osc.objectives.len() {
                let o = &self.osc.objectives[k];
                let r = if Some(k) == self.k_rot {
                    Reference::at_rest(DVector::from_vec(vec![1.0, 0.0, 0.0, 0.0]), 3)
                } else if let (true, ObjectiveKind::Joint { coords }) =
                    (Some(k) == self.k_joint, &o.kind)
                {
                    let y = DVector::from_iterator(
                        coords.len(),
                        coords.iter().map(|&(iq, _)| self.q[iq]),
                    );
                    Reference::at_rest(y, o.dim())
                } else {
                    // Other objectives (and the end effector until the first plan): hold.
                    self.osc.hold_reference(k, &self.q, &self.v)
                };
                self.input.references[k] = Some(r);
            }
            self.records[0] = TargetRecord::given(Some(t));
        }
        // The measured LCS state, in a buffer kept across ticks.
        let mut x = std::mem::take(&mut self.x_lcs);
        self.lcs_state(obs, &mut x);
        let tray = Vector3::new(x[7], x[8], x[9]);
        self.last_tray = tray;
        let z0 = *self.start_z.get_or_insert(tray.z);
        if self.dropped_at.is_none() && tray.z < z0 - DROP_DEPTH {
            self.dropped_at = Some(t);
        }
        self.last_tray_quat = [x[3], x[4], x[5], x[6]];
        self.last_t = t;
        let quat = self.last_tray_quat;
        self.update_target(t, &tray, &quat);
        // The MPC: on the simulated clock, or its thread's finished solve.
        self.poll_thread(t);
        if let Some((ready, _)) = &self.pending {
            if t + 1e-9 >= *ready {
                self.active = self.pending.take().map(|(_, mut p)| {
                    p.record.used_from = t;
                    p
                });
                self.plans_used += 1;
                self.plan_fresh = true;
            }
        }
        let thread_busy = matches!(&self.planner, Planner::Thread(th) if th.busy());
        if self.ee_override.is_none()
            && self.pending.is_none()
            && !thread_busy
            && t + 1e-9 >= self.next_solve_at
        {
            self.start_solve(t, x.clone());
        }
        // References from the plan (or the fixed trajectory of `track`).
        let weight = Vector3::new(0.0, 0.0, self.lcs_model.ee_mass * self.lcs_model.gravity);
        let (y_ee, ydot_ee, u_lcs) = match (&self.ee_override, &self.active) {
            (Some(f), _) => {
                let (y, yd, lam) = (f.0)(t);
                (y, yd, Some(lam + weight))
            }
            (None, Some(p)) => {
                let (y, yd) = p.ee(t);
                (y, yd, Some(p.force(t)))
            }
            (None, None) => (self.hold_ee, Vector3::zeros(), None),
        };
        if let Some(Some(r)) = self.input.references.get_mut(self.k_ee) {
            r.y.copy_from_slice(y_ee.as_slice());
            r.ydot.copy_from_slice(ydot_ee.as_slice());
        }
        let e = (y_ee - x.fixed_rows::<3>(0)).norm();
        self.x_lcs = x;
        self.ee_err_sq += e * e;
        self.ee_err_max = self.ee_err_max.max(e);
        self.ticks += 1;
        self.osc.evaluate(&self.q, &self.v, &self.input);
        self.osc.build(&self.v, &self.input);
        // λ_ee = u_lcs − m_ee g e_z: the force the plate exerts on the tray.
        let lambda_ee = u_lcs.map(|u| u - weight);
        let solved = if self.cfg.force_objective {
            self.solve_with_force(lambda_ee.unwrap_or_else(Vector3::zeros))
        } else {
            super::osc::solve_to_plant(
                &mut self.osc,
                &mut self.qp,
                &self.input,
                &self.to_plant,
                &mut self.u,
            )
        };
        if !solved {
            self.osc_failures += 1;
        }
    }

    /// The OSC's QP with the force variables of (5.13) appended; writes the plant torques.
    fn solve_with_force(&mut self, lambda_ee: Vector3<f64>) -> bool {
        let src = &self.osc.qp;
        let (n, me, mi) = (src.p.nrows(), src.a_eq.nrows(), src.a_in.nrows());
        let nv = self.osc.model.nv;
        self.aug.resize(n + 3, me, mi);
        let a = &mut self.aug;
        a.p.view_mut((0, 0), (n, n)).copy_from(&src.p);
        a.q.rows_mut(0, n).copy_from(&src.q);
        a.a_eq.view_mut((0, 0), (me, n)).copy_from(&src.a_eq);
        a.b_eq.copy_from(&src.b_eq);
        a.a_in.view_mut((0, 0), (mi, n)).copy_from(&src.a_in);
        a.l_in.copy_from(&src.l_in);
        a.u_in.copy_from(&src.u_in);
        let w = self.cfg.w_force;
        let j = &self.osc.evaluations()[self.k_ee].j;
        for c in 0..3 {
            a.p[(n + c, n + c)] = w;
            a.q[n + c] = -w * lambda_ee[c];
            // Dynamics rows: M v̇ − B u + J_eeᵀ λ = −C − D v.
            for r in 0..nv {
                a.a_eq[(r, n + c)] = j[(c, r)];
            }
        }
        match self.qp.solve(&mut self.aug) {
            Ok(x) => {
                let lam = Vector3::new(x[n], x[n + 1], x[n + 2]);
                self.force_err_sq += (lam - lambda_ee).norm_squared();
                self.osc.read_solution(&x.as_slice()[..n], &self.input);
                super::osc::torques_to_plant(&self.osc, &self.to_plant, &mut self.u);
                true
            }
            Err(_) => false,
        }
    }

    /// Tracks `trajectory` with the OSC instead of the MPC's plan (the MPC does not run).
    pub fn track(&mut self, trajectory: EeTrajectory) {
        self.ee_override = Some(Override(trajectory));
    }

    /// The end-effector reference and the plate-centre position of the last tick (m).
    pub fn ee_reference_and_position(&self) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let r = self.input.references.get(self.k_ee)?.as_ref()?;
        let p = self.ee_point.position(self.osc.data());
        Some((Vector3::new(r.y[0], r.y[1], r.y[2]), p))
    }

    /// The plate's orientation error (rad) at the last tick.
    pub fn orientation_error(&self) -> Option<f64> {
        let k = self.k_rot?;
        Some(self.osc.evaluations()[k].err.norm())
    }

    /// Targets reached so far.
    pub fn targets_reached(&self) -> usize {
        self.records
            .iter()
            .filter(|r| r.reached_at.is_some())
            .count()
    }

    /// Index of the current target.
    pub fn current_target(&self) -> usize {
        self.current
    }

    /// The LCS state the last MPC solve started from (Diss. 5.4.1 order, after the eq. 5.12
    /// prediction) and that solve's MPC (its LCS, plan and statistics), for diagnostics.
    pub fn last_solve(&self) -> Option<(&DVector<f64>, &TrayMpc)> {
        match &self.planner {
            Planner::Inline(mpc) => self.last_x0.as_ref().map(|x| (x, &**mpc)),
            _ => None,
        }
    }

    /// The plan in use: its first knot's time (s), the end-effector/tray states and the inputs
    /// u_lcs of its knots.
    pub fn active_plan(&self) -> Option<PlanKnots<'_>> {
        self.active.as_ref().map(|p| (p.t0, &p.x[..], &p.u[..]))
    }

    /// Plans taken into use so far.
    pub fn plans_used(&self) -> u64 {
        self.plans_used
    }

    /// Whether the MPC runs in a thread of its own ([`Controller::use_wall_clock`]).
    pub fn threaded(&self) -> bool {
        matches!(self.planner, Planner::Thread(_))
    }
}

impl Controller for TrayController {
    fn tick(&mut self, obs: &Observation) -> &[f64] {
        let start = Instant::now();
        let solves = self.solve_wall.len();
        self.tick_inner(obs);
        // Inline solves stand for the MPC's own process; threaded ones are not in the tick.
        let mpc: f64 = if self.threaded() {
            0.0
        } else {
            self.solve_wall[solves..].iter().map(|(w, _)| w).sum()
        };
        self.tick_times
            .record((start.elapsed().as_secs_f64() - mpc).max(0.0));
        &self.u
    }

    /// Moves the MPC into its own thread. A solve starts from the state of the tick that
    /// starts it, and its plan is taken at the first tick after it has finished, no earlier
    /// than `solve_latency` after its start (with `measured_latency`: as soon as it has
    /// finished, and the next solve starts at once).
    fn use_wall_clock(&mut self) {
        self.planner = match std::mem::replace(&mut self.planner, Planner::Stopped) {
            Planner::Inline(mpc) => match MpcThread::spawn(*mpc) {
                Ok(th) => Planner::Thread(th),
                Err(e) => {
                    self.mpc_errors += 1;
                    self.first_error
                        .get_or_insert(format!("cannot start the C3 thread: {e}"));
                    Planner::Stopped
                }
            },
            already => already,
        };
    }

    fn diagnostics(&self) -> Option<super::controller::TickDiagnostics<'_>> {
        Some(super::controller::TickDiagnostics {
            fsm_state: self.current as i32,
            osc: self.osc.diagnostics(),
            plan: if self.plan_fresh {
                self.active.as_ref().map(|p| &p.record)
            } else {
                None
            },
        })
    }

    fn report(&self) -> Option<serde_json::Value> {
        let last = &self.targets[self.current];
        let pos_err = (self.last_tray - last.tray()).norm();
        let angle = quat_angle_deg(&self.last_tray_quat, &last.x_des);
        let reached = self.targets_reached();
        let n = self.ticks.max(1) as f64;
        let sim_time = self.last_t.max(1e-9);
        // {solves, p50, p99, max} (ms) of one solver's solves (None: all of them).
        let quantiles = |solver: Option<usize>| {
            let mut wall: Vec<f64> = self
                .solve_wall
                .iter()
                .filter(|(_, s)| solver.is_none_or(|k| k == *s))
                .map(|(w, _)| *w)
                .collect();
            wall.sort_by(f64::total_cmp);
            let pick = |p: f64| {
                wall.get(((wall.len() as f64 - 1.0) * p).round() as usize)
                    .map_or(0.0, |x| x * 1e3)
            };
            serde_json::json!({ "solves": wall.len(), "p50": pick(0.5), "p99": pick(0.99), "max": pick(1.0) })
        };
        let by_projection: serde_json::Map<String, serde_json::Value> = self
            .projections
            .iter()
            .enumerate()
            .map(|(k, name)| (name.clone(), quantiles(Some(k))))
            .collect();
        Some(serde_json::json!({
            "tray": {
                "success": reached == self.targets.len(),
                "targets_total": self.targets.len(),
                "targets_reached": reached,
                "current_target": self.current,
                "targets": self.records.iter().zip(&self.targets).map(|(r, tg)| serde_json::json!({
                    "tray": tg.tray().as_slice(),
                    "ee": [tg.x_des[0], tg.x_des[1], tg.x_des[2]],
                    "given_at": r.given_at,
                    "reached_at": r.reached_at,
                    "min_distance": if r.min_distance.is_finite() { Some(r.min_distance) } else { None },
                })).collect::<Vec<_>>(),
                "final_tray_position": [self.last_tray.x, self.last_tray.y, self.last_tray.z],
                "final_position_error": pos_err,
                "final_orientation_error_deg": angle,
                "dropped_at": self.dropped_at,
                "object": self.cfg.object,
                "ee_objective": self.osc.objectives[self.k_ee].name,
            },
            "mpc": {
                "projection": self.cfg.projection,
                "target_projections": self
                    .targets
                    .iter()
                    .map(|t| &self.projections[t.solver])
                    .collect::<Vec<_>>(),
                "solves": self.solve_wall.len(),
                "plans_used": self.plans_used,
                "plan_rate_hz": self.plans_used as f64 / sim_time,
                "latency_model": match (self.cfg.measured_latency, self.threaded()) {
                    (true, false) => "measured".to_string(),
                    (true, true) => "measured, C3 thread".to_string(),
                    (false, false) => format!("fixed {} s", self.cfg.solve_latency),
                    (false, true) => format!("at least {} s, C3 thread", self.cfg.solve_latency),
                },
                "filtered_solve_time": self.tau_bar,
                "solve_wall_ms": quantiles(None),
                "solve_wall_ms_by_projection": by_projection,
                "errors": self.mpc_errors,
                "first_error": self.first_error,
                "fallback_plans": self.mpc_fallbacks,
                "solves_over_latency": self.solves_over_latency,
                "ee_predictions": self.predictions,
                "ee_predictions_saturated": self.prediction_saturated,
            },
            "osc_tick": self.tick_times.stats(),
            "qp_failures": self.osc_failures,
            "qp_fallbacks_to_clarabel": self.qp.fallbacks,
            "ee_tracking_error_m": { "rms": (self.ee_err_sq / n).sqrt(), "max": self.ee_err_max },
            "force_objective": self.cfg.force_objective,
            "force_error_rms_n": (self.force_err_sq / n).sqrt(),
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn target(xy: TargetXy) -> Target {
        let mut x_des = DVector::zeros(NX);
        x_des
            .fixed_rows_mut::<3>(0)
            .copy_from_slice(&[0.60, 0.0, 0.590]);
        x_des[3] = 1.0;
        x_des
            .fixed_rows_mut::<3>(7)
            .copy_from_slice(&[0.60, 0.0, 0.605]);
        Target {
            x_des,
            idle: 0.5,
            solver: 0,
            xy,
        }
    }

    /// The idle time of Table 5.1 on both timers, for a tray that reaches its target at 1.0 s,
    /// leaves its reach at 1.2 s and is back at 1.3 s (idle 0.5 s, 1 ms ticks): from the first
    /// entry the next target is due at 1.5 s, outside the reach or not; within reach only
    /// once it has stayed 0.5 s, from 1.3 s, so at 1.8 s. Never before the tray has come.
    #[test]
    fn the_idle_time_starts_at_the_first_reach_or_at_each_entry() {
        let within = |t: f64| (1.0..1.2).contains(&t) || t >= 1.3;
        let first_due = |timer: IdleTimer| {
            let mut clock = IdleClock::new(timer);
            (0..3000)
                .map(|k| k as f64 * 1e-3)
                .find(|&t| clock.due(t, within(t), 0.5))
        };
        let at = first_due(IdleTimer::FirstReach).expect("due");
        assert!((at - 1.5).abs() < 1e-9, "first_reach: due at {at}");
        let at = first_due(IdleTimer::WithinReach).expect("due");
        assert!((at - 1.8).abs() < 1e-9, "within_reach: due at {at}");
        // A tray that never comes: never due; and a new target starts a new idle time.
        let mut clock = IdleClock::new(IdleTimer::FirstReach);
        assert!(!(0..3000).any(|k| clock.due(k as f64 * 1e-3, false, 0.5)));
        assert!(clock.due(3.0, true, 0.0));
        clock.restart();
        assert!(!clock.due(3.1, false, 0.0));
    }

    /// Each `xy` mode moves only the x, y it names, and the written z and orientation stay.
    #[test]
    fn a_target_takes_its_xy_from_where_the_tray_sits_on_the_plate() {
        let bounds = [(0.4, 0.6), (-0.1, 0.1)];
        // The tray 6.5 cm ahead of the plate centre and 1 cm to the side.
        let tray = Vector3::new(0.515, 0.01, 0.50);
        let ee = Vector3::new(0.45, 0.0, 0.485);
        let written = target(TargetXy::Given);

        let mut given = target(TargetXy::Given);
        given.resolve(&tray, &ee, &bounds);
        assert_eq!(given.x_des, written.x_des);
        assert_eq!(given.tray(), written.tray());

        let mut in_place = target(TargetXy::InPlace);
        in_place.resolve(&tray, &ee, &bounds);
        assert_eq!(in_place.tray(), Vector3::new(0.515, 0.01, 0.605));
        assert_eq!(in_place.x_des.rows(7, 3).as_slice(), &[0.515, 0.01, 0.605]);
        assert_eq!(in_place.x_des.rows(0, 3).as_slice(), &[0.45, 0.0, 0.590]);
        assert_eq!(in_place.x_des.rows(3, 4), written.x_des.rows(3, 4));

        // The plate keeps its offset behind the tray: 0.60 - 0.065 = 0.535, y -0.01.
        let mut keep = target(TargetXy::KeepOffset);
        keep.resolve(&tray, &ee, &bounds);
        assert_eq!(keep.tray(), written.tray());
        assert_eq!(keep.x_des.rows(7, 3), written.x_des.rows(7, 3));
        assert!((keep.x_des[0] - 0.535).abs() < 1e-12, "{}", keep.x_des[0]);
        assert!((keep.x_des[1] + 0.01).abs() < 1e-12, "{}", keep.x_des[1]);
        assert_eq!(keep.x_des[2], 0.590);

        // A plate ahead of the tray would be sent beyond the workspace: it stops at its bound.
        let mut clamped = target(TargetXy::KeepOffset);
        clamped.resolve(
            &Vector3::new(0.45, 0.0, 0.5),
            &Vector3::new(0.50, 0.15, 0.485),
            &bounds,
        );
        assert_eq!(clamped.x_des[0], 0.6);
        assert_eq!(clamped.x_des[1], 0.1);
    }
}
