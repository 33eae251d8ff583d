//! A loaded reference trajectory: per-mode cubic Hermite splines of the state, first-order
//! holds of inputs and forces, mode lookup by time and maps to a model's coordinate order.
//!
//! Rows are addressed by coordinate name once ([`Trajectory::coordinate`],
//! [`Trajectory::state_map`], [`Trajectory::input_map`]); evaluation then works with indices and
//! allocates nothing. All modes share one coordinate order (the first mode's), whatever the
//! order in the file.
//!
//! Time conventions: the mode at `t` is the last one that starts at or before `t`, so at a
//! switch time the post-impact mode is used (as Drake's concatenated `PiecewisePolynomial`);
//! [`Trajectory::eval_state_in_mode`] evaluates a given mode (e.g. the pre-impact state at the
//! end of the mode before an impact). Times outside the trajectory are clamped.
//!
//! Floating base: the quaternion rows `base_qw..base_qz` are interpolated as four scalars, so
//! between knots the spline's quaternion is not exactly unit; [`Trajectory::base_orientation`]
//! normalises it and converts the quaternion derivative rows to the world-frame angular velocity
//! ω_W = 2 vec(q̇ ⊗ q̄) / |q|² (the convention of Drake and of the stored `base_w*` rows).

use super::format::{HermiteBlock, ModeSpec, SampledBlock, TrajectoryFile};
use super::spline::{CubicHermite, FirstOrderHold, Sample};
use super::ReferenceError;
use crate::model::Model;
use nalgebra::{DMatrix, DVector, Quaternion, UnitQuaternion, Vector3};
use std::path::Path;

/// Names of the floating-base quaternion rows, w first.
pub const BASE_QUATERNION: [&str; 4] = ["base_qw", "base_qx", "base_qy", "base_qz"];
/// Names of the floating-base angular velocity rows (world frame).
pub const BASE_ANGULAR_VELOCITY: [&str; 3] = ["base_wx", "base_wy", "base_wz"];

/// Which half of the state a coordinate belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// A position row.
    Position,
    /// A velocity row.
    Velocity,
}

/// A state row of a trajectory, found by name with [`Trajectory::coordinate`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Coordinate {
    /// Position or velocity.
    pub part: Part,
    /// Row index in the trajectory's order of that part.
    pub row: usize,
}

/// One mode of a loaded trajectory.
#[derive(Debug, Clone)]
pub struct Mode {
    /// State name.
    pub name: String,
    /// Active contact points.
    pub contacts: Vec<String>,
    /// True when the mode starts with an impact.
    pub impact_at_start: bool,
    /// First knot time (s).
    pub start: f64,
    /// Last knot time (s).
    pub end: f64,
    q: CubicHermite,
    v: CubicHermite,
    /// Inputs, rows in the trajectory's input order.
    inputs: Option<FirstOrderHold>,
    force_names: Vec<String>,
    forces: Option<FirstOrderHold>,
    impulse: Option<(Vec<String>, Vec<f64>)>,
}

impl Mode {
    /// The position spline (rows in [`Trajectory::q_names`] order).
    pub fn positions(&self) -> &CubicHermite {
        &self.q
    }

    /// The velocity spline (rows in [`Trajectory::v_names`] order).
    pub fn velocities(&self) -> &CubicHermite {
        &self.v
    }

    /// Knot times of the state.
    pub fn times(&self) -> &[f64] {
        self.q.times()
    }

    /// The inputs' first-order hold (rows in [`Trajectory::input_names`] order), if stored.
    pub fn inputs(&self) -> Option<&FirstOrderHold> {
        self.inputs.as_ref()
    }

    /// Names of the force channels (empty without forces).
    pub fn force_names(&self) -> &[String] {
        &self.force_names
    }

    /// The forces' first-order hold, if the file has forces for this mode.
    pub fn forces(&self) -> Option<&FirstOrderHold> {
        self.forces.as_ref()
    }

    /// The impulse at the mode's start (names, N s), if stored.
    pub fn impulse(&self) -> Option<(&[String], &[f64])> {
        self.impulse
            .as_ref()
            .map(|(n, v)| (n.as_slice(), v.as_slice()))
    }
}

/// Indices that map a trajectory's state rows to a model's coordinate order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StateMap {
    q_rows: Vec<usize>,
    v_rows: Vec<usize>,
}

impl StateMap {
    /// Number of positions (the model's nq).
    pub fn nq(&self) -> usize {
        self.q_rows.len()
    }

    /// Number of velocities (the model's nv).
    pub fn nv(&self) -> usize {
        self.v_rows.len()
    }

    /// Index in the mapped q of the trajectory's position row `row`, if mapped.
    pub fn q_position_of(&self, row: usize) -> Option<usize> {
        self.q_rows.iter().position(|&r| r == row)
    }
}

/// The state of a trajectory at one time, in a model's coordinate order (see [`StateMap`]).
#[derive(Debug, Clone, PartialEq)]
pub struct StateSample {
    /// Positions (nq). The quaternion entries are the spline's, not normalised.
    pub q: DVector<f64>,
    /// Time derivative of the positions (nq); for the quaternion the quaternion derivative.
    pub qdot: DVector<f64>,
    /// Second time derivative of the positions (nq).
    pub qddot: DVector<f64>,
    /// Velocities (nv).
    pub v: DVector<f64>,
    /// Time derivative of the velocities (nv).
    pub vdot: DVector<f64>,
}

impl StateSample {
    /// Zeros sized for `map`.
    pub fn new(map: &StateMap) -> Self {
        Self {
            q: DVector::zeros(map.nq()),
            qdot: DVector::zeros(map.nq()),
            qddot: DVector::zeros(map.nq()),
            v: DVector::zeros(map.nv()),
            vdot: DVector::zeros(map.nv()),
        }
    }
}

/// The quaternion rows and angular-velocity rows of a floating base.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FloatingBase {
    quaternion: [usize; 4],
    angular_velocity: [usize; 3],
}

/// Orientation of a floating base at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseOrientation {
    /// The spline's quaternion, normalised.
    pub quaternion: UnitQuaternion<f64>,
    /// Norm of the spline's quaternion before normalisation (1 at the knots).
    pub norm: f64,
    /// ω_W from the quaternion derivative rows (rad/s, world frame).
    pub angular_velocity: Vector3<f64>,
    /// ω̇_W from the quaternion's second derivative, 2 vec(q̈ ⊗ q̄) / |q|² (rad/s², world
    /// frame; exact for a unit quaternion).
    pub angular_acceleration: Vector3<f64>,
}

/// ω_W = 2 vec(q̇ ⊗ q̄) / |q|² for a (not necessarily unit) quaternion q and its derivative.
///
/// For q = n u with |u| = 1 this is exactly 2 vec(u̇ ⊗ ū): the change of the norm only adds a
/// scalar part.
pub fn angular_velocity_world(q: &Quaternion<f64>, qdot: &Quaternion<f64>) -> Vector3<f64> {
    let w = (qdot * q.conjugate()) * (2.0 / q.norm_squared());
    w.imag()
}

/// A reference trajectory loaded from the project's format.
#[derive(Debug, Clone)]
pub struct Trajectory {
    /// The file it was read from (or a label), used in error messages.
    origin: String,
    name: String,
    robot: String,
    q_names: Vec<String>,
    v_names: Vec<String>,
    input_names: Vec<String>,
    modes: Vec<Mode>,
    switch_times: Vec<f64>,
    impact_times: Vec<f64>,
    periodic: Option<(f64, Vec<(usize, f64)>)>,
}

/// Rows of `block` reordered to `order` (every name present exactly once).
fn reorder(
    block_names: &[String],
    rows: &[Vec<f64>],
    order: &[String],
    knots: usize,
    what: &str,
) -> Result<DMatrix<f64>, String> {
    if rows.len() != block_names.len() {
        return Err(format!(
            "{what}: {} names but {} rows",
            block_names.len(),
            rows.len()
        ));
    }
    let mut m = DMatrix::zeros(order.len(), knots);
    let mut missing = Vec::new();
    for (i, name) in order.iter().enumerate() {
        let Some(r) = block_names.iter().position(|n| n == name) else {
            missing.push(name.as_str());
            continue;
        };
        if rows[r].len() != knots {
            return Err(format!(
                "{what}: row `{name}` has {} values for {knots} knot times",
                rows[r].len()
            ));
        }
        for (k, &x) in rows[r].iter().enumerate() {
            m[(i, k)] = x;
        }
    }
    if !missing.is_empty() {
        return Err(format!("{what}: no row for {}", missing.join(", ")));
    }
    if block_names.len() != order.len() {
        let extra: Vec<&str> = block_names
            .iter()
            .filter(|n| !order.contains(n))
            .map(String::as_str)
            .collect();
        return Err(format!(
            "{what}: rows {} are not in the first mode",
            extra.join(", ")
        ));
    }
    Ok(m)
}

fn unique(names: &[String], what: &str) -> Result<(), String> {
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(format!("{what}: name `{n}` appears twice"));
        }
    }
    Ok(())
}

fn hermite(
    block: &HermiteBlock,
    order: &[String],
    times: &[f64],
    what: &str,
) -> Result<CubicHermite, String> {
    unique(&block.names, what)?;
    let n = times.len();
    let values = reorder(&block.names, &block.values, order, n, what)?;
    let slopes = reorder(
        &block.names,
        &block.derivatives,
        order,
        n,
        &format!("{what} derivatives"),
    )?;
    CubicHermite::new(times.to_vec(), values, slopes).map_err(|e| format!("{what}: {e}"))
}

fn hold(
    block: &SampledBlock,
    order: &[String],
    mode: &ModeSpec,
    what: &str,
) -> Result<FirstOrderHold, String> {
    unique(&block.names, what)?;
    let (t0, t1) = (mode.times[0], mode.times[mode.times.len() - 1]);
    if block.times.first().is_some_and(|&t| t < t0) || block.times.last().is_some_and(|&t| t > t1) {
        return Err(format!(
            "{what}: knot times leave the mode's interval [{t0}, {t1}]"
        ));
    }
    let values = reorder(&block.names, &block.values, order, block.times.len(), what)?;
    FirstOrderHold::new(block.times.clone(), values).map_err(|e| format!("{what}: {e}"))
}

impl Trajectory {
    /// Reads and checks a trajectory file.
    pub fn load(path: &Path) -> Result<Self, ReferenceError> {
        let file = TrajectoryFile::read(path)?;
        Self::from_file(&file, &path.display().to_string())
    }

    /// Builds a trajectory from parsed file contents; `origin` names the file in errors.
    pub fn from_file(file: &TrajectoryFile, origin: &str) -> Result<Self, ReferenceError> {
        Self::build(file, origin).map_err(|message| ReferenceError::Invalid {
            file: origin.to_string(),
            message,
        })
    }

    fn build(file: &TrajectoryFile, origin: &str) -> Result<Self, String> {
        let first = file.modes.first().ok_or("the file has no modes")?;
        let q_names = first.q.names.clone();
        let v_names = first.v.names.clone();
        let input_names = first
            .inputs
            .as_ref()
            .map(|b| b.names.clone())
            .unwrap_or_default();
        let mut modes = Vec::with_capacity(file.modes.len());
        for (i, m) in file.modes.iter().enumerate() {
            let what = format!("mode {i} (`{}`)", m.name);
            let q = hermite(&m.q, &q_names, &m.times, &format!("{what} q"))?;
            let v = hermite(&m.v, &v_names, &m.times, &format!("{what} v"))?;
            let inputs = match (&m.inputs, input_names.is_empty()) {
                (Some(b), false) => Some(hold(b, &input_names, m, &format!("{what} inputs"))?),
                (None, true) => None,
                _ => {
                    return Err(format!(
                        "{what}: inputs must be given in every mode or none"
                    ))
                }
            };
            let forces = match &m.forces {
                Some(b) => Some(hold(b, &b.names, m, &format!("{what} forces"))?),
                None => None,
            };
            let impulse = match &m.impulse {
                Some(b) if b.names.len() != b.values.len() => {
                    return Err(format!(
                        "{what}: impulse has {} names and {} values",
                        b.names.len(),
                        b.values.len()
                    ))
                }
                Some(b) => Some((b.names.clone(), b.values.clone())),
                None => None,
            };
            modes.push(Mode {
                name: m.name.clone(),
                contacts: m.contacts.clone(),
                impact_at_start: m.impact_at_start,
                start: q.start_time(),
                end: q.end_time(),
                q,
                v,
                inputs,
                force_names: m
                    .forces
                    .as_ref()
                    .map(|b| b.names.clone())
                    .unwrap_or_default(),
                forces,
                impulse,
            });
        }
        // Modes are contiguous; the recorded switch and impact times are their boundaries.
        for w in modes.windows(2) {
            if w[0].end != w[1].start {
                return Err(format!(
                    "mode `{}` ends at {} but mode `{}` starts at {}",
                    w[0].name, w[0].end, w[1].name, w[1].start
                ));
            }
        }
        let switches: Vec<f64> = modes[1..].iter().map(|m| m.start).collect();
        if switches != file.switch_times {
            return Err(format!(
                "switch_times {:?} are not the mode boundaries {switches:?}",
                file.switch_times
            ));
        }
        let impacts: Vec<f64> = modes[1..]
            .iter()
            .filter(|m| m.impact_at_start)
            .map(|m| m.start)
            .collect();
        if impacts != file.impact_times {
            return Err(format!(
                "impact_times {:?} are not the starts of the modes with impact_at_start {impacts:?}",
                file.impact_times
            ));
        }
        if modes[0].impact_at_start {
            return Err("the first mode cannot start with an impact".into());
        }
        let periodic = match &file.periodic {
            None => None,
            Some(p) => {
                let duration = modes[modes.len() - 1].end - modes[0].start;
                if !(p.period.is_finite() && p.period > 0.0) || (p.period - duration).abs() > 1e-12
                {
                    return Err(format!(
                        "periodic.period {} is not the trajectory's duration {duration}",
                        p.period
                    ));
                }
                let o = &p.position_offsets;
                if o.names.len() != o.values.len() {
                    return Err(
                        "periodic.position_offsets: names and values differ in length".into(),
                    );
                }
                let mut offsets = Vec::new();
                for (n, &x) in o.names.iter().zip(&o.values) {
                    let row = q_names.iter().position(|q| q == n).ok_or_else(|| {
                        format!("periodic.position_offsets: `{n}` is not a position row")
                    })?;
                    offsets.push((row, x));
                }
                Some((p.period, offsets))
            }
        };
        Ok(Self {
            origin: origin.to_string(),
            name: file.name.clone(),
            robot: file.robot.clone(),
            q_names,
            v_names,
            input_names,
            modes,
            switch_times: switches,
            impact_times: impacts,
            periodic,
        })
    }

    /// The file (or label) the trajectory came from.
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// Short name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The robot file whose coordinate names the rows use.
    pub fn robot(&self) -> &str {
        &self.robot
    }

    /// Position coordinate names (the row order of every mode's position spline).
    pub fn q_names(&self) -> &[String] {
        &self.q_names
    }

    /// Velocity coordinate names.
    pub fn v_names(&self) -> &[String] {
        &self.v_names
    }

    /// Input names (empty without inputs).
    pub fn input_names(&self) -> &[String] {
        &self.input_names
    }

    /// The modes in time order.
    pub fn modes(&self) -> &[Mode] {
        &self.modes
    }

    /// First knot time (s).
    pub fn start_time(&self) -> f64 {
        self.modes[0].start
    }

    /// Last knot time (s).
    pub fn end_time(&self) -> f64 {
        self.modes[self.modes.len() - 1].end
    }

    /// Mode boundaries (s).
    pub fn switch_times(&self) -> &[f64] {
        &self.switch_times
    }

    /// Switch times with an impact (s): the nominal impact times.
    pub fn impact_times(&self) -> &[f64] {
        &self.impact_times
    }

    /// The period and per-period position offsets `(row, offset)`, if periodic.
    pub fn periodic(&self) -> Option<(f64, &[(usize, f64)])> {
        self.periodic.as_ref().map(|(p, o)| (*p, o.as_slice()))
    }

    /// Index of the mode at `t`: the last mode starting at or before `t` (the first before the
    /// start).
    pub fn mode_index(&self, t: f64) -> usize {
        self.switch_times.partition_point(|&s| s <= t)
    }

    /// The mode at `t` (see [`Self::mode_index`]).
    pub fn mode_at(&self, t: f64) -> &Mode {
        &self.modes[self.mode_index(t)]
    }

    /// The state row called `name` (positions are searched first).
    pub fn coordinate(&self, name: &str) -> Result<Coordinate, ReferenceError> {
        if let Some(row) = self.q_names.iter().position(|n| n == name) {
            return Ok(Coordinate {
                part: Part::Position,
                row,
            });
        }
        if let Some(row) = self.v_names.iter().position(|n| n == name) {
            return Ok(Coordinate {
                part: Part::Velocity,
                row,
            });
        }
        Err(ReferenceError::MissingCoordinates {
            trajectory: self.origin.clone(),
            names: vec![name.to_string()],
        })
    }

    /// One state row at `t` in the mode at `t`.
    pub fn eval(&self, c: Coordinate, t: f64) -> Sample {
        self.eval_in_mode(self.mode_index(t), c, t)
    }

    /// One state row at `t` in mode `mode` (clamped to that mode's interval).
    pub fn eval_in_mode(&self, mode: usize, c: Coordinate, t: f64) -> Sample {
        let m = &self.modes[mode];
        match c.part {
            Part::Position => m.q.eval(c.row, t),
            Part::Velocity => m.v.eval(c.row, t),
        }
    }

    /// Value and derivatives of the row called `name` at `t` (a name lookup per call; use
    /// [`Self::coordinate`] and [`Self::eval`] in a loop).
    pub fn eval_named(&self, name: &str, t: f64) -> Result<Sample, ReferenceError> {
        Ok(self.eval(self.coordinate(name)?, t))
    }

    /// The map from this trajectory's rows to the coordinate order `q_names`, `v_names`; the
    /// error lists every name the trajectory lacks.
    pub fn state_map(
        &self,
        q_names: &[String],
        v_names: &[String],
    ) -> Result<StateMap, ReferenceError> {
        let mut missing = Vec::new();
        let mut find = |have: &[String], want: &[String]| -> Vec<usize> {
            want.iter()
                .filter_map(|w| {
                    let p = have.iter().position(|h| h == w);
                    if p.is_none() {
                        missing.push(w.clone());
                    }
                    p
                })
                .collect()
        };
        let q_rows = find(&self.q_names, q_names);
        let v_rows = find(&self.v_names, v_names);
        if !missing.is_empty() {
            return Err(ReferenceError::MissingCoordinates {
                trajectory: self.origin.clone(),
                names: missing,
            });
        }
        Ok(StateMap { q_rows, v_rows })
    }

    /// [`Self::state_map`] to a model's coordinates.
    pub fn state_map_for(&self, model: &Model) -> Result<StateMap, ReferenceError> {
        self.state_map(&model.q_names, &model.v_names)
    }

    /// The state at `t` (mode at `t`) in the order of `map`.
    pub fn eval_state(&self, map: &StateMap, t: f64, out: &mut StateSample) {
        self.eval_state_in_mode(self.mode_index(t), map, t, out);
    }

    /// The state at `t` evaluated in mode `mode` (clamped to its interval).
    pub fn eval_state_in_mode(&self, mode: usize, map: &StateMap, t: f64, out: &mut StateSample) {
        let m = &self.modes[mode];
        m.q.eval_channels(
            t,
            &map.q_rows,
            out.q.as_mut_slice(),
            out.qdot.as_mut_slice(),
            out.qddot.as_mut_slice(),
        );
        m.v.eval_channels_rate(
            t,
            &map.v_rows,
            out.v.as_mut_slice(),
            out.vdot.as_mut_slice(),
        );
    }

    /// The map from this trajectory's inputs to the order `names`; the error lists the missing.
    pub fn input_map(&self, names: &[String]) -> Result<Vec<usize>, ReferenceError> {
        let missing: Vec<String> = names
            .iter()
            .filter(|n| !self.input_names.contains(n))
            .cloned()
            .collect();
        if !missing.is_empty() {
            return Err(ReferenceError::MissingCoordinates {
                trajectory: self.origin.clone(),
                names: missing,
            });
        }
        Ok(names
            .iter()
            .filter_map(|n| self.input_names.iter().position(|i| i == n))
            .collect())
    }

    /// The inputs at `t` (first-order hold of the mode at `t`) in the order of `map` (from
    /// [`Self::input_map`]) into `out`. Zeros if the file has no inputs.
    pub fn eval_inputs(&self, map: &[usize], t: f64, out: &mut [f64]) {
        debug_assert_eq!(map.len(), out.len());
        match &self.mode_at(t).inputs {
            Some(h) => {
                for (o, &c) in out.iter_mut().zip(map) {
                    *o = h.eval(c, t).0;
                }
            }
            None => out.fill(0.0),
        }
    }

    /// The rows of a floating base (`base_qw..base_qz`, `base_wx..base_wz`).
    pub fn floating_base(&self) -> Result<FloatingBase, ReferenceError> {
        let names: Vec<String> = BASE_QUATERNION
            .iter()
            .chain(BASE_ANGULAR_VELOCITY.iter())
            .map(|s| s.to_string())
            .collect();
        let map = self.state_map(&names[..4], &names[4..])?;
        Ok(FloatingBase {
            quaternion: [map.q_rows[0], map.q_rows[1], map.q_rows[2], map.q_rows[3]],
            angular_velocity: [map.v_rows[0], map.v_rows[1], map.v_rows[2]],
        })
    }

    /// The stored angular velocity rows `base_wx..base_wz` at `t` (world frame).
    pub fn base_angular_velocity_rows(&self, fb: &FloatingBase, t: f64) -> Vector3<f64> {
        let m = self.mode_at(t);
        Vector3::from_fn(|i, _| m.v.eval(fb.angular_velocity[i], t).y)
    }

    /// The base orientation at `t` (mode at `t`) from the quaternion rows.
    pub fn base_orientation(&self, fb: &FloatingBase, t: f64) -> BaseOrientation {
        self.base_orientation_in_mode(self.mode_index(t), fb, t)
    }

    /// The base orientation at `t` in mode `mode`.
    pub fn base_orientation_in_mode(
        &self,
        mode: usize,
        fb: &FloatingBase,
        t: f64,
    ) -> BaseOrientation {
        let m = &self.modes[mode];
        let s: [Sample; 4] = std::array::from_fn(|i| m.q.eval(fb.quaternion[i], t));
        let q = Quaternion::new(s[0].y, s[1].y, s[2].y, s[3].y);
        let qd = Quaternion::new(s[0].ydot, s[1].ydot, s[2].ydot, s[3].ydot);
        let qdd = Quaternion::new(s[0].yddot, s[1].yddot, s[2].yddot, s[3].yddot);
        let n2 = q.norm_squared();
        BaseOrientation {
            quaternion: UnitQuaternion::from_quaternion(q),
            norm: n2.sqrt(),
            angular_velocity: angular_velocity_world(&q, &qd),
            angular_acceleration: ((qdd * q.conjugate()) * (2.0 / n2)).imag(),
        }
    }
}
