//! The project's trajectory file format (`tasks/trajectories/*.json`, documented in
//! `tasks/trajectories/README.md`): serde types, reading with errors that name the file, and
//! writing with one data row per line.
//!
//! A file is a list of modes (contact phases). Each mode has its knot times, the state knots as
//! rows by coordinate name (`q` and `v`, each with `values` and their time `derivatives`, the
//! slopes of the cubic Hermite spline), and optionally inputs and contact forces (first-order
//! hold, own knot times) and the impulse applied at the mode's start. The mode boundaries are
//! listed in `switch_times`, those with an impact in `impact_times`. Numbers are written with
//! the shortest representation that parses back to the same `f64`.

use super::ReferenceError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The value of the `format` field.
pub const FORMAT: &str = "ctl-trajectory";
/// The format version this code reads and writes.
pub const VERSION: u32 = 1;

/// A whole trajectory file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectoryFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// Short name (`rabbit_walk`).
    pub name: String,
    /// The robot file (`robots/<robot>.toml`) whose coordinate names the rows use.
    pub robot: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Where the numbers come from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<Source>,
    /// Mode boundaries (s): the first knot time of every mode after the first.
    pub switch_times: Vec<f64>,
    /// The switch times at which an impact happens (modes with `impact_at_start`).
    pub impact_times: Vec<f64>,
    /// Present when the trajectory repeats (a periodic gait).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub periodic: Option<Periodic>,
    /// The modes in time order; consecutive modes share their boundary time.
    pub modes: Vec<ModeSpec>,
}

/// Origin and licence of converted numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Source {
    /// `owner/name` of the repository.
    pub repository: String,
    /// Branch.
    pub branch: String,
    /// Commit of the branch tip the file was taken from.
    pub commit: String,
    /// Path of the original file in the repository.
    pub path: String,
    /// Git blob id of the original file, if known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub git_blob: Option<String>,
    /// SPDX licence of the original.
    pub license: String,
    /// The model the original's coordinates refer to.
    #[serde(default)]
    pub model: String,
    /// The file this one was converted from.
    #[serde(default)]
    pub converted_from: String,
    /// Metadata stored in the original (name, description, datetime, git commit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub metadata: Option<serde_json::Value>,
}

/// The periodic repetition of a trajectory: after each `period` the state repeats, except
/// positions that advance by a fixed offset (forward progress of a gait).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Periodic {
    /// Duration of one period (s): last knot time minus first.
    pub period: f64,
    /// Position coordinates that advance by `value` each period (end minus start).
    pub position_offsets: NamedValues,
}

/// Values by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NamedValues {
    /// Names.
    pub names: Vec<String>,
    /// One value per name.
    pub values: Vec<f64>,
}

/// One mode (contact phase).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModeSpec {
    /// State name (`left_stance`, `crouch`, ...).
    pub name: String,
    /// Contact points (names of the robot file's `[[contacts]]`) active in this mode.
    #[serde(default)]
    pub contacts: Vec<String>,
    /// True when the mode starts with an impact (velocities jump at its first knot).
    #[serde(default)]
    pub impact_at_start: bool,
    /// Knot times (s) of the state, strictly increasing.
    pub times: Vec<f64>,
    /// Position rows.
    pub q: HermiteBlock,
    /// Velocity rows.
    pub v: HermiteBlock,
    /// Actuator inputs (N m), first-order hold.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inputs: Option<SampledBlock>,
    /// Contact and constraint forces (N), first-order hold.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub forces: Option<SampledBlock>,
    /// Impulses (N s) applied at the mode's first knot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub impulse: Option<NamedValues>,
}

/// Rows of a cubic Hermite spline: `values[i][k]` is coordinate `names[i]` at knot `k`,
/// `derivatives[i][k]` its time derivative there.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HermiteBlock {
    /// Coordinate names, one per row.
    pub names: Vec<String>,
    /// Knot values, rows by name, one column per knot time.
    pub values: Vec<Vec<f64>>,
    /// Knot time derivatives, same shape. For the floating-base quaternion rows
    /// (`base_qw..base_qz`) this is the quaternion's time derivative, not ω.
    pub derivatives: Vec<Vec<f64>>,
}

/// Rows sampled at their own knot times, interpolated by a first-order hold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SampledBlock {
    /// Channel names, one per row.
    pub names: Vec<String>,
    /// Knot times (s), strictly increasing, within the mode.
    pub times: Vec<f64>,
    /// Values, rows by name, one column per knot time.
    pub values: Vec<Vec<f64>>,
}

impl TrajectoryFile {
    /// Parses a file's text; `file` names it in errors.
    pub fn from_json(text: &str, file: &str) -> Result<Self, ReferenceError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let parsed: Self = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            ReferenceError::Parse {
                file: file.to_string(),
                message: if path.is_empty() || path == "." {
                    inner.to_string()
                } else {
                    format!("at `{path}`: {inner}")
                },
            }
        })?;
        if parsed.format != FORMAT || parsed.version != VERSION {
            return Err(ReferenceError::Parse {
                file: file.to_string(),
                message: format!(
                    "format `{}` version {} (expected `{FORMAT}` version {VERSION})",
                    parsed.format, parsed.version
                ),
            });
        }
        Ok(parsed)
    }

    /// Reads and parses a file.
    pub fn read(path: &Path) -> Result<Self, ReferenceError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ReferenceError::Io {
            file: file.clone(),
            source,
        })?;
        Self::from_json(&text, &file)
    }

    /// The file's text: pretty JSON with every array of numbers or strings on one line.
    pub fn to_json(&self) -> String {
        // Serialising these structs cannot fail (no maps with non-string keys). Non-finite
        // numbers would be written as null; `Trajectory::from_file` rejects them first.
        let pretty = serde_json::to_string_pretty(self).unwrap_or_default();
        let mut text = inline_scalar_arrays(&pretty);
        text.push('\n');
        text
    }

    /// Writes [`Self::to_json`] to `path`.
    pub fn write(&self, path: &Path) -> Result<(), ReferenceError> {
        std::fs::write(path, self.to_json()).map_err(|source| ReferenceError::Io {
            file: path.display().to_string(),
            source,
        })
    }
}

/// Joins every pretty-printed array whose elements are all scalars onto one line.
fn inline_scalar_arrays(pretty: &str) -> String {
    let lines: Vec<&str> = pretty.lines().collect();
    let mut out = String::with_capacity(pretty.len());
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i];
        if line.ends_with('[') {
            // Find the closing line and check that nothing in between opens a container.
            let mut j = i + 1;
            let mut scalars = true;
            while j < lines.len() {
                let t = lines[j].trim();
                if t == "]" || t == "]," {
                    break;
                }
                if t.ends_with('[') || t.ends_with('{') {
                    scalars = false;
                    break;
                }
                j += 1;
            }
            if scalars && j < lines.len() {
                out.push_str(line);
                let items: Vec<&str> = lines[i + 1..j].iter().map(|l| l.trim()).collect();
                out.push_str(&items.join(" "));
                out.push_str(lines[j].trim());
                out.push('\n');
                i = j + 1;
                continue;
            }
        }
        out.push_str(line);
        out.push('\n');
        i += 1;
    }
    out.pop();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inline_keeps_json_equal_and_puts_rows_on_one_line() {
        let v = serde_json::json!({"a": [1.5, -0.0, 3e-300], "b": [[1, 2], [3]], "c": {"d": ["x", "y"]}, "e": []});
        let pretty = serde_json::to_string_pretty(&v).unwrap();
        let text = inline_scalar_arrays(&pretty);
        let back: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(back, v);
        assert!(text.contains("\"a\": [1.5, -0.0, 3e-300]"), "{text}");
        assert!(text.contains("[1, 2],"), "{text}");
        assert!(text.contains("\"d\": [\"x\", \"y\"]"), "{text}");
    }

    #[test]
    fn parse_errors_name_the_file_and_the_field() {
        let e = TrajectoryFile::from_json("{\"format\": 3}", "x.json").unwrap_err();
        let s = e.to_string();
        assert!(s.starts_with("x.json:"), "{s}");
        assert!(s.contains("format"), "{s}");
        let e = TrajectoryFile::from_json("not json", "y.json").unwrap_err();
        assert!(e.to_string().starts_with("y.json:"), "{e}");
    }
}
