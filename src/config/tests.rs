//! Unit tests of the config loaders on the shipped files: model data against FACTS.md and
//! Diss. Table 3.2, `--set` overrides end to end, path resolution and TOML round trips.

use super::*;
use std::collections::BTreeMap;
use std::path::PathBuf;

fn repo(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn set(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
    pairs
        .iter()
        .map(|(k, v)| ((*k).to_owned(), (*v).to_owned()))
        .collect()
}

fn messages(e: &ConfigErrors) -> Vec<String> {
    e.errors.iter().map(ToString::to_string).collect()
}

#[test]
fn cassie_reflected_inertias_match_table_3_2() {
    let r = load_robot(repo("robots/cassie.toml")).expect("cassie.toml is valid");
    let reflected: BTreeMap<&str, f64> = r
        .actuators
        .iter()
        .map(|a| (a.joint.as_str(), a.reflected()))
        .collect();
    for (joint, want) in [
        ("hip_roll_left", 0.038125),
        ("hip_yaw_right", 0.038125),
        ("hip_pitch_left", 0.09344),
        ("knee_right", 0.09344),
        ("toe_left", 0.01225),
    ] {
        assert!(
            (reflected[joint] - want).abs() < 1e-12,
            "{joint}: {}",
            reflected[joint]
        );
    }
    // FACTS.md input order and the 6 ms delay of Diss. 3.4.3.
    let order: Vec<&str> = r.actuators.iter().map(|a| a.joint.as_str()).collect();
    assert_eq!(
        order,
        [
            "hip_roll_left",
            "hip_roll_right",
            "hip_yaw_left",
            "hip_yaw_right",
            "hip_pitch_left",
            "hip_pitch_right",
            "knee_left",
            "knee_right",
            "toe_left",
            "toe_right"
        ]
    );
    assert!(r.actuators.iter().all(|a| a.delay == 0.006));
    assert!(
        r.urdf.is_absolute()
            && r.urdf
                .ends_with("robots/urdf/cassie_v2_dynamic_motions.urdf")
    );
    assert!(r.urdf_text.contains("<robot name=\"cassie\">"));
}

#[test]
fn panda_reflected_inertias_match_table_3_2() {
    let r = load_robot(repo("robots/panda.toml")).expect("panda.toml is valid");
    let want = [
        0.605721, 0.605721, 0.462474, 0.462474, 0.205544, 0.205544, 0.205544,
    ];
    assert_eq!(r.actuators.len(), 7);
    for (a, w) in r.actuators.iter().zip(want) {
        // Table 3.2 prints six significant digits.
        assert!(
            (a.reflected() - w).abs() < 5e-7,
            "{}: {}",
            a.joint,
            a.reflected()
        );
    }
    let limits: Vec<f64> = r.actuators.iter().map(|a| a.u_max).collect();
    assert_eq!(limits, [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]);
    assert_eq!(r.frames[0].xyz, [0.0, 0.0, 0.107]);
}

#[test]
fn coordinate_counts_match_pinocchio() {
    // nq / nv from FACTS.md (Pinocchio; the five-link's planar_roty counted as one angle).
    for (file, nq, nv) in [
        ("robots/cassie.toml", 23, 22),
        ("robots/cassie_fixed_springs.toml", 19, 18),
        ("robots/five_link.toml", 7, 7),
        ("robots/panda.toml", 7, 7),
    ] {
        let r = load_robot(repo(file)).expect("valid robot");
        assert_eq!(r.position_names().len(), nq, "{file}");
        assert_eq!(r.velocity_names().len(), nv, "{file}");
    }
}

#[test]
fn cassie_springs_are_facts_values_not_urdf_tags() {
    let r = load_robot(repo("robots/cassie.toml")).expect("valid");
    let k: BTreeMap<&str, f64> = r
        .springs
        .iter()
        .map(|s| (s.joint.as_str(), s.stiffness))
        .collect();
    assert_eq!(k["knee_joint_left"], 1500.0);
    assert_eq!(k["ankle_spring_joint_right"], 1250.0);
    assert_eq!(r.loop_closures.len(), 2);
    assert_eq!(r.loop_closures[1].point_a, [0.0, 0.0, -0.045]);
    assert!(load_robot(repo("robots/cassie_fixed_springs.toml"))
        .expect("valid")
        .springs
        .is_empty());
}

#[test]
fn drop_task_resolves_initial_state_and_targets() {
    let t = load_task(repo("tasks/cassie_drop_pd.toml"), &[]).expect("valid task");
    let q = t.initial_configuration();
    assert_eq!(q.len(), 23);
    assert_eq!(q["base_qw"], 1.0);
    assert_eq!(q["base_z"], 1.027231);
    assert_eq!(q["knee_left"], -1.3);
    assert_eq!(q["knee_joint_left"], 0.0);
    assert_eq!(t.initial_velocity().len(), 22);
    let targets = t.joint_pd_targets().expect("joint PD");
    assert_eq!(targets.len(), 10);
    assert_eq!(targets["toe_right"], -1.631187);
    assert_eq!(t.controller_model().name, "cassie_fixed_springs");
    assert!(t.task.robot.is_absolute());
}

#[test]
fn overrides_change_values_before_checking() {
    let t = load_task(
        repo("tasks/cassie_drop_pd.toml"),
        &set(&[
            ("sim.dt", "0.002"),
            ("controller.kind", "none"),
            ("initial.q.base_z", "1"),
        ]),
    )
    .expect("valid with overrides");
    assert_eq!(t.task.sim.dt, 0.002);
    assert_eq!(t.task.controller.kind, ControllerKind::None);
    assert_eq!(t.initial_configuration()["base_z"], 1.0);
}

#[test]
fn override_of_unknown_path_is_an_error_naming_it() {
    let e = load_task(
        repo("tasks/cassie_drop_pd.toml"),
        &set(&[("sim.dtt", "0.1")]),
    )
    .expect_err("unknown key");
    let m = messages(&e);
    assert_eq!(m.len(), 1, "{m:?}");
    assert!(
        m[0].contains("in `--set sim.dtt=0.1`: unknown key `dtt`"),
        "{m:?}"
    );

    let e = load_task(
        repo("tasks/cassie_drop_pd.toml"),
        &set(&[("world.boxes[0].mu", "1")]),
    )
    .expect_err("no such array");
    assert!(
        messages(&e)[0].contains("`--set world.boxes[0].mu=1`"),
        "{:?}",
        messages(&e)
    );
}

#[test]
fn override_values_are_checked_like_file_values() {
    let e = load_task(repo("tasks/cassie_drop_pd.toml"), &set(&[("sim.dt", "-1")]))
        .expect_err("negative dt");
    let m = messages(&e);
    assert_eq!(m.len(), 1, "{m:?}");
    assert!(
        m[0].contains("in `--set sim.dt=-1`: sim.dt = -1 is not positive"),
        "{m:?}"
    );
    let e = load_task(
        repo("tasks/cassie_drop_pd.toml"),
        &set(&[("duration", "long")]),
    )
    .expect_err("wrong type");
    assert!(
        messages(&e)[0].contains("invalid type: string \"long\""),
        "{:?}",
        messages(&e)
    );
}

#[test]
fn object_tracking_is_read_and_checked() {
    let t = load_task(
        repo("tasks/tray_retrieve.toml"),
        &set(&[("sim.object_tracking", "{ rate = 10, pose_only = true }")]),
    )
    .expect("loads");
    let o = t.task.sim.object_tracking.expect("set");
    assert_eq!((o.rate, o.pose_only), (10.0, true));
    let e = load_task(
        repo("tasks/tray_retrieve.toml"),
        &set(&[("sim.object_tracking", "{ rate = 0 }")]),
    )
    .expect_err("zero rate");
    let m = messages(&e);
    assert!(
        m.iter()
            .any(|x| x.contains("object_tracking.rate = 0 is not positive")),
        "{m:?}"
    );
}

#[test]
fn override_paths_resolve_against_the_current_folder() {
    // Tests run in the package root, so this path is relative to it, not to tasks/.
    let t = load_task(
        repo("tasks/cassie_drop_pd.toml"),
        &set(&[("controller_robot", "robots/cassie_fixed_springs.toml")]),
    )
    .expect("valid");
    assert_eq!(
        t.task.controller_robot.as_deref(),
        Some(
            repo("robots/cassie_fixed_springs.toml")
                .canonicalize()
                .expect("exists")
                .as_path()
        )
    );
    let e = load_task(
        repo("tasks/cassie_drop_pd.toml"),
        &set(&[("robot", "../robots/cassie.toml")]),
    )
    .expect_err("relative to the current folder this does not exist");
    assert!(
        messages(&e)[0].contains("robot file `../robots/cassie.toml` not found"),
        "{:?}",
        messages(&e)
    );
}

#[test]
fn resolved_task_round_trips_through_toml() {
    let t = load_task(
        repo("tasks/cassie_drop_pd.toml"),
        &set(&[("sim.seed", "7")]),
    )
    .expect("valid");
    let text = t.resolved_toml().expect("serializes");
    let back: TaskConfig = toml::from_str(&text).expect("parses back");
    assert_eq!(back.sim.seed, 7);
    assert_eq!(back.robot, t.task.robot);
    assert_eq!(back.initial, t.task.initial);
    assert_eq!(back.controller, t.task.controller);
    // The written file is itself a valid task, wherever it is saved.
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("resolved.toml");
    std::fs::write(&path, &text).expect("write");
    let again = load_task(&path, &[]).expect("resolved task loads");
    assert_eq!(again.task.sim, t.task.sim);
}

#[test]
fn tray_task_with_objects_and_pushes_round_trips_through_toml() {
    let push =
        "[{frame = \"tray\", point = [0, 0, 0.011], force = [2, 0, 0], start = 0.5, duration = 1}]";
    let t = load_task(
        repo("tasks/tray_rest.toml"),
        &set(&[("perturbations", push)]),
    )
    .expect("valid with a push");
    assert_eq!(t.task.world.objects.len(), 1);
    let tray = &t.task.world.objects[0];
    assert_eq!(
        (tray.shape, tray.radius, tray.length),
        (ObjectShape::Cylinder, Some(0.228), Some(0.022))
    );
    assert_eq!(
        t.task.world.boxes[0].law,
        Some(ContactLawKind::HuntCrossley)
    );
    assert_eq!(t.task.perturbations[0].force, [2.0, 0.0, 0.0]);
    let text = t.resolved_toml().expect("serializes");
    let back: TaskConfig = toml::from_str(&text).expect("parses back");
    assert_eq!(back.world, t.task.world);
    assert_eq!(back.perturbations, t.task.perturbations);
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("resolved.toml");
    std::fs::write(&path, &text).expect("write");
    let again = load_task(&path, &[]).expect("resolved task loads");
    assert_eq!(again.task.world, t.task.world);
}

#[test]
fn object_names_may_not_reuse_robot_frames_or_coordinates() {
    let e = load_task(
        repo("tasks/tray_rest.toml"),
        &set(&[("world.objects[0].name", "panda_link3")]),
    )
    .expect_err("a link name");
    assert!(
        messages(&e)[0].contains("object name `panda_link3` is a frame of robot `panda`"),
        "{:?}",
        messages(&e)
    );
    let e = load_task(
        repo("tasks/cassie_drop_pd.toml"),
        &set(&[(
            "world.objects",
            "[{name = \"base\", shape = \"box\", mass = 1, size = [0.1, 0.1, 0.1]}]",
        )]),
    )
    .expect_err("base_qw exists");
    assert!(
        messages(&e)[0].contains("object `base` would have coordinate `base_qw`"),
        "{:?}",
        messages(&e)
    );
}

#[test]
fn gains_tables_load_with_expected_sizes() {
    let g = load_gains(repo("gains/tray_c3.toml")).expect("valid");
    let c3 = g.c3.expect("c3 section");
    assert_eq!(c3.q_q.effective().len(), 10);
    assert_eq!(c3.q_q.effective()[7], 50.0 * 15000.0);
    assert_eq!(c3.q_v.diag.len(), 9);
    assert_eq!(c3.r.effective(), vec![50.0 * 0.15, 50.0 * 0.15, 50.0 * 0.1]);
    let g = load_gains(repo("gains/cassie_jump.toml")).expect("valid");
    let osc = g.osc.expect("osc");
    assert_eq!(osc.w_input, Some(1e-6));
    let foot = osc
        .objectives
        .iter()
        .find(|o| o.name == "foot_left")
        .expect("foot");
    assert_eq!(foot.kd.expand(3), Some(vec![2.5, 2.5, 0.0]));
    assert!(g
        .robot
        .expect("robot")
        .ends_with("robots/cassie_fixed_springs.toml"));
    let g = load_gains(repo("gains/five_link_walk.toml")).expect("valid");
    let o = &g.osc.expect("osc").objectives[0];
    assert_eq!(o.dim(), 4);
    assert_eq!(o.w.expand(4), Some(vec![1.0; 4]));
}

#[test]
fn parse_set_splits_at_the_first_equals() {
    assert_eq!(parse_set("a.b=c=d"), Ok(("a.b".into(), "c=d".into())));
    assert_eq!(
        parse_set(" sim.dt = 0.002 "),
        Ok(("sim.dt".into(), "0.002".into()))
    );
    assert!(parse_set("novalue").is_err());
    assert!(parse_set("=1").is_err());
}

#[test]
fn tray_model_section_is_checked() {
    let text = std::fs::read_to_string(repo("gains/tray_c3.toml")).expect("read");
    let g = load_gains(repo("gains/tray_c3.toml")).expect("valid");
    let m = g.c3.expect("c3").model.expect("[c3.model]");
    assert_eq!((m.ee_points.len(), m.support_points.len()), (3, 4));
    assert_eq!((m.ee_mass, m.tray_mass, m.tray_radius), (0.37, 1.0, 0.228));
    let bad = text
        .replace("friction_directions = 2", "friction_directions = 1")
        .replace("tray_supports = 0.1", "tray_support = 0.1")
        .replace("ee_mass = 0.37", "ee_mass = -0.37");
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("tray_bad.toml");
    std::fs::write(&path, bad).expect("write");
    let e = load_gains(&path).expect_err("bad model");
    let msgs = messages(&e).join("\n");
    assert!(msgs.contains("friction_directions"), "{msgs}");
    assert!(msgs.contains("tray_supports"), "{msgs}");
    assert!(msgs.contains("ee_mass"), "{msgs}");
    assert!(msgs.contains("tray_bad.toml"), "{msgs}");
    // The contact cutoff: neither shipped file has one (the re-tuned file dropped its 5 cm in
    // the study's fifteenth round); one given is read in metres, and it must be positive.
    assert_eq!(m.contact_cutoff, None);
    let sim = load_gains(repo("gains/tray_c3_sim.toml")).expect("valid");
    let cutoff = sim.c3.and_then(|c| c.model).and_then(|m| m.contact_cutoff);
    assert_eq!(cutoff, None);
    let robot = format!(
        "robot = {:?}",
        repo("robots/panda_plate.toml").display().to_string()
    );
    let five = text
        .replace("robot = \"../robots/panda_plate.toml\"", &robot)
        .replace("[c3.model]\n", "[c3.model]\ncontact_cutoff = 0.05\n");
    assert_eq!(five.matches("contact_cutoff").count(), 1);
    assert!(five.contains(&robot), "{robot}");
    std::fs::write(&path, five).expect("write");
    let model = load_gains(&path).expect("valid").c3.and_then(|c| c.model);
    assert_eq!(model.and_then(|m| m.contact_cutoff), Some(0.05));
    let bad = text.replace("[c3.model]\n", "[c3.model]\ncontact_cutoff = 0\n");
    assert_ne!(bad, text);
    std::fs::write(&path, bad).expect("write");
    let msgs = messages(&load_gains(&path).expect_err("zero cutoff")).join("\n");
    assert!(
        msgs.contains(
            "model.contact_cutoff = 0 is not positive (expected model.contact_cutoff > 0)"
        ),
        "{msgs}"
    );
}
