//! Impact-invariant projection of the OSC's output velocity error, its blending in time (or by
//! distance), the three impact modes of the Fig. 4.8 study, and the feedback law that uses it.
//!
//! Implements: Diss. (4.3)-(4.12) and 4.8.1 (impact-invariant control, Yang & Posa, IROS 2021);
//! the baselines of Diss. 4.3.1.
//!
//! # What is computed (one tick, mode `Invariant`, α > 0)
//!
//! Inputs (shapes in parentheses): the mass matrix `M` (nv × nv, SPD), the stacked Jacobian `J_y`
//! of the active tracking objectives (ny × nv), the Jacobian `J_λ` of every constraint active
//! after the upcoming impact (nλ × nv: contact points and loop closures), the Jacobian `J_h`
//! of the constraints that are active both before and after it (nh × nv, nh ≥ 0; footnote 5:
//! its rows are a subset of `J_λ`'s), the measured velocity `v` (nv) and the output velocity
//! error `ẏ̃ = ẏ_des − J_y v` (ny).
//!
//! 1. `X = M⁻¹ J_λᵀ` (nv × nλ): the velocity change per unit impulse (Diss. (4.3)), by Cholesky.
//! 2. `A = J_y X` (ny × nλ), `B = J_h X` (nh × nλ) (Diss. (4.6)).
//! 3. The equality-constrained least squares of Diss. (4.4)-(4.5),
//!    `λ* = argmin ‖ẏ̃ − A λ‖₂  s.t.  B λ = −J_h v`,
//!    whose KKT system is Diss. (4.6). It is solved by the null-space method instead of
//!    inverting the KKT matrix (which is singular for Cassie's redundant foot rows, see
//!    *Numerics*): a pivoted QR `Bᵀ Π = Q R` splits `λ = Q [w₁; w₂]`; the constraint fixes
//!    `R₁₁ᵀ w₁ = (Πᵀ c)₁` (c = −J_h v), and `w₂` is the minimum-norm least-squares solution of
//!    `(A Q)₂ w₂ ≈ ẏ̃ − (A Q)₁ w₁` from a complete orthogonal decomposition. λ* is then the
//!    minimum-norm minimiser of (4.4)-(4.5), and the same as (4.6) whenever that is invertible.
//! 4. Diss. (4.12) (the blended (4.7)): `v_proj = v + α X λ*` (nv).
//! 5. Diss. (4.8)-(4.9): `ẏ̃_proj = ẏ_des − J_y v_proj = ẏ̃ − α A λ*` (ny), the part of the
//!    velocity error that no impulse through `J_λ` can change; it replaces `ẏ_des − ẏ` in the
//!    derivative term of the feedback law Diss. (4.10), [`commanded_acceleration`].
//!
//! With `J_y = I` and no `J_h` this is `Q (q̇_des − q̇)`, `Q = I − A (AᵀA)⁻¹ Aᵀ`, `A = M⁻¹J_λᵀ`
//! (Diss. 4.8.1), and for any impulse Λ, `v → v + M⁻¹ J_λᵀ Λ` leaves `ẏ̃_proj` unchanged
//! (Diss. (4.3); `λ* → λ* − Λ`). [`ImpactInvariant::projector`] returns the matrix P of the
//! map `ẏ̃ ↦ ẏ̃_proj` (its linear part when nh > 0), for which `P A = 0`.
//!
//! # Modes (Diss. 4.3.1)
//!
//! | [`ImpactMode`] | derivative error returned by [`ImpactInvariant::ydot_error`] |
//! |---|---|
//! | `Invariant` | `ẏ̃ − α A λ*` (unchanged where α = 0) |
//! | `Default` | `ẏ̃` always |
//! | `NoDerivative` | 0 wherever α > 0 (K_d = 0 in the same window), `ẏ̃` elsewhere |
//!
//! α comes from [`Activation`] (Diss. (4.11), or by distance; see `blend.rs`).
//!
//! # Numerics
//!
//! Rank decisions use the relative tolerance [`ImpactSettings::rank_tol`] (default 1e-8) in
//! pivoted Householder QR: a constraint row of B (an impulse direction of A restricted to
//! B's null space) whose remaining norm is at most `rank_tol` times the largest row norm of B
//! (column norm of A) counts as dependent: impulses along directions the objectives see by
//! less than that fraction of the strongest one are not removed from the error. This covers
//! redundant contact rows (two points per Cassie foot: 6 rows, rank 5), more impact rows than
//! objectives (`nλ > ny`: the projected error is then 0), zero rows, and a `J_h` of dependent
//! rows (`−J_h v` then only needs to be consistent, which it is when `J_h ⊂ J_λ`). If M is not
//! positive definite or an input is not finite, the tick falls back to the `NoDerivative`
//! behaviour (derivative error 0 while α > 0) and says so in [`ImpactStatus`].
//!
//! All workspaces are sized at construction from [`Capacity`]; a call allocates nothing.
//!
//! # Sign of the constraint row of (4.6)
//!
//! Diss. (4.6) writes the constraint right-hand side as `+J_h v`; the constraint (4.5),
//! `J_h (v + M⁻¹J_λᵀλ) = 0`, gives `B λ = −J_h v`, and only that sign makes the projection
//! impulse-invariant when `J_h v ≠ 0` (with `+J_h v`, `v → v + XΛ` would require
//! `λ* → λ* − Λ` and `λ* + Λ` at once). We follow (4.5). For an unambiguously active
//! constraint `J_h v ≈ 0`, so the two agree in practice.

#![allow(non_snake_case)]

mod blend;
mod dense;
#[cfg(test)]
mod tests;

pub use blend::{Activation, Blend, ImpactTiming};

use nalgebra::{DMatrix, DMatrixView, DVector, DVectorView};

/// How the controller treats the derivative feedback near an anticipated impact (Diss. 4.3.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImpactMode {
    /// The impact-invariant projection, blended in with α (Diss. (4.10)-(4.12)).
    Invariant,
    /// The standard hybrid controller: no change near impacts.
    Default,
    /// No derivative feedback (`K_d = 0`) inside the same window as the projection (α > 0).
    NoDerivative,
}

/// Settings of the impact handling of one task.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpactSettings {
    /// Which of the three controllers of Diss. 4.3.1.
    pub mode: ImpactMode,
    /// How α is computed: by time (Diss. (4.11)) or by distance.
    pub activation: Activation,
    /// Relative rank tolerance of the least squares (dimensionless, in (0, 1)); see the
    /// module doc, *Numerics*.
    pub rank_tol: f64,
}

impl Default for ImpactSettings {
    /// `Invariant`, time blending with Tables 4.6/4.8's `T = 0.05 s`, `τ = 0.005 s`,
    /// `rank_tol = 1e-8`.
    fn default() -> Self {
        Self {
            mode: ImpactMode::Invariant,
            activation: Activation::Time(Blend::build(0.05, 0.005)),
            rank_tol: 1e-8,
        }
    }
}

impl ImpactSettings {
    /// Checks the parameters (the blends are checked when built).
    pub fn validate(&self) -> Result<(), ImpactError> {
        if !(self.rank_tol > 0.0 && self.rank_tol < 1.0) {
            return Err(ImpactError::InvalidParameter {
                name: "rank_tol",
                value: self.rank_tol,
            });
        }
        Ok(())
    }
}

/// The largest problem the workspaces are sized for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Capacity {
    /// Generalized velocities nv (exact).
    pub nv: usize,
    /// Most output rows ny (stacked active objectives).
    pub max_ny: usize,
    /// Most impact constraint rows nλ.
    pub max_nlambda: usize,
    /// Most unambiguously active constraint rows nh.
    pub max_nh: usize,
}

/// What the OSC passes each tick. Views, so rows of larger preallocated matrices can be passed
/// (`m.as_view()`, `j.rows(0, ny)`); an empty `J_h` is a 0 × nv view.
#[derive(Debug, Clone, Copy)]
pub struct ImpactInput<'a> {
    /// `M(q)` (nv × nv, symmetric positive definite; the lower triangle is read).
    pub mass: DMatrixView<'a, f64>,
    /// `J_y`: stacked Jacobians of the active tracking objectives (ny × nv), in the same row
    /// order and frame as `ydot_err`.
    pub j_y: DMatrixView<'a, f64>,
    /// `J_λ`: Jacobian of every constraint active after the upcoming impact (nλ × nv).
    pub j_lambda: DMatrixView<'a, f64>,
    /// `J_h`: Jacobian of the constraints active before and after the impact (nh × nv,
    /// rows of `J_λ`; nh may be 0).
    pub j_h: DMatrixView<'a, f64>,
    /// Measured generalized velocity v (nv).
    pub v: DVectorView<'a, f64>,
    /// Output velocity error `ẏ_des − J_y v` (ny); see [`velocity_error`].
    pub ydot_err: DVectorView<'a, f64>,
}

/// What happened in the last tick. Never an error: every outcome leaves a usable derivative
/// error behind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImpactStatus {
    /// α = 0, or mode `Default`: the error passed through unchanged.
    Inactive,
    /// Mode `NoDerivative` inside the window: the derivative error is 0.
    DerivativeOff,
    /// Mode `Invariant` (or [`ImpactInvariant::project`]): the error was projected.
    Projected,
    /// M is not positive definite: fallback to `DerivativeOff` behaviour.
    MassNotPositiveDefinite,
    /// An input (or the solution) is not finite: fallback to `DerivativeOff` behaviour.
    NonFinite,
}

/// Ranks found by the least squares of the last projection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Ranks {
    /// Independent rows of `B = J_h M⁻¹ J_λᵀ` (constraints (4.5) imposed).
    pub constraints: usize,
    /// Impulse directions removed from the output error: the rank of A on the null space of B.
    pub impulses: usize,
}

/// Bad input: wrong sizes, or a parameter out of range. Numerical trouble is an
/// [`ImpactStatus`], never an error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ImpactError {
    /// A vector or matrix has the wrong size.
    #[error("{what}: expected {expected}, found {found}")]
    DimensionMismatch {
        /// What was being checked.
        what: &'static str,
        /// The size required.
        expected: usize,
        /// The size passed.
        found: usize,
    },
    /// A size exceeds the [`Capacity`] given at construction.
    #[error("{what}: at most {max}, found {found}")]
    TooLarge {
        /// What was being checked.
        what: &'static str,
        /// The capacity.
        max: usize,
        /// The size passed.
        found: usize,
    },
    /// A parameter is out of its documented range (or not finite).
    #[error("parameter `{name}` out of range: {value}")]
    InvalidParameter {
        /// The parameter's name.
        name: &'static str,
        /// The value passed.
        value: f64,
    },
}

/// Preallocated factorizations and scratch (see the module doc for the symbols).
#[derive(Debug, Clone)]
struct Workspace {
    /// Cholesky factor L of M (nv × nv).
    L: DMatrix<f64>,
    /// `X = M⁻¹ J_λᵀ` (nv × max nλ).
    X: DMatrix<f64>,
    /// `A = J_y X` (max ny × max nλ).
    A: DMatrix<f64>,
    /// `Bᵀ = (J_h X)ᵀ`, then its pivoted QR (max nλ × max nh).
    Bt: DMatrix<f64>,
    /// `A Q` (max ny × max nλ).
    AQ: DMatrix<f64>,
    /// `Ã = (A Q)₂`, then its pivoted QR (max ny × max nλ).
    W: DMatrix<f64>,
    /// `[R̃₁₁ R̃₁₂]ᵀ`, then its QR (complete orthogonal decomposition; max nλ × max ny).
    Zt: DMatrix<f64>,
    tau_b: Vec<f64>,
    perm_b: Vec<usize>,
    tau_w: Vec<f64>,
    perm_w: Vec<usize>,
    tau_z: Vec<f64>,
    perm_z: Vec<usize>,
    /// Right-hand sides of the solve: r (max ny) and c (max nh).
    r: Vec<f64>,
    c: Vec<f64>,
    /// Scratch: r' (max ny), a row of A (max nλ), `[w₁; w₂]` (max nλ), u (max nλ).
    rp: Vec<f64>,
    row: Vec<f64>,
    w: Vec<f64>,
    u: Vec<f64>,
    /// Solution λ* (max nλ).
    lambda: Vec<f64>,
    /// Sizes and ranks of the current factorization.
    ny: usize,
    nl: usize,
    rank_b: usize,
    rank_w: usize,
}

impl Workspace {
    fn new(c: &Capacity) -> Self {
        let (nv, ny, nl, nh) = (c.nv, c.max_ny, c.max_nlambda, c.max_nh);
        Self {
            L: DMatrix::zeros(nv, nv),
            X: DMatrix::zeros(nv, nl),
            A: DMatrix::zeros(ny, nl),
            Bt: DMatrix::zeros(nl, nh),
            AQ: DMatrix::zeros(ny, nl),
            W: DMatrix::zeros(ny, nl),
            Zt: DMatrix::zeros(nl, ny),
            tau_b: vec![0.0; nh],
            perm_b: vec![0; nh],
            tau_w: vec![0.0; nl],
            perm_w: vec![0; nl],
            tau_z: vec![0.0; ny],
            perm_z: vec![0; ny],
            r: vec![0.0; ny],
            c: vec![0.0; nh],
            rp: vec![0.0; ny],
            row: vec![0.0; nl],
            w: vec![0.0; nl],
            u: vec![0.0; nl],
            lambda: vec![0.0; nl],
            ny: 0,
            nl: 0,
            rank_b: 0,
            rank_w: 0,
        }
    }

    /// Steps 1-3 up to the factorizations (everything that does not depend on ẏ̃ and v).
    fn factor(&mut self, input: &ImpactInput<'_>, rank_tol: f64) -> Result<(), ImpactStatus> {
        let nv = input.mass.nrows();
        let (ny, nl, nh) = (input.j_y.nrows(), input.j_lambda.nrows(), input.j_h.nrows());
        (self.ny, self.nl, self.rank_b, self.rank_w) = (ny, nl, 0, 0);

        // M = L Lᵀ
        for j in 0..nv {
            for i in j..nv {
                self.L[(i, j)] = input.mass[(i, j)];
            }
        }
        dense::cholesky(&mut self.L, nv).map_err(|_| ImpactStatus::MassNotPositiveDefinite)?;

        // X = M⁻¹ J_λᵀ: velocity change per unit impulse, Diss. (4.3)
        for j in 0..nl {
            for i in 0..nv {
                self.X[(i, j)] = input.j_lambda[(j, i)];
            }
            dense::cholesky_solve_column(&self.L, nv, &mut self.X, j);
        }

        // A = J_y M⁻¹ J_λᵀ, B = J_h M⁻¹ J_λᵀ (stored as Bᵀ), Diss. (4.6), by columns
        let ld = self.A.nrows();
        for j in 0..nl {
            let a = &mut self.A.as_mut_slice()[j * ld..j * ld + ny];
            let b = &mut self.c[..nh];
            a.fill(0.0);
            b.fill(0.0);
            for k in 0..nv {
                let x = self.X[(k, j)];
                dense::axpy(x, column(&input.j_y, k), a);
                dense::axpy(x, column(&input.j_h, k), b);
            }
            for (i, &bi) in b.iter().enumerate() {
                self.Bt[(j, i)] = bi;
            }
        }
        let finite = |m: &DMatrix<f64>, r: usize, c: usize| {
            (0..c).all(|j| (0..r).all(|i| m[(i, j)].is_finite()))
        };
        if !(finite(&self.A, ny, nl) && finite(&self.Bt, nl, nh)) {
            return Err(ImpactStatus::NonFinite);
        }
        let max_col_norm = |m: &DMatrix<f64>, r: usize, c: usize| {
            (0..c)
                .map(|j| (0..r).map(|i| m[(i, j)] * m[(i, j)]).sum::<f64>().sqrt())
                .fold(0.0, f64::max)
        };
        let tol_b = rank_tol * max_col_norm(&self.Bt, nl, nh);
        let tol_a = rank_tol * max_col_norm(&self.A, ny, nl);

        // Bᵀ Π = Q R: the constraint rows of (4.5), rank r_B
        self.rank_b = dense::qr(
            &mut self.Bt,
            nl,
            nh,
            &mut self.tau_b,
            &mut self.perm_b,
            tol_b,
            true,
        );

        // A Q, row by row: (A Q)ᵢ = (Qᵀ Aᵢᵀ)ᵀ
        for i in 0..ny {
            for j in 0..nl {
                self.row[j] = self.A[(i, j)];
            }
            dense::apply_qt(&self.Bt, nl, self.rank_b, &self.tau_b, &mut self.row);
            for j in 0..nl {
                self.AQ[(i, j)] = self.row[j];
            }
        }

        // Ã = (A Q)₂: A on the null space of B, the impulses (4.5) leaves free; Ã Π̃ = Q̃ R̃
        let k = nl - self.rank_b;
        for j in 0..k {
            for i in 0..ny {
                self.W[(i, j)] = self.AQ[(i, self.rank_b + j)];
            }
        }
        self.rank_w = dense::qr(
            &mut self.W,
            ny,
            k,
            &mut self.tau_w,
            &mut self.perm_w,
            tol_a,
            true,
        );

        // rank-deficient Ã: [R̃₁₁ R̃₁₂]ᵀ = Z [T; 0] for the minimum-norm solution
        let s = self.rank_w;
        if s < k {
            for i in 0..s {
                for j in 0..k {
                    self.Zt[(j, i)] = if j >= i { self.W[(i, j)] } else { 0.0 };
                }
            }
            dense::qr(
                &mut self.Zt,
                k,
                s,
                &mut self.tau_z,
                &mut self.perm_z,
                0.0,
                false,
            );
        }
        Ok(())
    }

    /// Step 3 for the right-hand sides in `self.r` (ẏ̃, ny) and `self.c` (−J_h v, nh):
    /// writes λ* into `self.lambda`.
    fn solve(&mut self) {
        let (ny, nl, rb, s) = (self.ny, self.nl, self.rank_b, self.rank_w);
        let k = nl - rb;
        // w₁: R₁₁ᵀ w₁ = (Πᵀ c)₁, the constraint (4.5)
        self.w[..nl].fill(0.0);
        for j in 0..rb {
            self.w[j] = self.c[self.perm_b[j]];
        }
        dense::solve_upper_transposed(&self.Bt, rb, &mut self.w[..rb]);
        // r' = ẏ̃ − (A Q)₁ w₁, then g = Q̃ᵀ r'
        for i in 0..ny {
            self.rp[i] = self.r[i] - (0..rb).map(|j| self.AQ[(i, j)] * self.w[j]).sum::<f64>();
        }
        dense::apply_qt(&self.W, ny, s, &self.tau_w, &mut self.rp[..ny]);
        // w₂ = minimum-norm argmin ‖r' − Ã w₂‖, the objective (4.4)
        self.u[..k].fill(0.0);
        self.u[..s].copy_from_slice(&self.rp[..s]);
        if s == k {
            dense::solve_upper(&self.W, s, &mut self.u[..s]);
        } else {
            dense::solve_upper_transposed(&self.Zt, s, &mut self.u[..s]);
            dense::apply_q(&self.Zt, k, s, &self.tau_z, &mut self.u[..k]);
        }
        for j in 0..k {
            self.w[rb + self.perm_w[j]] = self.u[j];
        }
        // λ* = Q [w₁; w₂]
        dense::apply_q(&self.Bt, nl, rb, &self.tau_b, &mut self.w[..nl]);
        self.lambda[..nl].copy_from_slice(&self.w[..nl]);
    }
}

/// The impact-invariant projection with its blending and mode, for one task.
///
/// Per tick: [`ImpactInvariant::update`] with the time (and distance) of the upcoming impact and
/// the current [`ImpactInput`]; then read [`ImpactInvariant::ydot_error`] (the derivative error
/// for Diss. (4.10)), [`ImpactInvariant::alpha`], [`ImpactInvariant::v_proj`].
#[derive(Debug, Clone)]
pub struct ImpactInvariant {
    settings: ImpactSettings,
    capacity: Capacity,
    ws: Workspace,
    /// Derivative error handed to the feedback law (max ny).
    ydot_err: DVector<f64>,
    /// `v_proj` (nv).
    v_proj: DVector<f64>,
    /// Active sizes of the last tick.
    ny: usize,
    nl: usize,
    alpha: f64,
    kd_scale: f64,
    status: ImpactStatus,
    ranks: Ranks,
}

impl ImpactInvariant {
    /// Allocates the workspaces for problems up to `capacity`.
    pub fn new(settings: ImpactSettings, capacity: Capacity) -> Result<Self, ImpactError> {
        settings.validate()?;
        Ok(Self {
            settings,
            capacity,
            ws: Workspace::new(&capacity),
            ydot_err: DVector::zeros(capacity.max_ny),
            v_proj: DVector::zeros(capacity.nv),
            ny: 0,
            nl: 0,
            alpha: 0.0,
            kd_scale: 1.0,
            status: ImpactStatus::Inactive,
            ranks: Ranks::default(),
        })
    }

    /// The settings.
    pub fn settings(&self) -> &ImpactSettings {
        &self.settings
    }

    /// Switches the mode (e.g. per task).
    pub fn set_mode(&mut self, mode: ImpactMode) {
        self.settings.mode = mode;
    }

    /// The capacity the workspaces were sized for.
    pub fn capacity(&self) -> &Capacity {
        &self.capacity
    }

    /// α for `timing` under the current settings (Diss. (4.11)).
    pub fn alpha_at(&self, timing: &ImpactTiming) -> f64 {
        self.settings.activation.alpha(timing)
    }

    /// Whether [`ImpactInvariant::update`] will read `J_y`, `J_λ`, `J_h` and M at `timing`
    /// (mode `Invariant` and α > 0); otherwise they may be passed empty (0 rows).
    pub fn needs_projection(&self, timing: &ImpactTiming) -> bool {
        self.settings.mode == ImpactMode::Invariant && self.alpha_at(timing) > 0.0
    }

    /// One controller tick: α from `timing`, then the mode's derivative error
    /// (see the module doc's table). Errors only on sizes that do not fit.
    pub fn update(
        &mut self,
        timing: &ImpactTiming,
        input: &ImpactInput<'_>,
    ) -> Result<ImpactStatus, ImpactError> {
        let alpha = self.alpha_at(timing);
        match self.settings.mode {
            ImpactMode::Invariant if alpha > 0.0 => self.project(input, alpha),
            ImpactMode::NoDerivative if alpha > 0.0 => {
                self.check_error_sizes(input)?;
                self.pass_through(input, alpha);
                self.derivative_off(ImpactStatus::DerivativeOff);
                Ok(self.status)
            }
            _ => {
                self.check_error_sizes(input)?;
                self.pass_through(input, alpha);
                Ok(self.status)
            }
        }
    }

    /// The projection itself, Diss. (4.4)-(4.9) with the blending (4.12) at the given α
    /// (clamped to [0, 1]), whatever the mode.
    pub fn project(
        &mut self,
        input: &ImpactInput<'_>,
        alpha: f64,
    ) -> Result<ImpactStatus, ImpactError> {
        self.check_sizes(input)?;
        let alpha = if alpha.is_nan() {
            0.0
        } else {
            alpha.clamp(0.0, 1.0)
        };
        self.pass_through(input, alpha);
        let (ny, nl, nh) = (self.ny, self.nl, input.j_h.nrows());
        let nv = self.capacity.nv;
        if let Err(status) = self.ws.factor(input, self.settings.rank_tol) {
            self.derivative_off(status);
            return Ok(status);
        }
        // right-hand sides: ẏ̃ for (4.4), c = −J_h v for (4.5)
        self.ws.r[..ny].copy_from_slice(input.ydot_err.as_slice());
        self.ws.c[..nh].fill(0.0);
        for k in 0..nv {
            dense::axpy(-input.v[k], column(&input.j_h, k), &mut self.ws.c[..nh]);
        }
        self.ws.solve();
        let ws = &self.ws;
        let v_proj = &mut self.v_proj.as_mut_slice()[..nv];
        let ydot_err = &mut self.ydot_err.as_mut_slice()[..ny];
        ydot_err.copy_from_slice(&ws.r[..ny]);
        for (j, &l) in ws.lambda[..nl].iter().enumerate() {
            // Diss. (4.12): v_proj = v + α M⁻¹ J_λᵀ λ*
            dense::axpy(alpha * l, &ws.X.column(j).as_slice()[..nv], v_proj);
            // Diss. (4.8)-(4.9): ẏ̃_proj = ẏ_des − J_y v_proj = ẏ̃ − α A λ*
            dense::axpy(-alpha * l, &ws.A.column(j).as_slice()[..ny], ydot_err);
        }
        self.ranks = Ranks {
            constraints: ws.rank_b,
            impulses: ws.rank_w,
        };
        let finite = self.ydot_err.rows(0, ny).iter().all(|x| x.is_finite())
            && self.v_proj.iter().all(|x| x.is_finite())
            && (0..nh).all(|i| self.ws.c[i].is_finite());
        if !finite {
            self.derivative_off(ImpactStatus::NonFinite);
            return Ok(self.status);
        }
        self.status = ImpactStatus::Projected;
        Ok(self.status)
    }

    /// The matrix P (ny × ny) of the map `ẏ̃ ↦ ẏ̃_proj` at α = 1 with `J_h v` set to 0 (the
    /// whole map when nh = 0): `P A = 0`, and `P = Q` of Diss. (4.3) for `J_y = I`. Writes into
    /// `out`, which must be ny × ny. Not for the hot path (ny solves), but allocation-free.
    pub fn projector(
        &mut self,
        input: &ImpactInput<'_>,
        out: &mut DMatrix<f64>,
    ) -> Result<ImpactStatus, ImpactError> {
        self.check_sizes(input)?;
        let (ny, nl, nh) = (input.j_y.nrows(), input.j_lambda.nrows(), input.j_h.nrows());
        if out.shape() != (ny, ny) {
            let found = if out.nrows() == ny {
                out.ncols()
            } else {
                out.nrows()
            };
            return Err(ImpactError::DimensionMismatch {
                what: "projector output (ny × ny)",
                expected: ny,
                found,
            });
        }
        if let Err(status) = self.ws.factor(input, self.settings.rank_tol) {
            return Ok(status);
        }
        for col in 0..ny {
            self.ws.r[..ny].fill(0.0);
            self.ws.r[col] = 1.0;
            self.ws.c[..nh].fill(0.0);
            self.ws.solve();
            let p = &mut out.as_mut_slice()[col * ny..(col + 1) * ny];
            p.copy_from_slice(&self.ws.r[..ny]);
            for (j, &l) in self.ws.lambda[..nl].iter().enumerate() {
                dense::axpy(-l, &self.ws.A.column(j).as_slice()[..ny], p);
            }
        }
        Ok(ImpactStatus::Projected)
    }

    /// The velocity error for the derivative term of Diss. (4.10) (ny): projected, unchanged or
    /// zero according to the mode and α (module doc).
    pub fn ydot_error(&self) -> DVectorView<'_, f64> {
        self.ydot_err.rows(0, self.ny)
    }

    /// `v_proj = v + α M⁻¹ J_λᵀ λ*` (nv), Diss. (4.12); `v` when nothing was projected.
    pub fn v_proj(&self) -> DVectorView<'_, f64> {
        self.v_proj.rows(0, self.capacity.nv)
    }

    /// λ* of Diss. (4.6) (nλ, unblended; minimum-norm when not unique); zeros when nothing was
    /// projected.
    pub fn lambda(&self) -> &[f64] {
        &self.ws.lambda[..self.nl]
    }

    /// α of the last tick.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// The factor (0 or 1) the last tick applied to the derivative term: 0 for `NoDerivative`
    /// inside the window and for the fallbacks.
    pub fn kd_scale(&self) -> f64 {
        self.kd_scale
    }

    /// Outcome of the last tick.
    pub fn status(&self) -> ImpactStatus {
        self.status
    }

    /// Ranks of the last projection.
    pub fn ranks(&self) -> Ranks {
        self.ranks
    }

    /// Copies the unprojected error and velocity: the `Default` result.
    fn pass_through(&mut self, input: &ImpactInput<'_>, alpha: f64) {
        self.ny = input.ydot_err.len();
        self.nl = input.j_lambda.nrows().min(self.capacity.max_nlambda);
        for i in 0..self.ny {
            self.ydot_err[i] = input.ydot_err[i];
        }
        for i in 0..self.capacity.nv {
            self.v_proj[i] = input.v[i];
        }
        self.ws.lambda.fill(0.0);
        self.alpha = alpha;
        self.kd_scale = 1.0;
        self.status = ImpactStatus::Inactive;
        self.ranks = Ranks::default();
    }

    /// No derivative feedback this tick: mode `NoDerivative` and the fallbacks.
    fn derivative_off(&mut self, status: ImpactStatus) {
        self.ydot_err.fill(0.0);
        self.ws.lambda.fill(0.0);
        self.kd_scale = 0.0;
        self.status = status;
    }

    fn check_error_sizes(&self, input: &ImpactInput<'_>) -> Result<(), ImpactError> {
        let c = &self.capacity;
        fits("output velocity error (ny)", c.max_ny, input.ydot_err.len())?;
        dims("measured velocity (nv)", c.nv, input.v.len())
    }

    fn check_sizes(&self, input: &ImpactInput<'_>) -> Result<(), ImpactError> {
        let c = &self.capacity;
        self.check_error_sizes(input)?;
        let ny = input.ydot_err.len();
        dims("mass matrix rows", c.nv, input.mass.nrows())?;
        dims("mass matrix columns", c.nv, input.mass.ncols())?;
        dims("J_y rows (ny)", ny, input.j_y.nrows())?;
        dims("J_y columns", c.nv, input.j_y.ncols())?;
        fits("J_lambda rows", c.max_nlambda, input.j_lambda.nrows())?;
        dims("J_lambda columns", c.nv, input.j_lambda.ncols())?;
        fits("J_h rows", c.max_nh, input.j_h.nrows())?;
        dims("J_h columns", c.nv, input.j_h.ncols())
    }
}

/// Column k of a matrix view as a slice (views have unit row stride: columns are contiguous).
#[inline]
fn column<'b>(m: &'b DMatrixView<'_, f64>, k: usize) -> &'b [f64] {
    m.column(k).data.into_slice()
}

fn dims(what: &'static str, expected: usize, found: usize) -> Result<(), ImpactError> {
    if expected == found {
        Ok(())
    } else {
        Err(ImpactError::DimensionMismatch {
            what,
            expected,
            found,
        })
    }
}

fn fits(what: &'static str, max: usize, found: usize) -> Result<(), ImpactError> {
    if found <= max {
        Ok(())
    } else {
        Err(ImpactError::TooLarge { what, max, found })
    }
}

/// `out = ẏ_des − J_y v` (ny), the output velocity error the projection takes.
pub fn velocity_error(
    j_y: DMatrixView<'_, f64>,
    v: DVectorView<'_, f64>,
    ydot_des: DVectorView<'_, f64>,
    out: &mut [f64],
) -> Result<(), ImpactError> {
    let ny = j_y.nrows();
    dims("J_y columns (nv)", v.len(), j_y.ncols())?;
    dims("desired output velocity (ny)", ny, ydot_des.len())?;
    dims("output (ny)", ny, out.len())?;
    for (i, o) in out.iter_mut().enumerate() {
        *o = ydot_des[i] - (0..v.len()).map(|k| j_y[(i, k)] * v[k]).sum::<f64>();
    }
    Ok(())
}

/// Diss. (4.10): `ÿ_cmd = ÿ_des + K_p (y_des − y) + K_d (ẏ_des − ẏ_proj)` with diagonal
/// (per-axis) gains `kp`, `kd`, as in Tables 4.7-4.9. `y_err` is `y_des − y` (for a rotation,
/// the OSC's SO(3) error), `ydot_err` the derivative error from
/// [`ImpactInvariant::ydot_error`]. All slices have length ny.
pub fn commanded_acceleration(
    ydd_des: &[f64],
    y_err: &[f64],
    ydot_err: &[f64],
    kp: &[f64],
    kd: &[f64],
    ydd_cmd: &mut [f64],
) -> Result<(), ImpactError> {
    let ny = ydd_cmd.len();
    dims("desired output acceleration (ny)", ny, ydd_des.len())?;
    dims("output error (ny)", ny, y_err.len())?;
    dims("output velocity error (ny)", ny, ydot_err.len())?;
    dims("kp (ny)", ny, kp.len())?;
    dims("kd (ny)", ny, kd.len())?;
    for i in 0..ny {
        ydd_cmd[i] = ydd_des[i] + kp[i] * y_err[i] + kd[i] * ydot_err[i]; // Diss. (4.10)
    }
    Ok(())
}
