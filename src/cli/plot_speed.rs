//! `ctl plot-speed LABEL=RUN ... --out speed.png`: the running speed study (Diss. Fig. 4.15):
//! the commanded forward speed and, per run, the pelvis forward speed averaged over the
//! preceding stride, from each run's `summary.json` (`controller.speed_series`, written by the
//! running controller every 0.1 s until a fall), as one PNG and optionally a CSV.

use crate::sweep::plot::{draw_lines, Series};
use plotters::style::RGBColor;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `ctl plot-speed`.
#[derive(Debug, clap::Args)]
pub struct PlotSpeedArgs {
    /// Runs as `LABEL=PATH`, PATH a run folder or its summary.json.
    #[arg(required = true)]
    runs: Vec<String>,
    /// The PNG to write.
    #[arg(long)]
    out: PathBuf,
    /// Also write the series as CSV (t, command, one column per run; empty after a fall).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Title above the plot.
    #[arg(long, default_value = "Running: commanded vs achieved forward speed")]
    title: String,
}

const COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// `[t, command, speed]` rows of one run and its fall time.
fn load(path: &Path) -> Result<(Vec<[f64; 3]>, Option<f64>), String> {
    let (file, v) = super::read_summary(path)?;
    let series = v["controller"]["speed_series"].as_array().ok_or_else(|| {
        format!(
            "{}: no controller.speed_series (not a running task's run?)",
            file.display()
        )
    })?;
    let rows = series
        .iter()
        .map(|r| {
            let n = |i: usize| r[i].as_f64().unwrap_or(f64::NAN);
            [n(0), n(1), n(2)]
        })
        .collect();
    Ok((rows, v["controller"]["fall_time"].as_f64()))
}

/// Runs the command.
pub fn run(args: PlotSpeedArgs) -> ExitCode {
    match plot(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn plot(args: &PlotSpeedArgs) -> Result<(), String> {
    let mut runs = Vec::new();
    for r in &args.runs {
        let (label, path) = r
            .split_once('=')
            .ok_or_else(|| format!("`{r}`: expected LABEL=PATH"))?;
        let (rows, fall) = load(Path::new(path))?;
        let label = match fall {
            Some(t) => format!("{label} (fell at {t:.1} s)"),
            None => label.to_string(),
        };
        runs.push((label, rows));
    }
    // The command of the longest run (all runs of one study share it).
    let cmd: Vec<(f64, f64)> = runs
        .iter()
        .max_by_key(|r| r.1.len())
        .map(|r| r.1.iter().map(|x| (x[0], x[1])).collect())
        .unwrap_or_default();
    let mut series = vec![Series {
        label: "command".into(),
        points: cmd.clone(),
        color: RGBColor(0, 0, 0),
        dashed: true,
    }];
    for (i, (label, rows)) in runs.iter().enumerate() {
        series.push(Series {
            label: label.clone(),
            points: rows.iter().map(|x| (x[0], x[2])).collect(),
            color: COLORS[i % COLORS.len()],
            dashed: false,
        });
    }
    draw_lines(
        &args.out,
        &args.title,
        "time (s)",
        "forward speed (m/s), stride average",
        &series,
    )?;
    if let Some(csv) = &args.csv {
        let mut s = String::from("t,command");
        for (label, _) in &runs {
            let _ = write!(s, ",{}", label.replace(',', ";"));
        }
        s.push('\n');
        for (k, (t, c)) in cmd.iter().enumerate() {
            let _ = write!(s, "{t:.1},{c:.4}");
            for (_, rows) in &runs {
                match rows.get(k) {
                    Some(r) => {
                        let _ = write!(s, ",{:.4}", r[2]);
                    }
                    None => s.push(','),
                }
            }
            s.push('\n');
        }
        std::fs::write(csv, s).map_err(|e| format!("{}: {e}", csv.display()))?;
    }
    Ok(())
}
