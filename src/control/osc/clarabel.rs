//! The OSC QP solved with clarabel (interior point, no warm start): the reference solver.
//!
//! `l ≤ A_in x ≤ u` becomes `A_in x + s = u`, `-A_in x + s = -l` with `s ≥ 0` for the finite
//! sides; `A_eq x = b_eq` a zero cone. Slow (~400 µs for Cassie's 42 variables on this machine,
//! perf-anchors.md) but robust.

use super::qp::QpData;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};

fn csc(m: &DMatrix<f64>, upper_only: bool) -> CscMatrix<f64> {
    let (mut colptr, mut rowval, mut nzval) = (vec![0usize], Vec::new(), Vec::new());
    for c in 0..m.ncols() {
        for r in 0..m.nrows() {
            if upper_only && r > c {
                break;
            }
            let x = m[(r, c)];
            if x != 0.0 {
                rowval.push(r);
                nzval.push(x);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(m.nrows(), m.ncols(), colptr, rowval, nzval)
}

/// Solves `qp`; returns the primal solution or the solver's status as text.
pub fn solve(qp: &QpData) -> Result<DVector<f64>, String> {
    let n = qp.p.nrows();
    let m_eq = qp.a_eq.nrows();
    let rows_u: Vec<usize> = (0..qp.a_in.nrows())
        .filter(|&i| qp.u_in[i].is_finite())
        .collect();
    let rows_l: Vec<usize> = (0..qp.a_in.nrows())
        .filter(|&i| qp.l_in[i].is_finite())
        .collect();
    let m = m_eq + rows_u.len() + rows_l.len();
    let mut a = DMatrix::zeros(m, n);
    let mut b = vec![0.0; m];
    a.rows_mut(0, m_eq).copy_from(&qp.a_eq);
    b[..m_eq].copy_from_slice(qp.b_eq.as_slice());
    for (k, &i) in rows_u.iter().enumerate() {
        a.set_row(m_eq + k, &qp.a_in.row(i));
        b[m_eq + k] = qp.u_in[i];
    }
    let off = m_eq + rows_u.len();
    for (k, &i) in rows_l.iter().enumerate() {
        a.set_row(off + k, &(-qp.a_in.row(i)));
        b[off + k] = -qp.l_in[i];
    }
    let cones = [
        SupportedConeT::ZeroConeT(m_eq),
        SupportedConeT::NonnegativeConeT(rows_u.len() + rows_l.len()),
    ];
    let settings = DefaultSettings {
        verbose: false,
        ..DefaultSettings::default()
    };
    let p = csc(&qp.p, true);
    let mut solver = DefaultSolver::new(&p, qp.q.as_slice(), &csc(&a, false), &b, &cones, settings)
        .map_err(|e| e.to_string())?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            Ok(DVector::from_column_slice(&solver.solution.x))
        }
        s => Err(format!("{s:?}")),
    }
}
