//! The OSC as a task controller: builds [`Osc`] from the controller robot file, the gains file
//! (objectives, weights, Tables 4.6-4.9) and `[controller.osc]`, maps the plant's measured state
//! to the controller's model by coordinate name (Cassie: springs dropped), and maps torques back
//! to the plant's actuators by name.

use super::controller::Controller;
use super::{build_model, CoordinateMap, TaskError};
use crate::config::{LoadedTask, ObjectiveKind as CfgKind};
use crate::control::osc::impact_invariant::{
    Activation, Blend, ImpactInput, ImpactInvariant, ImpactMode, ImpactSettings, ImpactTiming,
};
use crate::control::osc::measured_outputs::MeasuredOutputs;
use crate::control::osc::objective::{Objective, ObjectiveKind};
use crate::control::osc::qp::OscQpSolver;
use crate::control::osc::{Osc, OscActuator, OscSettings, OscStatus, TickInput};
use crate::model::constraints::{BodyPoint, Distance};
use crate::model::Model;
use crate::plant::Observation;
use nalgebra::{DMatrix, DVector, Vector3};

/// The OSC controller of a task.
#[derive(Debug)]
pub struct OscController {
    osc: Osc,
    map: CoordinateMap,
    q: DVector<f64>,
    v: DVector<f64>,
    input: TickInput,
    /// For each plant actuator, the OSC actuator index.
    to_plant: Vec<Option<usize>>,
    u: Vec<f64>,
    /// Ticks whose QP failed (previous torques held).
    pub failures: u64,
    /// Status of the last tick.
    pub status: Option<OscStatus>,
    held: bool,
    /// Tick wall times, for the summary's statistics.
    tick_times: super::timing::TickTimes,
    qp: OscQpSolver,
}

fn v3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

/// Builds the OSC controller of `task` for a plant with coordinates `q_names`, `v_names` and
/// actuators `actuators` (plant order, names).
pub fn build(
    task: &LoadedTask,
    q_names: &[String],
    v_names: &[String],
    actuators: &[String],
) -> Result<OscController, TaskError> {
    let setup = |s: String| TaskError::Setup(s);
    let (cfg, g) = osc_sections(task)?;
    let robot = task.controller_model();
    let m: Model = build_model(robot)?;
    let objectives = build_objectives(&m, robot, cfg, g)?;
    let contacts = build_contacts(&m, robot, &cfg.contacts)?;
    let holonomic = build_loop_closures(&m, robot)?;
    let (osc_acts, to_plant) = osc_actuators(robot, &m, actuators)?;
    let settings = osc_settings(g, cfg, m.nv);
    let map = CoordinateMap::new(q_names, v_names, &m)?;
    let (nq, nv, nobj, nc) = (m.nq, m.nv, objectives.len(), contacts.len());
    let input = TickInput {
        references: vec![None; nobj],
        weight_scale: vec![1.0; nobj],
        kd_scale: vec![1.0; nobj],
        vel_err: vec![None; nobj],
        contacts_active: vec![true; nc],
        lambda_des: vec![],
    };
    Ok(OscController {
        osc: Osc::new(m, settings, objectives, contacts, holonomic, osc_acts),
        map,
        q: DVector::zeros(nq),
        v: DVector::zeros(nv),
        input,
        u: vec![0.0; actuators.len()],
        to_plant,
        failures: 0,
        status: None,
        held: false,
        tick_times: super::timing::TickTimes::new(),
        qp: OscQpSolver::new().map_err(|e| setup(e.to_string()))?,
    })
}

/// The OSC objectives `[controller.osc].objectives` names, as the gains file defines them
/// (weights and gains per dimension), with the task's `relative_to` overrides.
pub(crate) fn build_objectives(
    m: &Model,
    robot: &crate::config::RobotConfig,
    cfg: &crate::config::OscControllerConfig,
    g: &crate::config::OscGains,
) -> Result<Vec<Objective>, TaskError> {
    let setup = TaskError::Setup;
    let merr =
        |e: crate::model::ModelError| TaskError::Setup(format!("{}: {e}", robot.source.display()));
    let mut objectives = Vec::new();
    for name in &cfg.objectives {
        let o = g.objectives.iter().find(|o| &o.name == name).ok_or_else(|| {
            setup(format!(
                "controller.osc.objectives: `{name}` is not an objective of the gains file (known: {})",
                g.objectives.iter().map(|o| o.name.as_str()).collect::<Vec<_>>().join(", ")
            ))
        })?;
        let frame = || {
            o.frame
                .clone()
                .ok_or_else(|| setup(format!("objective `{name}` has no frame")))
        };
        let kind = match o.kind {
            CfgKind::Translational => {
                let p = o.point.map(|p| v3(&p)).unwrap_or_else(Vector3::zeros);
                let point = BodyPoint::new(m, &frame()?, &p).map_err(merr)?;
                let rel = cfg.relative_to.get(name).or(o.relative_to.as_ref());
                let mut relative_to = Vec::new();
                for r in rel.iter().flat_map(|r| r.names()) {
                    if r == crate::config::STANCE_FOOT {
                        return Err(setup(format!(
                            "objective `{name}`: relative to the stance foot needs the running FSM"
                        )));
                    }
                    relative_to.push(BodyPoint::new(m, r, &Vector3::zeros()).map_err(merr)?);
                }
                ObjectiveKind::Translational { point, relative_to }
            }
            CfgKind::Rotational => {
                let f = m.frame_id(&frame()?).map_err(merr)?;
                let fr = &m.frames[f];
                ObjectiveKind::Rotational {
                    body: fr.body,
                    r_bf: fr.x_bf.rotation.to_rotation_matrix().into_inner(),
                }
            }
            CfgKind::Joint => {
                let mut coords = Vec::new();
                for j in &o.joints {
                    let b = m.joint_body(j).map_err(merr)?;
                    coords.push((m.bodies[b].q_idx, m.bodies[b].v_idx));
                }
                ObjectiveKind::Joint { coords }
            }
            CfgKind::Com => ObjectiveKind::Com,
        };
        let dim = match &kind {
            ObjectiveKind::Joint { coords } => coords.len(),
            _ => 3,
        };
        let ex = |d: &crate::config::Diag, what: &str| {
            d.expand(dim)
                .map(DVector::from_vec)
                .ok_or_else(|| setup(format!("objective `{name}`: {what} has the wrong length")))
        };
        objectives.push(Objective {
            name: name.clone(),
            kind,
            w: ex(&o.w, "w")?,
            kp: ex(&o.kp, "kp")?,
            kd: ex(&o.kd, "kd")?,
            yaw_frame: None,
        });
    }
    Ok(objectives)
}

/// The robot's contact points called `names`, in that order.
pub(crate) fn build_contacts(
    m: &Model,
    robot: &crate::config::RobotConfig,
    names: &[String],
) -> Result<Vec<BodyPoint>, TaskError> {
    names
        .iter()
        .map(|name| {
            let c = robot
                .contacts
                .iter()
                .find(|c| &c.name == name)
                .ok_or_else(|| TaskError::Setup(format!("unknown contact `{name}`")))?;
            BodyPoint::new(m, &c.frame, &v3(&c.point))
                .map_err(|e| TaskError::Setup(format!("{}: {e}", robot.source.display())))
        })
        .collect()
}

/// The robot's loop closures as holonomic constraints (always active).
pub(crate) fn build_loop_closures(
    m: &Model,
    robot: &crate::config::RobotConfig,
) -> Result<Vec<Distance>, TaskError> {
    let merr =
        |e: crate::model::ModelError| TaskError::Setup(format!("{}: {e}", robot.source.display()));
    robot
        .loop_closures
        .iter()
        .map(|l| {
            Ok(Distance {
                a: BodyPoint::new(m, &l.frame_a, &v3(&l.point_a)).map_err(merr)?,
                b: BodyPoint::new(m, &l.frame_b, &v3(&l.point_b)).map_err(merr)?,
                length: l.length,
            })
        })
        .collect()
}

/// The trajectory file of a trajectory-tracking `[controller.osc]` (relative to the task).
pub(crate) fn load_trajectory(
    task: &LoadedTask,
    cfg: &crate::config::OscControllerConfig,
) -> Result<(String, crate::reference::trajectory::Trajectory), TaskError> {
    let file = cfg.trajectory.as_ref().ok_or_else(|| {
        TaskError::Setup(format!(
            "reference = \"{}\" needs `trajectory`",
            cfg.reference
        ))
    })?;
    let base = task
        .task
        .source
        .parent()
        .unwrap_or(std::path::Path::new("."));
    let traj = crate::reference::trajectory::Trajectory::load(&base.join(file))
        .map_err(|e| TaskError::Setup(e.to_string()))?;
    Ok((file.clone(), traj))
}

/// The task's `[controller.osc]` and the gains file's `[osc]`, which every OSC controller needs.
pub(crate) fn osc_sections(
    task: &LoadedTask,
) -> Result<
    (
        &crate::config::OscControllerConfig,
        &crate::config::OscGains,
    ),
    TaskError,
> {
    let setup = |s: &str| TaskError::Setup(s.to_string());
    let cfg = task
        .task
        .controller
        .osc
        .as_ref()
        .ok_or_else(|| setup("no [controller.osc]"))?;
    let gains = task
        .gains
        .as_ref()
        .ok_or_else(|| setup("kind = \"osc\" needs a `gains` file"))?;
    let g = gains
        .osc
        .as_ref()
        .ok_or_else(|| setup("the gains file has no [osc] section"))?;
    Ok((cfg, g))
}

/// The OSC's actuators (controller robot order, with torque bounds) and, for each plant
/// actuator (by name), the index of the OSC actuator that drives it.
pub(crate) fn osc_actuators(
    robot: &crate::config::RobotConfig,
    m: &Model,
    plant_actuators: &[String],
) -> Result<(Vec<OscActuator>, Vec<Option<usize>>), TaskError> {
    let mut acts = Vec::new();
    for a in &robot.actuators {
        let v_idx = m
            .joint_v_index(&a.joint)
            .map_err(|e| TaskError::Setup(format!("{}: {e}", robot.source.display())))?;
        acts.push(OscActuator {
            v_idx,
            u_min: a.torque_min(),
            u_max: a.u_max,
            motor: Some(crate::model::motor::Motor {
                gear_ratio: a.gear_ratio,
                u_max: a.u_max,
                v_max: a.v_max,
            }),
        });
    }
    let to_plant = plant_actuators
        .iter()
        .map(|n| robot.actuators.iter().position(|a| &a.name == n))
        .collect();
    Ok((acts, to_plant))
}

/// The QP's regularisation and friction (Tables 4.6, 4.8) from the gains file, with the task's
/// `w_lambda` / `w_soft_constraint` overrides; W_u 1e-6, W_acc 1e-4, W_λ 1e-1 when unset.
pub(crate) fn osc_settings(
    g: &crate::config::OscGains,
    cfg: &crate::config::OscControllerConfig,
    nv: usize,
) -> OscSettings {
    OscSettings {
        w_input: g.w_input.unwrap_or(1e-6),
        w_accel: DVector::from_element(nv, g.w_accel.unwrap_or(1e-4)),
        w_lambda: cfg.w_lambda.or(g.w_lambda).unwrap_or(1e-1),
        mu: g.mu,
        w_soft_constraint: cfg.w_soft_constraint.or(g.w_soft_constraint),
        torque_speed_bounds: cfg.torque_speed_bounds,
    }
}

/// The impact handling of a task (Diss. 4.3, Table 4.6): `impact_mode`, and the projection
/// window T and blend time constant τ from the task's `impact_window` / `impact_tau` over the
/// gains' `[osc.impact_invariance]` (T = 0.05 s, τ = 0.005 s when neither sets them). T = 0 is
/// the controller without projection: the mode becomes `default` (the blend is then unused).
/// Returns the settings and T.
pub(crate) fn impact_settings(
    g: &crate::config::OscGains,
    cfg: &crate::config::OscControllerConfig,
) -> Result<(ImpactSettings, f64), TaskError> {
    let from_gains = g.impact_invariance.as_ref();
    let window = cfg
        .impact_window
        .or(from_gains.map(|i| i.window))
        .unwrap_or(0.05);
    let tau = cfg
        .impact_tau
        .or(from_gains.map(|i| i.blend_tau))
        .unwrap_or(0.005);
    let mut mode = match cfg.impact_mode.as_str() {
        "default" => ImpactMode::Default,
        "no_derivative" => ImpactMode::NoDerivative,
        _ => ImpactMode::Invariant,
    };
    if window <= 0.0 {
        mode = ImpactMode::Default;
    }
    let blend = Blend::new(if window > 0.0 { window } else { 0.05 }, tau)
        .map_err(|e| TaskError::Setup(e.to_string()))?;
    let settings = ImpactSettings {
        mode,
        activation: Activation::Time(blend),
        rank_tol: 1e-8,
    };
    Ok((settings, window))
}

impl OscController {
    /// The OSC inside.
    pub fn osc(&self) -> &Osc {
        &self.osc
    }

    /// Freezes every objective's reference at its output in the current state ("hold").
    fn hold_references(&mut self) {
        for k in 0..self.osc.objectives.len() {
            self.input.references[k] = Some(self.osc.hold_reference(k, &self.q, &self.v));
        }
    }
}

impl Controller for OscController {
    fn report(&self) -> Option<serde_json::Value> {
        Some(serde_json::json!({
            "osc_tick": self.tick_times.stats(),
            "qp_failures": self.failures,
            "qp_fallbacks_to_clarabel": self.qp.fallbacks,
        }))
    }

    fn diagnostics(&self) -> Option<super::controller::TickDiagnostics<'_>> {
        let osc = self.osc.diagnostics();
        Some(super::controller::TickDiagnostics {
            fsm_state: 0,
            osc,
            plan: None,
        })
    }

    fn tick(&mut self, obs: &Observation) -> &[f64] {
        let start = std::time::Instant::now();
        self.tick_inner(obs);
        self.tick_times.record(start.elapsed().as_secs_f64());
        &self.u
    }
}

impl OscController {
    fn tick_inner(&mut self, obs: &Observation) {
        self.map.apply(&obs.q, &obs.v, &mut self.q, &mut self.v);
        self.osc.update_model(&self.q, &self.v);
        if !self.held {
            // The held outputs are those of the measured state.
            self.hold_references();
            self.held = true;
        }
        self.osc.evaluate(&self.q, &self.v, &self.input);
        self.osc.build(&self.v, &self.input);
        if solve_to_plant(
            &mut self.osc,
            &mut self.qp,
            &self.input,
            &self.to_plant,
            &mut self.u,
        ) {
            self.status = Some(OscStatus::Solved);
        } else {
            self.failures += 1;
            self.status = Some(OscStatus::Failed);
        }
    }
}

/// Solves the QP last built into `osc` and writes the torques in plant actuator order into `u`
/// (`to_plant[k]`: the OSC actuator driving plant actuator k, or none: 0). On a solver failure
/// `u` keeps the previous tick's torques and `false` is returned.
pub(crate) fn solve_to_plant(
    osc: &mut Osc,
    qp: &mut OscQpSolver,
    input: &TickInput,
    to_plant: &[Option<usize>],
    u: &mut [f64],
) -> bool {
    match qp.solve(&mut osc.qp) {
        Ok(x) => {
            osc.read_solution(x.as_slice(), input);
            torques_to_plant(osc, to_plant, u);
            true
        }
        Err(_) => false,
    }
}

/// Writes the OSC's last torques into the plant's actuator order (0 for an actuator the OSC
/// does not drive).
pub(crate) fn torques_to_plant(osc: &Osc, to_plant: &[Option<usize>], u: &mut [f64]) {
    let t = osc.torques();
    for (k, idx) in to_plant.iter().enumerate() {
        u[k] = idx.map_or(0.0, |i| t[i]);
    }
}

/// Stacks the active objectives' Jacobians into the rows of `jy` and their velocity errors
/// ẏ_des − ẏ into `ydot_err` (the J_y and error of Diss. 4.6); returns the stacked dimension.
fn stack_active_objectives(
    osc: &Osc,
    input: &TickInput,
    jy: &mut nalgebra::DMatrix<f64>,
    ydot_err: &mut DVector<f64>,
) -> usize {
    let mut ny = 0;
    for (k, ev) in osc.evaluations().iter().enumerate() {
        let Some(r) = &input.references[k] else {
            continue;
        };
        for d in 0..ev.dim {
            jy.row_mut(ny + d).copy_from(&ev.j.row(d));
            ydot_err[ny + d] = r.ydot[d] - ev.ydot[d];
        }
        ny += ev.dim;
    }
    ny
}

/// Hands the velocity errors back per active objective (`input.vel_err`): the projected ones
/// (`projected`, stacked as [`stack_active_objectives`] stacks them) or, if the projection
/// failed (`None`), the raw `ydot_err`; inactive objectives get none.
fn distribute_velocity_errors(
    osc: &Osc,
    input: &mut TickInput,
    projected: Option<nalgebra::DVectorView<'_, f64>>,
    ydot_err: &DVector<f64>,
) {
    let mut row = 0;
    for (k, ev) in osc.evaluations().iter().enumerate() {
        if input.references[k].is_none() {
            input.vel_err[k] = None;
            continue;
        }
        let slot = input.vel_err[k].get_or_insert_with(|| DVector::zeros(ev.dim));
        for d in 0..ev.dim {
            slot[d] = projected.as_ref().map_or(ydot_err[row + d], |e| e[row + d]);
        }
        row += ev.dim;
    }
}

/// `output_model = "robot"`: the objectives built a second time on the robot's full model and
/// the map from the plant's measured state to it ([`MeasuredOutputs`]).
#[derive(Debug)]
pub(crate) struct RobotOutputs {
    outputs: MeasuredOutputs,
    map: CoordinateMap,
    q: DVector<f64>,
    v: DVector<f64>,
}

impl RobotOutputs {
    /// The robot-model outputs of `task`'s OSC (objectives `cfg.objectives` of `g`), or `None`
    /// when `output_model` is `"controller"` or the controller's model is the robot's own.
    pub(crate) fn build(
        task: &LoadedTask,
        cfg: &crate::config::OscControllerConfig,
        g: &crate::config::OscGains,
        q_names: &[String],
        v_names: &[String],
    ) -> Result<Option<Self>, TaskError> {
        if cfg.output_model != "robot" || task.controller_robot.is_none() {
            return Ok(None);
        }
        let m = build_model(&task.robot)?;
        let objectives = build_objectives(&m, &task.robot, cfg, g)?;
        let map = CoordinateMap::new(q_names, v_names, &m)?;
        Ok(Some(Self {
            q: DVector::zeros(m.nq),
            v: DVector::zeros(m.nv),
            outputs: MeasuredOutputs::new(m, objectives),
            map,
        }))
    }

    /// Measures the active objectives' outputs on the robot's model at the plant state of
    /// `obs` and hands them to `osc` (after [`Osc::update`]).
    pub(crate) fn apply(&mut self, osc: &mut Osc, obs: &Observation, input: &TickInput) {
        self.map.apply(&obs.q, &obs.v, &mut self.q, &mut self.v);
        self.outputs.apply(osc, &self.q, &self.v, input);
    }
}

/// The impact-invariant projection as the task controllers use it (Diss. 4.4-4.10): the active
/// objectives' stacked J_y and velocity error, J_λ of the upcoming impact (3 world rows per
/// impacting point, then one per loop closure) and J_h (the loop closures, which are active on
/// both sides of the impact, footnote 5), with their buffers.
#[derive(Debug)]
pub(crate) struct ImpactProjection {
    jy: DMatrix<f64>,
    ydot_err: DVector<f64>,
    jl: DMatrix<f64>,
    jh: DMatrix<f64>,
    j3: DMatrix<f64>,
    scratch: DMatrix<f64>,
}

impl ImpactProjection {
    /// Buffers for `ny` stacked output rows, up to `points` impacting points and `nh` loop
    /// closures in a model with `nv` velocities.
    pub(crate) fn new(nv: usize, ny: usize, points: usize, nh: usize) -> Self {
        Self {
            jy: DMatrix::zeros(ny, nv),
            ydot_err: DVector::zeros(ny),
            jl: DMatrix::zeros(3 * points + nh, nv),
            jh: DMatrix::zeros(nh, nv),
            j3: DMatrix::zeros(3, nv),
            scratch: DMatrix::zeros(3, nv),
        }
    }

    /// Sets `input.vel_err` of every active objective (state of the last [`Osc::update`]): the
    /// projected velocity error when `impact`'s window is open at `timing`, with `points` the
    /// impacting contact points, else (or if the projection fails) the raw ẏ_des − ẏ.
    pub(crate) fn apply(
        &mut self,
        osc: &Osc,
        impact: &mut ImpactInvariant,
        timing: &ImpactTiming,
        points: &[BodyPoint],
        v: &DVector<f64>,
        input: &mut TickInput,
    ) {
        let ny = stack_active_objectives(osc, input, &mut self.jy, &mut self.ydot_err);
        let nl = 3 * points.len() + osc.holonomic.len();
        if impact.needs_projection(timing) {
            let data = osc.data();
            for (i, c) in points.iter().enumerate() {
                c.jacobian(&osc.model, data, &mut self.j3, 0);
                for r in 0..3 {
                    self.jl.row_mut(3 * i + r).copy_from(&self.j3.row(r));
                }
            }
            for (k, h) in osc.holonomic.iter().enumerate() {
                h.jacobian(&osc.model, data, &mut self.j3, 0, &mut self.scratch);
                self.jl
                    .row_mut(3 * points.len() + k)
                    .copy_from(&self.j3.row(0));
                self.jh.row_mut(k).copy_from(&self.j3.row(0));
            }
        }
        let ii = ImpactInput {
            mass: osc.data().mass.as_view(),
            j_y: self.jy.rows(0, ny),
            j_lambda: self.jl.rows(0, nl),
            j_h: self.jh.as_view(),
            v: v.as_view(),
            ydot_err: self.ydot_err.rows(0, ny),
        };
        let ok = impact.update(timing, &ii).is_ok();
        distribute_velocity_errors(osc, input, ok.then(|| impact.ydot_error()), &self.ydot_err);
    }
}
