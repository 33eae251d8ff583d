//! The constraint kinds of the SAP step and the interface their impulse laws share.
//!
//! Implements contact-sim.md §3.4 ("all constraint kinds share one interface"): given the
//! constraint velocity vc (local frame, k rows), a law returns the impulse γ, the cost ℓ(vc) and
//! its Hessian G = ∂²ℓ/∂vc² ⪰ 0, with ∂ℓ/∂vc = −γ. The kinds and their row order:
//!
//! | kind | rows (local frame) | file |
//! |---|---|---|
//! | [`FrictionCone`] (SAP cone, [SAP] §V–VII) | `[t₁, t₂, n]`, or `[t, n]` planar | `cone.rs` |
//! | [`HuntCrossley`] (lagged, [ICF]) | `[t₁, t₂, n]`, or `[t, n]` planar | `hunt_crossley.rs` |
//! | [`Holonomic`] (bilateral, e.g. a rod) | `[g]` | `holonomic.rs` |
//! | [`Limit`] (one-sided, e.g. a joint limit) | `[g]` | `holonomic.rs` |
//!
//! The normal row is always the *last* row of a contact; vₙ > 0 means separating.

use nalgebra::Matrix3;

use super::cone::ConeLaw;
use super::holonomic::ScalarLaw;
use super::hunt_crossley::HuntCrossleyLaw;
use super::SapError;

pub use super::cone::FrictionCone;
pub use super::holonomic::{Holonomic, Limit};
pub use super::hunt_crossley::HuntCrossley;

/// One constraint of a SAP step: its kind and physical parameters (its Jacobian rows are passed
/// separately to [`SapProblem::add_constraint`](super::SapProblem::add_constraint)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Constraint {
    /// SAP friction-cone point contact (contact-sim.md §3.4.1).
    FrictionCone(FrictionCone),
    /// Lagged Hunt–Crossley point contact (contact-sim.md §3.4.2).
    HuntCrossley(HuntCrossley),
    /// Bilateral holonomic constraint g(q) = 0, one row (contact-sim.md §3.4.3).
    Holonomic(Holonomic),
    /// One-sided constraint g(q) ≥ 0 with γ ≥ 0, one row (contact-sim.md §3.4.3).
    Limit(Limit),
}

impl From<FrictionCone> for Constraint {
    fn from(c: FrictionCone) -> Self {
        Self::FrictionCone(c)
    }
}
impl From<HuntCrossley> for Constraint {
    fn from(c: HuntCrossley) -> Self {
        Self::HuntCrossley(c)
    }
}
impl From<Holonomic> for Constraint {
    fn from(c: Holonomic) -> Self {
        Self::Holonomic(c)
    }
}
impl From<Limit> for Constraint {
    fn from(c: Limit) -> Self {
        Self::Limit(c)
    }
}

impl Constraint {
    /// A short name of the kind, for errors and logs.
    pub fn kind_name(&self) -> &'static str {
        match self {
            Self::FrictionCone(_) => "friction cone",
            Self::HuntCrossley(_) => "Hunt-Crossley contact",
            Self::Holonomic(_) => "holonomic",
            Self::Limit(_) => "limit",
        }
    }

    /// Whether `rows` Jacobian rows are valid for this kind (2 or 3 for contacts, 1 otherwise).
    pub fn accepts_rows(&self, rows: usize) -> bool {
        match self {
            Self::FrictionCone(_) | Self::HuntCrossley(_) => rows == 2 || rows == 3,
            Self::Holonomic(_) | Self::Limit(_) => rows == 1,
        }
    }

    /// Check every parameter's range; see each kind's field docs.
    pub fn validate(&self) -> Result<(), SapError> {
        match self {
            Self::FrictionCone(c) => c.validate(),
            Self::HuntCrossley(c) => c.validate(),
            Self::Holonomic(c) => c.validate(),
            Self::Limit(c) => c.validate(),
        }
    }
}

/// The region of its impulse law a constraint is in at the solution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ConstraintMode {
    /// No impulse: a separated contact, a limit that is not pushed against.
    Inactive,
    /// Contact inside the friction cone (SAP region I; for Hunt–Crossley: slip below the
    /// regularisation speed ε).
    Stiction,
    /// Contact on the boundary of the cone, friction opposing slip (SAP region II; for
    /// Hunt–Crossley: slip above ε, or no friction yet because the lagged n⁰ is zero).
    Sliding,
    /// Bilateral constraint, or a limit that is pushed against.
    Active,
    /// Degenerate constraint left out of the problem (all-zero Jacobian, so its Delassus
    /// estimate is zero): γ = 0.
    Ignored,
}

/// Shared checks for parameter ranges.
pub(crate) fn check(name: &'static str, value: f64, ok: bool) -> Result<(), SapError> {
    if ok {
        Ok(())
    } else {
        Err(SapError::InvalidParameter { name, value })
    }
}

/// Near-rigid floor factor β²/(4π²) ([SAP] §V; contact-sim.md §3.3).
pub(crate) fn near_rigid_factor(beta: f64) -> f64 {
    beta * beta / (4.0 * std::f64::consts::PI * std::f64::consts::PI)
}

/// A law evaluated at one constraint velocity vc, in the constraint's packed row order.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LawEval {
    /// Impulse γ (first k entries used) [N·s].
    pub gamma: [f64; 3],
    /// Hessian G = ∂²ℓ/∂vc² (top-left k×k block used) [N·s²/m].
    pub hessian: Matrix3<f64>,
    /// Cost ℓ(vc) [J].
    pub cost: f64,
    /// Region of the law.
    pub mode: ConstraintMode,
    /// True when G stays the same while `mode` does (stiction, inactive, bilateral, limit), so a
    /// factor of H may be reused (contact-sim.md §3.6).
    pub constant_hessian: bool,
}

impl LawEval {
    pub(crate) const ZERO: Self = Self {
        gamma: [0.0; 3],
        hessian: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        cost: 0.0,
        mode: ConstraintMode::Ignored,
        constant_hessian: true,
    };
}

/// A constraint prepared for one step: regularisation and bias computed, ready to evaluate.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Law {
    Cone(ConeLaw),
    HuntCrossley(HuntCrossleyLaw),
    Bilateral(ScalarLaw),
    Unilateral(ScalarLaw),
    Ignored,
}

impl Law {
    /// Evaluate γ, ℓ, G at the constraint velocity `vc` (k entries).
    #[inline]
    pub(crate) fn eval(&self, vc: &[f64], out: &mut LawEval) {
        match self {
            Self::Cone(l) => l.eval(vc, out),
            Self::HuntCrossley(l) => l.eval(vc, out),
            Self::Bilateral(l) => l.eval_bilateral(vc[0], out),
            Self::Unilateral(l) => l.eval_unilateral(vc[0], out),
            Self::Ignored => *out = LawEval::ZERO,
        }
    }
}

/// Write a full 3-D (t₁, t₂, n) impulse and Hessian into the packed row order of a contact with
/// `nt` tangent rows (nt = 1 drops t₂).
#[inline]
pub(crate) fn pack_contact(nt: usize, gamma: [f64; 3], G: &Matrix3<f64>, out: &mut LawEval) {
    if nt == 2 {
        out.gamma = gamma;
        out.hessian = *G;
    } else {
        out.gamma = [gamma[0], gamma[2], 0.0];
        let mut P = Matrix3::zeros();
        P[(0, 0)] = G[(0, 0)];
        P[(0, 1)] = G[(0, 2)];
        P[(1, 0)] = G[(2, 0)];
        P[(1, 1)] = G[(2, 2)];
        out.hessian = P;
    }
}

/// Read the tangential and normal velocity of a contact with `nt` tangent rows.
#[inline]
pub(crate) fn unpack_contact(nt: usize, vc: &[f64]) -> ([f64; 2], f64) {
    if nt == 2 {
        ([vc[0], vc[1]], vc[2])
    } else {
        ([vc[0], 0.0], vc[1])
    }
}
