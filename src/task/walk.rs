//! The five-link biped's joint-space walking controller (Diss. 4.4): the OSC with one joint
//! objective over the 4 actuated hip and knee angles (gains/five_link_walk.toml), tracking the
//! periodic gait of a trajectory file, the stance foot's no-slip contact switched at the gait's
//! nominal impact times, and the impact-invariant projection (Diss. (4.4)-(4.12)) around every
//! nominal impact, in one of the three modes of 4.3.1.
//!
//! It measures what Fig. 4.8 plots: the joint-velocity tracking error `q̇_des - q̇` of the
//! impacting leg (the swing leg that touches down) and of the non-impacting leg inside every
//! projection window (`|t - t_s| < 1.5 T`), reported as RMS values in `summary.json`.

use super::controller::Controller;
use super::osc::time_stats;
use super::{build_model, TaskError};
use crate::config::LoadedTask;
use crate::control::osc::impact_invariant::{
    Activation, Blend, Capacity, ImpactInput, ImpactInvariant, ImpactMode, ImpactSettings,
    ImpactTiming,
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
    window_ticks: usize,
    failures: u64,
    tick_times: Vec<f64>,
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
    let (window, tau) = gains
        .impact_invariance
        .as_ref()
        .map_or((0.05, 0.005), |i| (i.window, i.blend_tau));
    let mode = match cfg.impact_mode.as_str() {
        "default" => ImpactMode::Default,
        "no_derivative" => ImpactMode::NoDerivative,
        _ => ImpactMode::Invariant,
    };
    let blend = Blend::new(window, tau).map_err(|e| setup(e.to_string()))?;
    let settings = ImpactSettings {
        mode,
        activation: Activation::Time(blend),
        rank_tol: 1e-8,
    };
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
        window_ticks: 0,
        failures: 0,
        tick_times: Vec::new(),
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
        // Fig. 4.8's measurement: raw joint-velocity errors inside the window.
        if let (Some(i), true) = (imp, alpha > 0.0) {
            self.window_ticks += 1;
            let hit = leg_joints(i.leg);
            let other = leg_joints(i.leg.other());
            for k in hit {
                let (_, iv) = self.plant_joints[k];
                self.impacting.add(tg.v[k] - obs.v[iv]);
            }
            for k in other {
                let (_, iv) = self.plant_joints[k];
                self.non_impacting.add(tg.v[k] - obs.v[iv]);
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
    }
}

impl Controller for WalkController {
    fn tick(&mut self, obs: &Observation) -> &[f64] {
        let start = std::time::Instant::now();
        self.tick_inner(obs);
        self.tick_times.push(start.elapsed().as_secs_f64());
        &self.u
    }

    fn report(&self) -> Option<serde_json::Value> {
        Some(serde_json::json!({
            "impact_mode": format!("{:?}", self.mode),
            "rms_joint_velocity_error_impacting_leg": self.impacting.value(),
            "rms_joint_velocity_error_non_impacting_leg": self.non_impacting.value(),
            "window_ticks": self.window_ticks,
            "qp_failures": self.failures,
            "qp_fallbacks_to_clarabel": self.qp.fallbacks,
            "osc_tick": time_stats(&self.tick_times),
        }))
    }

    fn diagnostics(&self) -> Option<super::controller::TickDiagnostics<'_>> {
        // The stance leg: left (0) while the left foot's contact is the active one.
        let fsm_state = if self.input.contacts_active[0] { 0 } else { 1 };
        let osc = self.osc.diagnostics();
        Some(super::controller::TickDiagnostics { fsm_state, osc })
    }
}

/// Initial state of the walk: the gait's state at t = 0 in the plant's coordinates, with the
/// swing foot's vertical velocity raised by `dvz` (m/s) through the swing leg's hip and knee
/// (least squares on the foot's vertical Jacobian row), Diss. 4.4.1.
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
        let (a, b) = (j[(2, ih)], j[(2, ik)]);
        let n2 = a * a + b * b;
        if n2 > 1e-12 {
            v[ih] += a * dvz / n2;
            v[ik] += b * dvz / n2;
        }
    }
    Ok((q, v))
}
