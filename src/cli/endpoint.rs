//! `ctl serve-sim TASK --endpoint URL [--rate R]` (the simulator as the robot process) and
//! `ctl run TASK --endpoint URL` (the controller against a robot process): both over LCM
//! (issue #7; `task::endpoint`). Each writes a run folder with `run.mcap`, `summary.json` and
//! `resolved.toml`.

use crate::config::{self, LoadedTask};
use crate::log::Level;
use crate::sim::Simulator;
use crate::task::endpoint::{self, EndpointOptions, EndpointSummary, ServeOptions};
use crate::task::logging::RunLogger;
use crate::task::run::{self, make_run_dir, Ending, Observer};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The default LCM URL (liblcm's, host-local).
pub const DEFAULT_URL: &str = "udpm://239.255.76.67:7667?ttl=0";

/// Arguments of `ctl serve-sim`.
#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// The task file (its simulated world and robot).
    task: PathBuf,
    /// LCM provider URL: udpm://ADDR:PORT?ttl=N, memq://NAME or file://PATH?mode=w.
    #[arg(long, default_value = DEFAULT_URL)]
    endpoint: String,
    /// Simulated seconds per wall-clock second (1: real time).
    #[arg(long, default_value_t = 1.0)]
    rate: f64,
    /// Override a config value (dotted path; repeatable).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    set: Vec<String>,
    /// Simulated duration (s), instead of the task's.
    #[arg(long)]
    duration: Option<f64>,
    /// How long to hold the initial state waiting for the first command (s).
    #[arg(long, default_value_t = 30.0)]
    wait: f64,
    /// Fault injection: fraction of state messages not sent (0..1).
    #[arg(long, default_value_t = 0.0)]
    drop_states: f64,
    /// Fault injection: extra delay of every state message (s).
    #[arg(long, default_value_t = 0.0)]
    delay_states: f64,
    /// Fault injection: fraction of object state messages not sent (0..1).
    #[arg(long, default_value_t = 0.0)]
    drop_objects: f64,
    /// Rate of the tracked objects' states (Hz; default the robot's `lcm.object_rate`).
    #[arg(long)]
    object_rate: Option<f64>,
    /// Publish the objects' poses without velocities (a pose-only tracker such as AprilTags;
    /// the controller differentiates them).
    #[arg(long)]
    object_pose_only: bool,
    /// Folder in which the run folder is made.
    #[arg(long, default_value = "runs")]
    out: PathBuf,
    /// Print only the run folder.
    #[arg(long)]
    quiet: bool,
}

fn load(task: &Path, set: &[String], duration: Option<f64>) -> Result<LoadedTask, ExitCode> {
    let mut sets = Vec::new();
    for s in set {
        match config::parse_set(s) {
            Ok(kv) => sets.push(kv),
            Err(e) => {
                eprintln!("error: --set {s}: {e}");
                return Err(ExitCode::from(2));
            }
        }
    }
    if let Some(d) = duration {
        sets.push(("duration".into(), d.to_string()));
    }
    config::load_task(task, &sets).map_err(|e| {
        eprint!("{}", config::render_all(&e));
        eprintln!("error: {} has problems; nothing was run", task.display());
        ExitCode::from(2)
    })
}

fn run_dir(out: &Path, name: &str, resolved: &str) -> Result<PathBuf, ExitCode> {
    let dir = make_run_dir(out, name).map_err(|e| {
        eprintln!(
            "error: cannot create a run folder under {}: {e}",
            out.display()
        );
        ExitCode::from(2)
    })?;
    std::fs::write(dir.join("resolved.toml"), resolved).map_err(|e| {
        eprintln!("error: writing {}: {e}", dir.display());
        ExitCode::from(2)
    })?;
    Ok(dir)
}

fn write_summary<T: serde::Serialize>(dir: &Path, s: &T) -> Result<(), ExitCode> {
    let json = serde_json::to_string_pretty(s).unwrap_or_default();
    let path = dir.join("summary.json");
    std::fs::write(&path, json + "\n").map_err(|e| {
        eprintln!("error: writing {}: {e}", path.display());
        ExitCode::from(2)
    })
}

/// Opens the run logger on the first step (it needs the simulator's world).
struct LazyLog {
    path: PathBuf,
    urdf: String,
    config: String,
    logger: Option<RunLogger>,
    error: Option<String>,
}

impl Observer for LazyLog {
    fn on_step(&mut self, sim: &Simulator, commanded: &[f64]) {
        if self.logger.is_none() && self.error.is_none() {
            match RunLogger::create(&self.path, sim, &self.urdf, &self.config, None) {
                Ok(mut l) => {
                    l.event(0.0, Level::Info, "serve-sim started");
                    self.logger = Some(l);
                }
                Err(e) => self.error = Some(e.to_string()),
            }
        }
        if let Some(l) = self.logger.as_mut() {
            l.on_step(sim, commanded);
        }
    }
}

/// Runs `ctl serve-sim`.
pub fn serve(args: ServeArgs) -> ExitCode {
    let task = match load(&args.task, &args.set, args.duration) {
        Ok(t) => t,
        Err(c) => return c,
    };
    let resolved = task.resolved_toml().unwrap_or_default();
    let dir = match run_dir(&args.out, &format!("{}-serve", task.task.name), &resolved) {
        Ok(d) => d,
        Err(c) => return c,
    };
    let _ = ctrlc::set_handler(|| run::INTERRUPT.store(true, std::sync::atomic::Ordering::Relaxed));
    if !args.quiet {
        eprintln!(
            "serve-sim: {} on {} (state `{}`, commands `{}`), {}x real time; waiting for the first command",
            task.task.name, args.endpoint, task.robot.lcm.state_channel, task.robot.lcm.input_channel, args.rate
        );
    }
    let mut log = LazyLog {
        path: dir.join("run.mcap"),
        urdf: task.robot.urdf_text.clone(),
        config: resolved,
        logger: None,
        error: None,
    };
    let opts = ServeOptions {
        url: args.endpoint.clone(),
        rate: args.rate,
        duration: None,
        wait_for_command: args.wait,
        drop_states: args.drop_states,
        state_delay: args.delay_states,
        drop_objects: args.drop_objects,
        object_rate: args.object_rate,
        object_pose_only: args.object_pose_only,
    };
    let result = endpoint::serve_sim(&task, &opts, &mut log);
    let (mut s, _sim) = match result {
        Ok(x) => x,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    if let Some(e) = log.error.take() {
        s.log_error = Some(format!("not written: {e}"));
    }
    if let Some(l) = log.logger.as_mut() {
        for f in s.faults.clone() {
            l.event(s.duration, Level::Warning, &f);
        }
        l.event(
            s.duration,
            Level::Info,
            &format!("serve-sim ended: {:?}", s.ending),
        );
        s.log_error = l.finish();
    }
    let log_whole = super::log_whole(&dir, s.log_error.as_deref());
    if let Err(c) = write_summary(&dir, &s) {
        return c;
    }
    if !args.quiet {
        println!(
            "{} (serve-sim): {:?} after {:.3} s simulated in {:.2} s wall; {} states published ({:.0} Hz), {} commands ({} rejected), {} steps on timed-out commands, {} late steps",
            s.task, s.ending, s.duration, s.wall_time, s.states_published, s.state_rate, s.commands,
            s.commands_rejected, s.input_timeout_steps, s.late_steps
        );
        println!("  simulation step {:.2} ms", s.dt * 1e3);
        if s.object_states_published > 0 {
            println!(
                "  {} object states published (`lcmt_object_state` on `{}`), {} dropped",
                s.object_states_published, task.robot.lcm.object_channel, s.object_states_dropped
            );
        }
        if let Some(f) = &s.flight {
            match f.touchdown {
                Some(td) => println!(
                    "  flight: lift-off {:.3} s, touchdown {:.3} s ({:.0} ms in the air)",
                    f.liftoff,
                    td,
                    (td - f.liftoff) * 1e3
                ),
                None => println!("  flight: lift-off {:.3} s, ended in the air", f.liftoff),
            }
        }
        if let Some(sc) = &s.success {
            if sc.ok {
                println!("  success: yes");
            } else {
                println!("  success: no ({})", sc.reasons.join("; "));
            }
        }
        for f in &s.faults {
            println!("  fault: {f}");
        }
    }
    println!("{}", dir.display());
    match s.ending {
        Ending::Completed if log_whole => ExitCode::SUCCESS,
        _ => ExitCode::from(1),
    }
}

/// `ctl run TASK --endpoint URL`: the task was loaded by `ctl run`.
pub fn run_against(task: &LoadedTask, url: &str, out: &Path, quiet: bool) -> ExitCode {
    let resolved = task.resolved_toml().unwrap_or_default();
    let dir = match run_dir(out, &task.task.name, &resolved) {
        Ok(d) => d,
        Err(c) => return c,
    };
    let _ = ctrlc::set_handler(|| run::INTERRUPT.store(true, std::sync::atomic::Ordering::Relaxed));
    if !quiet {
        eprintln!(
            "run: {} against {url} at {} Hz (state `{}`, commands `{}`)",
            task.task.name,
            task.robot.lcm.control_rate,
            task.robot.lcm.state_channel,
            task.robot.lcm.input_channel
        );
    }
    let opts = EndpointOptions {
        url: url.to_string(),
        duration: None,
        connect_timeout: 30.0,
        lost_timeout: 1.0,
    };
    let s = match endpoint::run_endpoint(task, &opts, Some(&dir.join("run.mcap")), &resolved) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let log_whole = super::log_whole(&dir, s.log_error.as_deref());
    if let Err(c) = write_summary(&dir, &s) {
        return c;
    }
    if !quiet {
        print_endpoint(&s);
    }
    println!("{}", dir.display());
    match (s.ending, &s.safe_mode) {
        (Ending::Completed, None) if log_whole => ExitCode::SUCCESS,
        _ => ExitCode::from(1),
    }
}

fn print_endpoint(s: &EndpointSummary) {
    println!(
        "{} (endpoint {}): {:?} after {:.3} s robot time, {} ticks at {} Hz in {:.2} s wall",
        s.task, s.endpoint, s.ending, s.duration, s.ticks, s.rate, s.wall_time
    );
    println!(
        "  tick jitter p50 {:.0} µs / p99 {:.0} µs, compute p50 {:.0} µs / p99 {:.0} µs, {} deadline misses, state age p50 {:.0} µs / p99 {:.0} µs",
        s.tick_jitter.p50_us, s.tick_jitter.p99_us, s.tick_compute.p50_us, s.tick_compute.p99_us,
        s.deadline_misses, s.state_age.p50_us, s.state_age.p99_us
    );
    println!(
        "  {} states, {} commands, {} rejected, {} clamped ticks, safe mode: {}",
        s.link.states,
        s.link.commands,
        s.rejected.total(),
        s.clamped_ticks,
        s.safe_mode.as_deref().unwrap_or("no")
    );
    if let Some(a) = &s.object_state_age {
        println!(
            "  {} object states (`lcmt_object_state`{}), age p50 {:.0} ms / p99 {:.0} ms / max {:.0} ms",
            s.link.object_states,
            if s.link.object_velocity_estimates > 0 {
                ", velocities differentiated from the poses"
            } else {
                ""
            },
            a.p50_us * 1e-3,
            a.p99_us * 1e-3,
            a.max_us * 1e-3
        );
    }
    if let Some(c) = &s.controller {
        for line in super::run::tray_lines(c) {
            println!("{line}");
        }
    }
    if s.diagnostics_published > 0 {
        println!(
            "  {} diagnostics messages published",
            s.diagnostics_published
        );
    }
    for f in &s.faults {
        println!("  fault: {f}");
    }
}
