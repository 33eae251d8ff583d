//! Per-tick diagnostics of the OSC: what dairlib's `lcmt_osc_output` carries (ecosystem.md
//! §1.7), filled by [`super::Osc::build`] and [`super::Osc::read_solution`] into buffers sized
//! once, so a tick adds no allocation.
//!
//! Per objective (Diss. (3.17), (3.18)): the output `y` and its target `y_des`, the errors
//! `y_des - y` and `ẏ_des - ẏ` (the projected velocity error of Diss. (4.10) when the
//! impact-invariant projection supplies one), `ÿ_des`, the commanded `ÿ_cmd`, the QP's
//! `ÿ_sol = J_y v̇ + J̇_y v` and the tracking cost `‖ÿ_cmd - ÿ_sol‖²_W` (W with its ramp
//! multiplier). The QP's solution `[v̇, u, λ_c, λ_h, ε]` and the regularisation costs of (3.18):
//! `uᵀ W_u u`, `v̇ᵀ W_acc v̇`, `W_λ ‖λ_c - λ_des‖²` and `w_soft ‖ε‖²`.

use std::time::Instant;

/// Names of [`OscDiagnostics::regularization_costs`], in order.
pub const REGULARIZATION_COST_NAMES: [&str; 4] = [
    "input_cost",
    "acceleration_cost",
    "lambda_c_cost",
    "soft_constraint_cost",
];

/// One objective at one tick. Inactive objectives (no reference this tick) have all values
/// zero.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ObjectiveDiagnostics {
    /// Objective name.
    pub name: String,
    /// Whether it had a reference (was tracked) this tick.
    pub active: bool,
    /// Tracking cost `‖ÿ_cmd - ÿ_sol‖²_W` at the QP's solution.
    pub cost: f64,
    /// Output `y` (a unit quaternion `[w, x, y, z]` for rotations).
    pub y: Vec<f64>,
    /// Target `y_des` (same layout as `y`).
    pub y_des: Vec<f64>,
    /// `y_des - y` (rotation vector for rotations).
    pub error_y: Vec<f64>,
    /// `ẏ = J_y v`.
    pub ydot: Vec<f64>,
    /// `ẏ_des`.
    pub ydot_des: Vec<f64>,
    /// The velocity error fed back: `ẏ_des - ẏ`, or its impact-invariant projection.
    pub error_ydot: Vec<f64>,
    /// Feed-forward `ÿ_des`.
    pub yddot_des: Vec<f64>,
    /// Commanded `ÿ_cmd` of Diss. (3.17).
    pub yddot_command: Vec<f64>,
    /// `J_y v̇ + J̇_y v` of the QP's solution.
    pub yddot_command_sol: Vec<f64>,
    /// Effective weight per dimension this tick (W × ramp multiplier).
    pub(crate) w: Vec<f64>,
}

impl ObjectiveDiagnostics {
    fn new(name: &str, y_len: usize, dim: usize) -> Self {
        let z = |n: usize| vec![0.0; n];
        Self {
            name: name.to_string(),
            active: false,
            cost: 0.0,
            y: z(y_len),
            y_des: z(y_len),
            error_y: z(dim),
            ydot: z(dim),
            ydot_des: z(dim),
            error_ydot: z(dim),
            yddot_des: z(dim),
            yddot_command: z(dim),
            yddot_command_sol: z(dim),
            w: z(dim),
        }
    }

    pub(crate) fn clear(&mut self) {
        self.active = false;
        self.cost = 0.0;
        for v in [
            &mut self.y,
            &mut self.y_des,
            &mut self.error_y,
            &mut self.ydot,
            &mut self.ydot_des,
            &mut self.error_ydot,
            &mut self.yddot_des,
            &mut self.yddot_command,
            &mut self.yddot_command_sol,
            &mut self.w,
        ] {
            v.fill(0.0);
        }
    }
}

/// One OSC tick.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OscDiagnostics {
    /// Whether the QP of this tick was solved (else the solution fields are the last solved
    /// tick's and `solve_time` is NaN).
    pub solved: bool,
    /// Wall time of the QP solve (s): from the end of [`super::Osc::build`] to
    /// [`super::Osc::read_solution`].
    pub solve_time: f64,
    /// Inputs `u` (N m), the OSC's actuator order.
    pub u: Vec<f64>,
    /// Contact forces of the active points (N), stacked as in the QP (x, z for planar points).
    pub lambda_c: Vec<f64>,
    /// Holonomic constraint forces (N), one per loop closure.
    pub lambda_h: Vec<f64>,
    /// Generalized accelerations `v̇`.
    pub vdot: Vec<f64>,
    /// No-slip slacks `ε` (empty with the hard no-slip constraint).
    pub epsilon: Vec<f64>,
    /// Per objective, in the OSC's order.
    pub objectives: Vec<ObjectiveDiagnostics>,
    /// The regularisation costs named by [`REGULARIZATION_COST_NAMES`].
    pub regularization_costs: [f64; 4],
    pub(crate) built_at: Option<Instant>,
}

impl OscDiagnostics {
    /// Buffers for `objectives` (name, output length, dimension), `nv` velocities, `nu`
    /// inputs, `nc` contact points and `nh` holonomic constraints.
    pub(crate) fn new(
        objectives: impl Iterator<Item = (String, usize, usize)>,
        nv: usize,
        nu: usize,
        nc: usize,
        nh: usize,
    ) -> Self {
        Self {
            solved: false,
            solve_time: f64::NAN,
            u: vec![0.0; nu],
            lambda_c: Vec::with_capacity(3 * nc),
            lambda_h: vec![0.0; nh],
            vdot: vec![0.0; nv],
            epsilon: Vec::with_capacity(3 * nc),
            objectives: objectives
                .map(|(n, ny, d)| ObjectiveDiagnostics::new(&n, ny, d))
                .collect(),
            regularization_costs: [0.0; 4],
            built_at: None,
        }
    }
}
