//! Per-step cost of the run recorder for a Cassie-sized robot: `/time`, `/state` (23 + 22
//! numbers), two torque channels (10 actuators), `/contacts` (4) every step, and `/tf` (25
//! links) plus `/joint_states` (16 joints) every 10th step, as a 1 kHz simulation with 100 Hz
//! transforms logs them. Flushes are amortised over the steps. Writes go to `/dev/null` where it
//! exists, so the numbers are CPU time (encoding + compression), not disk.
//!
//! `inline/*`: everything on the calling thread, per codec. `background/*`: the default writer
//! thread; each step also spins for 30 µs of stand-in physics (the writer thread would otherwise
//! be the bottleneck of an empty loop), so the recorder's cost to the loop is
//! `background/zstd1_30us - spin_30us` (the default options). On a loaded machine that includes
//! the time the writer thread takes from the loop's core; `background/none_30us` shows the part
//! that is handing over alone.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use ctl::log::{
    topics, Compression, ContactSample, Contacts, FrameTransforms, FramesLayout, JointSample,
    JointStates, Message, NamedValues, NamedValuesLayout, Names, Recorder, RecorderOptions, State,
    StateLayout, StateSample, Time, TimeSample,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

fn names(prefix: &str, n: usize) -> Vec<String> {
    (0..n).map(|i| format!("{prefix}_{i:02}_joint")).collect()
}

fn bench_step(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("tempdir");
    let sink = if std::path::Path::new("/dev/null").exists() {
        std::path::PathBuf::from("/dev/null")
    } else {
        dir.path().join("bench.mcap")
    };
    let physics = Duration::from_micros(30);
    c.bench_function("log/cassie_step/spin_30us", |b| b.iter(|| spin(physics)));
    let cases = [
        ("inline/zstd3", Compression::Zstd, 0, false),
        ("inline/zstd1", Compression::Zstd, 1, false),
        ("inline/lz4", Compression::Lz4, 0, false),
        ("inline/none", Compression::None, 0, false),
        ("background/zstd1_30us", Compression::Zstd, 1, true),
        ("background/none_30us", Compression::None, 0, true),
    ];
    for (label, compression, level, background) in cases {
        let options = RecorderOptions {
            compression,
            compression_level: level,
            background,
            ..RecorderOptions::default()
        };
        let mut rec = Recorder::create(&sink, options).expect("create");
        let joints = names("leg", 16);
        let mut q_names: Vec<String> = ["qw", "qx", "qy", "qz", "x", "y", "z"]
            .iter()
            .map(|s| format!("base_{s}"))
            .collect();
        q_names.extend(joints.iter().cloned());
        let mut v_names: Vec<String> = ["wx", "wy", "wz", "vx", "vy", "vz"]
            .iter()
            .map(|s| format!("base_{s}"))
            .collect();
        v_names.extend(joints.iter().map(|j| format!("{j}dot")));
        let frames: Vec<(String, String)> = (0..25)
            .map(|i| (format!("link_{i}"), format!("link_{}", i + 1)))
            .collect();
        let time = rec.channel::<Time>(topics::TIME, ()).expect("channel");
        let state = rec
            .channel::<State>(
                topics::STATE,
                StateLayout::new(&q_names, &v_names).expect("layout"),
            )
            .expect("channel");
        let torques = NamedValuesLayout::torques(&names("motor", 10)).expect("layout");
        let commanded = rec
            .channel::<NamedValues>(topics::TORQUE_COMMANDED, torques.clone())
            .expect("channel");
        let applied = rec
            .channel::<NamedValues>(topics::TORQUE_APPLIED, torques)
            .expect("channel");
        let contacts = rec
            .channel::<Contacts>(
                topics::CONTACTS,
                Names::new(&names("toe", 4)).expect("layout"),
            )
            .expect("channel");
        let tf = rec
            .channel_with_period::<FrameTransforms>(
                topics::TF,
                FramesLayout::new(&frames).expect("layout"),
                0.01,
            )
            .expect("channel");
        let joint_states = rec
            .channel_with_period::<JointStates>(
                topics::JOINT_STATES,
                Names::new(&joints).expect("layout"),
                0.01,
            )
            .expect("channel");

        let mut q: Vec<f64> = (0..23).map(|i| 0.3 + 0.01 * f64::from(i).sin()).collect();
        let mut v: Vec<f64> = (0..22).map(|i| f64::from(i).cos()).collect();
        let mut u: Vec<f64> = (0..10).map(|i| 40.0 * f64::from(i).sin()).collect();
        let mut contact = vec![
            ContactSample {
                active: true,
                position: Vector3::new(0.1, 0.2, 1e-4),
                normal: Vector3::z(),
                force: Vector3::new(3.0, -2.0, 80.0),
                distance: -1e-4,
            };
            4
        ];
        let mut poses: Vec<Isometry3<f64>> = (0..25)
            .map(|i| {
                Isometry3::from_parts(
                    Translation3::new(0.1 * f64::from(i), 0.0, 0.3),
                    UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3 * f64::from(i)),
                )
            })
            .collect();

        if label == "inline/none" {
            // the JSON encoding alone, the floor of any writer
            let mut out = Vec::with_capacity(1 << 14);
            let mut k = 0u64;
            c.bench_function("log/cassie_step/encode_only", |b| {
                b.iter(|| {
                    k += 1;
                    let t_ns = k * 1_000_000;
                    out.clear();
                    let sample = TimeSample { step: k, wall: 0.0 };
                    Time::encode(time.layout(), t_ns, sample, &mut out).expect("encode");
                    let sample = StateSample { q: &q, v: &v };
                    State::encode(state.layout(), t_ns, sample, &mut out).expect("encode");
                    NamedValues::encode(commanded.layout(), t_ns, &u, &mut out).expect("encode");
                    NamedValues::encode(applied.layout(), t_ns, &u, &mut out).expect("encode");
                    Contacts::encode(contacts.layout(), t_ns, &contact, &mut out).expect("encode");
                    if k.is_multiple_of(10) {
                        FrameTransforms::encode(tf.layout(), t_ns, &poses, &mut out)
                            .expect("encode");
                        let joints = JointSample {
                            position: &q[7..],
                            velocity: Some(&v[6..]),
                            effort: None,
                        };
                        JointStates::encode(joint_states.layout(), t_ns, joints, &mut out)
                            .expect("encode");
                    }
                    black_box(out.len())
                });
            });
        }

        let mut step = 0u64;
        c.bench_function(&format!("log/cassie_step/{label}"), |b| {
            b.iter(|| {
                if background {
                    spin(physics);
                }
                step += 1;
                let t = step as f64 * 1e-3;
                // change every value a little so the compressor sees fresh digits
                let d = 1e-7 * t;
                q.iter_mut()
                    .chain(&mut v)
                    .chain(&mut u)
                    .for_each(|x| *x += d);
                contact.iter_mut().for_each(|c| c.force.z += d);
                let sample = TimeSample { step, wall: 0.0 };
                rec.write(&time, t, sample).expect("write");
                rec.write(&state, t, StateSample { q: &q, v: &v })
                    .expect("write");
                rec.write(&commanded, t, &u).expect("write");
                rec.write(&applied, t, &u).expect("write");
                rec.write(&contacts, t, &contact).expect("write");
                if rec.due(&tf, t).expect("due") {
                    poses.iter_mut().for_each(|x| x.translation.z += d);
                    rec.write(&tf, t, &poses).expect("write");
                    let joints = JointSample {
                        position: &q[7..],
                        velocity: Some(&v[6..]),
                        effort: None,
                    };
                    rec.write(&joint_states, t, joints).expect("write");
                }
                black_box(rec.message_count())
            });
        });
        rec.finish().expect("finish");
    }
}

/// Busy-waits for `d` (a stand-in for a physics step).
fn spin(d: Duration) {
    let start = Instant::now();
    while start.elapsed() < d {
        std::hint::spin_loop();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = bench_step
}
criterion_main!(benches);
