//! Actuator models: torque-speed saturation and a constant command delay.
//!
//! Implements: Diss. 3.4.3. With motor speed `w = ρ |q̇|`, motor peak torque `t_max = u_max / ρ`
//! and no-load speed `w_max`, the available motor torque is `t_lim = 2 t_max (1 - w / w_max)`
//! clipped to `[0, t_max]` (the dissertation prints the unclipped line; dairlib's
//! `geared_motor.cc` also caps it at `t_max`), and the joint torque is
//! `u_sat = clip(u, -ρ t_lim, ρ t_lim)`, i.e. never beyond `u_max`. A command takes effect after a
//! constant delay (6 ms for Cassie): the applied torque at time t is the newest command issued
//! at or before `t - delay`, zero before the first.

use std::collections::VecDeque;

pub use crate::model::motor::Motor;

/// Constant transport delay of a command vector.
#[derive(Debug, Clone)]
pub struct DelayLine {
    delay: f64,
    queue: VecDeque<(f64, Vec<f64>)>,
    current: Vec<f64>,
}

impl DelayLine {
    /// A delay line of `n` channels with delay `delay` (s), initially applying zeros.
    pub fn new(n: usize, delay: f64) -> Self {
        Self {
            delay: delay.max(0.0),
            queue: VecDeque::new(),
            current: vec![0.0; n],
        }
    }

    /// The delay (s).
    pub fn delay(&self) -> f64 {
        self.delay
    }

    /// Records a command issued at time `t`.
    pub fn push(&mut self, t: f64, u: &[f64]) {
        if self.delay == 0.0 {
            self.current.copy_from_slice(u);
            return;
        }
        self.queue.push_back((t, u.to_vec()));
    }

    /// The command in effect at time `t` (the newest issued at or before `t - delay`).
    pub fn output(&mut self, t: f64) -> &[f64] {
        // A small tolerance so that a command issued exactly `delay` earlier counts.
        let horizon = t - self.delay + 1e-9;
        while let Some((ti, _)) = self.queue.front() {
            if *ti <= horizon {
                if let Some((_, u)) = self.queue.pop_front() {
                    self.current = u;
                }
            } else {
                break;
            }
        }
        &self.current
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torque_speed_curve_matches_formula() {
        // Cassie knee: ρ = 16, u_max = 195.2, w_max = 136.136 rad/s.
        let m = Motor {
            gear_ratio: 16.0,
            u_max: 195.2,
            v_max: Some(136.136),
        };
        // At rest and below half speed the full peak torque is available.
        assert_eq!(m.torque_limit(0.0), 195.2);
        assert_eq!(m.torque_limit(136.136 / 16.0 * 0.4), 195.2);
        // On the line: 2 u_max (1 - w / w_max).
        let qdot = 136.136 / 16.0 * 0.75;
        assert!((m.torque_limit(qdot) - 2.0 * 195.2 * 0.25).abs() < 1e-9);
        assert!((m.torque_limit(-qdot) - 2.0 * 195.2 * 0.25).abs() < 1e-9);
        // Beyond no-load speed nothing is left.
        assert_eq!(m.torque_limit(20.0), 0.0);
        assert!((m.saturate(300.0, qdot) - 97.6).abs() < 1e-9);
        assert!((m.saturate(-300.0, qdot) + 97.6).abs() < 1e-9);
        assert_eq!(m.saturate(50.0, 0.0), 50.0);
        assert_eq!(m.saturate(f64::NAN, 0.0), 0.0);
        let direct = Motor {
            gear_ratio: 1.0,
            u_max: 35.0,
            v_max: None,
        };
        assert_eq!(direct.saturate(-80.0, 100.0), -35.0);
    }

    #[test]
    fn delay_applies_commands_exactly_delay_later() {
        let mut d = DelayLine::new(1, 0.006);
        for k in 0..20 {
            let t = k as f64 * 0.001;
            d.push(t, &[k as f64]);
            let out = d.output(t)[0];
            // The command issued 6 steps earlier, zero before that.
            let expect = if k >= 6 { (k - 6) as f64 } else { 0.0 };
            assert_eq!(out, expect, "step {k}");
        }
        let mut none = DelayLine::new(2, 0.0);
        none.push(0.0, &[1.0, 2.0]);
        assert_eq!(none.output(0.0), &[1.0, 2.0]);
    }
}
