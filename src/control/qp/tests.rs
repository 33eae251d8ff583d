//! Solver tests on small QPs: random problems (redundant equalities, fixed rows, bound rows,
//! degenerate active sets) against Clarabel, warm-started sequences, every infeasible and
//! numerical status, settings and shape handling.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;

const INF: f64 = 1e20;

fn rel(a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    (a - b).amax() / b.amax().max(1.0)
}

/// Check `s` against Clarabel on `qp`: objective and x to 1e-6 relative, feasibility, KKT
/// stationarity, multiplier signs and complementarity. Returns (objective, x) errors.
fn check_against_reference(qp: &DenseQp, s: &QpSolution, what: &str) -> (f64, f64) {
    let r = solve_reference(qp);
    assert_eq!(r.status, QpStatus::Solved, "{what}: reference");
    assert_eq!(s.status, QpStatus::Solved, "{what}: {:?}", s.reason);
    let e_obj = (s.objective - r.objective).abs() / r.objective.abs().max(1.0);
    let e_x = rel(&s.x, &r.x);
    assert!(
        e_obj < 1e-6 && e_x < 1e-6,
        "{what}: objective {e_obj:.1e}, x {e_x:.1e}"
    );
    let violation = qp.max_violation(&s.x, INF);
    assert!(violation < 1e-8, "{what}: violation {violation:.1e}");
    assert!((s.primal_residual - violation).abs() < 1e-12);
    let dual = qp.dual_residual(&s.x, &s.y_eq, &s.y_in);
    assert!(dual < 1e-8, "{what}: dual residual {dual:.1e}");
    let a = qp.A_in() * &s.x;
    for i in 0..qp.m_in() {
        let y = s.y_in[i];
        let (l, u) = (qp.l()[i], qp.u()[i]);
        if l == u {
            continue;
        }
        // y > 0 only at the upper bound, y < 0 only at the lower bound
        if y > 1e-9 {
            assert!((a[i] - u).abs() < 1e-7, "{what}: row {i} y {y} not at u");
        }
        if y < -1e-9 {
            assert!((a[i] - l).abs() < 1e-7, "{what}: row {i} y {y} not at l");
        }
    }
    (e_obj, e_x)
}

/// A random feasible QP: n variables, P positive definite on null(A_eq) (sometimes singular
/// overall), m_eq equalities of which `redundant` are combinations of the others, and m_in
/// inequality rows of every kind (two-sided, one-sided, single-variable bounds, l = u, free),
/// with a linear cost that pushes against them.
fn random_qp(
    rng: &mut ChaCha8Rng,
    n: usize,
    m_eq: usize,
    redundant: usize,
    m_in: usize,
) -> DenseQp {
    let x0 = DVector::from_fn(n, |_, _| rng.random_range(-1.0..1.0));
    let B = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
    let mut P = &B * B.transpose() * 0.5 + DMatrix::identity(n, n) * 1e-2;
    let mut A_eq = DMatrix::from_fn(m_eq, n, |_, _| rng.random_range(-1.0..1.0));
    for k in 0..redundant.min(m_eq.saturating_sub(1)) {
        // row m_eq-1-k = a combination of the first rows
        let i = m_eq - 1 - k;
        let c = rng.random_range(-2.0..2.0);
        let row = A_eq.row(0) * c + A_eq.row(1 % m_eq) * 0.5;
        A_eq.set_row(i, &row);
    }
    if m_eq > 0 && rng.random_bool(0.5) {
        // leave variable 0 unregularised: its row/column of P zero, x₀ fixed by an equality
        P.row_mut(0).fill(0.0);
        P.column_mut(0).fill(0.0);
        A_eq.row_mut(0).fill(0.0);
        A_eq[(0, 0)] = 1.0;
    }
    let b_eq = &A_eq * &x0;
    let mut A_in = DMatrix::from_fn(m_in, n, |_, _| rng.random_range(-1.0..1.0));
    let mut l = DVector::zeros(m_in);
    let mut u = DVector::zeros(m_in);
    for i in 0..m_in {
        match i % 6 {
            3 => {
                // single-variable bound
                A_in.row_mut(i).fill(0.0);
                A_in[(i, rng.random_range(0..n))] = rng.random_range(0.5..2.0);
            }
            5 if i % 12 == 5 => {
                // a duplicate of the previous row (degenerate active sets)
                let prev = A_in.row(i - 1).into_owned();
                A_in.set_row(i, &prev);
            }
            _ => {}
        }
        let a = (A_in.row(i) * &x0)[0];
        l[i] = a - rng.random_range(0.0..0.5);
        u[i] = a + rng.random_range(0.0..0.5);
        match i % 5 {
            1 => l[i] = f64::NEG_INFINITY,
            2 => u[i] = 1e30,
            4 if i % 10 == 4 => {
                l[i] = a;
                u[i] = a;
            }
            _ => {}
        }
    }
    if m_in > 7 {
        l[7] = f64::NEG_INFINITY;
        u[7] = f64::INFINITY;
    }
    let q = DVector::from_fn(n, |_, _| rng.random_range(-3.0..3.0));
    DenseQp::from_parts(P, q, A_eq, b_eq, A_in, l, u).unwrap()
}

#[test]
fn random_problems_match_clarabel() {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let mut solver = QpSolver::new(QpSettings::default()).unwrap();
    let (mut worst_obj, mut worst_x, mut active) = (0.0f64, 0.0f64, 0);
    for case in 0..1000 {
        let n = if case % 10 == 0 {
            rng.random_range(20..48)
        } else {
            rng.random_range(2..14)
        };
        let m_eq = rng.random_range(0..n);
        let redundant = if m_eq >= 3 { rng.random_range(0..3) } else { 0 };
        let m_in = rng.random_range(0..n + 6);
        let qp = random_qp(&mut rng, n, m_eq, redundant, m_in);
        if case % 2 == 0 {
            solver.clear_warm_start();
        }
        let s = solver.solve(&qp).clone();
        active += s.active_set.len();
        let what =
            format!("case {case} (n {n}, m_eq {m_eq} with {redundant} redundant, m_in {m_in})");
        let (e_obj, e_x) = check_against_reference(&qp, &s, &what);
        worst_obj = worst_obj.max(e_obj);
        worst_x = worst_x.max(e_x);
        assert!(s.equality_rank <= n.min(m_eq + m_in));
    }
    assert!(
        active > 1000,
        "the cases must exercise the active set ({active})"
    );
    eprintln!(
        "random QPs: 1000 solved, {active} active rows in all; max error vs clarabel: objective \
         {worst_obj:.1e}, x {worst_x:.1e}"
    );
}

#[test]
fn warm_started_sequence_matches_cold_solves() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let base = random_qp(&mut rng, 12, 5, 1, 14);
    let mut warm = QpSolver::new(QpSettings::default()).unwrap();
    let mut cold = QpSolver::new(QpSettings {
        warm_start: false,
        ..QpSettings::default()
    })
    .unwrap();
    let (mut it_warm, mut it_cold) = (0, 0);
    let mut qp = base.clone();
    for k in 0..100 {
        let t = k as f64 * 0.05;
        for i in 0..12 {
            qp.q_mut()[i] = base.q()[i] + 1.5 * (t + i as f64).sin();
        }
        let w = warm.solve(&qp).clone();
        let c = cold.solve(&qp).clone();
        assert_eq!(w.status, QpStatus::Solved);
        assert!(rel(&w.x, &c.x) < 1e-9, "step {k}");
        assert_eq!(w.active_set.len(), c.active_set.len());
        if k % 10 == 0 {
            check_against_reference(&qp, &w, &format!("step {k}"));
        }
        it_warm += w.iterations;
        it_cold += c.iterations;
    }
    assert!(it_warm < it_cold, "warm {it_warm} vs cold {it_cold}");
}

#[test]
fn a_wrong_warm_start_is_repaired() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let qp = random_qp(&mut rng, 10, 3, 0, 12);
    let mut solver = QpSolver::new(QpSettings::default()).unwrap();
    let good = solver.solve(&qp).clone();
    // every row at its upper bound, plus rows that do not exist and infinite sides
    let mut guess: Vec<ActiveConstraint> = (0..12)
        .map(|row| ActiveConstraint {
            row,
            bound: Bound::Upper,
        })
        .collect();
    guess.push(ActiveConstraint {
        row: 40,
        bound: Bound::Lower,
    });
    solver.set_warm_start(&guess);
    let s = solver.solve(&qp).clone();
    assert_eq!(s.status, QpStatus::Solved);
    assert!(rel(&s.x, &good.x) < 1e-9);
    assert!(s.warm_start_kept <= good.active_set.len().max(s.active_set.len()));
    check_against_reference(&qp, &s, "repaired warm start");
}

#[test]
fn shape_changes_keep_working_with_a_stale_warm_start() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let mut solver = QpSolver::new(QpSettings::default()).unwrap();
    for (n, m_eq, m_in) in [(10, 4, 12), (6, 2, 4), (14, 6, 15), (10, 4, 12)] {
        let qp = random_qp(&mut rng, n, m_eq, 0, m_in);
        let s = solver.solve(&qp).clone();
        check_against_reference(&qp, &s, &format!("shape {n}/{m_eq}/{m_in}"));
    }
    let mut qp = DenseQp::new(3, 1, 2);
    assert_eq!(qp.shape(), (3, 1, 2));
    qp.resize(5, 0, 1);
    assert_eq!(qp.shape(), (5, 0, 1));
    assert_eq!(qp.u()[0], f64::INFINITY);
}

#[test]
fn inconsistent_equalities_are_infeasible() {
    // x₀ + x₁ = 1 twice over, the second copy with b = 1.001
    let mut qp = DenseQp::new(3, 2, 0);
    qp.P_mut().fill_with_identity();
    qp.A_eq_mut().row_mut(0).copy_from_slice(&[1.0, 1.0, 0.0]);
    qp.A_eq_mut().row_mut(1).copy_from_slice(&[1.0, 1.0, 0.0]);
    qp.b_eq_mut().copy_from_slice(&[1.0, 1.001]);
    let mut solver = QpSolver::new(QpSettings::default()).unwrap();
    let s = solver.solve(&qp).clone();
    assert_eq!(s.status, QpStatus::Infeasible);
    assert!(matches!(
        s.reason,
        Some(QpReason::InconsistentEqualities { .. })
    ));
    assert_eq!(s.equality_rank, 1);
    assert_eq!(solve_reference(&qp).status, QpStatus::Infeasible);
    // consistent copies (scaled by 2) are just redundant
    qp.A_eq_mut().row_mut(1).copy_from_slice(&[2.0, 2.0, 0.0]);
    qp.b_eq_mut()[1] = 2.0;
    let s = solver.solve(&qp).clone();
    check_against_reference(&qp, &s, "redundant");
    assert!((s.x[0] - 0.5).abs() < 1e-12 && (s.x[1] - 0.5).abs() < 1e-12);
    // a zero row with b ≠ 0
    qp.A_eq_mut().row_mut(1).fill(0.0);
    let s = solver.solve(&qp);
    assert_eq!(s.status, QpStatus::Infeasible);
    assert_eq!(s.reason, Some(QpReason::InconsistentEqualities { row: 1 }));
}

#[test]
fn infeasible_inequalities_and_crossed_bounds_are_reported() {
    let mut solver = QpSolver::new(QpSettings::default()).unwrap();
    // x₀ + x₁ = 5 with x₀ ≤ 1 and x₁ ≤ 1
    let mut qp = DenseQp::new(2, 1, 2);
    qp.P_mut().fill_with_identity();
    qp.A_eq_mut().fill(1.0);
    qp.b_eq_mut()[0] = 5.0;
    qp.A_in_mut()[(0, 0)] = 1.0;
    qp.A_in_mut()[(1, 1)] = 1.0;
    qp.u_mut().fill(1.0);
    let s = solver.solve(&qp).clone();
    assert_eq!(s.status, QpStatus::Infeasible);
    assert!(matches!(
        s.reason,
        Some(QpReason::InfeasibleInequality { .. })
    ));
    assert!(s.x.iter().all(|v| v.is_finite()));
    assert_eq!(solve_reference(&qp).status, QpStatus::Infeasible);
    // x₀ ≥ 1 and x₀ ≤ 0 as two rows, no equalities
    let mut qp = DenseQp::new(2, 0, 2);
    qp.P_mut().fill_with_identity();
    qp.A_in_mut()[(0, 0)] = 1.0;
    qp.A_in_mut()[(1, 0)] = 1.0;
    qp.l_mut()[0] = 1.0;
    qp.u_mut()[1] = 0.0;
    assert_eq!(solver.solve(&qp).status, QpStatus::Infeasible);
    assert_eq!(solve_reference(&qp).status, QpStatus::Infeasible);
    // fully determined by the equalities (no null space) and violating a bound
    let mut qp = DenseQp::new(2, 2, 1);
    qp.P_mut().fill_with_identity();
    qp.A_eq_mut().fill_with_identity();
    qp.b_eq_mut().copy_from_slice(&[2.0, 0.0]);
    qp.A_in_mut()[(0, 0)] = 1.0;
    qp.u_mut()[0] = 1.0;
    let s = solver.solve(&qp);
    assert_eq!(s.status, QpStatus::Infeasible);
    assert_eq!(s.reason, Some(QpReason::InfeasibleInequality { row: 0 }));
    // ... and solved when the bound allows it
    qp.u_mut()[0] = 3.0;
    let s = solver.solve(&qp).clone();
    check_against_reference(&qp, &s, "no null space");
    // crossed bounds, l = +∞, u = −∞
    let mut qp = DenseQp::new(2, 0, 1);
    qp.P_mut().fill_with_identity();
    qp.A_in_mut()[(0, 1)] = 1.0;
    for (l, u) in [(1.0, 0.0), (f64::INFINITY, f64::INFINITY), (0.0, -1e30)] {
        qp.l_mut()[0] = l;
        qp.u_mut()[0] = u;
        let s = solver.solve(&qp);
        assert_eq!(s.status, QpStatus::Infeasible);
        assert_eq!(s.reason, Some(QpReason::CrossedBounds { row: 0 }));
    }
}

#[test]
fn non_finite_input_is_a_numerical_error() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let base = random_qp(&mut rng, 6, 2, 0, 5);
    let mut solver = QpSolver::new(QpSettings::default()).unwrap();
    let first = solver.solve(&base).clone();
    assert!(!first.active_set.is_empty());
    for case in 0..7 {
        let mut qp = base.clone();
        match case {
            0 => qp.P_mut()[(1, 2)] = f64::NAN,
            1 => qp.q_mut()[3] = f64::INFINITY,
            2 => qp.A_eq_mut()[(1, 4)] = f64::NAN,
            3 => qp.b_eq_mut()[0] = f64::NEG_INFINITY,
            4 => qp.A_in_mut()[(2, 0)] = f64::INFINITY,
            5 => qp.l_mut()[1] = f64::NAN,
            _ => qp.u_mut()[4] = f64::NAN,
        }
        let s = solver.solve(&qp);
        assert_eq!(s.status, QpStatus::NumericalError, "case {case}");
        assert_eq!(s.reason, Some(QpReason::NonFiniteInput));
        assert!(s
            .x
            .iter()
            .chain(s.y_eq.iter())
            .chain(s.y_in.iter())
            .all(|v| *v == 0.0));
        assert_eq!(solve_reference(&qp).status, QpStatus::NumericalError);
    }
    // the failed solves kept the last good warm start: the next solve needs no change
    let again = solver.solve(&base).clone();
    assert_eq!(again.iterations, 0);
    assert_eq!(again.warm_start_kept, first.active_set.len());
    assert!(rel(&again.x, &first.x) < 1e-12);
    // infinite bounds are not an error
    let mut qp = base.clone();
    qp.l_mut().fill(f64::NEG_INFINITY);
    qp.u_mut()[0] = f64::INFINITY;
    let s = solver.solve(&qp).clone();
    check_against_reference(&qp, &s, "infinite bounds");
}

#[test]
fn a_singular_reduced_hessian_is_a_numerical_error() {
    // P = diag(1, 0): x₁ is free and unweighted
    let mut qp = DenseQp::new(2, 0, 0);
    qp.P_mut()[(0, 0)] = 1.0;
    let mut solver = QpSolver::new(QpSettings::default()).unwrap();
    let s = solver.solve(&qp);
    assert_eq!(s.status, QpStatus::NumericalError);
    assert_eq!(s.reason, Some(QpReason::NotPositiveDefinite));
    // fixing x₁ by an equality makes it positive definite on the null space
    let mut qp = DenseQp::new(2, 1, 0);
    qp.P_mut()[(0, 0)] = 1.0;
    qp.q_mut()[0] = -1.0;
    qp.A_eq_mut()[(0, 1)] = 1.0;
    qp.b_eq_mut()[0] = 0.25;
    let s = solver.solve(&qp).clone();
    assert_eq!(s.status, QpStatus::Solved);
    assert!((s.x[0] - 1.0).abs() < 1e-14 && (s.x[1] - 0.25).abs() < 1e-14);
}

#[test]
fn iteration_limit_is_a_status() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut qp = random_qp(&mut rng, 8, 0, 0, 10);
    qp.q_mut().scale_mut(10.0); // push against many constraints
    let mut solver = QpSolver::new(QpSettings::default()).unwrap();
    let full = solver.solve(&qp).clone();
    assert_eq!(full.status, QpStatus::Solved);
    assert!(full.iterations >= 2, "{}", full.iterations);
    let mut limited = QpSolver::new(QpSettings {
        max_iterations: 1,
        warm_start: false,
        ..QpSettings::default()
    })
    .unwrap();
    let s = limited.solve(&qp);
    assert_eq!(s.status, QpStatus::MaxIterations);
    assert_eq!(s.iterations, 1);
    assert!(s.x.iter().all(|v| v.is_finite()));
}

#[test]
fn fixed_rows_and_bounds_in_the_inequalities() {
    // minimise ½‖x‖² − 2x₀ − x₁ s.t. x₀ − x₂ = 0.3 given as l = u, 0 ≤ x₀ ≤ 0.5, x₁ ≤ 0.2
    let mut qp = DenseQp::new(3, 0, 3);
    qp.P_mut().fill_with_identity();
    qp.q_mut().copy_from_slice(&[-2.0, -1.0, 0.0]);
    qp.A_in_mut().row_mut(0).copy_from_slice(&[1.0, 0.0, -1.0]);
    qp.l_mut()[0] = 0.3;
    qp.u_mut()[0] = 0.3;
    qp.A_in_mut()[(1, 0)] = 1.0;
    qp.l_mut()[1] = 0.0;
    qp.u_mut()[1] = 0.5;
    qp.A_in_mut()[(2, 1)] = 1.0;
    qp.u_mut()[2] = 0.2;
    let mut solver = QpSolver::new(QpSettings::default()).unwrap();
    let s = solver.solve(&qp).clone();
    check_against_reference(&qp, &s, "fixed rows");
    assert!((s.x[0] - 0.5).abs() < 1e-12 && (s.x[1] - 0.2).abs() < 1e-12);
    assert!((s.x[2] - 0.2).abs() < 1e-12);
    assert_eq!(s.equality_rank, 1);
    assert_eq!(s.active_set.len(), 2);
    assert!(s.y_in[1] > 0.0 && s.y_in[2] > 0.0);
}

#[test]
fn settings_are_validated() {
    assert!(QpSettings::default().validate().is_ok());
    for bad in [
        QpSettings {
            eps_abs: -1.0,
            ..QpSettings::default()
        },
        QpSettings {
            eps_rel: f64::NAN,
            ..QpSettings::default()
        },
        QpSettings {
            rank_tolerance: 1.0,
            ..QpSettings::default()
        },
        QpSettings {
            infinity: 0.0,
            ..QpSettings::default()
        },
        QpSettings {
            max_iterations: 0,
            ..QpSettings::default()
        },
    ] {
        assert!(matches!(
            QpSolver::new(bad),
            Err(QpError::InvalidSetting { .. })
        ));
    }
    let mut solver = QpSolver::new(QpSettings::default()).unwrap();
    assert!(solver
        .set_settings(QpSettings {
            eps_abs: -1.0,
            ..QpSettings::default()
        })
        .is_err());
    assert_eq!(*solver.settings(), QpSettings::default());
    assert_eq!(solver.solution().status, QpStatus::Unsolved);
}

#[test]
fn problem_shapes_are_checked() {
    let z = |r, c| DMatrix::<f64>::zeros(r, c);
    let v = |n| DVector::<f64>::zeros(n);
    assert!(DenseQp::from_parts(z(3, 3), v(3), z(1, 3), v(1), z(2, 3), v(2), v(2)).is_ok());
    assert!(matches!(
        DenseQp::from_parts(z(3, 3), v(3), z(1, 2), v(1), z(2, 3), v(2), v(2)),
        Err(QpError::Dimension {
            what: "A_eq columns",
            ..
        })
    ));
    assert!(DenseQp::from_parts(z(3, 3), v(3), z(1, 3), v(1), z(2, 3), v(1), v(2)).is_err());
    let l = DVector::from_vec(vec![1.0, 0.0]);
    let u = DVector::from_vec(vec![1.0, 2.0]);
    let qp = DenseQp::from_stacked(z(3, 3), v(3), &z(2, 3), &l, &u, 1).unwrap();
    assert_eq!(qp.shape(), (3, 1, 1));
    assert_eq!(qp.b_eq()[0], 1.0);
    assert!(matches!(
        DenseQp::from_stacked(z(3, 3), v(3), &z(2, 3), &l, &u, 2),
        Err(QpError::NotAnEquality { row: 1, .. })
    ));
}

/// A random feasible diagonal-Hessian QP for [`DiagonalQp`]: h > 0, dense C (m × n) with
/// some rows unit vectors, bounds around C·x₀ for a random x₀ (two-sided, one-sided,
/// equalities and free rows), and
/// a cost pulling away from x₀. Returns the [`DiagonalQp`], the same problem as a
/// [`DenseQp`] and x₀.
fn random_diagonal(rng: &mut ChaCha8Rng, n: usize, m: usize) -> (DiagonalQp, DenseQp, Vec<f64>) {
    let h: Vec<f64> = (0..n).map(|_| rng.random_range(0.05..20.0)).collect();
    let g: Vec<f64> = (0..n).map(|_| rng.random_range(-30.0..30.0)).collect();
    let x0: Vec<f64> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let mut d = DiagonalQp::new();
    d.reset(&h, &g, m);
    let mut qp = DenseQp::new(n, 0, m);
    for i in 0..n {
        qp.P_mut()[(i, i)] = h[i];
        qp.q_mut()[i] = g[i];
    }
    for k in 0..m {
        let mut v = 0.0;
        // A quarter of the rows are unit vectors (a variable's bound: the dual method reads
        // them without a dot product).
        let unit = rng.random_range(0..4) == 0;
        let i = rng.random_range(0..n);
        for (j, x0j) in x0.iter().enumerate() {
            let a = match unit {
                true if j == i => 1.0,
                true => 0.0,
                false => rng.random_range(-1.0..1.0),
            };
            d.c_mut()[k * n + j] = a;
            qp.A_in_mut()[(k, j)] = a;
            v += a * x0j;
        }
        let (lo, hi) = match rng.random_range(0..6) {
            0 => (v, v),
            1 => (f64::NEG_INFINITY, v + rng.random_range(0.0..0.5)),
            2 => (v - rng.random_range(0.0..0.5), f64::INFINITY),
            3 => (f64::NEG_INFINITY, f64::INFINITY),
            _ => (
                v - rng.random_range(0.0..0.5),
                v + rng.random_range(0.0..0.5),
            ),
        };
        d.set_bounds(k, lo, hi);
        qp.l_mut()[k] = lo;
        qp.u_mut()[k] = hi;
    }
    (d, qp, x0)
}

fn general_solve(qp: &DenseQp) -> DVector<f64> {
    let mut s = QpSolver::new(QpSettings {
        warm_start: false,
        ..QpSettings::default()
    })
    .unwrap();
    let sol = s.solve(qp);
    assert_eq!(sol.status, QpStatus::Solved, "{:?}", sol.reason);
    sol.x.clone()
}

fn assert_close(d: &DiagonalQp, x: &DVector<f64>, what: &str) {
    let e = rel(&DVector::from_column_slice(d.x()), x);
    assert!(e < 1e-7, "{what}: {e:.1e} from the general solver");
}

#[test]
fn diagonal_qp_matches_the_general_solver_and_resumes_after_tightening() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut resumed_warm = 0;
    for trial in 0..200 {
        let (n, m) = (2 + trial % 9, 1 + trial % 13);
        let (mut d, mut qp, x0) = random_diagonal(&mut rng, n, m);
        assert_eq!(d.solve(), DiagonalStatus::Solved, "trial {trial}");
        assert_close(&d, &general_solve(&qp), &format!("trial {trial} cold"));
        let parent = d.save();
        let x = DVector::from_column_slice(d.x());
        // Two children, as in a branch-and-bound: each fixes a different inactive row at
        // x₀'s value (so the child stays feasible), from the parent's saved state.
        let ax = qp.A_in() * &x;
        let inactive: Vec<usize> = (0..m)
            .filter(|&k| ax[k] > qp.l()[k] + 1e-6 && ax[k] < qp.u()[k] - 1e-6)
            .collect();
        for &k in inactive.iter().take(2) {
            d.restore(&parent);
            let (lo, hi) = (qp.l()[k], qp.u()[k]);
            let v: f64 = (0..n).map(|j| qp.A_in()[(k, j)] * x0[j]).sum();
            d.set_bounds(k, v, v);
            qp.l_mut()[k] = v;
            qp.u_mut()[k] = v;
            assert_eq!(d.resume(), DiagonalStatus::Solved, "trial {trial} row {k}");
            assert_close(&d, &general_solve(&qp), &format!("trial {trial} child {k}"));
            resumed_warm += 1;
            d.set_bounds(k, lo, hi);
            qp.l_mut()[k] = lo;
            qp.u_mut()[k] = hi;
        }
        // Moving the bound of an active row invalidates the saved state: resume notices it
        // and solves from scratch.
        let active: Vec<usize> = (0..m)
            .filter(|&k| {
                qp.l()[k] != qp.u()[k]
                    && ((ax[k] - qp.l()[k]).abs() < 1e-9 || (ax[k] - qp.u()[k]).abs() < 1e-9)
            })
            .collect();
        if let Some(&k) = active.first() {
            d.restore(&parent);
            let (lo, hi) = (qp.l()[k] - 0.3, qp.u()[k] + 0.3);
            d.set_bounds(k, lo, hi);
            qp.l_mut()[k] = lo;
            qp.u_mut()[k] = hi;
            assert_eq!(d.resume(), DiagonalStatus::Solved, "trial {trial}");
            assert_close(
                &d,
                &general_solve(&qp),
                &format!("trial {trial} loosened {k}"),
            );
        }
    }
    assert!(
        resumed_warm > 100,
        "too few children resumed ({resumed_warm})"
    );
}

#[test]
fn diagonal_qp_reports_infeasible_rows_and_a_bad_hessian() {
    let mut d = DiagonalQp::new();
    d.reset(&[1.0, 2.0], &[0.5, -1.0], 2);
    // Two copies of x₀ + x₁, fixed at different values.
    d.c_mut().copy_from_slice(&[1.0, 1.0, 1.0, 1.0]);
    d.set_bounds(0, 1.0, 1.0);
    assert_eq!(d.solve(), DiagonalStatus::Solved);
    let state = d.save();
    d.set_bounds(1, 2.0, 2.0);
    assert_eq!(d.resume(), DiagonalStatus::Infeasible);
    d.restore(&state);
    d.set_bounds(1, 1.0, f64::INFINITY);
    assert_eq!(d.resume(), DiagonalStatus::Solved);
    assert!((d.x()[0] + d.x()[1] - 1.0).abs() < 1e-12);
    d.set_bounds(1, 3.0, 2.0);
    assert_eq!(d.solve(), DiagonalStatus::Infeasible, "crossed bounds");
    d.reset(&[1.0, 0.0], &[0.0, 0.0], 0);
    assert_eq!(d.solve(), DiagonalStatus::Failed, "h must be positive");
    d.reset(&[1.0, f64::NAN], &[0.0, 0.0], 0);
    assert_eq!(d.solve(), DiagonalStatus::Failed, "h must be finite");
}
