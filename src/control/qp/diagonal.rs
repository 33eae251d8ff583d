//! QPs with a diagonal Hessian whose solve can be saved and resumed: the node problems of a
//! branch-and-bound (the exact MIQP projection of C3, Diss. 5.5.1, c3.md §2.3).
//!
//!   minimise ½ Σᵢ hᵢwᵢ² + gᵀw  subject to  loₖ ≤ cₖᵀw ≤ hiₖ  (k = 0..m),  hᵢ > 0,
//!
//! with C dense (m × n, row-major) and a row with loₖ = hiₖ an equality. Solved by the
//! Goldfarb–Idnani dual method of [`super::dual`] on the variables themselves (no equality
//! elimination): with H diagonal, J = H^(-1/2) needs no factorisation.
//!
//! A child node of a branch-and-bound only tightens bounds of rows that are inactive at its
//! parent's optimum, so the parent's optimum (its active set, multipliers and factors) is a
//! dual-feasible start for the child: [`DiagonalQp::save`] keeps it, [`DiagonalQp::restore`]
//! brings it back and [`DiagonalQp::resume`] continues GI's iteration from there, which
//! adds the child's new constraints instead of solving it from scratch. `resume` checks that
//! every active constraint still holds with equality under the current bounds and solves
//! from the unconstrained minimiser otherwise, so it is correct for any bound change.

use super::dual::{DualActiveSet, DualOutcome, ReducedQp};

/// The problem as the dual method's view of it, borrowing the data fields only (so the
/// solver state stays free to change).
macro_rules! reduced {
    ($p:expr) => {
        ReducedQp {
            nz: $p.n,
            H: &mut [],
            g: &$p.g,
            C: &$p.c,
            lo: &$p.lo,
            hi: &$p.hi,
            tol: &$p.tol,
            unit: &$p.unit,
        }
    };
}

/// How a [`DiagonalQp`] solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DiagonalStatus {
    /// Optimal: [`DiagonalQp::x`] is the minimiser.
    Solved,
    /// The rows cannot all be satisfied (GI step 2c), or a row's bounds cross.
    Infeasible,
    /// No answer: a Hessian entry is not positive and finite, the iteration limit was hit,
    /// or the factors broke down numerically.
    Failed,
}

/// A saved solver state of a [`DiagonalQp`] ([`DiagonalQp::save`], [`DiagonalQp::restore`]).
#[derive(Clone, Debug)]
pub struct DiagonalQpState {
    dual: DualActiveSet,
}

/// minimise ½ Σᵢ hᵢwᵢ² + gᵀw subject to loₖ ≤ cₖᵀw ≤ hiₖ (hᵢ > 0), solved by Goldfarb–Idnani
/// on w itself, with a solver state that can be saved and resumed after bounds change (the
/// node QPs of a branch-and-bound; the rules are in `src/control/qp/diagonal.rs`).
#[derive(Clone, Debug)]
pub struct DiagonalQp {
    n: usize,
    h: Vec<f64>,
    g: Vec<f64>,
    c: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    tol: Vec<f64>,
    /// Unit rows of C (see `ReducedQp::unit`), found again after [`Self::c_mut`].
    unit: Vec<usize>,
    unit_stale: bool,
    dual: DualActiveSet,
    /// Row tolerances and the iteration limit: the general solver's defaults.
    settings: super::QpSettings,
}

impl Default for DiagonalQp {
    fn default() -> Self {
        Self::new()
    }
}

impl DiagonalQp {
    /// An empty problem; [`Self::reset`] gives it its size and cost.
    pub fn new() -> Self {
        Self {
            n: 0,
            h: Vec::new(),
            g: Vec::new(),
            c: Vec::new(),
            lo: Vec::new(),
            hi: Vec::new(),
            tol: Vec::new(),
            unit: Vec::new(),
            unit_stale: true,
            dual: DualActiveSet::default(),
            settings: super::QpSettings::default(),
        }
    }

    /// A new problem: cost ½ Σ hᵢwᵢ² + gᵀw, `m` rows of C set to zero and free bounds.
    pub fn reset(&mut self, h: &[f64], g: &[f64], m: usize) {
        assert_eq!(h.len(), g.len(), "h and g differ in length");
        self.n = h.len();
        self.h.clear();
        self.h.extend_from_slice(h);
        self.g.clear();
        self.g.extend_from_slice(g);
        self.c.clear();
        self.c.resize(m * self.n, 0.0);
        self.lo.clear();
        self.lo.resize(m, f64::NEG_INFINITY);
        self.hi.clear();
        self.hi.resize(m, f64::INFINITY);
        self.tol.clear();
        self.tol.resize(
            m,
            self.settings
                .row_tolerance(f64::NEG_INFINITY, f64::INFINITY),
        );
        self.unit_stale = true;
    }

    /// C, row-major (m × n).
    pub fn c_mut(&mut self) -> &mut [f64] {
        self.unit_stale = true;
        &mut self.c
    }

    /// Bounds of row `k` (±∞ for a free side; `lo = hi` makes it an equality).
    pub fn set_bounds(&mut self, k: usize, lo: f64, hi: f64) {
        self.lo[k] = lo;
        self.hi[k] = hi;
        self.tol[k] = self.settings.row_tolerance(lo, hi);
    }

    /// Solves from the unconstrained minimiser.
    pub fn solve(&mut self) -> DiagonalStatus {
        if let Some(s) = self.crossed() {
            return s;
        }
        self.find_unit_rows();
        let qp = reduced!(self);
        if !self.dual.start_diagonal(&qp, &self.h) {
            return DiagonalStatus::Failed;
        }
        status(self.dual.iterate(&qp, self.settings.max_iterations))
    }

    /// Continues from the current state (e.g. a [`Self::restore`]d parent's optimum after
    /// [`Self::set_bounds`] tightened inactive rows); solves from scratch when the state does
    /// not hold for the current bounds.
    pub fn resume(&mut self) -> DiagonalStatus {
        if let Some(s) = self.crossed() {
            return s;
        }
        self.find_unit_rows();
        let qp = reduced!(self);
        if !self.dual.state_holds(&qp) {
            return self.solve();
        }
        self.dual.iterations = 0;
        match status(self.dual.iterate(&qp, self.settings.max_iterations)) {
            DiagonalStatus::Failed => self.solve(),
            s => s,
        }
    }

    /// The current solver state.
    pub fn save(&self) -> DiagonalQpState {
        DiagonalQpState {
            dual: self.dual.clone(),
        }
    }

    /// Brings back a state saved from this problem since its last [`Self::reset`] and
    /// [`Self::c_mut`] (the same h, g and C; the bounds may differ, [`Self::resume`] checks
    /// them). A state of another problem gives wrong results.
    pub fn restore(&mut self, state: &DiagonalQpState) {
        self.dual.clone_from(&state.dual);
    }

    /// The minimiser of the last solve that ended [`DiagonalStatus::Solved`].
    pub fn x(&self) -> &[f64] {
        &self.dual.w
    }

    /// Marks the rows of C that are unit vectors (once per change of C).
    fn find_unit_rows(&mut self) {
        if !self.unit_stale {
            return;
        }
        let n = self.n;
        self.unit.clear();
        self.unit.extend(self.c.chunks_exact(n.max(1)).map(|row| {
            let mut nonzero = row.iter().enumerate().filter(|(_, &v)| v != 0.0);
            match (nonzero.next(), nonzero.next()) {
                (Some((i, &1.0)), None) => i + 1,
                _ => 0,
            }
        }));
        if n == 0 {
            self.unit.clear();
        }
        self.unit_stale = false;
    }

    /// Infeasible if some row's bounds cross (or are NaN).
    fn crossed(&self) -> Option<DiagonalStatus> {
        let bad = self
            .lo
            .iter()
            .zip(&self.hi)
            .zip(&self.tol)
            .any(|((&l, &h), &t)| !(l <= h + t) || l == f64::INFINITY || h == f64::NEG_INFINITY);
        bad.then_some(DiagonalStatus::Infeasible)
    }
}

fn status(o: DualOutcome) -> DiagonalStatus {
    match o {
        DualOutcome::Solved => DiagonalStatus::Solved,
        DualOutcome::Infeasible(_) => DiagonalStatus::Infeasible,
        DualOutcome::MaxIterations | DualOutcome::NotPositiveDefinite | DualOutcome::Breakdown => {
            DiagonalStatus::Failed
        }
    }
}
