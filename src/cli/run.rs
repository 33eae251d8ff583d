//! `ctl run TASK.toml`: validate, assemble, simulate, and write `runs/<task>-<stamp>/`.

use crate::config;
use crate::sim::Simulator;
use crate::task::folder::run_in_folder;
use crate::task::run::{self, make_run_dir, Observer, Summary};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `ctl run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The task file.
    task: PathBuf,
    /// Override a config value: `--set world.mu=0.6` (dotted path; repeatable).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    set: Vec<String>,
    /// Simulated duration (s), instead of the task's.
    #[arg(long)]
    duration: Option<f64>,
    /// Random seed (overrides `sim.seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// Folder in which the run folder is made.
    #[arg(long, default_value = "runs")]
    out: PathBuf,
    /// No progress bar and no summary on stderr/stdout except the run folder (and errors, such
    /// as a log the disk could not take).
    #[arg(long)]
    quiet: bool,
    /// Also serve the run's channels live on a Foxglove WebSocket server on localhost, paced at
    /// real time (open ws://127.0.0.1:PORT in Foxglove).
    #[arg(long)]
    live: bool,
    /// Port of the live server (0: any free port).
    #[arg(long, default_value_t = 8765)]
    live_port: u16,
    /// Run the controller against a robot process over LCM instead of the simulator
    /// (udpm://ADDR:PORT?ttl=N, memq://NAME, file://...); see `ctl serve-sim`.
    #[arg(long, value_name = "URL")]
    endpoint: Option<String>,
}

struct Progress {
    bar: Option<indicatif::ProgressBar>,
    every: u64,
    /// Wall-clock start when pacing at real time (`--live`), set on the first step.
    pace: Option<std::time::Instant>,
    /// Pace at real time.
    paced: bool,
}

impl Observer for Progress {
    fn on_step(&mut self, sim: &Simulator, _commanded: &[f64]) {
        if self.paced && self.pace.is_none() {
            self.pace = Some(std::time::Instant::now());
        }
        if let Some(b) = &self.bar {
            if sim.steps().is_multiple_of(self.every) {
                b.set_position(sim.steps());
            }
        }
        if let Some(start) = self.pace {
            // Real time: never run ahead of the wall clock.
            let ahead = crate::plant::Plant::time(sim) - start.elapsed().as_secs_f64();
            if ahead > 0.0 {
                std::thread::sleep(std::time::Duration::from_secs_f64(ahead));
            }
        }
    }
}

/// Runs `ctl run`.
pub fn run(args: RunArgs) -> ExitCode {
    let mut sets = Vec::new();
    for s in &args.set {
        match config::parse_set(s) {
            Ok(kv) => sets.push(kv),
            Err(e) => {
                eprintln!("error: --set {s}: {e}");
                return ExitCode::from(2);
            }
        }
    }
    if let Some(seed) = args.seed {
        sets.push(("sim.seed".into(), seed.to_string()));
    }
    if let Some(d) = args.duration {
        sets.push(("duration".into(), d.to_string()));
    }
    if config::is_lcs_task(&args.task) {
        return super::run_lcs::run(&args.task, &sets, &args.out, args.quiet);
    }
    let task = match config::load_task(&args.task, &sets) {
        Ok(t) => t,
        Err(e) => {
            eprint!("{}", config::render_all(&e));
            eprintln!(
                "error: {} has problems; nothing was run",
                args.task.display()
            );
            return ExitCode::from(2);
        }
    };
    if let Some(url) = &args.endpoint {
        return super::endpoint::run_against(&task, url, &args.out, args.quiet);
    }
    let dir = match make_run_dir(&args.out, &task.task.name) {
        Ok(d) => d,
        Err(e) => {
            eprintln!(
                "error: cannot create a run folder under {}: {e}",
                args.out.display()
            );
            return ExitCode::from(2);
        }
    };
    let _ = ctrlc::set_handler(|| run::INTERRUPT.store(true, std::sync::atomic::Ordering::Relaxed));

    let n_steps = (task.task.duration / task.task.sim.dt).round() as u64;
    let show_bar = !args.quiet && std::io::stderr().is_terminal() && task.task.duration > 1.0;
    let bar = show_bar.then(|| {
        let b = indicatif::ProgressBar::new(n_steps);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {percent:>3}% sim {pos}/{len} steps, eta {eta}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let live = if args.live {
        match crate::log::live::LiveServer::start(args.live_port) {
            Ok(server) => {
                if !args.quiet {
                    eprintln!(
                        "live: Foxglove WebSocket server on ws://127.0.0.1:{}",
                        server.port()
                    );
                }
                Some(server)
            }
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(2);
            }
        }
    } else {
        None
    };
    let mut obs = Progress {
        bar,
        every: 100,
        pace: None,
        paced: live.is_some(),
    };
    let mirror = live.map(|l| Box::new(l) as Box<dyn crate::log::recorder::Mirror>);
    let result = run_in_folder(&task, &dir, &mut obs, mirror);
    if let Some(b) = &obs.bar {
        b.finish_and_clear();
    }
    let summary = match result {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    print_summary(&summary, args.quiet);
    // Said whatever the ending (a match guard would say it only for a completed run).
    let log_whole = super::log_whole(&dir, summary.log_error.as_deref());
    match summary.ending {
        run::Ending::Completed if log_whole => ExitCode::SUCCESS,
        _ => ExitCode::from(1),
    }
}

fn print_summary(s: &Summary, quiet: bool) {
    if !quiet {
        println!(
            "{}: {:?} after {:.3} s simulated ({} steps of {} ms) in {:.2} s wall ({:.1}x real time, {:.1} µs/step)",
            s.task, s.ending, s.duration, s.steps, s.dt * 1e3, s.wall_time, s.real_time_factor, s.step_time_us
        );
        println!(
            "  max penetration {:.2} mm, loop-closure error {:.2e} m, contact slip {:.2} mm, Newton iterations mean {:.2} / max {}",
            s.max_penetration * 1e3, s.max_loop_closure_error, s.max_contact_slip * 1e3, s.newton_iterations_mean, s.newton_iterations_max
        );
        if let (Some(h), Some(t)) = (s.min_base_height, s.max_base_tilt_deg) {
            println!("  base: lowest {h:.3} m, largest tilt {t:.1} deg");
        }
        for o in &s.objects {
            let [x, y, z] = o.final_position;
            println!(
                "  {}: final [{x:.4}, {y:.4}, {z:.4}] m, moved up to {:.2} mm, tilted up to {:.2} deg",
                o.name,
                o.max_displacement * 1e3,
                o.max_tilt_deg
            );
        }
        if let Some(f) = &s.flight {
            match f.touchdown {
                Some(td) => println!(
                    "  flight: lift-off {:.3} s, touchdown {td:.3} s ({:.0} ms in the air)",
                    f.liftoff,
                    (td - f.liftoff) * 1e3
                ),
                None => println!("  flight: lift-off {:.3} s, still in the air", f.liftoff),
            }
        }
        if !s.torque_speed_limited.is_empty() {
            let shown: Vec<String> = s
                .torque_speed_limited
                .iter()
                .take(4)
                .map(|(n, t)| format!("{n} {t:.3} s"))
                .collect();
            let more = s.torque_speed_limited.len().saturating_sub(4);
            println!(
                "  torque-speed curve cut the command of: {}{}",
                shown.join(", "),
                if more > 0 {
                    format!(" (+{more} more motors)")
                } else {
                    String::new()
                }
            );
        }
        let over: Vec<String> = s
            .joint_velocity_limits
            .iter()
            .filter_map(|l| {
                l.first_exceeded_at.map(|t| {
                    format!(
                        "{} {:.2} (limit {}) first at {t:.3} s",
                        l.actuator, l.max_speed, l.limit
                    )
                })
            })
            .collect();
        if !over.is_empty() {
            println!(
                "  joint velocity limits exceeded (a real arm would fault): {}",
                over.join(", ")
            );
        }
        if let Some(c) = &s.controller {
            let num = |k: &str| c.get(k).and_then(serde_json::Value::as_f64);
            if let (Some(ju), Some(knee), Some(err)) = (
                num("input_cost"),
                num("knee_torque_peak_after_landing"),
                num("landing_feet_error_xy"),
            ) {
                println!(
                    "  jump: input cost J_u {ju:.4}, knee torque peak after landing {knee:.0} N m, feet end {:.0} mm from the reference's landing spot",
                    err * 1e3
                );
            }
            if let Some(list) = c.get("flight_end_foot_errors").and_then(|v| v.as_array()) {
                let parts: Vec<String> = list
                    .iter()
                    .filter_map(|e| {
                        let name = e.get("objective")?.as_str()?;
                        let v: Vec<f64> = e
                            .get("error")?
                            .as_array()?
                            .iter()
                            .map(|x| x.as_f64().unwrap_or(f64::NAN) * 100.0)
                            .collect();
                        Some(format!("{name} [{:.1}, {:.1}, {:.1}]", v[0], v[1], v[2]))
                    })
                    .collect();
                if !parts.is_empty() {
                    println!(
                        "  at the landing switch, target - foot relative to the pelvis (cm, world x y z): {}",
                        parts.join(", ")
                    );
                }
            }
            print_running(c);
            print_tray(c);
            if let Some(w) = c
                .get("reference_worst_torque_speed_violation")
                .filter(|w| !w.is_null())
            {
                let f = |k: &str| w.get(k).and_then(serde_json::Value::as_f64).unwrap_or(0.0);
                println!(
                    "  reference: {} input knot(s) exceed the motors' torque-speed curve; worst {} asks {:.0} N m at {:.1} rad/s (t = {:.3} s) where the curve gives {:.0} N m",
                    num("reference_torque_speed_violations").unwrap_or(0.0),
                    w.get("actuator").and_then(serde_json::Value::as_str).unwrap_or("?"),
                    f("torque"),
                    f("joint_velocity"),
                    f("t"),
                    f("limit")
                );
            }
            if let Some(t) = c.get("osc_tick") {
                let p = |k: &str| t.get(k).and_then(serde_json::Value::as_f64).unwrap_or(0.0);
                println!(
                    "  OSC tick: p50 {:.0} µs, p99 {:.0} µs over {} ticks",
                    p("p50_us"),
                    p("p99_us"),
                    t.get("ticks")
                        .and_then(serde_json::Value::as_u64)
                        .unwrap_or(0)
                );
            }
        }
        if let Some(ok) = &s.success {
            if ok.ok {
                println!("  success: yes (on its feet, only the feet touched, no joint limit hit)");
            } else {
                println!("  success: NO: {}", ok.reasons.join("; "));
            }
        }
        for f in &s.faults {
            println!("  fault: {f}");
        }
    }
    if let Some(d) = &s.run_dir {
        println!("{d}");
    }
}

/// The tray controller's lines (Diss. ch. 5; `controller.tray` / `controller.mpc` of
/// `summary.json` from `task::tray`): targets reached and when, the closest approach to the
/// first target not reached, the final tray errors (unless the tray was dropped) and the MPC's
/// plan rate and solve times.
/// Prints nothing for other controllers.
fn print_tray(c: &serde_json::Value) {
    for line in tray_lines(c) {
        println!("{line}");
    }
}

/// The lines of [`print_tray`].
pub(crate) fn tray_lines(c: &serde_json::Value) -> Vec<String> {
    use serde_json::Value;
    let (Some(t), Some(m)) = (c.get("tray"), c.get("mpc")) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    let num = |v: &Value, k: &str| v.get(k).and_then(Value::as_f64);
    let targets = t
        .get("targets")
        .and_then(Value::as_array)
        .map_or(&[][..], Vec::as_slice);
    let when: Vec<String> = targets
        .iter()
        .filter_map(|r| num(r, "reached_at"))
        .map(|a| format!("{a:.1} s"))
        .collect();
    let reached = when.len();
    let mut line = format!("  tray targets: {reached} of {} reached", targets.len());
    if reached > 0 {
        line += &format!(" (at {})", when.join(", "));
    }
    if let Some(d) = targets.get(reached).and_then(|r| num(r, "min_distance")) {
        line += &format!("; target {} came within {:.0} mm", reached + 1, d * 1e3);
    }
    let dropped_at = num(t, "dropped_at");
    if let Some(d) = dropped_at {
        line += &format!("; the tray was dropped at {d:.2} s");
    }
    out.push(line);
    // A dropped tray falls on without a ground under it, so its final error says nothing.
    if let (None, Some(e), Some(a)) = (
        dropped_at,
        num(t, "final_position_error"),
        num(t, "final_orientation_error_deg"),
    ) {
        out.push(format!(
            "  tray at the end: {:.0} mm and {a:.1} deg from the current target",
            e * 1e3
        ));
    }
    if let (Some(rate), Some(p50)) = (
        num(m, "plan_rate_hz"),
        m.get("solve_wall_ms").and_then(|w| num(w, "p50")),
    ) {
        let mut proj = m
            .get("projection")
            .and_then(Value::as_str)
            .unwrap_or("?")
            .to_string();
        // Targets with a projection of their own, grouped in order of first use:
        // "c3plus; miqp for targets 2, 3".
        let mut own: Vec<(&str, Vec<String>)> = Vec::new();
        let targets = m.get("target_projections").and_then(Value::as_array);
        for (i, p) in targets.into_iter().flatten().enumerate() {
            if let Some(p) = p.as_str().filter(|p| *p != proj) {
                match own.iter_mut().find(|(q, _)| *q == p) {
                    Some((_, ids)) => ids.push((i + 1).to_string()),
                    None => own.push((p, vec![(i + 1).to_string()])),
                }
            }
        }
        for (p, ids) in &own {
            let s = if ids.len() > 1 { "s" } else { "" };
            proj += &format!("; {p} for target{s} {}", ids.join(", "));
        }
        let latency = m
            .get("latency_model")
            .and_then(Value::as_str)
            .unwrap_or("?");
        let clock = if latency.contains("thread") {
            "robot's"
        } else {
            "simulated"
        };
        let mut line = format!(
            "  C3 ({proj}): {rate:.0} plans/s on the {clock} clock (latency {latency}), solve wall time p50 {p50:.2} ms"
        );
        // With more than one projection, each one's median.
        if let Some(by) = m
            .get("solve_wall_ms_by_projection")
            .and_then(Value::as_object)
            .filter(|b| b.len() > 1)
        {
            let parts: Vec<String> = by
                .iter()
                .filter_map(|(p, w)| num(w, "p50").map(|v| format!("{p} {v:.2} ms")))
                .collect();
            line += &format!(" ({})", parts.join(", "));
        }
        if let Some(n) = num(m, "solves_over_latency").filter(|n| *n > 0.0) {
            line += &format!(", {n:.0} solves longer than the fixed latency");
        }
        out.push(line);
    }
    out
}

/// The running controller's lines (Diss. 4.6; `controller` of `summary.json` from
/// `task::running`): achieved against commanded speed and yaw rate, stride timing, knee torque
/// saturation and the mean touchdown errors of the Table 4.4 analogue. Prints nothing for other
/// controllers.
fn print_running(c: &serde_json::Value) {
    use serde_json::Value;
    let num = |v: &Value, k: &str| v.get(k).and_then(Value::as_f64);
    let (Some(speed), Some(cmd)) = (
        num(c, "achieved_speed_mean"),
        num(c, "commanded_speed_mean"),
    ) else {
        return;
    };
    let mean = |k: &str| c.get(k).and_then(|d| num(d, "mean")).unwrap_or(f64::NAN);
    let fall = match num(c, "fall_time") {
        Some(t) => format!(", fell at {t:.2} s"),
        None => String::new(),
    };
    println!(
        "  running: forward speed {speed:.2} m/s for {cmd:.2} m/s commanded (means from {:.2} s), yaw rate {:.3} for {:.3} rad/s{fall}",
        num(c, "speed_from").unwrap_or(0.0),
        num(c, "achieved_yaw_rate_mean").unwrap_or(f64::NAN),
        num(c, "commanded_yaw_rate_mean").unwrap_or(f64::NAN),
    );
    println!(
        "  strides: {} touchdowns, stance {:.3} s, flight {:.3} s (means); knee torque at its limit for {:.2} s",
        c.get("touchdowns").and_then(Value::as_u64).unwrap_or(0),
        mean("stance_duration"),
        mean("flight_duration"),
        num(c, "knee_saturated_time").unwrap_or(f64::NAN),
    );
    if let Some(e) = c.get("touchdown_errors") {
        let f = |k: &str| num(e, k).unwrap_or(f64::NAN);
        println!(
            "  touchdown errors (mean |e| over {}): foot forward {:.1} cm, lateral {:.1} cm, vertical {:.1} cm, hip yaw {:.3} rad, toe {:.3} rad",
            e.get("count").and_then(Value::as_u64).unwrap_or(0),
            f("foot_forward_m") * 100.0,
            f("foot_lateral_m") * 100.0,
            f("foot_vertical_m") * 100.0,
            f("hip_yaw_rad"),
            f("toe_rad"),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::tray_lines;
    use serde_json::json;

    fn summary(dropped: Option<f64>) -> serde_json::Value {
        json!({
            "tray": {
                "targets": [
                    { "reached_at": 4.2, "min_distance": 0.03 },
                    { "reached_at": null, "min_distance": 0.07 },
                    { "reached_at": null, "min_distance": null }
                ],
                "dropped_at": dropped,
                "final_position_error": 0.016,
                "final_orientation_error_deg": 6.4
            },
            "mpc": {
                "plan_rate_hz": 40.0,
                "solve_wall_ms": { "p50": 1.2 },
                "projection": "c3plus",
                "latency_model": "fixed 0.025 s"
            }
        })
    }

    #[test]
    fn a_dropped_tray_is_reported_as_dropped_without_its_final_error() {
        let lines = tray_lines(&summary(Some(14.89)));
        assert_eq!(
            lines[0],
            "  tray targets: 1 of 3 reached (at 4.2 s); target 2 came within 70 mm; the tray was dropped at 14.89 s"
        );
        assert!(
            lines.iter().all(|l| !l.contains("tray at the end")),
            "{lines:?}"
        );
        assert!(lines
            .last()
            .unwrap()
            .starts_with("  C3 (c3plus): 40 plans/s"));
    }

    #[test]
    fn targets_with_their_own_projection_are_named_with_each_solve_time() {
        let mut s = summary(None);
        s["mpc"]["target_projections"] = json!(["c3plus", "miqp", "qp", "miqp"]);
        s["mpc"]["solve_wall_ms_by_projection"] =
            json!({ "c3plus": { "p50": 0.8 }, "miqp": { "p50": 9.25 } });
        let lines = tray_lines(&s);
        assert_eq!(
            lines.last().unwrap(),
            "  C3 (c3plus; miqp for targets 2, 4; qp for target 3): 40 plans/s on the simulated \
             clock (latency fixed 0.025 s), solve wall time p50 1.20 ms (c3plus 0.80 ms, miqp 9.25 ms)"
        );
    }

    #[test]
    fn a_tray_still_on_the_plate_reports_its_final_error() {
        let lines = tray_lines(&summary(None));
        assert_eq!(lines.len(), 3, "{lines:?}");
        assert_eq!(
            lines[1],
            "  tray at the end: 16 mm and 6.4 deg from the current target"
        );
    }
}
