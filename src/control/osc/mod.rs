//! The operational space controller (OSC): a QP over accelerations, inputs and constraint
//! forces that tracks task-space accelerations, Diss. 3.3.2, eqs. (3.17)-(3.25), with the
//! contact set and holonomic constraints of the current FSM state (3.3.3) and the
//! impact-invariant projection of chapter 4 around impacts.
//!
//! Per tick ([`Osc::solve`]): velocity kinematics and dynamics of the controller's model at the
//! measured state; each active objective's `J_y`, `J̇_y v` and commanded acceleration
//! (3.17) (derivative feedback on the projected velocity error (4.10) when an impact window is
//! open); the QP ([`qp`]); its solution's torques `u`; the tick's diagnostics
//! ([`diagnostics`], what dairlib's `lcmt_osc_output` carries).

pub mod clarabel;
pub mod diagnostics;
pub mod impact_invariant;
pub mod measured_outputs;
pub mod objective;
pub mod qp;

use crate::model::constraints::{BodyPoint, Distance};
use crate::model::motor::Motor;
use crate::model::{self, Data, Model};
pub use diagnostics::{ObjectiveDiagnostics, OscDiagnostics};
use nalgebra::{DMatrix, DVector};
use objective::{Evaluated, Objective, Reference};
use qp::QpData;

/// Regularisation weights and contact settings of the QP (Tables 4.6, 4.8).
#[derive(Debug, Clone, PartialEq)]
pub struct OscSettings {
    /// `W_u`, weight on inputs (scalar on every actuator).
    pub w_input: f64,
    /// `W_acc`, weight on generalized accelerations (per velocity coordinate).
    pub w_accel: DVector<f64>,
    /// `W_λ`, weight on contact forces.
    pub w_lambda: f64,
    /// Friction coefficient of the pyramid (3.22)-(3.23).
    pub mu: f64,
    /// Weight of the no-slip slack; `None` makes (3.21) a hard equality.
    pub w_soft_constraint: Option<f64>,
    /// Bound each input by its motor's torque-speed curve at the measured joint velocity
    /// (Diss. 3.4.3; off in the dissertation's controllers, which avoid those regimes instead).
    pub torque_speed_bounds: bool,
}

/// An actuator as the OSC sees it: the driven velocity coordinate and its torque bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OscActuator {
    /// Velocity index of the driven joint.
    pub v_idx: usize,
    /// Lower torque bound (N m).
    pub u_min: f64,
    /// Upper torque bound (N m).
    pub u_max: f64,
    /// The motor, for the torque-speed bounds ([`OscSettings::torque_speed_bounds`]).
    pub motor: Option<Motor>,
}

/// What the pipeline gives the OSC each tick besides the state.
#[derive(Debug, Clone, Default)]
pub struct TickInput {
    /// Reference per objective (`None`: objective inactive this tick).
    pub references: Vec<Option<Reference>>,
    /// Weight multiplier per objective (ramps, 4.8.2); 1 when empty.
    pub weight_scale: Vec<f64>,
    /// Derivative-gain multiplier per objective (0 inside the window for `no_derivative`).
    pub kd_scale: Vec<f64>,
    /// Projected velocity error per objective (impact-invariant mode), overriding ẏ_des - ẏ.
    pub vel_err: Vec<Option<DVector<f64>>>,
    /// Which contact points are active (no-slip + friction) this tick.
    pub contacts_active: Vec<bool>,
    /// Desired contact forces per point (world), for the force-tracking term; zeros if empty.
    pub lambda_des: Vec<[f64; 3]>,
}

/// Outcome of a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OscStatus {
    /// The QP was solved.
    Solved,
    /// The solver failed; the returned torques are the previous tick's (or zero).
    Failed,
}

/// The operational space controller for one model.
#[derive(Debug)]
pub struct Osc {
    /// The controller's model.
    pub model: Model,
    data: Data,
    /// Settings.
    pub settings: OscSettings,
    /// Tracking objectives.
    pub objectives: Vec<Objective>,
    /// Contact points that can be active.
    pub contacts: Vec<BodyPoint>,
    /// Holonomic constraints, always active (loop closures).
    pub holonomic: Vec<Distance>,
    /// Actuators in command order.
    pub actuators: Vec<OscActuator>,
    /// The QP of the last tick.
    pub qp: QpData,
    evals: Vec<Evaluated>,
    scratch: DMatrix<f64>,
    jc: DMatrix<f64>,
    jh: DMatrix<f64>,
    u: DVector<f64>,
    /// Generalized accelerations of the last solution.
    pub vdot: DVector<f64>,
    /// Contact forces of the last solution (world, per active point, 3 each; planar: y = 0).
    pub lambda: Vec<[f64; 3]>,
    /// Number of tangent rows per contact point (2 in 3-D, 1 for planar robots).
    planar: Vec<bool>,
    diag: OscDiagnostics,
    /// Active contact indices of the last [`Osc::build`] (buffer).
    active: Vec<usize>,
    /// Commanded output acceleration per objective (buffers of [`Osc::build`]).
    cmds: Vec<DVector<f64>>,
}

impl Osc {
    /// An OSC for `model` with the given pieces.
    pub fn new(
        model: Model,
        settings: OscSettings,
        objectives: Vec<Objective>,
        contacts: Vec<BodyPoint>,
        holonomic: Vec<Distance>,
        actuators: Vec<OscActuator>,
    ) -> Self {
        let nv = model.nv;
        let evals = objectives.iter().map(|o| o.workspace(nv)).collect();
        // Planar robots: a contact whose lateral (y) Jacobian row is identically zero at the
        // neutral configuration has no lateral force.
        let mut data = Data::new(&model);
        let q0 = model.neutral();
        model::kinematics::forward_position(&model, &mut data, &q0);
        let mut jc = DMatrix::zeros(3, nv);
        let planar: Vec<bool> = contacts
            .iter()
            .map(|c| {
                c.jacobian(&model, &data, &mut jc, 0);
                jc.row(1).amax() < 1e-12
            })
            .collect();
        let diag = OscDiagnostics::new(
            objectives
                .iter()
                .map(|o| (o.name.clone(), o.output_len(), o.dim())),
            nv,
            actuators.len(),
            contacts.len(),
            holonomic.len(),
        );
        let cmds = objectives.iter().map(|o| DVector::zeros(o.dim())).collect();
        Self {
            diag,
            u: DVector::zeros(actuators.len()),
            vdot: DVector::zeros(nv),
            lambda: vec![[0.0; 3]; contacts.len()],
            data,
            settings,
            objectives,
            contacts,
            holonomic,
            actuators,
            qp: QpData::default(),
            evals,
            scratch: DMatrix::zeros(3, nv),
            jc,
            jh: DMatrix::zeros(1, nv),
            active: Vec::with_capacity(planar.len()),
            cmds,
            planar,
            model,
        }
    }

    /// Kinematics workspace at the last tick's state.
    pub fn data(&self) -> &Data {
        &self.data
    }

    /// Diagnostics of the last tick ([`Osc::build`] and [`Osc::read_solution`]).
    pub fn diagnostics(&self) -> &OscDiagnostics {
        &self.diag
    }

    /// Evaluations of the objectives at the last tick (J, J̇v, errors, ẏ).
    pub fn evaluations(&self) -> &[Evaluated] {
        &self.evals
    }

    /// Updates kinematics at `(q, v)` and evaluates every objective that has a reference.
    pub fn update(&mut self, q: &DVector<f64>, v: &DVector<f64>, input: &TickInput) {
        self.update_model(q, v);
        self.evaluate(q, v, input);
    }

    /// The model half of [`Osc::update`]: kinematics, mass matrix and bias forces at `(q, v)`,
    /// no objective evaluated. For controllers that choose their references from the
    /// kinematics; they then call [`Osc::evaluate`] once.
    pub fn update_model(&mut self, q: &DVector<f64>, v: &DVector<f64>) {
        let m = &self.model;
        model::kinematics::forward_velocity(m, &mut self.data, q, v);
        model::crba::crba_at(m, &mut self.data);
        model::rnea::rnea_at(m, &mut self.data, v, None, true);
    }

    /// A reference that holds objective `k` at its output in the state of the last
    /// [`Osc::update_model`] `(q, v)`, with zero velocity and acceleration.
    pub fn hold_reference(&self, k: usize, q: &DVector<f64>, v: &DVector<f64>) -> Reference {
        let o = &self.objectives[k];
        let mut ev = o.workspace(self.model.nv);
        let mut scratch = DMatrix::zeros(3, self.model.nv);
        o.kinematics(&self.model, &self.data, q, v, &mut ev, &mut scratch);
        Reference::at_rest(ev.y, o.dim())
    }

    /// Evaluates every objective that has a reference at the state of the last
    /// [`Osc::update`] (for callers that need the kinematics before choosing the references).
    pub fn evaluate(&mut self, q: &DVector<f64>, v: &DVector<f64>, input: &TickInput) {
        let m = &self.model;
        for (k, o) in self.objectives.iter().enumerate() {
            if let Some(Some(r)) = input.references.get(k) {
                o.evaluate(
                    m,
                    &self.data,
                    q,
                    v,
                    r,
                    &mut self.evals[k],
                    &mut self.scratch,
                );
            }
        }
    }

    /// Replaces objective `k`'s output `y` and velocity `ẏ` (e.g. measured on the robot's full
    /// model, [`measured_outputs`]) and recomputes its position error against `reference`;
    /// `J_y` and `J̇_y v` stay the controller model's.
    pub fn set_measured_output(
        &mut self,
        k: usize,
        y: &DVector<f64>,
        ydot: &DVector<f64>,
        reference: &Reference,
    ) {
        let ev = &mut self.evals[k];
        ev.y.copy_from(y);
        ev.ydot.copy_from(ydot);
        self.objectives[k].error(reference, ev);
    }

    /// Builds the QP of Diss. (3.18)-(3.25) for the state of the last [`Osc::update`].
    pub fn build(&mut self, v: &DVector<f64>, input: &TickInput) {
        let m = &self.model;
        let nv = m.nv;
        let nu = self.actuators.len();
        // The active contact points, in a buffer kept across ticks (no allocation per tick).
        let mut active = std::mem::take(&mut self.active);
        active.clear();
        active.extend(
            (0..self.contacts.len())
                .filter(|&i| input.contacts_active.get(i).copied().unwrap_or(false)),
        );
        let rows_of = |i: usize| if self.planar[i] { 2 } else { 3 };
        let nl: usize = active.iter().map(|&i| rows_of(i)).sum();
        let nh = self.holonomic.len();
        let soft = self.settings.w_soft_constraint;
        let ne = if soft.is_some() { nl } else { 0 };
        let n = nv + nu + nl + nh + ne;
        let m_eq = nv + nh + nl;
        let n_fric: usize = active
            .iter()
            .map(|&i| if self.planar[i] { 3 } else { 5 })
            .sum();
        let m_in = n_fric + nu;
        self.qp.resize(n, m_eq, m_in);
        let (iu, il, ih, ie) = (nv, nv + nu, nv + nu + nl, nv + nu + nl + nh);
        if self.cmds.len() != self.objectives.len() {
            // `objectives` is public: keep one buffer per objective.
            self.cmds.resize(self.objectives.len(), DVector::zeros(0));
        }
        let qp = &mut self.qp;

        // Cost: tracking objectives (3.18).
        for (k, o) in self.objectives.iter().enumerate() {
            let dg = &mut self.diag.objectives[k];
            let Some(Some(r)) = input.references.get(k) else {
                dg.clear();
                continue;
            };
            let ev = &self.evals[k];
            let yaw = o.yaw_frame.map(|b| objective::yaw_rotation(&self.data, b));
            let vel_err = input.vel_err.get(k).and_then(|x| x.as_ref());
            let kd_scale = input.kd_scale.get(k).copied().unwrap_or(1.0);
            let cmd = &mut self.cmds[k];
            o.command_into(ev, r, vel_err, kd_scale, yaw.as_ref(), cmd);
            let ws = input.weight_scale.get(k).copied().unwrap_or(1.0);
            dg.active = true;
            dg.y.copy_from_slice(ev.y.as_slice());
            dg.y_des.copy_from_slice(r.y.as_slice());
            dg.error_y.copy_from_slice(ev.err.as_slice());
            dg.ydot.copy_from_slice(ev.ydot.as_slice());
            dg.ydot_des.copy_from_slice(r.ydot.as_slice());
            for d in 0..ev.dim {
                dg.error_ydot[d] = vel_err.map_or(r.ydot[d] - ev.ydot[d], |e| e[d]);
                dg.w[d] = o.w[d] * ws;
            }
            dg.yddot_des.copy_from_slice(r.yddot.as_slice());
            dg.yddot_command.copy_from_slice(cmd.as_slice());
            // ‖ÿ_cmd - J v̇ - J̇ v‖²_W: P += Jᵀ W J, q -= Jᵀ W (ÿ_cmd - J̇ v).
            for d in 0..ev.dim {
                let w = o.w[d] * ws;
                if w == 0.0 {
                    continue;
                }
                let row = ev.j.row(d);
                let rhs = cmd[d] - ev.jdot_v[d];
                for a in 0..nv {
                    let ja = row[a];
                    if ja == 0.0 {
                        continue;
                    }
                    qp.q[a] -= w * ja * rhs;
                    for b in 0..nv {
                        qp.p[(a, b)] += w * ja * row[b];
                    }
                }
            }
        }
        // Regularisation.
        for a in 0..nv {
            qp.p[(a, a)] += self.settings.w_accel[a];
        }
        for a in 0..nu {
            qp.p[(iu + a, iu + a)] += self.settings.w_input;
        }
        let mut row = il;
        for &i in &active {
            let des = input.lambda_des.get(i).copied().unwrap_or([0.0; 3]);
            let comps: &[usize] = if self.planar[i] { &[0, 2] } else { &[0, 1, 2] };
            for &c in comps {
                qp.p[(row, row)] += self.settings.w_lambda;
                qp.q[row] -= self.settings.w_lambda * des[c];
                row += 1;
            }
        }
        if let Some(ws) = soft {
            for a in 0..ne {
                qp.p[(ie + a, ie + a)] += ws;
            }
        }

        // Dynamics (3.19): M v̇ - B u - J_cᵀ λ - J_hᵀ λ_h = -C - D v, with the URDF's viscous
        // joint damping D (the simulator applies it; leaving it out makes fast motions lag).
        for r in 0..nv {
            for c in 0..nv {
                qp.a_eq[(r, c)] = self.data.mass[(r, c)];
            }
            qp.b_eq[r] = -self.data.tau[r] - m.limits[r].damping * v[r];
        }
        for (k, a) in self.actuators.iter().enumerate() {
            qp.a_eq[(a.v_idx, iu + k)] = -1.0;
        }
        // No-slip (3.21) rows and the contact-force columns of (3.19).
        let mut lrow = 0;
        for &i in &active {
            let c = &self.contacts[i];
            c.jacobian(m, &self.data, &mut self.jc, 0);
            let jdv = c.jdot_v(&self.data);
            let comps: &[usize] = if self.planar[i] { &[0, 2] } else { &[0, 1, 2] };
            for &comp in comps {
                let er = nv + nh + lrow;
                for a in 0..nv {
                    let j = self.jc[(comp, a)];
                    qp.a_eq[(er, a)] = j;
                    qp.a_eq[(a, il + lrow)] = -j;
                }
                qp.b_eq[er] = -jdv[comp];
                if soft.is_some() {
                    qp.a_eq[(er, ie + lrow)] = -1.0;
                }
                lrow += 1;
            }
        }
        // Holonomic (3.20) rows and the λ_h columns of (3.19).
        for (k, h) in self.holonomic.iter().enumerate() {
            h.jacobian(m, &self.data, &mut self.jh, 0, &mut self.scratch);
            let er = nv + k;
            for a in 0..nv {
                qp.a_eq[(er, a)] = self.jh[(0, a)];
                qp.a_eq[(a, ih + k)] = -self.jh[(0, a)];
            }
            qp.b_eq[er] = -h.jdot_v(&self.data);
        }
        // Friction pyramid (3.22)-(3.24), world axes with a flat ground (normal z).
        let mu = self.settings.mu;
        let mut irow = 0;
        let mut col = il;
        for &i in &active {
            if self.planar[i] {
                let (x, z) = (col, col + 1);
                qp.a_in[(irow, x)] = 1.0;
                qp.a_in[(irow, z)] = -mu;
                qp.a_in[(irow + 1, x)] = -1.0;
                qp.a_in[(irow + 1, z)] = -mu;
                for r in irow..irow + 2 {
                    qp.l_in[r] = f64::NEG_INFINITY;
                    qp.u_in[r] = 0.0;
                }
                qp.a_in[(irow + 2, z)] = 1.0;
                qp.l_in[irow + 2] = 0.0;
                qp.u_in[irow + 2] = f64::INFINITY;
                irow += 3;
                col += 2;
            } else {
                let (x, y, z) = (col, col + 1, col + 2);
                for (k, (t, s)) in [(x, 1.0), (x, -1.0), (y, 1.0), (y, -1.0)]
                    .iter()
                    .enumerate()
                {
                    qp.a_in[(irow + k, *t)] = *s;
                    qp.a_in[(irow + k, z)] = -mu;
                    qp.l_in[irow + k] = f64::NEG_INFINITY;
                    qp.u_in[irow + k] = 0.0;
                }
                qp.a_in[(irow + 4, z)] = 1.0;
                qp.l_in[irow + 4] = 0.0;
                qp.u_in[irow + 4] = f64::INFINITY;
                irow += 5;
                col += 3;
            }
        }
        // Input bounds (3.25), optionally narrowed by the torque-speed curve at the measured
        // joint velocity (Diss. 3.4.3).
        for (k, a) in self.actuators.iter().enumerate() {
            qp.a_in[(irow + k, iu + k)] = 1.0;
            let (mut lo, mut hi) = (a.u_min, a.u_max);
            if let (true, Some(m)) = (self.settings.torque_speed_bounds, a.motor) {
                let lim = m.torque_limit(v[a.v_idx]);
                lo = lo.max(-lim).min(0.0);
                hi = hi.min(lim).max(0.0);
            }
            qp.l_in[irow + k] = lo;
            qp.u_in[irow + k] = hi;
        }
        self.active = active;
        self.diag.solved = false;
        self.diag.solve_time = f64::NAN;
        self.diag.built_at = Some(std::time::Instant::now());
    }

    /// Reads the solution `x` of the last built QP into torques, accelerations and forces.
    pub fn read_solution(&mut self, x: &[f64], input: &TickInput) -> &DVector<f64> {
        let nv = self.model.nv;
        let nu = self.actuators.len();
        self.vdot.copy_from_slice(&x[..nv]);
        self.u.copy_from_slice(&x[nv..nv + nu]);
        let solve_time = self
            .diag
            .built_at
            .map_or(f64::NAN, |t| t.elapsed().as_secs_f64());
        let mut col = nv + nu;
        for (i, lam) in self.lambda.iter_mut().enumerate() {
            *lam = [0.0; 3];
            if input.contacts_active.get(i).copied().unwrap_or(false) {
                if self.planar[i] {
                    *lam = [x[col], 0.0, x[col + 1]];
                    col += 2;
                } else {
                    *lam = [x[col], x[col + 1], x[col + 2]];
                    col += 3;
                }
            }
        }
        self.record_solution(x, input, solve_time);
        &self.u
    }

    /// The solution half of the diagnostics: `[v̇, u, λ_c, λ_h, ε]`, each objective's `ÿ_sol`
    /// and cost, the regularisation costs.
    fn record_solution(&mut self, x: &[f64], input: &TickInput, solve_time: f64) {
        let nv = self.model.nv;
        let nu = self.actuators.len();
        let nh = self.holonomic.len();
        let soft = self.settings.w_soft_constraint;
        // x = [v̇ (nv), u (nu), λ_c (nl), λ_h (nh), ε (nl if soft)].
        let nl = x.len().saturating_sub(nv + nu + nh) / if soft.is_some() { 2 } else { 1 };
        let d = &mut self.diag;
        d.solved = true;
        d.solve_time = solve_time;
        d.vdot.copy_from_slice(&x[..nv]);
        d.u.copy_from_slice(&x[nv..nv + nu]);
        d.lambda_c.clear();
        d.lambda_c.extend_from_slice(&x[nv + nu..nv + nu + nl]);
        d.lambda_h
            .copy_from_slice(&x[nv + nu + nl..nv + nu + nl + nh]);
        d.epsilon.clear();
        if soft.is_some() {
            d.epsilon.extend_from_slice(&x[nv + nu + nl + nh..]);
        }
        for (k, dg) in d.objectives.iter_mut().enumerate() {
            if !dg.active {
                continue;
            }
            let ev = &self.evals[k];
            let mut cost = 0.0;
            for r in 0..ev.dim {
                let sol = (0..nv).map(|a| ev.j[(r, a)] * self.vdot[a]).sum::<f64>() + ev.jdot_v[r];
                dg.yddot_command_sol[r] = sol;
                let e = dg.yddot_command[r] - sol;
                cost += dg.w[r] * e * e;
            }
            dg.cost = cost;
        }
        let s = &self.settings;
        let input_cost = s.w_input * d.u.iter().map(|u| u * u).sum::<f64>();
        let accel_cost = (0..nv).map(|a| s.w_accel[a] * d.vdot[a].powi(2)).sum();
        let mut lambda_cost = 0.0;
        let mut row = 0;
        for (i, _) in self.contacts.iter().enumerate() {
            if !input.contacts_active.get(i).copied().unwrap_or(false) {
                continue;
            }
            let des = input.lambda_des.get(i).copied().unwrap_or([0.0; 3]);
            let comps: &[usize] = if self.planar[i] { &[0, 2] } else { &[0, 1, 2] };
            for &c in comps {
                if let Some(l) = d.lambda_c.get(row) {
                    lambda_cost += s.w_lambda * (l - des[c]).powi(2);
                }
                row += 1;
            }
        }
        let soft_cost = soft.map_or(0.0, |w| w * d.epsilon.iter().map(|e| e * e).sum::<f64>());
        d.regularization_costs = [input_cost, accel_cost, lambda_cost, soft_cost];
    }

    /// The torques of the last solution.
    pub fn torques(&self) -> &DVector<f64> {
        &self.u
    }
}
