//! The data of one SAP step: dynamics matrix, free-motion velocity and the constraint list.
//!
//! Implements the problem of contact-sim.md §3.5: given A ≻ 0 (nv × nv), v* (nv), v⁰ (nv) and
//! constraints i with rows vcᵢ = Jᵢ·v (+ bᵢ), the solver minimises
//! ℓ(v) = ½‖v − v*‖²_A + Σᵢ ℓᵢ(Jᵢ·v). Each Jacobian is stored compactly, on the columns where
//! it is non-zero (a foot touches the base and its leg only; contact-sim.md §4), so products with
//! J and the JᵀGJ update cost O(rows × non-zero columns).
//!
//! A problem is built once with its sizes and refilled every step: [`SapProblem::reset`] then
//! [`SapProblem::add_constraint`] per constraint. Storage grows to the largest step seen and is
//! reused afterwards, so steady-state steps do not allocate.

use nalgebra::{DMatrix, DVector, Dim, Matrix, RawStorage};

use super::constraint::Constraint;
use super::dense;
use super::SapError;

/// Index of a constraint in its [`SapProblem`], in the order of `add_constraint` calls.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ConstraintId(pub(crate) usize);

impl ConstraintId {
    /// Position of the constraint in the problem (0-based).
    pub fn index(self) -> usize {
        self.0
    }
}

/// One constraint with the layout of its compact Jacobian.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Entry {
    pub constraint: Constraint,
    /// Number of rows k (1, 2 or 3).
    pub rows: usize,
    /// First row in the stacked constraint vector.
    pub row: usize,
    /// First index into `cols` of this constraint's non-zero columns.
    pub col_offset: usize,
    /// Number of non-zero columns.
    pub ncols: usize,
    /// First index into `values` (row-major k × ncols).
    pub value_offset: usize,
}

/// The data of one SAP time step (contact-sim.md §3.5).
#[derive(Clone, Debug)]
pub struct SapProblem {
    nv: usize,
    time_step: f64,
    A: DMatrix<f64>,
    v_star: DVector<f64>,
    v0: DVector<f64>,
    /// Cholesky factor of A (column-major lower triangle), valid when `factored`.
    A_factor: Vec<f64>,
    factored: bool,
    regularized: bool,
    pub(crate) entries: Vec<Entry>,
    pub(crate) cols: Vec<usize>,
    pub(crate) values: Vec<f64>,
    num_rows: usize,
}

impl SapProblem {
    /// An empty problem for `nv` generalized velocities, with δt = 1 ms, A = I, v* = v⁰ = 0.
    pub fn new(nv: usize) -> Self {
        Self::with_capacity(nv, 0)
    }

    /// Like [`SapProblem::new`], with room for `max_constraints` constraints of up to 3 rows and
    /// nv non-zero columns each, so the first steps do not allocate either.
    pub fn with_capacity(nv: usize, max_constraints: usize) -> Self {
        Self {
            nv,
            time_step: 1e-3,
            A: DMatrix::identity(nv, nv),
            v_star: DVector::zeros(nv),
            v0: DVector::zeros(nv),
            A_factor: Vec::new(),
            factored: false,
            regularized: false,
            entries: Vec::with_capacity(max_constraints),
            cols: Vec::with_capacity(max_constraints * nv),
            values: Vec::with_capacity(3 * max_constraints * nv),
            num_rows: 0,
        }
    }

    /// Start a new step: set δt, the dynamics matrix A = M + δt·D (+ δt²·K) (nv × nv, symmetric
    /// positive definite; only its lower triangle is read), the free-motion velocity v* (nv) and
    /// the start-of-step velocity v⁰ (nv; the warm start and the lagged Hunt–Crossley n⁰ use
    /// it), and remove all constraints.
    pub fn reset(
        &mut self,
        time_step: f64,
        A: &DMatrix<f64>,
        v_star: &DVector<f64>,
        v0: &DVector<f64>,
    ) -> Result<(), SapError> {
        let nv = self.nv;
        if !(time_step > 0.0 && time_step.is_finite()) {
            return Err(SapError::InvalidParameter {
                name: "time_step",
                value: time_step,
            });
        }
        dims("dynamics matrix rows", nv, A.nrows())?;
        dims("dynamics matrix columns", nv, A.ncols())?;
        dims("free-motion velocity", nv, v_star.len())?;
        dims("initial velocity", nv, v0.len())?;
        self.time_step = time_step;
        self.A.copy_from(A);
        self.v_star.copy_from(v_star);
        self.v0.copy_from(v0);
        self.factored = false;
        self.regularized = false;
        self.clear_constraints();
        Ok(())
    }

    /// Start a new step from the non-constraint impulse instead of v*: v* = v⁰ + A⁻¹·`impulse`
    /// with `impulse` = δt·k̃⁰ (nv) [N·s] (contact-sim.md §3.1). The problem factors A itself
    /// and the solver reuses that factor for the exact Delassus estimate, so this is the cheaper
    /// entry point when the caller has no factor of A of its own.
    ///
    /// If A is not numerically positive definite, a diagonal shift of 1e-12·max diag(A) (grown
    /// ×100 until the factorisation succeeds) is added for v* only, and
    /// [`SapProblem::dynamics_regularized`] reports it.
    pub fn reset_with_impulse(
        &mut self,
        time_step: f64,
        A: &DMatrix<f64>,
        v0: &DVector<f64>,
        impulse: &DVector<f64>,
    ) -> Result<(), SapError> {
        dims("generalized impulse", self.nv, impulse.len())?;
        self.reset(time_step, A, v0, v0)?;
        let nv = self.nv;
        self.A_factor.resize(nv * nv, 0.0);
        let max_diag = (0..nv)
            .map(|i| A[(i, i)].abs())
            .fold(f64::MIN_POSITIVE, f64::max);
        let mut shift = 0.0;
        for _ in 0..8 {
            copy_lower(A, &mut self.A_factor);
            for i in 0..nv {
                self.A_factor[i + i * nv] += shift;
            }
            if dense::factor_in_place(&mut self.A_factor, nv).is_ok() {
                self.factored = true;
                break;
            }
            self.regularized = true;
            shift = if shift == 0.0 {
                1e-12 * max_diag
            } else {
                100.0 * shift
            };
        }
        if self.factored {
            // v* = v⁰ + A⁻¹·impulse
            let mut dv = std::mem::take(&mut self.v_star);
            dv.copy_from(impulse);
            dense::solve_in_place(&self.A_factor, nv, dv.as_mut_slice());
            dv += &self.v0;
            self.v_star = dv;
        } else {
            // not even the shifted A factors (non-finite or grossly indefinite A): v* = v⁰
            self.regularized = true;
        }
        Ok(())
    }

    /// True when [`SapProblem::reset_with_impulse`] had to shift A's diagonal to factor it.
    pub fn dynamics_regularized(&self) -> bool {
        self.regularized
    }

    /// The Cholesky factor of A from [`SapProblem::reset_with_impulse`], if any.
    pub(crate) fn dynamics_factor(&self) -> Option<&[f64]> {
        if self.factored {
            Some(&self.A_factor)
        } else {
            None
        }
    }

    /// Remove all constraints, keeping A, v*, v⁰ and the storage.
    pub fn clear_constraints(&mut self) {
        self.entries.clear();
        self.cols.clear();
        self.values.clear();
        self.num_rows = 0;
    }

    /// Add a constraint with its Jacobian rows (k × nv, in the constraint's local frame and row
    /// order: `[t₁, t₂, n]` or `[t, n]` for contacts, one row for holonomic and limit
    /// constraints). Exact zeros are dropped from the stored Jacobian.
    ///
    /// Errors: wrong row or column count, or a parameter out of range (nothing is added).
    pub fn add_constraint<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(
        &mut self,
        constraint: impl Into<Constraint>,
        jacobian: &Matrix<f64, R, C, S>,
    ) -> Result<ConstraintId, SapError> {
        let constraint = constraint.into();
        let rows = jacobian.nrows();
        if !constraint.accepts_rows(rows) {
            return Err(SapError::InvalidRows {
                kind: constraint.kind_name(),
                rows,
            });
        }
        dims("Jacobian columns", self.nv, jacobian.ncols())?;
        constraint.validate()?;

        let col_offset = self.cols.len();
        let value_offset = self.values.len();
        for c in 0..self.nv {
            if (0..rows).any(|r| jacobian[(r, c)] != 0.0) {
                self.cols.push(c);
            }
        }
        let ncols = self.cols.len() - col_offset;
        for r in 0..rows {
            for a in 0..ncols {
                let c = self.cols[col_offset + a];
                self.values.push(jacobian[(r, c)]);
            }
        }
        let id = ConstraintId(self.entries.len());
        self.entries.push(Entry {
            constraint,
            rows,
            row: self.num_rows,
            col_offset,
            ncols,
            value_offset,
        });
        self.num_rows += rows;
        Ok(id)
    }

    /// Number of generalized velocities nv.
    pub fn num_velocities(&self) -> usize {
        self.nv
    }

    /// Time step δt \[s\].
    pub fn time_step(&self) -> f64 {
        self.time_step
    }

    /// Number of constraints.
    pub fn num_constraints(&self) -> usize {
        self.entries.len()
    }

    /// Total number of constraint rows m.
    pub fn num_rows(&self) -> usize {
        self.num_rows
    }

    /// The dynamics matrix A (nv × nv).
    pub fn dynamics_matrix(&self) -> &DMatrix<f64> {
        &self.A
    }

    /// The free-motion velocity v* (nv).
    pub fn free_motion_velocity(&self) -> &DVector<f64> {
        &self.v_star
    }

    /// The start-of-step velocity v⁰ (nv).
    pub fn initial_velocity(&self) -> &DVector<f64> {
        &self.v0
    }

    /// The constraint `id` and its parameters.
    pub fn constraint(&self, id: ConstraintId) -> Option<&Constraint> {
        self.entries.get(id.0).map(|e| &e.constraint)
    }

    /// True when A, v*, v⁰ and every Jacobian entry are finite.
    pub(crate) fn is_finite(&self) -> bool {
        let all = dense::all_finite;
        all(self.A.as_slice())
            && all(self.v_star.as_slice())
            && all(self.v0.as_slice())
            && all(&self.values)
    }
}

/// Copy the lower triangle of the column-major `A` into the column-major buffer `L`.
pub(crate) fn copy_lower(A: &DMatrix<f64>, L: &mut [f64]) {
    let n = A.nrows();
    let a = A.as_slice();
    for j in 0..n {
        L[j * n + j..(j + 1) * n].copy_from_slice(&a[j * n + j..(j + 1) * n]);
    }
}

fn dims(what: &'static str, expected: usize, found: usize) -> Result<(), SapError> {
    if expected == found {
        Ok(())
    } else {
        Err(SapError::DimensionMismatch {
            what,
            expected,
            found,
        })
    }
}
