//! The dense QP solver on the saved Cassie OSC QP (Diss. (3.18)–(3.25)): against the stored
//! Clarabel solution and a fresh Clarabel solve, then along a warm-started sequence of
//! perturbations, on variants with redundant and inconsistent equalities, and with NaN input.

#![allow(non_snake_case)]

#[path = "support/osc_qp.rs"]
mod osc_qp;

use ctl::control::qp::{
    solve_reference, DenseQp, QpReason, QpSettings, QpSolution, QpSolver, QpStatus,
};
use nalgebra::{DMatrix, DVector};

const INF: f64 = 1e20;

/// ‖a − b‖_∞ / max(1, ‖b‖_∞).
fn rel(a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    (a - b).amax() / b.amax().max(1.0)
}

fn rel_obj(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1.0)
}

/// ‖A_eqᵀy_eq + A_inᵀy_in‖ difference (unique even when A_eq is rank deficient).
fn constraint_force(qp: &DenseQp, s: &QpSolution) -> DVector<f64> {
    qp.A_eq().tr_mul(&s.y_eq) + qp.A_in().tr_mul(&s.y_in)
}

#[test]
fn cassie_instance_matches_the_stored_reference_and_clarabel() {
    let inst = osc_qp::load();
    let qp = &inst.qp;
    assert_eq!(qp.shape(), (42, 32, 30));
    let mut solver = QpSolver::new(QpSettings::default()).unwrap();
    let sol = solver.solve(qp).clone();
    assert_eq!(sol.status, QpStatus::Solved, "{:?}", sol.reason);
    assert_eq!(sol.equality_rank, 30, "two no-slip rows are redundant");
    let reference = solve_reference(qp);
    assert_eq!(reference.status, QpStatus::Solved);

    let e_obj_stored = rel_obj(sol.objective, inst.objective_ref);
    let e_x_stored = rel(&sol.x, &inst.x_ref);
    let e_obj = rel_obj(sol.objective, reference.objective);
    let e_x = rel(&sol.x, &reference.x);
    let e_force = rel(
        &constraint_force(qp, &sol),
        &constraint_force(qp, &reference),
    );
    let violation = qp.max_violation(&sol.x, INF);
    let dual = qp.dual_residual(&sol.x, &sol.y_eq, &sol.y_in);
    eprintln!(
        "cassie: objective {:.9} (stored {:.9}); vs stored: obj {e_obj_stored:.1e}, x \
         {e_x_stored:.1e}; vs clarabel: obj {e_obj:.1e}, x {e_x:.1e}, Aᵀy {e_force:.1e}; \
         violation {violation:.1e}, dual residual {dual:.1e}, iterations {}",
        sol.objective, inst.objective_ref, sol.iterations
    );
    assert!((sol.objective - 217.117661).abs() < 1e-6 * 217.117661);
    assert!(e_obj_stored < 1e-6 && e_x_stored < 1e-6);
    assert!(e_obj < 1e-6 && e_x < 1e-6 && e_force < 1e-6);
    assert!(violation < 1e-8 && (sol.primal_residual - violation).abs() < 1e-12);
    assert!(dual < 1e-8);
}

#[test]
fn warm_started_perturbation_sequence_matches_clarabel() {
    let inst = osc_qp::load();
    let problems = osc_qp::perturbations(&inst, 200, 2024);
    let mut warm = QpSolver::new(QpSettings::default()).unwrap();
    let mut cold = QpSolver::new(QpSettings {
        warm_start: false,
        ..QpSettings::default()
    })
    .unwrap();
    let (mut e_obj, mut e_x, mut e_force, mut e_cold) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let (mut worst_violation, mut worst_dual) = (0.0f64, 0.0f64);
    let (mut active_total, mut with_active, mut max_active) = (0, 0, 0);
    let (mut it_warm, mut it_cold) = (0, 0);
    for (k, qp) in problems.iter().enumerate() {
        let reference = solve_reference(qp);
        let w = warm.solve(qp).clone();
        let c = cold.solve(qp).clone();
        assert_eq!(reference.status, QpStatus::Solved, "problem {k}: clarabel");
        assert_eq!(w.status, QpStatus::Solved, "problem {k}: {:?}", w.reason);
        assert_eq!(c.status, QpStatus::Solved, "problem {k}: {:?}", c.reason);
        e_obj = e_obj.max(rel_obj(w.objective, reference.objective));
        e_x = e_x.max(rel(&w.x, &reference.x));
        e_force = e_force.max(rel(
            &constraint_force(qp, &w),
            &constraint_force(qp, &reference),
        ));
        e_cold = e_cold.max(rel(&w.x, &c.x));
        worst_violation = worst_violation.max(qp.max_violation(&w.x, INF));
        worst_dual = worst_dual.max(qp.dual_residual(&w.x, &w.y_eq, &w.y_in));
        active_total += w.active_set.len();
        with_active += usize::from(!w.active_set.is_empty());
        max_active = max_active.max(w.active_set.len());
        it_warm += w.iterations;
        it_cold += c.iterations;
        // dual feasibility: the multipliers have the sign of their bound
        for a in &w.active_set {
            let y = w.y_in[a.row];
            match a.bound {
                ctl::control::qp::Bound::Lower => assert!(y <= 1e-12),
                ctl::control::qp::Bound::Upper => assert!(y >= -1e-12),
            }
        }
    }
    eprintln!(
        "perturbations: 200 solved; max vs clarabel: obj {e_obj:.1e}, x {e_x:.1e}, Aᵀy \
         {e_force:.1e}; warm vs cold x {e_cold:.1e}; violation {worst_violation:.1e}, dual \
         residual {worst_dual:.1e}; active rows: {with_active} problems with some, mean \
         {:.1}, max {max_active}; iterations warm {it_warm}, cold {it_cold}",
        active_total as f64 / 200.0
    );
    assert!(e_obj < 1e-6 && e_x < 1e-6 && e_force < 1e-6);
    assert!(e_cold < 1e-8);
    assert!(worst_violation < 1e-8 && worst_dual < 1e-8);
    assert!(
        with_active >= 100,
        "the sequence must exercise the active set"
    );
    assert!(
        it_warm < it_cold,
        "warm starts must save active-set changes"
    );
}

/// Stack extra rows under A_eq.
fn with_extra_equalities(qp: &DenseQp, rows: &DMatrix<f64>, b: &DVector<f64>) -> DenseQp {
    let (n, m_eq, _) = qp.shape();
    let mut A = DMatrix::zeros(m_eq + rows.nrows(), n);
    A.rows_mut(0, m_eq).copy_from(qp.A_eq());
    A.rows_mut(m_eq, rows.nrows()).copy_from(rows);
    let mut beq = DVector::zeros(m_eq + rows.nrows());
    beq.rows_mut(0, m_eq).copy_from(qp.b_eq());
    beq.rows_mut(m_eq, rows.nrows()).copy_from(b);
    DenseQp::from_parts(
        qp.P().clone(),
        qp.q().clone(),
        A,
        beq,
        qp.A_in().clone(),
        qp.l().clone(),
        qp.u().clone(),
    )
    .unwrap()
}

#[test]
fn duplicated_contact_rows_are_redundant_and_inconsistent_ones_infeasible() {
    let inst = osc_qp::load();
    let qp = &inst.qp;
    let mut solver = QpSolver::new(QpSettings::default()).unwrap();
    let base = solver.solve(qp).clone();
    // the 12 no-slip rows (20..32) once more: same optimum, rank unchanged
    let rows = qp.A_eq().rows(20, 12).into_owned();
    let b = qp.b_eq().rows(20, 12).into_owned();
    let dup = with_extra_equalities(qp, &rows, &b);
    let s = solver.solve(&dup).clone();
    assert_eq!(s.status, QpStatus::Solved);
    assert_eq!(s.equality_rank, 30);
    assert!(rel(&s.x, &base.x) < 1e-9 && rel_obj(s.objective, base.objective) < 1e-9);
    assert!(dup.dual_residual(&s.x, &s.y_eq, &s.y_in) < 1e-8);
    // a duplicated row with another right-hand side
    let mut b_bad = b.clone();
    b_bad[3] += 1e-3;
    let bad = with_extra_equalities(qp, &rows, &b_bad);
    let s = solver.solve(&bad);
    assert_eq!(s.status, QpStatus::Infeasible);
    assert!(matches!(
        s.reason,
        Some(QpReason::InconsistentEqualities { .. })
    ));
    assert_eq!(solve_reference(&bad).status, QpStatus::Infeasible);
}

#[test]
fn nan_in_the_instance_is_a_numerical_error_and_the_next_solve_recovers() {
    let inst = osc_qp::load();
    let mut solver = QpSolver::new(QpSettings::default()).unwrap();
    for poison in 0..4 {
        let mut qp = inst.qp.clone();
        match poison {
            0 => qp.P_mut()[(3, 5)] = f64::NAN,
            1 => qp.A_eq_mut()[(7, 2)] = f64::INFINITY,
            2 => qp.l_mut()[4] = f64::NAN,
            _ => qp.q_mut()[0] = f64::NEG_INFINITY,
        }
        let s = solver.solve(&qp);
        assert_eq!(s.status, QpStatus::NumericalError);
        assert_eq!(s.reason, Some(QpReason::NonFiniteInput));
        assert!(s.x.iter().all(|v| v.is_finite()));
        assert_eq!(solve_reference(&qp).status, QpStatus::NumericalError);
    }
    let s = solver.solve(&inst.qp);
    assert_eq!(s.status, QpStatus::Solved);
    assert!(rel(&s.x, &inst.x_ref) < 1e-6);
}
