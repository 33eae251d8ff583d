//! Cassie with springs (nv = 22) dropped from 5 cm onto flat ground.
//!
//! `tasks/cassie_drop.toml` (held by the OSC): upright for 5 s, loop-closure error below 1e-4 m
//! throughout, feet sliding less than 1 cm, penetration below 2 mm.
//! `tasks/cassie_drop_pd.toml` (pure joint PD): the same landing physics over the first 0.5 s;
//! it is not asserted to stay up (it tips forward after about 1 s, see the task file).

use ctl::task::run::{simulate, Ending, RunOptions, Summary};

fn run(task: &str, duration: f64) -> Summary {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tasks")
        .join(task);
    let task = ctl::config::load_task(&path, &[]).expect("task loads");
    let opts = RunOptions {
        duration: Some(duration),
    };
    simulate(&task, &opts, &mut ()).expect("runs").0
}

fn landing_physics(s: &Summary) {
    assert_eq!(s.ending, Ending::Completed);
    assert!(
        s.max_loop_closure_error < 1e-4,
        "loop error {}",
        s.max_loop_closure_error
    );
    assert!(
        s.max_contact_slip < 0.01,
        "feet slid {}",
        s.max_contact_slip
    );
    assert!(
        s.max_penetration < 2e-3,
        "penetration {}",
        s.max_penetration
    );
    // It did land: the feet carried the robot.
    assert!(s.max_penetration > 1e-5);
    assert_eq!(s.nonconverged_steps, 0);
}

#[test]
fn cassie_drop_stays_upright_for_5_s_with_closed_loops_and_planted_feet() {
    let s = run("cassie_drop.toml", 5.0);
    assert_eq!(s.steps, 5000);
    landing_physics(&s);
    assert!(
        s.min_base_height.unwrap() > 0.9,
        "sank: {:?}",
        s.min_base_height
    );
    assert!(
        s.max_base_tilt_deg.unwrap() < 5.0,
        "tilted {:?}",
        s.max_base_tilt_deg
    );
}

#[test]
fn cassie_drop_under_joint_pd_lands_with_closed_loops_planted_feet_and_shallow_contact() {
    let s = run("cassie_drop_pd.toml", 0.5);
    assert_eq!(s.steps, 500);
    landing_physics(&s);
    assert!(
        s.min_base_height.unwrap() > 0.8,
        "sank: {:?}",
        s.min_base_height
    );
}
