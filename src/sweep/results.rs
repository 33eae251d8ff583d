//! Per-run result files (`runs/<cell>-<trial>.json`: the run's parameters, overrides and full
//! summary) and `results.csv`, rebuilt from them: one row per run in run order with columns
//! `run, cell, <parameters...>, trial, seed, success, <metrics...>, <metric>_normalized...,
//! wall_time_s` (wall time last, the only column that differs between identical runs).
//! A `<metric>_normalized` column divides by the largest magnitude of the metric over the
//! successful runs of the table (Diss. Fig. 4.10 normalises J_u so that the largest is 1 and
//! leaves failures out, whose costs saturate the metric); over all runs if none succeeded.

use super::{Definition, RunSpec};
use crate::config::lookup;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One run's result file.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunRecord {
    /// Run index.
    pub run: usize,
    /// Cell index.
    pub cell: usize,
    /// Trial in the cell.
    pub trial: u32,
    /// `sim.seed`.
    pub seed: u64,
    /// Parameter values by path, in parameter order.
    pub params: Vec<(String, toml::Value)>,
    /// All `--set` overrides of the run (reproduce with `ctl run TASK --set ...`).
    pub overrides: Vec<(String, String)>,
    /// Wall time of loading and running (s).
    pub wall_time: f64,
    /// `summary.json` of the run, if it ran.
    pub summary: Option<serde_json::Value>,
    /// Why it did not run (task could not be loaded or assembled).
    pub error: Option<String>,
}

/// Path of run `r`'s result file under `dir`.
pub fn record_path(dir: &Path, def: &Definition, r: &RunSpec) -> PathBuf {
    dir.join("runs").join(format!("{}.json", def.run_name(r)))
}

/// Writes `text` to `path` atomically (a temporary file in the same folder, then a rename).
pub fn write_atomic(path: &Path, text: &[u8]) -> std::io::Result<()> {
    let name = path
        .file_name()
        .map_or("file".into(), |n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(".{name}.tmp{}", std::process::id()));
    std::fs::write(&tmp, text)?;
    std::fs::rename(&tmp, path)
}

/// Writes a run's result file.
pub fn write_record(path: &Path, rec: &RunRecord) -> std::io::Result<()> {
    let json = serde_json::to_string_pretty(rec).map_err(std::io::Error::other)?;
    write_atomic(path, (json + "\n").as_bytes())
}

/// Reads a run's result file (None if absent or unreadable).
pub fn read_record(path: &Path) -> Option<RunRecord> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

/// Every result file of `def` present under `dir`, in run order.
pub fn read_all(dir: &Path, def: &Definition) -> Vec<RunRecord> {
    (0..def.runs())
        .filter_map(|i| read_record(&record_path(dir, def, &def.run(i))))
        .filter(|r| r.run < def.runs())
        .collect()
}

/// True if the run succeeded by `def`'s criterion (a run without summary failed).
pub fn success(def: &Definition, rec: &RunRecord) -> bool {
    rec.summary
        .as_ref()
        .is_some_and(|s| def.tables.success.judge(s))
}

/// A metric's value in a run as a number, if it is one (booleans count as 0/1).
pub fn number(rec: &RunRecord, metric: &str) -> Option<f64> {
    let v = lookup(rec.summary.as_ref()?, metric)?;
    v.as_f64()
        .or_else(|| v.as_bool().map(|b| f64::from(u8::from(b))))
        .filter(|x| x.is_finite())
}

/// Largest magnitude of `metric` over the successful runs of `recs` (over all runs if none
/// succeeded), if any is non-zero.
pub fn normalizer(def: &Definition, recs: &[RunRecord], metric: &str) -> Option<f64> {
    let largest = |ok_only: bool| {
        recs.iter()
            .filter(|r| !ok_only || success(def, r))
            .filter_map(|r| number(r, metric))
            .fold(0.0f64, |a, x| a.max(x.abs()))
    };
    let m = match largest(true) {
        m if m > 0.0 => m,
        _ => largest(false),
    };
    (m > 0.0).then_some(m)
}

/// A CSV field (quoted when it holds a comma, quote or newline).
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_owned()
    }
}

fn float(x: f64) -> String {
    format!("{x:?}")
}

fn toml_cell(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(x) => float(*x),
        other => other.to_string(),
    }
}

fn json_cell(v: Option<&serde_json::Value>) -> String {
    match v {
        None | Some(serde_json::Value::Null) => String::new(),
        Some(serde_json::Value::String(s)) => s.clone(),
        Some(serde_json::Value::Number(n)) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.to_string(),
            (_, Some(u)) => u.to_string(),
            _ => n.as_f64().map(float).unwrap_or_default(),
        },
        Some(other) => other.to_string(),
    }
}

/// `results.csv` for `recs` (which must be in run order).
pub fn csv(def: &Definition, recs: &[RunRecord]) -> String {
    let t = &def.tables;
    let mut header: Vec<String> = vec!["run".into(), "cell".into()];
    header.extend(def.parameters.iter().map(|p| p.path.clone()));
    header.extend(["trial", "seed", "success"].map(String::from));
    header.extend(t.metrics.iter().cloned());
    header.extend(t.normalize.iter().map(|m| format!("{m}_normalized")));
    header.push("wall_time_s".into());
    let norms: Vec<Option<f64>> = t
        .normalize
        .iter()
        .map(|m| normalizer(def, recs, m))
        .collect();
    let mut out = header
        .iter()
        .map(|h| field(h))
        .collect::<Vec<_>>()
        .join(",");
    out.push('\n');
    for r in recs {
        let mut row: Vec<String> = vec![r.run.to_string(), r.cell.to_string()];
        let values = def.cell_values(r.cell);
        for (p, &j) in def.parameters.iter().zip(&values) {
            row.push(p.values.get(j).map(toml_cell).unwrap_or_default());
        }
        row.push(r.trial.to_string());
        row.push(r.seed.to_string());
        row.push(success(def, r).to_string());
        for m in &t.metrics {
            row.push(json_cell(r.summary.as_ref().and_then(|s| lookup(s, m))));
        }
        for (m, n) in t.normalize.iter().zip(&norms) {
            row.push(match (number(r, m), n) {
                (Some(x), Some(n)) => float(x / n),
                _ => String::new(),
            });
        }
        row.push(format!("{:.6}", r.wall_time));
        out.push_str(&row.iter().map(|c| field(c)).collect::<Vec<_>>().join(","));
        out.push('\n');
    }
    out
}

/// Metrics that no run's summary has (probably misspelt).
pub fn missing_metrics(def: &Definition, recs: &[RunRecord]) -> Vec<String> {
    if recs.iter().all(|r| r.summary.is_none()) {
        return Vec::new();
    }
    def.tables
        .metrics
        .iter()
        .filter(|m| {
            !recs
                .iter()
                .any(|r| r.summary.as_ref().and_then(|s| lookup(s, m)).is_some())
        })
        .cloned()
        .collect()
}
