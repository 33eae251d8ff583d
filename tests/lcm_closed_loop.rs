//! Closed loop over LCM (issue #7): `rabbit_walk` with the simulator as the robot process
//! (`serve_sim`) and the controller against it (`run_endpoint`) matches the in-process run,
//! over `memq` in one process and over UDP multicast between two `ctl` processes inside a
//! network namespace this test creates (skipped with a reason when not root); a robot process
//! that stops puts the controller in safe mode within the state timeout; e-stop and clear
//! commands on their channels. Real transports and the real simulator throughout.

use ctl::endpoint::lcm::{Lcm, RobotOutput, SupervisorCommand};
use ctl::endpoint::robot::{LinkConfig, RobotLink, RobotServer, ServerConfig};
use ctl::endpoint::supervisor::{Fault, SafeAction, SupervisorConfig};
use ctl::plant::Plant;
use ctl::task::endpoint::{run_endpoint, serve_sim, EndpointOptions, ServeOptions};
use ctl::task::run::{simulate, Ending, RunOptions};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn rabbit() -> ctl::config::LoadedTask {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/rabbit_walk.toml");
    ctl::config::load_task(&p, &[]).unwrap()
}

fn in_process_final(task: &ctl::config::LoadedTask) -> BTreeMap<String, f64> {
    let (s, sim) = simulate(task, &RunOptions::default(), &mut ()).unwrap();
    assert_eq!(s.ending, Ending::Completed);
    sim.q_names()
        .iter()
        .cloned()
        .zip(sim.q().iter().copied())
        .collect()
}

#[test]
fn rabbit_walk_over_memq_matches_the_in_process_run() {
    closed_loop_over_memq("memq://closed_loop_rabbit", 0.0, 0.0, 0.03);
}

/// Faults injected on the robot side: 5 % of the state messages dropped, the rest delayed by
/// 5 ms. The walk must still succeed (no fall, no safe mode).
#[test]
fn rabbit_walk_survives_dropped_and_delayed_states() {
    closed_loop_over_memq("memq://closed_loop_faults", 0.05, 0.005, 0.10);
}

fn closed_loop_over_memq(url: &'static str, drop: f64, delay: f64, tol: f64) {
    let task = rabbit();
    let reference = in_process_final(&task);
    let serve_task = task.clone();
    let server = std::thread::spawn(move || {
        let opts = ServeOptions {
            drop_states: drop,
            state_delay: delay,
            ..ServeOptions::new(url)
        };
        serve_sim(&serve_task, &opts, &mut ()).map(|(s, _)| s)
    });
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    let opts = EndpointOptions {
        url: url.into(),
        duration: None,
        connect_timeout: 20.0,
        lost_timeout: 1.0,
    };
    let c = run_endpoint(&task, &opts, Some(&log), "").unwrap();
    let s = server.join().unwrap().unwrap();
    println!(
        "controller: {:?}, {} ticks, jitter p50 {:.0} µs p99 {:.0} µs, compute p99 {:.0} µs, {} misses; serve-sim: {:?}, {} commands",
        c.ending, c.ticks, c.tick_jitter.p50_us, c.tick_jitter.p99_us, c.tick_compute.p99_us,
        c.deadline_misses, s.ending, s.commands
    );
    assert_eq!(c.ending, Ending::Completed, "{:?}", c.faults);
    assert_eq!(s.ending, Ending::Completed, "{:?}", s.faults);
    assert!(c.safe_mode.is_none(), "{:?}", c.safe_mode);
    assert_eq!(c.rejected.total(), 0);
    assert!(c.ticks > 800, "{} ticks", c.ticks);
    let (x, z) = (s.final_q["planar_x"], s.final_q["planar_z"]);
    println!(
        "final planar_x {x:.4} m (in-process {:.4}), planar_z {z:.4} m (in-process {:.4})",
        reference["planar_x"], reference["planar_z"]
    );
    assert!((x - reference["planar_x"]).abs() < tol);
    assert!((z - reference["planar_z"]).abs() < tol, "fell: z = {z}");
    if drop > 0.0 {
        assert!(s.states_dropped > 0);
    }
    // The log has what was received and sent, the timing and the events.
    let report = ctl::log::read_log(&log).unwrap();
    let count = |t: &str| {
        report
            .channels
            .iter()
            .find(|c| c.topic == t)
            .map_or(0, |c| c.message_count)
    };
    // The newest state of each tick that had a new one (several may arrive within one tick).
    assert!(count("/state") > 100 && count("/state") <= c.link.states);
    assert!(c.link.states > 800, "{} states received", c.link.states);
    assert_eq!(count("/torque/sent"), c.ticks);
    assert_eq!(count("/timing"), c.ticks);
}

/// Runs `sh` inside a network namespace of this test's own (loopback only, multicast on, a
/// 224.0.0.0/4 route on lo; ecosystem.md §1.8). `None`, with the reason printed, if that is
/// impossible.
fn in_own_netns(sh: &str) -> Option<std::process::Output> {
    let ns = format!("ctl_closed_loop_{}", std::process::id());
    match Command::new("ip").args(["netns", "add", &ns]).output() {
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
    let setup =
        "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo";
    let script = format!("{setup} && {sh}");
    Some(
        Command::new("ip")
            .args(["netns", "exec", &ns, "sh", "-c", &script])
            .output()
            .unwrap(),
    )
}

#[test]
fn rabbit_walk_between_two_processes_over_udpm() {
    let task = rabbit();
    let reference = in_process_final(&task);
    let exe = env!("CARGO_BIN_EXE_ctl");
    let tasks = Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/rabbit_walk.toml");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().display();
    let url = "udpm://239.255.76.67:7667?ttl=0";
    let sh = format!(
        "{exe} serve-sim {t} --endpoint '{url}' --out {out}/serve --quiet --wait 20 & \
         {exe} run {t} --endpoint '{url}' --out {out}/ctl; rc=$?; wait $!; rs=$?; \
         echo \"rc=$rc rs=$rs\"",
        t = tasks.display()
    );
    let Some(o) = in_own_netns(&sh) else { return };
    let text = String::from_utf8_lossy(&o.stdout);
    println!("{text}{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("rc=0 rs=0"), "{text}");
    let find = |sub: &str| {
        let d = std::fs::read_dir(dir.path().join(sub))
            .unwrap()
            .next()
            .unwrap()
            .unwrap();
        let s = std::fs::read_to_string(d.path().join("summary.json")).unwrap();
        serde_json::from_str::<serde_json::Value>(&s).unwrap()
    };
    let serve = find("serve");
    let ctl_run = find("ctl");
    let x = serve["final_q"]["planar_x"].as_f64().unwrap();
    let z = serve["final_q"]["planar_z"].as_f64().unwrap();
    println!(
        "two processes: planar_x {x:.4} (in-process {:.4}), tick jitter p99 {} µs, deadline misses {}",
        reference["planar_x"], ctl_run["tick_jitter"]["p99_us"], ctl_run["deadline_misses"]
    );
    assert!((x - reference["planar_x"]).abs() < 0.03);
    assert!((z - reference["planar_z"]).abs() < 0.03);
    assert!(ctl_run["safe_mode"].is_null());
}

fn link_config(url: &str) -> (LinkConfig, SupervisorConfig) {
    let names = |p: &str, n: usize| (0..n).map(|i| format!("{p}{i}")).collect::<Vec<_>>();
    (
        LinkConfig {
            url: url.into(),
            state_channel: "S".into(),
            input_channel: "I".into(),
            estop_channel: "E".into(),
            control_channel: "C".into(),
            q_names: names("q", 2),
            v_names: names("v", 2),
            actuator_names: names("u", 2),
            actuated_v: vec![0, 1],
            renames: BTreeMap::new(),
        },
        SupervisorConfig {
            u_min: vec![-5.0; 2],
            u_max: vec![5.0; 2],
            max_joint_velocity: 20.0,
            velocity_trip_ticks: 10,
            state_timeout: 0.02,
            safe: SafeAction::Damping(vec![1.0; 2]),
        },
    )
}

fn server(url: &str) -> RobotServer {
    let (l, _) = link_config(url);
    RobotServer::open(ServerConfig {
        url: url.into(),
        state_channel: l.state_channel,
        input_channel: l.input_channel,
        q_names: l.q_names,
        v_names: l.v_names,
        actuator_names: l.actuator_names,
        renames: BTreeMap::new(),
        input_timeout: 0.02,
    })
    .unwrap()
}

#[test]
fn a_stopped_robot_puts_the_controller_in_safe_mode_within_the_timeout() {
    let url = "memq://closed_loop_stop";
    let (cfg, sup) = link_config(url);
    let mut link = RobotLink::open(cfg, sup).unwrap();
    let mut robot = server(url);
    let mut t = 0.0;
    let mut last_state = Instant::now();
    // 200 ms of a 1 kHz robot and controller, then the robot stops.
    let start = Instant::now();
    let mut tripped_after = None;
    while start.elapsed() < Duration::from_millis(400) {
        if start.elapsed() < Duration::from_millis(200) {
            robot
                .publish_state(t, &[0.1, 0.2], &[0.5, -0.5], &[0.0, 0.0])
                .unwrap();
            last_state = Instant::now();
            t += 1e-3;
        }
        link.poll().unwrap();
        let sent = link.send(&[1.0, -1.0]).unwrap().to_vec();
        robot.wait(Duration::ZERO).unwrap();
        if link.supervisor().safe_mode().is_some() && tripped_after.is_none() {
            tripped_after = Some(last_state.elapsed());
            assert_eq!(sent, vec![0.0, 0.0]); // stale: zero, not damping on an old velocity
        }
        if tripped_after.is_none() {
            assert_eq!(sent, vec![1.0, -1.0]);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let after = tripped_after.expect("no safe mode after the robot stopped");
    println!(
        "safe mode {:.1} ms after the last state",
        after.as_secs_f64() * 1e3
    );
    assert!(after >= Duration::from_millis(20) && after < Duration::from_millis(30));
    assert!(matches!(
        link.supervisor().safe_mode(),
        Some(Fault::StaleState { .. })
    ));
    // The robot side stops applying the controller's (old) command after its own timeout.
    std::thread::sleep(Duration::from_millis(25));
    let r2 = server("memq://closed_loop_stop_robot");
    assert!(r2.torques().is_none());
    assert!(robot.torques().is_none());
}

#[test]
fn estop_latches_and_only_a_clear_command_releases_it() {
    let url = "memq://closed_loop_estop";
    let (cfg, sup) = link_config(url);
    let mut link = RobotLink::open(cfg, sup).unwrap();
    let mut robot = server(url);
    let mut panel = Lcm::new(url).unwrap();
    let step = |link: &mut RobotLink, robot: &mut RobotServer, t: f64| {
        robot
            .publish_state(t, &[0.0, 0.0], &[2.0, -1.0], &[0.0, 0.0])
            .unwrap();
        link.poll().unwrap();
        link.send(&[3.0, 3.0]).unwrap().to_vec()
    };
    assert_eq!(step(&mut link, &mut robot, 0.0), vec![3.0, 3.0]);
    let cmd = |c: &str| SupervisorCommand {
        utime: 0,
        command: c.into(),
        reason: "test".into(),
    };
    panel.publish("E", &cmd("estop")).unwrap();
    assert_eq!(step(&mut link, &mut robot, 0.001), vec![-2.0, 1.0]); // damping only
    for k in 0..50 {
        assert_eq!(
            step(&mut link, &mut robot, 0.002 + k as f64 * 1e-3),
            vec![-2.0, 1.0]
        );
    }
    // Garbage on the e-stop channel trips too (fail-safe).
    panel.publish("C", &cmd("clear")).unwrap();
    assert_eq!(step(&mut link, &mut robot, 0.1), vec![3.0, 3.0]);
    panel.publish_raw("E", b"not a message").unwrap();
    assert_eq!(step(&mut link, &mut robot, 0.2), vec![-2.0, 1.0]);
    assert!(matches!(
        link.supervisor().safe_mode(),
        Some(Fault::EStop { .. })
    ));
    // Malformed and non-finite states are rejected, counted and never applied.
    let mut bad = RobotOutput {
        utime: 5,
        position_names: vec!["q0".into(), "q1".into()],
        position: vec![f64::NAN, 0.0],
        velocity_names: vec!["v0".into(), "v1".into()],
        velocity: vec![0.0, 0.0],
        ..Default::default()
    };
    panel.publish("S", &bad).unwrap();
    bad.position[0] = 0.0;
    bad.velocity_names[1] = "other".into();
    panel.publish("S", &bad).unwrap();
    panel.publish_raw("S", &[1, 2, 3]).unwrap();
    panel.publish("S", &cmd("not a state")).unwrap();
    link.poll().unwrap();
    let r = link.supervisor().rejected;
    assert_eq!(
        (r.non_finite, r.names, r.length, r.fingerprint),
        (1, 1, 1, 1)
    );
    assert!(link.observation().q.iter().all(|x| x.is_finite()));
}

/// The robot file's `[lcm]` table is validated like the rest: channel names LCM cannot carry,
/// unsupported message types, bad limits and names mapped to no coordinate are reported.
#[test]
fn lcm_section_errors_are_reported_by_validate() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("robots/five_link.toml")).unwrap();
    let urdf = root.join("robots/urdf/five_link_biped.urdf");
    let text = text
        .replace(
            "urdf = \"urdf/five_link_biped.urdf\"",
            &format!("urdf = \"{}\"", urdf.display()),
        )
        .replace(
            "state_channel = \"RABBIT_STATE\"",
            &format!(
                "state_channel = \"{}\"\nstate_type = \"lcmt_cassie_out\"\n[lcm.names]\nknee = \"left_knee_pn\"",
                "X".repeat(64)
            ),
        )
        .replace("velocity_trip_ticks = 10", "velocity_trip_ticks = 0")
        .replace("state_timeout = 0.02", "state_timeout = -1");
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("robot.toml");
    std::fs::write(&f, text).unwrap();
    let report = ctl::config::validate_path(&f);
    let msgs: Vec<String> = report
        .files
        .iter()
        .flat_map(|r| r.errors.iter().map(|e| e.message.clone()))
        .collect();
    let all = msgs.join("\n");
    println!("{all}");
    for want in [
        "cannot be sent over LCM",
        "unsupported message type `lcmt_cassie_out`",
        "left_knee_pn",
        "0 ticks",
        "state_timeout",
    ] {
        assert!(all.contains(want), "missing `{want}` in:\n{all}");
    }
}

/// Names in the robot's messages are matched to the model by name; a mismatch stops the link
/// with an error that lists every missing and unknown name.
#[test]
fn mismatched_state_names_are_a_clear_error() {
    let url = "memq://closed_loop_names";
    let (cfg, sup) = link_config(url);
    let mut link = RobotLink::open(cfg, sup).unwrap();
    let mut robot = RobotServer::open(ServerConfig {
        url: url.into(),
        state_channel: "S".into(),
        input_channel: "I".into(),
        q_names: vec!["q0".into(), "knee".into()],
        v_names: vec!["v0".into(), "v1".into()],
        actuator_names: vec!["u0".into(), "u1".into()],
        renames: BTreeMap::new(),
        input_timeout: 0.02,
    })
    .unwrap();
    robot
        .publish_state(0.0, &[0.0, 0.0], &[0.0, 0.0], &[0.0, 0.0])
        .unwrap();
    let e = link.wait(Duration::from_secs(1)).unwrap_err().to_string();
    println!("{e}");
    assert!(e.contains("missing q1; unknown knee"), "{e}");
}
