//! Simulator steps per second: Cassie (springs, nv = 22) standing on flat ground with its 4 toe
//! contacts, 2 near-rigid loop closures, springs, joint limits, 6 ms delay and a joint PD
//! (`tasks/cassie_drop_pd.toml` started on the ground), 400 steps after 100 of settling; and the
//! same robot in the air (no contacts). Compare with MuJoCo's 25.8 µs per Cassie step at 1 ms
//! (`shared/design/perf-anchors.md` §2).

use criterion::{criterion_group, criterion_main, Criterion};
use ctl::plant::Plant;
use ctl::sim::Simulator;
use ctl::task::{build_model, build_world, controller, initial_state};
use std::time::{Duration, Instant};

fn cassie(z: f64) -> (Simulator, Box<dyn controller::Controller>) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/cassie_drop_pd.toml");
    let task =
        ctl::config::load_task(&path, &[("initial.q.base_z".into(), z.to_string())]).expect("task");
    let m = build_model(&task.robot).expect("model");
    let (q, v) = initial_state(&task, &m).expect("state");
    let world = build_world(&task, m).expect("world");
    let acts: Vec<(String, String)> = task
        .robot
        .actuators
        .iter()
        .map(|a| (a.name.clone(), a.joint.clone()))
        .collect();
    let ctrl = controller::build(&task, &world.model.q_names, &world.model.v_names, &acts)
        .expect("controller");
    (Simulator::new(world, q, v).expect("sim"), ctrl)
}

fn steps(c: &mut Criterion, name: &str, z: f64, settle: usize) {
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut done = 0u64;
            while done < iters {
                let (mut sim, mut ctrl) = cassie(z);
                for _ in 0..settle {
                    let u = ctrl.tick(&sim.observe()).to_vec();
                    sim.command(&u);
                    sim.step();
                }
                let n = (iters - done).min(400);
                let start = Instant::now();
                for _ in 0..n {
                    let u = ctrl.tick(&sim.observe()).to_vec();
                    sim.command(&u);
                    sim.step();
                }
                total += start.elapsed();
                done += n;
            }
            total
        })
    });
}

fn sim(c: &mut Criterion) {
    steps(c, "cassie_standing_step", 0.9772, 100);
    steps(c, "cassie_flight_step", 3.0, 0);
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2)).sample_size(20);
    targets = sim
}
criterion_main!(benches);
