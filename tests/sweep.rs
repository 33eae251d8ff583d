//! `ctl sweep` end to end through the binary, on short Rabbit walks (0.2 s): a 2 x 2 x 2 sweep
//! (rows, parameter values, seeds, normalised column, per-cell success rates with their 95 %
//! intervals, heatmap PNG, failed runs logged), resume
//! (nothing rerun), shards merged = the unsharded table, a changed sweep refused on resume, and
//! bad sweep files reported at file:line with exit 2, a large grid pointing to cells.csv, and
//! files that cannot be written reported with exit 1.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn ctl() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ctl"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn task() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tasks/rabbit_walk.toml")
        .display()
        .to_string()
}

/// A 2 (impact mode) x 2 (mu) sweep, 2 trials, seed 5; the default-mode runs "fail".
fn sweep_text(trials: u32) -> String {
    format!(
        r#"name = "t"
task = "{}"
trials = {trials}
seed = 5
set = {{ duration = 0.2 }}
metrics = ["controller.rms_joint_velocity_error_impacting_leg", "max_penetration", "controller.impact_mode"]
success = 'controller.impact_mode == "Invariant"'
normalize = ["controller.rms_joint_velocity_error_impacting_leg"]

[[parameters]]
path = "controller.osc.impact_mode"
values = ["invariant", "default"]

[[parameters]]
path = "world.mu"
linspace = [0.6, 0.8, 2]

[heatmap]
x = "world.mu"
y = "controller.osc.impact_mode"
value = "controller.rms_joint_velocity_error_impacting_leg_normalized"
"#,
        task()
    )
}

/// A one-trial sweep of 0.05 s walks over `world.mu` with the values `values` (a TOML line).
fn mu_sweep(name: &str, values: &str) -> String {
    format!(
        r#"name = "{name}"
task = "{}"
trials = 1
seed = 5
set = {{ duration = 0.05 }}
success = 'controller.impact_mode == "Invariant"'

[[parameters]]
path = "world.mu"
{values}
"#,
        task()
    )
}

fn write_sweep(dir: &Path, text: &str) -> PathBuf {
    std::fs::create_dir_all(dir).expect("mkdir");
    let p = dir.join("sweep.toml");
    std::fs::write(&p, text).expect("write");
    p
}

fn run(args: &[&str]) -> Output {
    ctl().args(args).output().expect("ctl runs")
}

fn ok(o: &Output) -> String {
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "exit {:?}\n{stdout}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    stdout
}

/// The stderr of a call that must exit with 1.
fn exit_1_stderr(o: &Output) -> String {
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    stderr
}

/// The summary line says `ran` runs were run now and `skipped` skipped as done.
fn assert_ran(stdout: &str, ran: usize, skipped: usize) {
    let want = format!("({ran} run now, {skipped} skipped as done)");
    assert!(stdout.contains(&want), "want {want}:\n{stdout}");
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// The CSV without its last column (wall time).
fn without_wall_time(csv: &str) -> String {
    csv.lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(a, _)| a))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn sweep_runs_every_cell_and_trial_and_resumes() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = write_sweep(tmp.path(), &sweep_text(2));
    let out = tmp.path().join("out");
    let started = std::time::Instant::now();
    let stdout = ok(&run(&["sweep", s(&file), "--out", s(&out)]));
    eprintln!("8-run sweep: {:.2} s wall", started.elapsed().as_secs_f64());
    assert!(
        stdout.contains("8/8 runs done (8 run now, 0 skipped as done)"),
        "{stdout}"
    );
    assert!(stdout.contains("4 succeeded, 4 failed"), "{stdout}");
    // One line per cell: both trials of the invariant cells succeed, none of the default ones.
    for (cell, mode, mu, line) in [
        (
            0,
            "invariant",
            "0.6",
            "2 of 2 succeeded, 100 % (95 % CI 34-100 %)",
        ),
        (
            1,
            "invariant",
            "0.8",
            "2 of 2 succeeded, 100 % (95 % CI 34-100 %)",
        ),
        (
            2,
            "default",
            "0.6",
            "0 of 2 succeeded, 0 % (95 % CI 0-66 %)",
        ),
        (
            3,
            "default",
            "0.8",
            "0 of 2 succeeded, 0 % (95 % CI 0-66 %)",
        ),
    ] {
        let want =
            format!("cell {cell} (controller.osc.impact_mode = {mode}, world.mu = {mu}): {line}");
        assert!(stdout.contains(&want), "{want}\n{stdout}");
    }
    let cells = std::fs::read_to_string(out.join("cells.csv")).expect("cells.csv");
    let cells: Vec<Vec<&str>> = cells.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(
        cells[0],
        [
            "cell",
            "controller.osc.impact_mode",
            "world.mu",
            "trials",
            "succeeded",
            "success_rate",
            "success_ci95_low",
            "success_ci95_high"
        ]
    );
    assert_eq!(cells.len(), 5, "{cells:?}");
    assert_eq!(
        cells[1],
        [
            "0",
            "invariant",
            "0.6",
            "2",
            "2",
            "1.0000",
            "0.3424",
            "1.0000"
        ]
    );
    assert_eq!(
        cells[4],
        ["3", "default", "0.8", "2", "0", "0.0000", "0.0000", "0.6576"]
    );
    // The sweep's summary.json: the same per cell, and over all 8 runs.
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("summary.json")).expect("summary.json"),
    )
    .expect("json");
    assert_eq!(summary["name"], "t");
    assert_eq!(
        (summary["runs"].as_u64(), summary["trials"].as_u64()),
        (Some(8), Some(8))
    );
    assert_eq!(summary["succeeded"], 4);
    assert_eq!(summary["success_rate"], 0.5);
    let ci: Vec<f64> = summary["success_ci95"]
        .as_array()
        .expect("interval")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect();
    assert!(
        (ci[0] - 0.2152).abs() < 1e-4 && (ci[1] - 0.7848).abs() < 1e-4,
        "{ci:?}"
    );
    let c2 = &summary["cells"][2];
    assert_eq!(c2["cell"], 2);
    assert_eq!(c2["parameters"]["controller.osc.impact_mode"], "default");
    assert_eq!(c2["parameters"]["world.mu"], 0.6);
    assert_eq!(
        (c2["trials"].as_u64(), c2["succeeded"].as_u64()),
        (Some(2), Some(0))
    );

    let csv = std::fs::read_to_string(out.join("results.csv")).expect("results.csv");
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 9, "{csv}");
    let header: Vec<&str> = lines[0].split(',').collect();
    assert_eq!(
        header,
        [
            "run",
            "cell",
            "controller.osc.impact_mode",
            "world.mu",
            "trial",
            "seed",
            "success",
            "controller.rms_joint_velocity_error_impacting_leg",
            "max_penetration",
            "controller.impact_mode",
            "controller.rms_joint_velocity_error_impacting_leg_normalized",
            "wall_time_s"
        ]
    );
    let rows: Vec<Vec<&str>> = lines[1..].iter().map(|l| l.split(',').collect()).collect();
    for (i, r) in rows.iter().enumerate() {
        let (cell, trial) = (i / 2, i % 2);
        assert_eq!(r[0], i.to_string());
        assert_eq!(r[1], cell.to_string());
        assert_eq!(r[2], ["invariant", "default"][cell / 2], "{r:?}");
        assert_eq!(r[3], ["0.6", "0.8"][cell % 2], "{r:?}");
        assert_eq!(r[4], trial.to_string());
        assert_eq!(r[5], (5 + trial).to_string());
        assert_eq!(r[6], if cell < 2 { "true" } else { "false" }, "{r:?}");
        assert_eq!(r[9], if cell < 2 { "Invariant" } else { "Default" });
    }
    let normalized: Vec<f64> = rows
        .iter()
        .map(|r| r[10].parse().expect("number"))
        .collect();
    let max = normalized.iter().copied().fold(f64::MIN, f64::max);
    assert_eq!(max, 1.0, "{normalized:?}");
    assert!(normalized.iter().all(|x| *x > 0.0 && *x <= 1.0));

    // The run files, the copy of the sweep file, and logs for the 4 failed runs only.
    let run_file = out.join("runs/0003-01.json");
    let rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&run_file).expect("run file")).expect("json");
    assert_eq!(rec["seed"], 6);
    assert_eq!(rec["summary"]["ending"], "completed");
    assert_eq!(
        std::fs::read_to_string(out.join("sweep.toml")).expect("copy"),
        sweep_text(2)
    );
    for cell in 0..4 {
        for trial in 0..2 {
            let log = out.join(format!("logs/{cell:04}-{trial:02}/run.mcap"));
            assert_eq!(log.exists(), cell >= 2, "{log:?}");
        }
    }
    assert!(out.join("logs/0002-00/summary.json").exists());

    // The heatmap is a PNG of a plausible size.
    let png = std::fs::read(out.join("heatmap.png")).expect("heatmap.png");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&png[12..16], b"IHDR");
    let w = u32::from_be_bytes(png[16..20].try_into().expect("4 bytes"));
    let h = u32::from_be_bytes(png[20..24].try_into().expect("4 bytes"));
    assert!(
        (400..4000).contains(&w) && (300..4000).contains(&h),
        "{w} x {h}"
    );

    // Again: nothing is rerun, no run file is rewritten, the table is the same.
    let mtime = std::fs::metadata(&run_file)
        .and_then(|m| m.modified())
        .expect("mtime");
    let stdout = ok(&run(&["sweep", s(&file), "--out", s(&out), "--jobs", "1"]));
    assert_ran(&stdout, 0, 8);
    assert_eq!(
        std::fs::metadata(&run_file)
            .and_then(|m| m.modified())
            .expect("mtime"),
        mtime
    );
    assert_eq!(
        std::fs::read_to_string(out.join("results.csv")).expect("csv"),
        csv
    );

    // A sweep with other runs is refused in the same folder.
    let changed = write_sweep(&tmp.path().join("changed"), &sweep_text(3));
    let o = run(&["sweep", s(&changed), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("holds results of another sweep (the trial counts differ"),
        "{err}"
    );
}

#[test]
fn shards_merge_into_the_unsharded_results() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = write_sweep(tmp.path(), &sweep_text(2));
    let whole = tmp.path().join("whole");
    ok(&run(&[
        "sweep",
        s(&file),
        "--out",
        s(&whole),
        "--jobs",
        "2",
    ]));
    let mut shards = Vec::new();
    for i in 0..2 {
        let d = tmp.path().join(format!("shard-{i}"));
        let stdout = ok(&run(&[
            "sweep",
            s(&file),
            "--shard",
            &format!("{i}/2"),
            "--out",
            s(&d),
            "--jobs",
            "1",
        ]));
        assert!(stdout.contains("4/4 runs done in shard"), "{stdout}");
        let n = std::fs::read_dir(d.join("runs")).expect("runs").count();
        assert_eq!(n, 4);
        shards.push(d);
    }
    let merged = tmp.path().join("merged");
    let stdout = ok(&run(&[
        "sweep",
        "merge",
        s(&shards[0]),
        s(&shards[1]),
        "--out",
        s(&merged),
    ]));
    assert!(stdout.contains("8/8 runs done"), "{stdout}");
    let a = std::fs::read_to_string(whole.join("results.csv")).expect("csv");
    let b = std::fs::read_to_string(merged.join("results.csv")).expect("csv");
    assert_eq!(without_wall_time(&a), without_wall_time(&b));
    for name in ["cells.csv", "summary.json"] {
        let read = |d: &Path| std::fs::read_to_string(d.join(name)).expect(name);
        assert_eq!(read(&whole), read(&merged), "{name}");
        // Each shard's own table counts its half of the runs.
        assert!(read(&shards[0]) != read(&whole), "{name}");
    }
    assert!(merged.join("heatmap.png").exists());
    assert!(merged.join("logs/0003-01/run.mcap").exists());

    // A shard of another sweep is not merged.
    let other = write_sweep(&tmp.path().join("o"), &sweep_text(1));
    let od = tmp.path().join("other");
    ok(&run(&["sweep", s(&other), "--out", s(&od)]));
    let o = run(&["sweep", "merge", s(&shards[0]), s(&od), "--out", s(&merged)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("are not the same sweep"));
}

#[test]
fn bad_sweep_files_are_reported_at_their_line() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let good = sweep_text(1);
    let cases = [
        (
            good.replace("seed = 5", "seed = 5\ncolour = \"red\""),
            ":5:1: unknown key `colour`",
        ),
        (
            good.replace("\"world.mu\"", "\"world.muu\""),
            ":15:8: parameter `world.muu`: unknown key `muu`",
        ),
        (
            good.replace("linspace = [0.6, 0.8, 2]", "linspace = [0.6, 0.8, 0]"),
            ":16:12: linspace count n = 0",
        ),
        (
            good.replace(
                "values = [\"invariant\", \"default\"]",
                "values = [\"invariant\", \"sideways\"]",
            ),
            ":12:24: parameter `controller.osc.impact_mode` = \"sideways\"",
        ),
        (
            good.replace("x = \"world.mu\"", "x = \"world.nu\""),
            ":19:5: `world.nu` is not a swept parameter",
        ),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let file = write_sweep(&tmp.path().join(format!("c{i}")), text);
        let out = tmp.path().join(format!("out{i}"));
        let o = run(&["sweep", s(&file), "--out", s(&out)]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "case {i}: {err}");
        assert!(!err.contains("panicked"), "case {i}: {err}");
        let located = format!("{}{want}", file.display());
        assert!(
            err.contains(&located),
            "case {i}: want `{located}` in\n{err}"
        );
        assert!(!out.exists(), "case {i}: nothing is written");
    }
}

/// A grid with more than 16 cells prints where its per-cell rates are instead of one line per
/// cell; `cells.csv` still has every cell.
#[test]
fn a_large_grid_points_to_cells_csv() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = write_sweep(tmp.path(), &mu_sweep("grid", "linspace = [0.6, 0.8, 17]"));
    let out = tmp.path().join("out");
    let stdout = ok(&run(&["sweep", s(&file), "--out", s(&out)]));
    assert!(stdout.contains("17/17 runs done"), "{stdout}");
    assert!(
        stdout.contains("17 cells: their success rates and 95 % intervals are in"),
        "{stdout}"
    );
    assert!(!stdout.contains("cell 0 ("), "{stdout}");
    let cells = std::fs::read_to_string(out.join("cells.csv")).expect("cells.csv");
    assert_eq!(cells.lines().count(), 18, "{cells}");
}

/// A sweep whose files cannot be written (a full disk; here `results.csv` is taken by a
/// folder) says which, exits with 1 rather than 0, and once that is mended the same command
/// writes them without running anything again.
#[test]
fn a_sweep_whose_files_cannot_be_written_exits_1_and_resumes() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = write_sweep(tmp.path(), &mu_sweep("blocked", "values = [0.6, 0.8]"));
    let out = tmp.path().join("out");
    let blocker = out.join("results.csv");
    std::fs::create_dir_all(blocker.join("x")).expect("mkdir");
    let o = run(&["sweep", s(&file), "--out", s(&out)]);
    let stderr = exit_1_stderr(&o);
    assert!(
        stderr.contains(&blocker.display().to_string())
            && stderr.contains("1 of the sweep's files could not be written"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    // Its last line is not the path of a table that is not there.
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(!stdout.contains("results.csv"), "{stdout}");
    std::fs::remove_dir_all(&blocker).expect("rm");
    let stdout = ok(&run(&["sweep", s(&file), "--out", s(&out)]));
    assert_ran(&stdout, 0, 2);
    assert!(stdout.trim_end().ends_with("results.csv"), "{stdout}");
    let csv = std::fs::read_to_string(&blocker).expect("results.csv");
    assert_eq!(csv.lines().count(), 3, "{csv}");
}

/// A file that cannot be written (a full disk, say) stops the sweep from starting runs, rather
/// than computing every run and losing it: with the run records blocked (`runs/` a link to a
/// folder of /proc, where no file can be made, even by root), one run of four is run, the
/// other three are reported as not started, and once that is mended the same command runs
/// all four (the first had no record).
#[test]
fn a_sweep_stops_starting_runs_once_a_record_cannot_be_written() {
    let unwritable = Path::new("/proc/self/fdinfo");
    if !unwritable.is_dir() {
        println!("skipped: no {} to link runs/ to", unwritable.display());
        return;
    }
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = write_sweep(
        tmp.path(),
        &mu_sweep("stop", "values = [0.6, 0.7, 0.8, 0.9]"),
    );
    let out = tmp.path().join("out");
    std::fs::create_dir_all(&out).expect("mkdir");
    let blocker = out.join("runs");
    std::os::unix::fs::symlink(unwritable, &blocker).expect("symlink");
    let args = ["sweep", s(&file), "--out", s(&out), "--jobs", "1"];
    let o = run(&args);
    let stderr = exit_1_stderr(&o);
    assert!(
        stderr.contains("1 of the sweep's files could not be written")
            && stderr.contains("the sweep stopped there, with 3 runs not started"),
        "{stderr}"
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_ran(&stdout, 1, 0);
    std::fs::remove_file(&blocker).expect("rm the link");
    let stdout = ok(&run(&args));
    assert_ran(&stdout, 4, 0);
}

/// `--keep-free`: no run starts while the output's disk has less than that free (here more
/// than any disk has); the sweep says so and exits 1, and the same command with the check off
/// runs them all. A size that is not one is refused before anything runs.
#[test]
fn a_sweep_starts_no_run_on_a_disk_with_less_than_keep_free() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let file = write_sweep(tmp.path(), &mu_sweep("full", "values = [0.6, 0.8]"));
    let out = tmp.path().join("out");
    let runs = |keep: &str| {
        let keep = format!("--keep-free={keep}");
        run(&["sweep", s(&file), "--out", s(&out), &keep])
    };
    let o = runs("1e6");
    let stderr = exit_1_stderr(&o);
    assert!(
        stderr.contains("free on its disk, less than the 1000000.0 GB that --keep-free leaves")
            && stderr.contains("with 2 runs not started"),
        "{stderr}"
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("0/2 runs done"));
    let o = runs("-1");
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--keep-free -1"));
    let stdout = ok(&runs("0"));
    assert_ran(&stdout, 2, 0);
}

/// The same for logs (`log = "all"`): a run folder that cannot be written stops the sweep,
/// and a run whose record was written but whose log was not is run again on the next call,
/// so every run ends with its log (but a run that could not be assembled is not run again
/// for want of one); the closing line says how much was written.
#[test]
fn a_sweep_stops_once_a_log_cannot_be_written_and_logs_that_run_on_resume() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let text = mu_sweep("stop_log", "values = [0.6, 0.7, 0.8]")
        .replace("trials = 1\n", "trials = 1\nlog = \"all\"\n");
    assert!(text.contains("log = \"all\""), "{text}");
    let file = write_sweep(tmp.path(), &text);
    let out = tmp.path().join("out");
    std::fs::create_dir_all(&out).expect("mkdir");
    let blocker = out.join("logs");
    std::fs::write(&blocker, "not a folder").expect("write");
    let args = ["sweep", s(&file), "--out", s(&out), "--jobs", "1"];
    let o = run(&args);
    let stderr = exit_1_stderr(&o);
    assert!(
        stderr.contains(&blocker.display().to_string())
            && stderr.contains("with 2 runs not started"),
        "{stderr}"
    );
    assert!(
        out.join("runs/0000-00.json").exists(),
        "the run's record is kept"
    );
    std::fs::remove_file(&blocker).expect("rm");
    let stdout = ok(&run(&args));
    assert!(
        stdout.contains("(3 run now, 0 skipped as done)") && stdout.contains("of logs written"),
        "{stdout}"
    );
    for cell in 0..3 {
        let d = out.join(format!("logs/{cell:04}-00"));
        assert!(
            d.join("run.mcap").exists() && d.join("summary.json").exists(),
            "{d:?}"
        );
    }
    let stdout = ok(&run(&args));
    assert_ran(&stdout, 0, 3);
    // A run that could not be assembled has a record without a summary and no log folder.
    let record = out.join("runs/0000-00.json");
    let mut rec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&record).expect("record")).expect("json");
    rec["summary"] = serde_json::Value::Null;
    rec["error"] = "the task could not be assembled".into();
    std::fs::write(&record, rec.to_string()).expect("write");
    std::fs::remove_dir_all(out.join("logs/0000-00")).expect("rm");
    let stdout = ok(&run(&args));
    assert_ran(&stdout, 0, 3);
}

/// `sweeps/tray_retrieve_pushes.toml` (Diss. 5.7.5) makes its push in `set` and varies its
/// start and force with indexed parameter paths into that list: every cell's task must have
/// exactly the one push, on the tray, with that cell's values (a parameter applied before
/// `set`, or a `set` list appended to instead of replaced, would give every cell the zero
/// push of `set` or two pushes).
#[test]
fn the_push_sweep_gives_each_cell_its_own_push() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let plan = ctl::sweep::Plan::load(&root.join("sweeps/tray_retrieve_pushes.toml"))
        .expect("the sweep loads");
    let def = &plan.definition;
    assert_eq!((def.cells(), def.trials), (12, 10));
    let mut seen = Vec::new();
    for cell in 0..def.cells() {
        let spec = def.run(cell * def.trials as usize + 3);
        assert_eq!((spec.cell, spec.seed), (cell, 503));
        let task = ctl::config::load_task(&plan.config.task, &def.overrides(&spec))
            .expect("the cell's task loads");
        let pushes = &task.task.perturbations;
        assert_eq!(pushes.len(), 1, "cell {cell}");
        let p = &pushes[0];
        assert_eq!((p.frame.as_str(), p.duration), ("tray", 0.2), "cell {cell}");
        assert_eq!((p.force[0], p.force[2]), (0.0, 0.0), "cell {cell}");
        assert!(p.force[1].abs() >= 2.0, "cell {cell}: {:?}", p.force);
        seen.push((p.start, p.force[1]));
    }
    let want: Vec<(f64, f64)> = [5.0, 11.5]
        .iter()
        .flat_map(|&t| [2.0, -2.0, 4.0, -4.0, 6.0, -6.0].map(|f| (t, f)))
        .collect();
    assert_eq!(seen, want);
}
