//! Holonomic (bilateral) and limit (one-sided) constraints, one row each.
//!
//! Implements the SAP holonomic and limit constraints (Drake `SapHolonomicConstraint`,
//! `SapLimitConstraint`, `SapDistanceConstraint`) as written out in contact-sim.md §3.3 and
//! §3.4.3. For a constraint value g⁰ at the start of the step and row vc = J·v + b:
//!
//! ```text
//! R  = max(β²/(4π²)·w, 1/(δt·(δt+τ)·k)),   v̂ = −g⁰/(δt+τ),   y = R⁻¹(v̂ − vc)
//! bilateral  γ = y,          ℓ = ½R·y²,            G = R⁻¹
//! limit      γ = max(0, y),  ℓ = ½R·max(0, y)²,    G = R⁻¹ if y > 0 else 0
//! ```
//!
//! In the compliant regime this is the implicit spring–damper γ/δt = −k·(g⁰ + δt·ġ) − τ·k·ġ with
//! ġ = vc, so a bilateral constraint under a steady load F settles at g = −F/k (the rod stretch)
//! and relaxes with time constant ≈ τ after a kick. Known artefact: when the near-rigid floor
//! wins (always for k = ∞) the constraint is as stiff as the step allows, with period ≈ β·δt,
//! and a steady load leaves g ≈ −F·δt·(δt+τ)·R (≈ 1e-7 m for β = 0.1 at 1 ms).
//!
//! Sign convention: g ≥ 0 is the allowed side of a limit and γ ≥ 0 pushes g up. A joint limit
//! q_l ≤ q_j is g = q_j − q_l with J = e_jᵀ; q_j ≤ q_u is g = q_u − q_j with J = −e_jᵀ.

use super::constraint::{check, near_rigid_factor, ConstraintMode, LawEval};
use super::SapError;

/// A bilateral holonomic constraint g(q) = 0, one row (e.g. Cassie's Achilles rod,
/// g = ‖p_WQ − p_WP‖ − ℓ with J = p̂ᵀ(J_v,W(Q) − J_v,W(P))).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Holonomic {
    /// Constraint value g⁰ at the start of the step [m or rad].
    pub value: f64,
    /// Stiffness k [N/m or N·m/rad], > 0; `f64::INFINITY` selects the near-rigid floor alone.
    pub stiffness: f64,
    /// Dissipation time τ = c/k \[s\], ≥ 0 (rod: 2e3/1e6 = 2 ms).
    pub dissipation_time: f64,
    /// Near-rigid parameter β > 0 [-]. Default 0.1 (Drake).
    pub beta: f64,
    /// Velocity bias b in vc = J·v + b [m/s or rad/s], for a moving target; usually 0.
    pub bias: f64,
}

impl Holonomic {
    /// Default near-rigid parameter β for holonomic and limit constraints.
    pub const DEFAULT_BETA: f64 = 0.1;

    /// A compliant constraint with the default β and no bias.
    pub fn new(value: f64, stiffness: f64, dissipation_time: f64) -> Self {
        Self {
            value,
            stiffness,
            dissipation_time,
            beta: Self::DEFAULT_BETA,
            bias: 0.0,
        }
    }

    /// A near-rigid constraint (k = ∞, τ = 0): as stiff as the step allows.
    pub fn rigid(value: f64) -> Self {
        Self::new(value, f64::INFINITY, 0.0)
    }

    pub(crate) fn validate(&self) -> Result<(), SapError> {
        check("value", self.value, self.value.is_finite())?;
        check("bias", self.bias, self.bias.is_finite())?;
        validate_common(self.stiffness, self.dissipation_time, self.beta)
    }
}

/// A one-sided constraint g(q) ≥ 0 with a non-negative impulse, one row (e.g. a joint limit).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limit {
    /// Distance to the limit g⁰ at the start of the step [m or rad]; ≥ 0 inside.
    pub distance: f64,
    /// Stiffness k, > 0; `f64::INFINITY` allowed. Drake uses 1e12 (near-rigid).
    pub stiffness: f64,
    /// Dissipation time τ \[s\], ≥ 0. Drake uses τ = δt.
    pub dissipation_time: f64,
    /// Near-rigid parameter β > 0 [-]. Default 0.1.
    pub beta: f64,
}

impl Limit {
    /// Stiffness of a near-rigid limit (Drake's `sap_driver.cc`).
    pub const NEAR_RIGID_STIFFNESS: f64 = 1e12;

    /// The near-rigid limit of contact-sim.md §3.3: k = 1e12, τ = δt, β = 0.1.
    pub fn near_rigid(distance: f64, time_step: f64) -> Self {
        Self {
            distance,
            stiffness: Self::NEAR_RIGID_STIFFNESS,
            dissipation_time: time_step,
            beta: Holonomic::DEFAULT_BETA,
        }
    }

    pub(crate) fn validate(&self) -> Result<(), SapError> {
        check("distance", self.distance, self.distance.is_finite())?;
        validate_common(self.stiffness, self.dissipation_time, self.beta)
    }
}

fn validate_common(stiffness: f64, dissipation_time: f64, beta: f64) -> Result<(), SapError> {
    check("stiffness", stiffness, stiffness > 0.0)?;
    check(
        "dissipation_time",
        dissipation_time,
        dissipation_time >= 0.0 && dissipation_time.is_finite(),
    )?;
    check("beta", beta, beta > 0.0 && beta.is_finite())
}

/// A one-row holonomic or limit law prepared for one step.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ScalarLaw {
    r: f64,
    /// v̂ − b
    vhat: f64,
}

impl ScalarLaw {
    /// Regularise from the Delassus scalar `w` > 0; returns the law and whether the near-rigid
    /// floor is active.
    pub(crate) fn new(
        value: f64,
        stiffness: f64,
        tau: f64,
        beta: f64,
        bias: f64,
        w: f64,
        dt: f64,
    ) -> (Self, bool) {
        let floor = near_rigid_factor(beta) * w;
        let compliant = 1.0 / (dt * (dt + tau) * stiffness);
        let r = floor.max(compliant); // contact-sim.md §3.3
        (
            Self {
                r,
                vhat: -value / (dt + tau) - bias,
            },
            floor >= compliant,
        )
    }

    /// Regularisation R [s/kg].
    pub(crate) fn r(&self) -> f64 {
        self.r
    }

    pub(crate) fn eval_bilateral(&self, vc: f64, out: &mut LawEval) {
        let y = (self.vhat - vc) / self.r;
        *out = LawEval::ZERO;
        out.gamma[0] = y;
        out.hessian[(0, 0)] = 1.0 / self.r;
        out.cost = 0.5 * self.r * y * y;
        out.mode = ConstraintMode::Active;
    }

    pub(crate) fn eval_unilateral(&self, vc: f64, out: &mut LawEval) {
        let y = (self.vhat - vc) / self.r;
        *out = LawEval::ZERO;
        if y > 0.0 {
            out.gamma[0] = y;
            out.hessian[(0, 0)] = 1.0 / self.r;
            out.cost = 0.5 * self.r * y * y;
            out.mode = ConstraintMode::Active;
        } else {
            out.mode = ConstraintMode::Inactive;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compliant_rod_is_an_implicit_spring_damper() {
        // γ/δt = −k·(g⁰ + δt·vc) − τ·k·vc in the compliant regime
        let (k, tau, dt, g0, vc) = (1e6, 2e-3, 1e-3, 1e-4, -0.02);
        let (law, rigid) = ScalarLaw::new(g0, k, tau, 0.1, 0.0, 1.0, dt);
        assert!(!rigid);
        let mut e = LawEval::ZERO;
        law.eval_bilateral(vc, &mut e);
        let expect = dt * (-k * (g0 + dt * vc) - tau * k * vc);
        assert!((e.gamma[0] - expect).abs() < 1e-9 * expect.abs());
    }

    #[test]
    fn limit_pushes_only_towards_the_allowed_side() {
        let (law, rigid) = ScalarLaw::new(1e-3, 1e12, 1e-3, 0.1, 0.0, 1.0, 1e-3);
        assert!(rigid);
        let mut e = LawEval::ZERO;
        law.eval_unilateral(0.0, &mut e); // inside and at rest
        assert_eq!((e.gamma[0], e.mode), (0.0, ConstraintMode::Inactive));
        law.eval_unilateral(-2.0, &mut e); // would cross the limit within the step
        assert!(e.gamma[0] > 0.0 && e.mode == ConstraintMode::Active);
        assert!((e.hessian[(0, 0)] * law.r() - 1.0).abs() < 1e-12);
    }
}
