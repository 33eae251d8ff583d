//! Per-tick reference evaluation allocates nothing (aesthetics.md): the state of a trajectory in
//! a model's order, the floating-base orientation, inputs, the five-link gait's targets and
//! impacts, and the FSM's advance. Checked with a counting global allocator, per thread, in its
//! own test binary.

use std::path::Path;

use ctl::control::fsm::{Fsm, FsmSpec};
use ctl::reference::{PeriodicGait, StateSample, Trajectory};

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;

fn load(name: &str) -> Trajectory {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tasks/trajectories")
        .join(name);
    Trajectory::load(&p).unwrap()
}

#[test]
fn evaluation_per_tick_does_not_allocate() {
    let jump = load("cassie_long_jump.json");
    let map = jump.state_map(jump.q_names(), jump.v_names()).unwrap();
    let fb = jump.floating_base().unwrap();
    let u_map = jump.input_map(jump.input_names()).unwrap();
    let mut u = vec![0.0; u_map.len()];
    let mut s = StateSample::new(&map);
    let gait = PeriodicGait::new(load("rabbit_walk.json")).unwrap();
    let mut fsm = Fsm::new(&FsmSpec::from_durations(
        &[("left", 0.2), ("right", 0.5), ("left", 0.3)],
        Some(0),
    ))
    .unwrap();
    let mut acc = 0.0;
    let before = allocations();
    for k in 0..3000 {
        let t = k as f64 * 1e-3 - 0.1;
        jump.eval_state(&map, t, &mut s);
        let o = jump.base_orientation(&fb, t);
        jump.eval_inputs(&u_map, t, &mut u);
        let g = gait.joint_targets(t);
        let i = gait.next_impact(t).map_or(0.0, |i| i.time);
        let p = fsm.advance(t, &[]);
        acc += s.q[4] + o.angular_velocity.x + u[0] + g.q[0] + i + p.clock;
        acc +=
            fsm.nearest_impact(t).unwrap_or(0.0) + gait.nearest_impact(t).map_or(0.0, |i| i.time);
    }
    let after = allocations();
    assert!(acc.is_finite());
    assert_eq!(after - before, 0, "allocations in the evaluation loop");
}
