//! `ctl validate` end to end: the built binary on the deliberately broken files of
//! `tests/fixtures/invalid/` (file, line, column and message of every problem, and nothing
//! else), on the shipped robots/, tasks/ and gains/ (clean), and on junk input (no panic).

use std::path::{Path, PathBuf};
use std::process::Command;

/// Output of one `ctl` run.
struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

fn ctl(args: &[&str], cwd: &Path) -> Run {
    let out = Command::new(env!("CARGO_BIN_EXE_ctl"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("ctl runs");
    Run {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A located problem line: `file:line:col: message`.
#[derive(Debug, Clone, PartialEq)]
struct Problem {
    file: String,
    line: usize,
    col: usize,
    message: String,
}

/// The `file:line:col: message` header lines of a report.
fn problems(stderr: &str) -> Vec<Problem> {
    stderr
        .lines()
        .filter_map(|l| {
            let mut parts = l.splitn(4, ':');
            let file = parts.next()?;
            let line = parts.next()?.parse().ok()?;
            let col = parts.next()?.parse().ok()?;
            let message = parts.next()?.strip_prefix(' ')?;
            Some(Problem {
                file: file.to_owned(),
                line,
                col,
                message: message.to_owned(),
            })
        })
        .collect()
}

/// Runs `ctl validate` on one fixture and requires exactly the `expected` problems
/// (file relative to `tests/fixtures/invalid/`, line, column, start of the message).
fn check_fixture(fixture: &str, expected: &[(&str, usize, usize, &str)]) {
    let path = format!("tests/fixtures/invalid/{fixture}");
    let run = ctl(&["validate", &path], &root());
    assert_eq!(run.code, Some(1), "{fixture}: exit code\n{}", run.stderr);
    assert!(
        run.stdout.is_empty(),
        "{fixture}: stdout should be empty: {}",
        run.stdout
    );
    let got = problems(&run.stderr);
    for (file, line, col, start) in expected {
        let file = format!("tests/fixtures/invalid/{file}");
        assert!(
            got.iter().any(|p| p.file == file
                && p.line == *line
                && p.col == *col
                && p.message.starts_with(start)),
            "{fixture}: missing {file}:{line}:{col}: {start}...\ngot:\n{}",
            run.stderr
        );
    }
    assert_eq!(
        got.len(),
        expected.len(),
        "{fixture}: unexpected extra problems:\n{}",
        run.stderr
    );
    let last = run.stderr.lines().last().unwrap_or("");
    assert!(
        last.starts_with("checked "),
        "{fixture}: summary last: {last}"
    );
}

#[test]
fn unknown_key_is_reported_with_the_valid_keys() {
    check_fixture(
        "robots/unknown_key.toml",
        &[(
            "robots/unknown_key.toml",
            9,
            1,
            "unknown key `gear_raito` (expected one of `name`, `joint`, `gear_ratio`",
        )],
    );
}

#[test]
fn wrong_type_is_reported_at_the_value() {
    check_fixture(
        "robots/wrong_type.toml",
        &[(
            "robots/wrong_type.toml",
            10,
            9,
            "invalid type: string \"lots\" (expected a number)",
        )],
    );
}

#[test]
fn unknown_joint_name_gets_a_suggestion() {
    check_fixture(
        "robots/unknown_joint.toml",
        &[(
            "robots/unknown_joint.toml",
            8,
            9,
            "unknown joint `hip_rol_left` (expected a movable joint of the URDF; did you mean `hip_roll_left`?)",
        )],
    );
}

#[test]
fn spring_on_a_welded_joint_is_rejected() {
    check_fixture(
        "robots/fixed_joint_spring.toml",
        &[(
            "robots/fixed_joint_spring.toml",
            7,
            9,
            "joint `knee_joint_left` is fixed in the URDF",
        )],
    );
}

#[test]
fn negative_rotor_inertia_is_rejected() {
    check_fixture(
        "robots/negative_inertia.toml",
        &[(
            "robots/negative_inertia.toml",
            10,
            17,
            "rotor_inertia = -0.00006 is negative (expected rotor_inertia >= 0)",
        )],
    );
}

#[test]
fn missing_urdf_is_reported_at_the_path() {
    check_fixture(
        "robots/missing_urdf.toml",
        &[(
            "robots/missing_urdf.toml",
            3,
            8,
            "URDF file `urdf/no_such_robot.urdf` not found",
        )],
    );
}

#[test]
fn toml_syntax_error_is_located() {
    check_fixture(
        "robots/syntax_error.toml",
        &[("robots/syntax_error.toml", 9, 19, "syntax: unclosed array")],
    );
}

#[test]
fn unnormalised_quaternion_is_rejected() {
    check_fixture(
        "robots/unnormalised_quaternion.toml",
        &[(
            "robots/unnormalised_quaternion.toml",
            7,
            11,
            "base quaternion [qw, qx, qy, qz] = [1, 0, 0, 0.5] has norm 1.118034",
        )],
    );
}

#[test]
fn two_errors_in_one_file_are_both_reported() {
    check_fixture(
        "robots/two_errors.toml",
        &[
            (
                "robots/two_errors.toml",
                11,
                9,
                "u_min = 40 is above u_max = 35 (expected u_min <= u_max)",
            ),
            ("robots/two_errors.toml", 15, 9, "unknown frame `left_shin`"),
        ],
    );
}

#[test]
fn every_kind_of_problem_in_one_file_is_reported() {
    check_fixture(
        "robots/many_errors.toml",
        &[
            ("robots/many_errors.toml", 7, 1, "unknown key `colour`"),
            (
                "robots/many_errors.toml",
                12,
                14,
                "gear_ratio = -50 is not positive",
            ),
            (
                "robots/many_errors.toml",
                14,
                9,
                "invalid type: string \"6 ms\"",
            ),
            (
                "robots/many_errors.toml",
                19,
                9,
                "invalid length 2 (expected an array of length 3)",
            ),
            (
                "robots/many_errors.toml",
                22,
                8,
                "contact `toe_left_front` is listed twice",
            ),
            (
                "robots/many_errors.toml",
                27,
                1,
                "unknown coordinate `hip_roll_lef`",
            ),
            (
                "robots/many_errors.toml",
                28,
                13,
                "knee_left = 0.5 is outside the URDF joint limits [-2.862, -0.646]",
            ),
        ],
    );
}

#[test]
fn zero_ground_friction_is_rejected() {
    check_fixture(
        "tasks/mu_zero.toml",
        &[(
            "tasks/mu_zero.toml",
            7,
            6,
            "world.mu = 0 is not positive (expected world.mu > 0)",
        )],
    );
}

#[test]
fn tray_projections_are_checked_for_the_task_and_each_target() {
    check_fixture(
        "tasks/bad_tray_projection.toml",
        &[
            (
                "tasks/bad_tray_projection.toml",
                29,
                14,
                "unknown projection `admm`",
            ),
            (
                "tasks/bad_tray_projection.toml",
                32,
                82,
                "unknown projection `miqpp`",
            ),
        ],
    );
}

#[test]
fn the_tray_controllers_object_must_be_a_world_object() {
    check_fixture(
        "tasks/bad_tray_object.toml",
        &[(
            "tasks/bad_tray_object.toml",
            29,
            10,
            "unknown object `tary`",
        )],
    );
}

#[test]
fn tray_target_xy_is_checked() {
    // The first target is given at the start: it cannot follow where a target left the tray.
    check_fixture(
        "tasks/bad_tray_first_xy.toml",
        &[(
            "tasks/bad_tray_first_xy.toml",
            30,
            74,
            "the first target is given at the start",
        )],
    );
    check_fixture(
        "tasks/bad_tray_xy.toml",
        &[(
            "tasks/bad_tray_xy.toml",
            31,
            74,
            "unknown variant `here` (expected one of `given`, `in_place`, `keep_offset`)",
        )],
    );
}

#[test]
fn nonpositive_times_are_rejected() {
    check_fixture(
        "tasks/bad_times.toml",
        &[
            (
                "tasks/bad_times.toml",
                4,
                12,
                "duration = 0 is not positive",
            ),
            (
                "tasks/bad_times.toml",
                7,
                6,
                "sim.dt = -0.001 is not positive",
            ),
        ],
    );
}

#[test]
fn missing_robot_file_is_reported_at_the_reference() {
    check_fixture(
        "tasks/missing_robot.toml",
        &[(
            "tasks/missing_robot.toml",
            3,
            9,
            "robot file `tests/fixtures/invalid/robots/no_such_robot.toml` not found",
        )],
    );
}

#[test]
fn broken_referenced_robot_is_reported_under_both_files() {
    check_fixture(
        "tasks/broken_robot.toml",
        &[
            (
                "tasks/broken_robot.toml",
                3,
                9,
                "robot file `tests/fixtures/invalid/robots/wrong_type.toml` has 1 problem",
            ),
            (
                "robots/wrong_type.toml",
                10,
                9,
                "invalid type: string \"lots\"",
            ),
        ],
    );
}

#[test]
fn initial_state_names_and_quaternion_are_checked() {
    check_fixture(
        "tasks/bad_initial.toml",
        &[
            ("tasks/bad_initial.toml", 7, 8, "unknown pose `sitting`"),
            (
                "tasks/bad_initial.toml",
                8,
                17,
                "base quaternion [qw, qx, qy, qz] = [0.5, 0.5, 0, 0] has norm 0.707107",
            ),
            (
                "tasks/bad_initial.toml",
                8,
                37,
                "unknown coordinate `hip_pich_left`",
            ),
        ],
    );
}

#[test]
fn joint_pd_names_and_gains_are_checked_against_the_controller_robot() {
    check_fixture(
        "tasks/bad_controller.toml",
        &[
            ("tasks/bad_controller.toml", 11, 8, "unknown pose `standin`"),
            (
                "tasks/bad_controller.toml",
                12,
                25,
                "unknown joint `ankle_joint_left` (expected an actuated joint of robot `cassie_fixed_springs`)",
            ),
            ("tasks/bad_controller.toml", 13, 6, "joint_pd.kd = -5 is negative"),
        ],
    );
}

#[test]
fn objects_and_perturbations_are_checked() {
    let f = "tasks/bad_objects.toml";
    check_fixture(
        f,
        &[
            (f, 12, 13, "stiffness = -50000 is not positive"),
            (f, 16, 9, "a cylinder object needs `length`"),
            (f, 17, 8, "mass = -1 is not positive"),
            (f, 25, 10, "`radius` does not apply to a box"),
            (
                f,
                26,
                11,
                "principal moments [0.001, 0.001, 0.003] violate the triangle inequality",
            ),
            (
                f,
                29,
                8,
                "object name `panda_link0` is a frame of robot `panda`",
            ),
            (
                f,
                35,
                9,
                "unknown frame `tary` (expected a link or [[frames]] name of robot `panda` or a [[world.objects]] name; did you mean `tray`?)",
            ),
            (f, 37, 9, "start = -0.5 is negative"),
            (f, 38, 12, "duration = 0 is not positive"),
        ],
    );
}

#[test]
fn negative_gain_is_rejected() {
    check_fixture(
        "gains/negative_gain.toml",
        &[("gains/negative_gain.toml", 12, 7, "kp[0] = -20 is negative")],
    );
}

#[test]
fn vector_lengths_must_match_what_they_index() {
    check_fixture(
        "gains/wrong_length.toml",
        &[
            (
                "gains/wrong_length.toml",
                8,
                28,
                "c3.q_q.diag has 9 entries (expected 10, one per LCS position in c3.lcs.positions)",
            ),
            (
                "gains/wrong_length.toml",
                14,
                9,
                "c3.u_max has 2 entries (expected 3, one per LCS input",
            ),
        ],
    );
}

#[test]
fn zero_friction_coefficients_are_rejected() {
    check_fixture(
        "gains/mu_zero.toml",
        &[
            ("gains/mu_zero.toml", 3, 6, "osc.mu = 0 is not positive"),
            (
                "gains/mu_zero.toml",
                10,
                39,
                "mu.tray_supports = 0 is not positive",
            ),
        ],
    );
}

#[test]
fn objective_frames_dimensions_and_kinds_are_checked() {
    check_fixture(
        "gains/bad_objective.toml",
        &[
            (
                "gains/bad_objective.toml",
                10,
                9,
                "unknown frame `foot_left`",
            ),
            (
                "gains/bad_objective.toml",
                12,
                5,
                "w has 2 entries (expected 1 (for all) or 3, one per axis (x, y, z))",
            ),
            (
                "gains/bad_objective.toml",
                18,
                8,
                "unknown variant `centroidal`",
            ),
        ],
    );
}

#[test]
fn problems_are_shown_with_the_offending_span_underlined() {
    let run = ctl(
        &[
            "validate",
            "tests/fixtures/invalid/robots/unknown_joint.toml",
        ],
        &root(),
    );
    let lines: Vec<&str> = run.stderr.lines().collect();
    let i = lines
        .iter()
        .position(|l| l.starts_with("tests/fixtures/invalid/robots/unknown_joint.toml:8:9:"))
        .expect("header line");
    assert_eq!(lines[i + 1], "  |");
    assert_eq!(lines[i + 2], "8 | joint = \"hip_rol_left\"");
    assert_eq!(lines[i + 3], "  |         ^^^^^^^^^^^^^^");
}

#[test]
fn a_sweep_parameter_the_task_does_not_have_is_reported_at_its_line() {
    check_fixture(
        "sweeps/unknown_parameter.toml",
        &[(
            "sweeps/unknown_parameter.toml",
            11,
            8,
            "parameter `controller.osc.impact_windw`: unknown key `impact_windw`",
        )],
    );
}

#[test]
fn shipped_sweeps_are_checked_and_valid() {
    let run = ctl(&["validate", "sweeps"], &root());
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    let summary = run.stdout.trim_end();
    assert!(count_in_summary(summary, "sweeps") >= 5, "{summary}");
}

#[test]
fn every_fixture_is_actually_invalid() {
    let run = ctl(&["validate", "tests/fixtures/invalid"], &root());
    assert_eq!(run.code, Some(1));
    let reported: Vec<String> = problems(&run.stderr).into_iter().map(|p| p.file).collect();
    for kind in ["robots", "tasks", "gains", "sweeps"] {
        let dir = root().join("tests/fixtures/invalid").join(kind);
        for entry in std::fs::read_dir(&dir).expect("fixture folder") {
            let name = entry
                .expect("entry")
                .file_name()
                .into_string()
                .expect("utf-8 name");
            let file = format!("tests/fixtures/invalid/{kind}/{name}");
            assert!(reported.contains(&file), "no problem reported for {file}");
        }
    }
}

/// The number before `noun` (or its plural) in a summary like `checked 3 files (2 robots, 1 task)`.
fn count_in_summary(summary: &str, noun: &str) -> usize {
    let inside = summary
        .split_once('(')
        .and_then(|(_, r)| r.split_once(')'))
        .map_or("", |(i, _)| i);
    inside
        .split(", ")
        .filter_map(|part| part.split_once(' '))
        .find(|(_, n)| n.trim_end_matches('s') == noun.trim_end_matches('s'))
        .and_then(|(k, _)| k.parse().ok())
        .unwrap_or(0)
}

#[test]
fn shipped_configs_are_valid() {
    let run = ctl(&["validate"], &root());
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    assert!(run.stderr.is_empty(), "{}", run.stderr);
    let summary = run.stdout.trim_end();
    assert!(summary.starts_with("checked "), "{summary}");
    assert!(summary.ends_with(": no problems"), "{summary}");
    // At least the files of issue #2 (later issues add more).
    for (noun, at_least) in [("robots", 4), ("task", 1), ("gains", 5)] {
        assert!(
            count_in_summary(summary, noun) >= at_least,
            "{summary}: fewer {noun} than {at_least}"
        );
    }
    // The same files given explicitly.
    let run = ctl(&["validate", "robots", "tasks", "gains", "sweeps"], &root());
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    assert_eq!(run.stdout.trim_end(), summary);
}

#[test]
fn junk_input_is_reported_not_panicked_on() {
    let dir = tempfile::tempdir().expect("temp dir");
    let d = dir.path();
    std::fs::write(d.join("empty.toml"), "").expect("write");
    std::fs::write(d.join("binary.toml"), [0u8, 159, 146, 150, 255, 0, 1]).expect("write");
    std::fs::write(d.join("nul.toml"), "a = 1\u{0}\n").expect("write");
    std::fs::create_dir(d.join("robots")).expect("mkdir");
    std::fs::write(d.join("robots/empty.toml"), "").expect("write");
    std::fs::write(d.join("robots/list.toml"), "[[x]]\n[[x]]\ny = [[[]]]\n").expect("write");
    std::fs::create_dir(d.join("tasks")).expect("mkdir");
    std::fs::write(
        d.join("tasks/self.toml"),
        "name = \"s\"\nrobot = \"self.toml\"\nduration = 1\n",
    )
    .expect("write");
    std::fs::create_dir(d.join("no_tomls")).expect("mkdir");
    for args in [
        vec!["validate", "empty.toml"],
        vec!["validate", "binary.toml"],
        vec!["validate", "nul.toml"],
        vec!["validate", "robots"],
        vec!["validate", "tasks/self.toml"],
        vec!["validate", "no_tomls"],
        vec!["validate", "does_not_exist.toml"],
        vec!["validate", "."],
    ] {
        let run = ctl(&args, d);
        assert_eq!(run.code, Some(1), "{args:?}: {}", run.stderr);
        assert!(!run.stderr.contains("panicked"), "{args:?}: {}", run.stderr);
        assert!(
            run.stderr
                .lines()
                .last()
                .unwrap_or("")
                .starts_with("checked "),
            "{args:?}: {}",
            run.stderr
        );
    }
    let run = ctl(&["validate", "robots"], d);
    assert!(
        run.stderr
            .contains("robots/empty.toml:1:1: missing key `name`"),
        "{}",
        run.stderr
    );
    let run = ctl(&["validate", "tasks/self.toml"], d);
    assert!(
        run.stderr
            .contains("is used as a task file elsewhere, not as a robot file"),
        "{}",
        run.stderr
    );
    // No folders to check by default: a usage error.
    let run = ctl(&["validate"], &d.join("no_tomls"));
    assert_eq!(run.code, Some(2), "{}", run.stderr);
}

#[test]
fn a_sweep_file_outside_sweeps_is_recognised_by_its_task_key() {
    let dir = tempfile::tempdir().expect("temp dir");
    let task = root().join("tasks/jump.toml");
    let body = |path: &str| {
        format!(
            "name = \"study\"\ntask = {task:?}\ntrials = 2\nseed = 1\nmetrics = [\"controller.input_cost\"]\n\
             success = \"success.ok\"\n\n[[parameters]]\npath = \"{path}\"\nvalues = [0.0, 0.05]\n",
        )
    };
    let write = |name: &str, path: &str| {
        std::fs::write(dir.path().join(name), body(path)).expect("write");
    };
    write("good.toml", "controller.osc.impact_window");
    write("bad.toml", "controller.osc.impact_windw");

    let run = ctl(&["validate", "good.toml"], dir.path());
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    assert_eq!(
        count_in_summary(run.stdout.trim_end(), "sweep"),
        1,
        "{}",
        run.stdout
    );

    // Checked as a sweep (the parameter against the task), not rejected as unclassified.
    let run = ctl(&["validate", "bad.toml"], dir.path());
    one_problem_at(&run, "bad.toml", 9, "unknown key `impact_windw`");

    // In a tasks/ folder the folder decides: the same text is a task with unknown keys.
    std::fs::create_dir(dir.path().join("tasks")).expect("mkdir");
    write("tasks/good.toml", "controller.osc.impact_window");
    let run = ctl(&["validate", "tasks/good.toml"], dir.path());
    assert_eq!(run.code, Some(1), "{}", run.stderr);
    assert!(
        problems(&run.stderr)
            .iter()
            .any(|p| p.file == "tasks/good.toml" && p.message.contains("unknown key `task`")),
        "{}",
        run.stderr
    );
}

#[test]
fn a_sweeps_set_can_index_an_array_with_a_quoted_path() {
    let dir = tempfile::tempdir().expect("temp dir");
    let task = root().join("tasks/tray_rotate.toml");
    let body = |index: usize| {
        format!(
            "task = {task:?}\ntrials = 1\nmetrics = [\"controller.tray.final_position_error\"]\n\
             success = \"controller.tray.success\"\nset = {{ \"world.objects[{index}].mu\" = 0.8 }}\n",
        )
    };
    std::fs::write(dir.path().join("good.toml"), body(0)).expect("write");
    std::fs::write(dir.path().join("bad.toml"), body(3)).expect("write");
    let run = ctl(&["validate", "good.toml"], dir.path());
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    // The path is applied to the task, so an index past the task's one object is reported.
    let run = ctl(&["validate", "bad.toml"], dir.path());
    one_problem_at(&run, "bad.toml", 5, "world.objects[3].mu");
}

/// Requires exactly one problem in `run`'s report, at `file:line`, whose message contains `text`.
fn one_problem_at(run: &Run, file: &str, line: usize, text: &str) {
    assert_eq!(run.code, Some(1), "{}", run.stderr);
    let found = problems(&run.stderr);
    assert_eq!(found.len(), 1, "{}", run.stderr);
    assert_eq!(
        (found[0].file.as_str(), found[0].line),
        (file, line),
        "{}",
        run.stderr
    );
    assert!(found[0].message.contains(text), "{}", run.stderr);
}

#[test]
fn a_swept_gains_file_is_relative_to_the_sweep_file() {
    let dir = tempfile::tempdir().expect("temp dir");
    let gains = std::fs::read_to_string(root().join("gains/tray_wall_c3_sim.toml"))
        .expect("read gains")
        .replace(
            "robot = \"../robots/",
            &format!("robot = \"{}/robots/", root().display()),
        );
    std::fs::create_dir(dir.path().join("study")).expect("mkdir");
    std::fs::write(dir.path().join("study/g.toml"), gains).expect("write");
    let task = root().join("tasks/tray_rotate.toml");
    let body = |values: &str| {
        format!(
            "task = {task:?}\ntrials = 1\nmetrics = [\"controller.tray.final_position_error\"]\n\
             success = \"controller.tray.success\"\n\n[[parameters]]\npath = \"gains\"\n\
             values = {values}\n",
        )
    };
    std::fs::write(dir.path().join("study/good.toml"), body("[\"g.toml\"]")).expect("write");
    std::fs::write(
        dir.path().join("study/bad.toml"),
        body("[\"g.toml\", \"nope.toml\"]"),
    )
    .expect("write");
    // From a folder where `g.toml` does not exist: it is found next to the sweep file.
    let run = ctl(&["validate", "study/good.toml"], dir.path());
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    let run = ctl(&["validate", "study/bad.toml"], dir.path());
    one_problem_at(&run, "study/bad.toml", 8, "nope.toml` not found");
    assert!(
        run.stderr
            .contains("(expected a path relative to the sweep file)"),
        "{}",
        run.stderr
    );
}
