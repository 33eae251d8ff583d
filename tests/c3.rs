//! C3 on `model = "lcs"` tasks end to end: `tasks/cartpole_softwalls.toml` (c3.md §5) loads,
//! matches the cartpole built from its physical parameters, and is balanced by C3 with each
//! projection in closed loop with the LCS plant (Lemke), using the wall; `ctl run` writes the
//! run folder and summary; bad matrices are reported at their line with the expected shape.

use ctl::config::{self, LcsTaskConfig};
use ctl::task::c3::{build_lcs, simulate_lcs};
use std::path::{Path, PathBuf};
use std::process::Command;

const TASK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tasks/cartpole_softwalls.toml");

fn load(sets: &[(&str, &str)]) -> LcsTaskConfig {
    let sets: Vec<(String, String)> = sets
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    config::load_lcs_task(TASK, &sets).unwrap_or_else(|e| panic!("{}", config::render_all(&e)))
}

#[test]
fn task_file_is_the_cartpole_of_the_paper() {
    let cfg = load(&[]);
    let lcs = build_lcs(&cfg).unwrap();
    assert_eq!(lcs.dims(), (4, 2, 1));
    assert_eq!(lcs.horizon(), 5);
    let (mp, mc, lp, lc, g, dt) = (0.411, 0.978, 0.6, 0.4267, 9.81, 0.01);
    let k = lcs.knot(0);
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12 * b.abs().max(1.0);
    assert!(close(k.A[(2, 1)], dt * g * mp / mc));
    assert!(close(k.A[(3, 1)], dt * g * (mc + mp) / (lc * mc)));
    assert!(close(k.B[(3, 0)], dt / (lc * mc)));
    let b = -1.0 / (mc * lc) + lp * (mc + mp) / (mc * mp * lc * lc);
    assert!(close(k.D[(3, 0)], dt * b) && close(k.D[(3, 1)], -dt * b));
    assert!(close(k.E[(0, 1)], lp) && close(k.F[(1, 1)], 0.01));
    // Starts inside the right wall: λ = [5, 0] from the plant's LCP.
    let x0 = nalgebra::DVector::from_column_slice(&cfg.initial.x);
    let (_, lambda) = lcs.simulate(&x0, &nalgebra::DVector::zeros(1)).unwrap();
    assert!((lambda[0] - 5.0).abs() < 1e-12 && lambda[1] == 0.0);
}

#[test]
fn c3_balances_the_cartpole_with_each_projection() {
    for projection in ["\"miqp\"", "\"c3plus\"", "\"qp\""] {
        let cfg = load(&[("c3.projection", projection), ("steps", "700")]);
        let s = simulate_lcs(&cfg, None).unwrap();
        assert_eq!(s.steps, 700, "{projection}");
        assert_eq!(s.fallbacks, 0, "{projection}: {:?}", s.first_failure);
        assert_eq!(s.success, Some(true), "{projection}: {s:?}");
        // Cart position and pole angle (and the velocities) near 0 at the end.
        assert!(
            s.final_state[0].abs() < 1e-3,
            "{projection}: {:?}",
            s.final_state
        );
        assert!(
            s.final_state[1].abs() < 1e-3,
            "{projection}: {:?}",
            s.final_state
        );
        assert!(s.final_max_abs < 1e-2, "{projection}: {:?}", s.final_state);
        // The right wall carried load (the start is inside it, so its force is what turns the
        // pole back) and the left wall was not needed.
        assert!(
            s.contact_steps[0] >= 5,
            "{projection}: {:?}",
            s.contact_steps
        );
        assert!(s.max_lambda[0] > 5.0, "{projection}: {:?}", s.max_lambda);
        assert_eq!(s.solves, 700);
        assert!(s.solve_time.p50_us > 0.0 && s.solve_time.p99_us >= s.solve_time.p50_us);
        if projection == "\"miqp\"" {
            assert!(
                s.projection_nodes_mean >= 50.0,
                "{}",
                s.projection_nodes_mean
            );
        }
    }
}

#[test]
fn without_control_the_pole_falls_against_the_wall() {
    // Negative control: with zero input from the same start the pole falls (the upright is
    // unstable), so the closed-loop success above is C3's doing.
    let cfg = load(&[]);
    let lcs = build_lcs(&cfg).unwrap();
    let mut x = nalgebra::DVector::from_column_slice(&cfg.initial.x);
    let u = nalgebra::DVector::zeros(1);
    let mut inside = 0;
    for _ in 0..400 {
        x = lcs.simulate(&x, &u).unwrap().0;
        inside = if x.amax() <= 0.1 { inside + 1 } else { 0 };
        assert!(
            inside < 30,
            "the uncontrolled cartpole must not balance: {x}"
        );
    }
}

fn write_bad(dir: &Path, from: &str, to: &str) -> PathBuf {
    let text = std::fs::read_to_string(TASK).unwrap();
    assert!(text.contains(from), "{from}");
    let path = dir.join("bad.toml");
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    path
}

#[test]
fn wrong_dimensions_are_located_and_named() {
    let tmp = tempfile::tempdir().unwrap();
    let cases = [
        (
            "H = [\n    [0.0],\n    [0.0],\n]",
            "H = [\n    [0.0],\n]",
            "lcs.H is 1×1, expected 2×1",
        ),
        (
            "c = [0.35, 0.35]",
            "c = [0.35]",
            "lcs.c has 1 entries, expected 2",
        ),
        (
            "U = [1000.0, 1000.0, 1000.0, 1000.0, 1.0, 1.0, 0.0]",
            "U = [1000.0, 1.0, 0.0]",
            "c3.U has 3 entries, expected 7",
        ),
        (
            "x = [0.1, -0.5, 0.5, -0.4]",
            "x = [0.1]",
            "initial.x has 1 entries, expected 4",
        ),
        (
            "rho_scale = 2.0",
            "rho_scale = -2.0",
            "rho_scale = -2 is not positive",
        ),
    ];
    for (from, to, want) in cases {
        let path = write_bad(tmp.path(), from, to);
        let e = config::load_lcs_task(&path, &[]).unwrap_err();
        let text = e.to_string();
        assert!(text.contains(want), "{want}: {text}");
        let err = &e.errors[0];
        assert!(err.line > 0, "{want}: located {err}");
        let src = std::fs::read_to_string(&path).unwrap();
        let line = src.lines().nth(err.line - 1).unwrap();
        let key = want.split([' ', '.']).nth(1).unwrap_or(want);
        assert!(
            line.contains(key) || src[err.span.clone().unwrap()].contains('['),
            "{want}: line {} is `{line}`",
            err.line
        );
    }
    // C3+ without η weights.
    let path = write_bad(tmp.path(), "G_eta = [1.0, 1.0]\n", "");
    let e =
        config::load_lcs_task(&path, &[("c3.projection".into(), "\"c3plus\"".into())]).unwrap_err();
    assert!(e.to_string().contains("needs c3.G_eta"), "{e}");
}

#[test]
fn ctl_run_writes_the_folder_and_reports_solve_times() {
    let tmp = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_ctl"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "run",
            "tasks/cartpole_softwalls.toml",
            "--set",
            "steps=400",
            "--set",
            "c3.projection=\"c3plus\"",
            "--out",
        ])
        .arg(tmp.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("p50") && stdout.contains("p99") && stdout.contains("success"));
    let dir = PathBuf::from(stdout.trim().lines().last().unwrap());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["projection"], "c3plus");
    assert_eq!(summary["success"], true);
    assert_eq!(summary["admm_iterations"], 10);
    assert_eq!(summary["steps"], 400);
    assert_eq!(summary["final_state"].as_array().unwrap().len(), 4);
    let log = ctl::log::read::read_log(dir.join("run.mcap")).unwrap();
    for topic in ["/lcs/state", "/lcs/input", "/lcs/lambda", "/c3/solve"] {
        assert_eq!(log.channel(topic).unwrap().message_count, 400, "{topic}");
    }
    let resolved = std::fs::read_to_string(dir.join("resolved.toml")).unwrap();
    assert!(resolved.contains("projection = \"c3plus\"") && resolved.contains("steps = 400"));
    // --duration is refused with a hint.
    let o = Command::new(env!("CARGO_BIN_EXE_ctl"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["run", "tasks/cartpole_softwalls.toml", "--duration", "1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("steps=N"));
}
