//! The Cassie running controller (Diss. 4.6) end to end on short horizons: the start from
//! mid-stance hops into the {LS, LF, RS, RF} cycle without falling, the FSM's durations stay in
//! the Table 4.8 bands, the L_SLIP / Raibert / swing-foot references are tracked well enough that
//! the feet land near their targets, and bad `[controller.osc.run]` input is reported by field.

use ctl::config::load_task;
use ctl::task::run::{simulate, RunOptions};
use std::path::Path;

#[path = "support/cli_run.rs"]
mod cli_run;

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

/// `ctl plot-speed` (the Fig. 4.15 analogue) reads the runs' `speed_series`: the CSV has the
/// command and one column per run with the summary's values row for row, the PNG is written,
/// and a run without a running controller is refused with a message naming the field.
#[test]
fn plot_speed_tabulates_the_runs_speed_series() {
    use std::process::Command;
    let (dir, run_dir) =
        cli_run::short_run("ctl-plot-speed", &root().join("tasks/run.toml"), "1.0");
    let run_dir = run_dir.display().to_string();
    let exe = cli_run::exe();
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(Path::new(&run_dir).join("summary.json")).unwrap(),
    )
    .unwrap();
    let series = summary["controller"]["speed_series"]
        .as_array()
        .unwrap()
        .clone();
    assert!(series.len() >= 9, "{} rows", series.len());
    let (png, csv) = (dir.join("s.png"), dir.join("s.csv"));
    let o = Command::new(exe)
        .arg("plot-speed")
        .arg(format!("a={run_dir}"))
        .arg(format!("b={run_dir}/summary.json"))
        .arg("--out")
        .arg(&png)
        .arg("--csv")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(&std::fs::read(&png).unwrap()[..4], b"\x89PNG");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,command,a,b"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), series.len());
    for (r, s) in rows.iter().zip(&series) {
        let s: Vec<f64> = s
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!((r[0] - s[0]).abs() < 1e-6 && (r[1] - s[1]).abs() < 1e-4);
        assert!((r[2] - s[2]).abs() < 1e-4 && (r[3] - s[2]).abs() < 1e-4);
    }
    // A summary without a running controller's series.
    let bogus = dir.join("other.json");
    std::fs::write(&bogus, r#"{"controller": {}}"#).unwrap();
    let o = Command::new(exe)
        .arg("plot-speed")
        .arg(format!("x={}", bogus.display()))
        .arg("--out")
        .arg(dir.join("x.png"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("speed_series"));
    let _ = std::fs::remove_dir_all(&dir);
}
