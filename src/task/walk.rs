//! The five-link biped's joint-space walking controller (Diss. 4.4): the OSC with one joint
//! objective over the 4 actuated hip and knee angles (gains/five_link_walk.toml), tracking the
//! periodic gait of a trajectory file, the stance foot's no-slip contact switched at the gait's
//! nominal impact times, and the impact-invariant projection (Diss. (4.4)-(4.12)) around every
//! nominal impact, in one of the three modes of 4.3.1.
//!
//! Timing, as in dairlib's `run_joint_space_walking_controller` and Diss. 4.3.1 ("switching
//! contact modes at the nominal impact time"): the reference is time-based, so at the nominal
//! impact t_s its joint velocities jump to the post-impact values, and the contact set switches
//! at t_s to the new stance foot whether or not it has touched down. With a late touchdown the
//! default controller therefore tracks the post-impact reference with the robot still
//! pre-impact (Diss. Fig. 4.3) and drives the airborne swing leg towards it.
//!
//! It measures what Fig. 4.8 shows, per nominal impact (`impacts` in the report) and over all
//! projection windows (`|t - t_s| < 1.5 T`): the RMS joint-velocity error `q̇_des - q̇` of the
//! impacting leg (the swing leg that touches down: its hip and knee) and of the non-impacting
//! leg, the OSC's velocity error `ẏ_des - ẏ_proj` (4.9) (dairlib's logged `error_ydot`), the
//! touchdown time of the impacting foot (its height in the controller model crossing 0), the
//! raw error split at the touchdown, and the largest impacting-leg torque.

use super::controller::Controller;
use super::{build_model, TaskError};
use crate::config::LoadedTask;
use crate::control::osc::impact_invariant::{
    Capacity, ImpactInput, ImpactInvariant, ImpactMode, ImpactTiming,
};
use crate::control::osc::objective::{Objective, ObjectiveKind, Reference};
use crate::control::osc::qp::OscQpSolver;
use crate::control::osc::{Osc, TickInput};
use crate::model::constraints::BodyPoint;
use crate::model::Model;
use crate::plant::Observation;
use crate::reference::gait::{Leg, PeriodicGait, FIVE_LINK_JOINTS};
use nalgebra::{DMatrix, DVector, Vector3};

/// Joint-velocity error accumulators inside the projection windows, per leg role.
#[derive(Debug, Default, Clone, Copy)]
struct Rms {
    sum: f64,
    n: usize,
}

impl Rms {
    fn add(&mut self, e: f64) {
        self.sum += e * e;
        self.n += 1;
    }
    fn value(&self) -> f64 {
        if self.n > 0 {
            (self.sum / self.n as f64).sqrt()
        } else {
            0.0
        }
    }
}

/// What happened around one nominal impact (one projection window, `α > 0`).
#[derive(Debug, Clone)]
struct ImpactWindow {
    /// Nominal impact time t_s (s).
    nominal: f64,
    /// The leg that touches down.
    leg: Leg,
    /// First time the impacting foot's height (controller model, measured state) crosses 0
    /// inside the window, linearly interpolated between ticks.
    touchdown: Option<f64>,
    /// Previous tick's (t, foot height) for the crossing.
    last_height: Option<(f64, f64)>,
    /// Raw joint-velocity error `q̇_des − q̇` (what Fig. 4.8 plots).
    raw_hit: Rms,
    raw_other: Rms,
    /// The OSC's velocity error `ẏ_des − ẏ_proj` of (4.9), as dairlib's OSC debug output logs
    /// it (`error_ydot`, what the IROS 2021 plotting script of this study draws): projected
    /// for `invariant`, raw for `default` and `no_derivative` (K_d = 0 there, the error is
    /// unchanged).
    fb_hit: Rms,
    fb_other: Rms,
    /// Raw errors from the touchdown on, and between the nominal impact and the touchdown
    /// (whichever comes first): where the reference and the robot are on different sides of
    /// the impact.
    raw_hit_after: Rms,
    raw_other_after: Rms,
    raw_hit_gap: Rms,
    /// Largest |u| of the impacting leg's hip and knee (N m).
    max_torque_hit: f64,
    ticks: usize,
}

impl ImpactWindow {
    fn new(nominal: f64, leg: Leg) -> Self {
        Self {
            nominal,
            leg,
            touchdown: None,
            last_height: None,
            raw_hit: Rms::default(),
            raw_other: Rms::default(),
            fb_hit: Rms::default(),
            fb_other: Rms::default(),
            raw_hit_after: Rms::default(),
            raw_other_after: Rms::default(),
            raw_hit_gap: Rms::default(),
            max_torque_hit: 0.0,
            ticks: 0,
        }
    }

    fn report(&self) -> serde_json::Value {
        serde_json::json!({
            "nominal_time": self.nominal,
            "leg": format!("{:?}", self.leg).to_lowercase(),
            "touchdown_time": self.touchdown,
            "touchdown_after_nominal_ms": self.touchdown.map(|t| (t - self.nominal) * 1e3),
            "rms_joint_velocity_error_impacting_leg": self.raw_hit.value(),
            "rms_joint_velocity_error_non_impacting_leg": self.raw_other.value(),
            "rms_joint_velocity_error_impacting_leg_after_touchdown": self.raw_hit_after.value(),
            "rms_joint_velocity_error_non_impacting_leg_after_touchdown":
                self.raw_other_after.value(),
            "rms_joint_velocity_error_impacting_leg_nominal_to_touchdown": self.raw_hit_gap.value(),
            "rms_osc_velocity_error_impacting_leg": self.fb_hit.value(),
            "rms_osc_velocity_error_non_impacting_leg": self.fb_other.value(),
            "max_abs_torque_impacting_leg": self.max_torque_hit,
            "ticks": self.ticks,
        })
    }
}

/// The walking controller.
#[derive(Debug)]
pub struct WalkController {
    osc: Osc,
    gait: PeriodicGait,
    impact: ImpactInvariant,
    input: TickInput,
    to_plant: Vec<Option<usize>>,
    /// (q index, v index) in plant coordinates of the 4 joints, FIVE_LINK_JOINTS order.
    plant_joints: [(usize, usize); 4],
    u: Vec<f64>,
    jl: DMatrix<f64>,
    j3: DMatrix<f64>,
    jh: DMatrix<f64>,
    ydot_err: DVector<f64>,
    impacting: Rms,
    non_impacting: Rms,
    windows: Vec<ImpactWindow>,
    /// The projection window T (s; 0 = no projection).
    impact_window: f64,
    /// Index into `u` of the actuator of each FIVE_LINK_JOINTS joint.
    joint_actuator: [usize; 4],
    window_ticks: usize,
    failures: u64,
    tick_times: super::timing::TickTimes,
    mode: ImpactMode,
    qp: OscQpSolver,
}

fn leg_joints(leg: Leg) -> [usize; 2] {
    // Indices into FIVE_LINK_JOINTS = [left_hip, right_hip, left_knee, right_knee].
    match leg {
        Leg::Left => [0, 2],
        Leg::Right => [1, 3],
    }
}

/// Builds the walking controller of `task` (kind "osc", reference "gait").
pub fn build(
    task: &LoadedTask,
    q_names: &[String],
    v_names: &[String],
    actuators: &[String],
) -> Result<WalkController, TaskError> {
    let setup = TaskError::Setup;
    let (cfg, gains) = super::osc::osc_sections(task)?;
    let (_, traj) = super::osc::load_trajectory(task, cfg)?;
    let gait = PeriodicGait::new(traj).map_err(|e| setup(e.to_string()))?;
    let robot = task.controller_model();
    let m: Model = build_model(robot)?;
    let merr = |e: crate::model::ModelError| setup(format!("{}: {e}", robot.source.display()));
    let o = gains
        .objectives
        .iter()
        .find(|o| cfg.objectives.contains(&o.name))
        .ok_or_else(|| setup("no objective of [controller.osc] in the gains file".into()))?;
    let mut coords = Vec::new();
    for j in FIVE_LINK_JOINTS {
        let b = m.joint_body(j).map_err(merr)?;
        coords.push((m.bodies[b].q_idx, m.bodies[b].v_idx));
    }
    let ex = |d: &crate::config::Diag| {
        d.expand(4)
            .map(DVector::from_vec)
            .ok_or_else(|| setup(format!("objective `{}` needs 1 or 4 values", o.name)))
    };
    // The gains file's joint order may differ from FIVE_LINK_JOINTS: permute by name.
    let perm: Vec<usize> = FIVE_LINK_JOINTS
        .iter()
        .map(|j| o.joints.iter().position(|x| x == j).unwrap_or(0))
        .collect();
    let pick = |v: DVector<f64>| DVector::from_iterator(4, perm.iter().map(|&i| v[i]));
    let objective = Objective {
        name: o.name.clone(),
        kind: ObjectiveKind::Joint { coords },
        w: pick(ex(&o.w)?),
        kp: pick(ex(&o.kp)?),
        kd: pick(ex(&o.kd)?),
        yaw_frame: None,
    };
    let mut contacts = Vec::new();
    for leg in ["left_foot", "right_foot"] {
        let c = robot
            .contacts
            .iter()
            .find(|c| c.name == leg)
            .ok_or_else(|| setup(format!("robot has no contact `{leg}`")))?;
        contacts.push(
            BodyPoint::new(
                &m,
                &c.frame,
                &Vector3::new(c.point[0], c.point[1], c.point[2]),
            )
            .map_err(merr)?,
        );
    }
    let (acts, to_plant) = super::osc::osc_actuators(robot, &m, actuators)?;
    let mut plant_joints = [(0, 0); 4];
    for (k, j) in FIVE_LINK_JOINTS.iter().enumerate() {
        let iq = q_names
            .iter()
            .position(|n| n == j)
            .ok_or_else(|| setup(format!("plant has no `{j}`")))?;
        let iv = v_names
            .iter()
            .position(|n| *n == format!("{j}dot"))
            .ok_or_else(|| setup(format!("plant has no `{j}dot`")))?;
        plant_joints[k] = (iq, iv);
    }
    let mut joint_actuator = [0; 4];
    for (k, j) in FIVE_LINK_JOINTS.iter().enumerate() {
        joint_actuator[k] = actuators
            .iter()
            .position(|a| {
                robot
                    .actuators
                    .iter()
                    .any(|r| r.name == *a && r.joint == *j)
            })
            .ok_or_else(|| setup(format!("no actuator drives `{j}`")))?;
    }
    // The task's impact_window / impact_tau over the gains' (T = 0: no projection).
    let (settings, impact_window) = super::osc::impact_settings(gains, cfg)?;
    let mode = settings.mode;
    let nv = m.nv;
    let impact = ImpactInvariant::new(
        settings,
        Capacity {
            nv,
            max_ny: 4,
            max_nlambda: 2,
            max_nh: 0,
        },
    )
    .map_err(|e| setup(e.to_string()))?;
    let osc_settings = super::osc::osc_settings(gains, cfg, nv);
    Ok(WalkController {
        osc: Osc::new(m, osc_settings, vec![objective], contacts, vec![], acts),
        gait,
        impact,
        input: TickInput {
            references: vec![None],
            weight_scale: vec![1.0],
            kd_scale: vec![1.0],
            vel_err: vec![None],
            contacts_active: vec![true, false],
            lambda_des: vec![],
        },
        to_plant,
        plant_joints,
        u: vec![0.0; actuators.len()],
        jl: DMatrix::zeros(2, nv),
        j3: DMatrix::zeros(3, nv),
        jh: DMatrix::zeros(0, nv),
        ydot_err: DVector::zeros(4),
        impacting: Rms::default(),
        non_impacting: Rms::default(),
        windows: Vec::new(),
        impact_window,
        joint_actuator,
        window_ticks: 0,
        failures: 0,
        tick_times: super::timing::TickTimes::new(),
        mode,
        qp: OscQpSolver::new().map_err(|e| setup(e.to_string()))?,
    })
}

impl WalkController {
    /// The gait being tracked.
    pub fn gait(&self) -> &PeriodicGait {
        &self.gait
    }

    fn tick_inner(&mut self, obs: &Observation) {
        let t = obs.t;
        let tg = self.gait.joint_targets(t);
        let stance = self.gait.stance(t);
        self.input.references[0] = Some(Reference {
            y: DVector::from_column_slice(&tg.q),
            ydot: DVector::from_column_slice(&tg.v),
            yddot: DVector::from_column_slice(&tg.vdot),
        });
        self.input.contacts_active[0] = stance == Leg::Left;
        self.input.contacts_active[1] = stance == Leg::Right;
        // The controller model is the plant's model (five-link: same coordinates).
        self.osc.update(&obs.q, &obs.v, &self.input);
        let ev = &self.osc.evaluations()[0];
        for k in 0..4 {
            self.ydot_err[k] = tg.v[k] - ev.ydot[k];
        }
        // Impact-invariant projection around the nearest nominal impact: J_λ = the touching-down
        // foot's (x, z) rows; J_h empty (the stance foot is ambiguous across the switch, fn. 5).
        let imp = self.gait.nearest_impact(t);
        let timing = ImpactTiming {
            t,
            t_impact: imp.map(|i| i.time),
            distance: None,
        };
        if let Some(i) = imp {
            let foot = if i.leg == Leg::Left { 0 } else { 1 };
            self.osc.contacts[foot].jacobian(&self.osc.model, self.osc.data(), &mut self.j3, 0);
            self.jl.set_row(0, &self.j3.row(0));
            self.jl.set_row(1, &self.j3.row(2));
        }
        let input = ImpactInput {
            mass: self.osc.data().mass.as_view(),
            j_y: self.osc.evaluations()[0].j.as_view(),
            j_lambda: self.jl.as_view(),
            j_h: self.jh.as_view(),
            v: obs.v.as_view(),
            ydot_err: self.ydot_err.as_view(),
        };
        let alpha = match self.impact.update(&timing, &input) {
            Ok(_) => self.impact.alpha(),
            Err(_) => 0.0,
        };
        let projected = DVector::from_column_slice(self.impact.ydot_error().as_slice());
        self.input.vel_err[0] = Some(projected);
        self.input.kd_scale[0] = 1.0;
        // Fig. 4.8's measurement: raw joint-velocity errors inside the window (and the error
        // the feedback law acts on, and the impacting foot's touchdown).
        let in_window = match imp {
            Some(i) if alpha > 0.0 => Some(i),
            _ => None,
        };
        if let Some(i) = in_window {
            self.window_ticks += 1;
            if self.windows.last().is_none_or(|w| w.nominal != i.time) {
                self.windows.push(ImpactWindow::new(i.time, i.leg));
            }
            let foot = if i.leg == Leg::Left { 0 } else { 1 };
            let z = self.osc.contacts[foot].position(self.osc.data()).z;
            let fb = self.impact.ydot_error();
            let w = self.windows.last_mut().expect("pushed above");
            w.ticks += 1;
            if let (None, Some((t0, z0))) = (w.touchdown, w.last_height) {
                if z0 > 0.0 && z <= 0.0 {
                    w.touchdown = Some(t0 + (t - t0) * z0 / (z0 - z));
                }
            }
            w.last_height = Some((t, z));
            // Touchdown not seen yet: after it when the foot is below the surface already.
            let after = w.touchdown.is_some_and(|td| t >= td);
            let gap = match w.touchdown {
                Some(td) => t >= w.nominal.min(td) && t < w.nominal.max(td),
                None => t >= w.nominal,
            };
            for (k, hit) in [
                (leg_joints(i.leg), true),
                (leg_joints(i.leg.other()), false),
            ]
            .into_iter()
            .flat_map(|(ks, h)| ks.map(|k| (k, h)))
            {
                let (_, iv) = self.plant_joints[k];
                let raw = tg.v[k] - obs.v[iv];
                let osc_err = if self.mode == ImpactMode::Invariant {
                    fb[k]
                } else {
                    raw
                };
                if hit {
                    self.impacting.add(raw);
                    w.raw_hit.add(raw);
                    w.fb_hit.add(osc_err);
                    if after {
                        w.raw_hit_after.add(raw);
                    }
                    if gap {
                        w.raw_hit_gap.add(raw);
                    }
                } else {
                    self.non_impacting.add(raw);
                    w.raw_other.add(raw);
                    w.fb_other.add(osc_err);
                    if after {
                        w.raw_other_after.add(raw);
                    }
                }
            }
        }
        self.osc.build(&obs.v, &self.input);
        if !super::osc::solve_to_plant(
            &mut self.osc,
            &mut self.qp,
            &self.input,
            &self.to_plant,
            &mut self.u,
        ) {
            self.failures += 1;
        }
        if let (Some(i), Some(w)) = (in_window, self.windows.last_mut()) {
            for k in leg_joints(i.leg) {
                let u = self.u[self.joint_actuator[k]].abs();
                w.max_torque_hit = w.max_torque_hit.max(u);
            }
        }
    }
}

impl Controller for WalkController {
    fn tick(&mut self, obs: &Observation) -> &[f64] {
        let start = std::time::Instant::now();
        self.tick_inner(obs);
        self.tick_times.record(start.elapsed().as_secs_f64());
        &self.u
    }

    fn report(&self) -> Option<serde_json::Value> {
        Some(serde_json::json!({
            "impact_mode": format!("{:?}", self.mode),
            "impact_window": self.impact_window,
            "rms_joint_velocity_error_impacting_leg": self.impacting.value(),
            "rms_joint_velocity_error_non_impacting_leg": self.non_impacting.value(),
            "window_ticks": self.window_ticks,
            "impacts": self.windows.iter().map(ImpactWindow::report).collect::<Vec<_>>(),
            "qp_failures": self.failures,
            "qp_fallbacks_to_clarabel": self.qp.fallbacks,
            "osc_tick": self.tick_times.stats(),
        }))
    }

    fn diagnostics(&self) -> Option<super::controller::TickDiagnostics<'_>> {
        // The stance leg: left (0) while the left foot's contact is the active one.
        let fsm_state = if self.input.contacts_active[0] { 0 } else { 1 };
        let osc = self.osc.diagnostics();
        Some(super::controller::TickDiagnostics {
            fsm_state,
            osc,
            plan: None,
        })
    }
}

/// Initial state of the walk: the gait's state at t = 0 in the plant's coordinates, with the
/// swing foot's vertical velocity raised by `dvz` (m/s) through the swing leg's hip and knee,
/// its horizontal velocity unchanged (Diss. 4.4.1).
pub fn initial_state(
    ctrl: &WalkController,
    q_names: &[String],
    v_names: &[String],
    dvz: f64,
) -> Result<(DVector<f64>, DVector<f64>), TaskError> {
    let m = &ctrl.osc.model;
    let traj = ctrl.gait.trajectory();
    let map = traj
        .state_map(q_names, v_names)
        .map_err(|e| TaskError::Setup(e.to_string()))?;
    let mut s = crate::reference::trajectory::StateSample::new(&map);
    ctrl.gait.eval_state(&map, 0.0, &mut s);
    let (q, mut v) = (s.q.clone(), s.v.clone());
    if dvz != 0.0 {
        let swing = ctrl.gait.stance(0.0).other();
        let foot = if swing == Leg::Left { 0 } else { 1 };
        let mut d = crate::model::Data::new(m);
        crate::model::kinematics::forward_position(m, &mut d, &q);
        let mut j = DMatrix::zeros(3, m.nv);
        ctrl.osc.contacts[foot].jacobian(m, &d, &mut j, 0);
        let [hip, knee] = leg_joints(swing);
        let (ih, ik) = (ctrl.plant_joints[hip].1, ctrl.plant_joints[knee].1);
        // [ẋ; ż] of the foot from the swing hip and knee rates: solve for (0, dvz), so only the
        // foot's vertical velocity changes (dairlib's five_link_biped_sim `--error`).
        let (a, b, c, d) = (j[(0, ih)], j[(0, ik)], j[(2, ih)], j[(2, ik)]);
        let det = a * d - b * c;
        if det.abs() < 1e-9 {
            return Err(TaskError::Setup(format!(
                "swing foot perturbation: the swing leg is singular at t = 0 (det {det:e})"
            )));
        }
        v[ih] += -b * dvz / det;
        v[ik] += a * dvz / det;
    }
    Ok((q, v))
}
