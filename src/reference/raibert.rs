//! The Raibert footstep law of the running controller, Diss. (4.21): the swing foot's
//! touchdown target relative to the pelvis, in the pelvis yaw frame (x sagittal, y lateral,
//! z up),
//!
//! `y_ft,2 = [v_x T_s / 2 + K_x (v_x − v_des,x),  v_y T_s / 2 + K_y (v_y − v_des,y) ± c,  −l]`,
//!
//! with `v` the pelvis velocity and `v_des` the commanded velocity (both in the yaw frame),
//! `T_s` the nominal stance duration, `l` the pelvis target height and the lateral offset `c`
//! added outwards (left foot `+c`, right foot `−c`) to keep the legs apart.

use nalgebra::{Vector2, Vector3};

/// Parameters of (4.21) (Diss. Table 4.8).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Raibert {
    /// Nominal stance duration T_s, s.
    pub stance_duration: f64,
    /// Sagittal feedback gain K_x, s.
    pub kx: f64,
    /// Lateral feedback gain K_y, s.
    pub ky: f64,
    /// Lateral offset c, m.
    pub lateral_offset: f64,
    /// Pelvis target height l, m.
    pub pelvis_height: f64,
}

impl Raibert {
    /// The touchdown target of `leg` (0 left, 1 right) relative to the pelvis, yaw frame, for a
    /// pelvis velocity `v` and command `v_des` (yaw frame, m/s).
    pub fn footstep(&self, leg: usize, v: &Vector2<f64>, v_des: &Vector2<f64>) -> Vector3<f64> {
        let side = if leg == 0 { 1.0 } else { -1.0 };
        let half = 0.5 * self.stance_duration;
        Vector3::new(
            v.x * half + self.kx * (v.x - v_des.x),
            v.y * half + self.ky * (v.y - v_des.y) + side * self.lateral_offset,
            -self.pelvis_height,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law() -> Raibert {
        Raibert {
            stance_duration: 0.3,
            kx: 0.01,
            ky: 0.3,
            lateral_offset: 0.04,
            pelvis_height: 0.85,
        }
    }

    #[test]
    fn neutral_point_offset_and_feedback() {
        let r = law();
        // At the commanded speed: half the stance's travel ahead, c outwards, l below.
        let v = Vector2::new(1.0, 0.0);
        let l = r.footstep(0, &v, &v);
        let rt = r.footstep(1, &v, &v);
        assert!((l - Vector3::new(0.15, 0.04, -0.85)).norm() < 1e-12);
        assert!((rt - Vector3::new(0.15, -0.04, -0.85)).norm() < 1e-12);
        // Faster than commanded: step further ahead (K_x), drifting left: step left (K_y).
        let f = r.footstep(0, &Vector2::new(1.5, 0.2), &Vector2::new(1.0, 0.0));
        assert!((f.x - (0.225 + 0.005)).abs() < 1e-12);
        assert!((f.y - (0.03 + 0.06 + 0.04)).abs() < 1e-12);
        // At rest with no command the feet go under the pelvis, c apart from its centre.
        let z = Vector2::zeros();
        assert!((r.footstep(1, &z, &z) - Vector3::new(0.0, -0.04, -0.85)).norm() < 1e-12);
    }
}
