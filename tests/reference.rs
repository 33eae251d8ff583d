//! Reference trajectories end to end: the converted files of `tasks/trajectories/` against the
//! source numbers (a copied excerpt in `tests/fixtures/trajectories/`), the Cassie jumps'
//! floating base (unit quaternion, ω from the quaternion derivative = the stored `base_w*`
//! rows), the five-link gait's period, stance and impacts, maps to the robot models, and
//! `ctl convert-trajectory` on good and bad input.

use ctl::reference::convert::{convert_dairlib_file, ConvertOptions};
use ctl::reference::{Leg, PeriodicGait, StateSample, Trajectory, FIVE_LINK_JOINTS};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn fixture() -> PathBuf {
    root().join("tests/fixtures/trajectories/rabbit_walking_excerpt.json")
}

fn load(name: &str) -> Trajectory {
    Trajectory::load(&root().join("tasks/trajectories").join(name)).expect("loads")
}

const JUMPS: [&str; 4] = [
    "cassie_jump.json",
    "cassie_long_jump.json",
    "cassie_box_jump.json",
    "cassie_down_jump.json",
];

/// One block of the decoded dairlib source.
struct Block {
    names: Vec<String>,
    time: Vec<f64>,
    data: Vec<Vec<f64>>,
}

fn source_block(src: &serde_json::Value, name: &str) -> Block {
    let b = &src["trajectories"][name];
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    Block {
        names: b["datatypes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap().to_string())
            .collect(),
        time: b["time"].as_array().unwrap().iter().map(f).collect(),
        data: b["data"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r.as_array().unwrap().iter().map(f).collect())
            .collect(),
    }
}

#[test]
fn rabbit_walk_reproduces_the_source_bit_for_bit() {
    let src: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixture()).unwrap()).unwrap();
    let traj = load("rabbit_walk.json");
    assert_eq!(traj.modes().len(), 3);
    let names: Vec<&str> = traj.modes().iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["left_stance", "right_stance", "left_stance"]);
    assert_eq!(
        traj.switch_times(),
        [0.17161250633786598, 0.6732919706736951]
    );
    assert_eq!(traj.impact_times(), traj.switch_times());
    let mut checked = 0;
    for k in 0..3 {
        let s = source_block(&src, &format!("state_traj{k}"));
        let d = source_block(&src, &format!("state_derivative_traj{k}"));
        assert_eq!(traj.modes()[k].times(), s.time.as_slice());
        for (i, name) in s.names.iter().enumerate() {
            let c = traj.coordinate(name).unwrap();
            let di = d.names.iter().position(|n| n == name).unwrap();
            for (j, &t) in s.time.iter().enumerate() {
                let e = traj.eval_in_mode(k, c, t);
                assert_eq!(
                    e.y.to_bits(),
                    s.data[i][j].to_bits(),
                    "{name} mode {k} knot {j}"
                );
                assert_eq!(
                    e.ydot.to_bits(),
                    d.data[di][j].to_bits(),
                    "d {name} {k} {j}"
                );
                // The mode at t is this one except at its last knot (the next mode's start).
                if j + 1 < s.time.len() || k == 2 {
                    assert_eq!(traj.eval(c, t).y.to_bits(), s.data[i][j].to_bits());
                }
                checked += 1;
            }
        }
        // Forces at their knots.
        let f = source_block(&src, &format!("force_vars{k}"));
        let hold = traj.modes()[k].forces().unwrap();
        for (i, row) in f.data.iter().enumerate() {
            for (j, &x) in row.iter().enumerate() {
                assert_eq!(hold.eval(i, f.time[j]).0.to_bits(), x.to_bits());
            }
        }
    }
    assert_eq!(checked, 3 * 14 * 10);
    // Inputs: every knot of input_traj, in the source's order by name.
    let u = source_block(&src, "input_traj");
    let map = traj.input_map(&u.names).unwrap();
    let mut out = vec![0.0; map.len()];
    for (j, &t) in u.time.iter().enumerate() {
        traj.eval_inputs(&map, t, &mut out);
        for (i, &x) in out.iter().enumerate() {
            assert_eq!(x.to_bits(), u.data[i][j].to_bits(), "{} at {t}", u.names[i]);
        }
    }
}

#[test]
fn converting_the_fixture_gives_the_shipped_rabbit_file() {
    let options = ConvertOptions {
        name: "rabbit_walk".into(),
        ..Default::default()
    };
    let converted = convert_dairlib_file(&fixture(), &options).unwrap();
    let shipped =
        ctl::reference::TrajectoryFile::read(&root().join("tasks/trajectories/rabbit_walk.json"))
            .unwrap();
    assert_eq!(converted.modes, shipped.modes);
    assert_eq!(converted.switch_times, shipped.switch_times);
    assert_eq!(converted.impact_times, shipped.impact_times);
    assert_eq!(converted.periodic, shipped.periodic);
    assert_eq!(converted.robot, "five_link");
}

#[test]
fn cassie_jumps_have_unit_quaternions_and_omega_matches_the_stored_rows() {
    for file in JUMPS {
        let traj = load(file);
        let names: Vec<&str> = traj.modes().iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, ["crouch", "flight", "land"], "{file}");
        // Take-off is a switch, landing the only impact.
        assert_eq!(traj.switch_times().len(), 2);
        assert_eq!(traj.impact_times(), &traj.switch_times()[1..], "{file}");
        assert!(traj.modes()[1].contacts.is_empty());
        assert_eq!(traj.modes()[2].contacts.len(), 4);
        let fb = traj.floating_base().unwrap();
        let (mut knot_w, mut knot_n, mut mid_w, mut mid_n) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let mut w_max = 0.0f64;
        for (k, m) in traj.modes().iter().enumerate() {
            // At the knots: the stored numbers themselves.
            for &t in m.times() {
                let o = traj.base_orientation_in_mode(k, &fb, t);
                let wr = nalgebra::Vector3::from_fn(|i, _| {
                    let c = traj
                        .coordinate(["base_wx", "base_wy", "base_wz"][i])
                        .unwrap();
                    traj.eval_in_mode(k, c, t).y
                });
                knot_w = knot_w.max((o.angular_velocity - wr).amax());
                knot_n = knot_n.max((o.norm - 1.0).abs());
            }
            // Between the knots: the two splines agree closely.
            let n = 400;
            for i in 1..n {
                let t = m.start + (m.end - m.start) * i as f64 / n as f64;
                let o = traj.base_orientation_in_mode(k, &fb, t);
                assert!((o.quaternion.norm() - 1.0).abs() < 1e-12);
                let wr = traj.base_angular_velocity_rows(&fb, t);
                if traj.mode_index(t) == k {
                    mid_w = mid_w.max((o.angular_velocity - wr).amax());
                    w_max = w_max.max(wr.amax());
                }
                mid_n = mid_n.max((o.norm - 1.0).abs());
            }
        }
        eprintln!(
            "{file}: |ω_q - ω_rows| knots {knot_w:.2e} between {mid_w:.2e} (max |ω| {w_max:.2}); \
             |‖q‖-1| knots {knot_n:.2e} between {mid_n:.2e}"
        );
        // At the knots the conversion ω = 2 q̇ ⊗ q̄ reproduces the stored rows to rounding.
        assert!(knot_w < 1e-9, "{file}: ω at knots differs by {knot_w}");
        assert!(
            knot_n < 1e-8,
            "{file}: quaternion norm at knots off by {knot_n}"
        );
        // Between knots two different cubic interpolants (of q and of ω) differ at O(h³).
        assert!(
            mid_n < 5e-3,
            "{file}: spline quaternion norm off by {mid_n}"
        );
        assert!(
            mid_w < 0.1 * w_max.max(1.0),
            "{file}: ω between knots differs by {mid_w}"
        );
    }
}

#[test]
fn trajectories_map_onto_the_robot_models_by_name() {
    let model = |robot: &str| {
        let cfg = ctl::config::load_robot(root().join("robots").join(format!("{robot}.toml")))
            .expect("robot file");
        ctl::task::build_model(&cfg).expect("model")
    };
    let rabbit = load("rabbit_walk.json");
    let m = model(rabbit.robot());
    let map = rabbit.state_map_for(&m).unwrap();
    let mut s = StateSample::new(&map);
    rabbit.eval_state(&map, 0.0, &mut s);
    for (i, n) in m.q_names.iter().enumerate() {
        assert_eq!(s.q[i], rabbit.eval_named(n, 0.0).unwrap().y);
    }
    let jump = load("cassie_jump.json");
    let m = model(jump.robot());
    let map = jump.state_map_for(&m).unwrap();
    assert_eq!((map.nq(), map.nv()), (19, 18));
    let mut s = StateSample::new(&map);
    jump.eval_state(&map, 0.2, &mut s);
    assert_eq!(
        s.q[m.q_index("knee_left").unwrap()],
        jump.eval_named("knee_left", 0.2).unwrap().y
    );
    assert_eq!(
        s.v[m.v_index("knee_leftdot").unwrap()],
        jump.eval_named("knee_leftdot", 0.2).unwrap().y
    );
    // The sim model has spring joints the trajectory lacks: the error lists them all.
    let sim = model("cassie");
    let e = jump.state_map_for(&sim).unwrap_err().to_string();
    for n in [
        "knee_joint_left",
        "ankle_spring_joint_right",
        "knee_joint_leftdot",
    ] {
        assert!(e.contains(n), "{e}");
    }
    assert!(e.contains("cassie_jump.json"), "{e}");
}

#[test]
fn five_link_gait_period_stance_and_impacts() {
    let gait = PeriodicGait::new(load("rabbit_walk.json")).unwrap();
    let period = 1.0094796894484075;
    assert_eq!(gait.period(), period);
    let (t1, t2) = (0.17161250633786598, 0.6732919706736951);
    assert_eq!(gait.impacts().len(), 2);
    assert_eq!(
        (gait.impacts()[0].time, gait.impacts()[0].leg),
        (t1, Leg::Right)
    );
    assert_eq!(
        (gait.impacts()[1].time, gait.impacts()[1].leg),
        (t2, Leg::Left)
    );
    assert_eq!(gait.stance(0.1), Leg::Left);
    assert_eq!(gait.stance(t1), Leg::Right);
    assert_eq!(gait.stance(0.5), Leg::Right);
    assert_eq!(gait.stance(t2), Leg::Left);
    assert_eq!(gait.stance(period + 0.1), Leg::Left);
    assert_eq!(gait.stance(period + 0.3), Leg::Right);
    let next = gait.next_impact(0.9).unwrap();
    assert!((next.time - (period + t1)).abs() < 1e-12 && next.leg == Leg::Right);
    let prev = gait.previous_impact(period + 0.1).unwrap();
    assert_eq!((prev.time, prev.leg), (t2, Leg::Left));
    // The gait extends backwards in time too: the previous period's left touchdown.
    let before = gait.previous_impact(0.1).unwrap();
    assert!((before.time - (t2 - period)).abs() < 1e-12 && before.leg == Leg::Left);
    assert_eq!(gait.nearest_impact(0.2).unwrap().time, t1);

    // Periodic targets, continuous across the wrap (no impact there), exact at the start.
    let src = gait.trajectory();
    let a = gait.joint_targets(0.3);
    let b = gait.joint_targets(0.3 + 3.0 * period);
    for i in 0..4 {
        assert!((a.q[i] - b.q[i]).abs() < 1e-9 && (a.v[i] - b.v[i]).abs() < 1e-6);
    }
    let (l, r) = (
        gait.joint_targets(period - 1e-9),
        gait.joint_targets(period + 1e-9),
    );
    for (i, j) in FIVE_LINK_JOINTS.iter().enumerate() {
        assert!((l.q[i] - r.q[i]).abs() < 1e-6, "{j} q");
        assert!((l.v[i] - r.v[i]).abs() < 1e-5, "{j} v");
    }
    let z = gait.joint_targets(0.0);
    for (i, j) in FIVE_LINK_JOINTS.iter().enumerate() {
        let c = src.coordinate(j).unwrap();
        assert_eq!(z.q[i], src.eval(c, 0.0).y);
        let v = src.coordinate(&format!("{j}dot")).unwrap();
        assert_eq!(z.v[i], src.eval(v, 0.0).y, "q̇ slope = v row at a knot");
    }
    // The body advances one stride (0.3 m) per period.
    let names = |v: &[String]| v.to_vec();
    let map = src
        .state_map(&names(src.q_names()), &names(src.v_names()))
        .unwrap();
    let mut s0 = StateSample::new(&map);
    let mut s2 = StateSample::new(&map);
    gait.eval_state(&map, 0.4, &mut s0);
    gait.eval_state(&map, 0.4 + 2.0 * period, &mut s2);
    let x = src.q_names().iter().position(|n| n == "planar_x").unwrap();
    assert!(
        (s2.q[x] - s0.q[x] - 0.6).abs() < 1e-9,
        "{} {}",
        s0.q[x],
        s2.q[x]
    );
}

/// Output of one `ctl` run.
fn ctl(args: &[&str]) -> (Option<i32>, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_ctl"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("ctl runs");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn convert_cli_on_the_fixture() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("walk.json");
    let (code, stdout, stderr) = ctl(&["convert-trajectory", s(&fixture()), s(&out)]);
    assert_eq!(code, Some(0), "{stdout}\n{stderr}");
    assert!(
        stdout.contains("3 modes") && stdout.contains("periodic"),
        "{stdout}"
    );
    let t = Trajectory::load(&out).unwrap();
    assert_eq!(t.name(), "walk");
    assert_eq!(t.modes().len(), 3);
    // --modes renames; a wrong count is an error.
    let (code, _, stderr) = ctl(&[
        "convert-trajectory",
        s(&fixture()),
        s(&out),
        "--modes",
        "a,b",
    ]);
    assert_eq!(code, Some(2));
    assert!(
        stderr.contains("2 mode names given for 3 modes"),
        "{stderr}"
    );
}

#[test]
fn convert_cli_reports_bad_input_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.json");
    let check = |input: &Path, expect: &[&str]| {
        let (code, stdout, stderr) = ctl(&["convert-trajectory", s(input), s(&out)]);
        assert_eq!(code, Some(2), "{stdout}\n{stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(stderr.contains(s(input)), "names the file: {stderr}");
        for e in expect {
            assert!(stderr.contains(e), "expected `{e}` in: {stderr}");
        }
        assert!(!out.exists(), "nothing written on error");
    };
    check(&dir.path().join("missing.json"), &["No such file"]);
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{ \"trajectories\": [1, 2").unwrap();
    check(&bad, &["not a decoded dairlib trajectory file"]);
    let other = dir.path().join("other.json");
    std::fs::write(&other, "{\"trajectories\": {}}").unwrap();
    check(&other, &["no block `state_traj0`"]);
    // A DIRCON file with a block removed.
    let mut src: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixture()).unwrap()).unwrap();
    src["trajectories"]
        .as_object_mut()
        .unwrap()
        .remove("state_derivative_traj1");
    let cut = dir.path().join("cut.json");
    std::fs::write(&cut, src.to_string()).unwrap();
    check(&cut, &["no block `state_derivative_traj1`"]);
    // A row of the wrong length.
    let mut src: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixture()).unwrap()).unwrap();
    src["trajectories"]["state_traj0"]["data"][3]
        .as_array_mut()
        .unwrap()
        .pop();
    let short = dir.path().join("short.json");
    std::fs::write(&short, src.to_string()).unwrap();
    check(
        &short,
        &["row `left_hip_pin` has 9 values for 10 time points"],
    );
    // A directory as input.
    check(dir.path(), &[]);
}

#[test]
fn loading_a_broken_trajectory_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("broken.json");
    let text = std::fs::read_to_string(root().join("tasks/trajectories/rabbit_walk.json")).unwrap();
    // Switch times that disagree with the modes.
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["switch_times"][0] = serde_json::json!(0.2);
    std::fs::write(&p, v.to_string()).unwrap();
    let e = Trajectory::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("broken.json") && e.contains("switch_times"),
        "{e}"
    );
    // An unknown field.
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["modes"][1]["bogus"] = serde_json::json!(1);
    std::fs::write(&p, v.to_string()).unwrap();
    let e = Trajectory::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("broken.json") && e.contains("modes[1]") && e.contains("bogus"),
        "{e}"
    );
    let e = Trajectory::load(&dir.path().join("none.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("none.json"), "{e}");
}

#[test]
fn fsm_from_the_trajectories_modes_agrees_with_the_gait() {
    use ctl::control::fsm::{Fsm, FsmSpec, StateSpec};
    let spec_of = |t: &Trajectory| FsmSpec {
        start_time: t.start_time(),
        states: t
            .modes()
            .iter()
            .map(|m| StateSpec {
                name: m.name.clone(),
                duration: None,
                end: Some(m.end),
                impact_on_entry: m.impact_at_start,
            })
            .collect(),
        repeat_from: t.periodic().map(|_| 0),
    };
    let gait = PeriodicGait::new(load("rabbit_walk.json")).unwrap();
    let fsm = Fsm::new(&spec_of(gait.trajectory())).unwrap();
    assert_eq!(fsm.period(), Some(gait.period()));
    for k in 0..4000 {
        let t = k as f64 * 1.3e-3;
        let p = fsm.phase_at(t);
        assert_eq!(p.entry, gait.mode_index(t), "t {t}");
        assert!((p.clock - gait.cycle(t).1).abs() < 1e-12, "t {t}");
        let (a, b) = (
            fsm.next_impact(t).unwrap(),
            gait.next_impact(t).unwrap().time,
        );
        assert!((a - b).abs() < 1e-12, "t {t}: {a} vs {b}");
    }
    // The jumps: the FSM's switch and impact times are the file's, exactly.
    for file in JUMPS {
        let traj = load(file);
        let fsm = Fsm::new(&spec_of(&traj)).unwrap();
        assert_eq!(fsm.next_switch(0.0), Some(traj.switch_times()[0]));
        assert_eq!(fsm.next_impact(0.0), Some(traj.impact_times()[0]));
        let land = traj.impact_times()[0];
        assert_eq!(fsm.name(fsm.phase_at(land).state), "land");
        assert_eq!(fsm.name(fsm.phase_at(land - 1e-9).state), "flight");
        assert_eq!(fsm.next_switch(land), None);
    }
}
