//! The blending function α of the impact-invariant projection: when, and how much, the
//! correction `M⁻¹ J_λᵀ λ*` is added near an anticipated impact.
//!
//! Implements: Diss. (4.11) (time-based blending around the nominal impact time t_s) and the
//! state-based alternative of the last paragraph of Diss. 4.2.4 (the distance of the impacting
//! point to the contact surface in place of `t − t_s`).
//!
//! # The sigmoid window, made continuous
//!
//! Diss. (4.11) is `α(t) = σ((T − |t − t_s|)/τ)` for `|t − t_s| ≤ 1.5 T`, 0 otherwise, with
//! `σ(x) = eˣ / (1 + eˣ)`. Taken literally it jumps by `σ(−T/(2τ))` at `|t − t_s| = 1.5 T`
//! (0.0067 for Table 4.6's T = 0.05 s, τ = 0.005 s; 3.7e-6 for Fig. 4.6's τ = 2 ms), and it
//! never reaches 1. We use the affinely rescaled sigmoid
//!
//! ```text
//! ᾱ(s) = (σ((T − s)/τ) − σ_e) / (σ_0 − σ_e)   for 0 ≤ s ≤ 1.5 T,  0 for s > 1.5 T,
//! σ_e = σ(−T/(2τ)),  σ_0 = σ(T/τ),
//! ```
//!
//! with `s = |t − t_s|`. It is continuous, exactly 0 at and beyond `1.5 T`, exactly 1 at
//! `s = 0`, ≈ ½ at `s = T`, monotone in s, and differs from the literal (4.11) by at most
//! `σ_e + (1 − σ_0)` (the dissertation notes the choice of blending function is arbitrary: any
//! monotonic continuous function with range [0, 1] serves).
//!
//! # Distance-based activation
//!
//! The distance `d` of the impacting point to the contact surface cannot replace `|t − t_s|`
//! on its own: it is ≈ 0 right after the previous lift-off, and it stays 0 after touchdown, so
//! nothing would ever end the window. [`Activation::Distance`] therefore takes
//! `α = min(ᾱ_d(max(d, 0)), ᾱ_t(|t − t_s|))`: the distance blend (window D, length constant δ,
//! in metres) says how close the point is to touching, and a time gate (a `Blend` in seconds,
//! usually wider than the time-only window, since it only has to bound the timing uncertainty)
//! enables the projection only around the nominal impact and ends it after touchdown. Early
//! contacts inside the gate are protected as soon as the foot is near the ground, late ones as
//! long as the gate is open. The minimum of two continuous functions with range [0, 1] is again
//! continuous with range [0, 1]. Penetration (d < 0) counts as contact (d = 0).

use super::ImpactError;

/// σ(x) = eˣ / (1 + eˣ), evaluated without overflow.
#[inline]
fn sigmoid(x: f64) -> f64 {
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
}

/// A sigmoid window of half-width `window` and blending constant `tau` (Diss. (4.11): T and τ),
/// in the units of the variable it is evaluated on (seconds for time, metres for distance).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blend {
    /// `T`: the value of `s` at which the blend is about one half; the support is `s ≤ 1.5 T`.
    window: f64,
    /// `τ`: the sigmoid's scale (how sharply the blend rises and falls).
    tau: f64,
    /// `σ(−T/(2τ))`, the literal (4.11)'s value at the edge of its support.
    sigma_edge: f64,
    /// `σ(T/τ) − σ_e`.
    range: f64,
}

impl Blend {
    /// A window with `T = window` and `τ = tau`; both must be finite and > 0.
    pub fn new(window: f64, tau: f64) -> Result<Self, ImpactError> {
        for (name, value) in [("window", window), ("tau", tau)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ImpactError::InvalidParameter { name, value });
            }
        }
        Ok(Self::build(window, tau))
    }

    /// [`Blend::new`] for values known to be valid.
    pub(super) fn build(window: f64, tau: f64) -> Self {
        let sigma_edge = sigmoid(-0.5 * window / tau);
        let sigma_center = sigmoid(window / tau);
        Self {
            window,
            tau,
            sigma_edge,
            range: sigma_center - sigma_edge,
        }
    }

    /// `T`.
    pub fn window(&self) -> f64 {
        self.window
    }

    /// `τ`.
    pub fn tau(&self) -> f64 {
        self.tau
    }

    /// The support half-width `1.5 T`: the blend is 0 at and beyond it.
    pub fn support(&self) -> f64 {
        1.5 * self.window
    }

    /// `ᾱ(s)` for `s ≥ 0` (negative `s` is read as `|s|`): 1 at 0, falling to 0 at 1.5 T.
    pub fn alpha(&self, s: f64) -> f64 {
        let s = s.abs();
        if s.is_nan() || s >= self.support() {
            // Also catches NaN: no projection on an undefined distance or time.
            return 0.0;
        }
        // Diss. (4.11), rescaled to be exactly 0 at the support's edge and 1 at s = 0.
        let a = (sigmoid((self.window - s) / self.tau) - self.sigma_edge) / self.range;
        a.clamp(0.0, 1.0)
    }

    /// The literal Diss. (4.11): `σ((T − s)/τ)` for `s ≤ 1.5 T`, else 0 (discontinuous at
    /// `1.5 T`; for comparison only).
    pub fn alpha_literal(&self, s: f64) -> f64 {
        let s = s.abs();
        if s <= self.support() {
            sigmoid((self.window - s) / self.tau)
        } else {
            0.0
        }
    }
}

/// How the blending factor α is computed each tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Activation {
    /// Diss. (4.11): `α = ᾱ(|t − t_s|)` with T, τ in seconds.
    Time(Blend),
    /// Diss. 4.2.4, state-based: `α = min(ᾱ_d(max(d, 0)), ᾱ_gate(|t − t_s|))`, `distance` in
    /// metres, `gate` in seconds (see the module doc).
    Distance {
        /// Blend on the distance of the impacting point to the contact surface (m).
        distance: Blend,
        /// Time gate around the nominal impact time (s).
        gate: Blend,
    },
}

/// What the blending needs to know about the current tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpactTiming {
    /// Current time t (s), on the same clock as `t_impact`.
    pub t: f64,
    /// Nominal time t_s of the upcoming (or just passed) impact (s); `None` when no impact is
    /// anticipated (α = 0).
    pub t_impact: Option<f64>,
    /// Distance (m) of the impacting point to the contact surface, positive when apart; used by
    /// [`Activation::Distance`] only. `None` there means "unknown": the time gate alone decides.
    pub distance: Option<f64>,
}

impl ImpactTiming {
    /// A tick with no anticipated impact.
    pub fn none(t: f64) -> Self {
        Self {
            t,
            t_impact: None,
            distance: None,
        }
    }

    /// A tick near the impact nominally at `t_impact`, without distance information.
    pub fn at(t: f64, t_impact: f64) -> Self {
        Self {
            t,
            t_impact: Some(t_impact),
            distance: None,
        }
    }
}

impl Activation {
    /// The window in time: the blend of [`Activation::Time`], the gate of
    /// [`Activation::Distance`].
    pub fn time_blend(&self) -> &Blend {
        match self {
            Self::Time(b) | Self::Distance { gate: b, .. } => b,
        }
    }

    /// α in [0, 1] for this tick.
    pub fn alpha(&self, timing: &ImpactTiming) -> f64 {
        let Some(t_s) = timing.t_impact else {
            return 0.0;
        };
        let dt = timing.t - t_s;
        match self {
            // Diss. (4.11)
            Self::Time(b) => b.alpha(dt),
            // Diss. 4.2.4: distance in place of t − t_s, gated in time.
            Self::Distance { distance, gate } => {
                let a_gate = gate.alpha(dt);
                match timing.distance {
                    // Penetration counts as contact; NaN stays NaN, and ᾱ(NaN) = 0.
                    Some(d) => distance.alpha(if d < 0.0 { 0.0 } else { d }).min(a_gate),
                    None => a_gate,
                }
            }
        }
    }
}
