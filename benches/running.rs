//! Wall time of the Cassie running task (`tasks/run.toml`: springs, nv = 22, 1 ms steps, 6 ms
//! delay, the running OSC at 1 kHz) per simulated second, the quantity behind the issue's
//! "20 s in < 2 s" target (0.1 s of wall time per simulated second); and, as the baseline
//! measured in the same run, one simulated second of the same robot standing under a joint PD
//! (`tasks/cassie_drop_pd.toml` on the ground), i.e. the simulator alone. Their ratio says how
//! much the controller adds; the split inside the running tick is in `ctl run`'s `OSC tick`.

use criterion::{criterion_group, criterion_main, Criterion};
use ctl::task::run::{simulate, RunOptions};
use std::path::Path;
use std::time::Duration;

fn one_second(task: &str, sets: &[(&str, &str)]) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tasks")
        .join(task);
    let sets: Vec<(String, String)> = sets
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    let t = ctl::config::load_task(&path, &sets).expect("task");
    let opts = RunOptions {
        duration: Some(1.0),
    };
    let (s, _) = simulate(&t, &opts, &mut ()).expect("runs");
    assert!(s.steps >= 1000);
}

fn running(c: &mut Criterion) {
    let mut g = c.benchmark_group("per_simulated_second");
    g.sample_size(10).measurement_time(Duration::from_secs(8));
    g.bench_function("cassie_run_osc", |b| b.iter(|| one_second("run.toml", &[])));
    g.bench_function("cassie_stand_pd_baseline", |b| {
        b.iter(|| one_second("cassie_drop_pd.toml", &[("initial.q.base_z", "0.9772")]))
    });
    g.finish();
}

criterion_group!(benches, running);
criterion_main!(benches);
