//! A geared motor's torque limits: the torque-speed curve of Diss. 3.4.3.
//!
//! With motor speed `w = ρ |q̇|`, motor peak torque `t_max = u_max / ρ` and no-load speed
//! `w_max`, the available motor torque is `t_lim = 2 t_max (1 - w / w_max)` clipped to
//! `[0, t_max]` (the dissertation prints the unclipped line; dairlib's `geared_motor.cc` also caps
//! it at `t_max`), and the joint torque is limited to `ρ t_lim`, i.e. never beyond `u_max`. The
//! simulator applies it to every command (`sim::actuator`); the OSC may bound its torques by it.

/// One motor: limits and transmission, joint side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motor {
    /// Gear ratio ρ (1 for direct drive).
    pub gear_ratio: f64,
    /// Peak joint-side torque (N m).
    pub u_max: f64,
    /// No-load motor speed (rad/s, motor side); `None` disables the torque-speed curve.
    pub v_max: Option<f64>,
}

impl Motor {
    /// Joint-side torque limit at joint velocity `qdot` (rad/s).
    pub fn torque_limit(&self, qdot: f64) -> f64 {
        match self.v_max {
            Some(w_max) if w_max > 0.0 => {
                let t_max = self.u_max / self.gear_ratio;
                let w = self.gear_ratio * qdot.abs();
                let t_lim = (2.0 * t_max * (1.0 - w / w_max)).clamp(0.0, t_max); // Diss. 3.4.3
                self.gear_ratio * t_lim
            }
            _ => self.u_max,
        }
    }

    /// Saturated torque for command `u` at joint velocity `qdot`. A non-finite command gives 0.
    pub fn saturate(&self, u: f64, qdot: f64) -> f64 {
        if !u.is_finite() {
            return 0.0;
        }
        let lim = self.torque_limit(qdot);
        u.clamp(-lim, lim)
    }
}
