//! SAP friction-cone contact: compliant normal law, regularised Coulomb friction on the cone.
//!
//! Implements [SAP] (Castro, Permenter, Han, IEEE T-RO 2022) §V (regularisation, near-rigid
//! floor), §VII (analytic R-norm projection onto the cone) and App. E (its gradient), as written
//! out in contact-sim.md §3.3 and §3.4.1:
//!
//! ```text
//! R_n = max(β²/(4π²)·w, 1/(δt·k·(δt+τ_d))),  R_t = σ·w,  v̂ = [0, 0, −φ⁰/(δt+τ_d)]
//! y   = R⁻¹(v̂ − vc),  y_r = (‖yₜ‖² + ε²)^½,  μ̃ = μ(R_t/R_n)^½,  μ̂ = μR_t/R_n
//! stiction    y_r ≤ μ·yₙ           γ = y
//! sliding     otherwise            γₙ = (yₙ + μ̂·y_r)/(1+μ̃²),  γₜ = μ·γₙ·yₜ/y_r
//! no contact  yₙ ≤ −μ̂·y_r          γ = 0
//! ```
//!
//! Rows are `[t₁, t₂, n]` (or `[t, n]` for a planar contact); vₙ > 0 separates.
//!
//! Cost: the exact antiderivative of −γ is used in every region, ½‖y‖²_R + ½R_tε² in stiction and
//! ½R_n(1+μ̃²)γₙ² in sliding, so ℓ is continuous across the region boundaries also with the soft
//! norm (Drake's ½γᵀRγ differs from it by O(R_t·ε²) in sliding).
//!
//! Known artefacts (contact-sim.md §3.4.1, §5 tests 1 and 5):
//! - *Gliding*: in sliding the normal law sees vₙ − μ‖vₜ‖, so a sliding body rides
//!   (δt+τ_d)·μ‖vₜ‖ higher than at rest and lifts off above ‖vₜ‖ = F_n/(k·μ·(δt+τ_d)).
//! - *Stiction creep*: R_t = σ·w lets a sticking contact slip at ≈ σ·w·‖γₜ‖ (≈ 3e-6 m/s for a
//!   1 kg point on a 20° slope at δt = 1 ms).
//! - *Damping at a distance*: the impulse is positive as soon as φ⁰ + (δt+τ_d)·vₙ < 0, so with
//!   τ_d > 0 an approaching body is braked up to (δt+τ_d)·|vₙ| before it touches.
//! - *Near-rigid softening*: when the floor β²w/(4π²) wins, the effective stiffness is
//!   1/(R_n·δt·(δt+τ_d)) < k.

use nalgebra::Matrix3;

use super::constraint::{
    check, near_rigid_factor, pack_contact, unpack_contact, ConstraintMode, LawEval,
};
use super::SapError;

/// Parameters of a SAP friction-cone contact for one step (contact-sim.md §3.3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrictionCone {
    /// Signed distance φ⁰ at the start of the step \[m\]; negative when the bodies overlap.
    pub signed_distance: f64,
    /// Normal stiffness k [N/m], > 0. `f64::INFINITY` selects the near-rigid floor alone.
    pub stiffness: f64,
    /// Dissipation (relaxation) time τ_d \[s\], ≥ 0; damping c = τ_d·k. Critical damping of a
    /// mass m is τ_d = 2(m/k)^½ (contact-sim.md §3.10).
    pub dissipation_time: f64,
    /// Coulomb friction coefficient μ ≥ 0.
    pub friction: f64,
    /// Near-rigid parameter β > 0 [-]: the contact's period is never shorter than β·δt.
    /// Default 1 (SAP paper).
    pub beta: f64,
    /// Friction regularisation σ > 0 [-]: R_t = σ·w. Default 1e-3 (SAP paper).
    pub sigma: f64,
}

impl FrictionCone {
    /// Default near-rigid parameter β for contacts.
    pub const DEFAULT_BETA: f64 = 1.0;
    /// Default friction regularisation σ.
    pub const DEFAULT_SIGMA: f64 = 1e-3;

    /// A contact with the default β and σ.
    pub fn new(signed_distance: f64, stiffness: f64, dissipation_time: f64, friction: f64) -> Self {
        Self {
            signed_distance,
            stiffness,
            dissipation_time,
            friction,
            beta: Self::DEFAULT_BETA,
            sigma: Self::DEFAULT_SIGMA,
        }
    }

    pub(crate) fn validate(&self) -> Result<(), SapError> {
        check(
            "signed_distance",
            self.signed_distance,
            self.signed_distance.is_finite(),
        )?;
        check("stiffness", self.stiffness, self.stiffness > 0.0)?;
        check(
            "dissipation_time",
            self.dissipation_time,
            self.dissipation_time >= 0.0 && self.dissipation_time.is_finite(),
        )?;
        check(
            "friction",
            self.friction,
            self.friction >= 0.0 && self.friction.is_finite(),
        )?;
        check("beta", self.beta, self.beta > 0.0 && self.beta.is_finite())?;
        check(
            "sigma",
            self.sigma,
            self.sigma > 0.0 && self.sigma.is_finite(),
        )
    }
}

/// A friction cone prepared for one step.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ConeLaw {
    nt: usize,
    r_t: f64,
    r_n: f64,
    mu: f64,
    mu_hat: f64,
    /// f = 1/(1 + μ̃²)
    factor: f64,
    vhat_n: f64,
    eps: f64,
}

impl ConeLaw {
    /// Regularise from the Delassus scalar `w` > 0 and the step `dt`; `eps` is the soft-norm
    /// tolerance [N·s]. Returns the law and whether the near-rigid floor is active.
    pub(crate) fn new(p: &FrictionCone, nt: usize, w: f64, dt: f64, eps: f64) -> (Self, bool) {
        let tau = dt + p.dissipation_time;
        let floor = near_rigid_factor(p.beta) * w;
        let compliant = 1.0 / (dt * p.stiffness * tau); // 0 for k = ∞
        let r_n = floor.max(compliant); // contact-sim.md §3.3
        let r_t = p.sigma * w;
        let mu = p.friction;
        let mu_tilde2 = mu * mu * r_t / r_n;
        let law = Self {
            nt,
            r_t,
            r_n,
            mu,
            mu_hat: mu * r_t / r_n,
            factor: 1.0 / (1.0 + mu_tilde2),
            vhat_n: -p.signed_distance / tau,
            eps,
        };
        (law, floor >= compliant)
    }

    /// Normal regularisation R_n [s/kg].
    pub(crate) fn r_n(&self) -> f64 {
        self.r_n
    }

    pub(crate) fn eval(&self, vc: &[f64], out: &mut LawEval) {
        let (vt, vn) = unpack_contact(self.nt, vc);
        let (r_t, r_n, mu, mu_hat, f) = (self.r_t, self.r_n, self.mu, self.mu_hat, self.factor);
        // y = R⁻¹(v̂ − vc)
        let yt = [-vt[0] / r_t, -vt[1] / r_t];
        let yn = (self.vhat_n - vn) / r_n;
        let yt2 = yt[0] * yt[0] + yt[1] * yt[1];
        let yr = (yt2 + self.eps * self.eps).sqrt();

        let mut G = Matrix3::zeros();
        let gamma;
        if yr <= mu * yn {
            // region I, stiction: γ = y, G = R⁻¹
            gamma = [yt[0], yt[1], yn];
            G[(0, 0)] = 1.0 / r_t;
            G[(1, 1)] = 1.0 / r_t;
            G[(2, 2)] = 1.0 / r_n;
            out.cost = 0.5 * (r_t * (yt2 + self.eps * self.eps) + r_n * yn * yn);
            out.mode = ConstraintMode::Stiction;
            out.constant_hessian = true;
        } else if yn > -mu_hat * yr {
            // region II, sliding: projection onto the cone boundary
            let gn = (yn + mu_hat * yr) * f;
            let that = [yt[0] / yr, yt[1] / yr];
            gamma = [mu * gn * that[0], mu * gn * that[1], gn];
            // G = (∂γ/∂y)·R⁻¹ ([SAP] App. E; contact-sim.md §3.4.1)
            let a = gn / yr; // coefficient of P⊥
            let b = mu_hat * f; // coefficient of P
            for i in 0..2 {
                for j in 0..2 {
                    let p = that[i] * that[j];
                    let id = if i == j { 1.0 } else { 0.0 };
                    G[(i, j)] = mu * (a * (id - p) + b * p) / r_t;
                }
                let off = mu * f * that[i] / r_n;
                G[(i, 2)] = off;
                G[(2, i)] = off;
            }
            G[(2, 2)] = f / r_n;
            out.cost = 0.5 * r_n * gn * gn / f;
            out.mode = ConstraintMode::Sliding;
            out.constant_hessian = false;
        } else {
            // region III, no contact
            gamma = [0.0; 3];
            out.cost = 0.0;
            out.mode = ConstraintMode::Inactive;
            out.constant_hessian = true;
        }
        pack_contact(self.nt, gamma, &G, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1e-3;

    fn law(nt: usize, mu: f64) -> ConeLaw {
        let p = FrictionCone::new(-1e-4, 1e5, 2e-3, mu);
        ConeLaw::new(&p, nt, 1.0, DT, 1e-7).0
    }

    fn eval(l: &ConeLaw, vc: &[f64]) -> LawEval {
        let mut e = LawEval::ZERO;
        l.eval(vc, &mut e);
        e
    }

    /// ∂ℓ/∂vc = −γ and ∂γ/∂vc = −G, by central differences, in all three regions.
    #[test]
    fn gradient_and_hessian_match_finite_differences() {
        let l = law(2, 0.5);
        // stiction, sliding (two directions), no contact
        let points = [
            [1e-6, -2e-6, -1e-3],
            [0.3, 0.1, -1e-3],
            [-0.02, 0.05, 0.01],
            [0.1, 0.0, 0.2],
        ];
        let modes = [
            ConstraintMode::Stiction,
            ConstraintMode::Sliding,
            ConstraintMode::Sliding,
            ConstraintMode::Inactive,
        ];
        for (vc, mode) in points.iter().zip(modes) {
            let e = eval(&l, vc);
            assert_eq!(e.mode, mode, "at {vc:?}");
            for j in 0..3 {
                let h = 1e-7 * (1.0 + vc[j].abs());
                let (mut p, mut m) = (*vc, *vc);
                p[j] += h;
                m[j] -= h;
                let (ep, em) = (eval(&l, &p), eval(&l, &m));
                let dcost = (ep.cost - em.cost) / (2.0 * h);
                let scale = 1.0 + e.gamma.iter().map(|g| g.abs()).fold(0.0, f64::max);
                assert!(
                    (dcost + e.gamma[j]).abs() < 1e-5 * scale,
                    "dℓ/dvc[{j}] at {vc:?}"
                );
                for i in 0..3 {
                    let dg = (ep.gamma[i] - em.gamma[i]) / (2.0 * h);
                    let gs = 1.0 + e.hessian.abs().max();
                    assert!(
                        (dg + e.hessian[(i, j)]).abs() < 1e-5 * gs,
                        "G[{i},{j}] at {vc:?}"
                    );
                }
            }
            // symmetric positive semidefinite
            assert!(
                (e.hessian - e.hessian.transpose()).abs().max()
                    < 1e-9 * (1.0 + e.hessian.abs().max())
            );
            let eig = e.hessian.symmetric_eigenvalues();
            assert!(eig.min() > -1e-9 * eig.max().abs().max(1.0));
        }
    }

    #[test]
    fn impulse_stays_in_the_cone_and_opposes_slip() {
        let mu = 0.4;
        let l = law(2, mu);
        for (vx, vy) in [(0.5, 0.0), (0.0, -1.0), (0.3, 0.4), (1e-9, 0.0)] {
            let e = eval(&l, &[vx, vy, -1e-3]);
            let gt = (e.gamma[0].powi(2) + e.gamma[1].powi(2)).sqrt();
            assert!(gt <= mu * e.gamma[2] * (1.0 + 1e-12) + 1e-15);
            assert!(
                e.gamma[0] * vx + e.gamma[1] * vy <= 0.0,
                "friction must oppose slip"
            );
            assert!(e.gamma[2] >= 0.0);
        }
    }

    #[test]
    fn cost_is_continuous_across_region_boundaries() {
        let l = law(2, 0.5);
        // walk vt through stiction → sliding at fixed vn, and vn through sliding → no contact
        let mut prev = eval(&l, &[0.0, 0.0, -1e-3]);
        for i in 1..=20_000 {
            let vt = 1e-8 * f64::from(i);
            let e = eval(&l, &[vt, 0.0, -1e-3]);
            assert!((e.cost - prev.cost).abs() < 1e-9 * (1.0 + prev.cost));
            prev = e;
        }
        assert_eq!(prev.mode, ConstraintMode::Sliding);
    }

    #[test]
    fn planar_contact_matches_the_spatial_one_without_lateral_slip() {
        let (l2, l1) = (law(2, 0.5), law(1, 0.5));
        for vc in [[0.2, 0.0, -1e-3], [1e-6, 0.0, -2e-3], [0.0, 0.0, 1.0]] {
            let (e3, e2) = (eval(&l2, &vc), eval(&l1, &[vc[0], vc[2]]));
            assert_eq!(e3.mode, e2.mode);
            assert!(
                (e3.gamma[0] - e2.gamma[0]).abs() < 1e-12
                    && (e3.gamma[2] - e2.gamma[1]).abs() < 1e-12
            );
            assert!((e3.hessian[(2, 2)] - e2.hessian[(1, 1)]).abs() < 1e-9);
            assert!((e3.hessian[(0, 2)] - e2.hessian[(0, 1)]).abs() < 1e-9);
        }
    }

    #[test]
    fn regularisation_follows_the_recipe() {
        // compliant: R_n = 1/(δt·k·(δt+τ_d)); near-rigid: R_n = β²w/(4π²)
        let p = FrictionCone::new(0.0, 1e5, 6.3e-3, 0.5);
        let (l, rigid) = ConeLaw::new(&p, 2, 1.0, DT, 1e-7);
        assert!(!rigid);
        assert!((l.r_n() - 1.0 / (DT * 1e5 * 7.3e-3)).abs() < 1e-12);
        let p = FrictionCone {
            stiffness: f64::INFINITY,
            ..p
        };
        let (l, rigid) = ConeLaw::new(&p, 2, 2.0, DT, 1e-7);
        assert!(rigid);
        assert!((l.r_n() - 2.0 / (4.0 * std::f64::consts::PI.powi(2))).abs() < 1e-15);
    }
}
