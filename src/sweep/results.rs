//! Per-run result files (`runs/<cell>-<trial>.json`: the run's parameters, overrides and full
//! summary) and `results.csv`, rebuilt from them: one row per run in run order with columns
//! `run, cell, <parameters...>, trial, seed, success, <metrics...>, <metric>_normalized...,
//! wall_time_s` (wall time last, the only column that differs between identical runs).
//! A `<metric>_normalized` column divides by the largest magnitude of the metric over the
//! successful runs of the table (Diss. Fig. 4.10 normalises J_u so that the largest is 1 and
//! leaves failures out, whose costs saturate the metric); over all runs if none succeeded.
//!
//! `cells.csv`: one row per cell with its parameter values, trials, successes, the success rate
//! and its 95 % Wilson score interval, so that rates from a few trials (a sweep's 20 against a
//! paper's 10) are compared with their uncertainty rather than as bare percentages; the sweep's
//! `summary.json` holds the same per cell and over all runs, for scripts.

use super::{Definition, RunSpec};
use crate::config::lookup;
use crate::config::SweepParameter;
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

/// One CSV line (with its newline) of `cells`.
fn line(cells: &[String]) -> String {
    let mut l = cells.iter().map(|c| field(c)).collect::<Vec<_>>().join(",");
    l.push('\n');
    l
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
    let mut out = line(&header);
    for r in recs {
        let mut row: Vec<String> = vec![r.run.to_string(), r.cell.to_string()];
        for (_, v, _) in cell_params(def, r.cell) {
            row.push(v.map(toml_cell).unwrap_or_default());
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
        out.push_str(&line(&row));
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

/// A cell's success count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CellRate {
    /// Cell index.
    pub cell: usize,
    /// Runs of the cell in the table.
    pub trials: usize,
    /// Of those, successful by the sweep's criterion.
    pub succeeded: usize,
}

impl CellRate {
    /// Success rate (0..1), if the cell has runs.
    pub fn rate(&self) -> Option<f64> {
        (self.trials > 0).then(|| self.succeeded as f64 / self.trials as f64)
    }

    /// The 95 % Wilson score interval of the rate, if the cell has runs.
    pub fn interval(&self) -> Option<(f64, f64)> {
        wilson_interval(self.succeeded, self.trials, 1.959_963_984_540_054)
    }
}

/// Wilson score interval of a binomial proportion: `k` successes of `n` trials at `z` standard
/// deviations (1.96 for 95 %). Unlike the normal approximation p ± z√(p(1−p)/n) it stays in
/// [0, 1] and is not empty at k = 0 or k = n. None for n = 0.
pub fn wilson_interval(k: usize, n: usize, z: f64) -> Option<(f64, f64)> {
    if n == 0 {
        return None;
    }
    let (k, n) = (k.min(n) as f64, n as f64);
    let p = k / n;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    Some(((centre - half).max(0.0), (centre + half).min(1.0)))
}

/// Each parameter of `def` with its value in `cell` and that value's index.
fn cell_params(
    def: &Definition,
    cell: usize,
) -> impl Iterator<Item = (&SweepParameter, Option<&toml::Value>, usize)> {
    def.parameters
        .iter()
        .zip(def.cell_values(cell))
        .map(|(p, j)| (p, p.values.get(j), j))
}

/// Success counts of every cell that has a run in `recs`, in cell order.
pub fn cell_rates(def: &Definition, recs: &[RunRecord]) -> Vec<CellRate> {
    let mut rates: Vec<CellRate> = (0..def.cells())
        .map(|cell| CellRate {
            cell,
            trials: 0,
            succeeded: 0,
        })
        .collect();
    for r in recs {
        if let Some(c) = rates.get_mut(r.cell) {
            c.trials += 1;
            c.succeeded += usize::from(success(def, r));
        }
    }
    rates.retain(|c| c.trials > 0);
    rates
}

/// `cells.csv` for the cells' success counts `rates` ([`cell_rates`]): `cell, <parameters...>,
/// trials, succeeded, success_rate, success_ci95_low, success_ci95_high`.
pub fn cells_csv(def: &Definition, rates: &[CellRate]) -> String {
    let mut header: Vec<String> = vec!["cell".into()];
    header.extend(def.parameters.iter().map(|p| p.path.clone()));
    header.extend(
        [
            "trials",
            "succeeded",
            "success_rate",
            "success_ci95_low",
            "success_ci95_high",
        ]
        .map(String::from),
    );
    let mut out = line(&header);
    for c in rates {
        let mut row = vec![c.cell.to_string()];
        for (_, v, _) in cell_params(def, c.cell) {
            row.push(v.map(toml_cell).unwrap_or_default());
        }
        row.push(c.trials.to_string());
        row.push(c.succeeded.to_string());
        let (lo, hi) = c.interval().unwrap_or((f64::NAN, f64::NAN));
        for x in [c.rate().unwrap_or(f64::NAN), lo, hi] {
            row.push(format!("{x:.4}"));
        }
        out.push_str(&line(&row));
    }
    out
}

/// The sweep's `summary.json` for the cells' success counts `rates` ([`cell_rates`]) of the
/// table's runs, `errors` of which could not run: its name, the run counts, the success rate
/// over all runs and per cell, each with its 95 % Wilson interval, and each cell's parameter
/// values.
pub fn summary_json(def: &Definition, rates: &[CellRate], errors: usize) -> serde_json::Value {
    use serde_json::json;
    let rate_json = |c: &CellRate| {
        let (lo, hi) = c
            .interval()
            .map_or((None, None), |(a, b)| (Some(a), Some(b)));
        json!({
            "trials": c.trials,
            "succeeded": c.succeeded,
            "success_rate": c.rate(),
            "success_ci95": [lo, hi],
        })
    };
    let all = CellRate {
        cell: 0,
        trials: rates.iter().map(|c| c.trials).sum(),
        succeeded: rates.iter().map(|c| c.succeeded).sum(),
    };
    let cells: Vec<serde_json::Value> = rates
        .iter()
        .map(|c| {
            let mut v = rate_json(c);
            let params: serde_json::Map<String, serde_json::Value> = cell_params(def, c.cell)
                .map(|(p, value, _)| {
                    let value = value
                        .and_then(|x| serde_json::to_value(x).ok())
                        .unwrap_or(serde_json::Value::Null);
                    (p.path.clone(), value)
                })
                .collect();
            v["cell"] = json!(c.cell);
            v["parameters"] = serde_json::Value::Object(params);
            v
        })
        .collect();
    let mut out = rate_json(&all);
    out["name"] = json!(def.name);
    out["runs"] = json!(def.runs());
    out["errors"] = json!(errors);
    out["cells"] = json!(cells);
    out
}

/// Value `j` of a swept file parameter (`gains`, `robot`, `controller_robot`) by its file name,
/// if every value is a path and their file names differ.
fn file_name_label(p: &SweepParameter, j: usize) -> Option<String> {
    if !crate::config::SWEEP_FILE_KEYS.contains(&p.path.as_str()) {
        return None;
    }
    let names: Vec<String> = p
        .values
        .iter()
        .map(|v| {
            Some(
                std::path::Path::new(v.as_str()?)
                    .file_name()?
                    .to_string_lossy()
                    .into_owned(),
            )
        })
        .collect::<Option<_>>()?;
    let distinct: std::collections::BTreeSet<&String> = names.iter().collect();
    if distinct.len() < names.len() {
        return None;
    }
    names.into_iter().nth(j)
}

/// The `name`s of a non-empty list of tables that all have one, joined by `+`.
fn table_names(v: &toml::Value) -> Option<String> {
    let list = v.as_array().filter(|a| !a.is_empty())?;
    let names: Option<Vec<&str>> = list
        .iter()
        .map(|t| t.as_table()?.get("name")?.as_str())
        .collect();
    names.map(|n| n.join("+"))
}

/// One line per cell for the terminal: `cell 1 (world.mu = 0.8): 17 of 20 succeeded, 85 %
/// (95 % CI 64-95 %)`. A swept file (`gains`, `robot`, `controller_robot`) is shown by its file
/// name when the names of the parameter's files differ, a list of named tables (such as
/// `world.objects`) by its names (`tray+mug`), both whole; any other value longer than 24
/// characters by its position in the parameter's list (`value 2 of 3`).
pub fn cell_line(def: &Definition, c: &CellRate) -> String {
    let params: Vec<String> = cell_params(def, c.cell)
        .map(|(p, value, j)| {
            // Names are shown whole; a long raw value by its position.
            match file_name_label(p, j).or_else(|| value.and_then(table_names)) {
                Some(name) => format!("{} = {name}", p.path),
                None => match value.map(toml_cell).unwrap_or_default() {
                    raw if raw.chars().count() > 24 => {
                        format!("{} = value {} of {}", p.path, j + 1, p.values.len())
                    }
                    raw => format!("{} = {raw}", p.path),
                },
            }
        })
        .collect();
    let label = if params.is_empty() {
        format!("cell {}", c.cell)
    } else {
        format!("cell {} ({})", c.cell, params.join(", "))
    };
    match (c.rate(), c.interval()) {
        (Some(p), Some((lo, hi))) => format!(
            "{label}: {} of {} succeeded, {:.0} % (95 % CI {:.0}-{:.0} %)",
            c.succeeded,
            c.trials,
            100.0 * p,
            100.0 * lo,
            100.0 * hi
        ),
        _ => format!("{label}: no runs"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_intervals_match_published_values_and_stay_in_range() {
        // Reference values: the Wilson score interval at z = 1.96 (e.g. R's
        // binom::binom.wilson, or Newcombe 1998, Table I: 81 of 263 -> 0.2553-0.3662).
        let close =
            |a: (f64, f64), b: (f64, f64)| (a.0 - b.0).abs() < 5e-4 && (a.1 - b.1).abs() < 5e-4;
        let z = 1.96;
        let cases = [
            ((81, 263), (0.2553, 0.3662)),
            ((15, 148), (0.0624, 0.1605)),
            ((0, 20), (0.0, 0.1611)),
            ((1, 29), (0.0061, 0.1718)),
            ((17, 20), (0.6396, 0.9476)),
            ((10, 10), (0.7225, 1.0)),
        ];
        for ((k, n), want) in cases {
            let got = wilson_interval(k, n, z).expect("n > 0");
            assert!(close(got, want), "{k} of {n}: {got:?}, want {want:?}");
            let p = k as f64 / n as f64;
            assert!(got.0 <= p && p <= got.1, "{k} of {n}: {got:?}");
        }
        assert_eq!(wilson_interval(0, 0, z), None);
        // Symmetric in successes and failures, and narrower with more trials.
        let (a, b) = (
            wilson_interval(3, 10, z).unwrap(),
            wilson_interval(7, 10, z).unwrap(),
        );
        assert!((a.0 - (1.0 - b.1)).abs() < 1e-12 && (a.1 - (1.0 - b.0)).abs() < 1e-12);
        let wide = wilson_interval(9, 10, z).unwrap();
        let narrow = wilson_interval(90, 100, z).unwrap();
        assert!(narrow.1 - narrow.0 < 0.5 * (wide.1 - wide.0));
    }

    /// A sweep of one parameter `path` over string `values`.
    fn one_parameter(path: &str, values: &[&str]) -> Definition {
        Definition {
            name: "t".into(),
            task: "t.toml".into(),
            task_hash: String::new(),
            parameters: vec![SweepParameter {
                path: path.into(),
                values: values
                    .iter()
                    .map(|v| toml::Value::String((*v).into()))
                    .collect(),
            }],
            trials: 1,
            seed: 0,
            set: vec![],
            tables: super::super::Tables {
                metrics: vec![],
                success: crate::config::SuccessCriterion::Path("x".into()),
                normalize: vec![],
                heatmap: None,
                log: crate::config::SweepLog::None,
            },
        }
    }

    #[test]
    fn swept_files_and_lists_of_named_tables_are_shown_by_name() {
        let rate = |cell| CellRate {
            cell,
            trials: 2,
            succeeded: 1,
        };
        let gains = [
            "/a/long/folder/gains/tray_wall_c3.toml",
            "/a/long/folder/gains/tray_wall_c3_sim.toml",
        ];
        let d = one_parameter("gains", &gains);
        assert!(
            cell_line(&d, &rate(1)).starts_with("cell 1 (gains = tray_wall_c3_sim.toml): 1 of 2")
        );
        // A file name longer than a raw value may be is still shown whole.
        let d = one_parameter(
            "gains",
            &["a.toml", "../gains/tray_wall_c3_dairlib_yaml.toml"],
        );
        assert!(cell_line(&d, &rate(1))
            .starts_with("cell 1 (gains = tray_wall_c3_dairlib_yaml.toml): 1 of 2"));
        // The same file name in two folders: by position, as any long value.
        let d = one_parameter(
            "gains",
            &["/a/long/folder/one/g.toml", "/a/long/folder/two/g.toml"],
        );
        assert!(cell_line(&d, &rate(0)).starts_with("cell 0 (gains = value 1 of 2)"));
        // Not a file key: a long string by position, a short one as written.
        let d = one_parameter("name", &gains);
        assert!(cell_line(&d, &rate(0)).starts_with("cell 0 (name = value 1 of 2)"));
        let d = one_parameter("name", &["a", "b"]);
        assert!(cell_line(&d, &rate(1)).starts_with("cell 1 (name = b)"));
        // A list of named tables by its names; one without names by position.
        let mut d = one_parameter("world.objects", &[]);
        d.parameters[0].values = [
            "[{ name = \"tray\", mass = 1.0 }, { name = \"sugar_box\", mass = 0.515 }]",
            "[{ mass = 1.0, radius = 0.228, length = 0.022 }]",
        ]
        .iter()
        .map(|t| toml::from_str::<toml::Table>(&format!("v = {t}")).expect("toml")["v"].clone())
        .collect();
        assert!(cell_line(&d, &rate(0)).starts_with("cell 0 (world.objects = tray+sugar_box)"));
        assert!(cell_line(&d, &rate(1)).starts_with("cell 1 (world.objects = value 2 of 2)"));
    }
}
