//! The running gait's finite state machine with variable stance and flight durations
//! (Diss. 4.6.2 "Mode timing", 4.6.3 "Finite State Machine").
//!
//! States cycle `LS → LF → RS → RF → LS` (left stance, flight after left stance, right stance,
//! flight after right stance). Entering a stance state is a touchdown (an impact), entering a
//! flight state a liftoff. The machine is time-based: each state lasts the duration fixed when
//! it was entered. At every switch the duration of the state being entered is recomputed from
//! the measured pelvis state with the heuristics of Diss. (4.18)-(4.19) and clipped:
//!
//! * **Stance** (4.18): `T_s* = (l / y_SLIP) T_s`, with `y_SLIP` the pelvis height above the
//!   new stance foot at touchdown, clipped to `[(1 - σ_s) T_s, (1 + σ_s) T_s]`. A compressed
//!   leg (`y_SLIP < l`) stays longer on the ground.
//! * **Flight** (4.19, derived): the printed `T_f* = ÿ + sqrt(ẏ² − 2g(l − y))` adds an
//!   acceleration to a velocity. The ballistic time to touchdown it stands for: after liftoff
//!   the pelvis height above the ground is `y(t) = y + ẏ t − g t²/2` and the swing foot, held
//!   at `l` below the pelvis (the Raibert target's vertical component, (4.21)), touches down
//!   when `y(t) = l` on the way down:
//!
//!   `T_f* = (ẏ + sqrt(ẏ² − 2 g (l − y))) / g`,
//!
//!   with `y`, `ẏ` the pelvis height above the lifting-off foot and its vertical velocity at
//!   liftoff. When the discriminant is negative (the pelvis never reaches `l`) the time to the
//!   apex `max(ẏ, 0) / g` is used. The result is clipped to `[(1 - σ_f) T_f, (1 + σ_f) T_f]`.
//!
//! The machine exposes the previous and next touchdown times (the next one predicted with the
//! nominal durations of the states not yet entered) for the impact-invariant projection, and
//! each foot's current swing interval (liftoff time and predicted touchdown) for the swing-foot
//! reference. Nothing allocates.

/// Gravity used by the flight-time heuristic, m/s².
pub const GRAVITY: f64 = 9.81;

/// The four states of the running gait.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RunState {
    /// Left foot on the ground.
    LeftStance,
    /// Flight after left stance (left foot just lifted off, right foot about to land).
    LeftFlight,
    /// Right foot on the ground.
    RightStance,
    /// Flight after right stance.
    RightFlight,
}

impl RunState {
    /// All states in cycle order.
    pub const ALL: [RunState; 4] = [
        RunState::LeftStance,
        RunState::LeftFlight,
        RunState::RightStance,
        RunState::RightFlight,
    ];

    /// The state that follows this one.
    pub fn next(self) -> RunState {
        match self {
            RunState::LeftStance => RunState::LeftFlight,
            RunState::LeftFlight => RunState::RightStance,
            RunState::RightStance => RunState::RightFlight,
            RunState::RightFlight => RunState::LeftStance,
        }
    }

    /// Short name as in Diss. 4.6.3 (`ls`, `lf`, `rs`, `rf`; configs use these).
    pub fn name(self) -> &'static str {
        match self {
            RunState::LeftStance => "ls",
            RunState::LeftFlight => "lf",
            RunState::RightStance => "rs",
            RunState::RightFlight => "rf",
        }
    }

    /// The state called `name` ([`RunState::name`]).
    pub fn from_name(name: &str) -> Option<RunState> {
        RunState::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Index 0..4 in cycle order.
    pub fn index(self) -> usize {
        self as usize
    }

    /// True for LS and RS.
    pub fn is_stance(self) -> bool {
        matches!(self, RunState::LeftStance | RunState::RightStance)
    }

    /// The stance leg (0 left, 1 right) of a stance state; for a flight state, the leg that
    /// just lifted off.
    pub fn leg(self) -> usize {
        match self {
            RunState::LeftStance | RunState::LeftFlight => 0,
            RunState::RightStance | RunState::RightFlight => 1,
        }
    }
}

/// Nominal timing and the heuristics' parameters (Diss. Table 4.8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunTiming {
    /// Nominal stance duration T_s, s.
    pub stance: f64,
    /// Nominal flight duration T_f, s.
    pub flight: f64,
    /// σ_s: the stance duration stays within (1 ± σ_s) T_s.
    pub stance_variance: f64,
    /// σ_f: the flight duration stays within (1 ± σ_f) T_f.
    pub flight_variance: f64,
    /// Pelvis target height l, m.
    pub pelvis_height: f64,
}

impl RunTiming {
    /// Stance duration (4.18) for a pelvis height `y_slip` above the stance foot at touchdown.
    pub fn stance_duration(&self, y_slip: f64) -> f64 {
        let (lo, hi) = (
            (1.0 - self.stance_variance) * self.stance,
            (1.0 + self.stance_variance) * self.stance,
        );
        let raw = if y_slip > 0.0 && y_slip.is_finite() {
            self.pelvis_height / y_slip * self.stance
        } else {
            hi
        };
        raw.clamp(lo, hi)
    }

    /// Flight duration (derived 4.19, see the module docs) for a pelvis height `y` above the
    /// ground and vertical velocity `ydot` at liftoff.
    pub fn flight_duration(&self, y: f64, ydot: f64) -> f64 {
        let (lo, hi) = (
            (1.0 - self.flight_variance) * self.flight,
            (1.0 + self.flight_variance) * self.flight,
        );
        let disc = ydot * ydot - 2.0 * GRAVITY * (self.pelvis_height - y);
        let raw = if disc >= 0.0 {
            (ydot + disc.sqrt()) / GRAVITY
        } else {
            ydot.max(0.0) / GRAVITY
        };
        if raw.is_finite() {
            raw.clamp(lo, hi)
        } else {
            self.flight
        }
    }

    /// Nominal duration of `state`.
    pub fn nominal(&self, state: RunState) -> f64 {
        if state.is_stance() {
            self.stance
        } else {
            self.flight
        }
    }
}

/// What the machine needs from the measured state to time a switch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PelvisMeasure {
    /// Pelvis height above each foot (left, right), m.
    pub height_above_foot: [f64; 2],
    /// Pelvis vertical velocity, m/s.
    pub vz: f64,
}

/// Where the machine is at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunPhase {
    /// The active state.
    pub state: RunState,
    /// When it was entered, s.
    pub entered_at: f64,
    /// When it ends, s.
    pub leaves_at: f64,
    /// True on the tick the state was entered.
    pub switched: bool,
}

impl RunPhase {
    /// Fraction of the state elapsed at `t`, in [0, 1].
    pub fn progress(&self, t: f64) -> f64 {
        ((t - self.entered_at) / (self.leaves_at - self.entered_at)).clamp(0.0, 1.0)
    }
}

/// Why a timing is rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RunFsmError {
    /// A duration, variance or height that is not finite and positive (variances: in [0, 1)).
    #[error("running FSM: {what} = {value} is not valid ({expected})")]
    Bad {
        /// Which parameter.
        what: &'static str,
        /// Its value.
        value: f64,
        /// What is allowed.
        expected: &'static str,
    },
}

/// The variable-timing running FSM.
#[derive(Debug, Clone)]
pub struct RunningFsm {
    timing: RunTiming,
    phase: RunPhase,
    /// Per leg: liftoff time of the current (or last) swing.
    liftoff: [f64; 2],
    /// Touchdown times so far (entering a stance state), s.
    touchdowns: u64,
    last_touchdown: Option<f64>,
    started: bool,
}

impl RunningFsm {
    /// A machine that enters `start` at `t0` with that state's nominal duration. The swing leg
    /// of the start state is taken as lifted off at `t0`, or, starting in a flight state, at
    /// the nominal time before.
    pub fn new(timing: RunTiming, start: RunState, t0: f64) -> Result<Self, RunFsmError> {
        let pos = |what, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(RunFsmError::Bad {
                    what,
                    value,
                    expected: "finite, > 0",
                })
            }
        };
        let var = |what, value: f64| {
            if (0.0..1.0).contains(&value) {
                Ok(())
            } else {
                Err(RunFsmError::Bad {
                    what,
                    value,
                    expected: "in [0, 1)",
                })
            }
        };
        pos("stance_duration", timing.stance)?;
        pos("flight_duration", timing.flight)?;
        pos("pelvis_height", timing.pelvis_height)?;
        var("stance_duration_variance", timing.stance_variance)?;
        var("flight_duration_variance", timing.flight_variance)?;
        // Each leg lifted off at the nominal time before t0 its swing began.
        let mut liftoff = [t0; 2];
        for (leg, lift) in liftoff.iter_mut().enumerate() {
            let mut s = start;
            let mut back = 0.0;
            // Walk back to the entry of the flight state that starts this leg's swing.
            loop {
                if !s.is_stance() && s.leg() == leg {
                    break;
                }
                s = prev(s);
                back += timing.nominal(s);
                if back > 4.0 * (timing.stance + timing.flight) {
                    break;
                }
            }
            *lift = if start == s { t0 } else { t0 - back };
        }
        Ok(Self {
            timing,
            phase: RunPhase {
                state: start,
                entered_at: t0,
                leaves_at: t0 + timing.nominal(start),
                switched: true,
            },
            liftoff,
            touchdowns: 0,
            last_touchdown: None,
            started: false,
        })
    }

    /// Sets the duration of the start state (e.g. a longer first flight when starting in the
    /// air); `d` must be finite and positive.
    pub fn set_first_duration(&mut self, d: f64) -> Result<(), RunFsmError> {
        if !(d.is_finite() && d > 0.0) {
            return Err(RunFsmError::Bad {
                what: "start_duration",
                value: d,
                expected: "finite, > 0",
            });
        }
        self.phase.leaves_at = self.phase.entered_at + d;
        Ok(())
    }

    /// The timing parameters.
    pub fn timing(&self) -> &RunTiming {
        &self.timing
    }

    /// The current phase.
    pub fn phase(&self) -> RunPhase {
        self.phase
    }

    /// Number of touchdowns (stance entries) so far.
    pub fn touchdowns(&self) -> u64 {
        self.touchdowns
    }

    /// Advances to time `t`; on a switch the entered state's duration is computed from `m`
    /// (stance: (4.18) with the height above the new stance foot; flight: derived (4.19) with
    /// the height above the foot lifting off). At most one switch per call.
    pub fn advance(&mut self, t: f64, m: &PelvisMeasure) -> RunPhase {
        self.phase.switched = !self.started;
        self.started = true;
        if t >= self.phase.leaves_at {
            let at = self.phase.leaves_at;
            let next = self.phase.state.next();
            let d = if next.is_stance() {
                self.touchdowns += 1;
                self.last_touchdown = Some(at);
                self.timing.stance_duration(m.height_above_foot[next.leg()])
            } else {
                self.liftoff[next.leg()] = at;
                self.timing
                    .flight_duration(m.height_above_foot[next.leg()], m.vz)
            };
            self.phase = RunPhase {
                state: next,
                entered_at: at,
                leaves_at: at + d,
                switched: true,
            };
        }
        self.phase
    }

    /// The last touchdown time at or before now (`None` before the first).
    pub fn previous_touchdown(&self) -> Option<f64> {
        self.last_touchdown
    }

    /// The next touchdown time: the end of the current flight, or the end of the current stance
    /// plus the nominal flight duration.
    pub fn next_touchdown(&self) -> f64 {
        if self.phase.state.is_stance() {
            self.phase.leaves_at + self.timing.flight
        } else {
            self.phase.leaves_at
        }
    }

    /// The touchdown nearest to `t` (previous or next), for the projection window.
    pub fn nearest_touchdown(&self, t: f64) -> f64 {
        let next = self.next_touchdown();
        match self.last_touchdown {
            Some(p) if (t - p).abs() <= (next - t).abs() => p,
            _ => next,
        }
    }

    /// The leg whose touchdown is [`Self::next_touchdown`] (0 left, 1 right).
    pub fn next_touchdown_leg(&self) -> usize {
        // In LS / LF the right foot lands next; in RS / RF the left one.
        1 - self.phase.state.leg()
    }

    /// Whether `leg` (0 left, 1 right) is swinging (not the stance leg of a stance state).
    pub fn is_swinging(&self, leg: usize) -> bool {
        !(self.phase.state.is_stance() && self.phase.state.leg() == leg)
    }

    /// The swing interval of `leg`: its liftoff time and predicted touchdown (the current
    /// state's end plus the nominal durations of the states before the leg lands). For the stance
    /// leg, the interval of its last swing ending now.
    pub fn swing_interval(&self, leg: usize) -> (f64, f64) {
        let mut s = self.phase.state;
        let mut end = self.phase.leaves_at;
        if s.is_stance() && s.leg() == leg {
            return (self.liftoff[leg], self.phase.entered_at);
        }
        // Walk forward to the stance state of `leg`.
        loop {
            s = s.next();
            if s.is_stance() && s.leg() == leg {
                break;
            }
            end += self.timing.nominal(s);
        }
        (self.liftoff[leg], end)
    }
}

fn prev(s: RunState) -> RunState {
    match s {
        RunState::LeftStance => RunState::RightFlight,
        RunState::LeftFlight => RunState::LeftStance,
        RunState::RightStance => RunState::LeftFlight,
        RunState::RightFlight => RunState::RightStance,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timing() -> RunTiming {
        RunTiming {
            stance: 0.30,
            flight: 0.09,
            stance_variance: 0.2,
            flight_variance: 0.1,
            pelvis_height: 0.85,
        }
    }

    fn at_rest(h: f64) -> PelvisMeasure {
        PelvisMeasure {
            height_above_foot: [h, h],
            vz: 0.0,
        }
    }

    #[test]
    fn stance_duration_scales_with_leg_length_and_clips() {
        let t = timing();
        assert!((t.stance_duration(0.85) - 0.30).abs() < 1e-12);
        // 0.85 / 0.80 * 0.3 = 0.31875, inside the band.
        assert!((t.stance_duration(0.80) - 0.31875).abs() < 1e-12);
        // A longer leg shortens stance.
        assert!(t.stance_duration(0.90) < 0.30);
        assert!((t.stance_duration(0.5) - 0.36).abs() < 1e-12);
        assert!((t.stance_duration(2.0) - 0.24).abs() < 1e-12);
        assert!((t.stance_duration(f64::NAN) - 0.36).abs() < 1e-12);
    }

    #[test]
    fn flight_duration_is_the_ballistic_time_to_touchdown() {
        let mut t = timing();
        t.flight_variance = 0.9; // wide band to check the formula itself
        for &(y, ydot) in &[(0.85, 0.44), (0.87, 0.3), (0.9, -0.1), (0.83, 0.7)] {
            let tf = t.flight_duration(y, ydot);
            // The pelvis is back at height l at tf and falling.
            let h = y + ydot * tf - 0.5 * GRAVITY * tf * tf;
            assert!((h - 0.85).abs() < 1e-9, "y {y} ydot {ydot}: h {h}");
            assert!(ydot - GRAVITY * tf < 0.0);
        }
        // Symmetric hop: 0.44 m/s up from l is 2 * 0.44 / g in the air.
        let tf = t.flight_duration(0.85, 0.44);
        assert!((tf - 2.0 * 0.44 / GRAVITY).abs() < 1e-12);
        // Clipping to (1 ± σ_f) T_f.
        let t = timing();
        assert!((t.flight_duration(0.85, 2.0) - 0.099).abs() < 1e-12);
        assert!((t.flight_duration(0.85, 0.0) - 0.081).abs() < 1e-12);
        // Never reaches l: apex time, clipped.
        assert!((t.flight_duration(0.5, 0.1) - 0.081).abs() < 1e-12);
    }

    #[test]
    fn cycles_through_the_four_states_with_recomputed_durations() {
        let mut f = RunningFsm::new(timing(), RunState::LeftStance, 0.0).unwrap();
        let p = f.advance(0.0, &at_rest(0.85));
        assert_eq!(p.state, RunState::LeftStance);
        assert!(p.switched);
        assert!((p.leaves_at - 0.30).abs() < 1e-12);
        // Liftoff at 0.30 with 0.44 m/s up from l: flight = 2 * 0.44 / g (0.0897 s).
        let m = PelvisMeasure {
            height_above_foot: [0.85, 0.6],
            vz: 0.44,
        };
        let p = f.advance(0.30, &m);
        assert_eq!(p.state, RunState::LeftFlight);
        assert!(p.switched);
        assert!((p.entered_at - 0.30).abs() < 1e-12);
        let tf = 2.0 * 0.44 / GRAVITY;
        assert!((p.leaves_at - (0.30 + tf)).abs() < 1e-12);
        assert!(!f.advance(0.35, &m).switched);
        // Touchdown on the right foot with a compressed leg (0.80 m): longer stance.
        let m = PelvisMeasure {
            height_above_foot: [0.6, 0.80],
            vz: -0.4,
        };
        let p = f.advance(0.30 + tf + 1e-4, &m);
        assert_eq!(p.state, RunState::RightStance);
        assert_eq!(f.touchdowns(), 1);
        assert_eq!(f.previous_touchdown(), Some(0.30 + tf));
        assert!((p.leaves_at - p.entered_at - 0.31875).abs() < 1e-12);
        let p = f.advance(p.leaves_at, &at_rest(0.85));
        assert_eq!(p.state, RunState::RightFlight);
        let p = f.advance(p.leaves_at, &at_rest(0.85));
        assert_eq!(p.state, RunState::LeftStance);
        assert_eq!(f.touchdowns(), 2);
    }

    #[test]
    fn touchdown_times_and_swing_intervals() {
        let t = timing();
        let mut f = RunningFsm::new(t, RunState::LeftStance, 0.0).unwrap();
        f.advance(0.0, &at_rest(0.85));
        // In LS the right foot lands next, after this stance and the nominal flight.
        assert_eq!(f.next_touchdown_leg(), 1);
        assert!((f.next_touchdown() - 0.39).abs() < 1e-12);
        assert_eq!(f.previous_touchdown(), None);
        assert!((f.nearest_touchdown(0.01) - 0.39).abs() < 1e-12);
        assert!(f.is_swinging(1) && !f.is_swinging(0));
        // The right foot swings from its liftoff (the nominal RF before t0) to 0.39.
        let (a, b) = f.swing_interval(1);
        assert!((a + 0.09).abs() < 1e-12, "{a}");
        assert!((b - 0.39).abs() < 1e-12);
        // The left foot's next swing: it lifts off at 0.3, lands after LF, RS, RF.
        let (_, b) = f.swing_interval(0);
        assert!((b - 0.0).abs() < 1e-12);
        f.advance(0.30, &at_rest(0.85)); // LF (flight clipped to 0.081)
        let (a, b) = f.swing_interval(0);
        assert!((a - 0.30).abs() < 1e-12);
        assert!((b - (0.381 + 0.30 + 0.09)).abs() < 1e-12, "{b}");
        assert!((f.next_touchdown() - 0.381).abs() < 1e-12);
        f.advance(0.381, &at_rest(0.85)); // RS
        assert_eq!(f.previous_touchdown(), Some(0.381));
        assert_eq!(f.next_touchdown_leg(), 0);
        // Nearest touchdown switches from the previous to the next one half-way.
        assert!((f.nearest_touchdown(0.40) - 0.381).abs() < 1e-12);
        assert!((f.nearest_touchdown(0.67) - (0.681 + 0.09)).abs() < 1e-12);
    }

    #[test]
    fn bad_timing_is_rejected() {
        let mut t = timing();
        t.flight = 0.0;
        assert!(RunningFsm::new(t, RunState::LeftStance, 0.0).is_err());
        let mut t = timing();
        t.stance_variance = 1.0;
        assert!(RunningFsm::new(t, RunState::LeftStance, 0.0).is_err());
        let mut f = RunningFsm::new(timing(), RunState::RightFlight, 0.0).unwrap();
        assert!(f.set_first_duration(-1.0).is_err());
        f.set_first_duration(0.15).unwrap();
        assert!((f.next_touchdown() - 0.15).abs() < 1e-12);
        assert_eq!(
            f.advance(0.149, &at_rest(0.85)).state,
            RunState::RightFlight
        );
        assert_eq!(f.advance(0.15, &at_rest(0.85)).state, RunState::LeftStance);
    }

    #[test]
    fn names_round_trip() {
        for s in RunState::ALL {
            assert_eq!(RunState::from_name(s.name()), Some(s));
            assert_eq!(s.next().next().next().next(), s);
        }
        assert_eq!(RunState::from_name("x"), None);
    }
}
