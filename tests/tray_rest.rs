//! `tasks/tray_rest.toml`: the tray of Diss. Tables 5.1/5.2 on its two supports (lagged
//! Hunt-Crossley contact, μ = 0.18) beside a Panda holding its home pose. At rest it stays put;
//! pushed horizontally through `[[perturbations]]` it sticks below μmg and slides above it,
//! by the Coulomb distance. A box object (8 corner points) on the ground rests and, thrown,
//! stops after v²/(2μg).

use ctl::config::load_task;
use ctl::task::run::{simulate, Ending, ObjectSummary, RunOptions, Summary};

const G: f64 = 9.81;
/// Tray mass (Table 5.2) and tray/support friction (Table 5.2).
const M: f64 = 1.0;
const MU: f64 = 0.18;
/// Initial tray centre: Table 5.1's x, y; z on the support tops (see the task file).
const START: [f64; 3] = [0.7, 0.0, 0.490];

fn run(overrides: &[(&str, String)], duration: f64) -> Summary {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/tray_rest.toml");
    let overrides: Vec<(String, String)> = overrides
        .iter()
        .map(|(k, v)| ((*k).to_owned(), v.clone()))
        .collect();
    let task = load_task(&path, &overrides).expect("task loads");
    let opts = RunOptions {
        duration: Some(duration),
    };
    let (s, _) = simulate(&task, &opts, &mut ()).expect("runs");
    assert_eq!(s.ending, Ending::Completed, "{s:#?}");
    assert_eq!(s.nonconverged_steps, 0, "{s:#?}");
    s
}

fn object<'a>(s: &'a Summary, name: &str) -> &'a ObjectSummary {
    s.objects
        .iter()
        .find(|o| o.name == name)
        .expect("object in summary")
}

/// A horizontal push of `f` N along x on the tray's centre from 0.5 s for 1 s.
fn push(f: f64) -> (&'static str, String) {
    (
        "perturbations",
        format!("[{{frame = \"tray\", force = [{f}, 0, 0], start = 0.5, duration = 1.0}}]"),
    )
}

#[test]
fn tray_rests_on_its_supports() {
    let s = run(&[], 5.0);
    let tray = object(&s, "tray");
    eprintln!(
        "rest: {tray:?}, penetration {:.2e} m, Newton mean {:.2} max {}",
        s.max_penetration, s.newton_iterations_mean, s.newton_iterations_max
    );
    assert!(tray.max_displacement < 1e-3, "{tray:?}");
    assert!(tray.max_tilt_deg < 0.1, "{tray:?}");
    // 9.81 N over 8 patch points of 5e4 N/m: 0.025 mm at rest, twice that at most while it
    // settles from touching.
    assert!(s.max_penetration < 1e-4, "{}", s.max_penetration);
    assert!(s.max_penetration > 1e-5, "{}", s.max_penetration);
    // The Panda has no contact points: no foot slip, no base.
    assert_eq!(s.max_contact_slip, 0.0);
    assert_eq!(s.min_base_height, None);
}

#[test]
fn tray_sticks_below_and_slides_above_the_friction_limit() {
    let limit = MU * M * G;
    // 0.8 μmg: static friction holds it (creep within the stiction tolerance only).
    let s = run(&[push(0.8 * limit)], 2.0);
    let held = object(&s, "tray");
    eprintln!("0.8 mu m g: {held:?}");
    assert!(held.max_displacement < 1e-3, "{held:?}");
    assert!(held.max_tilt_deg < 0.1, "{held:?}");

    // 1.2 μmg: it accelerates at 0.2 μg for 1 s, then decelerates at μg to rest:
    // x = ½ a T² + (a T)² / (2 μg), a = 0.2 μg.
    let s = run(&[push(1.2 * limit)], 2.5);
    let slid = object(&s, "tray");
    let a = 0.2 * MU * G;
    let expect = 0.5 * a + a * a / (2.0 * MU * G);
    let dx = slid.final_position[0] - START[0];
    eprintln!(
        "1.2 mu m g: {slid:?}, slid {dx:.4} m (Coulomb {expect:.4} m), Newton mean {:.2} max {}",
        s.newton_iterations_mean, s.newton_iterations_max
    );
    assert!(dx > 0.01, "{slid:?}");
    assert!((dx - expect).abs() < 0.03 * expect, "{dx} vs {expect}");
    assert!(slid.final_position[1].abs() < 1e-3, "{slid:?}");
    assert!((slid.final_position[2] - START[2]).abs() < 1e-4, "{slid:?}");
    assert!(slid.max_tilt_deg < 0.1, "{slid:?}");
}

/// A 0.5 kg, 0.1 m cube on the ground (SAP cone, μ = 0.5) in place of the tray.
fn cube(v: [f64; 6]) -> Vec<(&'static str, String)> {
    vec![
        ("world.ground", "true".into()),
        ("world.mu", "0.5".into()),
        (
            "world.objects",
            format!(
                "[{{name = \"cube\", shape = \"box\", mass = 0.5, size = [0.1, 0.1, 0.1], \
                 xyz = [0.5, 0.5, 0.05], v = {v:?}}}]"
            ),
        ),
    ]
}

#[test]
fn box_object_rests_on_the_ground_and_stops_after_the_coulomb_distance() {
    let s = run(&cube([0.0; 6]), 1.0);
    let c = object(&s, "cube");
    assert!(c.max_displacement < 1e-3, "{c:?}");
    assert!(c.max_tilt_deg < 0.1, "{c:?}");

    // Thrown along y at 1 m/s: it stops after v²/(2μg) = 0.102 m.
    let s = run(&cube([0.0, 0.0, 0.0, 0.0, 1.0, 0.0]), 1.0);
    let c = object(&s, "cube");
    let dy = c.final_position[1] - 0.5;
    let expect = 1.0 / (2.0 * 0.5 * G);
    eprintln!("thrown cube: {c:?}, slid {dy:.4} m (Coulomb {expect:.4} m)");
    assert!((dy - expect).abs() < 0.03 * expect, "{dy} vs {expect}");
    assert!(c.max_tilt_deg < 1.0, "{c:?}");
}

/// `[initial.noise] object_xy / object_yaw` (the seeded tray perturbation of repeated tray
/// trials, Diss. 5.7.1): the tray starts shifted by a seed-dependent few millimetres and then
/// rests there; the same seed gives the same start, another seed another, and without the
/// noise keys the start is the task's.
#[test]
fn object_noise_shifts_the_tray_start_by_seed() {
    let noisy = |seed: u64| {
        let s = run(
            &[
                (
                    "initial.noise",
                    "{ object_xy = 0.005, object_yaw = 0.05 }".into(),
                ),
                ("sim.seed", seed.to_string()),
            ],
            0.3,
        );
        let t = object(&s, "tray");
        // It rests where it starts: the shift is the noise, not motion.
        assert!(t.max_displacement < 1e-3, "{t:?}");
        [
            t.final_position[0] - START[0],
            t.final_position[1] - START[1],
        ]
    };
    let (a, b, a2) = (noisy(1), noisy(2), noisy(1));
    assert_eq!(a, a2);
    let norm = |d: [f64; 2]| d[0].hypot(d[1]);
    for d in [a, b] {
        // A 5 mm standard deviation per axis: a shift in (0.1 mm, 2.5 cm) for any sane draw.
        assert!(norm(d) > 1e-4 && norm(d) < 0.025, "{d:?}");
    }
    assert!(norm([a[0] - b[0], a[1] - b[1]]) > 1e-4, "{a:?} {b:?}");
    let plain = run(&[("sim.seed", "1".into())], 0.3);
    let t = object(&plain, "tray");
    assert!(
        norm([
            t.final_position[0] - START[0],
            t.final_position[1] - START[1]
        ]) < 1e-4
    );
}

/// Dropped 17 deg tilted (far side down) from 6 mm above the supports, the tray lands on the
/// rim points that cross over the bars, tips level and rests on the support tops. Before the
/// rim-crossing contact (`sim::geometry::cylinder_vs`) the bars touched it only at their near
/// ends, and it came to rest tilted, 2.3 cm low, its far half 7 cm inside the bars.
#[test]
fn tray_dropped_tilted_onto_its_supports_lands_on_its_rim_and_rests_level() {
    let s = run(
        &[
            ("world.objects[0].xyz", "[0.66, 0.0, 0.546]".into()),
            ("world.objects[0].rpy", "[0.0, 0.3, 0.0]".into()),
        ],
        1.0,
    );
    let tray = object(&s, "tray");
    eprintln!(
        "tilted drop: {tray:?}, penetration {:.2e} m",
        s.max_penetration
    );
    assert!((tray.final_position[2] - START[2]).abs() < 1e-3, "{tray:?}");
    assert!((tray.final_position[0] - 0.66).abs() < 0.01, "{tray:?}");
    // Landing from 6 mm at the rim, the deepest overlap stays at the millimetre scale.
    assert!(s.max_penetration < 3e-3, "{}", s.max_penetration);
}

#[test]
fn joint_speeds_are_reported_against_the_robots_velocity_limits() {
    // The Panda holding its home pose stays far below its 2.175 / 2.61 rad/s limits; the same
    // run with limits of 1e-6 rad/s (a copy of the robot file) reports every joint that moved
    // as over its limit, with the time it first was. The simulator does not clip the speed,
    // so the motion is the same in both runs.
    let s = run(&[], 0.3);
    let names: Vec<&str> = s
        .joint_velocity_limits
        .iter()
        .map(|l| l.actuator.as_str())
        .collect();
    assert_eq!(names.len(), 7, "{names:?}");
    for l in &s.joint_velocity_limits {
        assert!(l.limit == 2.175 || l.limit == 2.61, "{l:?}");
        assert!(
            l.max_speed.is_finite() && l.max_speed < 0.5 * l.limit,
            "{l:?}"
        );
        assert_eq!(l.first_exceeded_at, None, "{l:?}");
    }
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(root.join("robots/panda.toml")).unwrap();
    let mut tight = String::new();
    for line in text.lines() {
        if line.starts_with("velocity_limit") {
            tight.push_str("velocity_limit = 1e-6\n");
        } else {
            tight.push_str(line);
            tight.push('\n');
        }
    }
    let tight = tight.replace(
        "urdf = \"urdf/",
        &format!("urdf = \"{}/robots/urdf/", root.display()),
    );
    let robot = dir.path().join("panda_tight.toml");
    std::fs::write(&robot, tight).unwrap();
    let t = run(&[("robot", format!("\"{}\"", robot.display()))], 0.3);
    let mut over = 0;
    for (a, b) in s.joint_velocity_limits.iter().zip(&t.joint_velocity_limits) {
        assert_eq!(a.actuator, b.actuator);
        assert_eq!(b.limit, 1e-6);
        assert!((a.max_speed - b.max_speed).abs() < 1e-12, "{a:?} {b:?}");
        if b.max_speed > 1e-6 {
            over += 1;
            let at = b.first_exceeded_at.expect("exceeded");
            assert!(at > 0.0 && at <= 0.3, "{b:?}");
        } else {
            assert_eq!(b.first_exceeded_at, None, "{b:?}");
        }
    }
    assert!(over >= 1, "{:?}", t.joint_velocity_limits);
    let ratio = |s: &Summary| s.max_velocity_limit_ratio.expect("limits");
    assert!(
        ratio(&s) < 0.5 && ratio(&t) > 1.0,
        "{} {}",
        ratio(&s),
        ratio(&t)
    );
}
