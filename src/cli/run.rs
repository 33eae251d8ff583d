//! `ctl run TASK.toml`: validate, assemble, simulate, and write `runs/<task>-<stamp>/`.

use crate::config;
use crate::log::Level;
use crate::sim::Simulator;
use crate::task::logging::RunLogger;
use crate::task::run::{self, make_run_dir, Observer, RunOptions, Summary};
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
    /// No progress bar and no summary on stderr/stdout except the run folder.
    #[arg(long)]
    quiet: bool,
    /// Also serve the run's channels live on a Foxglove WebSocket server on localhost, paced at
    /// real time (open ws://127.0.0.1:PORT in Foxglove).
    #[arg(long)]
    live: bool,
    /// Port of the live server (0: any free port).
    #[arg(long, default_value_t = 8765)]
    live_port: u16,
}

struct Progress {
    bar: Option<indicatif::ProgressBar>,
    logger: Option<RunLogger>,
    every: u64,
    /// Wall-clock start when pacing at real time (`--live`).
    pace: Option<std::time::Instant>,
}

impl Observer for Progress {
    fn on_step(&mut self, sim: &Simulator, commanded: &[f64]) {
        if let Some(l) = self.logger.as_mut() {
            l.on_step(sim, commanded);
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
    let resolved = task.resolved_toml().unwrap_or_default();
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
    // The resolved config and the robot files, so the folder reproduces the run.
    let write = |name: &str, text: &str| std::fs::write(dir.join(name), text);
    let mut io = write("resolved.toml", &resolved);
    for (name, r) in [
        ("robot.toml", Some(&task.robot)),
        ("controller_robot.toml", task.controller_robot.as_ref()),
    ] {
        if let Some(r) = r {
            if let Ok(text) = std::fs::read_to_string(&r.source) {
                io = io.and(write(name, &text));
            }
            io = io.and(write(
                &format!("{}.urdf", name.trim_end_matches(".toml")),
                &r.urdf_text,
            ));
        }
    }
    if let Err(e) = io {
        eprintln!("error: writing {}: {e}", dir.display());
        return ExitCode::from(2);
    }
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
        logger: None,
        every: 100,
        pace: None,
    };
    // The logger needs the simulator's world: open it on the first step.
    struct Lazy<'a> {
        inner: &'a mut Progress,
        dir: PathBuf,
        urdf: String,
        config: String,
        open_error: Option<String>,
        mirror: Option<Box<dyn crate::log::recorder::Mirror>>,
    }
    impl Observer for Lazy<'_> {
        fn on_step(&mut self, sim: &Simulator, commanded: &[f64]) {
            if self.inner.logger.is_none() && self.open_error.is_none() {
                let mirror = self.mirror.take();
                let paced = mirror.is_some();
                match RunLogger::create(
                    &self.dir.join("run.mcap"),
                    sim,
                    &self.urdf,
                    &self.config,
                    mirror,
                ) {
                    Ok(mut l) => {
                        l.event(0.0, Level::Info, "run started");
                        self.inner.logger = Some(l);
                        if paced {
                            self.inner.pace = Some(std::time::Instant::now());
                        }
                    }
                    Err(e) => self.open_error = Some(e.to_string()),
                }
            }
            self.inner.on_step(sim, commanded);
        }
    }
    let mut lazy = Lazy {
        inner: &mut obs,
        dir: dir.clone(),
        urdf: task.robot.urdf_text.clone(),
        config: resolved.clone(),
        open_error: None,
        mirror: live.map(|l| Box::new(l) as Box<dyn crate::log::recorder::Mirror>),
    };
    let result = run::simulate(&task, &RunOptions::default(), &mut lazy);
    let open_error = lazy.open_error.take();
    if let Some(b) = &obs.bar {
        b.finish_and_clear();
    }
    let (mut summary, _sim) = match result {
        Ok(x) => x,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    summary.run_dir = Some(dir.display().to_string());
    if let Some(e) = open_error {
        summary.faults.push(format!("log not written: {e}"));
    }
    if let Some(l) = obs.logger.as_mut() {
        let level = if summary.faults.is_empty() {
            Level::Info
        } else {
            Level::Error
        };
        for f in summary.faults.clone() {
            l.event(summary.duration, level, &f);
        }
        l.event(
            summary.duration,
            Level::Info,
            &format!("run ended: {:?}", summary.ending),
        );
        if let Some(e) = l.finish() {
            summary.faults.push(format!("log error: {e}"));
        }
    }
    let json = serde_json::to_string_pretty(&summary).unwrap_or_default();
    if let Err(e) = std::fs::write(dir.join("summary.json"), json + "\n") {
        eprintln!("error: writing summary.json: {e}");
        return ExitCode::from(2);
    }
    print_summary(&summary, args.quiet);
    match summary.ending {
        run::Ending::Completed => ExitCode::SUCCESS,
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
        for f in &s.faults {
            println!("  fault: {f}");
        }
    }
    if let Some(d) = &s.run_dir {
        println!("{d}");
    }
}
