//! The simplest controllers a task can name: zero torque and a joint PD hold
//! (`u = kp (q_target - q) - kd q̇` per actuated joint). The OSC-based pipelines come with their
//! own issues; they implement the same [`Controller`] trait.

use super::TaskError;
use crate::config::{ControllerKind, LoadedTask};
use crate::plant::Observation;

/// A controller: one tick maps the measured state to a torque command (one entry per plant
/// actuator, N m).
pub trait Controller: std::fmt::Debug {
    /// Computes the command for `obs`.
    fn tick(&mut self, obs: &Observation) -> &[f64];

    /// What the controller measured over the run, for `summary.json` (tracking errors,
    /// solver statistics); `None` if nothing.
    fn report(&self) -> Option<serde_json::Value> {
        None
    }

    /// The last tick's diagnostics (OSC controllers: what `lcmt_osc_output` carries), borrowed
    /// without allocating; `None` if the controller has none.
    fn diagnostics(&self) -> Option<TickDiagnostics<'_>> {
        None
    }

    /// Called once before the first tick when the controller runs on the wall clock against a
    /// robot (`ctl run --endpoint`) instead of the simulated clock: a controller with a slow
    /// planner moves it off the control loop (the tray's C3 into a thread of its own).
    fn use_wall_clock(&mut self) {}
}

/// The `[[world.objects]]` whose state the task's controller reads (the tray of the tray
/// tasks). Against a robot they come as `lcmt_object_state` (`crate::endpoint::robot`).
pub fn tracked_objects(task: &LoadedTask) -> Vec<String> {
    let osc = task.task.controller.osc.as_ref();
    match (
        osc.map(|o| o.reference.as_str()),
        osc.and_then(|o| o.tray.as_ref()),
    ) {
        (Some("tray"), Some(t)) => vec![t.object.clone()],
        _ => Vec::new(),
    }
}

/// One tick's diagnostics of an OSC-based controller.
#[derive(Debug, Clone, Copy)]
pub struct TickDiagnostics<'a> {
    /// The FSM state (jump: the state id, CROUCH = 0 ..; walk: the stance leg, left = 0;
    /// the plain OSC: 0).
    pub fsm_state: i32,
    /// The OSC's diagnostics of the tick.
    pub osc: &'a crate::control::osc::OscDiagnostics,
    /// The MPC plan taken into use in this tick, if one was (the tray tasks' C3).
    pub plan: Option<&'a super::tray::PlanRecord>,
}

/// Zero torque.
#[derive(Debug)]
pub struct Passive {
    u: Vec<f64>,
}

impl Controller for Passive {
    fn tick(&mut self, _obs: &Observation) -> &[f64] {
        &self.u
    }
}

/// Joint PD on the actuated joints, by name, in plant coordinates.
#[derive(Debug)]
pub struct JointPd {
    /// Per actuator: (q index, v index, kp, kd, target).
    terms: Vec<(usize, usize, f64, f64, f64)>,
    u: Vec<f64>,
}

impl Controller for JointPd {
    fn tick(&mut self, obs: &Observation) -> &[f64] {
        for (k, &(iq, iv, kp, kd, target)) in self.terms.iter().enumerate() {
            self.u[k] = kp * (target - obs.q[iq]) - kd * obs.v[iv];
        }
        &self.u
    }
}

/// Builds the controller of a task for a plant with coordinates `q_names`, `v_names` and
/// actuators `actuators` (plant order, as (actuator name, joint name)).
pub fn build(
    task: &LoadedTask,
    q_names: &[String],
    v_names: &[String],
    actuators: &[(String, String)],
) -> Result<Box<dyn Controller>, TaskError> {
    match task.task.controller.kind {
        ControllerKind::None => Ok(Box::new(Passive {
            u: vec![0.0; actuators.len()],
        })),
        ControllerKind::JointPd => {
            let pd = task.task.controller.joint_pd.as_ref().ok_or_else(|| {
                TaskError::Setup("controller kind joint_pd without [controller.joint_pd]".into())
            })?;
            let targets = task.joint_pd_targets().unwrap_or_default();
            let mut terms = Vec::new();
            for (_, joint) in actuators {
                let iq = q_names.iter().position(|n| n == joint);
                let iv = v_names.iter().position(|n| *n == format!("{joint}dot"));
                let (Some(iq), Some(iv)) = (iq, iv) else {
                    return Err(TaskError::Setup(format!(
                        "actuated joint `{joint}` not in the plant"
                    )));
                };
                let kp = pd.kp.get(joint).unwrap_or(0.0);
                let kd = pd.kd.get(joint).unwrap_or(0.0);
                let target = targets.get(joint).copied().unwrap_or(0.0);
                terms.push((iq, iv, kp, kd, target));
            }
            Ok(Box::new(JointPd {
                u: vec![0.0; terms.len()],
                terms,
            }))
        }
        ControllerKind::Osc => {
            let names: Vec<String> = actuators.iter().map(|(n, _)| n.clone()).collect();
            Ok(Box::new(super::osc::build(task, q_names, v_names, &names)?))
        }
    }
}

/// The task's controller for a plant with coordinates `q_names`, `v_names` (its actuators are
/// the robot file's), and the initial state a trajectory-tracking controller starts from: the
/// walk's gait at t = 0 with its swing-foot perturbation (Diss. 4.4.1), the jump's first knot at
/// rest (Diss. 4.5). `None`: the task's `[initial]` applies.
#[allow(clippy::type_complexity)]
pub fn build_with_start(
    task: &LoadedTask,
    q_names: &[String],
    v_names: &[String],
) -> Result<
    (
        Box<dyn Controller>,
        Option<(nalgebra::DVector<f64>, nalgebra::DVector<f64>)>,
    ),
    TaskError,
> {
    let actuators: Vec<(String, String)> = task
        .robot
        .actuators
        .iter()
        .map(|a| (a.name.clone(), a.joint.clone()))
        .collect();
    let osc = task.task.controller.osc.as_ref();
    match osc.map_or("", |o| o.reference.as_str()) {
        "jump" => {
            let j = super::jump::build(task, q_names, v_names, &actuators)?;
            let start = super::jump::initial_state(&j, q_names, v_names);
            Ok((Box::new(j), Some(start)))
        }
        "run" => {
            let r = super::running::build(task, q_names, v_names, &actuators)?;
            Ok((Box::new(r), None))
        }
        "tray" => {
            let names: Vec<String> = actuators.iter().map(|(n, _)| n.clone()).collect();
            let t = super::tray::build(task, q_names, v_names, &names)?;
            Ok((Box::new(t), None))
        }
        "gait" => {
            let names: Vec<String> = actuators.iter().map(|(n, _)| n.clone()).collect();
            let w = super::walk::build(task, q_names, v_names, &names)?;
            let dvz = osc.and_then(|o| o.swing_foot_vz_perturbation);
            let start = super::walk::initial_state(&w, q_names, v_names, dvz.unwrap_or(0.0))?;
            Ok((Box::new(w), Some(start)))
        }
        _ => Ok((build(task, q_names, v_names, &actuators)?, None)),
    }
}
