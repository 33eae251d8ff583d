//! A QP solve allocates nothing once the solver has seen the problem's shape (aesthetics.md:
//! explicit scratch, no allocation in the hot path). Checked with a counting global allocator,
//! per thread, in its own test binary, along the warm-started sequence of perturbed Cassie OSC
//! QPs (active sets of 0 to 6 rows, so every branch of the dual iteration runs).

#![allow(non_snake_case)]

#[path = "support/osc_qp.rs"]
mod osc_qp;

use ctl::control::qp::{DenseQp, QpSettings, QpSolver, QpStatus};

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

/// Write `src` into `dst` (same shape), as the OSC refills its QP every tick.
fn fill(dst: &mut DenseQp, src: &DenseQp) {
    dst.P_mut().copy_from(src.P());
    dst.q_mut().copy_from(src.q());
    dst.A_eq_mut().copy_from(src.A_eq());
    dst.b_eq_mut().copy_from(src.b_eq());
    dst.A_in_mut().copy_from(src.A_in());
    dst.l_mut().copy_from(src.l());
    dst.u_mut().copy_from(src.u());
}

#[test]
fn steady_state_solves_do_not_allocate() {
    let inst = osc_qp::load();
    let problems = osc_qp::perturbations(&inst, 200, 7);
    let mut qp = inst.qp.clone();
    let mut warm = QpSolver::new(QpSettings::default()).unwrap();
    let mut cold = QpSolver::new(QpSettings {
        warm_start: false,
        ..QpSettings::default()
    })
    .unwrap();
    // first pass: buffers grow to the largest active set seen
    for p in &problems {
        fill(&mut qp, p);
        warm.solve(&qp);
        cold.solve(&qp);
    }
    let mut bad = inst.qp.clone();
    let before = allocations();
    assert!(before > 0, "the counter sees the set-up allocations");
    let mut active = 0;
    for p in &problems {
        fill(&mut qp, p);
        let s = warm.solve(&qp);
        assert_eq!(s.status, QpStatus::Solved);
        active += s.active_set.len();
        cold.solve(&qp);
    }
    // an infeasible and a non-finite problem take the early exits
    bad.l_mut()[0] = 1.0;
    bad.u_mut()[0] = -1.0;
    warm.solve(&bad);
    bad.P_mut()[(0, 0)] = f64::NAN;
    warm.solve(&bad);
    assert_eq!(allocations() - before, 0, "a steady-state solve allocated");
    assert!(active > 0);
}
