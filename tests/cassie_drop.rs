//! `tasks/cassie_drop.toml`: Cassie with springs dropped from 5 cm onto flat ground under a
//! joint PD hold of its standing pose stays upright for 5 s, with loop-closure error below
//! 1e-4 m throughout, feet sliding less than 1 cm and penetration below 2 mm.

use ctl::task::run::{simulate, Ending, RunOptions};

#[test]
fn cassie_drop_stays_upright_with_closed_loops_and_planted_feet() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks/cassie_drop.toml");
    let task = ctl::config::load_task(&path, &[]).expect("task loads");
    let opts = RunOptions {
        duration: Some(5.0),
        ..RunOptions::default()
    };
    let (s, _) = simulate(&task, &opts, &mut ()).expect("runs");
    eprintln!("{s:#?}");
    assert_eq!(s.ending, Ending::Completed);
    assert!((s.duration - 5.0).abs() < 1e-9);
    assert!(
        s.min_base_height.unwrap() > 0.6,
        "fell: {:?}",
        s.min_base_height
    );
    assert!(
        s.max_base_tilt_deg.unwrap() < 10.0,
        "tilted {:?}",
        s.max_base_tilt_deg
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
    assert_eq!(s.nonconverged_steps, 0);
}
