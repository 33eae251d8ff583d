//! The five-link biped's periodic walking gait (Diss. 4.4): what the joint-space controller
//! needs from the reference at time t.
//!
//! The stored gait (`tasks/trajectories/rabbit_walk.json`, from dairlib's `rabbit_walking`) is
//! one full stride of period T = 1.0095 s in three modes: left stance 0-0.1716 s (ends with the
//! right foot's touchdown), right stance 0.1716-0.6733 s (ends with the left foot's touchdown)
//! and left stance 0.6733-1.0095 s. The last mode continues into the first without an impact:
//! the state at T equals the state at 0 except `planar_x`, which has advanced one stride
//! (0.3 m). So modes 2 and 0 together are one left-stance step, and the gait repeats by shifting
//! time by T (and `planar_x` by the stride) — no left/right mirroring is needed. dairlib runs the
//! same timing with its FSM states {0, 1, 0} and `fmod(t, T)`.
//!
//! Targets are the positions' cubic Hermite spline with its first and second derivatives
//! (dairlib's `ReconstructJointTrajectory`: the joint rows of `q` with the `q̇ = v` slopes).

use super::spline::Sample;
use super::trajectory::{Coordinate, StateMap, StateSample, Trajectory};
use super::ReferenceError;

/// The actuated joints of the five-link biped, in the order of [`JointTargets`] (and of the
/// robot file's actuators).
pub const FIVE_LINK_JOINTS: [&str; 4] = [
    "left_hip_pin",
    "right_hip_pin",
    "left_knee_pin",
    "right_knee_pin",
];

/// A leg of a biped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Leg {
    /// The left leg.
    Left,
    /// The right leg.
    Right,
}

impl Leg {
    /// The other leg.
    pub fn other(self) -> Leg {
        match self {
            Leg::Left => Leg::Right,
            Leg::Right => Leg::Left,
        }
    }
}

/// Desired angles (rad), velocities (rad/s) and accelerations (rad/s²) of the joints of
/// [`FIVE_LINK_JOINTS`], in that order.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointTargets {
    /// Angles.
    pub q: [f64; 4],
    /// Angular velocities.
    pub v: [f64; 4],
    /// Angular accelerations.
    pub vdot: [f64; 4],
}

/// A nominal impact: the swing foot of `leg` touches down at `time`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitImpact {
    /// Time (s).
    pub time: f64,
    /// The leg that touches down (the new stance leg).
    pub leg: Leg,
}

/// A periodic walking gait built from a periodic trajectory with one stance foot per mode.
#[derive(Debug, Clone)]
pub struct PeriodicGait {
    trajectory: Trajectory,
    joints: [Coordinate; 4],
    stance: Vec<Leg>,
    /// Impacts of the stored period.
    impacts: Vec<GaitImpact>,
    period: f64,
    start: f64,
}

fn leg_of(contacts: &[String]) -> Option<Leg> {
    match contacts {
        [c] if c.starts_with("left") => Some(Leg::Left),
        [c] if c.starts_with("right") => Some(Leg::Right),
        _ => None,
    }
}

impl PeriodicGait {
    /// The gait of `trajectory`, which must be periodic, have the rows of
    /// [`FIVE_LINK_JOINTS`] and exactly one `left*` or `right*` contact per mode.
    pub fn new(trajectory: Trajectory) -> Result<Self, ReferenceError> {
        let invalid = |message: String| ReferenceError::Invalid {
            file: trajectory.origin().to_string(),
            message,
        };
        let Some((period, _)) = trajectory.periodic() else {
            return Err(invalid(
                "a walking gait needs a `periodic` trajectory".into(),
            ));
        };
        let missing: Vec<String> = FIVE_LINK_JOINTS
            .iter()
            .filter(|j| !trajectory.q_names().iter().any(|n| n == *j))
            .map(|j| j.to_string())
            .collect();
        if !missing.is_empty() {
            return Err(ReferenceError::MissingCoordinates {
                trajectory: trajectory.origin().to_string(),
                names: missing,
            });
        }
        let c = |j: &str| trajectory.coordinate(j);
        let [a, b, d, e] = FIVE_LINK_JOINTS;
        let joints = [c(a)?, c(b)?, c(d)?, c(e)?];
        let mut stance = Vec::new();
        for m in trajectory.modes() {
            stance.push(leg_of(&m.contacts).ok_or_else(|| {
                invalid(format!(
                    "mode `{}` has contacts {:?}; a walking mode has one `left*` or `right*` foot",
                    m.name, m.contacts
                ))
            })?);
        }
        let impacts = trajectory
            .modes()
            .iter()
            .zip(&stance)
            .filter(|(m, _)| m.impact_at_start)
            .map(|(m, &leg)| GaitImpact { time: m.start, leg })
            .collect();
        let start = trajectory.start_time();
        Ok(Self {
            trajectory,
            joints,
            stance,
            impacts,
            period,
            start,
        })
    }

    /// The underlying (one-period) trajectory.
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// The period (s).
    pub fn period(&self) -> f64 {
        self.period
    }

    /// The period index of `t` and the corresponding time in the stored trajectory.
    pub fn cycle(&self, t: f64) -> (i64, f64) {
        let k = ((t - self.start) / self.period).floor();
        let tau = (t - k * self.period).clamp(self.start, self.start + self.period);
        (k as i64, tau)
    }

    /// Desired angles, velocities and accelerations of [`FIVE_LINK_JOINTS`] at `t`.
    pub fn joint_targets(&self, t: f64) -> JointTargets {
        let (_, tau) = self.cycle(t);
        let mut out = JointTargets::default();
        for (i, &c) in self.joints.iter().enumerate() {
            let Sample { y, ydot, yddot } = self.trajectory.eval(c, tau);
            out.q[i] = y;
            out.v[i] = ydot;
            out.vdot[i] = yddot;
        }
        out
    }

    /// Index of the stored mode active at `t`.
    pub fn mode_index(&self, t: f64) -> usize {
        self.trajectory.mode_index(self.cycle(t).1)
    }

    /// The stance leg at `t`.
    pub fn stance(&self, t: f64) -> Leg {
        self.stance[self.mode_index(t)]
    }

    /// The impacts of the stored period (times within it).
    pub fn impacts(&self) -> &[GaitImpact] {
        &self.impacts
    }

    /// The first nominal impact strictly after `t`.
    pub fn next_impact(&self, t: f64) -> Option<GaitImpact> {
        let (k, _) = self.cycle(t);
        (k..=k + 1)
            .flat_map(|c| self.shifted(c))
            .find(|i| i.time > t)
    }

    /// The last nominal impact at or before `t`.
    pub fn previous_impact(&self, t: f64) -> Option<GaitImpact> {
        let (k, _) = self.cycle(t);
        (k - 1..=k)
            .flat_map(|c| self.shifted(c))
            .filter(|i| i.time <= t)
            .last()
    }

    /// The nominal impact nearest to `t` (the impact-invariant blending window is centred on it).
    pub fn nearest_impact(&self, t: f64) -> Option<GaitImpact> {
        match (self.previous_impact(t), self.next_impact(t)) {
            (Some(p), Some(n)) => Some(if t - p.time <= n.time - t { p } else { n }),
            (p, n) => p.or(n),
        }
    }

    /// The impacts of period `k` at absolute times.
    fn shifted(&self, k: i64) -> impl Iterator<Item = GaitImpact> + '_ {
        let dt = k as f64 * self.period;
        self.impacts.iter().map(move |i| GaitImpact {
            time: i.time + dt,
            leg: i.leg,
        })
    }

    /// The full state at `t` in the order of `map`, with the periodic position offsets
    /// (`planar_x` advancing one stride per period) applied.
    pub fn eval_state(&self, map: &StateMap, t: f64, out: &mut StateSample) {
        let (k, tau) = self.cycle(t);
        self.trajectory.eval_state(map, tau, out);
        if let Some((_, offsets)) = self.trajectory.periodic() {
            for &(row, d) in offsets {
                if let Some(i) = map.q_position_of(row) {
                    out.q[i] += k as f64 * d;
                }
            }
        }
    }
}
