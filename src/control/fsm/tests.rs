//! FSM timing on hand-computed cases.

use super::*;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

/// Cassie-jump-like: crouch 0-0.3, flight 0.3-0.5, land from 0.5 (impact), no repeat.
fn jump() -> Fsm {
    let mut spec =
        FsmSpec::from_switch_times(&["crouch", "flight", "land"], 0.0, &[0.3, 0.5], None, None);
    spec.states[2].impact_on_entry = true;
    Fsm::new(&spec).unwrap()
}

/// Walking-like: L 0.2, R 0.5, L 0.3 repeated from the first entry (period 1.0), impacts on
/// entering R and the second L.
fn walk() -> Fsm {
    let mut spec =
        FsmSpec::from_durations(&[("left", 0.2), ("right", 0.5), ("left", 0.3)], Some(0));
    spec.states[1].impact_on_entry = true;
    spec.states[2].impact_on_entry = true;
    Fsm::new(&spec).unwrap()
}

#[test]
fn one_shot_sequence_states_and_switches() {
    let f = jump();
    assert_eq!(f.state_names(), ["crouch", "flight", "land"]);
    let p = f.phase_at(0.1);
    assert_eq!((f.name(p.state), p.entry, p.cycle), ("crouch", 0, 0));
    assert!(close(p.time_in_state, 0.1) && close(p.leaves_at, 0.3) && close(p.clock, 0.1));
    // A switch time belongs to the state being entered.
    let p = f.phase_at(0.3);
    assert_eq!(f.name(p.state), "flight");
    assert_eq!(p.time_in_state, 0.0);
    let p = f.phase_at(2.0);
    assert_eq!(f.name(p.state), "land");
    assert!(close(p.time_in_state, 1.5) && p.leaves_at.is_infinite() && close(p.clock, 2.0));
    // Before the start: the first state, zero time in it.
    let p = f.phase_at(-1.0);
    assert_eq!((p.entry, p.time_in_state), (0, 0.0));

    assert_eq!(f.next_switch(0.1), Some(0.3));
    assert_eq!(f.next_switch(0.3), Some(0.5));
    assert_eq!(f.next_switch(0.7), None);
    assert_eq!(f.previous_switch(0.1), None);
    assert_eq!(f.previous_switch(0.3), Some(0.3));
    assert_eq!(f.previous_switch(0.45), Some(0.3));
    assert_eq!(f.previous_switch(9.0), Some(0.5));
    // Only entering `land` is an impact; take-off is not.
    assert_eq!(f.next_impact(0.0), Some(0.5));
    assert_eq!(f.next_impact(0.5), None);
    assert_eq!(f.previous_impact(0.49), None);
    assert_eq!(f.previous_impact(0.5), Some(0.5));
    assert_eq!(f.nearest_impact(0.2), Some(0.5));
    assert_eq!(f.period(), None);
}

#[test]
fn periodic_sequence_wraps() {
    let f = walk();
    assert_eq!(f.period(), Some(1.0));
    assert_eq!(f.state_names(), ["left", "right"]);
    // t = 2.75: cycle 2, 0.75 into the period: the second `left` entry, 0.05 s in.
    let p = f.phase_at(2.75);
    assert_eq!((f.name(p.state), p.entry, p.cycle), ("left", 2, 2));
    assert!(close(p.time_in_state, 0.05), "{p:?}");
    assert!(close(p.entered_at, 2.7) && close(p.leaves_at, 3.0) && close(p.clock, 0.75));
    // The wrap at 3.0 enters the first entry of cycle 3 (same name, no impact).
    let p = f.phase_at(3.0);
    assert_eq!((p.entry, p.cycle), (0, 3));
    assert!(close(p.clock, 0.0));
    let p = f.phase_at(1.1);
    assert_eq!((f.name(p.state), p.entry, p.cycle), ("left", 0, 1));
    assert!(close(p.time_in_state, 0.1));

    assert!(close(f.next_switch(2.75).unwrap(), 3.0));
    assert!(close(f.previous_switch(2.75).unwrap(), 2.7));
    assert!(close(f.previous_switch(3.05).unwrap(), 3.0));
    // Impacts at 0.2 + k and 0.7 + k; the wrap is no impact.
    assert!(close(f.next_impact(2.75).unwrap(), 3.2));
    assert!(close(f.previous_impact(2.75).unwrap(), 2.7));
    assert!(close(f.previous_impact(3.1).unwrap(), 2.7));
    assert!(close(f.nearest_impact(2.96).unwrap(), 3.2));
    assert!(close(f.nearest_impact(2.94).unwrap(), 2.7));
    assert!(close(f.nearest_impact(3.1).unwrap(), 3.2));
    assert_eq!(f.previous_impact(0.1), None);
    assert!(close(f.next_impact(0.0).unwrap(), 0.2));
}

#[test]
fn repeat_after_a_prefix() {
    // stand 1.0 once, then step_a 0.25 / step_b 0.25 forever.
    let spec = FsmSpec::from_durations(&[("stand", 1.0), ("a", 0.25), ("b", 0.25)], Some(1));
    let f = Fsm::new(&spec).unwrap();
    assert_eq!(f.period(), Some(0.5));
    let p = f.phase_at(0.5);
    assert_eq!((f.name(p.state), p.cycle), ("stand", 0));
    // a [1.0, 1.25), b [1.25, 1.5), a [1.5, 1.75), b [1.75, 2.0), ...
    let p = f.phase_at(1.8);
    assert_eq!((f.name(p.state), p.entry, p.cycle), ("b", 2, 1));
    assert!(close(p.time_in_state, 0.05), "{p:?}");
    assert!(close(p.clock, 1.3), "{p:?}");
    assert!(close(f.previous_switch(1.8).unwrap(), 1.75));
    assert!(close(f.next_switch(1.8).unwrap(), 2.0));
    let p = f.phase_at(1.7);
    assert_eq!((f.name(p.state), p.cycle), ("a", 1));
    // The wrap back to `a` does not re-enter `stand`.
    assert_eq!(f.name(f.phase_at(100.01).state), "a");
}

#[test]
fn advance_matches_phase_at_over_a_run() {
    let mut f = walk();
    let g = walk();
    for k in 0..5000 {
        let t = k as f64 * 1e-3;
        let a = f.advance(t, &[]);
        let b = g.phase_at(t);
        assert_eq!(
            (a.entry, a.cycle, a.state),
            (b.entry, b.cycle, b.state),
            "t {t}"
        );
        assert!(close(a.time_in_state, b.time_in_state), "t {t}");
    }
    // Going back in time recomputes.
    let p = f.advance(0.25, &[]);
    assert_eq!((p.entry, p.cycle), (1, 0));
}

#[test]
fn absolute_switch_times_are_kept_exactly() {
    let ts = [0.17161250633786598, 0.6732919706736951];
    let f = Fsm::new(&FsmSpec::from_switch_times(
        &["l", "r", "l"],
        0.0,
        &ts,
        Some(1.0094796894484075),
        Some(0),
    ))
    .unwrap();
    assert_eq!(f.next_switch(0.1), Some(ts[0]));
    assert_eq!(f.next_switch(0.2), Some(ts[1]));
    assert_eq!(f.phase_at(ts[0]).entry, 1);
    assert_eq!(f.phase_at(ts[1]).entry, 2);
    assert_eq!(f.period(), Some(1.0094796894484075));
}

#[test]
fn bad_specs_are_errors() {
    let e = |spec: FsmSpec| Fsm::new(&spec).unwrap_err();
    assert_eq!(
        e(FsmSpec {
            start_time: 0.0,
            states: vec![],
            repeat_from: None
        }),
        FsmError::Empty
    );
    assert!(matches!(
        e(FsmSpec::from_durations(&[("a", -1.0), ("b", 1.0)], None)),
        FsmError::BadTime { index: 0, .. }
    ));
    assert!(matches!(
        e(FsmSpec::from_durations(&[("a", 1.0)], Some(3))),
        FsmError::RepeatOutOfRange { index: 3, len: 1 }
    ));
    assert!(matches!(
        e(FsmSpec::from_switch_times(
            &["a", "b"],
            0.0,
            &[0.0],
            None,
            None
        )),
        FsmError::NotIncreasing { index: 0, .. }
    ));
    // A repeating sequence needs every duration.
    assert!(matches!(
        e(FsmSpec::from_switch_times(
            &["a", "b"],
            0.0,
            &[0.5],
            None,
            Some(0)
        )),
        FsmError::MissingDuration { index: 1, .. }
    ));
    let mut s = FsmSpec::from_durations(&[("a", 1.0), ("b", 1.0)], None);
    s.states[0].end = Some(2.0);
    assert!(matches!(e(s), FsmError::DurationAndEnd { index: 0, .. }));
}

#[test]
fn spec_reads_from_toml() {
    let text = r#"
        start_time = 0.0
        repeat_from = 0
        [[states]]
        name = "left_stance"
        end = 0.2
        [[states]]
        name = "right_stance"
        duration = 0.5
        impact_on_entry = true
    "#;
    let spec: FsmSpec = toml::from_str(text).unwrap();
    let f = Fsm::new(&spec).unwrap();
    assert!(close(f.period().unwrap(), 0.7));
    assert!(close(f.next_impact(0.0).unwrap(), 0.2));
    assert!(close(f.next_impact(0.3).unwrap(), 0.9));
    assert!(toml::from_str::<FsmSpec>("states = []\nbogus = 1").is_err());
}
