//! The running controller's swing-foot trajectory (Diss. 4.6.2 "Footstep trajectories"), in
//! the pelvis yaw frame relative to the pelvis, from the foot's position at liftoff `y_ft,0` to
//! the Raibert target `y_ft,2` ((4.21), [`super::raibert`]) through a waypoint `y_ft,1` at
//! 0.6 of the swing time.
//!
//! **The polynomial.** The constraints printed in 4.6.2 (two quadratics meeting at the
//! waypoint with equal value, slope and curvature) make the two pieces one quadratic: the
//! unique parabola through `(0, y_ft,0)`, `(0.6 T, y_ft,1)`, `(T, y_ft,2)` (T = the swing time,
//! `T_s + 2 T_f` nominally, here liftoff to the FSM's predicted touchdown). That is also what a
//! not-a-knot cubic spline through three points reduces to. It is evaluated in Lagrange form;
//! after `T` the target is held with zero velocity.
//!
//! **The waypoint (reading chosen).** Printed: `y_ft,1 = y_ft,0 + 0.8 (y_ft,0 + y_ft,2) +
//! [0, 0, d]`, which is not translation-invariant (it moves the waypoint with the sum of two
//! positions). We read it as an interpolation `y_ft,1 = y_ft,0 + f (y_ft,2 − y_ft,0) +
//! [0, 0, d]`. With the printed `f = 0.8` the horizontal profile `s(σ)` (σ = t / T,
//! `s(0) = 0`, `s(0.6) = f`, `s(1) = 1`) is `s = a σ + b σ²`, `b = (0.6 − f) / 0.24`,
//! `a = 1 − b`, whose end slope `1 + b` is +1/6 for f = 0.8: the foot still moves forward
//! relative to the pelvis at touchdown, no retraction. Swing-leg retraction (Fig. 4.13: the
//! foot reaches its most forward point before touchdown and moves back into the ground) needs
//! `1 + b < 0`, i.e. `f > 0.84`. The default is `f = 0.85` (end slope −1/24: the foot peaks at
//! 98 % of the swing and retracts), the value of dairlib's running controller
//! (examples/Cassie/osc_run/foot_traj_generator.cc, `Y[1] = start + 0.85 * end`); the task can
//! set it. Vertically the waypoint is `d` above the interpolated height: with `y_ft,0,z =
//! y_ft,2,z = −l` the height is `−l + d σ (1 − σ) / 0.24` (−l + d at 0.6 T, peak 1.04 d above
//! −l at mid-swing) and the foot comes down at `d / (0.24 T)` (4.17 d / T) at touchdown.

use nalgebra::Vector3;

/// Fraction of the swing time at which the waypoint sits (Diss. 4.6.2: `h[1] = 0.6 T`).
pub const WAYPOINT_TIME: f64 = 0.6;

/// One swing of one foot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingFoot {
    /// Liftoff time, s.
    pub t0: f64,
    /// Predicted touchdown time, s (> t0).
    pub tf: f64,
    /// Foot position at liftoff relative to the pelvis (yaw frame), m.
    pub start: Vector3<f64>,
    /// Clearance d, m.
    pub clearance: f64,
    /// Waypoint fraction f of the way from start to target (see the module docs).
    pub fraction: f64,
}

/// Position, velocity and acceleration of the reference at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingSample {
    /// Position, m.
    pub y: Vector3<f64>,
    /// Velocity, m/s.
    pub ydot: Vector3<f64>,
    /// Acceleration, m/s².
    pub yddot: Vector3<f64>,
}

impl SwingFoot {
    /// The waypoint `y_ft,1` for the target `target`.
    pub fn waypoint(&self, target: &Vector3<f64>) -> Vector3<f64> {
        self.start + (target - self.start) * self.fraction + Vector3::new(0.0, 0.0, self.clearance)
    }

    /// The reference at `t` towards `target` (`y_ft,2`, recomputed by the caller every tick).
    pub fn eval(&self, target: &Vector3<f64>, t: f64) -> SwingSample {
        let big_t = (self.tf - self.t0).max(1e-6);
        let y1 = self.waypoint(target);
        let (h0, h1, h2) = (0.0, WAYPOINT_TIME * big_t, big_t);
        if t >= self.tf {
            return SwingSample {
                y: *target,
                ydot: Vector3::zeros(),
                yddot: Vector3::zeros(),
            };
        }
        let s = (t - self.t0).max(0.0);
        // Lagrange basis on h0, h1, h2 and its derivatives.
        let d0 = (h0 - h1) * (h0 - h2);
        let d1 = (h1 - h0) * (h1 - h2);
        let d2 = (h2 - h0) * (h2 - h1);
        let l = [
            (s - h1) * (s - h2) / d0,
            (s - h0) * (s - h2) / d1,
            (s - h0) * (s - h1) / d2,
        ];
        let dl = [
            (2.0 * s - h1 - h2) / d0,
            (2.0 * s - h0 - h2) / d1,
            (2.0 * s - h0 - h1) / d2,
        ];
        let ddl = [2.0 / d0, 2.0 / d1, 2.0 / d2];
        let pts = [self.start, y1, *target];
        let mut out = SwingSample {
            y: Vector3::zeros(),
            ydot: Vector3::zeros(),
            yddot: Vector3::zeros(),
        };
        for k in 0..3 {
            out.y += pts[k] * l[k];
            out.ydot += pts[k] * dl[k];
            out.yddot += pts[k] * ddl[k];
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn swing(fraction: f64) -> SwingFoot {
        SwingFoot {
            t0: 1.0,
            tf: 1.48,
            start: Vector3::new(-0.2, 0.1, -0.85),
            clearance: 0.2,
            fraction,
        }
    }

    #[test]
    fn passes_through_the_three_points_smoothly() {
        let s = swing(0.85);
        let target = Vector3::new(0.2, 0.04, -0.85);
        assert!((s.eval(&target, 1.0).y - s.start).norm() < 1e-12);
        let w = s.eval(&target, 1.0 + 0.6 * 0.48).y;
        assert!((w - s.waypoint(&target)).norm() < 1e-12);
        assert!((w.z - (-0.85 + 0.2)).abs() < 1e-12);
        assert!((s.eval(&target, 1.48 - 1e-12).y - target).norm() < 1e-9);
        // Held after touchdown.
        let after = s.eval(&target, 2.0);
        assert_eq!(after.y, target);
        assert_eq!(after.ydot, Vector3::zeros());
        // Velocity and acceleration are the derivatives of the position.
        let (t, h) = (1.2, 1e-6);
        let a = s.eval(&target, t - h);
        let b = s.eval(&target, t + h);
        let m = s.eval(&target, t);
        assert!(((b.y - a.y) / (2.0 * h) - m.ydot).norm() < 1e-6);
        assert!(((b.ydot - a.ydot) / (2.0 * h) - m.yddot).norm() < 1e-6);
        // One quadratic: constant acceleration over the whole swing.
        assert!((s.eval(&target, 1.05).yddot - s.eval(&target, 1.45).yddot).norm() < 1e-9);
        // The foot comes down at touchdown.
        assert!(s.eval(&target, 1.48 - 1e-9).ydot.z < -1.0);
    }

    #[test]
    fn waypoint_fraction_decides_the_retraction() {
        let target = Vector3::new(0.2, 0.1, -0.85);
        // 0.85 (the default): the foot peaks before touchdown and moves back (x velocity < 0).
        let s = swing(0.85);
        let end = s.eval(&target, 1.48 - 1e-9);
        assert!(end.ydot.x < 0.0, "{}", end.ydot.x);
        let peak = (0..480)
            .map(|k| s.eval(&target, 1.0 + k as f64 * 1e-3).y.x)
            .fold(f64::MIN, f64::max);
        assert!(peak > target.x);
        // The printed 0.8: still moving forward at touchdown, never past the target.
        let s = swing(0.8);
        let end = s.eval(&target, 1.48 - 1e-9);
        assert!(
            (end.ydot.x - 0.4 / 6.0 / 0.48).abs() < 1e-6,
            "{}",
            end.ydot.x
        );
        let peak = (0..480)
            .map(|k| s.eval(&target, 1.0 + k as f64 * 1e-3).y.x)
            .fold(f64::MIN, f64::max);
        assert!(peak <= target.x + 1e-12);
    }
}
