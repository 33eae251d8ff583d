//! One C3 MPC solve for the cartpole with soft walls (`tasks/cartpole_softwalls.toml`, c3.md §5:
//! n = 4, m = 2, k = 1, N = 5, 10 ADMM iterations) with each projection:
//!
//! - `c3/<projection>/x0`: the solve from the task's initial state (inside the right wall,
//!   λ₀ = [5, 0]), repeated (the task has no warm start, so every repetition is the same solve);
//! - the stderr table: median / p99 of individually timed solves over the 300 states of the
//!   closed-loop run (each projection on its own trajectory), sequential and rayon-parallel
//!   projections, and the rate at the median, to compare with Diss. §5.6.2's 30–60 Hz (for the
//!   tray problem, N = 5, 2 ADMM iterations, OSQP + Gurobi on an i7-8700K).
//!
//! Run: `cargo bench --bench c3`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use ctl::config;
use ctl::task::c3::{build_c3, build_lcs};
use nalgebra::DVector;

const TASK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tasks/cartpole_softwalls.toml");

fn task(projection: &str, parallel: bool) -> config::LcsTaskConfig {
    let sets = [
        ("c3.projection".to_string(), format!("\"{projection}\"")),
        ("c3.parallel".to_string(), parallel.to_string()),
    ];
    config::load_lcs_task(TASK, &sets).expect("task loads")
}

fn trajectory_times(projection: &str, parallel: bool) -> (Vec<f64>, f64) {
    let cfg = task(projection, parallel);
    let lcs = build_lcs(&cfg).unwrap();
    let mut c3 = build_c3(&cfg, &lcs).unwrap();
    let mut x = DVector::from_column_slice(&cfg.initial.x);
    let mut t = Vec::new();
    let mut nodes = 0;
    for _ in 0..300 {
        let start = std::time::Instant::now();
        let u = c3.solve(&x).unwrap().first_input(4, 2, 1);
        t.push(start.elapsed().as_secs_f64() * 1e6);
        nodes += c3.stats().projection_nodes;
        x = lcs.simulate(&x, &u).unwrap().0;
    }
    t.sort_by(f64::total_cmp);
    (t, nodes as f64 / 300.0)
}

fn bench(c: &mut Criterion) {
    eprintln!("\nC3 cartpole (N = 5, 10 ADMM iterations), 300 closed-loop states:");
    eprintln!("projection  parallel   p50 µs   p99 µs   Hz@p50   QP relaxations/solve");
    for projection in ["miqp", "qp", "c3plus"] {
        for parallel in [false, true] {
            if projection == "c3plus" && parallel {
                continue; // closed form: nothing to parallelise
            }
            let (t, nodes) = trajectory_times(projection, parallel);
            let p50 = t[t.len() / 2];
            let p99 = t[(t.len() * 99) / 100];
            eprintln!(
                "{projection:<10}  {parallel:<8} {p50:>8.0} {p99:>8.0} {:>8.0}   {nodes:.1}",
                1e6 / p50
            );
        }
    }
    let mut group = c.benchmark_group("c3");
    for projection in ["miqp", "qp", "c3plus"] {
        let cfg = task(projection, false);
        let lcs = build_lcs(&cfg).unwrap();
        let mut c3 = build_c3(&cfg, &lcs).unwrap();
        let x0 = DVector::from_column_slice(&cfg.initial.x);
        group.bench_function(format!("{projection}/x0"), |b| {
            b.iter(|| {
                black_box(c3.solve(black_box(&x0)).unwrap());
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
