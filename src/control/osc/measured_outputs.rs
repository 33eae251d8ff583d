//! Outputs measured on the robot's full model: the split of models that dairlib's OSC uses for
//! Cassie (`OscTrackingData::Update` takes the state with and without springs).
//!
//! The OSC's QP (Diss. (3.18)-(3.25)) is written on the controller's model, Cassie with fixed
//! springs (4.5.1, 3.1.2): its dynamics, `J_y` and `J̇_y v` come from that model. The springs
//! still deflect on the robot (0.1 rad at the knee under a 150 N m crouch torque with the leaf
//! spring's 1500 N m/rad), and the rigid model's forward kinematics then misplaces the feet by
//! centimetres relative to the pelvis. With [`MeasuredOutputs`], each objective's output `y`
//! and velocity `ẏ` (and so the errors of (3.17) and the velocity error the impact-invariant
//! projection (4.7) acts on) are evaluated on the robot's full model at the full measured state,
//! spring deflections included; `J_y` and `J̇_y v` stay those of the controller's model.

use super::objective::{Evaluated, Objective};
use super::{Osc, TickInput};
use crate::model::{kinematics, Data, Model};
use nalgebra::{DMatrix, DVector};

/// The objectives of an [`Osc`], built a second time on the robot's full model.
#[derive(Debug)]
pub struct MeasuredOutputs {
    model: Model,
    data: Data,
    objectives: Vec<Objective>,
    evals: Vec<Evaluated>,
    scratch: DMatrix<f64>,
}

impl MeasuredOutputs {
    /// `objectives` must be the OSC's objectives, in the same order, built on `model`.
    pub fn new(model: Model, objectives: Vec<Objective>) -> Self {
        let nv = model.nv;
        Self {
            data: Data::new(&model),
            evals: objectives.iter().map(|o| o.workspace(nv)).collect(),
            scratch: DMatrix::zeros(3, nv),
            objectives,
            model,
        }
    }

    /// The full model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Evaluates every objective with a reference in `input` at the full model's state `(q, v)`
    /// and replaces the output, its velocity and the position error in `osc`'s evaluations
    /// (call after [`Osc::update`], before the projection and [`Osc::build`]).
    pub fn apply(&mut self, osc: &mut Osc, q: &DVector<f64>, v: &DVector<f64>, input: &TickInput) {
        kinematics::forward_velocity(&self.model, &mut self.data, q, v);
        for (k, o) in self.objectives.iter().enumerate() {
            let Some(Some(r)) = input.references.get(k) else {
                continue;
            };
            let ev = &mut self.evals[k];
            o.kinematics(&self.model, &self.data, q, v, ev, &mut self.scratch);
            osc.set_measured_output(k, &ev.y, &ev.ydot, r);
        }
    }
}
