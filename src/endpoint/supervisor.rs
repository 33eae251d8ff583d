//! The safety supervisor between the controller and the robot (issue #7; ecosystem.md §3.2 and
//! §3.3 item 4; dairlib's `InputSupervisor`, DAIRLab/dairlib:examples/Cassie/systems/
//! input_supervisor.h; Diss. 5.6 on configurable, logged limits).
//!
//! Every control tick the controller's command passes through [`Supervisor::filter`]:
//! - **torque clamp** to each actuator's `[u_min, u_max]` (clamped ticks are counted);
//! - **joint-velocity trip**: an actuated joint's |q̇| above `max_joint_velocity` (dairlib:
//!   20 rad/s) or its own rated limit (the robot file's `velocity_limit`: the Panda's 2.175 /
//!   2.61 rad/s) for `velocity_trip_ticks` (dairlib: 10) consecutive ticks → safe mode;
//! - **stale state**: the newest state older than `state_timeout` (e.g. 20 ms) → safe mode;
//!   likewise a tracked object's state older than its timeout ([`Supervisor::object_lost`]);
//! - a **non-finite command** from the controller → safe mode;
//! - an **e-stop** ([`Supervisor::estop`], from the e-stop channel) → safe mode.
//!
//! State messages that are malformed (wrong fingerprint, wrong lengths or names, NaN/inf) are
//! never applied: the receiver reports them with [`Supervisor::reject`], which counts them by
//! [`Rejection`] kind.
//!
//! Safe mode latches: the output is damping only, `u = −d q̇` on each actuated joint (clamped),
//! or zero (per robot TOML); with a stale state the output is zero, since damping on an old
//! velocity is not damping. It is left only by [`Supervisor::clear`] (an explicit command on the
//! control channel) or a restart. Every transition is an [`Event`] for the log.

/// What to send in safe mode.
#[derive(Debug, Clone, PartialEq)]
pub enum SafeAction {
    /// `u_i = −d_i q̇_i` (N m s/rad per actuator).
    Damping(Vec<f64>),
    /// Zero torque.
    Zero,
}

/// Limits and timeouts of the supervisor.
#[derive(Debug, Clone, PartialEq)]
pub struct SupervisorConfig {
    /// Lowest torque per actuator (N m).
    pub u_min: Vec<f64>,
    /// Highest torque per actuator (N m).
    pub u_max: Vec<f64>,
    /// Joint-velocity limit (rad/s).
    pub max_joint_velocity: f64,
    /// Per actuator, a lower limit of its own (the joint's rated velocity, e.g. the Panda's
    /// 2.175 rad/s); empty, or `None` entries: `max_joint_velocity` alone.
    pub joint_velocity_limits: Vec<Option<f64>>,
    /// Consecutive ticks over the limit that trip safe mode.
    pub velocity_trip_ticks: u32,
    /// Largest age of the state a command may be computed from (s).
    pub state_timeout: f64,
    /// What safe mode sends.
    pub safe: SafeAction,
}

/// Why safe mode was entered.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// Joint `actuator` exceeded the velocity limit for the configured number of ticks.
    Velocity {
        /// Actuator index.
        actuator: usize,
        /// Its velocity (rad/s).
        velocity: f64,
    },
    /// The newest state was too old (s), or there was none.
    StaleState {
        /// Its age (s); infinite if no state was ever received.
        age: f64,
    },
    /// A tracked object's newest state was too old (s).
    StaleObject {
        /// The object (`lcmt_object_state.object_name`).
        object: String,
        /// Its age (s).
        age: f64,
    },
    /// The controller's command was not finite.
    NonFiniteCommand {
        /// Actuator index.
        actuator: usize,
    },
    /// An e-stop.
    EStop {
        /// Its reason.
        reason: String,
    },
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fault::Velocity { actuator, velocity } => write!(
                f,
                "joint velocity trip: actuator {actuator} at {velocity:.2} rad/s"
            ),
            Fault::StaleState { age } if age.is_infinite() => write!(f, "no state received"),
            Fault::StaleState { age } => write!(f, "stale state: {:.1} ms old", age * 1e3),
            Fault::StaleObject { object, age } => {
                write!(
                    f,
                    "stale state of object `{object}`: {:.0} ms old",
                    age * 1e3
                )
            }
            Fault::NonFiniteCommand { actuator } => {
                write!(f, "non-finite command for actuator {actuator}")
            }
            Fault::EStop { reason } => write!(f, "e-stop: {reason}"),
        }
    }
}

/// Why a state message was not applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// Not the state type's fingerprint.
    Fingerprint,
    /// A count, string or total length is wrong.
    Length,
    /// Names differ from the agreed ones.
    Names,
    /// A NaN or infinite value.
    NonFinite,
    /// An object's orientation that is not a unit quaternion.
    Quaternion,
}

/// Counts of rejected state messages.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Rejections {
    /// Wrong fingerprint.
    pub fingerprint: u64,
    /// Wrong lengths.
    pub length: u64,
    /// Wrong names.
    pub names: u64,
    /// NaN / inf.
    pub non_finite: u64,
    /// Object orientations that are no unit quaternion.
    pub quaternion: u64,
}

impl Rejections {
    /// All of them.
    pub fn total(&self) -> u64 {
        self.fingerprint + self.length + self.names + self.non_finite + self.quaternion
    }
}

/// A supervisor transition, for the log.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// Safe mode entered at time `t` (s).
    Tripped {
        /// Time (s).
        t: f64,
        /// Why.
        fault: Fault,
    },
    /// Safe mode cleared by command at time `t`.
    Cleared {
        /// Time (s).
        t: f64,
    },
    /// A clear command came while not in safe mode, or an e-stop while already in it.
    Ignored {
        /// Time (s).
        t: f64,
        /// What.
        what: String,
    },
}

/// A bad supervisor configuration.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("supervisor config: {0}")]
pub struct ConfigError(String);

/// The supervisor's state.
#[derive(Debug)]
pub struct Supervisor {
    cfg: SupervisorConfig,
    safe: Option<Fault>,
    over: u32,
    /// Ticks in which at least one torque was clamped.
    pub clamped_ticks: u64,
    /// Ticks filtered.
    pub ticks: u64,
    /// Ticks spent in safe mode.
    pub safe_ticks: u64,
    /// Rejected state messages.
    pub rejected: Rejections,
    events: Vec<Event>,
}

impl Supervisor {
    /// A supervisor in normal mode.
    pub fn new(cfg: SupervisorConfig) -> Result<Self, ConfigError> {
        let n = cfg.u_max.len();
        if cfg.u_min.len() != n {
            return Err(ConfigError(format!(
                "{} lower and {n} upper torque limits",
                cfg.u_min.len()
            )));
        }
        if let SafeAction::Damping(d) = &cfg.safe {
            if d.len() != n || d.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(ConfigError(format!(
                    "damping needs {n} finite values >= 0, got {d:?}"
                )));
            }
        }
        if cfg
            .u_min
            .iter()
            .zip(&cfg.u_max)
            .any(|(a, b)| a.partial_cmp(b) != Some(std::cmp::Ordering::Less) && a != b)
        {
            return Err(ConfigError("u_min > u_max".into()));
        }
        if !(cfg.max_joint_velocity > 0.0 && cfg.state_timeout > 0.0) {
            return Err(ConfigError(
                "max_joint_velocity and state_timeout must be > 0".into(),
            ));
        }
        if cfg
            .joint_velocity_limits
            .iter()
            .flatten()
            .any(|v| v.is_nan() || *v <= 0.0)
        {
            return Err(ConfigError("joint velocity limits must be > 0".into()));
        }
        Ok(Self {
            cfg,
            safe: None,
            over: 0,
            clamped_ticks: 0,
            ticks: 0,
            safe_ticks: 0,
            rejected: Rejections::default(),
            events: Vec::new(),
        })
    }

    /// The velocity limit of actuator `i` (rad/s).
    pub fn velocity_limit(&self, i: usize) -> f64 {
        let own = self.cfg.joint_velocity_limits.get(i).copied().flatten();
        own.map_or(self.cfg.max_joint_velocity, |v| {
            v.min(self.cfg.max_joint_velocity)
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SupervisorConfig {
        &self.cfg
    }

    /// The fault that latched safe mode, if in it.
    pub fn safe_mode(&self) -> Option<&Fault> {
        self.safe.as_ref()
    }

    /// Counts a rejected state message.
    pub fn reject(&mut self, why: Rejection) {
        let r = &mut self.rejected;
        match why {
            Rejection::Fingerprint => r.fingerprint += 1,
            Rejection::Length => r.length += 1,
            Rejection::Names => r.names += 1,
            Rejection::NonFinite => r.non_finite += 1,
            Rejection::Quaternion => r.quaternion += 1,
        }
    }

    fn trip(&mut self, t: f64, fault: Fault) {
        if self.safe.is_none() {
            self.events.push(Event::Tripped {
                t,
                fault: fault.clone(),
            });
            self.safe = Some(fault);
        }
    }

    /// An e-stop at time `t`: enters safe mode (latched).
    pub fn estop(&mut self, t: f64, reason: &str) {
        if self.safe.is_some() {
            self.events.push(Event::Ignored {
                t,
                what: format!("e-stop while in safe mode: {reason}"),
            });
        }
        self.trip(
            t,
            Fault::EStop {
                reason: reason.to_string(),
            },
        );
    }

    /// A tracked object's state `age` s old at time `t`, older than the controller may act on:
    /// enters safe mode (latched).
    pub fn object_lost(&mut self, t: f64, object: &str, age: f64) {
        self.trip(
            t,
            Fault::StaleObject {
                object: object.to_string(),
                age,
            },
        );
    }

    /// An explicit clear command at time `t`: leaves safe mode. Returns whether it was in it.
    pub fn clear(&mut self, t: f64) -> bool {
        self.over = 0;
        if self.safe.take().is_some() {
            self.events.push(Event::Cleared { t });
            true
        } else {
            self.events.push(Event::Ignored {
                t,
                what: "clear while not in safe mode".into(),
            });
            false
        }
    }

    /// Transitions since the last call, oldest first.
    pub fn take_events(&mut self) -> std::vec::Drain<'_, Event> {
        self.events.drain(..)
    }

    /// One tick at time `t`: `state_age` is the age of the newest state (s; `None` if none
    /// came yet), `joint_v` the actuated joints' velocities from it (one per actuator),
    /// `u` the controller's command. Writes the torque to send into `out`.
    pub fn filter(
        &mut self,
        t: f64,
        state_age: Option<f64>,
        joint_v: &[f64],
        u: &[f64],
        out: &mut [f64],
    ) {
        self.ticks += 1;
        let age = state_age.unwrap_or(f64::INFINITY);
        let fresh = age <= self.cfg.state_timeout;
        if !fresh {
            self.trip(t, Fault::StaleState { age });
        }
        if fresh {
            let worst = joint_v
                .iter()
                .enumerate()
                // NaN counts as over the limit.
                .filter(|(i, v)| v.is_nan() || v.abs() > self.velocity_limit(*i))
                .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()));
            match worst {
                Some((actuator, &velocity)) => {
                    self.over += 1;
                    if self.over >= self.cfg.velocity_trip_ticks {
                        self.trip(t, Fault::Velocity { actuator, velocity });
                    }
                }
                None => self.over = 0,
            }
        }
        if let Some(actuator) = u.iter().position(|x| !x.is_finite()) {
            self.trip(t, Fault::NonFiniteCommand { actuator });
        }
        let safe = self.safe.is_some();
        if safe {
            self.safe_ticks += 1;
        }
        let mut clamped = false;
        for (i, o) in out.iter_mut().enumerate() {
            let want = if !safe {
                u.get(i).copied().unwrap_or(0.0)
            } else {
                match &self.cfg.safe {
                    SafeAction::Damping(d) if fresh => {
                        let v = joint_v.get(i).copied().unwrap_or(0.0);
                        if v.is_finite() {
                            -d[i] * v
                        } else {
                            0.0
                        }
                    }
                    _ => 0.0,
                }
            };
            let (lo, hi) = (self.cfg.u_min[i], self.cfg.u_max[i]);
            let c = want.clamp(lo, hi);
            clamped |= c != want;
            *o = c;
        }
        if clamped {
            self.clamped_ticks += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sup(safe: SafeAction) -> Supervisor {
        Supervisor::new(SupervisorConfig {
            u_min: vec![-10.0, -10.0],
            u_max: vec![10.0, 5.0],
            max_joint_velocity: 20.0,
            joint_velocity_limits: vec![None, Some(3.0)],
            velocity_trip_ticks: 10,
            state_timeout: 0.02,
            safe,
        })
        .unwrap()
    }

    #[test]
    fn torques_are_clamped_to_the_limits() {
        let mut s = sup(SafeAction::Zero);
        let mut out = [0.0; 2];
        s.filter(0.0, Some(0.001), &[0.0, 0.0], &[50.0, -3.0], &mut out);
        assert_eq!(out, [10.0, -3.0]);
        s.filter(0.0, Some(0.001), &[0.0, 0.0], &[1.0, 7.0], &mut out);
        assert_eq!(out, [1.0, 5.0]);
        assert_eq!(s.clamped_ticks, 2);
        assert!(s.safe_mode().is_none());
    }

    #[test]
    fn velocity_trips_after_ten_consecutive_ticks_only() {
        let mut s = sup(SafeAction::Damping(vec![2.0, 2.0]));
        let mut out = [0.0; 2];
        for _ in 0..9 {
            s.filter(0.0, Some(0.001), &[25.0, 0.0], &[1.0, 1.0], &mut out);
        }
        s.filter(0.0, Some(0.001), &[1.0, 0.0], &[1.0, 1.0], &mut out); // resets the count
        for _ in 0..9 {
            s.filter(0.0, Some(0.001), &[0.0, -21.0], &[1.0, 1.0], &mut out);
        }
        assert!(s.safe_mode().is_none());
        assert_eq!(out, [1.0, 1.0]);
        s.filter(0.5, Some(0.001), &[0.0, -21.0], &[1.0, 1.0], &mut out);
        assert!(matches!(
            s.safe_mode(),
            Some(Fault::Velocity { actuator: 1, .. })
        ));
        // Damping only, clamped: −2 × −21 = 42 → 5.
        assert_eq!(out, [0.0, 5.0]);
        let ev: Vec<Event> = s.take_events().collect();
        assert!(matches!(ev[..], [Event::Tripped { t, .. }] if t == 0.5));
    }

    #[test]
    fn an_actuators_own_velocity_limit_trips_below_the_global_one() {
        // Actuator 1 is rated 3 rad/s (the global limit is 20): 4 rad/s for ten ticks trips it,
        // and actuator 0 at 4 rad/s does not.
        let mut s = sup(SafeAction::Zero);
        let mut out = [0.0; 2];
        assert_eq!((s.velocity_limit(0), s.velocity_limit(1)), (20.0, 3.0));
        for _ in 0..20 {
            s.filter(0.0, Some(0.001), &[4.0, 2.9], &[1.0, 1.0], &mut out);
        }
        assert!(s.safe_mode().is_none());
        for _ in 0..10 {
            s.filter(0.1, Some(0.001), &[0.0, -4.0], &[1.0, 1.0], &mut out);
        }
        assert!(matches!(
            s.safe_mode(),
            Some(Fault::Velocity { actuator: 1, .. })
        ));
        let bad = SupervisorConfig {
            joint_velocity_limits: vec![Some(0.0)],
            ..s.config().clone()
        };
        assert!(Supervisor::new(bad).is_err());
    }

    #[test]
    fn stale_state_trips_and_sends_zero_then_latches() {
        let mut s = sup(SafeAction::Damping(vec![2.0, 2.0]));
        let mut out = [9.0; 2];
        s.filter(0.0, Some(0.021), &[1.0, 1.0], &[3.0, 3.0], &mut out);
        assert!(matches!(s.safe_mode(), Some(Fault::StaleState { .. })));
        assert_eq!(out, [0.0, 0.0]);
        // Fresh again: still latched, damping only.
        s.filter(0.1, Some(0.001), &[1.0, -1.0], &[3.0, 3.0], &mut out);
        assert_eq!(out, [-2.0, 2.0]);
        assert!(s.safe_mode().is_some());
        // No state at all is stale too.
        let mut s = sup(SafeAction::Zero);
        s.filter(0.0, None, &[0.0, 0.0], &[3.0, 3.0], &mut out);
        assert!(matches!(s.safe_mode(), Some(Fault::StaleState { age }) if age.is_infinite()));
    }

    #[test]
    fn only_an_explicit_clear_leaves_safe_mode() {
        let mut s = sup(SafeAction::Zero);
        let mut out = [0.0; 2];
        s.estop(1.0, "button");
        s.filter(1.0, Some(0.001), &[0.0, 0.0], &[3.0, 3.0], &mut out);
        assert_eq!(out, [0.0, 0.0]);
        for _ in 0..100 {
            s.filter(1.0, Some(0.001), &[0.0, 0.0], &[3.0, 3.0], &mut out);
        }
        assert!(matches!(s.safe_mode(), Some(Fault::EStop { .. })));
        assert!(s.clear(2.0));
        s.filter(2.0, Some(0.001), &[0.0, 0.0], &[3.0, 3.0], &mut out);
        assert_eq!(out, [3.0, 3.0]);
        assert!(!s.clear(2.1));
        let ev: Vec<Event> = s.take_events().collect();
        assert_eq!(ev.len(), 3);
        assert!(matches!(ev[1], Event::Cleared { t } if t == 2.0));
    }

    #[test]
    fn non_finite_commands_trip_and_are_never_sent() {
        let mut s = sup(SafeAction::Zero);
        let mut out = [0.0; 2];
        s.filter(0.0, Some(0.001), &[0.0, 0.0], &[f64::NAN, 1.0], &mut out);
        assert!(matches!(
            s.safe_mode(),
            Some(Fault::NonFiniteCommand { actuator: 0 })
        ));
        assert!(out.iter().all(|x| *x == 0.0));
    }

    #[test]
    fn rejections_are_counted_by_kind() {
        let mut s = sup(SafeAction::Zero);
        s.reject(Rejection::Fingerprint);
        s.reject(Rejection::NonFinite);
        s.reject(Rejection::NonFinite);
        assert_eq!(s.rejected.non_finite, 2);
        assert_eq!(s.rejected.total(), 3);
        assert!(s.safe_mode().is_none());
    }

    #[test]
    fn bad_configs_are_refused() {
        let mut c = sup(SafeAction::Zero).cfg;
        c.safe = SafeAction::Damping(vec![1.0]);
        assert!(Supervisor::new(c.clone()).is_err());
        c.safe = SafeAction::Zero;
        c.u_min = vec![20.0, 0.0];
        assert!(Supervisor::new(c).is_err());
    }
}
