//! The Cassie running controller (Diss. 4.6) end to end on short horizons: the start from
//! mid-stance hops into the {LS, LF, RS, RF} cycle without falling, the FSM's durations stay in
//! the Table 4.8 bands, the L_SLIP / Raibert / swing-foot references are tracked well enough that
//! the feet land near their targets, and bad `[controller.osc.run]` input is reported by field.

use ctl::config::load_task;
use ctl::task::run::{simulate, RunOptions};
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn run(sets: &[(&str, &str)], duration: f64) -> ctl::task::run::Summary {
    let sets: Vec<(String, String)> = sets
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    let t = load_task(root().join("tasks/run.toml"), &sets).expect("task loads");
    let opts = RunOptions {
        duration: Some(duration),
        out: None,
        dry: true,
    };
    simulate(&t, &opts, &mut ()).expect("runs").0
}

fn num(c: &serde_json::Value, path: &[&str]) -> f64 {
    let mut v = c;
    for p in path {
        v = &v[*p];
    }
    v.as_f64()
        .unwrap_or_else(|| panic!("{path:?} missing in {c}"))
}

/// 1.6 s from mid-stance: four touchdowns alternating feet, stance and flight durations inside
/// (1 ± σ) of Table 4.8, the robot on its feet (only the toes touched, pelvis high), real flight
/// phases (no foot force while the FSM is in flight is not checked here; the simulator's flight
/// detector is), and the feet within a few centimetres of their targets at touchdown.
#[test]
fn hops_into_the_running_cycle_without_falling() {
    let s = run(&[], 1.6);
    let ok = s.success.as_ref().expect("task has [success]");
    assert!(ok.ok, "fell: {:?}", ok.reasons);
    let c = s.controller.expect("controller report");
    let td = num(&c, &["touchdowns"]);
    assert!(td >= 3.0, "only {td} touchdowns in 1.6 s");
    let (st_min, st_max) = (
        num(&c, &["stance_duration", "min"]),
        num(&c, &["stance_duration", "max"]),
    );
    assert!(
        st_min >= 0.24 - 1e-9 && st_max <= 0.36 + 1e-9,
        "stance {st_min}..{st_max}"
    );
    let (fl_min, fl_max) = (
        num(&c, &["flight_duration", "min"]),
        num(&c, &["flight_duration", "max"]),
    );
    assert!(
        fl_min >= 0.081 - 1e-9 && fl_max <= 0.099 + 1e-9,
        "flight {fl_min}..{fl_max}"
    );
    assert_eq!(num(&c, &["qp_failures"]), 0.0);
    // The swing feet reach their targets: a controller that tracked nothing (or in the wrong
    // frame) would leave the foot tens of centimetres off.
    let e = |k: &str| num(&c, &["touchdown_errors", k]);
    assert!(e("count") >= 1.0);
    assert!(
        e("foot_forward_m") < 0.10,
        "forward {}",
        e("foot_forward_m")
    );
    assert!(
        e("foot_lateral_m") < 0.10,
        "lateral {}",
        e("foot_lateral_m")
    );
    assert!(
        e("foot_vertical_m") < 0.15,
        "vertical {}",
        e("foot_vertical_m")
    );
    // The robot really left the ground at least once.
    let f = s.flight.expect("a flight phase");
    assert!(f.liftoff > 0.0);
}

/// The controller needs its section, and its fields are checked by name.
#[test]
fn run_section_errors_name_the_field() {
    let t = root().join("tasks/run.toml");
    let bad = |k: &str, v: &str| {
        let e = load_task(&t, &[(k.to_string(), v.to_string())])
            .expect_err("bad value must be rejected")
            .to_string();
        assert!(e.contains(k.rsplit('.').next().unwrap()), "{k}: {e}");
        e
    };
    bad("controller.osc.run.start_state", "\"xx\"");
    bad("controller.osc.run.swing_waypoint_fraction", "1.5");
    bad("controller.osc.run.slip_derivative", "\"up\"");
    bad("controller.osc.run.start_duration", "-0.1");
    bad("controller.osc.run.command", "[]");
    bad(
        "controller.osc.run.command",
        "[{ t = 1.0, vx = 1.0 }, { t = 0.5, vx = 0.0 }]",
    );
}
