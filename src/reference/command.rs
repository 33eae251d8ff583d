//! Operator commands as a function of time: desired forward / lateral velocity (pelvis yaw
//! frame) and yaw rate, piecewise linear through knots and held before the first and after the
//! last (a constant command is one knot, a ramp two, a step two knots at the same time).

/// One knot of the schedule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandKnot {
    /// Time, s.
    pub t: f64,
    /// Forward velocity, m/s.
    pub vx: f64,
    /// Lateral velocity, m/s.
    pub vy: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate: f64,
}

/// A command schedule (knots in non-decreasing time).
#[derive(Debug, Clone, PartialEq)]
pub struct CommandSchedule {
    knots: Vec<CommandKnot>,
}

/// Why a schedule is rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CommandError {
    /// No knots.
    #[error("the command schedule has no knots")]
    Empty,
    /// Knot times decrease or a value is not finite.
    #[error("command knot {index}: {what}")]
    Bad {
        /// Knot index.
        index: usize,
        /// What is wrong.
        what: String,
    },
}

impl CommandSchedule {
    /// A schedule through `knots`.
    pub fn new(knots: Vec<CommandKnot>) -> Result<Self, CommandError> {
        if knots.is_empty() {
            return Err(CommandError::Empty);
        }
        for (i, k) in knots.iter().enumerate() {
            if ![k.t, k.vx, k.vy, k.yaw_rate].iter().all(|x| x.is_finite()) {
                return Err(CommandError::Bad {
                    index: i,
                    what: "a value is not finite".into(),
                });
            }
            if i > 0 && k.t < knots[i - 1].t {
                return Err(CommandError::Bad {
                    index: i,
                    what: format!(
                        "t = {} is before the previous knot's {}",
                        k.t,
                        knots[i - 1].t
                    ),
                });
            }
        }
        Ok(Self { knots })
    }

    /// The command `(vx, vy, yaw_rate)` at `t`. At a step (two knots at one time) the later
    /// knot applies from that time on.
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        let k = &self.knots;
        let v = |k: &CommandKnot| (k.vx, k.vy, k.yaw_rate);
        if t < k[0].t {
            return v(&k[0]);
        }
        // Last knot with time <= t.
        let i = k.partition_point(|x| x.t <= t) - 1;
        if i + 1 >= k.len() {
            return v(&k[i]);
        }
        let (a, b) = (&k[i], &k[i + 1]);
        let s = (t - a.t) / (b.t - a.t);
        let lerp = |x: f64, y: f64| x + s * (y - x);
        (
            lerp(a.vx, b.vx),
            lerp(a.vy, b.vy),
            lerp(a.yaw_rate, b.yaw_rate),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn knot(t: f64, vx: f64) -> CommandKnot {
        CommandKnot {
            t,
            vx,
            vy: 0.0,
            yaw_rate: 0.1 * vx,
        }
    }

    #[test]
    fn constant_ramp_and_step() {
        let c = CommandSchedule::new(vec![knot(0.0, 1.0)]).unwrap();
        assert_eq!(c.at(-1.0).0, 1.0);
        assert_eq!(c.at(7.0).0, 1.0);
        // Ramp up 0 -> 2 over 2..6 s, down to 0 at 10 s.
        let c =
            CommandSchedule::new(vec![knot(2.0, 0.0), knot(6.0, 2.0), knot(10.0, 0.0)]).unwrap();
        assert_eq!(c.at(1.0).0, 0.0);
        assert!((c.at(3.0).0 - 0.5).abs() < 1e-12);
        assert!((c.at(3.0).2 - 0.05).abs() < 1e-12);
        assert!((c.at(8.0).0 - 1.0).abs() < 1e-12);
        assert_eq!(c.at(12.0).0, 0.0);
        // Step at 5 s.
        let c = CommandSchedule::new(vec![knot(0.0, 0.5), knot(5.0, 0.5), knot(5.0, 1.5)]).unwrap();
        assert_eq!(c.at(4.999).0, 0.5);
        assert_eq!(c.at(5.0).0, 1.5);
        assert_eq!(c.at(9.0).0, 1.5);
        assert!(CommandSchedule::new(vec![]).is_err());
        assert!(CommandSchedule::new(vec![knot(1.0, 0.0), knot(0.5, 0.0)]).is_err());
    }
}
