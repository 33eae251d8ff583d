//! The reference solve: the same QP in Clarabel's conic form (an interior-point method; slow,
//! allocating and cold, but independent of the active-set code). Tests compare against it.
//!
//! Conic form: minimise ½xᵀPx + qᵀx subject to A·x + s = b, s ∈ K, with the rows
//! - A_eq·x + s = b_eq and the inequality rows with l = u, s ∈ ZeroCone;
//! - aᵢᵀx + s = uᵢ (finite uᵢ) and −aᵢᵀx + s = −lᵢ (finite lᵢ), s ∈ NonnegativeCone.
//!
//! Clarabel's stationarity P·x + q + Aᵀz = 0 maps to this module's signs as y_eq = z_eq and
//! y_in,i = z_upper,i − z_lower,i.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

use super::dense::all_finite;
use super::{DenseQp, QpReason, QpSolution, QpStatus};

/// Settings of [`solve_reference_with`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceSettings {
    /// Clarabel's `tol_gap_abs`, `tol_gap_rel` and `tol_feas`. Default 1e-12: at the saved
    /// instance's 1e-10, directions the cost barely weighs (the unregularised loop-closure
    /// forces λ_h of the OSC) are only resolved to ~1e-6 relative.
    pub tolerance: f64,
    /// Clarabel's `max_iter`. Default 200.
    pub max_iterations: u32,
    /// A bound with |value| ≥ this is infinite. Default 1e20.
    pub infinity: f64,
}

impl Default for ReferenceSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-12,
            max_iterations: 200,
            infinity: 1e20,
        }
    }
}

/// Solve `qp` with Clarabel at [`ReferenceSettings::default`].
pub fn solve_reference(qp: &DenseQp) -> QpSolution {
    solve_reference_with(qp, &ReferenceSettings::default())
}

/// Solve `qp` with Clarabel. The returned solution has Clarabel's iteration count, an empty
/// `active_set` and `equality_rank` 0 (an interior-point method reveals neither).
pub fn solve_reference_with(qp: &DenseQp, settings: &ReferenceSettings) -> QpSolution {
    let (n, m_eq, m_in) = qp.shape();
    let mut sol = QpSolution::new();
    sol.x = nalgebra::DVector::zeros(n);
    sol.y_eq = nalgebra::DVector::zeros(m_eq);
    sol.y_in = nalgebra::DVector::zeros(m_in);
    let (P, A_eq, A_in) = (qp.P(), qp.A_eq(), qp.A_in());
    let (l, u) = (qp.l(), qp.u());
    let finite = all_finite(P.as_slice())
        && all_finite(qp.q().as_slice())
        && all_finite(A_eq.as_slice())
        && all_finite(qp.b_eq().as_slice())
        && all_finite(A_in.as_slice())
        && l.iter().chain(u.iter()).all(|v| !v.is_nan());
    if !finite {
        sol.status = QpStatus::NumericalError;
        sol.reason = Some(QpReason::NonFiniteInput);
        return sol;
    }

    // row layout: zero-cone rows (A_eq, then fixed inequality rows), then u-rows, then l-rows
    let inf = settings.infinity;
    let fixed: Vec<usize> = (0..m_in)
        .filter(|&i| l[i] == u[i] && l[i].abs() < inf)
        .collect();
    let upper: Vec<usize> = (0..m_in).filter(|&i| u[i] < inf && l[i] != u[i]).collect();
    let lower: Vec<usize> = (0..m_in).filter(|&i| l[i] > -inf && l[i] != u[i]).collect();
    let n_zero = m_eq + fixed.len();
    let m = n_zero + upper.len() + lower.len();
    let mut b = Vec::with_capacity(m);
    b.extend(qp.b_eq().iter());
    b.extend(fixed.iter().map(|&i| l[i]));
    b.extend(upper.iter().map(|&i| u[i]));
    b.extend(lower.iter().map(|&i| -l[i]));

    // A and the upper triangle of (P + Pᵀ)/2 in compressed columns
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for j in 0..n {
        let rows = (0..m_eq)
            .map(|k| A_eq[(k, j)])
            .chain(fixed.iter().map(|&i| A_in[(i, j)]))
            .chain(upper.iter().map(|&i| A_in[(i, j)]))
            .chain(lower.iter().map(|&i| -A_in[(i, j)]));
        for (r, v) in rows.enumerate() {
            if v != 0.0 {
                rowval.push(r);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    let A = CscMatrix::new(m, n, colptr, rowval, nzval);
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for j in 0..n {
        for i in 0..=j {
            let v = 0.5 * (P[(i, j)] + P[(j, i)]);
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    let Pu = CscMatrix::new(n, n, colptr, rowval, nzval);
    let mut cones = Vec::new();
    if n_zero > 0 {
        cones.push(SupportedConeT::ZeroConeT(n_zero));
    }
    if m > n_zero {
        cones.push(SupportedConeT::NonnegativeConeT(m - n_zero));
    }
    let clarabel_settings = DefaultSettings {
        verbose: false,
        max_iter: settings.max_iterations,
        tol_gap_abs: settings.tolerance,
        tol_gap_rel: settings.tolerance,
        tol_feas: settings.tolerance,
        ..DefaultSettings::default()
    };
    let Ok(mut solver) =
        DefaultSolver::new(&Pu, qp.q().as_slice(), &A, &b, &cones, clarabel_settings)
    else {
        sol.status = QpStatus::NumericalError;
        return sol;
    };
    solver.solve();
    let s = &solver.solution;
    sol.status = match s.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => QpStatus::Solved,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            QpStatus::Infeasible
        }
        SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::MaxIterations,
        _ => QpStatus::NumericalError,
    };
    sol.iterations = s.iterations as usize;
    sol.x.as_mut_slice().copy_from_slice(&s.x);
    if sol.status == QpStatus::Solved {
        sol.y_eq.as_mut_slice().copy_from_slice(&s.z[..m_eq]);
        for (k, &i) in fixed.iter().enumerate() {
            sol.y_in[i] = s.z[m_eq + k];
        }
        for (k, &i) in upper.iter().enumerate() {
            sol.y_in[i] += s.z[n_zero + k];
        }
        for (k, &i) in lower.iter().enumerate() {
            sol.y_in[i] -= s.z[n_zero + upper.len() + k];
        }
        sol.objective = qp.objective(&sol.x);
        sol.primal_residual = qp.max_violation(&sol.x, inf);
    }
    sol
}
