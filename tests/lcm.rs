//! The LCM endpoint against the reference (issue #7, ecosystem.md §1): golden byte vectors of
//! §1.6 encode and decode exactly; encoders refuse inconsistent lengths; decoders and the
//! fragment reassembler survive random and mutated input (proptest, 1e5 cases each; set
//! `PROPTEST_CASES` for a longer run); lcmlog and memq round trips; a fragmented round trip over
//! real UDP multicast inside a network namespace this test creates (skipped with a reason when
//! that is not possible); and interoperability with PyPI `lcm` (lcm-gen-generated Python
//! types from `schema`'s definitions) through an lcmlog and over udpm both ways (short and
//! fragmented messages), skipped with a reason when it is not installed.

use ctl::endpoint::lcm::lcmlog::{LogReader, LogWriter};
use ctl::endpoint::lcm::udpm::{frame, Reassembler};
use ctl::endpoint::lcm::{
    schema, DecodeError, EncodeError, Lcm, LcmMessage, ObjectState, OscOutput, OscQpOutput,
    OscTrackingData, Received, RobotInput, RobotOutput,
};
use proptest::prelude::*;
use std::net::SocketAddr;
use std::process::Command;
use std::time::{Duration, Instant};

// ecosystem.md §1.6, captured from Python `lcm` 1.5.3 / `lcm-gen --python`.
const VECTOR_A: &str = concat!(
    "bda14c40f46ae55c000000000012d687000000020000000468697000000000056b6e6565003ff8000000000000bfd000",
    "0000000000",
);

const VECTOR_B: &str = concat!(
    "54f0190444d58dc100000000000f4240000000010000000100000001000000037130003fe00000000000000000000376",
    "3000bff00000000000000000000375300040000000000000000000000000000000000000000000000040239eb851eb85",
    "1f",
);

const VECTOR_D: &str = concat!(
    "e42e3e7ea77f7000000000000000002a0000000100000001000000010000000100000000000000000000000100000000",
    "3f50624dd2f1a9fc4008000000000000bff000000000000000000004636f6d003fe00000000000003fd0000000000000",
    "00000006696e70757400000000010000000100000004636f6d00013ff00000000000003ff00000000000003ff0000000",
    "0000003ff00000000000003ff00000000000003ff00000000000003ff00000000000003ff00000000000003ff0000000",
    "000000",
);

fn hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn vector_a() -> RobotInput {
    RobotInput {
        utime: 1_234_567,
        effort_names: strings(&["hip", "knee"]),
        efforts: vec![1.5, -0.25],
    }
}

fn vector_b() -> RobotOutput {
    RobotOutput {
        utime: 1_000_000,
        position_names: strings(&["q0"]),
        position: vec![0.5],
        velocity_names: strings(&["v0"]),
        velocity: vec![-1.0],
        effort_names: strings(&["u0"]),
        effort: vec![2.0],
        imu_accel: [0.0, 0.0, 9.81],
    }
}

fn vector_d() -> OscOutput {
    let one = vec![1.0];
    OscOutput {
        utime: 42,
        fsm_state: 1,
        qp_output: OscQpOutput {
            solve_time: 0.001,
            u_sol: vec![3.0],
            dv_sol: vec![-1.0],
            ..Default::default()
        },
        tracking_data_names: strings(&["com"]),
        tracking_costs: vec![0.5],
        regularization_costs: vec![0.25],
        regularization_cost_names: strings(&["input"]),
        tracking_data: vec![OscTrackingData {
            name: "com".into(),
            is_active: true,
            y: one.clone(),
            y_des: one.clone(),
            error_y: one.clone(),
            ydot: one.clone(),
            ydot_des: one.clone(),
            error_ydot: one.clone(),
            yddot_des: one.clone(),
            yddot_command: one.clone(),
            yddot_command_sol: one,
        }],
    }
}

#[test]
fn golden_vectors_encode_and_decode_exactly() {
    let a = hex(VECTOR_A);
    assert_eq!(a.len(), 53);
    assert_eq!(vector_a().encode().unwrap(), a);
    assert_eq!(RobotInput::decode(&a).unwrap(), vector_a());
    let b = hex(VECTOR_B);
    assert_eq!(b.len(), 97);
    assert_eq!(vector_b().encode().unwrap(), b);
    assert_eq!(RobotOutput::decode(&b).unwrap(), vector_b());
    let d = hex(VECTOR_D);
    assert_eq!(d.len(), 195);
    assert_eq!(vector_d().encode().unwrap(), d);
    assert_eq!(OscOutput::decode(&d).unwrap(), vector_d());
    // The fingerprints come from the definitions (schema.rs), not from constants.
    assert_eq!(RobotInput::fingerprint(), 0xbda1_4c40_f46a_e55c);
    assert_eq!(RobotOutput::fingerprint(), 0x54f0_1904_44d5_8dc1);
    assert_eq!(OscOutput::fingerprint(), 0xe42e_3e7e_a77f_7000);
}

/// `dairlib.lcmt_object_state` (DAIRLab/dairlib:lcmtypes/lcmt_object_state.lcm) as Python
/// `lcm` 1.5.3 encodes it from `lcm-gen --python` of that file: utime 5, object "tray", the
/// tray at rest at [0.7, 0, 0.49]. Fingerprint 0x064e15d357674392 (base hash 0x3270ae9abb3a1c9).
const VECTOR_OBJECT: &str = "064e15d357674392000000000000000500000005747261790000000007000000063ff00000000000000000000000000000000000000000000000000000000000003fe666666666666600000000000000003fdf5c28f5c28f5c000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000";

#[test]
fn golden_object_state_encodes_and_decodes_exactly() {
    let want = ObjectState {
        utime: 5,
        object_name: "tray".into(),
        position: vec![1.0, 0.0, 0.0, 0.0, 0.7, 0.0, 0.49],
        velocity: vec![0.0; 6],
    };
    let bytes = hex(VECTOR_OBJECT);
    assert_eq!(want.encode().unwrap(), bytes);
    assert_eq!(ObjectState::decode(&bytes).unwrap(), want);
    assert_eq!(ObjectState::fingerprint(), 0x064e_15d3_5767_4392);
    // A count beyond the bytes left, and a truncated message, are errors, not panics.
    let mut long = bytes.clone();
    long[25..29].copy_from_slice(&i32::MAX.to_be_bytes()); // num_positions
    assert!(ObjectState::decode(&long).is_err());
    assert!(ObjectState::decode(&bytes[..bytes.len() - 1]).is_err());
}

#[test]
fn golden_udpm_short_datagram_c() {
    let mut got = Vec::new();
    frame(0, "ROBOT_INPUT", &hex(VECTOR_A), |d| {
        got.push(d.to_vec());
        Ok(())
    })
    .unwrap();
    let mut want = hex("4c43303200000000524f424f545f494e50555400");
    want.extend(hex(VECTOR_A));
    assert_eq!(got, vec![want]);
}

#[test]
fn golden_lcmlog_event_header_f() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.lcmlog");
    let mut w = LogWriter::create(&path).unwrap();
    w.write(0x0102_0304_0506, "ROBOT_INPUT", &hex(VECTOR_A))
        .unwrap();
    w.flush().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(&bytes[..4], &hex("eda1da01")[..]);
    assert_eq!(&bytes[4..12], &[0u8; 8]);
    assert_eq!(&bytes[12..20], &0x0102_0304_0506i64.to_be_bytes());
    assert_eq!(&bytes[20..28], &hex("0000000b00000035")[..]);
    assert_eq!(&bytes[28..39], b"ROBOT_INPUT");
    assert_eq!(&bytes[39..], &hex(VECTOR_A)[..]);
}

#[test]
fn encoders_refuse_inconsistent_lengths() {
    let mut a = vector_a();
    a.efforts.push(1.0);
    assert!(matches!(a.encode(), Err(EncodeError::Lengths { .. })));
    let mut b = vector_b();
    b.velocity_names.clear();
    assert!(matches!(b.encode(), Err(EncodeError::Lengths { .. })));
    let mut d = vector_d();
    d.tracking_data[0].ydot.push(0.0);
    assert!(matches!(d.encode(), Err(EncodeError::Lengths { .. })));
    let mut d = vector_d();
    d.tracking_costs.clear();
    assert!(d.encode().is_err());
    let mut a = vector_a();
    a.effort_names[0] = "h\0p".into();
    assert!(matches!(a.encode(), Err(EncodeError::Nul(_))));
}

#[test]
fn decoders_check_fingerprint_and_every_length() {
    let a = hex(VECTOR_A);
    assert!(matches!(
        RobotOutput::decode(&a),
        Err(DecodeError::Fingerprint { .. })
    ));
    for n in 0..a.len() {
        assert!(RobotInput::decode(&a[..n]).is_err(), "prefix {n}");
    }
    let mut long = a.clone();
    long.push(0);
    assert_eq!(RobotInput::decode(&long), Err(DecodeError::Trailing(1)));
    // num_efforts = -1 and a huge count.
    for count in [[0xff, 0xff, 0xff, 0xff], [0x7f, 0xff, 0xff, 0xff]] {
        let mut bad = a.clone();
        bad[16..20].copy_from_slice(&count);
        assert!(matches!(
            RobotInput::decode(&bad),
            Err(DecodeError::Length { .. })
        ));
    }
    // A string length that does not count a NUL where the NUL should be.
    let mut bad = a.clone();
    bad[23] = 3;
    assert!(RobotInput::decode(&bad).is_err());
    let d = hex(VECTOR_D);
    for n in 0..d.len() {
        assert!(OscOutput::decode(&d[..n]).is_err(), "prefix {n}");
    }
}

/// A Cassie-sized state: 23 positions, 22 velocities, 10 efforts, dairlib's names.
fn cassie_state() -> RobotOutput {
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
    let mut q: Vec<String> = strings(&[
        "base_qw", "base_qx", "base_qy", "base_qz", "base_x", "base_y", "base_z",
    ]);
    q.extend(joints.iter().map(|s| s.to_string()));
    let mut v: Vec<String> = strings(&[
        "base_wx", "base_wy", "base_wz", "base_vx", "base_vy", "base_vz",
    ]);
    v.extend(joints.iter().map(|s| format!("{s}dot")));
    let e: Vec<String> = (0..10).map(|i| format!("motor_{i}")).collect();
    RobotOutput {
        utime: 123_456_789,
        position: (0..q.len()).map(|i| i as f64 * 0.1).collect(),
        velocity: (0..v.len()).map(|i| i as f64 * -0.2).collect(),
        effort: (0..e.len()).map(|i| i as f64).collect(),
        position_names: q,
        velocity_names: v,
        effort_names: e,
        imu_accel: [0.1, 0.2, 9.81],
    }
}

#[test]
fn cassie_state_round_trip_time() {
    let m = cassie_state();
    let mut buf = Vec::new();
    let mut back = RobotOutput::default();
    let n = 20_000;
    let start = Instant::now();
    for _ in 0..n {
        buf.clear();
        m.encode_into(&mut buf).unwrap();
        back.decode_into(&buf).unwrap();
    }
    let per = start.elapsed().as_secs_f64() / n as f64;
    assert_eq!(back, m);
    println!(
        "lcmt_robot_output (Cassie, {} bytes): encode + decode {:.2} µs",
        buf.len(),
        per * 1e6
    );
    // Target < 5 µs in release; a loose bound here (shared CI cores, debug builds).
    assert!(per < 200e-6, "{:.1} µs", per * 1e6);
}

#[test]
fn lcmlog_provider_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.lcmlog");
    let url = format!("file://{}?mode=w", path.display());
    let mut w = Lcm::new(&url).unwrap();
    let big = cassie_state();
    for k in 0..50 {
        let mut a = vector_a();
        a.utime = k;
        w.publish("ROBOT_INPUT", &a).unwrap();
        w.publish("ROBOT_STATE", &big).unwrap();
    }
    drop(w);
    let mut r = Lcm::new(&format!("file://{}?mode=r&speed=0", path.display())).unwrap();
    let mut rx = Received::default();
    let mut n = 0;
    while r.recv(Duration::from_millis(10), &mut rx).unwrap() {
        if n % 2 == 0 {
            assert_eq!(rx.channel, "ROBOT_INPUT");
            assert_eq!(RobotInput::decode(&rx.data).unwrap().utime, n / 2);
        } else {
            assert_eq!(rx.channel, "ROBOT_STATE");
            assert_eq!(RobotOutput::decode(&rx.data).unwrap(), big);
        }
        n += 1;
    }
    assert_eq!(n, 100);
    // Garbage before and inside the log is skipped to the next event.
    let mut bytes = vec![1, 2, 3, 0xed, 0xa1];
    bytes.extend(std::fs::read(&path).unwrap());
    bytes.truncate(bytes.len() - 3); // a truncated last event ends the log
    let mut reader = LogReader::new(std::io::Cursor::new(bytes));
    let mut k = 0;
    while let Some(ev) = reader.next_event().unwrap() {
        assert_eq!(ev.number, k);
        k += 1;
    }
    assert_eq!(k, 99);
    assert_eq!(reader.skipped_bytes, 5);
}

#[test]
fn memq_round_trip_of_a_fragment_sized_message() {
    let mut a = Lcm::new("memq://lcm_test_big").unwrap();
    let mut b = Lcm::new("memq://lcm_test_big").unwrap();
    let mut m = cassie_state();
    m.position = vec![0.25; 20_000];
    m.position_names = (0..20_000).map(|i| format!("q{i}")).collect();
    a.publish("BIG", &m).unwrap();
    let mut rx = Received::default();
    assert!(b.recv(Duration::from_secs(1), &mut rx).unwrap());
    assert_eq!(RobotOutput::decode(&rx.data).unwrap(), m);
}

fn addr(k: u8) -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], 7000 + u16::from(k)))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(
        std::env::var("PROPTEST_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(100_000)
    ))]

    /// Random bytes, and mutations of valid messages: decoders return errors, never panic.
    #[test]
    fn decoders_never_panic(
        random in proptest::collection::vec(any::<u8>(), 0..256),
        which in 0usize..4,
        flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..6),
        cut in any::<usize>(),
    ) {
        let _ = RobotOutput::decode(&random);
        let _ = RobotInput::decode(&random);
        let _ = OscOutput::decode(&random);
        let _ = ObjectState::decode(&random);
        let mut m = match which {
            0 => hex(VECTOR_A),
            1 => hex(VECTOR_B),
            2 => hex(VECTOR_OBJECT),
            _ => hex(VECTOR_D),
        };
        for (at, x) in flips {
            let n = m.len();
            m[at % n] ^= x;
        }
        // Keep the fingerprint sometimes, so the body gets exercised.
        let n = m.len();
        m.truncate(n - cut % (n / 4 + 1));
        let _ = RobotOutput::decode(&m);
        let _ = RobotInput::decode(&m);
        let _ = OscOutput::decode(&m);
        let _ = ObjectState::decode(&m);
    }

    /// Random and mutated datagrams from a few senders: the reassembler never panics and
    /// holds no more than its limits.
    #[test]
    fn reassembler_never_panics_and_stays_bounded(
        datagrams in proptest::collection::vec(
            (0u8..20, proptest::collection::vec(any::<u8>(), 0..64), any::<u32>(), any::<u32>(),
             any::<u16>(), any::<u16>(), any::<bool>()),
            1..12),
    ) {
        let mut r = Reassembler::default();
        r.max_message = 1 << 20;
        let mut out = Received::default();
        for (from, body, size, offset, k, n, fragment) in datagrams {
            let mut d = Vec::new();
            if fragment {
                d.extend_from_slice(&0x4C43_3033u32.to_be_bytes());
                d.extend_from_slice(&7u32.to_be_bytes());
                d.extend_from_slice(&(size % 4096).to_be_bytes());
                d.extend_from_slice(&(offset % 4096).to_be_bytes());
                d.extend_from_slice(&(k % 4).to_be_bytes());
                d.extend_from_slice(&(n % 5).to_be_bytes());
            } else {
                d.extend_from_slice(&0x4C43_3032u32.to_be_bytes());
                d.extend_from_slice(&size.to_be_bytes());
            }
            d.extend_from_slice(&body);
            let _ = r.push(addr(from), &d, &mut out);
            let _ = r.push(addr(from), &body, &mut out);
            prop_assert!(r.buffered_bytes() <= r.max_senders * 4096);
        }
    }
}

/// Runs `f` inside a network namespace of its own (loopback only, multicast on, a route for
/// 224.0.0.0/4 on lo; ecosystem.md §1.8), by re-running this test binary there with
/// `CTL_LCM_NETNS_CHILD=<test name>`. `None` (with the reason printed) if that is impossible.
fn in_own_netns(test: &str, env: &[(&str, &str)]) -> Option<std::process::Output> {
    let ns = format!("ctl_lcm_{}_{}", std::process::id(), test.len() % 1000);
    let setup = Command::new("ip").args(["netns", "add", &ns]).output();
    match setup {
        Ok(o) if o.status.success() => {}
        Ok(o) => {
            println!(
                "skipped: cannot create a network namespace (not root?): {}",
                String::from_utf8_lossy(&o.stderr).trim()
            );
            return None;
        }
        Err(e) => {
            println!("skipped: `ip` not available: {e}");
            return None;
        }
    }
    struct Del(String);
    impl Drop for Del {
        fn drop(&mut self) {
            let _ = Command::new("ip").args(["netns", "del", &self.0]).status();
        }
    }
    let _del = Del(ns.clone());
    let sh = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo";
    let ok = Command::new("ip")
        .args(["netns", "exec", &ns, "sh", "-c", sh])
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        println!("skipped: cannot set up loopback multicast in the namespace");
        return None;
    }
    let exe = std::env::current_exe().unwrap();
    let out = Command::new("ip")
        .args(["netns", "exec", &ns])
        .arg(exe)
        .args([test, "--exact", "--nocapture", "--test-threads=1"])
        .env("CTL_LCM_NETNS_CHILD", test)
        .envs(env.iter().copied())
        .output()
        .unwrap();
    Some(out)
}

fn is_child(test: &str) -> bool {
    std::env::var("CTL_LCM_NETNS_CHILD").is_ok_and(|t| t == test)
}

/// The udpm body run inside the namespace: a 250 kB message goes out as LC03 fragments and
/// comes back whole; small messages measure the publish → receive latency.
fn udpm_round_trip_body() {
    let url = "udpm://239.255.76.67:7667?ttl=0";
    // A poll (zero timeout) on a fresh provider returns at once with nothing. It once blocked
    // until the next datagram (the socket was blocking while cached as non-blocking), which
    // hung serve-sim's receive loop.
    let (tx, polled) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut c = Lcm::new(url).unwrap();
        let mut r = Received::default();
        let _ = tx.send(c.recv(Duration::ZERO, &mut r).unwrap());
    });
    let got = polled
        .recv_timeout(Duration::from_secs(2))
        .expect("a zero-timeout recv on a fresh udpm provider blocked");
    assert!(!got);
    let mut a = Lcm::new(url).unwrap();
    let mut b = Lcm::new(url).unwrap();
    let mut m = cassie_state();
    m.position = (0..15_000).map(|i| i as f64).collect();
    m.position_names = (0..15_000).map(|i| format!("q{i}")).collect();
    let payload = m.encode().unwrap();
    assert!(payload.len() > 3 * 65_507);
    let mut rx = Received::default();
    a.publish("SMALL", &vector_a()).unwrap();
    assert!(
        b.recv(Duration::from_secs(2), &mut rx).unwrap(),
        "short message not received"
    );
    assert_eq!(rx.channel, "SMALL");
    a.publish("BIG", &m).unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut got = false;
    while Instant::now() < deadline {
        if b.recv(Duration::from_millis(100), &mut rx).unwrap() && rx.channel == "BIG" {
            got = true;
            break;
        }
    }
    assert!(got, "fragmented message not received");
    assert_eq!(rx.data, payload);
    println!(
        "udpm: {} byte message in {} fragments: ok",
        payload.len(),
        payload.len().div_ceil(65_487)
    );
    // Latency: publish a Cassie state, receive it on the other instance.
    let s = cassie_state();
    let mut lat = Vec::new();
    for _ in 0..500 {
        let t0 = Instant::now();
        a.publish("STATE", &s).unwrap();
        loop {
            assert!(b.recv(Duration::from_millis(100), &mut rx).unwrap(), "lost");
            if rx.channel == "STATE" {
                break;
            }
        }
        lat.push(t0.elapsed().as_secs_f64());
    }
    lat.sort_by(f64::total_cmp);
    println!(
        "udpm: Cassie state publish -> receive latency p50 {:.1} µs, p99 {:.1} µs",
        lat[250] * 1e6,
        lat[495] * 1e6
    );
}

#[test]
fn udpm_fragmented_round_trip_in_own_netns() {
    const NAME: &str = "udpm_fragmented_round_trip_in_own_netns";
    if is_child(NAME) {
        udpm_round_trip_body();
        return;
    }
    let Some(out) = in_own_netns(NAME, &[]) else {
        return;
    };
    let text = String::from_utf8_lossy(&out.stdout);
    println!("{text}");
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("fragments: ok"), "{text}");
}

/// `tools/lcmtypes/*.lcm` (the message definitions `tools/drake_tray_robot.py` generates its
/// Python types from) are the schema's, byte for byte.
#[test]
fn the_committed_lcm_type_files_are_the_schema() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/lcmtypes");
    for t in [
        &schema::ROBOT_OUTPUT,
        &schema::ROBOT_INPUT,
        &schema::OBJECT_STATE,
    ] {
        let f = dir.join(format!("{}.lcm", t.name));
        let text = std::fs::read_to_string(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert_eq!(text, t.lcm_text(), "{}", f.display());
    }
}

/// Python `lcm` (PyPI, liblcm 1.5.3) with types generated by `lcm-gen --python` from
/// `schema::*.lcm_text()`: it reads a log `ctl` wrote, checks every field, and writes replies
/// that `ctl` decodes.
#[test]
fn interop_with_python_lcm_through_lcmlog() {
    let ok = Command::new("python3")
        .args(["-c", "import lcm"])
        .output()
        .is_ok_and(|o| o.status.success());
    let gen = Command::new("lcm-gen").arg("--version").output().is_ok();
    if !(ok && gen) {
        println!("skipped: Python `lcm` with lcm-gen not installed (pip install lcm)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for t in [
        &schema::ROBOT_OUTPUT,
        &schema::ROBOT_INPUT,
        &schema::OBJECT_STATE,
    ] {
        let f = dir.path().join(format!("{}.lcm", t.name));
        std::fs::write(&f, t.lcm_text()).unwrap();
        let st = Command::new("lcm-gen")
            .args(["--python", "--ppath"])
            .arg(dir.path())
            .arg(&f)
            .status()
            .unwrap();
        assert!(st.success());
    }
    let log = dir.path().join("ctl.lcmlog");
    let mut w = LogWriter::create(&log).unwrap();
    w.write(1, "ROBOT_STATE", &cassie_state().encode().unwrap())
        .unwrap();
    w.write(2, "ROBOT_INPUT", &vector_a().encode().unwrap())
        .unwrap();
    let tray = ObjectState {
        utime: 99,
        object_name: "tray".into(),
        position: vec![0.5, 0.5, 0.5, 0.5, 0.7, -0.1, 0.49],
        velocity: vec![0.1, 0.2, 0.3, -0.4, -0.5, -0.6],
    };
    w.write(3, "OBJECT_STATE", &tray.encode().unwrap()).unwrap();
    w.flush().unwrap();
    let reply = dir.path().join("py.lcmlog");
    let script = r#"
import sys, lcm
sys.path.insert(0, sys.argv[1])
from dairlib import lcmt_robot_output, lcmt_robot_input, lcmt_object_state
log = lcm.EventLog(sys.argv[2], "r")
evs = list(log)
s = lcmt_robot_output.decode(evs[0].data)
assert s.utime == 123456789 and s.num_positions == 23 and s.position_names[0] == "base_qw"
assert s.velocity_names[-1] == "toe_rightdot" and abs(s.imu_accel[2] - 9.81) < 1e-12
assert [round(x, 12) for x in s.position] == [round(i * 0.1, 12) for i in range(23)]
u = lcmt_robot_input.decode(evs[1].data)
assert list(u.effort_names) == ["hip", "knee"] and list(u.efforts) == [1.5, -0.25]
o = lcmt_object_state.decode(evs[2].data)
assert o.utime == 99 and o.object_name == "tray" and (o.num_positions, o.num_velocities) == (7, 6)
assert list(o.position) == [0.5, 0.5, 0.5, 0.5, 0.7, -0.1, 0.49]
assert list(o.velocity) == [0.1, 0.2, 0.3, -0.4, -0.5, -0.6]
out = lcm.EventLog(sys.argv[3], "w", overwrite=True)
r = lcmt_robot_input()
r.utime = 77; r.num_efforts = 3; r.effort_names = ["a", "bb", ""]; r.efforts = [1e-300, -0.0, 3.25]
out.write_event(5, "PY_INPUT", r.encode())
b = lcmt_object_state()
b.utime = 7; b.object_name = "box"; b.num_positions = 7; b.num_velocities = 6
b.position = [1.0, 0.0, 0.0, 0.0, 1.5, 2.5, -3.5]; b.velocity = [0.0, 0.0, 1e-9, 4.0, 5.0, 6.0]
out.write_event(6, "PY_OBJECT", b.encode())
out.close()
print("python ok")
"#;
    let o = Command::new("python3")
        .args(["-c", script])
        .arg(dir.path())
        .arg(&log)
        .arg(&reply)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let mut r = LogReader::open(&reply).unwrap();
    let ev = r.next_event().unwrap().unwrap();
    assert_eq!((ev.channel.as_str(), ev.timestamp), ("PY_INPUT", 5));
    let m = RobotInput::decode(&ev.data).unwrap();
    assert_eq!(m.utime, 77);
    assert_eq!(m.effort_names, strings(&["a", "bb", ""]));
    assert_eq!(m.efforts, vec![1e-300, -0.0, 3.25]);
    assert!(m.efforts[1].is_sign_negative());
    let ev = r.next_event().unwrap().unwrap();
    assert_eq!((ev.channel.as_str(), ev.timestamp), ("PY_OBJECT", 6));
    let b = ObjectState::decode(&ev.data).unwrap();
    assert_eq!((b.utime, b.object_name.as_str()), (7, "box"));
    assert_eq!(b.position, vec![1.0, 0.0, 0.0, 0.0, 1.5, 2.5, -3.5]);
    assert_eq!(b.velocity, vec![0.0, 0.0, 1e-9, 4.0, 5.0, 6.0]);
}

/// The udpm body of the Python interop test, inside the namespace: Python `lcm` (liblcm's C
/// UDPM provider) publishes `lcmt_robot_output` and answers each `lcmt_robot_input` from `ctl`
/// with one of its own; `ctl` decodes Python's messages and Python checks `ctl`'s, and a
/// fragmented (LC03) message goes each way.
fn python_udpm_body(gen_dir: &str) {
    let url = "udpm://239.255.76.67:7667?ttl=0";
    let mut lcm = Lcm::new(url).unwrap();
    let script = r#"
import sys, lcm, select
sys.path.insert(0, sys.argv[1])
from dairlib import lcmt_robot_output, lcmt_robot_input
lc = lcm.LCM("udpm://239.255.76.67:7667?ttl=0")
got = []
def on_input(ch, data):
    m = lcmt_robot_input.decode(data)
    got.append(m)
    r = lcmt_robot_output()
    r.utime = m.utime + 1; r.num_positions = len(m.efforts); r.num_velocities = 0; r.num_efforts = 0
    r.position_names = list(m.effort_names); r.position = [2 * x for x in m.efforts]
    r.velocity_names = []; r.velocity = []; r.effort_names = []; r.effort = []; r.imu_accel = [0.0, 0.0, 9.81]
    lc.publish("PY_STATE", r.encode())
lc.subscribe("CTL_INPUT", on_input)
print("ready", flush=True)
while len(got) < 2:
    if select.select([lc.fileno()], [], [], 10.0)[0]:
        lc.handle()
    else:
        sys.exit("timeout")
assert got[0].effort_names == ["hip", "knee"], got[0].effort_names
assert len(got[1].efforts) == 10000 and got[1].efforts[9999] == 9999.0
print("python udpm ok", flush=True)
"#;
    let mut py = Command::new("python3")
        .args(["-u", "-c", script, gen_dir])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = std::io::BufReader::new(py.stdout.take().unwrap());
    let mut line = String::new();
    std::io::BufRead::read_line(&mut out, &mut line).unwrap();
    assert_eq!(line.trim(), "ready");
    let mut big = vector_a();
    big.effort_names = (0..10_000).map(|i| format!("j{i}")).collect();
    big.efforts = (0..10_000).map(f64::from).collect();
    assert!(big.encode().unwrap().len() > 65_507);
    let mut rx = Received::default();
    for msg in [vector_a(), big] {
        lcm.publish("CTL_INPUT", &msg).unwrap();
        let deadline = Instant::now() + Duration::from_secs(5);
        let reply = loop {
            assert!(Instant::now() < deadline, "no reply from Python");
            if lcm.recv(Duration::from_millis(100), &mut rx).unwrap() && rx.channel == "PY_STATE" {
                break RobotOutput::decode(&rx.data).unwrap();
            }
        };
        assert_eq!(reply.utime, msg.utime + 1);
        assert_eq!(reply.position_names, msg.effort_names);
        let doubled: Vec<f64> = msg.efforts.iter().map(|x| 2.0 * x).collect();
        assert_eq!(reply.position, doubled);
    }
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut out, &mut rest).unwrap();
    assert!(py.wait().unwrap().success(), "{rest}");
    assert!(rest.contains("python udpm ok"), "{rest}");
    println!("python interop over udpm: ok");
}

#[test]
fn interop_with_python_lcm_over_udpm_in_own_netns() {
    const NAME: &str = "interop_with_python_lcm_over_udpm_in_own_netns";
    if let Ok(dir) = std::env::var("CTL_LCM_PY_TYPES") {
        if is_child(NAME) {
            python_udpm_body(&dir);
            return;
        }
    }
    let ok = Command::new("python3")
        .args(["-c", "import lcm"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !(ok && Command::new("lcm-gen").arg("--version").output().is_ok()) {
        println!("skipped: Python `lcm` with lcm-gen not installed (pip install lcm)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    for t in [&schema::ROBOT_OUTPUT, &schema::ROBOT_INPUT] {
        let f = dir.path().join(format!("{}.lcm", t.name));
        std::fs::write(&f, t.lcm_text()).unwrap();
        assert!(Command::new("lcm-gen")
            .args(["--python", "--ppath"])
            .arg(dir.path())
            .arg(&f)
            .status()
            .unwrap()
            .success());
    }
    let types = dir.path().display().to_string();
    let Some(out) = in_own_netns(NAME, &[("CTL_LCM_PY_TYPES", &types)]) else {
        return;
    };
    let text = String::from_utf8_lossy(&out.stdout);
    println!("{text}");
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("python interop over udpm: ok"), "{text}");
}
