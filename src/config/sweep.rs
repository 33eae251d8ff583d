//! Sweep files (`ctl sweep SWEEP.toml`): the schema of a parameter study and its checks.
//!
//! Implements the file format of the sweep issue: a base task (relative to the sweep file),
//! parameters addressed by `--set` paths with `values = [...]` or `linspace = [start, stop, n]`,
//! `trials` per cell with seeds `seed + trial`, fixed `set` overrides, metrics as dotted paths into
//! `summary.json`, a success criterion, normalised metrics and an optional `[heatmap]`. Problems
//! are located like every other config (`file:line:col`, unknown keys rejected). Whether a
//! parameter path exists in the task is decided by loading the task (the `sweep` module), which
//! reports it at the parameter's line through [`SweepConfig::error_at`].
//!
//! ```toml
//! name = "rabbit_impact"                    # default: the file's stem
//! task = "../tasks/rabbit_walk.toml"
//! trials = 2                                # per cell (default 1)
//! seed = 0                                  # trial k runs with sim.seed = seed + k
//! log = "failures"                          # "none" | "failures" (default) | "all"
//! set = { duration = 0.2 }                  # fixed overrides (dotted keys; "a[0].b" = .. indexes)
//! metrics = ["controller.osc_tick.p50_us", "max_penetration"]
//! success = 'ending == "completed"'         # or "controller.success", 'max_penetration < 1e-3'
//! normalize = ["max_penetration"]
//!
//! [[parameters]]
//! path = "controller.osc.impact_mode"
//! values = ["invariant", "default"]
//!
//! [[parameters]]
//! path = "controller.osc.swing_foot_vz_perturbation"
//! linspace = [0.0, 0.1, 3]
//!
//! [heatmap]
//! x = "controller.osc.swing_foot_vz_perturbation"
//! y = "controller.osc.impact_mode"
//! value = "max_penetration"
//! ```

use super::check::Checker;
use super::document::{kp, At, Document, Issue, KeyPath};
use super::error::{ConfigError, ConfigErrors};
use super::loader::join_normalized;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// When a run's MCAP log is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SweepLog {
    /// Never.
    None,
    /// Failed runs are re-run with logging into `DIR/logs/<cell>-<trial>/` (runs are
    /// deterministic given task, overrides and seed).
    #[default]
    Failures,
    /// Every run is logged.
    All,
}

/// One swept parameter as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepParameterFile {
    /// A `--set` path into the task (`world.mu`, `controller.osc.impact_window`).
    pub path: String,
    /// The values, any TOML values.
    #[serde(default)]
    pub values: Option<Vec<toml::Value>>,
    /// `[start, stop, n]`: n evenly spaced numbers, both ends included.
    #[serde(default)]
    pub linspace: Option<[f64; 3]>,
}

/// `[heatmap]`: one PNG of `value` over the `x` by `y` parameter grid.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HeatmapConfig {
    /// Parameter path on the horizontal axis.
    pub x: String,
    /// Parameter path on the vertical axis.
    pub y: String,
    /// Metric shown (a metric, or `<metric>_normalized` for a normalised one).
    pub value: String,
}

/// The sweep file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    #[serde(default)]
    name: Option<String>,
    task: PathBuf,
    #[serde(default)]
    parameters: Vec<SweepParameterFile>,
    #[serde(default = "one")]
    trials: u32,
    #[serde(default)]
    seed: u64,
    #[serde(default)]
    log: SweepLog,
    #[serde(default)]
    set: toml::Table,
    #[serde(default)]
    metrics: Vec<String>,
    #[serde(default)]
    success: Option<String>,
    #[serde(default)]
    normalize: Vec<String>,
    #[serde(default)]
    heatmap: Option<HeatmapConfig>,
    #[serde(default)]
    description: Option<String>,
}

fn one() -> u32 {
    1
}

/// A swept parameter with its values expanded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepParameter {
    /// The `--set` path.
    pub path: String,
    /// Its values, in order.
    pub values: Vec<toml::Value>,
}

/// How a run's success is decided from its `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SuccessCriterion {
    /// A dotted path to a boolean (`controller.success`); missing or not a boolean: failure.
    Path(String),
    /// `path OP value`, value a TOML literal; `==`, `!=` for any value, `<`, `<=`, `>`, `>=`
    /// for numbers. A missing path is a failure.
    Compare {
        /// Dotted path.
        path: String,
        /// The operator as written.
        op: String,
        /// The literal compared with.
        value: serde_json::Value,
    },
}

/// Operators of a comparison, longest first so `<=` is not read as `<`.
const OPS: [&str; 6] = ["==", "!=", "<=", ">=", "<", ">"];

impl SuccessCriterion {
    /// Parses `path` or `path OP literal` (OP one of `==`, `!=`, `<`, `<=`, `>`, `>=`).
    pub fn parse(text: &str) -> Result<Self, String> {
        let found = text.char_indices().find_map(|(i, _)| {
            OPS.iter()
                .find(|op| text[i..].starts_with(**op))
                .map(|op| (i, *op))
        });
        let Some((i, op)) = found else {
            let path = text.trim();
            check_dotted(path)?;
            return Ok(Self::Path(path.to_owned()));
        };
        let path = text[..i].trim();
        check_dotted(path)?;
        let lit = text[i + op.len()..].trim();
        let value = toml::from_str::<toml::Table>(&format!("v = {lit}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .and_then(|v| serde_json::to_value(v).ok())
            .ok_or_else(|| {
                format!("`{lit}` is not a literal (a quoted string, number or boolean)")
            })?;
        if !matches!(op, "==" | "!=") && !value.is_number() {
            return Err(format!("`{op}` compares numbers; `{lit}` is not one"));
        }
        Ok(Self::Compare {
            path: path.to_owned(),
            op: op.to_owned(),
            value,
        })
    }

    /// True if the run described by `summary` succeeded.
    pub fn judge(&self, summary: &serde_json::Value) -> bool {
        match self {
            Self::Path(p) => lookup(summary, p).and_then(|v| v.as_bool()) == Some(true),
            Self::Compare { path, op, value } => {
                let Some(got) = lookup(summary, path) else {
                    return false;
                };
                let numbers = got.as_f64().zip(value.as_f64());
                let equal = match numbers {
                    Some((a, b)) => a == b,
                    None => got == value,
                };
                match (op.as_str(), numbers) {
                    ("==", _) => equal,
                    ("!=", _) => !equal,
                    ("<", Some((a, b))) => a < b,
                    ("<=", Some((a, b))) => a <= b,
                    (">", Some((a, b))) => a > b,
                    (">=", Some((a, b))) => a >= b,
                    _ => false,
                }
            }
        }
    }
}

impl std::fmt::Display for SuccessCriterion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Path(p) => write!(f, "{p}"),
            Self::Compare { path, op, value } => write!(f, "{path} {op} {value}"),
        }
    }
}

/// The value at dotted `path` in a JSON value (`controller.osc_tick.p50_us`).
pub fn lookup<'a>(v: &'a serde_json::Value, path: &str) -> Option<&'a serde_json::Value> {
    path.split('.').try_fold(v, |v, k| match v {
        serde_json::Value::Object(m) => m.get(k),
        serde_json::Value::Array(a) => k.parse::<usize>().ok().and_then(|i| a.get(i)),
        _ => None,
    })
}

fn check_dotted(path: &str) -> Result<(), String> {
    if path.is_empty()
        || path
            .split('.')
            .any(|s| s.trim().is_empty() || s != s.trim())
    {
        return Err(format!(
            "`{path}` is not a dotted path like `controller.input_cost`"
        ));
    }
    Ok(())
}

/// A checked sweep file.
#[derive(Debug, Clone)]
pub struct SweepConfig {
    /// The sweep file as given.
    pub file: PathBuf,
    /// Its text (copied into the output folder).
    pub text: Arc<str>,
    /// Name (default: the file's stem).
    pub name: String,
    /// The base task, relative to the working directory (resolved from the sweep file).
    pub task: PathBuf,
    /// The task path as written in the sweep file.
    pub task_as_written: String,
    /// Parameters in order; the first varies slowest.
    pub parameters: Vec<SweepParameter>,
    /// Trials per cell.
    pub trials: u32,
    /// Base seed.
    pub seed: u64,
    /// When runs are logged.
    pub log: SweepLog,
    /// Fixed overrides `(path, TOML value text)`, flattened from `set`, sorted by path.
    pub set: Vec<(String, String)>,
    /// Metrics (dotted paths into summary.json).
    pub metrics: Vec<String>,
    /// Success criterion (default `ending == "completed"`).
    pub success: SuccessCriterion,
    /// Metrics that get a `<metric>_normalized` column.
    pub normalize: Vec<String>,
    /// The heatmap, if asked for.
    pub heatmap: Option<HeatmapConfig>,
    /// Where each parameter's path and values are written (for errors found later).
    locations: Vec<(ConfigError, Vec<ConfigError>)>,
    /// Where `set` is written.
    set_location: ConfigError,
}

impl SweepConfig {
    /// An error located at parameter `index`'s path (`value: None`) or at its `value`-th value
    /// (the `linspace` entry for a linspace parameter), with the sweep file's text attached.
    pub fn error_at(
        &self,
        index: usize,
        value: Option<usize>,
        message: impl Into<String>,
        expected: Option<String>,
    ) -> ConfigErrors {
        let (path, values) = &self.locations[index];
        let mut e = value
            .and_then(|v| values.get(v).or(values.first()))
            .unwrap_or(path)
            .clone();
        e.message = message.into();
        e.expected = expected;
        let mut out = ConfigErrors {
            errors: vec![e],
            sources: Default::default(),
        };
        out.sources.insert(self.file.clone(), self.text.clone());
        out
    }

    /// An error located at `set`.
    pub fn error_at_set(
        &self,
        message: impl Into<String>,
        expected: Option<String>,
    ) -> ConfigErrors {
        let mut e = self.set_location.clone();
        e.message = message.into();
        e.expected = expected;
        let mut out = ConfigErrors {
            errors: vec![e],
            sources: Default::default(),
        };
        out.sources.insert(self.file.clone(), self.text.clone());
        out
    }
}

/// `n` evenly spaced numbers from `start` to `stop`, both included exactly; interior points
/// are rounded to 12 significant digits (so `linspace(0, 0.1, 11)` gives 0.03, not
/// 0.030000000000000002).
pub fn linspace(start: f64, stop: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![start],
        _ => (0..n)
            .map(|i| {
                if i == 0 {
                    return start;
                }
                if i == n - 1 {
                    return stop;
                }
                let t = i as f64 / (n - 1) as f64;
                let x = start * (1.0 - t) + stop * t;
                let scale = start.abs().max(stop.abs());
                // Snap values that are zero up to rounding, then keep 12 significant digits.
                if x.abs() <= 1e-12 * scale {
                    0.0
                } else {
                    format!("{x:.11e}").parse().unwrap_or(x)
                }
            })
            .collect(),
    }
}

/// The task keys that name a file; in a sweep file they are relative to the sweep file.
pub const FILE_KEYS: [&str; 3] = ["robot", "controller_robot", "gains"];

/// A `set` or parameter value for `path` with a file reference ([`FILE_KEYS`]) made relative
/// to the sweep file's folder `dir`, as `task` is; other values as given.
fn sweep_file_value(dir: &Path, path: &str, v: toml::Value) -> toml::Value {
    match v {
        toml::Value::String(rel) if FILE_KEYS.contains(&path) => {
            toml::Value::String(join_normalized(dir, Path::new(&rel)).display().to_string())
        }
        other => other,
    }
}

/// Flattens nested tables of `set` into dotted paths (arrays and scalars are values). A quoted
/// key with an array index (`"world.objects[0].mu"`) is a `--set` path as written, since
/// nested tables cannot index an array; any other key with special characters is one key.
fn flatten(prefix: &str, t: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
    for (k, v) in t {
        let needs_quotes = !k
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
        let indexed_path = k.contains('[') && super::overrides::check_path(k).is_ok();
        let key = if needs_quotes && !indexed_path {
            format!("\"{k}\"")
        } else {
            k.clone()
        };
        let path = if prefix.is_empty() {
            key
        } else {
            format!("{prefix}.{key}")
        };
        match v {
            toml::Value::Table(inner) if !inner.is_empty() => flatten(&path, inner, out),
            other => out.push((path, other.clone())),
        }
    }
}

/// A TOML value as the text of a `--set` value (strings quoted, floats round-trip).
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(x) => {
            let s = format!("{x:?}");
            if s.contains(['.', 'e', 'n', 'i']) {
                s
            } else {
                format!("{s}.0")
            }
        }
        other => other.to_string(),
    }
}

/// Checks a sweep file (see the module docs).
pub(crate) fn check(doc: &Document) -> (Option<SweepConfig>, Vec<ConfigError>) {
    let decoded = doc.decode::<SweepFile>();
    let mut issues = decoded.issues;
    let Some(f) = decoded.value else {
        return (None, issues.iter().map(|i| doc.locate(i)).collect());
    };
    let mut c = Checker::new(decoded.poisoned);
    let task = join_normalized(&doc.dir, &f.task);
    if !c.is_poisoned(&kp!["task"]) && !task.is_file() {
        c.value(
            kp!["task"],
            format!("task file `{}` not found", task.display()),
            "a task file, relative to the sweep file",
        );
    }
    if f.trials == 0 {
        c.value(kp!["trials"], "trials = 0", "at least 1 trial per cell");
    }
    let mut parameters = Vec::new();
    let mut locations = Vec::new();
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    for (i, p) in f.parameters.iter().enumerate() {
        let at = kp!["parameters", i];
        if let Err(e) = super::overrides::check_path(&p.path) {
            c.value(at.join("path"), e, "a `--set` path like `world.mu`");
        }
        if let Some(j) = seen.insert(p.path.trim().to_owned(), i) {
            c.value(
                at.join("path"),
                format!(
                    "parameter `{}` is swept twice (also parameters[{j}])",
                    p.path
                ),
                "each path once",
            );
        }
        if p.path.trim() == "sim.seed" {
            c.value(
                at.join("path"),
                "sim.seed is set from `seed` and the trial number",
                "`seed` and `trials` instead",
            );
        }
        let values = match (&p.values, &p.linspace) {
            (Some(v), None) => {
                if v.is_empty() {
                    c.value(
                        at.join("values"),
                        "values = [] is empty",
                        "at least one value",
                    );
                }
                v.clone()
            }
            (None, Some([a, b, n])) => {
                let path = at.join("linspace");
                if !a.is_finite() || !b.is_finite() {
                    c.value(
                        path.clone(),
                        format!("linspace start {a} or stop {b} is not finite"),
                        "finite numbers",
                    );
                }
                if *n < 1.0 || n.fract() != 0.0 || *n > 1e6 {
                    c.value(
                        path,
                        format!("linspace count n = {n}"),
                        "`[start, stop, n]` with a whole number n >= 1",
                    );
                    Vec::new()
                } else {
                    linspace(*a, *b, *n as usize)
                        .into_iter()
                        .map(toml::Value::Float)
                        .collect()
                }
            }
            (Some(_), Some(_)) => {
                c.value(
                    at.clone(),
                    "both `values` and `linspace`",
                    "one of `values = [...]` or `linspace = [start, stop, n]`",
                );
                Vec::new()
            }
            (None, None) => {
                c.value(
                    at.clone(),
                    format!("parameter `{}` has no values", p.path),
                    "`values = [...]` or `linspace = [start, stop, n]`",
                );
                Vec::new()
            }
        };
        let locate = |path: KeyPath| {
            doc.locate(&Issue {
                path,
                at: At::Value,
                message: String::new(),
                expected: None,
            })
        };
        let value_locs = if p.values.is_some() {
            (0..values.len())
                .map(|j| locate(at.join("values").join(j)))
                .collect()
        } else {
            vec![locate(at.join("linspace"))]
        };
        locations.push((locate(at.join("path")), value_locs));
        let path = p.path.trim().to_owned();
        let values = values
            .into_iter()
            .map(|v| sweep_file_value(&doc.dir, &path, v))
            .collect();
        parameters.push(SweepParameter { path, values });
    }
    // No [[parameters]]: one cell, i.e. `trials` seeded repetitions of the task (with `set`).
    let mut flat = Vec::new();
    flatten("", &f.set, &mut flat);
    // File references in `set` are relative to the sweep file, like `task` (a `--set` path is
    // relative to the current folder, so they are rewritten from the sweep file's folder).
    let mut set: Vec<(String, String)> = flat
        .into_iter()
        .map(|(k, v)| {
            let text = value_text(&sweep_file_value(&doc.dir, &k, v));
            (k, text)
        })
        .collect();
    set.sort();
    for (k, _) in &set {
        if let Err(e) = super::overrides::check_path(k) {
            c.value(kp!["set"], e, "dotted keys like `world.mu`");
        }
        if seen.contains_key(k) {
            c.value(
                kp!["set"],
                format!("`{k}` is both swept and fixed by `set`"),
                "each path either in [[parameters]] or in `set`",
            );
        }
        if k == "sim.seed" {
            c.value(
                kp!["set"],
                "sim.seed is set from `seed` and the trial number",
                "`seed` instead",
            );
        }
    }
    for (i, m) in f.metrics.iter().enumerate() {
        if let Err(e) = check_dotted(m) {
            c.value(kp!["metrics", i], e, "a dotted path into summary.json");
        }
    }
    for (i, m) in f.normalize.iter().enumerate() {
        if !f.metrics.contains(m) {
            c.value(
                kp!["normalize", i],
                format!("`{m}` is not one of `metrics`"),
                "a metric listed in `metrics`",
            );
        }
    }
    let success = match &f.success {
        None => SuccessCriterion::Compare {
            path: "ending".into(),
            op: "==".into(),
            value: serde_json::Value::String("completed".into()),
        },
        Some(s) => match SuccessCriterion::parse(s) {
            Ok(s) => s,
            Err(e) => {
                c.value(
                    kp!["success"],
                    e,
                    "a path to a boolean or `path == \"value\"`",
                );
                SuccessCriterion::Path(String::new())
            }
        },
    };
    if let Some(h) = &f.heatmap {
        for (key, p) in [("x", &h.x), ("y", &h.y)] {
            if !seen.contains_key(p) {
                c.value(
                    kp!["heatmap", key],
                    format!("`{p}` is not a swept parameter"),
                    "one of the [[parameters]] paths",
                );
            }
        }
        if h.x == h.y {
            c.value(
                kp!["heatmap", "y"],
                "x and y are the same",
                "two parameters",
            );
        }
        let normalized = f
            .normalize
            .iter()
            .any(|m| h.value == format!("{m}_normalized"));
        if !f.metrics.contains(&h.value) && !normalized {
            c.value(
                kp!["heatmap", "value"],
                format!("`{}` is not one of `metrics`", h.value),
                "a metric, or `<metric>_normalized` for one in `normalize`",
            );
        }
    }
    let name = f.name.clone().unwrap_or_else(|| {
        doc.file
            .file_stem()
            .map_or("sweep".into(), |s| s.to_string_lossy().into_owned())
    });
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
    {
        c.value(
            kp!["name"],
            format!("name `{name}` cannot be a folder name"),
            "letters, digits, `_`, `-` and `.`",
        );
    }
    issues.extend(c.into_issues());
    let errors: Vec<ConfigError> = issues.iter().map(|i| doc.locate(i)).collect();
    if !errors.is_empty() {
        return (None, errors);
    }
    let _ = &f.description;
    let set_location = doc.locate(&Issue {
        path: kp!["set"],
        at: At::Value,
        message: String::new(),
        expected: None,
    });
    (
        Some(SweepConfig {
            file: doc.file.clone(),
            text: doc.text.clone(),
            name,
            task,
            task_as_written: f.task.display().to_string(),
            parameters,
            trials: f.trials,
            seed: f.seed,
            log: f.log,
            set,
            metrics: f.metrics,
            success,
            normalize: f.normalize,
            heatmap: f.heatmap,
            locations,
            set_location,
        }),
        errors,
    )
}

/// Loads and checks a sweep file (not the task it names: see `sweep::Plan`).
pub fn load_sweep(path: impl AsRef<Path>) -> Result<SweepConfig, ConfigErrors> {
    let path = path.as_ref();
    let doc = Document::read(path)?;
    let (value, errors) = check(&doc);
    match value {
        Some(v) => Ok(v),
        None => {
            let mut out = ConfigErrors {
                errors,
                sources: Default::default(),
            };
            out.sort();
            out.sources.insert(doc.file.clone(), doc.text.clone());
            Err(out)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linspace_has_exact_endpoints_and_even_steps() {
        let v = linspace(-0.025, 0.025, 11);
        assert_eq!(v.len(), 11);
        assert_eq!(v[0].to_bits(), (-0.025f64).to_bits());
        assert_eq!(v[10].to_bits(), 0.025f64.to_bits());
        assert_eq!(v[5], 0.0);
        for w in v.windows(2) {
            assert!((w[1] - w[0] - 0.005).abs() < 1e-12, "{v:?}");
        }
        let t = linspace(0.0, 0.1, 11);
        assert_eq!(t[3], 0.03);
        assert_eq!(t[10], 0.1);
        assert_eq!(linspace(2.0, 3.0, 1), vec![2.0]);
        assert!(linspace(0.0, 1.0, 0).is_empty());
        assert_eq!(linspace(1.0, 0.0, 3), vec![1.0, 0.5, 0.0]);
    }

    #[test]
    fn success_criteria_parse_and_judge() {
        let s = serde_json::json!({"ending": "completed", "controller": {"success": true, "n": 3}});
        let c = SuccessCriterion::parse("ending == \"completed\"").expect("parses");
        assert!(c.judge(&s));
        assert!(!SuccessCriterion::parse("ending != \"completed\"")
            .expect("parses")
            .judge(&s));
        assert!(SuccessCriterion::parse("controller.success")
            .expect("parses")
            .judge(&s));
        assert!(SuccessCriterion::parse("controller.n == 3.0")
            .expect("parses")
            .judge(&s));
        assert!(!SuccessCriterion::parse("controller.missing")
            .expect("parses")
            .judge(&s));
        assert!(SuccessCriterion::parse("controller.n < 3.5")
            .expect("parses")
            .judge(&s));
        assert!(!SuccessCriterion::parse("controller.n >= 4")
            .expect("parses")
            .judge(&s));
        assert!(SuccessCriterion::parse("controller.n <= 3")
            .expect("parses")
            .judge(&s));
        assert!(SuccessCriterion::parse("ending < \"x\"").is_err());
        assert!(SuccessCriterion::parse("a..b").is_err());
        assert!(SuccessCriterion::parse("ending == completed").is_err());
    }

    /// The sorted `--set` paths and values of a sweep file's `set = {...}` line.
    fn flattened(set_line: &str) -> Vec<(String, String)> {
        let t: toml::Table = toml::from_str(set_line).expect("toml");
        let mut flat = Vec::new();
        flatten("", t["set"].as_table().expect("table"), &mut flat);
        let mut out: Vec<(String, String)> =
            flat.into_iter().map(|(k, v)| (k, value_text(&v))).collect();
        out.sort();
        out
    }

    #[test]
    fn set_tables_flatten_to_dotted_paths() {
        let pairs = |v: &[(&str, &str)]| -> Vec<(String, String)> {
            v.iter()
                .map(|(k, x)| (k.to_string(), x.to_string()))
                .collect()
        };
        assert_eq!(
            flattened(
                "set = { duration = 0.5, controller.osc.w_lambda = 1e-5, world.name = \"a\" }"
            ),
            pairs(&[
                ("controller.osc.w_lambda", "1e-5"),
                ("duration", "0.5"),
                ("world.name", "\"a\""),
            ])
        );
        // An indexed path in a quoted key stays a path; other quoted keys stay one key.
        assert_eq!(
            flattened(
                "set = { \"world.objects[0].mu\" = 0.8, world.\"a b\" = 1, initial.\"x.y\" = 2 }"
            ),
            pairs(&[
                ("initial.\"x.y\"", "2"),
                ("world.\"a b\"", "1"),
                ("world.objects[0].mu", "0.8"),
            ])
        );
        assert_eq!(value_text(&toml::Value::Float(2.0)), "2.0");
        assert_eq!(value_text(&toml::Value::Integer(2)), "2");
    }

    /// A robot file in a sweep's `set` is relative to the sweep file (as `task` is), whatever
    /// the current folder, and it is the file the run then loads.
    #[test]
    fn set_file_paths_are_relative_to_the_sweep_file() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let sweep = load_sweep(root.join("sweeps/fig4_10_down_jump_controller_model.toml"))
            .expect("the sweep loads");
        let (_, robot) = sweep
            .set
            .iter()
            .find(|(k, _)| k == "robot")
            .expect("robot is set");
        let toml::Value::String(path) = super::super::overrides::parse_value(robot) else {
            panic!("a string: {robot}");
        };
        let path = Path::new(&path);
        assert!(path.is_file(), "{}", path.display());
        assert_eq!(
            path.canonicalize().unwrap(),
            root.join("robots/cassie_fixed_springs.toml")
                .canonicalize()
                .unwrap()
        );
    }

    /// A swept gains file is relative to the sweep file as well; other string parameters are
    /// left as written.
    #[test]
    fn parameter_file_paths_are_relative_to_the_sweep_file() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let dir = tempfile::tempdir().expect("temp dir");
        std::fs::create_dir(dir.path().join("studies")).expect("mkdir");
        let task = root.join("tasks/tray_rotate.toml");
        let file = dir.path().join("studies/g.toml");
        std::fs::write(
            &file,
            format!(
                "task = {task:?}\nmetrics = [\"controller.tray.final_position_error\"]\n\
                 success = \"controller.tray.success\"\n\n[[parameters]]\npath = \"gains\"\n\
                 values = [\"../gains/a.toml\"]\n\n[[parameters]]\npath = \"name\"\n\
                 values = [\"../gains/a.toml\"]\n"
            ),
        )
        .expect("write");
        let sweep = load_sweep(&file).expect("the sweep loads");
        let gains = &sweep.parameters[0].values[0];
        assert_eq!(
            gains.as_str().map(Path::new),
            Some(dir.path().join("gains/a.toml").as_path()),
            "{gains}"
        );
        assert_eq!(
            sweep.parameters[1].values[0].as_str(),
            Some("../gains/a.toml")
        );
    }
}
