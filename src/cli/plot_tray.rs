//! `ctl plot-tray RUN [--out PNG] [--csv CSV]`: a tray run's trajectories (the analogue of
//! Diss. Figs. 5.9 and 5.11): per coordinate x, y, z over time, the tray's position and its
//! current target, and the end effector's (plate centre) measured position, the reference the
//! OSC tracked from the C3 plan (q_ee(t) of Diss. 5.5.4) and its target; and the tray's angle
//! from the neutral orientation (the targets' orientation; 5.7.6 turns it back). Read from the run's
//! `run.mcap` (`/state` for the tray, `/osc` for the end-effector objective's `y` / `y_des`)
//! and `summary.json` (`controller.tray`: the targets as used, when each was given and
//! reached, the tray object and the end-effector objective's names). A run whose tray was
//! dropped is shown to [`AFTER_DROP`] after the drop, not through its whole fall.

use crate::log::for_each_message;
use crate::sweep::plot::{draw_panels, Panel, Series};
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

/// The sampled series of a run: per row the time, the tray's position and angle from neutral
/// (deg), the end effector's measured position and its tracked reference (NaN before the first
/// `/osc` message).
#[derive(Debug, Default)]
struct Trajectories {
    t: Vec<f64>,
    tray: Vec<[f64; 3]>,
    angle: Vec<f64>,
    ee: Vec<[f64; 3]>,
    ee_ref: Vec<[f64; 3]>,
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
    let file = run.join("summary.json");
    let text = std::fs::read_to_string(&file).map_err(|e| format!("{}: {e}", file.display()))?;
    let v: Value = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", file.display()))?;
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
) -> Result<Trajectories, String> {
    let file = run.join("run.mcap");
    let period = (every * 1e9).round().max(1.0) as u64;
    let keys = ["x", "y", "z", "qw", "qx", "qy", "qz"].map(|c| format!("{object}_{c}"));
    let mut tr = Trajectories::default();
    let mut last_state: Option<(u64, [f64; 3], f64)> = None;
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
            // The rotation angle of the unit quaternion, 0-180 deg.
            let angle = 2.0 * (qx * qx + qy * qy + qz * qz).sqrt().atan2(qw.abs());
            if t >= next_state {
                tr.t.push(t as f64 * 1e-9);
                tr.tray.push([x, y, z]);
                tr.angle.push(angle.to_degrees());
                next_state = t + period;
                last_state = None;
            } else {
                last_state = Some((t, [x, y, z], angle.to_degrees()));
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
    if let Some((t, p, a)) = last_state {
        tr.t.push(t as f64 * 1e-9);
        tr.tray.push(p);
        tr.angle.push(a);
    }
    if let Some(m) = missing {
        return Err(format!("{}: {m}", file.display()));
    }
    if tr.t.is_empty() {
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
            tr.t.last().copied().unwrap_or(0.0),
            report
                .stopped
                .as_deref()
                .unwrap_or("no footer: the run was killed?")
        );
    }
    // Each row takes the latest /osc sample at or before it.
    let mut k = 0;
    for &t in &tr.t {
        let t_ns = (t * 1e9).round() as u64;
        while k + 1 < osc.len() && osc[k + 1].0 <= t_ns {
            k += 1;
        }
        let (y, y_des) = if osc[k].0 <= t_ns {
            (osc[k].1, osc[k].2)
        } else {
            ([f64::NAN; 3], [f64::NAN; 3])
        };
        tr.ee.push(y);
        tr.ee_ref.push(y_des);
    }
    Ok(tr)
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
    let mut tr = load_log(&args.run, &object, &ee_objective, args.every)?;
    if let Some(drop) = dropped_at {
        let keep = tr.t.partition_point(|&t| t <= drop + AFTER_DROP);
        tr.t.truncate(keep);
        tr.tray.truncate(keep);
        tr.angle.truncate(keep);
        tr.ee.truncate(keep);
        tr.ee_ref.truncate(keep);
    }
    let nan = [f64::NAN; 3];
    let tray_target: Vec<[f64; 3]> =
        tr.t.iter()
            .map(|&t| target_at(&targets, t).map_or(nan, |g| g.tray))
            .collect();
    let ee_target: Vec<[f64; 3]> =
        tr.t.iter()
            .map(|&t| target_at(&targets, t).map_or(nan, |g| g.ee))
            .collect();
    let series = |label: &str, rows: &[[f64; 3]], c: usize, color: RGBColor, dashed: bool| Series {
        label: label.to_owned(),
        points: tr.t.iter().zip(rows).map(|(&t, p)| (t, p[c])).collect(),
        color,
        dashed,
    };
    let per_axis: Vec<Vec<Series>> = (0..3)
        .map(|c| {
            vec![
                series(&object, &tr.tray, c, BLUE, false),
                series(&format!("{object} target"), &tray_target, c, BLUE, true),
                series("end effector", &tr.ee, c, RED, false),
                series(
                    "end-effector reference (plan)",
                    &tr.ee_ref,
                    c,
                    ORANGE,
                    false,
                ),
                series("end-effector target", &ee_target, c, RED, true),
            ]
        })
        .collect();
    let angle = [Series {
        label: format!("{object} angle from neutral"),
        points: tr.t.iter().copied().zip(tr.angle.iter().copied()).collect(),
        color: BLUE,
        dashed: false,
    }];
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
        for (k, t) in tr.t.iter().enumerate() {
            let _ = write!(s, "{t:.3}");
            for rows in [&tr.tray, &tray_target, &tr.ee, &tr.ee_ref, &ee_target] {
                for v in rows[k] {
                    if v.is_finite() {
                        let _ = write!(s, ",{v:.6}");
                    } else {
                        s.push(',');
                    }
                }
            }
            let _ = writeln!(s, ",{:.4}", tr.angle[k]);
        }
        std::fs::write(csv, s).map_err(|e| format!("{}: {e}", csv.display()))?;
    }
    Ok(out)
}
