//! `ctl plot-tray RUN [--out PNG] [--csv CSV]`: a tray run's trajectories (the analogue of
//! Diss. Figs. 5.9 and 5.11): per coordinate x, y, z over time, the tray's position and its
//! current target, and the end effector's (plate centre) measured position, the reference the
//! OSC tracked from the C3 plan (q_ee(t) of Diss. 5.5.4) and its target; and the tray's angle
//! from the neutral orientation (the targets' orientation; 5.7.6 turns it back). Read from the run's
//! `run.mcap` (`/state` for the tray, `/osc` for the end-effector objective's `y` / `y_des`)
//! and `summary.json` (`controller.tray`: the targets as used, when each was given and
//! reached, the tray object and the end-effector objective's names). A run whose tray was
//! dropped is shown to [`AFTER_DROP`] after the drop, not through its whole fall.

use super::read_summary;
use crate::log::for_each_message;
use crate::sweep::plot::{draw_panels, Panel, Series};
use nalgebra::{Quaternion, UnitQuaternion};
use plotters::style::RGBColor;
use serde_json::Value;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `ctl plot-tray`.
#[derive(Debug, clap::Args)]
pub struct PlotTrayArgs {
    /// A tray task's run folder (`runs/tray_retrieve-...`).
    run: PathBuf,
    /// The PNG to write (default: RUN/tray.png).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also write the sampled series as CSV.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Sample period of the series (s, > 0).
    #[arg(long, default_value_t = 0.01)]
    every: f64,
}

/// One target as the run used it.
#[derive(Debug, Clone)]
struct TargetUse {
    tray: [f64; 3],
    ee: [f64; 3],
    given_at: Option<f64>,
    reached_at: Option<f64>,
}

/// One sample of a run: the time, the tray's position and angle from neutral (deg), the end
/// effector's measured position and its tracked reference (NaN before the first `/osc`
/// message).
#[derive(Debug, Clone, Copy)]
struct Sample {
    t: f64,
    tray: [f64; 3],
    angle: f64,
    ee: [f64; 3],
    ee_ref: [f64; 3],
}

/// Runs the command.
pub fn run(args: PlotTrayArgs) -> ExitCode {
    match plot(&args) {
        Ok(out) => {
            println!("{}", out.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn xyz(v: &Value) -> Option<[f64; 3]> {
    let a = v.as_array().filter(|a| a.len() == 3)?;
    Some([a[0].as_f64()?, a[1].as_f64()?, a[2].as_f64()?])
}

/// How long after a drop a run is still shown (s). A drop is reported once the tray is 15 cm
/// below its start (`src/task/tray.rs`), by when it is already falling fast, so 0.1 s shows the
/// fall's start without scaling the plot to its whole depth (the world has no ground).
pub const AFTER_DROP: f64 = 0.1;

/// What `summary.json`'s tray report gives the plot.
struct TrayReport {
    targets: Vec<TargetUse>,
    object: String,
    ee_objective: String,
    dropped_at: Option<f64>,
}

/// The tray report of `summary.json`: targets, the tray object's and the end-effector
/// objective's names, when the tray was dropped.
fn load_summary(run: &Path) -> Result<TrayReport, String> {
    let (file, v) = read_summary(run)?;
    let tray = &v["controller"]["tray"];
    let field = |f: &str| format!("{}: no controller.tray.{f}", file.display());
    let records = tray["targets"]
        .as_array()
        .ok_or_else(|| field("targets (not a tray task's run?)"))?;
    let mut targets = Vec::with_capacity(records.len());
    for (k, r) in records.iter().enumerate() {
        let pos = |what: &str| xyz(&r[what]).ok_or_else(|| field(&format!("targets[{k}].{what}")));
        targets.push(TargetUse {
            tray: pos("tray")?,
            ee: pos("ee")?,
            given_at: r["given_at"].as_f64(),
            reached_at: r["reached_at"].as_f64(),
        });
    }
    // Runs written before these fields were reported used the defaults.
    let name = |f: &str, default: &str| tray[f].as_str().unwrap_or(default).to_owned();
    Ok(TrayReport {
        targets,
        object: name("object", "tray"),
        ee_objective: name("ee_objective", "ee_position"),
        dropped_at: tray["dropped_at"].as_f64(),
    })
}

/// Samples `/state` (the tray's position) and `/osc` (the end-effector objective) every
/// `every` seconds of log time, and at the last message.
fn load_log(
    run: &Path,
    object: &str,
    ee_objective: &str,
    every: f64,
) -> Result<Vec<Sample>, String> {
    let file = run.join("run.mcap");
    let period = (every * 1e9).round().max(1.0) as u64;
    let keys = ["x", "y", "z", "qw", "qx", "qy", "qz"].map(|c| format!("{object}_{c}"));
    let mut rows: Vec<Sample> = Vec::new();
    let mut last_state: Option<Sample> = None;
    let mut next_state = 0u64;
    let mut osc: Vec<(u64, [f64; 3], [f64; 3])> = Vec::new();
    let mut next_osc = 0u64;
    let mut missing: Option<String> = None;
    let report = for_each_message(&file, &["/state", "/osc"], |topic, t, v| {
        if topic == "/state" {
            let q = &v["q"];
            let p = keys.each_ref().map(|k| q[k.as_str()].as_f64());
            let [Some(x), Some(y), Some(z), Some(qw), Some(qx), Some(qy), Some(qz)] = p else {
                missing.get_or_insert(format!(
                    "/state has no q.{} .. q.{} (object `{object}`)",
                    keys[0], keys[6]
                ));
                return Ok(());
            };
            let turn = UnitQuaternion::from_quaternion(Quaternion::new(qw, qx, qy, qz));
            let row = Sample {
                t: t as f64 * 1e-9,
                tray: [x, y, z],
                angle: turn.angle().to_degrees(),
                ee: [f64::NAN; 3],
                ee_ref: [f64::NAN; 3],
            };
            if t >= next_state {
                rows.push(row);
                next_state = t + period;
                last_state = None;
            } else {
                last_state = Some(row);
            }
        } else if t >= next_osc {
            let found = v["tracking_data"]
                .as_array()
                .and_then(|d| d.iter().find(|d| d["name"] == ee_objective))
                .and_then(|d| Some((xyz(&d["y"])?, xyz(&d["y_des"])?)));
            if let Some((y, y_des)) = found {
                osc.push((t, y, y_des));
                next_osc = t + period;
            }
        }
        Ok(())
    })
    .map_err(|e| e.to_string())?;
    rows.extend(last_state);
    if let Some(m) = missing {
        return Err(format!("{}: {m}", file.display()));
    }
    if rows.is_empty() {
        return Err(format!("{}: no /state messages", file.display()));
    }
    if osc.is_empty() {
        return Err(format!(
            "{}: no /osc tracking data of the end-effector objective `{ee_objective}`",
            file.display()
        ));
    }
    if !report.finished {
        eprintln!(
            "note: {} was read up to {:.3} s ({})",
            file.display(),
            rows.last().map_or(0.0, |r| r.t),
            report
                .stopped
                .as_deref()
                .unwrap_or("no footer: the run was killed?")
        );
    }
    // Each row takes the latest /osc sample at or before it.
    let mut k = 0;
    for row in &mut rows {
        let t_ns = (row.t * 1e9).round() as u64;
        while k + 1 < osc.len() && osc[k + 1].0 <= t_ns {
            k += 1;
        }
        if osc[k].0 <= t_ns {
            (row.ee, row.ee_ref) = (osc[k].1, osc[k].2);
        }
    }
    Ok(rows)
}

/// The target of each row's time (NaN before the first target is given).
fn target_at(targets: &[TargetUse], t: f64) -> Option<&TargetUse> {
    targets
        .iter()
        .rev()
        .find(|g| g.given_at.is_some_and(|a| a <= t))
}

const BLUE: RGBColor = RGBColor(31, 119, 180);
const RED: RGBColor = RGBColor(214, 39, 40);
const ORANGE: RGBColor = RGBColor(255, 127, 14);

fn plot(args: &PlotTrayArgs) -> Result<PathBuf, String> {
    if !(args.every.is_finite() && args.every > 0.0) {
        return Err(format!(
            "--every {}: must be a positive time (s)",
            args.every
        ));
    }
    let TrayReport {
        targets,
        object,
        ee_objective,
        dropped_at,
    } = load_summary(&args.run)?;
    let mut rows = load_log(&args.run, &object, &ee_objective, args.every)?;
    if let Some(drop) = dropped_at {
        rows.truncate(rows.partition_point(|r| r.t <= drop + AFTER_DROP));
    }
    // Per row the current target's tray and end-effector positions (NaN before the first).
    let given: Vec<([f64; 3], [f64; 3])> = rows
        .iter()
        .map(|r| {
            target_at(&targets, r.t).map_or(([f64::NAN; 3], [f64::NAN; 3]), |g| (g.tray, g.ee))
        })
        .collect();
    let series = |label: &str, y: &dyn Fn(usize) -> f64, color: RGBColor, dashed: bool| Series {
        label: label.to_owned(),
        points: rows.iter().enumerate().map(|(k, r)| (r.t, y(k))).collect(),
        color,
        dashed,
    };
    let per_axis: Vec<Vec<Series>> = (0..3)
        .map(|c| {
            vec![
                series(&object, &|k| rows[k].tray[c], BLUE, false),
                series(&format!("{object} target"), &|k| given[k].0[c], BLUE, true),
                series("end effector", &|k| rows[k].ee[c], RED, false),
                series(
                    "end-effector reference (plan)",
                    &|k| rows[k].ee_ref[c],
                    ORANGE,
                    false,
                ),
                series("end-effector target", &|k| given[k].1[c], RED, true),
            ]
        })
        .collect();
    let angle = [series(
        &format!("{object} angle from neutral"),
        &|k| rows[k].angle,
        BLUE,
        false,
    )];
    let labels = ["x (m)", "y (m)", "z (m)"];
    let mut panels: Vec<Panel> = per_axis
        .iter()
        .zip(labels)
        .map(|(s, y_label)| Panel {
            y_label,
            series: s,
            from_zero: false,
        })
        .collect();
    panels.push(Panel {
        y_label: "angle (deg)",
        series: &angle,
        from_zero: true,
    });
    let reached: Vec<String> = targets
        .iter()
        .filter_map(|g| g.reached_at.map(|t| format!("{t:.1}")))
        .collect();
    let title = format!(
        "{}: {} of {} targets reached{}{}",
        args.run.file_name().map_or_else(
            || args.run.display().to_string(),
            |n| n.to_string_lossy().into_owned()
        ),
        reached.len(),
        targets.len(),
        if reached.is_empty() {
            String::new()
        } else {
            format!(" (at {} s)", reached.join(", "))
        },
        dropped_at.map_or_else(String::new, |t| format!("; tray dropped at {t:.1} s"))
    );
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.run.join("tray.png"));
    draw_panels(&out, &title, "time (s)", &panels)?;
    if let Some(csv) = &args.csv {
        let mut s = String::from("t");
        for what in ["tray", "tray_target", "ee", "ee_reference", "ee_target"] {
            for c in ["x", "y", "z"] {
                let _ = write!(s, ",{what}_{c}");
            }
        }
        s.push_str(",tray_angle_deg\n");
        for (r, (tray_target, ee_target)) in rows.iter().zip(&given) {
            let _ = write!(s, "{:.3}", r.t);
            for xyz in [&r.tray, tray_target, &r.ee, &r.ee_ref, ee_target] {
                for &v in xyz {
                    if v.is_finite() {
                        let _ = write!(s, ",{v:.6}");
                    } else {
                        s.push(',');
                    }
                }
            }
            let _ = writeln!(s, ",{:.4}", r.angle);
        }
        std::fs::write(csv, s).map_err(|e| format!("{}: {e}", csv.display()))?;
    }
    Ok(out)
}
