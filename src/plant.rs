//! The seam between a controller pipeline and the world (architecture.md, "Plant").
//!
//! Implemented by the simulator (`sim::Simulator`) and the robot link (`endpoint::robot`).
//! A pipeline sees only [`Observation`]s and sends torque commands; it cannot tell the two apart
//! except through timing. [`ObjectTracker`] degrades a simulator's exact observation of free
//! bodies to what a motion-capture system reports (sampled, held, optionally pose only).

use crate::model::integrate::free_body_difference;
use nalgebra::DVector;

/// What a plant reports: time and measured state, in the plant's own coordinates (named by
/// [`Plant::q_names`] and [`Plant::v_names`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Time (s): simulated or wall-clock since start.
    pub t: f64,
    /// Configuration (nq).
    pub q: DVector<f64>,
    /// Velocity (nv).
    pub v: DVector<f64>,
}

/// A world that takes torques and gives measured state.
pub trait Plant {
    /// Current time (s).
    fn time(&self) -> f64;
    /// Names of the configuration coordinates.
    fn q_names(&self) -> &[String];
    /// Names of the velocity coordinates.
    fn v_names(&self) -> &[String];
    /// Names of the actuators, in command order.
    fn actuator_names(&self) -> &[String];
    /// The newest measured state.
    fn observe(&self) -> Observation;
    /// Sends a torque command (one entry per actuator, N m), issued at the plant's current time.
    fn command(&mut self, u: &[f64]);
    /// Advances the world until time `t` (s).
    fn advance_to(&mut self, t: f64);
}

/// A tracker's sample of one body: its time (s), pose and twist.
type Sample = (f64, [f64; 7], [f64; 6]);

/// What a motion-capture system reports of free bodies (Diss. 5.6.1: the tray's pose from
/// AprilTags at 10 Hz), applied to a plant's exact observation: each body's pose and twist are
/// sampled every `period` s and held in between; with `pose_only` the twist is the finite
/// difference of the last two sampled poses (zero at the first), as the robot link computes it
/// from pose-only `lcmt_object_state` messages.
#[derive(Debug, Clone)]
pub struct ObjectTracker {
    period: f64,
    pose_only: bool,
    /// Per body: its first position and velocity index.
    bodies: Vec<(usize, usize)>,
    /// Per body: the last sample.
    last: Vec<Option<Sample>>,
}

impl ObjectTracker {
    /// A tracker of the free bodies whose coordinates start at `bodies` (position, velocity
    /// index), sampling at `rate` Hz (> 0).
    pub fn new(rate: f64, pose_only: bool, bodies: Vec<(usize, usize)>) -> Self {
        let n = bodies.len();
        Self {
            period: 1.0 / rate,
            pose_only,
            bodies,
            last: vec![None; n],
        }
    }

    /// Replaces the tracked bodies' coordinates in `obs` by what the tracker reports at `obs.t`.
    pub fn apply(&mut self, obs: &mut Observation) {
        for (&(iq, iv), last) in self.bodies.iter().zip(&mut self.last) {
            let due = last.is_none_or(|(t, _, _)| obs.t + 1e-9 >= t + self.period);
            if due {
                let mut pose = [0.0; 7];
                pose.copy_from_slice(&obs.q.as_slice()[iq..iq + 7]);
                let twist = match (self.pose_only, *last) {
                    (false, _) => {
                        let mut w = [0.0; 6];
                        w.copy_from_slice(&obs.v.as_slice()[iv..iv + 6]);
                        w
                    }
                    (true, Some((t0, p0, _))) if obs.t > t0 => {
                        free_body_difference(&p0, &pose).map(|x| x / (obs.t - t0))
                    }
                    (true, _) => [0.0; 6],
                };
                *last = Some((obs.t, pose, twist));
            }
            if let Some((_, pose, twist)) = last {
                obs.q.rows_mut(iq, 7).copy_from_slice(pose);
                obs.v.rows_mut(iv, 6).copy_from_slice(twist);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A body moving at 0.5 m/s along x: held between 10 Hz samples, and with `pose_only` its
    /// velocity is the samples' difference quotient.
    #[test]
    fn tracker_samples_holds_and_differentiates() {
        let obs_at = |t: f64| Observation {
            t,
            q: DVector::from_vec(vec![9.0, 1.0, 0.0, 0.0, 0.0, 0.5 * t, 0.0, 0.49]),
            v: DVector::from_vec(vec![9.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0]),
        };
        for pose_only in [false, true] {
            let mut tr = ObjectTracker::new(10.0, pose_only, vec![(1, 1)]);
            let mut seen = Vec::new();
            for k in 0..=250 {
                let mut o = obs_at(k as f64 * 1e-3);
                tr.apply(&mut o);
                assert_eq!((o.q[0], o.v[0]), (9.0, 9.0), "other coordinates untouched");
                seen.push((o.q[5], o.v[4]));
            }
            // Held: the 0.1 s sample until 0.2 s.
            assert_eq!(seen[150].0, 0.5 * 0.1);
            assert_eq!(seen[199].0, 0.5 * 0.1);
            assert!((seen[200].0 - 0.5 * 0.2).abs() < 1e-15);
            let v_first = if pose_only { 0.0 } else { 0.5 };
            assert_eq!(seen[50].1, v_first);
            assert!((seen[150].1 - 0.5).abs() < 1e-12, "{}", seen[150].1);
        }
    }
}
