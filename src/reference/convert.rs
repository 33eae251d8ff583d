//! Conversion of a decoded dairlib DIRCON trajectory (the JSON layout of the shared reference
//! data: `trajectories.<block>.{datatypes, time, data}`, rows = datatypes) into the project's
//! format ([`TrajectoryFile`]). Used by `ctl convert-trajectory IN.json OUT.json`.
//!
//! What is taken, per mode K (every `state_trajK`): the knot times; the state rows split into
//! positions and velocities by name (velocities are `<joint>dot` and `base_w*`, `base_v*`),
//! with the rows of `state_derivative_trajK` as their derivatives; the knots of `input_traj`
//! that lie in the mode's interval (a boundary knot belongs to both modes); `force_varsK`; and
//! `impulse_varsK`. Every number is copied unchanged. Rows are matched by name, never by index.
//! Collocation forces and slacks, `decision_vars` and `mirror_matrix` are not converted.
//!
//! Derived: a mode starts with an impact when the velocities jump at its first knot (more than
//! [`IMPACT_JUMP`]); the trajectory is periodic when its last state equals its first, except
//! horizontal positions (`planar_x`, `base_x`, `base_y`) that become per-period offsets.
//!
//! Mode names, contacts and force names come from the recognised layouts (five-link walking:
//! left stance, right stance, left stance, as dairlib's FSM {0, 1, 0} with the left foot active
//! in state 0; Cassie jumps: crouch, flight, land with the 14 / 2 / 14 forces of
//! `run_dircon_jumping.cc`); other files get `mode_K`, no contacts and the stored force labels.

use super::format::{
    HermiteBlock, ModeSpec, NamedValues, Periodic, SampledBlock, Source, TrajectoryFile, FORMAT,
    VERSION,
};
use super::ReferenceError;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Velocity jump (max over rows, in the rows' units) above which a mode boundary is an impact.
pub const IMPACT_JUMP: f64 = 1e-6;
/// Tolerance for "the last state equals the first" in the periodicity test.
pub const PERIODIC_TOL: f64 = 1e-9;
/// Positions that may advance over a period of a periodic trajectory.
const PROGRESS_COORDINATES: [&str; 3] = ["planar_x", "base_x", "base_y"];

/// Choices the input file does not contain.
#[derive(Debug, Clone, Default)]
pub struct ConvertOptions {
    /// Name of the converted trajectory.
    pub name: String,
    /// Mode names replacing the recognised or default ones (one per mode).
    pub mode_names: Option<Vec<String>>,
    /// Robot file name replacing the recognised one.
    pub robot: Option<String>,
}

#[derive(Debug, Deserialize)]
struct DairlibFile {
    #[serde(default)]
    source: Option<DairlibSource>,
    #[serde(default)]
    robot: String,
    #[serde(default)]
    metadata: Option<serde_json::Value>,
    trajectories: BTreeMap<String, Block>,
}

#[derive(Debug, Deserialize)]
struct DairlibSource {
    repository: String,
    branch: String,
    branch_tip_commit: String,
    path: String,
    #[serde(default)]
    git_blob: Option<String>,
    license: String,
}

#[derive(Debug, Deserialize)]
struct Block {
    datatypes: Vec<String>,
    time: Vec<f64>,
    data: Vec<Vec<f64>>,
}

impl Block {
    /// Checks that `data` is datatypes x time.
    fn check(&self, name: &str) -> Result<(), String> {
        if self.data.len() != self.datatypes.len() {
            return Err(format!(
                "block `{name}` has {} datatypes but {} data rows",
                self.datatypes.len(),
                self.data.len()
            ));
        }
        if let Some((i, r)) = self
            .data
            .iter()
            .enumerate()
            .find(|(_, r)| r.len() != self.time.len())
        {
            return Err(format!(
                "block `{name}`: row `{}` has {} values for {} time points",
                self.datatypes[i],
                r.len(),
                self.time.len()
            ));
        }
        Ok(())
    }

    /// The row called `label`.
    fn row(&self, label: &str, name: &str) -> Result<&Vec<f64>, String> {
        self.datatypes
            .iter()
            .position(|d| d == label)
            .map(|i| &self.data[i])
            .ok_or_else(|| format!("block `{name}` has no row `{label}`"))
    }
}

/// True for a velocity coordinate name of a Drake state vector.
fn is_velocity(name: &str) -> bool {
    name.ends_with("dot") || name.starts_with("base_w") || name.starts_with("base_v")
}

/// Recognised layouts.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Layout {
    FiveLinkWalk,
    CassieJump,
    Other,
}

struct ModeInfo {
    name: String,
    contacts: Vec<String>,
    /// Names for the force (and impulse) vector of this mode, if known.
    forces: Option<Vec<String>>,
}

fn cassie_toe_forces() -> Vec<String> {
    let mut v = Vec::new();
    for point in [
        "toe_left_front",
        "toe_left_rear",
        "toe_right_front",
        "toe_right_rear",
    ] {
        for axis in ["x", "y", "z"] {
            v.push(format!("{point}_{axis}"));
        }
    }
    v.push("achilles_left".into());
    v.push("achilles_right".into());
    v
}

fn layout_modes(layout: Layout, n: usize) -> Vec<ModeInfo> {
    let s = |x: &str| x.to_string();
    match layout {
        Layout::FiveLinkWalk => ["left", "right", "left"]
            .iter()
            .map(|leg| ModeInfo {
                name: format!("{leg}_stance"),
                contacts: vec![format!("{leg}_foot")],
                forces: Some(vec![format!("{leg}_foot_x"), format!("{leg}_foot_z")]),
            })
            .collect(),
        Layout::CassieJump => {
            let toes = vec![
                s("toe_left_front"),
                s("toe_left_rear"),
                s("toe_right_front"),
                s("toe_right_rear"),
            ];
            vec![
                ModeInfo {
                    name: s("crouch"),
                    contacts: toes.clone(),
                    forces: Some(cassie_toe_forces()),
                },
                ModeInfo {
                    name: s("flight"),
                    contacts: vec![],
                    forces: Some(vec![s("achilles_left"), s("achilles_right")]),
                },
                ModeInfo {
                    name: s("land"),
                    contacts: toes,
                    forces: Some(cassie_toe_forces()),
                },
            ]
        }
        Layout::Other => (0..n)
            .map(|k| ModeInfo {
                name: format!("mode_{k}"),
                contacts: vec![],
                forces: None,
            })
            .collect(),
    }
}

/// Converts the text of a decoded dairlib trajectory file; `file` names it in errors.
pub fn convert_dairlib(
    text: &str,
    file: &str,
    options: &ConvertOptions,
) -> Result<TrajectoryFile, ReferenceError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    let parsed: DairlibFile = serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        ReferenceError::Parse {
            file: file.to_string(),
            message: format!(
                "not a decoded dairlib trajectory file (at `{path}`: {})",
                e.into_inner()
            ),
        }
    })?;
    convert(&parsed, file, options).map_err(|message| ReferenceError::Invalid {
        file: file.to_string(),
        message,
    })
}

/// Reads and converts a decoded dairlib trajectory file.
pub fn convert_dairlib_file(
    path: &Path,
    options: &ConvertOptions,
) -> Result<TrajectoryFile, ReferenceError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ReferenceError::Io {
        file: file.clone(),
        source,
    })?;
    convert_dairlib(&text, &file, options)
}

fn block<'a>(f: &'a DairlibFile, name: &str) -> Result<&'a Block, String> {
    let b = f
        .trajectories
        .get(name)
        .ok_or_else(|| format!("no block `{name}`"))?;
    b.check(name)?;
    Ok(b)
}

fn convert(
    f: &DairlibFile,
    file: &str,
    options: &ConvertOptions,
) -> Result<TrajectoryFile, String> {
    let n_modes = (0..)
        .take_while(|k| f.trajectories.contains_key(&format!("state_traj{k}")))
        .count();
    if n_modes == 0 {
        return Err("no block `state_traj0`: not a DIRCON trajectory".into());
    }

    // Coordinate names from the first mode: positions, then velocities.
    let s0 = block(f, "state_traj0")?;
    let split = s0
        .datatypes
        .iter()
        .position(|n| is_velocity(n))
        .ok_or("state_traj0 has no velocity rows")?;
    let (q_names, v_names) = s0.datatypes.split_at(split);
    if let Some(n) = v_names.iter().find(|n| !is_velocity(n)) {
        return Err(format!(
            "state_traj0: position row `{n}` after the first velocity row"
        ));
    }

    // Recognise the layout from names and force sizes.
    let force_len = |k: usize| {
        f.trajectories
            .get(&format!("force_vars{k}"))
            .map_or(0, |b| b.datatypes.len())
    };
    let layout = if n_modes == 3 && q_names.iter().any(|n| n == "planar_x") {
        Layout::FiveLinkWalk
    } else if n_modes == 3
        && q_names.iter().any(|n| n == "base_qw")
        && (force_len(0), force_len(1), force_len(2)) == (14, 2, 14)
    {
        Layout::CassieJump
    } else {
        Layout::Other
    };
    let mut info = layout_modes(layout, n_modes);
    if let Some(names) = &options.mode_names {
        if names.len() != n_modes {
            return Err(format!(
                "{} mode names given for {n_modes} modes",
                names.len()
            ));
        }
        for (i, n) in info.iter_mut().zip(names) {
            i.name = n.clone();
        }
    }

    let inputs = match f.trajectories.get("input_traj") {
        Some(b) => {
            b.check("input_traj")?;
            Some(b)
        }
        None => None,
    };

    let mut modes: Vec<ModeSpec> = Vec::with_capacity(n_modes);
    for (k, mi) in info.iter().enumerate() {
        let sname = format!("state_traj{k}");
        let dname = format!("state_derivative_traj{k}");
        let s = block(f, &sname)?;
        let d = block(f, &dname)?;
        if d.time != s.time {
            return Err(format!("`{dname}` and `{sname}` have different times"));
        }
        if s.time.len() < 2 {
            return Err(format!("`{sname}` has {} knots (needs 2)", s.time.len()));
        }
        let rows = |names: &[String], b: &Block, bname: &str| -> Result<Vec<Vec<f64>>, String> {
            names.iter().map(|n| b.row(n, bname).cloned()).collect()
        };
        let hermite = |names: &[String]| -> Result<HermiteBlock, String> {
            Ok(HermiteBlock {
                names: names.to_vec(),
                values: rows(names, s, &sname)?,
                derivatives: rows(names, d, &dname)?,
            })
        };
        let (t0, t1) = (s.time[0], s.time[s.time.len() - 1]);

        // Inputs: the knots of input_traj inside this mode's interval.
        let mode_inputs = match inputs {
            Some(u) => {
                let idx: Vec<usize> = (0..u.time.len())
                    .filter(|&i| u.time[i] >= t0 && u.time[i] <= t1)
                    .collect();
                if idx.len() < 2 {
                    return Err(format!(
                        "input_traj has {} knots in mode {k} [{t0}, {t1}]",
                        idx.len()
                    ));
                }
                Some(SampledBlock {
                    names: u.datatypes.clone(),
                    times: idx.iter().map(|&i| u.time[i]).collect(),
                    values: u
                        .data
                        .iter()
                        .map(|r| idx.iter().map(|&i| r[i]).collect())
                        .collect(),
                })
            }
            None => None,
        };

        // Forces and impulse, named by the layout when the sizes agree.
        let name_forces = |labels: &[String]| -> Vec<String> {
            match &mi.forces {
                Some(n) if n.len() == labels.len() => n.clone(),
                _ => labels.to_vec(),
            }
        };
        let forces = match f.trajectories.get(&format!("force_vars{k}")) {
            Some(b) if b.time.len() >= 2 => {
                b.check(&format!("force_vars{k}"))?;
                Some(SampledBlock {
                    names: name_forces(&b.datatypes),
                    times: b.time.clone(),
                    values: b.data.clone(),
                })
            }
            _ => None,
        };
        let impulse = match f.trajectories.get(&format!("impulse_vars{k}")) {
            Some(b) if k > 0 => {
                b.check(&format!("impulse_vars{k}"))?;
                if b.time.len() != 1 || b.time[0] != t0 {
                    return Err(format!(
                        "impulse_vars{k} is not a single value at the mode's start {t0}"
                    ));
                }
                Some(NamedValues {
                    names: name_forces(&b.datatypes),
                    values: b.data.iter().map(|r| r[0]).collect(),
                })
            }
            _ => None,
        };

        modes.push(ModeSpec {
            name: mi.name.clone(),
            contacts: mi.contacts.clone(),
            impact_at_start: false,
            times: s.time.clone(),
            q: hermite(q_names)?,
            v: hermite(v_names)?,
            inputs: mode_inputs,
            forces,
            impulse,
        });
    }

    // Impacts: velocity jumps at the mode boundaries.
    for k in 1..n_modes {
        let (prev, next) = (&modes[k - 1], &modes[k]);
        let last = prev.times.len() - 1;
        let jump = prev
            .v
            .values
            .iter()
            .zip(&next.v.values)
            .map(|(a, b)| (a[last] - b[0]).abs())
            .fold(0.0, f64::max);
        modes[k].impact_at_start = jump > IMPACT_JUMP;
    }
    let switch_times: Vec<f64> = modes[1..].iter().map(|m| m.times[0]).collect();
    let impact_times: Vec<f64> = modes[1..]
        .iter()
        .filter(|m| m.impact_at_start)
        .map(|m| m.times[0])
        .collect();

    let periodic = periodicity(&modes);
    let robot = options.robot.clone().unwrap_or_else(|| {
        match layout {
            Layout::FiveLinkWalk => "five_link",
            Layout::CassieJump => "cassie_fixed_springs",
            Layout::Other => "",
        }
        .to_string()
    });
    let what = match layout {
        Layout::FiveLinkWalk => {
            "Five-link biped (Rabbit) periodic walking gait, one stride: left stance, right stance, left stance"
        }
        Layout::CassieJump => "Cassie jump on the rigid-spring model: crouch, flight, land",
        Layout::Other => "DIRCON trajectory",
    };
    let source_file = Path::new(file)
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| file.to_string());
    Ok(TrajectoryFile {
        format: FORMAT.into(),
        version: VERSION,
        name: options.name.clone(),
        robot,
        description: format!(
            "{what}. DIRCON solution from DAIRLab/dairlib, converted by `ctl convert-trajectory` \
             (numbers unchanged; cubic Hermite state per mode, first-order-hold inputs and forces)."
        ),
        source: f.source.as_ref().map(|s| Source {
            repository: s.repository.clone(),
            branch: s.branch.clone(),
            commit: s.branch_tip_commit.clone(),
            path: s.path.clone(),
            git_blob: s.git_blob.clone(),
            license: s.license.clone(),
            model: f.robot.clone(),
            converted_from: source_file,
            metadata: f.metadata.clone(),
        }),
        switch_times,
        impact_times,
        periodic,
        modes,
    })
}

/// The periodic block when the last state equals the first up to forward progress.
fn periodicity(modes: &[ModeSpec]) -> Option<Periodic> {
    let (first, last) = (&modes[0], &modes[modes.len() - 1]);
    let n = last.times.len() - 1;
    let vel_equal = last
        .v
        .values
        .iter()
        .zip(&first.v.values)
        .all(|(a, b)| (a[n] - b[0]).abs() <= PERIODIC_TOL);
    if !vel_equal {
        return None;
    }
    let mut names = Vec::new();
    let mut values = Vec::new();
    for (i, name) in first.q.names.iter().enumerate() {
        let d = last.q.values[i][n] - first.q.values[i][0];
        if d.abs() <= PERIODIC_TOL {
            continue;
        }
        if !PROGRESS_COORDINATES.contains(&name.as_str()) {
            return None;
        }
        names.push(name.clone());
        values.push(d);
    }
    Some(Periodic {
        period: last.times[n] - first.times[0],
        position_offsets: NamedValues { names, values },
    })
}
