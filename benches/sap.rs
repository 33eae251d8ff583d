//! One SAP contact step at Cassie size (contact-sim.md §4): nv = 22, a random SPD dynamics
//! matrix, 4 point contacts in contact (toe and heel per foot, SAP friction cones) and 2
//! bilateral rod rows, with Cassie-like Jacobian sparsity (a foot touches the 6 base columns and
//! its leg's 8; a rod touches its leg only).
//!
//! Cases: `standing` (warm start from the previous step, all contacts sticking),
//! `touchdown` (feet arriving at 0.5 m/s, sliding 0.2 m/s), and `assemble_and_solve_standing`
//! (the `SapProblem` refill, including the Cholesky factor of A and v*, plus the solve: what a
//! simulator step pays after CRBA/RNEA and the Jacobians).
//! Run: `cargo bench --bench sap`. Iteration counts are printed to stderr once per case.

#![allow(non_snake_case)]

use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use ctl::sim::sap::{FrictionCone, Holonomic, SapParameters, SapProblem, SapSolver, SapStats};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const NV: usize = 22;
const DT: f64 = 1e-3;

/// One Cassie-sized scene: A, and the constraint Jacobians with their column sparsity.
struct Scene {
    A: DMatrix<f64>,
    contacts: Vec<DMatrix<f64>>,
    rods: Vec<DMatrix<f64>>,
}

fn scene(rng: &mut ChaCha8Rng) -> Scene {
    // A = M + δt·D: SPD with a spread of scales (pelvis ~30 kg, light distal links)
    let B = DMatrix::from_fn(NV, NV, |_, _| rng.random_range(-1.0..1.0));
    let Q = B.qr().q();
    let d = DVector::from_fn(NV, |i, _| {
        10f64.powf(-2.0 + 3.5 * i as f64 / (NV - 1) as f64)
    });
    let A = &Q * DMatrix::from_diagonal(&d) * Q.transpose() + DMatrix::identity(NV, NV) * 1e-2;
    let leg = |left: bool| if left { 6..14 } else { 14..22 };
    let contacts = (0..4)
        .map(|c| {
            let cols = leg(c < 2);
            DMatrix::from_fn(3, NV, |_, j| {
                if j < 6 || cols.contains(&j) {
                    rng.random_range(-1.0..1.0)
                } else {
                    0.0
                }
            })
        })
        .collect();
    let rods = (0..2)
        .map(|r| {
            let cols = leg(r == 0);
            DMatrix::from_fn(1, NV, |_, j| {
                if cols.contains(&j) {
                    rng.random_range(-1.0..1.0)
                } else {
                    0.0
                }
            })
        })
        .collect();
    Scene { A, contacts, rods }
}

/// Fill `problem` for one step: contacts at φ⁰, gravity-like load pushing every foot point into
/// the ground, rods at their rest length.
fn assemble(problem: &mut SapProblem, s: &Scene, v0: &DVector<f64>, phi0: f64) {
    // δt·k̃⁰ = −δt·Σ Jₙᵀ·80 N: the free motion presses each point into the ground; the problem
    // factors A and forms v* = v⁰ + A⁻¹·δt·k̃⁰
    let mut impulse = DVector::zeros(NV);
    for J in &s.contacts {
        impulse -= J.row(2).transpose() * (80.0 * DT);
    }
    problem
        .reset_with_impulse(DT, &s.A, v0, &impulse)
        .expect("sizes");
    for J in &s.contacts {
        problem
            .add_constraint(FrictionCone::new(phi0, 1.6e5, 5e-3, 0.8), J)
            .expect("valid");
    }
    for J in &s.rods {
        problem
            .add_constraint(Holonomic::new(0.0, 1e6, 2e-3), J)
            .expect("valid");
    }
}

/// Print the solve's counters and the fastest of 300 batches of 200 solves: on a shared,
/// loaded machine the minimum is a steadier figure than criterion's mean.
fn report(case: &str, solver: &mut SapSolver, problem: &SapProblem) {
    let s: SapStats = solver.solve(problem);
    let mut best = f64::INFINITY;
    for _ in 0..300 {
        let t = Instant::now();
        for _ in 0..200 {
            black_box(solver.solve(black_box(problem)));
        }
        best = best.min(t.elapsed().as_secs_f64() / 200.0);
    }
    eprintln!(
        "sap/{case}: status {:?}, {} Newton iterations, {} factorizations, {} line-search trials, \
         relative residual {:.1e}; fastest batch {:.2} µs per solve",
        s.status,
        s.iterations,
        s.factorizations,
        s.line_search_iterations,
        s.residual / s.residual_scale.max(f64::MIN_POSITIVE),
        best * 1e6
    );
}

fn bench_sap(c: &mut Criterion) {
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let s = scene(&mut rng);
    let mut problem = SapProblem::with_capacity(NV, 6);
    let mut solver = SapSolver::new(NV, 14, SapParameters::default()).expect("valid");

    // standing: settle on the same data, then time a step warm started from its solution
    let mut v = DVector::zeros(NV);
    for _ in 0..20 {
        assemble(&mut problem, &s, &v, -5e-4);
        solver.solve(&problem);
        v.copy_from(solver.velocity());
    }
    assemble(&mut problem, &s, &v, -5e-4);
    report("standing", &mut solver, &problem);
    c.bench_function("sap/standing", |b| {
        b.iter(|| black_box(solver.solve(black_box(&problem))))
    });

    c.bench_function("sap/assemble_and_solve_standing", |b| {
        b.iter(|| {
            assemble(&mut problem, &s, black_box(&v), -5e-4);
            black_box(solver.solve(&problem))
        })
    });

    // touchdown: every point arrives at 0.5 m/s and slides at 0.2 m/s
    let mut target = DVector::zeros(12);
    for c in 0..4 {
        target[3 * c] = 0.2;
        target[3 * c + 2] = -0.5;
    }
    let J_all = DMatrix::from_fn(12, NV, |i, j| s.contacts[i / 3][(i % 3, j)]);
    let v_touch = J_all
        .clone()
        .svd(true, true)
        .solve(&target, 1e-12)
        .expect("full rank");
    assemble(&mut problem, &s, &v_touch, 0.0);
    report("touchdown", &mut solver, &problem);
    c.bench_function("sap/touchdown", |b| {
        b.iter(|| black_box(solver.solve(black_box(&problem))))
    });
}

criterion_group!(benches, bench_sap);
criterion_main!(benches);
