//! The linear complementarity system (c3.md §1.1, Diss. eq. 5.6–5.9):
//!
//! ```text
//! x_{k+1} = A_k x_k + B_k u_k + D_k λ_k + d_k
//! 0 ≤ λ_k  ⊥  E_k x_k + F_k λ_k + H_k u_k + c_k ≥ 0
//! ```
//!
//! stored per knot (time-varying; a model linearised once is repeated N times), with the LCS
//! step dt (used only to time-shift warm starts). [`Lcs::simulate`] is the reference's
//! `LCS::Simulate`: the knot-0 LCP (F₀, E₀x + H₀u + c₀) solved with Lemke, then the dynamics.
//! [`Lcs::scaled`] is `scale_lcs` (c3.md §1.9).

use super::lemke::{lemke_regularized, LemkeError};
use super::C3Error;
use nalgebra::{DMatrix, DVector};

/// (rows, columns).
type Shape = (usize, usize);

/// The matrices of one knot. Shapes: A n×n, B n×k, D n×m, d n, E m×n, F m×m, H m×k, c m.
#[allow(non_snake_case)]
#[derive(Clone, Debug, PartialEq)]
pub struct LcsKnot {
    /// State matrix A.
    pub A: DMatrix<f64>,
    /// Input matrix B.
    pub B: DMatrix<f64>,
    /// Contact-force matrix D.
    pub D: DMatrix<f64>,
    /// Affine term d.
    pub d: DVector<f64>,
    /// Gap state matrix E.
    pub E: DMatrix<f64>,
    /// Gap force matrix F.
    pub F: DMatrix<f64>,
    /// Gap input matrix H.
    pub H: DMatrix<f64>,
    /// Gap offset c.
    pub c: DVector<f64>,
}

impl LcsKnot {
    /// Removes the complementarity pairs `pairs` from the dynamics: their λ no longer act on
    /// the state (D's columns zero) and each pair becomes 0 ≤ λ_j ⊥ λ_j ≥ 0, whose only
    /// solution is λ_j = 0 (E, H, c rows zero; F's row and column the unit vector e_j, which
    /// keeps F's symmetric part positive semidefinite). The dimensions stay the same.
    pub fn disable_pairs(&mut self, pairs: &[usize]) {
        for &j in pairs {
            self.D.column_mut(j).fill(0.0);
            self.E.row_mut(j).fill(0.0);
            self.H.row_mut(j).fill(0.0);
            self.F.row_mut(j).fill(0.0);
            self.F.column_mut(j).fill(0.0);
            self.F[(j, j)] = 1.0;
            self.c[j] = 0.0;
        }
    }

    /// (n, m, k) = (states, complementarity pairs, inputs), from A, D and B.
    pub fn dims(&self) -> (usize, usize, usize) {
        (self.A.nrows(), self.D.ncols(), self.B.ncols())
    }

    /// Checks that every matrix has the shape implied by A (n), D (m) and B (k).
    pub fn check(&self) -> Result<(), C3Error> {
        let (n, m, k) = self.dims();
        let shapes: [(&str, Shape, Shape); 8] = [
            ("A", self.A.shape(), (n, n)),
            ("B", self.B.shape(), (n, k)),
            ("D", self.D.shape(), (n, m)),
            ("d", self.d.shape(), (n, 1)),
            ("E", self.E.shape(), (m, n)),
            ("F", self.F.shape(), (m, m)),
            ("H", self.H.shape(), (m, k)),
            ("c", self.c.shape(), (m, 1)),
        ];
        for (what, got, expected) in shapes {
            if got != expected {
                return Err(C3Error::Shape {
                    what: what.to_string(),
                    expected,
                    got,
                });
            }
        }
        let finite = [&self.A, &self.B, &self.D, &self.E, &self.F, &self.H]
            .iter()
            .all(|m| m.iter().all(|x| x.is_finite()))
            && self.d.iter().chain(self.c.iter()).all(|x| x.is_finite());
        if !finite {
            return Err(C3Error::Setting("LCS matrices must be finite".into()));
        }
        Ok(())
    }

    /// The gap E x + F λ + H u + c.
    pub fn gap(&self, x: &DVector<f64>, lambda: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        &self.E * x + &self.F * lambda + &self.H * u + &self.c
    }

    /// The next state A x + B u + D λ + d.
    pub fn next(&self, x: &DVector<f64>, lambda: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        &self.A * x + &self.B * u + &self.D * lambda + &self.d
    }

    /// λ solving the LCP (F, E x + H u + c): Lemke, regularised if it fails
    /// ([`lemke_regularized`]).
    pub fn solve_lcp(
        &self,
        x: &DVector<f64>,
        u: &DVector<f64>,
    ) -> Result<DVector<f64>, LemkeError> {
        let q = &self.E * x + &self.H * u + &self.c;
        lemke_regularized(&self.F, &q).map(|(z, _)| z)
    }
}

/// A time-varying LCS over a horizon of N knots.
#[derive(Clone, Debug, PartialEq)]
pub struct Lcs {
    knots: Vec<LcsKnot>,
    dt: f64,
}

impl Lcs {
    /// An LCS from its knots (all of the same dimensions) and step dt > 0.
    pub fn new(knots: Vec<LcsKnot>, dt: f64) -> Result<Self, C3Error> {
        let Some(first) = knots.first() else {
            return Err(C3Error::Setting("an LCS needs at least one knot".into()));
        };
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(C3Error::Setting(format!("LCS dt must be > 0, got {dt}")));
        }
        let dims = first.dims();
        for (i, k) in knots.iter().enumerate() {
            k.check().map_err(|e| e.at_knot(i))?;
            if k.dims() != dims {
                return Err(C3Error::Setting(format!(
                    "knot {i} has dimensions {:?}, knot 0 has {dims:?} (n, m, k)",
                    k.dims()
                )));
            }
        }
        Ok(Self { knots, dt })
    }

    /// The same knot repeated `horizon` times.
    pub fn time_invariant(knot: LcsKnot, horizon: usize, dt: f64) -> Result<Self, C3Error> {
        Self::new(vec![knot; horizon.max(1)], dt)
    }

    /// Number of knots N.
    pub fn horizon(&self) -> usize {
        self.knots.len()
    }

    /// LCS step (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// (n, m, k).
    pub fn dims(&self) -> (usize, usize, usize) {
        self.knots[0].dims()
    }

    /// Knot i.
    pub fn knot(&self, i: usize) -> &LcsKnot {
        &self.knots[i]
    }

    /// All knots.
    pub fn knots(&self) -> &[LcsKnot] {
        &self.knots
    }

    /// One step of the LCS from (x, u) with the knot-0 matrices: λ from Lemke, then
    /// x⁺ = A x + B u + D λ + d. Returns (x⁺, λ).
    pub fn simulate(
        &self,
        x: &DVector<f64>,
        u: &DVector<f64>,
    ) -> Result<(DVector<f64>, DVector<f64>), LemkeError> {
        let k = &self.knots[0];
        let lambda = k.solve_lcp(x, u)?;
        Ok((k.next(x, &lambda, u), lambda))
    }

    /// `scale_lcs` (c3.md §1.9): s = ‖A₀‖_F / ‖D₀‖_F and, at every knot, D ← sD, E ← E/s,
    /// H ← H/s, c ← c/s (λ̃ = λ/s; the complementarity set is unchanged). Returns the scaled
    /// LCS and s (1 if ‖D₀‖ = 0).
    pub fn scaled(&self) -> (Lcs, f64) {
        let dn = self.knots[0].D.norm();
        if dn == 0.0 {
            return (self.clone(), 1.0);
        }
        let s = self.knots[0].A.norm() / dn;
        let knots = self
            .knots
            .iter()
            .map(|k| LcsKnot {
                D: &k.D * s,
                E: &k.E / s,
                H: &k.H / s,
                c: &k.c / s,
                ..k.clone()
            })
            .collect();
        (Lcs { knots, dt: self.dt }, s)
    }
}
