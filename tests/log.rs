//! The run recorder (`ctl::log`): round trips through the `mcap` crate's reader, crash safety,
//! attachments, schema conformance of every message kind, and input errors.

use std::collections::BTreeMap;
use std::path::Path;

use ctl::log::{
    self, read_log, read_messages, topics, Channel, Compression, ContactSample, Contacts,
    Description, Event, FrameTransforms, FramesLayout, JointSample, JointStates, Json, JsonLayout,
    Level, LogError, Message, NamedValues, NamedValuesLayout, Names, Recorder, RecorderOptions,
    RobotDescription, State, StateLayout, StateSample, Time, TimeSample,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde_json::{json, Value};

// ------------------------------------------------------------------------------------------------
// a Cassie-sized robot: nq = 23, nv = 22, 10 actuators, 4 contacts, 25 links

const SIDES: [&str; 2] = ["left", "right"];
const LEG_JOINTS: [&str; 8] = [
    "hip_roll",
    "hip_yaw",
    "hip_pitch",
    "knee",
    "knee_joint",
    "ankle_joint",
    "ankle_spring_joint",
    "toe",
];
const MOTORS: [&str; 5] = ["hip_roll", "hip_yaw", "hip_pitch", "knee", "toe"];

fn joint_names() -> Vec<String> {
    SIDES
        .iter()
        .flat_map(|s| LEG_JOINTS.iter().map(move |j| format!("{j}_{s}")))
        .collect()
}

fn q_names() -> Vec<String> {
    let base = [
        "base_qw", "base_qx", "base_qy", "base_qz", "base_x", "base_y", "base_z",
    ];
    base.iter()
        .map(|s| s.to_string())
        .chain(joint_names())
        .collect()
}

fn v_names() -> Vec<String> {
    let base = [
        "base_wx", "base_wy", "base_wz", "base_vx", "base_vy", "base_vz",
    ];
    let joints = joint_names().into_iter().map(|j| format!("{j}dot"));
    base.iter().map(|s| s.to_string()).chain(joints).collect()
}

fn actuator_names() -> Vec<String> {
    SIDES
        .iter()
        .flat_map(|s| MOTORS.iter().map(move |m| format!("{m}_{s}_motor")))
        .collect()
}

fn contact_names() -> Vec<String> {
    SIDES
        .iter()
        .flat_map(|s| ["front", "rear"].map(|e| format!("toe_{s}_{e}")))
        .collect()
}

/// 25 link frames: pelvis under world, then 12 links per leg in a chain.
fn frame_pairs() -> Vec<(String, String)> {
    let mut pairs = vec![("world".to_string(), "pelvis".to_string())];
    for s in SIDES {
        let mut parent = "pelvis".to_string();
        for l in 0..12 {
            let child = format!("{s}_link_{l}");
            pairs.push((parent, child.clone()));
            parent = child;
        }
    }
    pairs
}

struct Channels {
    time: Channel<Time>,
    state: Channel<State>,
    commanded: Channel<NamedValues>,
    applied: Channel<NamedValues>,
    contacts: Channel<Contacts>,
    tf: Channel<FrameTransforms>,
    joints: Channel<JointStates>,
    events: Channel<log::Log>,
    description: Channel<RobotDescription>,
}

fn register(rec: &mut Recorder, tf_period: f64) -> Channels {
    Channels {
        time: rec.channel(topics::TIME, ()).expect("time"),
        state: rec
            .channel(
                topics::STATE,
                StateLayout::new(&q_names(), &v_names()).expect("layout"),
            )
            .expect("state"),
        commanded: rec
            .channel(
                topics::TORQUE_COMMANDED,
                NamedValuesLayout::torques(&actuator_names()).expect("layout"),
            )
            .expect("commanded"),
        applied: rec
            .channel(
                topics::TORQUE_APPLIED,
                NamedValuesLayout::torques(&actuator_names()).expect("layout"),
            )
            .expect("applied"),
        contacts: rec
            .channel(
                topics::CONTACTS,
                Names::new(&contact_names()).expect("layout"),
            )
            .expect("contacts"),
        tf: rec
            .channel_with_period(
                topics::TF,
                FramesLayout::new(&frame_pairs()).expect("layout"),
                tf_period,
            )
            .expect("tf"),
        joints: rec
            .channel_with_period(
                topics::JOINT_STATES,
                Names::new(&joint_names()).expect("layout"),
                tf_period,
            )
            .expect("joints"),
        events: rec.channel(topics::EVENTS, ()).expect("events"),
        description: rec
            .channel(topics::ROBOT_DESCRIPTION, ())
            .expect("description"),
    }
}

/// Smooth signals with full-precision digits, so the compressed size is realistic.
struct Signals {
    q: Vec<f64>,
    v: Vec<f64>,
    u_cmd: Vec<f64>,
    u: Vec<f64>,
    contacts: Vec<ContactSample>,
    poses: Vec<Isometry3<f64>>,
}

impl Signals {
    fn new() -> Self {
        Self {
            q: vec![0.0; 23],
            v: vec![0.0; 22],
            u_cmd: vec![0.0; 10],
            u: vec![0.0; 10],
            contacts: vec![
                ContactSample {
                    active: false,
                    position: Vector3::zeros(),
                    normal: Vector3::z(),
                    force: Vector3::zeros(),
                    distance: 0.0,
                };
                4
            ],
            poses: vec![Isometry3::identity(); 25],
        }
    }

    fn at(&mut self, t: f64) {
        let wave = |i: usize, a: f64| a * (t * (1.0 + 0.37 * i as f64)).sin();
        for (i, q) in self.q.iter_mut().enumerate() {
            *q = 0.3 + wave(i, 0.1);
        }
        for (i, v) in self.v.iter_mut().enumerate() {
            *v = wave(i + 3, 2.0);
        }
        for (i, (c, u)) in self.u_cmd.iter_mut().zip(&mut self.u).enumerate() {
            *c = wave(i + 5, 40.0);
            *u = 0.98 * *c;
        }
        for (i, c) in self.contacts.iter_mut().enumerate() {
            c.active = i % 2 == 0 || t > 0.05;
            c.position = Vector3::new(wave(i, 0.2), 0.1 + wave(i + 1, 0.01), wave(i, 1e-4));
            c.force = Vector3::new(wave(i, 5.0), wave(i + 2, 5.0), 80.0 + wave(i, 20.0));
            c.distance = wave(i + 4, 1e-4);
        }
        for (i, x) in self.poses.iter_mut().enumerate() {
            *x = Isometry3::from_parts(
                Translation3::new(wave(i, 0.1), wave(i + 1, 0.1), 0.05 + wave(i + 2, 0.1)),
                UnitQuaternion::from_euler_angles(wave(i, 0.3), wave(i + 1, 0.3), wave(i, 0.1)),
            );
        }
    }
}

const URDF: &str = r#"<?xml version="1.0"?>
<robot name="tiny"><link name="pelvis"/><link name="left_link_0"/>
<joint name="hip" type="revolute"><parent link="pelvis"/><child link="left_link_0"/>
<axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="10" velocity="5"/></joint></robot>
"#;

/// Writes `steps` steps of 1 ms (t = 1 ms .. steps ms), everything a run logs. Returns the
/// recorder unfinished.
fn run(path: &Path, options: RecorderOptions, steps: u64, tf_period: f64) -> Recorder {
    let mut rec = Recorder::create(path, options).expect("create");
    let ch = register(&mut rec, tf_period);
    rec.attach("robot.urdf", "application/xml", URDF.as_bytes())
        .expect("attach");
    rec.metadata(
        "ctl_run",
        &BTreeMap::from([("seed".to_string(), "7".to_string())]),
    )
    .expect("metadata");
    rec.write(&ch.description, 0.0, Description::urdf(URDF))
        .expect("description");
    rec.write(&ch.events, 0.0, Event::new(Level::Info, "sim", "start"))
        .expect("event");

    let mut s = Signals::new();
    for k in 1..=steps {
        let t = k as f64 * 1e-3;
        s.at(t);
        rec.write(&ch.time, t, TimeSample { step: k, wall: 0.0 })
            .expect("time");
        rec.write(&ch.state, t, StateSample { q: &s.q, v: &s.v })
            .expect("state");
        rec.write(&ch.commanded, t, &s.u_cmd).expect("commanded");
        rec.write(&ch.applied, t, &s.u).expect("applied");
        rec.write(&ch.contacts, t, &s.contacts).expect("contacts");
        if rec.due(&ch.tf, t).expect("due") {
            assert!(rec.write(&ch.tf, t, &s.poses).expect("tf"));
        }
        let joints = JointSample {
            position: &s.q[7..],
            velocity: Some(&s.v[6..]),
            effort: None,
        };
        rec.write(&ch.joints, t, joints).expect("joints");
    }
    let end = steps as f64 * 1e-3;
    rec.write(&ch.events, end, Event::new(Level::Info, "sim", "end"))
        .expect("event");
    rec
}

fn count(report: &log::LogReport, topic: &str) -> u64 {
    report.channel(topic).map_or(0, |c| c.message_count)
}

// ------------------------------------------------------------------------------------------------
// round trips

#[test]
fn short_run_reads_back_with_channels_schemas_counts_and_end_time() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let stats = run(&path, RecorderOptions::default(), 100, 0.01)
        .finish()
        .expect("finish");

    let report = read_log(&path).expect("read");
    assert!(report.finished, "stopped: {:?}", report.stopped);
    let expected = [
        (topics::TIME, "ctl.Time", 100),
        (topics::STATE, "ctl.State", 100),
        (topics::TORQUE_COMMANDED, "ctl.Torques", 100),
        (topics::TORQUE_APPLIED, "ctl.Torques", 100),
        (topics::CONTACTS, "ctl.Contacts", 100),
        // decimated to one per 10 ms window: t = 1, 10, 20, ..., 100 ms
        (topics::TF, "foxglove.FrameTransforms", 11),
        (topics::JOINT_STATES, "foxglove.JointStates", 11),
        (topics::EVENTS, "foxglove.Log", 2),
        (topics::ROBOT_DESCRIPTION, "foxglove.RobotDescription", 1),
    ];
    assert_eq!(report.channels.len(), expected.len());
    for (topic, schema, n) in expected {
        let c = report
            .channel(topic)
            .unwrap_or_else(|| panic!("no channel {topic}"));
        assert_eq!(c.schema_name, schema, "{topic}");
        assert_eq!(c.schema_encoding, "jsonschema", "{topic}");
        assert_eq!(c.message_encoding, "json", "{topic}");
        assert_eq!(c.message_count, n, "{topic}");
        let schema: Value = serde_json::from_slice(&c.schema).expect("schema is JSON");
        assert_eq!(schema["type"], "object", "{topic}");
    }
    let total: u64 = expected.iter().map(|e| e.2).sum();
    assert_eq!(report.message_count, total);
    assert_eq!(stats.messages, total);

    // the last message's time is the run's end time, 100 ms
    assert_eq!(report.last_log_time, Some(100_000_000));
    assert_eq!(stats.end_time_ns, Some(100_000_000));
    assert_eq!(
        report.channel(topics::TIME).and_then(|c| c.last_log_time),
        Some(100_000_000)
    );
    assert_eq!(
        report.channel(topics::TF).and_then(|c| c.last_log_time),
        Some(100_000_000)
    );

    // names travel with the channel
    let state = report.channel(topics::STATE).expect("state");
    let names: Vec<String> = serde_json::from_str(&state.metadata["q_names"]).expect("names");
    assert_eq!(names, q_names());
    assert_eq!(report.metadata[0].0, "ctl_run");
    assert_eq!(report.metadata[0].1["seed"], "7");
    assert_eq!(stats.bytes, std::fs::metadata(&path).expect("stat").len());
}

#[test]
fn messages_decode_to_the_values_written() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    run(&path, RecorderOptions::default(), 20, 0.01)
        .finish()
        .expect("finish");

    let mut s = Signals::new();
    s.at(0.02);
    let state = read_messages(&path, topics::STATE).expect("read");
    let last = state.last().expect("a state message");
    assert_eq!(last.log_time, 20_000_000);
    for (name, q) in q_names().iter().zip(&s.q) {
        assert_eq!(
            last.value["q"][name].as_f64(),
            Some(*q),
            "{name}: exact round trip"
        );
    }
    let tf = read_messages(&path, topics::TF).expect("read");
    let first = &tf[0].value["transforms"][0];
    assert_eq!(first["parent_frame_id"], "world");
    assert_eq!(first["child_frame_id"], "pelvis");
    assert_eq!(first["timestamp"], json!({ "sec": 0, "nsec": 1_000_000 }));
    let time = read_messages(&path, topics::TIME).expect("read");
    assert_eq!(
        time[19].value,
        json!({ "t": 0.02, "wall": 0.0, "step": 20 })
    );
}

#[test]
fn urdf_attachment_and_robot_description_round_trip() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    run(&path, RecorderOptions::default(), 5, 0.01)
        .finish()
        .expect("finish");

    let report = read_log(&path).expect("read");
    assert_eq!(report.attachments.len(), 1);
    let a = &report.attachments[0];
    assert_eq!(
        (a.name.as_str(), a.media_type.as_str()),
        ("robot.urdf", "application/xml")
    );
    assert_eq!(a.data, URDF.as_bytes());

    let description = read_messages(&path, topics::ROBOT_DESCRIPTION).expect("read");
    let value = &description[0].value;
    assert_eq!(value["format"], "urdf");
    let data = value["data"].as_str().expect("base64 string");
    assert_eq!(base64_decode(data), URDF.as_bytes());
}

#[test]
fn killed_writer_leaves_a_log_readable_up_to_the_last_flushed_chunk() {
    let dir = tempfile::tempdir().expect("tempdir");
    for background in [false, true] {
        let path = dir.path().join(format!("run-{background}.mcap"));
        let options = RecorderOptions {
            flush_period: 0.05,
            background,
            ..RecorderOptions::default()
        };
        // chunks close before the steps at t = 50 ms and 100 ms; steps 100..120 ms are in the
        // open chunk, lost with the process
        let mut rec = run(&path, options, 120, 0.01);
        // the writer thread has taken everything in (so the test does not race it)
        rec.sync().expect("sync");
        // a kill: no finish, no drop, the open chunk and the file buffer are never written
        std::mem::forget(rec);

        let report = read_log(&path).expect("read");
        assert!(!report.finished);
        assert!(report.stopped.is_some());
        // whole steps: every per-step channel stops at 99 ms
        for topic in [
            topics::TIME,
            topics::STATE,
            topics::TORQUE_APPLIED,
            topics::CONTACTS,
        ] {
            assert_eq!(count(&report, topic), 99, "{topic}");
        }
        assert_eq!(count(&report, topics::TF), 10);
        assert_eq!(report.last_log_time, Some(99_000_000));
        assert_eq!(report.attachments.len(), 1);
        assert_eq!(report.channels.len(), 9);
        let contacts = read_messages(&path, topics::CONTACTS).expect("read");
        assert_eq!(contacts.len(), 99);
    }
}

#[test]
fn a_file_cut_anywhere_reads_back_a_prefix() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let options = RecorderOptions {
        flush_period: 0.01,
        ..RecorderOptions::default()
    };
    run(&path, options, 60, 0.01).finish().expect("finish");
    let bytes = std::fs::read(&path).expect("read");
    let full = read_log(&path).expect("read").message_count;

    let cut_path = dir.path().join("cut.mcap");
    let mut previous = 0;
    for cut in (0..bytes.len()).step_by(bytes.len() / 97) {
        std::fs::write(&cut_path, &bytes[..cut]).expect("write");
        let report = read_log(&cut_path).expect("a cut file is not an error");
        assert!(!report.finished, "cut at {cut}");
        assert!(
            report.message_count >= previous,
            "cut at {cut}: fewer messages than before"
        );
        assert!(report.message_count <= full);
        previous = report.message_count;
    }
    assert!(previous > 0, "the cuts near the end keep messages");
}

#[test]
fn dropping_an_unfinished_recorder_finishes_the_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    drop(run(&path, RecorderOptions::default(), 30, 0.01));
    let report = read_log(&path).expect("read");
    assert!(report.finished, "stopped: {:?}", report.stopped);
    assert_eq!(count(&report, topics::TIME), 30);
}

#[test]
fn the_same_run_gives_the_same_bytes_with_every_compression_and_writer() {
    let dir = tempfile::tempdir().expect("tempdir");
    for compression in [Compression::Zstd, Compression::Lz4, Compression::None] {
        let options = |background| RecorderOptions {
            compression,
            flush_period: 0.02,
            background,
            ..RecorderOptions::default()
        };
        let mut files = Vec::new();
        for background in [true, true, false] {
            let path = dir.path().join(format!("run-{}.mcap", files.len()));
            run(&path, options(background), 50, 0.01)
                .finish()
                .expect("finish");
            let report = read_log(&path).expect("read");
            assert!(
                report.finished && count(&report, topics::STATE) == 50,
                "{compression:?}"
            );
            files.push(std::fs::read(&path).expect("read"));
        }
        assert_eq!(files[0], files[1], "{compression:?}: two runs");
        assert_eq!(
            files[0], files[2],
            "{compression:?}: writer thread vs inline"
        );
    }
}

#[test]
fn small_chunks_close_by_size() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let options = RecorderOptions {
        chunk_bytes: 4096,
        ..RecorderOptions::default()
    };
    let stats = run(&path, options, 100, 0.01).finish().expect("finish");
    // ~5 kB of messages per step
    assert!(stats.chunks >= 50, "{} chunks", stats.chunks);
    assert_eq!(count(&read_log(&path).expect("read"), topics::STATE), 100);
}

/// Bytes per simulated second of a Cassie-sized log at 1 kHz with /tf and /joint_states at
/// 100 Hz, printed for the record (`cargo test --release -- --nocapture bytes_per`).
#[test]
fn bytes_per_simulated_second_of_a_cassie_sized_log() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (compression, level) in [
        (Compression::Zstd, 1),
        (Compression::Zstd, 3),
        (Compression::Lz4, 0),
    ] {
        let path = dir.path().join("run.mcap");
        let options = RecorderOptions {
            compression,
            compression_level: level,
            ..RecorderOptions::default()
        };
        let stats = run(&path, options, 2000, 0.01).finish().expect("finish");
        let per_second = stats.bytes as f64 / 2.0;
        println!(
            "{compression:?} level {level}: {:.0} kB per simulated second",
            per_second / 1e3
        );
        assert!(per_second < 4e6, "{compression:?}: {per_second} B/s");
    }
}

// ------------------------------------------------------------------------------------------------
// schemas

/// Checks `value` against the subset of JSON Schema the recorder uses; also rejects fields the
/// schema does not declare, so every field is known to Foxglove.
fn conforms(schema: &Value, value: &Value, at: &str) -> Result<(), String> {
    if let Some(ty) = schema.get("type").and_then(Value::as_str) {
        let ok = match ty {
            "object" => value.is_object(),
            "array" => value.is_array(),
            "number" => value.is_number(),
            "integer" => value.is_u64() || value.is_i64(),
            "string" => value.is_string(),
            "boolean" => value.is_boolean(),
            other => return Err(format!("{at}: unknown schema type {other}")),
        };
        if !ok {
            return Err(format!("{at}: expected {ty}, got {value}"));
        }
    }
    if let Some(min) = schema.get("minimum").and_then(Value::as_f64) {
        if value.as_f64().is_some_and(|x| x < min) {
            return Err(format!("{at}: {value} < {min}"));
        }
    }
    if let Some(max) = schema.get("maximum").and_then(Value::as_f64) {
        if value.as_f64().is_some_and(|x| x > max) {
            return Err(format!("{at}: {value} > {max}"));
        }
    }
    if let Some(options) = schema.get("oneOf").and_then(Value::as_array) {
        if !options.iter().any(|o| o.get("const") == Some(value)) {
            return Err(format!("{at}: {value} is none of the allowed values"));
        }
    }
    if let Some(object) = value.as_object() {
        let empty = serde_json::Map::new();
        let properties = schema
            .get("properties")
            .and_then(Value::as_object)
            .unwrap_or(&empty);
        for required in schema
            .get("required")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
        {
            let key = required.as_str().ok_or(format!("{at}: bad required"))?;
            if !object.contains_key(key) {
                return Err(format!("{at}: missing required `{key}`"));
            }
        }
        for (key, field) in object {
            let sub = properties
                .get(key)
                .ok_or(format!("{at}: undeclared field `{key}`"))?;
            conforms(sub, field, &format!("{at}.{key}"))?;
        }
    }
    if let (Some(items), Some(array)) = (schema.get("items"), value.as_array()) {
        for (i, item) in array.iter().enumerate() {
            conforms(items, item, &format!("{at}[{i}]"))?;
        }
    }
    Ok(())
}

fn encoded<M: Message>(layout: &M::Layout, t_ns: u64, data: M::Data<'_>) -> Value {
    let mut out = Vec::new();
    M::encode(layout, t_ns, data, &mut out).expect("encode");
    serde_json::from_slice(&out).expect("valid JSON")
}

fn assert_conforms<M: Message>(layout: &M::Layout, value: &Value, schema_name: &str) {
    let schema = M::schema(layout);
    assert_eq!(M::schema_name(layout), schema_name);
    assert_eq!(schema["title"], schema_name);
    assert_eq!(schema["type"], "object", "Foxglove needs an object schema");
    if let Err(e) = conforms(&schema, value, schema_name) {
        panic!("{e}\nvalue: {value}");
    }
}

#[test]
fn every_message_kind_conforms_to_its_schema() {
    let t_ns = 1_234_567_890;
    let mut s = Signals::new();
    s.at(1.2);

    assert_conforms::<Time>(
        &(),
        &encoded::<Time>(&(), t_ns, TimeSample { step: 3, wall: 0.5 }),
        "ctl.Time",
    );

    let state = StateLayout::new(&q_names(), &v_names()).expect("layout");
    let value = encoded::<State>(&state, t_ns, StateSample { q: &s.q, v: &s.v });
    assert_conforms::<State>(&state, &value, "ctl.State");
    assert_eq!(value["q"].as_object().map(|o| o.len()), Some(23));
    assert_eq!(value["v"].as_object().map(|o| o.len()), Some(22));

    let torques = NamedValuesLayout::torques(&actuator_names()).expect("layout");
    let value = encoded::<NamedValues>(&torques, t_ns, &s.u);
    assert_conforms::<NamedValues>(&torques, &value, "ctl.Torques");
    assert_eq!(value["knee_left_motor"].as_f64(), Some(s.u[3]));

    let contacts = Names::new(&contact_names()).expect("layout");
    let value = encoded::<Contacts>(&contacts, t_ns, &s.contacts);
    assert_conforms::<Contacts>(&contacts, &value, "ctl.Contacts");
    assert_eq!(value["contacts"][2]["name"], "toe_right_front");

    let frames = FramesLayout::new(&frame_pairs()).expect("layout");
    let value = encoded::<FrameTransforms>(&frames, t_ns, &s.poses);
    assert_conforms::<FrameTransforms>(&frames, &value, "foxglove.FrameTransforms");
    let x = &value["transforms"][3];
    assert_eq!(x["timestamp"], json!({ "sec": 1, "nsec": 234_567_890 }));
    let q = s.poses[3].rotation;
    assert_eq!(x["rotation"]["w"].as_f64(), Some(q.w));
    assert_eq!(x["rotation"]["x"].as_f64(), Some(q.i));
    assert_eq!(
        x["translation"]["z"].as_f64(),
        Some(s.poses[3].translation.z)
    );

    let joints = Names::new(&joint_names()).expect("layout");
    let mut effort = vec![1.5; 16];
    effort[2] = f64::NAN;
    let data = JointSample {
        position: &s.q[7..],
        velocity: Some(&s.v[6..]),
        effort: Some(&effort),
    };
    let value = encoded::<JointStates>(&joints, t_ns, data);
    assert_conforms::<JointStates>(&joints, &value, "foxglove.JointStates");
    assert!(
        value["joints"][2].get("effort").is_none(),
        "NaN is written as absent"
    );
    assert_eq!(value["joints"][3]["effort"], 1.5);

    let event = Event {
        file: "sim.rs",
        line: 12,
        ..Event::new(Level::Error, "sim", "fault \"x\"")
    };
    let value = encoded::<log::Log>(&(), t_ns, event);
    assert_conforms::<log::Log>(&(), &value, "foxglove.Log");
    assert_eq!(value["level"], 4);
    assert_eq!(value["message"], "fault \"x\"");

    let value = encoded::<RobotDescription>(&(), t_ns, Description::urdf(URDF));
    assert_conforms::<RobotDescription>(&(), &value, "foxglove.RobotDescription");

    #[derive(serde::Serialize)]
    struct Osc {
        cost: f64,
        iterations: u32,
    }
    let layout = JsonLayout::new(
        "ctl.Osc",
        json!({
            "title": "ctl.Osc",
            "type": "object",
            "properties": { "cost": { "type": "number" }, "iterations": { "type": "integer" } },
            "required": ["cost", "iterations"],
        }),
    )
    .expect("layout");
    let value = encoded::<Json<Osc>>(
        &layout,
        t_ns,
        &Osc {
            cost: 2.5,
            iterations: 7,
        },
    );
    assert_conforms::<Json<Osc>>(&layout, &value, "ctl.Osc");
}

// ------------------------------------------------------------------------------------------------
// input errors

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut rec =
        Recorder::create(dir.path().join("run.mcap"), RecorderOptions::default()).expect("create");
    let torques = rec
        .channel::<NamedValues>(
            "/u",
            NamedValuesLayout::torques(&["a", "b"]).expect("layout"),
        )
        .expect("channel");

    // wrong length names the topic and field
    match rec.write(&torques, 0.0, &[1.0]) {
        Err(LogError::Length {
            topic,
            expected: 2,
            found: 1,
            ..
        }) => assert_eq!(topic, "/u"),
        other => panic!("expected a length error, got {other:?}"),
    }
    // bad times
    for t in [-1.0, f64::NAN, f64::INFINITY, 1e12] {
        assert!(
            matches!(rec.write(&torques, t, &[1.0, 2.0]), Err(LogError::Time(_))),
            "{t}"
        );
    }
    // topics and names
    let again = rec.channel::<NamedValues>("/u", NamedValuesLayout::torques(&["c"]).expect("l"));
    assert!(matches!(again, Err(LogError::Topic(_))));
    assert!(matches!(
        rec.channel::<Time>("", ()),
        Err(LogError::Topic(_))
    ));
    assert!(matches!(
        NamedValuesLayout::torques(&["a", "a"]),
        Err(LogError::Layout(_))
    ));
    assert!(matches!(
        StateLayout::new(&["x", ""], &["y"]),
        Err(LogError::Layout(_))
    ));
    assert!(matches!(
        FramesLayout::new(&[("a", "b"), ("c", "b")]),
        Err(LogError::Layout(_))
    ));
    assert!(matches!(
        FramesLayout::new(&[("a", "a")]),
        Err(LogError::Layout(_))
    ));
    assert!(matches!(
        JsonLayout::new("x", json!({ "type": "array" })),
        Err(LogError::Layout(_))
    ));
    let negative = rec.channel_with_period::<Time>("/t", (), -0.1);
    assert!(matches!(negative, Err(LogError::Options(_))));

    // a handle from another recorder
    let mut other = Recorder::create(dir.path().join("other.mcap"), RecorderOptions::default())
        .expect("create");
    let foreign = other.channel::<Time>("/time", ()).expect("channel");
    let sample = TimeSample { step: 0, wall: 0.0 };
    assert!(matches!(
        rec.write(&foreign, 0.0, sample),
        Err(LogError::ForeignChannel(_))
    ));

    // options
    for options in [
        RecorderOptions {
            chunk_bytes: 0,
            ..RecorderOptions::default()
        },
        RecorderOptions {
            flush_period: 0.0,
            ..RecorderOptions::default()
        },
        RecorderOptions {
            flush_period: f64::NAN,
            ..RecorderOptions::default()
        },
    ] {
        let r = Recorder::create(dir.path().join("bad.mcap"), options);
        assert!(matches!(r, Err(LogError::Options(_))));
    }
    let missing = Recorder::create(
        dir.path().join("no/such/dir/run.mcap"),
        RecorderOptions::default(),
    );
    assert!(matches!(missing, Err(LogError::Io { .. })));
    assert!(matches!(
        read_log(dir.path().join("absent.mcap")),
        Err(LogError::Io { .. })
    ));

    // the good write still works after the errors, and the file is valid
    assert!(rec.write(&torques, 0.5, &[1.0, 2.0]).expect("write"));
    let path = rec.path().to_path_buf();
    rec.finish().expect("finish");
    let report = read_log(path).expect("read");
    assert!(report.finished);
    assert_eq!(count(&report, "/u"), 1);
}

/// A disk that fills up mid-run (here /dev/full, where every write fails with ENOSPC) is an
/// error that names the file and keeps the system's reason, from `write` or at the latest from
/// `finish`, with the writer thread and without it; never a panic or a hang.
#[cfg(target_os = "linux")]
#[test]
fn a_full_disk_is_an_error_naming_the_file() {
    let full = Path::new("/dev/full");
    if !full.exists() {
        eprintln!("skipped: no /dev/full on this machine");
        return;
    }
    for background in [false, true] {
        let options = RecorderOptions {
            background,
            chunk_bytes: 1 << 12,
            ..RecorderOptions::default()
        };
        // Creating succeeds: the header waits in the file's buffer.
        let mut rec = Recorder::create(full, options).expect("create");
        let layout = NamedValuesLayout::torques(&["a", "b"]).expect("layout");
        let u = rec.channel::<NamedValues>("/u", layout).expect("channel");
        let mut first = None;
        for k in 0..20_000 {
            if let Err(e) = rec.write(&u, k as f64 * 1e-3, &[k as f64, 1.0]) {
                first = Some(e);
                break;
            }
        }
        let finish = rec.finish();
        assert!(finish.is_err(), "background {background}: finish succeeded");
        // One of the two (the writer thread's error may surface only at finish) names the
        // file and says why.
        let text = first.map_or_else(|| finish.unwrap_err().to_string(), |e| e.to_string());
        assert!(
            text.contains("/dev/full") && text.contains("No space left on device"),
            "background {background}: {text}"
        );
    }
}

#[test]
fn decimated_channels_keep_one_message_per_period() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let mut rec = Recorder::create(&path, RecorderOptions::default()).expect("create");
    let every = rec.channel::<Time>("/every", ()).expect("channel");
    let tenth = rec
        .channel_with_period::<Time>("/tenth", (), 0.01)
        .expect("channel");
    let mut kept = 0;
    for k in 0..1000u64 {
        let t = k as f64 * 1e-3;
        let due = rec.due(&tenth, t).expect("due");
        let sample = TimeSample { step: k, wall: 0.0 };
        assert_eq!(rec.write(&tenth, t, sample).expect("write"), due);
        kept += u64::from(due);
        rec.write(&every, t, sample).expect("write");
    }
    assert_eq!(kept, 100);
    rec.finish().expect("finish");
    let report = read_log(&path).expect("read");
    assert_eq!(count(&report, "/tenth"), 100);
    assert_eq!(count(&report, "/every"), 1000);
    let times: Vec<u64> = read_messages(&path, "/tenth")
        .expect("read")
        .iter()
        .map(|m| m.log_time)
        .collect();
    assert!(
        times.windows(2).all(|w| w[1] - w[0] == 10_000_000),
        "{times:?}"
    );
}

#[test]
fn a_recorder_can_move_to_another_thread() {
    fn is_send<T: Send>() {}
    is_send::<Recorder>();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let rec = Recorder::create(&path, RecorderOptions::default()).expect("create");
    let stats = std::thread::spawn(move || {
        let mut rec = rec;
        let ch = rec.channel::<Time>(topics::TIME, ()).expect("channel");
        rec.write(&ch, 0.25, TimeSample { step: 1, wall: 0.0 })
            .expect("write");
        rec.finish().expect("finish")
    })
    .join()
    .expect("join");
    assert_eq!(stats.end_time_ns, Some(250_000_000));
}

// ------------------------------------------------------------------------------------------------

fn base64_decode(s: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let mut out = Vec::new();
    for group in s.as_bytes().chunks(4) {
        let n = group
            .iter()
            .take_while(|&&c| c != b'=')
            .fold((0u32, 0), |(acc, k), &c| {
                (acc | u32::from(value(c)) << (18 - 6 * k), k + 1)
            });
        let bytes = [(n.0 >> 16) as u8, (n.0 >> 8) as u8, n.0 as u8];
        out.extend_from_slice(&bytes[..n.1 - 1]);
    }
    out
}
