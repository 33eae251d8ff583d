//! Lagged Hunt–Crossley contact: a convex compliant contact that does not glide.
//!
//! Implements the "lagged" approximation of [ICF] (Castro, Han, Masterjohn, "A Theory of
//! Irrotational Contact Fields", arXiv 2312.03908; Drake's `SapHuntCrossleyConstraint`,
//! kLagged), as written out in contact-sim.md §3.4.2. With x⁰ = −φ⁰ and f_e⁰ = k·x⁰:
//!
//! ```text
//! n(vₙ) = δt·(f_e⁰ − δt·k·vₙ)₊·(1 − d·vₙ)₊                   normal impulse, decreasing in vₙ
//! N(vₙ) = ∫ n,  ℓₙ = −N(vₙ)                                   (convex)
//! n⁰    = δt·(f_e⁰)₊·(1 − d·vₙ⁰)₊                             frozen for the step (the "lag")
//! ε     = max(v_s, μ·σ·w·n⁰),  ‖vₜ‖_s = (‖vₜ‖² + ε²)^½ − ε
//! ℓₜ    = μ·n⁰·‖vₜ‖_s,  γₜ = −μ·n⁰·vₜ/(‖vₜ‖_s + ε)
//! ```
//!
//! vₙ⁰ is the normal velocity at the start of the step, J·v⁰ with the problem's v⁰. Rows are
//! `[t₁, t₂, n]` (or `[t, n]` planar).
//!
//! Known artefacts:
//! - Friction uses the previous step's normal impulse, so on the first step of a touchdown
//!   n⁰ = 0 and there is no friction for one step, and friction lags load changes by δt.
//! - Friction is viscous below ε (regularised stiction): a sticking contact creeps at about
//!   ε·‖γₜ‖/(μ·n⁰), i.e. v_s·tanθ/μ on a slope of angle θ (7e-5 m/s at 20°, μ = 0.5).
//! - The cost is not bounded below by 0 (ℓₙ = −N < 0 for 0 < vₙ < v̂); only differences matter.
//! - No gliding: the normal law does not see vₜ (contrast with [`super::FrictionCone`]).

use nalgebra::Matrix3;

use super::constraint::{check, pack_contact, unpack_contact, ConstraintMode, LawEval};
use super::SapError;

/// Parameters of a lagged Hunt–Crossley contact for one step (contact-sim.md §3.4.2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HuntCrossley {
    /// Signed distance φ⁰ at the start of the step \[m\]; negative when the bodies overlap.
    pub signed_distance: f64,
    /// Normal stiffness k [N/m], finite and > 0.
    pub stiffness: f64,
    /// Hunt–Crossley dissipation d [s/m], ≥ 0: f = k·x·(1 + d·ẋ).
    pub dissipation: f64,
    /// Coulomb friction coefficient μ ≥ 0.
    pub friction: f64,
    /// Stiction tolerance v_s [m/s], > 0: slip speed below which friction is viscous.
    /// Default 1e-4.
    pub stiction_tolerance: f64,
    /// Friction regularisation σ ≥ 0 [-], lower bound μ·σ·w·n⁰ on ε. Default 1e-3.
    pub sigma: f64,
}

impl HuntCrossley {
    /// Default stiction tolerance v_s [m/s].
    pub const DEFAULT_STICTION_TOLERANCE: f64 = 1e-4;
    /// Default friction regularisation σ.
    pub const DEFAULT_SIGMA: f64 = 1e-3;

    /// A contact with the default v_s and σ.
    pub fn new(signed_distance: f64, stiffness: f64, dissipation: f64, friction: f64) -> Self {
        Self {
            signed_distance,
            stiffness,
            dissipation,
            friction,
            stiction_tolerance: Self::DEFAULT_STICTION_TOLERANCE,
            sigma: Self::DEFAULT_SIGMA,
        }
    }

    pub(crate) fn validate(&self) -> Result<(), SapError> {
        check(
            "signed_distance",
            self.signed_distance,
            self.signed_distance.is_finite(),
        )?;
        check(
            "stiffness",
            self.stiffness,
            self.stiffness > 0.0 && self.stiffness.is_finite(),
        )?;
        check(
            "dissipation",
            self.dissipation,
            self.dissipation >= 0.0 && self.dissipation.is_finite(),
        )?;
        check(
            "friction",
            self.friction,
            self.friction >= 0.0 && self.friction.is_finite(),
        )?;
        check(
            "stiction_tolerance",
            self.stiction_tolerance,
            self.stiction_tolerance > 0.0 && self.stiction_tolerance.is_finite(),
        )?;
        check(
            "sigma",
            self.sigma,
            self.sigma >= 0.0 && self.sigma.is_finite(),
        )
    }
}

/// A lagged Hunt–Crossley contact prepared for one step.
#[derive(Clone, Copy, Debug)]
pub(crate) struct HuntCrossleyLaw {
    nt: usize,
    dt: f64,
    k: f64,
    d: f64,
    fe0: f64,
    /// v̂ = min(x⁰/δt, 1/d): n(vₙ) = 0 for vₙ ≥ v̂.
    vhat: f64,
    /// N(v̂), the constant value of N above v̂.
    n_cap: f64,
    /// μ·n⁰ [N·s].
    mu_n0: f64,
    eps: f64,
}

impl HuntCrossleyLaw {
    /// Prepare from the Delassus scalar `w`, the step `dt` and the start-of-step normal velocity
    /// `vn0`.
    pub(crate) fn new(p: &HuntCrossley, nt: usize, w: f64, dt: f64, vn0: f64) -> Self {
        let (k, d) = (p.stiffness, p.dissipation);
        let x0 = -p.signed_distance;
        let fe0 = k * x0;
        let vd = if d > 0.0 { 1.0 / d } else { f64::INFINITY };
        let vhat = (x0 / dt).min(vd);
        let n0 = dt * fe0.max(0.0) * (1.0 - d * vn0).max(0.0);
        let eps = p.stiction_tolerance.max(p.friction * p.sigma * w * n0);
        let mut law = Self {
            nt,
            dt,
            k,
            d,
            fe0,
            vhat,
            n_cap: 0.0,
            mu_n0: p.friction * n0,
            eps,
        };
        law.n_cap = law.antiderivative(vhat);
        law
    }

    /// N⁺(v) = δt·[v·(f_e⁰ + ½Δf) − ½·d·v²·(f_e⁰ + ⅔Δf)], Δf = −δt·k·v (valid for v ≤ v̂).
    fn antiderivative(&self, v: f64) -> f64 {
        let df = -self.dt * self.k * v;
        self.dt * (v * (self.fe0 + 0.5 * df) - 0.5 * self.d * v * v * (self.fe0 + 2.0 / 3.0 * df))
    }

    pub(crate) fn eval(&self, vc: &[f64], out: &mut LawEval) {
        let (vt, vn) = unpack_contact(self.nt, vc);
        let (dt, k, d) = (self.dt, self.k, self.d);

        // normal: γₙ = n(vₙ), ℓₙ = −N(vₙ), Gₙₙ = −n′(vₙ)
        let (n, big_n, dn) = if vn < self.vhat {
            let fe = self.fe0 - dt * k * vn;
            let damping = 1.0 - d * vn;
            (
                dt * fe * damping,
                self.antiderivative(vn),
                -dt * (k * dt * damping + d * fe),
            )
        } else {
            (0.0, self.n_cap, 0.0)
        };

        // tangential: soft-norm friction with the frozen n⁰
        let s = (vt[0] * vt[0] + vt[1] * vt[1] + self.eps * self.eps).sqrt(); // ‖vₜ‖_s + ε
        let ts = [vt[0] / s, vt[1] / s];
        let mut G = Matrix3::zeros();
        for i in 0..2 {
            for j in 0..2 {
                let id = if i == j { 1.0 } else { 0.0 };
                G[(i, j)] = self.mu_n0 * (id - ts[i] * ts[j]) / s;
            }
        }
        G[(2, 2)] = -dn;
        let gamma = [-self.mu_n0 * ts[0], -self.mu_n0 * ts[1], n];
        out.cost = -big_n + self.mu_n0 * (s - self.eps);

        let slip2 = vt[0] * vt[0] + vt[1] * vt[1];
        out.mode = if n == 0.0 && self.mu_n0 == 0.0 {
            ConstraintMode::Inactive
        } else if self.mu_n0 > 0.0 && slip2 <= self.eps * self.eps {
            ConstraintMode::Stiction
        } else {
            ConstraintMode::Sliding
        };
        out.constant_hessian = self.mu_n0 == 0.0 && n == 0.0;
        pack_contact(self.nt, gamma, &G, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1e-3;

    fn eval(l: &HuntCrossleyLaw, vc: &[f64]) -> LawEval {
        let mut e = LawEval::ZERO;
        l.eval(vc, &mut e);
        e
    }

    #[test]
    fn gradient_and_hessian_match_finite_differences() {
        let p = HuntCrossley::new(-2e-4, 1e5, 10.0, 0.5);
        let l = HuntCrossleyLaw::new(&p, 2, 1.0, DT, -0.05);
        for vc in [
            [1e-5, 0.0, -0.3],
            [0.2, -0.1, 0.01],
            [0.0, 3e-5, 0.15],
            [-0.4, 0.2, 0.5],
        ] {
            let e = eval(&l, &vc);
            for j in 0..3 {
                let h = 1e-7;
                let (mut p, mut m) = (vc, vc);
                p[j] += h;
                m[j] -= h;
                let (ep, em) = (eval(&l, &p), eval(&l, &m));
                let dcost = (ep.cost - em.cost) / (2.0 * h);
                assert!((dcost + e.gamma[j]).abs() < 1e-7, "dℓ/dvc[{j}] at {vc:?}");
                for i in 0..3 {
                    let dg = (ep.gamma[i] - em.gamma[i]) / (2.0 * h);
                    assert!((dg + e.hessian[(i, j)]).abs() < 1e-5 * (1.0 + e.hessian.abs().max()));
                }
            }
        }
    }

    #[test]
    fn normal_impulse_is_the_discrete_hunt_crossley_law() {
        // resting at x⁰ = mg/k: n(0) = δt·k·x⁰, zero above v̂ = min(x⁰/δt, 1/d)
        let (k, x0, d) = (1e5, 9.81e-5, 20.0);
        let p = HuntCrossley::new(-x0, k, d, 0.5);
        let l = HuntCrossleyLaw::new(&p, 2, 1.0, DT, 0.0);
        assert!((eval(&l, &[0.0, 0.0, 0.0]).gamma[2] - DT * k * x0).abs() < 1e-15);
        let vn = -0.3; // approaching: (f_e⁰ + δt·k·0.3)·(1 + 20·0.3)
        let expect = DT * (k * x0 - DT * k * vn) * (1.0 - d * vn);
        assert!((eval(&l, &[0.0, 0.0, vn]).gamma[2] - expect).abs() < 1e-12);
        assert_eq!(eval(&l, &[0.0, 0.0, x0 / DT + 1e-9]).gamma[2], 0.0);
        // friction with frozen n⁰ = δt·k·x⁰ saturates at μ·n⁰ while sliding
        let e = eval(&l, &[1.0, 0.0, 0.0]);
        assert!((e.gamma[0] + 0.5 * DT * k * x0).abs() < 1e-4 * 0.5 * DT * k * x0);
        assert_eq!(e.mode, ConstraintMode::Sliding);
    }
}
