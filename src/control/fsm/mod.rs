//! Time-based finite state machine (Diss. 3.3.3, 4.4, 4.5.1): a sequence of named states with
//! fixed durations or absolute switch times, optionally repeating, that tells the controller
//! which state is active, how long it has been active, the nominal switch and impact times
//! around now (for the impact-invariant blending of Diss. (4.11)-(4.12)) and the clock at which
//! the reference generators are sampled.
//!
//! Built from data ([`FsmSpec`], serde): the Cassie jump is `crouch, flight, land` with the
//! reference's mode boundaries as switch times and an impact on entering `land`; the five-link
//! walk is `left_stance, right_stance, left_stance` repeated from the first state, with impacts
//! on entering the second and third.
//!
//! Timing: the sequence starts at `start_time`. Entry `i` is active on
//! `[start_i, end_i)` (a switch time belongs to the state being entered). Entries before
//! `repeat_from` run once; entries from `repeat_from` on repeat with period
//! `P = end_last - start_repeat_from`. Without repeat the last state never ends. Before
//! `start_time` the machine reports its first state with zero time in state.
//!
//! [`Fsm::phase_at`] is a pure function of time; [`Fsm::advance`] is the per-tick entry point
//! that keeps the current phase and takes the tick's [`Event`]s, so event-based transitions
//! (early or late touchdown, Diss. 4.6) can be added without changing callers. Nothing
//! allocates after construction.
//!
//! [`running`]: the running gait's machine {LS, LF, RS, RF} with stance and flight durations
//! recomputed at every switch (Diss. 4.6.2-4.6.3).

use serde::{Deserialize, Serialize};

pub mod running;

#[cfg(test)]
mod tests;

/// One state of the sequence as given in data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateSpec {
    /// State name; the same name may appear several times in the sequence.
    pub name: String,
    /// Duration (s). Give `duration` or `end`; the last state of a non-repeating sequence may
    /// have neither (it lasts forever).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration: Option<f64>,
    /// Absolute time (s) at which the state ends, on the first pass through the sequence.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub end: Option<f64>,
    /// True when entering this state is a nominal impact (exposed by [`Fsm::next_impact`]).
    #[serde(default)]
    pub impact_on_entry: bool,
}

/// A state machine as given in data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FsmSpec {
    /// Time (s) at which the first state starts.
    #[serde(default)]
    pub start_time: f64,
    /// The sequence of states.
    pub states: Vec<StateSpec>,
    /// Index of the first entry of the repeating part; `None`: run the sequence once.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repeat_from: Option<usize>,
}

impl FsmSpec {
    /// A sequence from `(name, duration)` pairs with no impacts, starting at 0.
    pub fn from_durations(states: &[(&str, f64)], repeat_from: Option<usize>) -> Self {
        Self {
            start_time: 0.0,
            states: states
                .iter()
                .map(|&(name, d)| StateSpec {
                    name: name.to_string(),
                    duration: Some(d),
                    end: None,
                    impact_on_entry: false,
                })
                .collect(),
            repeat_from,
        }
    }

    /// A sequence `names` starting at `start_time` that switches at the absolute
    /// `switch_times` (one fewer than names); the last state ends at `end` if given.
    pub fn from_switch_times(
        names: &[&str],
        start_time: f64,
        switch_times: &[f64],
        end: Option<f64>,
        repeat_from: Option<usize>,
    ) -> Self {
        let ends = switch_times.iter().copied().map(Some).chain([end]);
        Self {
            start_time,
            states: names
                .iter()
                .zip(ends)
                .map(|(name, end)| StateSpec {
                    name: name.to_string(),
                    duration: None,
                    end,
                    impact_on_entry: false,
                })
                .collect(),
            repeat_from,
        }
    }
}

/// Why an [`FsmSpec`] is rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FsmError {
    /// No states.
    #[error("the state machine has no states")]
    Empty,
    /// A start time or duration that is not finite (or not positive).
    #[error("state {index} (`{name}`): {what} {value} is not a finite positive time")]
    BadTime {
        /// Entry index.
        index: usize,
        /// State name.
        name: String,
        /// Which field.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// Both `duration` and `end`.
    #[error("state {index} (`{name}`): give `duration` or `end`, not both")]
    DurationAndEnd {
        /// Entry index.
        index: usize,
        /// State name.
        name: String,
    },
    /// Neither `duration` nor `end` where one is required.
    #[error("state {index} (`{name}`): needs a `duration` or an `end`")]
    MissingDuration {
        /// Entry index.
        index: usize,
        /// State name.
        name: String,
    },
    /// `end` not after the state's start.
    #[error("state {index} (`{name}`): end {end} is not after its start {start}")]
    NotIncreasing {
        /// Entry index.
        index: usize,
        /// State name.
        name: String,
        /// The state's start.
        start: f64,
        /// The given end.
        end: f64,
    },
    /// `repeat_from` outside the sequence.
    #[error("repeat_from {index} is outside the {len} states")]
    RepeatOutOfRange {
        /// The given index.
        index: usize,
        /// Number of states.
        len: usize,
    },
}

/// Index of a distinct state name ([`Fsm::state_names`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct StateId(pub usize);

/// Inputs that event-based transitions will act on. The time-based machine has none yet;
/// callers pass `&[]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Event {}

/// Where the machine is at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phase {
    /// The active state.
    pub state: StateId,
    /// Index of the active entry of the sequence.
    pub entry: usize,
    /// Repetition count of the repeating part (0 on the first pass and before it).
    pub cycle: u64,
    /// Time since the state was entered (s).
    pub time_in_state: f64,
    /// Time at which the state was entered (s): the previous switch, or the start time.
    pub entered_at: f64,
    /// Nominal time of the next switch (s); infinite for the last state of a non-repeating
    /// sequence.
    pub leaves_at: f64,
    /// The clock for the reference generators (s): time since the start minus the completed
    /// periods, so that a periodic reference stored for one period is sampled at `clock`.
    pub clock: f64,
}

#[derive(Debug, Clone, Copy)]
struct Entry {
    state: usize,
    /// Absolute start and end on the first pass.
    start: f64,
    end: f64,
    impact_on_entry: bool,
}

/// A time-based finite state machine.
#[derive(Debug, Clone)]
pub struct Fsm {
    names: Vec<String>,
    entries: Vec<Entry>,
    start_time: f64,
    repeat_from: Option<usize>,
    period: f64,
    current: Option<Phase>,
}

impl Fsm {
    /// Checks `spec` and builds the machine.
    pub fn new(spec: &FsmSpec) -> Result<Self, FsmError> {
        if spec.states.is_empty() {
            return Err(FsmError::Empty);
        }
        let n = spec.states.len();
        if let Some(r) = spec.repeat_from {
            if r >= n {
                return Err(FsmError::RepeatOutOfRange { index: r, len: n });
            }
        }
        if !spec.start_time.is_finite() {
            return Err(FsmError::BadTime {
                index: 0,
                name: spec.states[0].name.clone(),
                what: "start_time",
                value: spec.start_time,
            });
        }
        let mut names: Vec<String> = Vec::new();
        let mut entries = Vec::with_capacity(n);
        let mut start = spec.start_time;
        for (index, s) in spec.states.iter().enumerate() {
            let name = s.name.clone();
            let last_forever = index == n - 1 && spec.repeat_from.is_none();
            let end = match (s.duration, s.end) {
                (Some(_), Some(_)) => return Err(FsmError::DurationAndEnd { index, name }),
                (Some(d), None) => {
                    if !(d.is_finite() && d > 0.0) {
                        return Err(FsmError::BadTime {
                            index,
                            name,
                            what: "duration",
                            value: d,
                        });
                    }
                    start + d
                }
                (None, Some(e)) => {
                    if !(e.is_finite() && e > start) {
                        return Err(FsmError::NotIncreasing {
                            index,
                            name,
                            start,
                            end: e,
                        });
                    }
                    e
                }
                (None, None) if last_forever => f64::INFINITY,
                (None, None) => return Err(FsmError::MissingDuration { index, name }),
            };
            let state = match names.iter().position(|x| *x == s.name) {
                Some(i) => i,
                None => {
                    names.push(s.name.clone());
                    names.len() - 1
                }
            };
            entries.push(Entry {
                state,
                start,
                end,
                impact_on_entry: s.impact_on_entry,
            });
            start = end;
        }
        // The last state of a non-repeating sequence never ends, even if given a duration.
        if spec.repeat_from.is_none() {
            entries[n - 1].end = f64::INFINITY;
        }
        let period = match spec.repeat_from {
            Some(r) => entries[n - 1].end - entries[r].start,
            None => f64::INFINITY,
        };
        Ok(Self {
            names,
            entries,
            start_time: spec.start_time,
            repeat_from: spec.repeat_from,
            period,
            current: None,
        })
    }

    /// The distinct state names ([`StateId`] indexes them).
    pub fn state_names(&self) -> &[String] {
        &self.names
    }

    /// The id of the state called `name`.
    pub fn state_id(&self, name: &str) -> Option<StateId> {
        self.names.iter().position(|n| n == name).map(StateId)
    }

    /// The name of a state.
    pub fn name(&self, id: StateId) -> &str {
        &self.names[id.0]
    }

    /// Number of entries in the sequence.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Always false (a machine has at least one state).
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The start time (s).
    pub fn start_time(&self) -> f64 {
        self.start_time
    }

    /// The period of the repeating part (s), if any.
    pub fn period(&self) -> Option<f64> {
        self.repeat_from.map(|_| self.period)
    }

    /// Absolute start and end of entry `i` in cycle `c`.
    fn bounds(&self, i: usize, c: u64) -> (f64, f64) {
        let e = &self.entries[i];
        match self.repeat_from {
            Some(r) if i >= r => {
                let dt = c as f64 * self.period;
                (e.start + dt, e.end + dt)
            }
            _ => (e.start, e.end),
        }
    }

    /// The entry after (i, c), if any.
    fn next_entry(&self, i: usize, c: u64) -> Option<(usize, u64)> {
        if i + 1 < self.entries.len() {
            Some((i + 1, c))
        } else {
            self.repeat_from.map(|r| (r, c + 1))
        }
    }

    /// The entry before (i, c), if any.
    fn previous_entry(&self, i: usize, c: u64) -> Option<(usize, u64)> {
        match self.repeat_from {
            Some(r) if i == r && c > 0 => Some((self.entries.len() - 1, c - 1)),
            _ if i > 0 => Some((i - 1, c)),
            _ => None,
        }
    }

    /// The entry and cycle active at `t` (`t` clamped to the start time).
    fn locate(&self, t: f64) -> (usize, u64) {
        let t = t.max(self.start_time);
        let find = |range: std::ops::Range<usize>, tc: f64| {
            let slice = &self.entries[range.clone()];
            let k = slice.partition_point(|e| e.start <= tc);
            range.start + k.saturating_sub(1)
        };
        match self.repeat_from {
            Some(r) if t >= self.entries[r].start => {
                let t_r = self.entries[r].start;
                let c = ((t - t_r) / self.period).floor().max(0.0);
                let tc = t - c * self.period;
                let mut i = find(r..self.entries.len(), tc);
                let mut c = c as u64;
                // Rounding at the cycle boundary: make sure t lies in [start, end).
                let (s, e) = self.bounds(i, c);
                if t >= e {
                    (i, c) = self.next_entry(i, c).unwrap_or((i, c));
                } else if t < s {
                    (i, c) = self.previous_entry(i, c).unwrap_or((i, c));
                }
                (i, c)
            }
            _ => (find(0..self.entries.len(), t), 0),
        }
    }

    fn phase_of(&self, i: usize, c: u64, t: f64) -> Phase {
        let (s, e) = self.bounds(i, c);
        let t = t.max(self.start_time);
        let completed = match self.repeat_from {
            Some(_) => c as f64 * self.period,
            None => 0.0,
        };
        Phase {
            state: StateId(self.entries[i].state),
            entry: i,
            cycle: c,
            time_in_state: t - s,
            entered_at: s,
            leaves_at: e,
            clock: t - self.start_time - completed,
        }
    }

    /// The phase at `t` (pure; any order of times).
    pub fn phase_at(&self, t: f64) -> Phase {
        let (i, c) = self.locate(t);
        self.phase_of(i, c, t)
    }

    /// The per-tick update: the phase at `t` given this tick's events. Time-based transitions
    /// only, for now; `events` are accepted for the event-based transitions to come. Cheap when
    /// `t` stays in the current state.
    pub fn advance(&mut self, t: f64, events: &[Event]) -> Phase {
        if let Some(e) = events.first() {
            match *e {}
        }
        let phase = match self.current {
            Some(p) if t >= p.entered_at && t < p.leaves_at && t >= self.start_time => {
                self.phase_of(p.entry, p.cycle, t)
            }
            _ => self.phase_at(t),
        };
        self.current = Some(phase);
        phase
    }

    /// The phase of the last [`Self::advance`].
    pub fn current(&self) -> Option<Phase> {
        self.current
    }

    /// The clock for the reference generators at `t` (see [`Phase::clock`]).
    pub fn clock(&self, t: f64) -> f64 {
        self.phase_at(t).clock
    }

    /// The first nominal switch strictly after `t`.
    pub fn next_switch(&self, t: f64) -> Option<f64> {
        let e = self.phase_at(t).leaves_at;
        e.is_finite().then_some(e)
    }

    /// The last nominal switch at or before `t` (the start time is not a switch).
    pub fn previous_switch(&self, t: f64) -> Option<f64> {
        let (i, c) = self.locate(t);
        self.previous_entry(i, c).map(|_| self.bounds(i, c).0)
    }

    /// The first nominal impact (entry of a state with `impact_on_entry`) strictly after `t`.
    pub fn next_impact(&self, t: f64) -> Option<f64> {
        let (mut i, mut c) = self.locate(t);
        // One pass over the sequence plus one period reaches every impact that exists.
        for _ in 0..=2 * self.entries.len() {
            (i, c) = self.next_entry(i, c)?;
            if self.entries[i].impact_on_entry {
                return Some(self.bounds(i, c).0);
            }
        }
        None
    }

    /// The last nominal impact at or before `t`.
    pub fn previous_impact(&self, t: f64) -> Option<f64> {
        let (mut i, mut c) = self.locate(t);
        for _ in 0..=2 * self.entries.len() {
            let prev = self.previous_entry(i, c);
            if prev.is_some() && self.entries[i].impact_on_entry {
                return Some(self.bounds(i, c).0);
            }
            (i, c) = prev?;
        }
        None
    }

    /// The nominal impact nearest to `t` (either side), the centre of the blending window.
    pub fn nearest_impact(&self, t: f64) -> Option<f64> {
        match (self.previous_impact(t), self.next_impact(t)) {
            (Some(p), Some(n)) => Some(if t - p <= n - t { p } else { n }),
            (p, n) => p.or(n),
        }
    }
}
