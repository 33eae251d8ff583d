//! `ctl run` for `model = "lcs"` tasks (crate::task::c3): C3 on an LCS given as matrices,
//! the LCS (Lemke) as the plant. Writes `runs/<task>-<stamp>/` with `run.mcap`
//! (`/lcs/state`, `/lcs/input`, `/lcs/lambda`, `/c3/solve`), `summary.json` and
//! `resolved.toml`, and prints per-solve time statistics, ADMM iterations and the final state.

use crate::config;
use crate::task::c3::{simulate_lcs, LcsSummary};
use crate::task::run::{self, make_run_dir};
use std::path::Path;
use std::process::ExitCode;

/// Runs an LCS task; `sets` are the `--set` overrides (`duration` is refused: use `steps`).
pub(super) fn run(task: &Path, sets: &[(String, String)], out: &Path, quiet: bool) -> ExitCode {
    if sets.iter().any(|(k, _)| k == "duration") {
        eprintln!("error: an LCS task counts steps of lcs.dt: use --set steps=N, not --duration");
        return ExitCode::from(2);
    }
    // The LCS loop is deterministic: there is no seed to set.
    let sets: Vec<(String, String)> = sets
        .iter()
        .filter(|(k, _)| k != "sim.seed")
        .cloned()
        .collect();
    let cfg = match config::load_lcs_task(task, &sets) {
        Ok(t) => t,
        Err(e) => {
            eprint!("{}", config::render_all(&e));
            eprintln!("error: {} has problems; nothing was run", task.display());
            return ExitCode::from(2);
        }
    };
    let dir = match make_run_dir(out, &cfg.name) {
        Ok(d) => d,
        Err(e) => {
            eprintln!(
                "error: cannot create a run folder under {}: {e}",
                out.display()
            );
            return ExitCode::from(2);
        }
    };
    if let Err(e) = std::fs::write(
        dir.join("resolved.toml"),
        cfg.resolved_toml().unwrap_or_default(),
    ) {
        eprintln!("error: writing {}: {e}", dir.display());
        return ExitCode::from(2);
    }
    let _ = ctrlc::set_handler(|| run::INTERRUPT.store(true, std::sync::atomic::Ordering::Relaxed));
    let summary = match simulate_lcs(&cfg, Some(&dir)) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let json = serde_json::to_string_pretty(&summary).unwrap_or_default();
    if let Err(e) = std::fs::write(dir.join("summary.json"), json + "\n") {
        eprintln!("error: writing summary.json: {e}");
        return ExitCode::from(2);
    }
    print_summary(&summary, quiet);
    match (summary.ending, summary.success) {
        (run::Ending::Completed, Some(false)) => ExitCode::from(1),
        (run::Ending::Completed, _) => ExitCode::SUCCESS,
        _ => ExitCode::from(1),
    }
}

fn fmt(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.4}")).collect();
    format!("[{}]", parts.join(", "))
}

fn print_summary(s: &LcsSummary, quiet: bool) {
    if !quiet {
        println!(
            "{}: {:?} after {} steps of {} s ({:.2} s simulated) in {:.2} s wall; C3 ({}, {} ADMM iterations): {} solves, p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs ({:.0} Hz at p50), {} fallbacks{}",
            s.task,
            s.ending,
            s.steps,
            s.dt,
            s.duration,
            s.wall_time,
            s.projection,
            s.admm_iterations,
            s.solves,
            s.solve_time.p50_us,
            s.solve_time.p99_us,
            s.solve_time.max_us,
            s.solve_time.rate_hz_p50,
            s.fallbacks,
            if s.projection == "miqp" {
                format!(", {:.1} QP relaxations per solve", s.projection_nodes_mean)
            } else {
                String::new()
            }
        );
        println!(
            "  per solve: QP steps {:.0} µs, projections {:.0} µs (means)",
            s.qp_step_mean_us, s.projection_mean_us
        );
        println!(
            "  contact steps per pair {:?}, largest λ {}; state {} -> {} (max |x| {:.4})",
            s.contact_steps,
            fmt(&s.max_lambda),
            fmt(&s.initial_state),
            fmt(&s.final_state),
            s.final_max_abs
        );
        match (s.success, s.success_step) {
            (Some(true), Some(k)) => println!("  success: inside the state box from step {k}"),
            (Some(false), _) => println!("  FAILED: the state never stayed inside the box"),
            _ => {}
        }
        for f in &s.faults {
            println!("  fault: {f}");
        }
    }
    if let Some(d) = &s.run_dir {
        println!("{d}");
    }
}
