//! Piecewise cubic Hermite splines and first-order holds over knot times.
//!
//! Implements the interpolation dairlib applies to DIRCON output (Drake's
//! `PiecewisePolynomial::CubicHermite` and `::FirstOrderHold`): on the interval
//! `[t_k, t_k+1]` with `h = t_k+1 - t_k` and `s = (t - t_k) / h`,
//!
//! ```text
//! y(t) = h00(s) y_k + h10(s) h m_k + h01(s) y_k+1 + h11(s) h m_k+1
//! h00 = 2s³ - 3s² + 1, h10 = s³ - 2s² + s, h01 = -2s³ + 3s², h11 = s³ - s²
//! ```
//!
//! with knot values `y` and knot slopes `m`; `ẏ` and `ÿ` are the analytic derivatives. Every
//! channel (row) of a spline shares the knot times, so the interval and the basis weights are
//! found once per evaluation time. Times outside `[t_0, t_N]` are clamped to the range (value
//! and derivatives of the end point, as Drake does). At a knot the stored value and slope are
//! returned exactly (bit for bit); at an interior knot the interval to its right is used, so
//! `ÿ` there is the right-hand second derivative.
//!
//! Nothing here allocates after construction.

use super::ReferenceError;
use nalgebra::DMatrix;

/// One channel of a spline at one time: value and its first two time derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Value.
    pub y: f64,
    /// First time derivative (per second).
    pub ydot: f64,
    /// Second time derivative (per second²).
    pub yddot: f64,
}

/// Interval index `k` with `times[k] <= t < times[k+1]`, `t` clamped to the range (the last
/// interval for `t >= t_N`). `times` has at least two strictly increasing entries.
fn interval(times: &[f64], t: f64) -> (usize, f64) {
    let n = times.len();
    let t = t.clamp(times[0], times[n - 1]);
    let count = times.partition_point(|&x| x <= t);
    let k = count.saturating_sub(1).min(n - 2);
    (k, t)
}

/// Checks knot times: at least two, finite, strictly increasing.
fn check_times(times: &[f64], what: &str) -> Result<(), String> {
    if times.len() < 2 {
        return Err(format!(
            "{what}: needs at least 2 knot times, has {}",
            times.len()
        ));
    }
    if let Some(t) = times.iter().find(|t| !t.is_finite()) {
        return Err(format!("{what}: knot time {t} is not finite"));
    }
    if let Some(w) = times.windows(2).find(|w| w[1] <= w[0]) {
        return Err(format!(
            "{what}: knot times must increase strictly ({} then {})",
            w[0], w[1]
        ));
    }
    Ok(())
}

/// Where an evaluation time lies in its interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum At {
    /// On knot k.
    Start,
    /// On knot k+1.
    End,
    /// Strictly inside.
    Inside,
}

/// Basis weights of one evaluation: `y = w·[y_k, m_k, y_k+1, m_k+1]`, likewise `ẏ`, `ÿ`.
#[derive(Debug, Clone, Copy)]
struct Weights {
    k: usize,
    at: At,
    p: [f64; 4],
    d: [f64; 4],
    dd: [f64; 4],
}

/// A piecewise cubic Hermite spline with several channels sharing the knot times.
#[derive(Debug, Clone)]
pub struct CubicHermite {
    times: Vec<f64>,
    /// Knot values, channels x knots.
    values: DMatrix<f64>,
    /// Knot slopes (time derivatives), channels x knots.
    slopes: DMatrix<f64>,
}

impl CubicHermite {
    /// A spline through `values` (channels x knots) with the knot slopes `slopes` (same shape)
    /// at the strictly increasing `times` (at least two, one per column).
    pub fn new(
        times: Vec<f64>,
        values: DMatrix<f64>,
        slopes: DMatrix<f64>,
    ) -> Result<Self, ReferenceError> {
        let bad = |message: String| ReferenceError::Spline { message };
        check_times(&times, "cubic Hermite spline").map_err(bad)?;
        if values.ncols() != times.len() || slopes.shape() != values.shape() {
            return Err(bad(format!(
                "cubic Hermite spline: {} knot times but values are {}x{} and slopes {}x{}",
                times.len(),
                values.nrows(),
                values.ncols(),
                slopes.nrows(),
                slopes.ncols()
            )));
        }
        if values.iter().chain(slopes.iter()).any(|x| !x.is_finite()) {
            return Err(bad(
                "cubic Hermite spline: a knot value or slope is not finite".into(),
            ));
        }
        Ok(Self {
            times,
            values,
            slopes,
        })
    }

    /// The knot times.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// First knot time.
    pub fn start_time(&self) -> f64 {
        self.times[0]
    }

    /// Last knot time.
    pub fn end_time(&self) -> f64 {
        self.times[self.times.len() - 1]
    }

    /// Number of channels.
    pub fn channels(&self) -> usize {
        self.values.nrows()
    }

    /// Knot value of `channel` at knot `k`.
    pub fn knot_value(&self, channel: usize, k: usize) -> f64 {
        self.values[(channel, k)]
    }

    /// Knot slope of `channel` at knot `k`.
    pub fn knot_slope(&self, channel: usize, k: usize) -> f64 {
        self.slopes[(channel, k)]
    }

    fn weights(&self, t: f64) -> Weights {
        let (k, t) = interval(&self.times, t);
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let h = t1 - t0;
        let s = (t - t0) / h;
        let (s2, s3) = (s * s, s * s * s);
        let at = if t == t0 {
            At::Start
        } else if t == t1 {
            At::End
        } else {
            At::Inside
        };
        Weights {
            k,
            at,
            p: [
                2.0 * s3 - 3.0 * s2 + 1.0,
                (s3 - 2.0 * s2 + s) * h,
                -2.0 * s3 + 3.0 * s2,
                (s3 - s2) * h,
            ],
            d: [
                (6.0 * s2 - 6.0 * s) / h,
                3.0 * s2 - 4.0 * s + 1.0,
                (-6.0 * s2 + 6.0 * s) / h,
                3.0 * s2 - 2.0 * s,
            ],
            dd: [
                (12.0 * s - 6.0) / (h * h),
                (6.0 * s - 4.0) / h,
                (-12.0 * s + 6.0) / (h * h),
                (6.0 * s - 2.0) / h,
            ],
        }
    }

    fn apply(&self, w: &Weights, c: usize) -> Sample {
        let k = w.k;
        let x = [
            self.values[(c, k)],
            self.slopes[(c, k)],
            self.values[(c, k + 1)],
            self.slopes[(c, k + 1)],
        ];
        let dot = |a: &[f64; 4]| a[0] * x[0] + a[1] * x[1] + a[2] * x[2] + a[3] * x[3];
        let yddot = dot(&w.dd);
        // On a knot, return the stored value and slope exactly.
        match w.at {
            At::Start => Sample {
                y: x[0],
                ydot: x[1],
                yddot,
            },
            At::End => Sample {
                y: x[2],
                ydot: x[3],
                yddot,
            },
            At::Inside => Sample {
                y: dot(&w.p),
                ydot: dot(&w.d),
                yddot,
            },
        }
    }

    /// Value and derivatives of one channel at `t` (clamped to the knot range).
    pub fn eval(&self, channel: usize, t: f64) -> Sample {
        let w = self.weights(t);
        self.apply(&w, channel)
    }

    /// Channels `channels[i]` at `t` into `y[i]`, `ydot[i]`, `yddot[i]` (all the same length).
    pub fn eval_channels(
        &self,
        t: f64,
        channels: &[usize],
        y: &mut [f64],
        ydot: &mut [f64],
        yddot: &mut [f64],
    ) {
        debug_assert!(y.len() == channels.len() && ydot.len() == y.len() && yddot.len() == y.len());
        let w = self.weights(t);
        for (i, &c) in channels.iter().enumerate() {
            let s = self.apply(&w, c);
            y[i] = s.y;
            ydot[i] = s.ydot;
            yddot[i] = s.yddot;
        }
    }

    /// As [`Self::eval_channels`] without the second derivative.
    pub fn eval_channels_rate(&self, t: f64, channels: &[usize], y: &mut [f64], ydot: &mut [f64]) {
        debug_assert!(y.len() == channels.len() && ydot.len() == y.len());
        let w = self.weights(t);
        for (i, &c) in channels.iter().enumerate() {
            let s = self.apply(&w, c);
            y[i] = s.y;
            ydot[i] = s.ydot;
        }
    }
}

/// A first-order hold (piecewise linear interpolation) with several channels sharing the knot
/// times; clamped outside the range, exact at the knots.
#[derive(Debug, Clone)]
pub struct FirstOrderHold {
    times: Vec<f64>,
    /// Knot values, channels x knots.
    values: DMatrix<f64>,
}

impl FirstOrderHold {
    /// A hold through `values` (channels x knots) at the strictly increasing `times` (at least
    /// two, one per column).
    pub fn new(times: Vec<f64>, values: DMatrix<f64>) -> Result<Self, ReferenceError> {
        let bad = |message: String| ReferenceError::Spline { message };
        check_times(&times, "first-order hold").map_err(bad)?;
        if values.ncols() != times.len() {
            return Err(bad(format!(
                "first-order hold: {} knot times but {} value columns",
                times.len(),
                values.ncols()
            )));
        }
        if values.iter().any(|x| !x.is_finite()) {
            return Err(bad("first-order hold: a knot value is not finite".into()));
        }
        Ok(Self { times, values })
    }

    /// The knot times.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// Number of channels.
    pub fn channels(&self) -> usize {
        self.values.nrows()
    }

    /// Knot value of `channel` at knot `k`.
    pub fn knot_value(&self, channel: usize, k: usize) -> f64 {
        self.values[(channel, k)]
    }

    /// Value and slope of `channel` at `t` (clamped; the slope of the interval to the right of
    /// an interior knot).
    pub fn eval(&self, channel: usize, t: f64) -> (f64, f64) {
        let (k, t) = interval(&self.times, t);
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let (y0, y1) = (self.values[(channel, k)], self.values[(channel, k + 1)]);
        let slope = (y1 - y0) / (t1 - t0);
        let y = if t == t0 {
            y0
        } else if t == t1 {
            y1
        } else {
            let s = (t - t0) / (t1 - t0);
            (1.0 - s) * y0 + s * y1
        };
        (y, slope)
    }

    /// All channels at `t` into `out` (length [`Self::channels`]).
    pub fn eval_all(&self, t: f64, out: &mut [f64]) {
        debug_assert_eq!(out.len(), self.channels());
        for (c, o) in out.iter_mut().enumerate() {
            *o = self.eval(c, t).0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A two-channel spline with uneven knots.
    fn sample_spline() -> CubicHermite {
        let times = vec![0.0, 0.13, 0.4, 0.41, 1.0];
        let values = DMatrix::from_row_slice(
            2,
            5,
            &[0.3, -1.2, 0.7, 0.71, 2.0, -0.0, 5.0, -3.0, 1e-3, 0.25],
        );
        let slopes = DMatrix::from_row_slice(
            2,
            5,
            &[1.0, 0.0, -4.0, 3.5, 0.2, 10.0, -2.0, 0.1, 7.0, -1.0],
        );
        CubicHermite::new(times, values, slopes).unwrap()
    }

    #[test]
    fn hermite_reproduces_knots_exactly() {
        let s = sample_spline();
        for c in 0..2 {
            for (k, &t) in s.times().iter().enumerate() {
                let e = s.eval(c, t);
                assert_eq!(e.y.to_bits(), s.knot_value(c, k).to_bits(), "c {c} k {k}");
                assert_eq!(
                    e.ydot.to_bits(),
                    s.knot_slope(c, k).to_bits(),
                    "c {c} k {k}"
                );
            }
        }
    }

    #[test]
    fn hermite_derivatives_match_finite_differences() {
        let s = sample_spline();
        let eps = 1e-6;
        for c in 0..2 {
            for i in 1..200 {
                let t = i as f64 * 0.005 + 0.0007;
                // stay off the knots so the central difference does not straddle one
                if s.times().iter().any(|&k| (k - t).abs() < 2.0 * eps) {
                    continue;
                }
                let e = s.eval(c, t);
                let (m, p) = (s.eval(c, t - eps), s.eval(c, t + eps));
                let fd1 = (p.y - m.y) / (2.0 * eps);
                let fd2 = (p.ydot - m.ydot) / (2.0 * eps);
                let scale = 1.0 + e.ydot.abs();
                assert!(
                    (fd1 - e.ydot).abs() < 1e-6 * scale,
                    "t {t}: {fd1} vs {}",
                    e.ydot
                );
                let scale2 = 1.0 + e.yddot.abs();
                assert!(
                    (fd2 - e.yddot).abs() < 1e-4 * scale2,
                    "t {t}: {fd2} vs {}",
                    e.yddot
                );
            }
        }
    }

    #[test]
    fn hermite_is_c1_across_knots_and_clamped_outside() {
        let s = sample_spline();
        for &t in &s.times()[1..4] {
            for c in 0..2 {
                // Just left of the knot: y and ẏ change by ẏ·δ and ÿ·δ only.
                let d = 1e-12;
                let (l, r) = (s.eval(c, t - d), s.eval(c, t));
                assert!((l.y - r.y).abs() < 1e-9);
                assert!((l.ydot - r.ydot).abs() < 1e-9 + 2.0 * d * l.yddot.abs());
            }
        }
        assert_eq!(s.eval(0, -5.0), s.eval(0, 0.0));
        assert_eq!(s.eval(1, 7.0), s.eval(1, 1.0));
    }

    #[test]
    fn hermite_reproduces_a_cubic() {
        // y = t³ - 2t + 1 has y' = 3t² - 2, y'' = 6t: the spline is exact for any knots.
        let f = |t: f64| (t * t * t - 2.0 * t + 1.0, 3.0 * t * t - 2.0, 6.0 * t);
        let times = vec![-1.0, -0.2, 0.5, 2.0];
        let values = DMatrix::from_fn(1, 4, |_, k| f(times[k]).0);
        let slopes = DMatrix::from_fn(1, 4, |_, k| f(times[k]).1);
        let s = CubicHermite::new(times, values, slopes).unwrap();
        for i in 0..=30 {
            let t = -1.0 + 0.1 * i as f64;
            let e = s.eval(0, t);
            let (y, yd, ydd) = f(t);
            assert!((e.y - y).abs() < 1e-12 && (e.ydot - yd).abs() < 1e-12);
            assert!((e.yddot - ydd).abs() < 1e-10, "t {t}: {} vs {ydd}", e.yddot);
        }
    }

    #[test]
    fn first_order_hold_is_linear_and_exact_at_knots() {
        let h = FirstOrderHold::new(
            vec![0.0, 0.3, 1.0],
            DMatrix::from_row_slice(1, 3, &[1.0, -2.0, 5.0]),
        )
        .unwrap();
        assert_eq!(h.eval(0, 0.3).0, -2.0);
        assert_eq!(h.eval(0, 1.0).0, 5.0);
        assert!((h.eval(0, 0.15).0 + 0.5).abs() < 1e-15);
        assert!((h.eval(0, 0.65).0 - 1.5).abs() < 1e-15);
        assert_eq!(h.eval(0, 0.65).1, 10.0);
        assert_eq!(h.eval(0, -1.0).0, 1.0);
        assert_eq!(h.eval(0, 3.0).0, 5.0);
    }

    #[test]
    fn bad_knots_are_errors() {
        let m = DMatrix::zeros(1, 2);
        assert!(CubicHermite::new(vec![0.0, 0.0], m.clone(), m.clone()).is_err());
        assert!(CubicHermite::new(vec![0.0], DMatrix::zeros(1, 1), DMatrix::zeros(1, 1)).is_err());
        assert!(CubicHermite::new(vec![0.0, 1.0], m.clone(), DMatrix::zeros(2, 2)).is_err());
        assert!(FirstOrderHold::new(vec![1.0, f64::NAN], m).is_err());
    }
}
