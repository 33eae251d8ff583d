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
//! - `c3_tray/<projection>/<backend>`: one C3 solve for the tray retrieval task (gains/tray_c3.toml,
//!   Diss. Table 5.3: N = 5, dt = 0.075, 2 ADMM iterations, 7 contacts: 19 states, 28 forces,
//!   3 inputs per knot) on the LCS linearised at the Table 5.1 initial state, with the Riccati QP
//!   step and, as the baseline of the same run, the dense QP step; `c3_tray/c3plus/cycle`: one
//!   MPC cycle (re-linearise the LCS at the state + solve). Target (issue 6): median ≥ 300
//!   solves/s with C3+.
//!
//! Run: `cargo bench --bench c3`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use ctl::config;
use ctl::control::c3::tray::NX;
use ctl::control::c3::{Projection, QpBackend, C3};
use ctl::task::c3::{build_c3, build_lcs, tray_costs, tray_model, tray_mpc, tray_options};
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

fn tray_state(ee: [f64; 3], tray: [f64; 3]) -> DVector<f64> {
    let mut x = DVector::zeros(NX);
    x.rows_mut(0, 3).copy_from_slice(&ee);
    x[3] = 1.0;
    x.rows_mut(7, 3).copy_from_slice(&tray);
    x
}

fn bench_tray(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/gains/tray_c3.toml");
    let g = config::load_gains(path).unwrap().c3.unwrap();
    // Table 5.1: initial state (tray centre on the support tops, 0.490 m) and first target.
    let x0 = tray_state([0.55, 0.0, 0.45], [0.7, 0.0, 0.490]);
    let x_des = tray_state([0.45, 0.0, 0.47], [0.45, 0.0, 0.490]);
    let model = tray_model(&g).unwrap();
    let lcs = model.lcs(&x0, g.n as usize, g.dt).unwrap();
    let mut group = c.benchmark_group("c3_tray");
    group.sample_size(20);
    let projections = [
        Projection::C3Plus,
        Projection::Qp { alpha: 0.01 },
        Projection::Miqp { big_m: 1000.0 },
    ];
    for projection in projections {
        for backend in [QpBackend::Riccati, QpBackend::Dense] {
            let costs = tray_costs(&g, projection, model.num_lambda(), x_des.clone());
            let mut opts = tray_options(&g, projection);
            opts.qp_backend = backend;
            opts.parallel = false; // one core
            let mut c3 = C3::new(lcs.clone(), costs, opts).unwrap();
            let name = format!(
                "{}/{}",
                projection.name(),
                format!("{backend:?}").to_lowercase()
            );
            group.bench_function(name, |b| {
                b.iter(|| {
                    black_box(c3.solve(black_box(&x0)).unwrap());
                })
            });
            let s = c3.stats();
            eprintln!(
                "  {projection:?} {backend:?}: last solve {:.0} µs (QP {:.0} µs, projection {:.0} µs, {} nodes), fallback {}",
                s.total_time * 1e6,
                s.qp_time * 1e6,
                s.projection_time * 1e6,
                s.projection_nodes,
                c3.plan().fallback
            );
        }
    }
    // The optional λ ≥ 0 bounds of the QP step (`lambda_nonnegative`, off in the gains): the
    // Riccati backend solves them by the primal-dual active set (riccati/pdas.rs); the dense
    // backend's dual active set is the baseline.
    for backend in [QpBackend::Riccati, QpBackend::Dense] {
        let costs = tray_costs(&g, Projection::C3Plus, model.num_lambda(), x_des.clone());
        let mut opts = tray_options(&g, Projection::C3Plus);
        opts.parallel = false;
        opts.lambda_nonnegative = true;
        opts.qp_backend = backend;
        let mut c3 = C3::new(lcs.clone(), costs, opts).unwrap();
        let name = format!(
            "c3plus/{}_lambda_nonnegative",
            format!("{backend:?}").to_lowercase()
        );
        group.bench_function(name, |b| {
            b.iter(|| {
                black_box(c3.solve(black_box(&x0)).unwrap());
            })
        });
        let s = c3.stats();
        eprintln!(
            "  λ ≥ 0 {backend:?}: last solve {:.0} µs (QP {:.0} µs), primal-dual fallbacks {}",
            s.total_time * 1e6,
            s.qp_time * 1e6,
            s.qp_pdas_fallbacks
        );
    }
    let mut mpc = tray_mpc(&g, Projection::C3Plus, x_des.clone()).unwrap();
    group.bench_function("c3plus/cycle", |b| {
        b.iter(|| {
            black_box(mpc.solve(black_box(&x0)).unwrap());
        })
    });
    group.finish();
}

criterion_group!(benches, bench, bench_tray);
criterion_main!(benches);
