//! The dense QP data: owned, consistently sized matrices that are refilled every tick.

use nalgebra::{DMatrix, DMatrixViewMut, DVector, DVectorViewMut};

use super::QpError;

/// minimise ½xᵀPx + qᵀx subject to A_eq·x = b_eq and l ≤ A_in·x ≤ u.
///
/// Shapes: P (n × n, symmetric, both triangles read), q (n), A_eq (m_eq × n), b_eq (m_eq),
/// A_in (m_in × n), l and u (m_in). A bound may be ±∞ (or any |value| ≥
/// [`QpSettings::infinity`](super::QpSettings::infinity)); a row with l = u is an equality.
///
/// The shape is fixed between [`DenseQp::resize`] calls: the `*_mut` accessors hand out views,
/// which can be written but not resized, so the sizes always agree.
#[derive(Clone, Debug, PartialEq)]
pub struct DenseQp {
    P: DMatrix<f64>,
    q: DVector<f64>,
    A_eq: DMatrix<f64>,
    b_eq: DVector<f64>,
    A_in: DMatrix<f64>,
    l: DVector<f64>,
    u: DVector<f64>,
}

impl DenseQp {
    /// A problem of the given shape with P, q, A_eq, b_eq, A_in zero and l = −∞, u = +∞.
    pub fn new(n: usize, m_eq: usize, m_in: usize) -> Self {
        Self {
            P: DMatrix::zeros(n, n),
            q: DVector::zeros(n),
            A_eq: DMatrix::zeros(m_eq, n),
            b_eq: DVector::zeros(m_eq),
            A_in: DMatrix::zeros(m_in, n),
            l: DVector::from_element(m_in, f64::NEG_INFINITY),
            u: DVector::from_element(m_in, f64::INFINITY),
        }
    }

    /// A problem from its parts; errors when the shapes disagree.
    #[allow(clippy::too_many_arguments)]
    pub fn from_parts(
        P: DMatrix<f64>,
        q: DVector<f64>,
        A_eq: DMatrix<f64>,
        b_eq: DVector<f64>,
        A_in: DMatrix<f64>,
        l: DVector<f64>,
        u: DVector<f64>,
    ) -> Result<Self, QpError> {
        let n = q.len();
        let check = |what: &'static str, expected: usize, got: usize| {
            if expected == got {
                Ok(())
            } else {
                Err(QpError::Dimension {
                    what,
                    expected,
                    got,
                })
            }
        };
        check("P rows", n, P.nrows())?;
        check("P columns", n, P.ncols())?;
        check("A_eq columns", n, A_eq.ncols())?;
        check("b_eq length", A_eq.nrows(), b_eq.len())?;
        check("A_in columns", n, A_in.ncols())?;
        check("l length", A_in.nrows(), l.len())?;
        check("u length", A_in.nrows(), u.len())?;
        Ok(Self {
            P,
            q,
            A_eq,
            b_eq,
            A_in,
            l,
            u,
        })
    }

    /// A problem in the stacked form `l ≤ A·x ≤ u` whose rows `[0, n_eq)` are the equalities
    /// (the form of the saved OSC instance); those rows must have l = u (to 1e-12 relative),
    /// and b_eq = (l + u)/2 there.
    pub fn from_stacked(
        P: DMatrix<f64>,
        q: DVector<f64>,
        A: &DMatrix<f64>,
        l: &DVector<f64>,
        u: &DVector<f64>,
        n_eq: usize,
    ) -> Result<Self, QpError> {
        let m = A.nrows();
        if l.len() != m || u.len() != m {
            return Err(QpError::Dimension {
                what: "bounds length",
                expected: m,
                got: if l.len() == m { u.len() } else { l.len() },
            });
        }
        if n_eq > m {
            return Err(QpError::Dimension {
                what: "equality rows",
                expected: m,
                got: n_eq,
            });
        }
        for i in 0..n_eq {
            if !((l[i] - u[i]).abs() <= 1e-12 * l[i].abs().max(1.0)) {
                return Err(QpError::NotAnEquality {
                    row: i,
                    lower: l[i],
                    upper: u[i],
                });
            }
        }
        let A_eq = A.rows(0, n_eq).into_owned();
        let b_eq = DVector::from_fn(n_eq, |i, _| 0.5 * (l[i] + u[i]));
        let A_in = A.rows(n_eq, m - n_eq).into_owned();
        let l_in = l.rows(n_eq, m - n_eq).into_owned();
        let u_in = u.rows(n_eq, m - n_eq).into_owned();
        Self::from_parts(P, q, A_eq, b_eq, A_in, l_in, u_in)
    }

    /// Change the shape (e.g. when the contact set changes). The data are reset as in
    /// [`DenseQp::new`]; storage is reallocated only when a matrix grows.
    pub fn resize(&mut self, n: usize, m_eq: usize, m_in: usize) {
        if (n, m_eq, m_in) == self.shape() {
            return;
        }
        self.P.resize_mut(n, n, 0.0);
        self.q.resize_vertically_mut(n, 0.0);
        self.A_eq.resize_mut(m_eq, n, 0.0);
        self.b_eq.resize_vertically_mut(m_eq, 0.0);
        self.A_in.resize_mut(m_in, n, 0.0);
        self.l.resize_vertically_mut(m_in, 0.0);
        self.u.resize_vertically_mut(m_in, 0.0);
        self.P.fill(0.0);
        self.q.fill(0.0);
        self.A_eq.fill(0.0);
        self.b_eq.fill(0.0);
        self.A_in.fill(0.0);
        self.l.fill(f64::NEG_INFINITY);
        self.u.fill(f64::INFINITY);
    }

    /// Exchanges the problem's storage with the given buffers, without copying: a caller that
    /// assembles a QP into its own buffers every tick lends them to the solver this way and
    /// takes them back after the solve (`OscQpSolver`). The shapes are whatever the buffers
    /// have; they must agree with each other before the problem is solved.
    #[allow(clippy::too_many_arguments)]
    pub fn swap_storage(
        &mut self,
        P: &mut DMatrix<f64>,
        q: &mut DVector<f64>,
        A_eq: &mut DMatrix<f64>,
        b_eq: &mut DVector<f64>,
        A_in: &mut DMatrix<f64>,
        l: &mut DVector<f64>,
        u: &mut DVector<f64>,
    ) {
        std::mem::swap(&mut self.P, P);
        std::mem::swap(&mut self.q, q);
        std::mem::swap(&mut self.A_eq, A_eq);
        std::mem::swap(&mut self.b_eq, b_eq);
        std::mem::swap(&mut self.A_in, A_in);
        std::mem::swap(&mut self.l, l);
        std::mem::swap(&mut self.u, u);
    }

    /// (n, m_eq, m_in).
    pub fn shape(&self) -> (usize, usize, usize) {
        (self.q.len(), self.b_eq.len(), self.l.len())
    }

    /// Number of variables n.
    pub fn n(&self) -> usize {
        self.q.len()
    }

    /// Number of equality rows m_eq.
    pub fn m_eq(&self) -> usize {
        self.b_eq.len()
    }

    /// Number of inequality rows m_in.
    pub fn m_in(&self) -> usize {
        self.l.len()
    }

    /// Hessian P (n × n).
    pub fn P(&self) -> &DMatrix<f64> {
        &self.P
    }
    /// Linear cost q (n).
    pub fn q(&self) -> &DVector<f64> {
        &self.q
    }
    /// Equality matrix A_eq (m_eq × n).
    pub fn A_eq(&self) -> &DMatrix<f64> {
        &self.A_eq
    }
    /// Equality right-hand side b_eq (m_eq).
    pub fn b_eq(&self) -> &DVector<f64> {
        &self.b_eq
    }
    /// Inequality matrix A_in (m_in × n).
    pub fn A_in(&self) -> &DMatrix<f64> {
        &self.A_in
    }
    /// Lower bounds l (m_in).
    pub fn l(&self) -> &DVector<f64> {
        &self.l
    }
    /// Upper bounds u (m_in).
    pub fn u(&self) -> &DVector<f64> {
        &self.u
    }

    /// Writable view of P.
    pub fn P_mut(&mut self) -> DMatrixViewMut<'_, f64> {
        self.P.as_view_mut()
    }
    /// Writable view of q.
    pub fn q_mut(&mut self) -> DVectorViewMut<'_, f64> {
        self.q.as_view_mut()
    }
    /// Writable view of A_eq.
    pub fn A_eq_mut(&mut self) -> DMatrixViewMut<'_, f64> {
        self.A_eq.as_view_mut()
    }
    /// Writable view of b_eq.
    pub fn b_eq_mut(&mut self) -> DVectorViewMut<'_, f64> {
        self.b_eq.as_view_mut()
    }
    /// Writable view of A_in.
    pub fn A_in_mut(&mut self) -> DMatrixViewMut<'_, f64> {
        self.A_in.as_view_mut()
    }
    /// Writable view of l.
    pub fn l_mut(&mut self) -> DVectorViewMut<'_, f64> {
        self.l.as_view_mut()
    }
    /// Writable view of u.
    pub fn u_mut(&mut self) -> DVectorViewMut<'_, f64> {
        self.u.as_view_mut()
    }

    /// ½xᵀPx + qᵀx.
    pub fn objective(&self, x: &DVector<f64>) -> f64 {
        0.5 * x.dot(&(&self.P * x)) + self.q.dot(x)
    }

    /// Largest violation of x over all rows: |A_eq·x − b_eq| and the amounts by which A_in·x
    /// leaves [l, u] (bounds with |value| ≥ `infinity` ignored).
    pub fn max_violation(&self, x: &DVector<f64>, infinity: f64) -> f64 {
        let mut worst: f64 = 0.0;
        let r = &self.A_eq * x - &self.b_eq;
        for v in r.iter() {
            worst = worst.max(v.abs());
        }
        let a = &self.A_in * x;
        for i in 0..a.len() {
            if self.l[i] > -infinity {
                worst = worst.max(self.l[i] - a[i]);
            }
            if self.u[i] < infinity {
                worst = worst.max(a[i] - self.u[i]);
            }
        }
        worst
    }

    /// ‖P·x + q + A_eqᵀ·y_eq + A_inᵀ·y_in‖_∞, the stationarity residual of a primal-dual pair.
    pub fn dual_residual(&self, x: &DVector<f64>, y_eq: &DVector<f64>, y_in: &DVector<f64>) -> f64 {
        let r = &self.P * x + &self.q + self.A_eq.tr_mul(y_eq) + self.A_in.tr_mul(y_in);
        r.amax()
    }
}
