//! The dense QP solver on the saved Cassie OSC QP (42 variables, 32 equalities, 30
//! inequalities; `tests/fixtures/osc_qp_instance.json`) and on a sequence of 200 perturbations
//! of it (`tests/support/osc_qp.rs`: slowly varying q, P diagonal, torque limits and friction
//! bounds, so that 0–6 inequalities are active), each solved in turn as a 1 kHz stream would:
//!
//! - `qp/warm`: warm-started from the previous problem's active set;
//! - `qp/cold`: the same sequence, warm start off;
//! - `qp/instance`: the saved instance alone, repeatedly (its active set is empty, so warm and
//!   cold are the same solve);
//! - `qp/clarabel`: `solve_reference` (Clarabel 0.11, default tolerances 1e-8, new solver per
//!   problem as in perf-anchors.md §3) on the same sequence.
//!
//! As in the controller, every problem is first written into the one `DenseQp` the solver reads
//! (an untimed copy, so the data are in cache as they are after the OSC builds them); only the
//! solve is timed. Criterion reports the mean over each sample of solves; the stderr table
//! gives the median and p95 of individually timed solves over several passes of the sequence,
//! taken in the same run. Run: `cargo bench --bench qp`.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use ctl::control::qp::{
    solve_reference_with, DenseQp, QpSettings, QpSolver, QpStatus, ReferenceSettings,
};

#[path = "../tests/support/osc_qp.rs"]
mod osc_qp;

/// Clarabel's own default tolerances (what the anchors timed).
fn clarabel_defaults() -> ReferenceSettings {
    ReferenceSettings {
        tolerance: 1e-8,
        ..ReferenceSettings::default()
    }
}

/// Write `src` into `dst` (same shape): what the OSC does each tick before solving.
fn fill(dst: &mut DenseQp, src: &DenseQp) {
    dst.P_mut().copy_from(src.P());
    dst.q_mut().copy_from(src.q());
    dst.A_eq_mut().copy_from(src.A_eq());
    dst.b_eq_mut().copy_from(src.b_eq());
    dst.A_in_mut().copy_from(src.A_in());
    dst.l_mut().copy_from(src.l());
    dst.u_mut().copy_from(src.u());
}

/// Solve problem `k % len` after filling `qp` with it; returns the solve time only.
fn timed(
    qp: &mut DenseQp,
    problems: &[DenseQp],
    k: usize,
    solve: &mut dyn FnMut(&DenseQp),
) -> Duration {
    fill(qp, &problems[k % problems.len()]);
    let t = Instant::now();
    solve(black_box(qp));
    t.elapsed()
}

/// Median and p95 [µs] of per-solve times of each solver in `solvers`, over `passes` passes
/// of `problems`, the solvers interleaved problem by problem (so that the machine's load
/// drifts hit them alike); solver i runs on every `every[i]`-th problem only.
fn per_solve(
    passes: usize,
    problems: &[DenseQp],
    every: &[usize],
    solvers: &mut [&mut dyn FnMut(&DenseQp)],
) -> Vec<(f64, f64)> {
    let mut qp = problems[0].clone();
    let mut times = vec![Vec::new(); solvers.len()];
    for k in 0..passes * problems.len() {
        for (i, solve) in solvers.iter_mut().enumerate() {
            if k % every[i] == 0 {
                times[i].push(timed(&mut qp, problems, k, solve).as_secs_f64() * 1e6);
            }
        }
    }
    times
        .iter_mut()
        .map(|t| {
            t.sort_by(f64::total_cmp);
            (t[t.len() / 2], t[t.len() * 95 / 100])
        })
        .collect()
}

/// Criterion case: `iters` solves along the sequence, the copies untimed.
fn sequence(c: &mut Criterion, name: &str, problems: &[DenseQp], mut solve: impl FnMut(&DenseQp)) {
    let mut qp = problems[0].clone();
    let mut k = 0;
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                total += timed(&mut qp, problems, k, &mut solve);
                k += 1;
            }
            total
        })
    });
}

fn bench_qp(c: &mut Criterion) {
    let inst = osc_qp::load();
    let problems = osc_qp::perturbations(&inst, 200, 2024);
    let mut warm = QpSolver::new(QpSettings::default()).expect("settings");
    let mut cold = QpSolver::new(QpSettings {
        warm_start: false,
        ..QpSettings::default()
    })
    .expect("settings");

    // iteration counts once over the sequence
    let (mut it_warm, mut it_cold, mut active) = (0, 0, 0);
    for qp in &problems {
        let w = warm.solve(qp);
        assert_eq!(w.status, QpStatus::Solved);
        it_warm += w.iterations;
        active += w.active_set.len();
        it_cold += cold.solve(qp).iterations;
    }

    // per-solve medians, interleaved in this run
    let settings = clarabel_defaults();
    let mut warm_solve = |qp: &DenseQp| {
        black_box(warm.solve(qp).status);
    };
    let mut cold_solve = |qp: &DenseQp| {
        black_box(cold.solve(qp).status);
    };
    let mut clarabel_solve = |qp: &DenseQp| {
        black_box(solve_reference_with(qp, &settings).status);
    };
    let stats = per_solve(
        10,
        &problems,
        &[1, 1, 5],
        &mut [&mut warm_solve, &mut cold_solve, &mut clarabel_solve],
    );
    let mut one = QpSolver::new(QpSettings::default()).expect("settings");
    let instance = per_solve(
        2000,
        std::slice::from_ref(&inst.qp),
        &[1],
        &mut [&mut |qp: &DenseQp| {
            black_box(one.solve(qp).status);
        }],
    );
    eprintln!(
        "qp: 200 perturbations, mean {:.1} active rows; active-set changes per solve: warm {:.2}, \
         cold {:.2}",
        active as f64 / 200.0,
        it_warm as f64 / 200.0,
        it_cold as f64 / 200.0
    );
    eprintln!("qp: per solve [µs]        median    p95");
    for (name, (m, p)) in [
        ("warm", stats[0]),
        ("cold", stats[1]),
        ("clarabel", stats[2]),
        ("instance", instance[0]),
    ] {
        eprintln!("qp:   {name:<16} {m:>9.1} {p:>7.1}");
    }
    eprintln!(
        "qp: clarabel / warm {:.1}x, clarabel / cold {:.1}x",
        stats[2].0 / stats[0].0,
        stats[2].0 / stats[1].0
    );

    sequence(c, "qp/warm", &problems, |qp| {
        black_box(warm.solve(qp).status);
    });
    sequence(c, "qp/cold", &problems, |qp| {
        black_box(cold.solve(qp).status);
    });
    sequence(c, "qp/instance", std::slice::from_ref(&inst.qp), |qp| {
        black_box(warm.solve(qp).status);
    });
    sequence(c, "qp/clarabel", &problems, |qp| {
        black_box(solve_reference_with(qp, &settings).status);
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = bench_qp
}
criterion_main!(benches);
