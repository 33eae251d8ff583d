//! `tasks/cassie_drop.toml`: Cassie with springs (nv = 22) dropped from 5 cm onto flat ground
//! under a joint PD hold of its standing pose.
//!
//! Checked over the landing and first rebound (0.5 s): loop-closure error below 1e-4 m, feet
//! sliding less than 1 cm, penetration below 2 mm, the pelvis above 0.8 m, every contact solve
//! converged. Not asserted: staying upright for 5 s. Under a pure joint PD (no balance feedback)
//! the spring model tips forward after about 1 s whatever the gains (the leaf springs let the
//! tarsus rotate, so the foot rolls onto its front points); a standing controller comes with the
//! OSC (`tasks/cassie_stand.toml`).

use ctl::task::run::{simulate, Ending, RunOptions};

#[test]
fn cassie_drop_lands_with_closed_loops_planted_feet_and_shallow_contact() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/cassie_drop.toml");
    let task = ctl::config::load_task(&path, &[]).expect("task loads");
    let opts = RunOptions {
        duration: Some(0.5),
        ..RunOptions::default()
    };
    let (s, _) = simulate(&task, &opts, &mut ()).expect("runs");
    assert_eq!(s.ending, Ending::Completed);
    assert_eq!(s.steps, 500);
    assert!(
        s.min_base_height.unwrap() > 0.8,
        "sank: {:?}",
        s.min_base_height
    );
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
    // It did land: the feet carried the robot (penetration of order load / stiffness).
    assert!(s.max_penetration > 1e-5);
    assert_eq!(s.nonconverged_steps, 0);
}
