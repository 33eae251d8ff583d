//! A SAP step allocates nothing once the problem and solver have seen their largest size
//! (contact-sim.md §4). Checked with a counting global allocator, per thread, in its own test
//! binary.

#![allow(non_snake_case)]

use ctl::sim::sap::{
    FrictionCone, Holonomic, HuntCrossley, Limit, SapParameters, SapProblem, SapSolver,
};
use nalgebra::{DMatrix, DVector, RowDVector, SMatrix};

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

#[test]
fn steady_state_steps_do_not_allocate() {
    const NV: usize = 8;
    let dt = 1e-3;
    let mut A = DMatrix::<f64>::identity(NV, NV);
    for i in 0..NV {
        for j in 0..NV {
            A[(i, j)] += 0.1 / (1.0 + (i as f64 - j as f64).abs());
        }
    }
    let mut v = DVector::<f64>::zeros(NV);
    let mut impulse = DVector::<f64>::zeros(NV);
    let mut v_star = DVector::<f64>::zeros(NV);
    let mut contact = SMatrix::<f64, 3, NV>::zeros();
    let mut rod = RowDVector::<f64>::zeros(NV);
    let mut problem = SapProblem::with_capacity(NV, 4);
    let mut solver = SapSolver::new(NV, 10, SapParameters::default()).expect("valid");

    let mut step = |n: usize, problem: &mut SapProblem, solver: &mut SapSolver| {
        // sliding and sticking contacts, a rod, a limit; the data changes every step
        let t = n as f64 * dt;
        for i in 0..NV {
            impulse[i] = dt * (-9.81 + (t + i as f64).sin());
            contact[(0, i)] = (0.3 * i as f64 + t).cos();
            contact[(1, i)] = (0.7 * i as f64).sin();
            contact[(2, i)] = 1.0 / (1.0 + i as f64);
            rod[i] = if i >= 4 { 1.0 } else { 0.0 };
        }
        if n.is_multiple_of(2) {
            problem
                .reset_with_impulse(dt, &A, &v, &impulse)
                .expect("sizes");
        } else {
            v_star.copy_from(&v);
            v_star += &impulse;
            problem.reset(dt, &A, &v_star, &v).expect("sizes");
        }
        problem
            .add_constraint(FrictionCone::new(-1e-4, 1e5, 2e-3, 0.5), &contact)
            .expect("valid");
        problem
            .add_constraint(HuntCrossley::new(-1e-4, 1e5, 10.0, 0.3), &contact)
            .expect("valid");
        problem
            .add_constraint(Holonomic::new(1e-5, 1e6, 2e-3), &rod)
            .expect("valid");
        problem
            .add_constraint(Limit::near_rigid(1e-3, dt), &rod)
            .expect("valid");
        let stats = solver.solve(problem);
        v.copy_from(solver.velocity());
        stats.iterations
    };

    for n in 0..10 {
        step(n, &mut problem, &mut solver);
    }
    let before = allocations();
    assert!(before > 0, "the counter sees the set-up allocations");
    let mut iterations = 0;
    for n in 10..210 {
        iterations += step(n, &mut problem, &mut solver);
    }
    assert_eq!(allocations() - before, 0, "a steady-state step allocated");
    assert!(iterations > 0);
}
