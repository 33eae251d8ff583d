//! Encode + decode of `lcmt_robot_output` for a Cassie-sized state (23 positions, 22
//! velocities, 10 efforts with dairlib-length names; 1,429 bytes), the issue #7 target being
//! < 5 µs for the round trip; and encode and decode alone. Decoding reuses the message's
//! allocations (`decode_into`), as the controller's receive loop does.

use criterion::{criterion_group, criterion_main, Criterion};
use ctl::endpoint::lcm::{LcmMessage, RobotOutput};
use std::hint::black_box;

fn cassie() -> RobotOutput {
    let joints = [
        "hip_roll_left",
        "hip_roll_right",
        "hip_yaw_left",
        "hip_yaw_right",
        "hip_pitch_left",
        "hip_pitch_right",
        "knee_left",
        "knee_right",
        "knee_joint_left",
        "knee_joint_right",
        "ankle_joint_left",
        "ankle_joint_right",
        "ankle_spring_joint_left",
        "ankle_spring_joint_right",
        "toe_left",
        "toe_right",
    ];
    let base_q = [
        "base_qw", "base_qx", "base_qy", "base_qz", "base_x", "base_y", "base_z",
    ];
    let base_v = [
        "base_wx", "base_wy", "base_wz", "base_vx", "base_vy", "base_vz",
    ];
    let q: Vec<String> = base_q
        .iter()
        .map(|s| s.to_string())
        .chain(joints.iter().map(|s| s.to_string()))
        .collect();
    let v: Vec<String> = base_v
        .iter()
        .map(|s| s.to_string())
        .chain(joints.iter().map(|s| format!("{s}dot")))
        .collect();
    let e: Vec<String> = (0..10).map(|i| format!("motor_{i}")).collect();
    RobotOutput {
        utime: 1,
        position: vec![0.1; q.len()],
        velocity: vec![0.2; v.len()],
        effort: vec![0.3; e.len()],
        position_names: q,
        velocity_names: v,
        effort_names: e,
        imu_accel: [0.0, 0.0, 9.81],
    }
}

fn bench(c: &mut Criterion) {
    let m = cassie();
    let mut buf = Vec::with_capacity(2048);
    m.encode_into(&mut buf).expect("encode");
    let mut back = RobotOutput::default();
    back.decode_into(&buf).expect("decode");
    c.bench_function("robot_output_cassie/encode_decode", |b| {
        b.iter(|| {
            buf.clear();
            black_box(&m).encode_into(&mut buf).expect("encode");
            back.decode_into(black_box(&buf)).expect("decode");
        })
    });
    c.bench_function("robot_output_cassie/encode", |b| {
        b.iter(|| {
            buf.clear();
            black_box(&m).encode_into(&mut buf).expect("encode");
        })
    });
    c.bench_function("robot_output_cassie/decode", |b| {
        b.iter(|| back.decode_into(black_box(&buf)).expect("decode"))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
