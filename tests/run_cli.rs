//! `ctl run` end to end through the binary: the run folder, `summary.json`, the MCAP log read
//! back (channels, schemas, message counts, last time = end time, URDF attachment),
//! bit-identical logs for the same task and seed, and clear errors for bad input (and, through
//! the library's `run_in_folder`, for a log the disk cannot take).

use std::path::{Path, PathBuf};
use std::process::Command;

fn ctl() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ctl"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn run_drop(out: &Path) -> PathBuf {
    let o = ctl()
        .args([
            "run",
            "tasks/cassie_drop.toml",
            "--duration",
            "0.25",
            "--quiet",
            "--out",
        ])
        .arg(out)
        .output()
        .expect("ctl runs");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "exit {:?}\n{stdout}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    let dir = PathBuf::from(stdout.trim().lines().last().expect("prints the run folder"));
    assert!(dir.starts_with(out), "{dir:?}");
    dir
}

#[test]
fn run_writes_a_reproducible_folder_with_a_readable_log() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = run_drop(tmp.path());
    for f in [
        "run.mcap",
        "summary.json",
        "resolved.toml",
        "robot.toml",
        "robot.urdf",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing in {dir:?}");
    }
    let name = dir.file_name().unwrap().to_string_lossy().to_string();
    assert!(
        name.starts_with("cassie_drop-20") && name.ends_with('Z'),
        "{name}"
    );

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["ending"], "completed");
    assert_eq!(summary["steps"], 250);
    assert!((summary["duration"].as_f64().unwrap() - 0.25).abs() < 1e-9);
    assert!(summary["real_time_factor"].as_f64().unwrap() > 0.0);
    // The resolved config reproduces the run: it parses and names the same duration.
    let resolved: toml::Value =
        toml::from_str(&std::fs::read_to_string(dir.join("resolved.toml")).unwrap()).unwrap();
    assert_eq!(resolved["duration"].as_float(), Some(0.25));

    let log = ctl::log::read_log(dir.join("run.mcap")).expect("log reads");
    assert!(log.finished, "log not finished: {:?}", log.stopped);
    let expect = [
        ("/time", "ctl.Time"),
        ("/state", "ctl.State"),
        ("/torque/commanded", "ctl.Torques"),
        ("/torque/applied", "ctl.Torques"),
        ("/contacts", "ctl.Contacts"),
        ("/tf", "foxglove.FrameTransforms"),
        ("/joint_states", "foxglove.JointStates"),
        ("/events", "foxglove.Log"),
        ("/robot_description", "foxglove.RobotDescription"),
    ];
    for (topic, schema) in expect {
        let ch = log
            .channel(topic)
            .unwrap_or_else(|| panic!("no channel {topic}"));
        assert_eq!(ch.schema_name, schema, "{topic}");
    }
    assert_eq!(log.channel("/state").unwrap().message_count, 250);
    assert_eq!(log.channel("/tf").unwrap().message_count, 26); // t = 1 ms, then every 10 ms
    assert_eq!(
        log.channel("/state").unwrap().last_log_time,
        Some(250_000_000)
    );
    assert!(log.attachments.iter().any(|a| a.name == "robot.urdf"));
    // The state message carries named coordinates.
    let msgs = ctl::log::read_messages(dir.join("run.mcap"), "/state").unwrap();
    let last = &msgs.last().unwrap().value;
    assert!(last["q"]["base_z"].as_f64().unwrap() > 0.8);
    assert!(last["v"]["knee_leftdot"].is_number());
}

/// A contact not touching anything logs its gap to the nearest shape (not the values of its last
/// contact, nor zeros): in the 5 cm drop every toe starts about 5 cm above the ground, the gap
/// closes monotonically in free fall and is within a few mm of zero at the first force.
#[test]
fn inactive_contacts_log_the_gap_to_the_ground() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = run_drop(tmp.path());
    let msgs = ctl::log::read_messages(dir.join("run.mcap"), "/contacts").unwrap();
    let first = msgs[0].value["contacts"].as_array().unwrap();
    // The pelvis and knee points (falls) stay well above the ground.
    for c in first
        .iter()
        .filter(|c| !c["name"].as_str().unwrap().starts_with("toe_"))
    {
        assert!(c["distance"].as_f64().unwrap() > 0.3, "{c}");
    }
    let toes: Vec<usize> = (0..first.len())
        .filter(|&k| first[k]["name"].as_str().unwrap().starts_with("toe_"))
        .collect();
    assert_eq!(toes.len(), 4, "four toe points");
    for k in toes {
        let name = first[k]["name"].as_str().unwrap().to_string();
        let mut last = f64::INFINITY;
        let mut touched = false;
        for (i, m) in msgs.iter().enumerate() {
            let c = &m.value["contacts"][k];
            let d = c["distance"].as_f64().unwrap();
            if c["active"].as_bool().unwrap() {
                assert!(last < 0.004, "{name}: gap {last} m before its first force");
                touched = true;
                break;
            }
            if i == 0 {
                assert!(
                    d > 0.03 && d < 0.06,
                    "{name}: starts {d} m above the ground"
                );
            }
            assert!(
                d <= last + 1e-9,
                "{name}: the gap grows in free fall ({last} -> {d})"
            );
            assert!(
                (c["normal"]["z"].as_f64().unwrap() - 1.0).abs() < 1e-9,
                "{c}"
            );
            last = d;
        }
        assert!(touched, "{name} lands within 0.25 s");
    }
}

#[test]
fn same_task_and_seed_give_a_bit_identical_log() {
    let tmp = tempfile::tempdir().unwrap();
    let a = run_drop(tmp.path());
    let b = run_drop(tmp.path());
    assert_ne!(a, b);
    let (la, lb) = (
        std::fs::read(a.join("run.mcap")).unwrap(),
        std::fs::read(b.join("run.mcap")).unwrap(),
    );
    assert!(la == lb, "logs differ ({} vs {} bytes)", la.len(), lb.len());
}

#[test]
fn bad_input_is_a_clear_error_not_a_panic() {
    let tmp = tempfile::tempdir().unwrap();
    // `ctl run ARGS --out TMP` must fail with exit code 2 and no panic; returns its stderr.
    let refused = |args: &[&str]| {
        let o = ctl()
            .arg("run")
            .args(args)
            .arg("--out")
            .arg(tmp.path())
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(!err.contains("panicked"), "{err}");
        err
    };
    let err = refused(&["tasks/no_such_task.toml"]);
    assert!(err.contains("no_such_task.toml"), "{err}");

    let err = refused(&["tasks/cassie_drop.toml", "--set", "world.mu=-1"]);
    assert!(err.contains("mu"), "{err}");

    // A `--set` file path is relative to the current folder, not to the task file, and a wrong
    // one says so (written as if relative to tasks/, it is not found from the repository root).
    let err = refused(&[
        "tasks/cassie_drop.toml",
        "--set",
        "robot=../robots/cassie.toml",
    ]);
    assert!(
        err.contains("robot file `../robots/cassie.toml` not found")
            && err.contains("relative to the current folder"),
        "{err}"
    );
    // Nothing was run, so no run folder.
    assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 0);

    // `--out` naming a file, not a folder.
    let file = tmp.path().join("a_file");
    std::fs::write(&file, "").unwrap();
    let o = ctl()
        .args(["run", "tasks/cassie_drop.toml", "--out"])
        .arg(&file)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("a_file") && err.contains("it is a file, not a folder"),
        "{err}"
    );
}

/// A log that cannot be written whole (the disk fills up; here `run.mcap` is /dev/full) is
/// reported, not lost silently: the summary's `log_error` names the file and the system's
/// reason, and `summary.json` still gets written. (`ctl run`
/// prints it to stderr even with --quiet and exits with 1.)
#[cfg(target_os = "linux")]
#[test]
fn a_log_the_disk_cannot_take_is_reported_in_the_summary() {
    if !Path::new("/dev/full").exists() {
        eprintln!("skipped: no /dev/full on this machine");
        return;
    }
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/cassie_drop.toml");
    let mut task = ctl::config::load_task(&p, &[]).unwrap();
    task.task.duration = 0.05;
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    std::os::unix::fs::symlink("/dev/full", &log).unwrap();
    let summary = ctl::task::folder::run_in_folder(&task, dir.path(), &mut (), None).unwrap();
    let err = summary.log_error.expect("the log's error is reported");
    // Opening the log writes its attachments through, so a full disk shows there.
    assert!(
        err.starts_with("not written: ")
            && err.contains(&log.display().to_string())
            && err.contains("No space left on device"),
        "{err}"
    );
    // The run itself went on to its end, and its summary says what happened to the log.
    assert_eq!(summary.ending, ctl::task::run::Ending::Completed);
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(written["log_error"].as_str(), Some(err.as_str()));
}

/// Ctrl-C (SIGINT), and SIGTERM as Slurm sends at a job's time limit, end a run cleanly: it
/// stops at the next step, says so, exits with 1, and its log is finished (summary and index
/// written), not cut off, with the run's end on `/events`.
#[cfg(unix)]
#[test]
fn a_signal_ends_the_run_with_a_finished_log() {
    for signal in ["INT", "TERM"] {
        let tmp = tempfile::tempdir().unwrap();
        let child = ctl()
            .args([
                "run",
                "tasks/cassie_stand.toml",
                "--duration",
                "600",
                "--quiet",
            ])
            .arg("--out")
            .arg(tmp.path())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // Wait until the run is stepping (its log exists), then signal it.
        let started = std::time::Instant::now();
        let log = loop {
            let found = std::fs::read_dir(tmp.path())
                .unwrap()
                .flatten()
                .map(|e| e.path().join("run.mcap"))
                .find(|p| p.exists());
            if let Some(p) = found {
                break p;
            }
            assert!(started.elapsed().as_secs() < 60, "SIG{signal}: no run.mcap");
            std::thread::sleep(std::time::Duration::from_millis(20));
        };
        std::thread::sleep(std::time::Duration::from_millis(300));
        let killed = Command::new("kill")
            .args([format!("-{signal}"), child.id().to_string()])
            .status();
        match killed {
            Ok(k) => assert!(k.success(), "kill -{signal} failed"),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                eprintln!("skipped: no `kill` command on this machine");
                let mut child = child;
                let _ = child.kill();
                let _ = child.wait();
                return;
            }
            Err(e) => panic!("kill: {e}"),
        }
        let o = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "SIG{signal}: {stderr}");
        let dir = log.parent().unwrap();
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["ending"], "interrupted", "SIG{signal}");
        assert!(
            summary["log_error"].is_null(),
            "SIG{signal}: {}",
            summary["log_error"]
        );
        let end = summary["duration"].as_f64().unwrap();
        assert!(end > 0.0 && end < 600.0, "SIG{signal}: ended at {end} s");
        let report = ctl::log::read_log(&log).unwrap();
        assert!(report.finished, "SIG{signal}: {:?}", report.stopped);
    }
}

/// Runs started at the same moment (two terminals, a shell loop with `&`) get different run
/// folders: the folder is claimed atomically, not after an `exists()` check that two
/// processes can both pass and then write into one folder.
#[test]
fn concurrent_runs_get_different_folders() {
    let out = std::env::temp_dir().join(format!("ctl-run-dirs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let barrier = std::sync::Arc::new(std::sync::Barrier::new(8));
    let handles: Vec<_> = (0..8)
        .map(|_| {
            let (out, barrier) = (out.clone(), barrier.clone());
            std::thread::spawn(move || {
                barrier.wait();
                ctl::task::run::make_run_dir(&out, "same_task").expect("run folder")
            })
        })
        .collect();
    let dirs: std::collections::BTreeSet<_> =
        handles.into_iter().map(|h| h.join().unwrap()).collect();
    assert_eq!(dirs.len(), 8, "{dirs:?}");
    assert!(dirs.iter().all(|d| d.is_dir()));
    let _ = std::fs::remove_dir_all(&out);
}
