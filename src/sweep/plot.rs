//! `heatmap.png`: the mean of a metric over the successful trials of each (x, y) cell of the
//! parameter grid (other parameters pooled), on a viridis colour scale with its colour bar;
//! cells where more than half of the trials failed are drawn grey with "Fail" (Diss. Fig. 4.10).
//! Drawn with plotters' bitmap backend; text uses the Hack font embedded from the
//! `epaint_default_fonts` crate (ab_glyph), so no system fonts or fontconfig are needed.

use super::results::{number, success, RunRecord};
use super::Definition;
use crate::config::HeatmapConfig;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;
use std::sync::Once;

/// What one heatmap cell shows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CellValue {
    /// Mean over the successful trials.
    Mean(f64),
    /// More than half of the trials failed.
    Fail,
    /// No runs (not run yet, another shard) or no numeric value.
    Empty,
}

/// The grid of a heatmap: `cells[iy][ix]`.
#[derive(Debug, Clone)]
pub struct Grid {
    /// Labels of the x values.
    pub x_labels: Vec<String>,
    /// Labels of the y values.
    pub y_labels: Vec<String>,
    /// Values, row `iy`, column `ix`.
    pub cells: Vec<Vec<CellValue>>,
}

fn label(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        toml::Value::Float(x) => format!("{x}"),
        other => other.to_string(),
    }
}

/// Aggregates `recs` into the heatmap grid of `h`.
pub fn grid(def: &Definition, h: &HeatmapConfig, recs: &[RunRecord]) -> Option<Grid> {
    let ix = def.parameters.iter().position(|p| p.path == h.x)?;
    let iy = def.parameters.iter().position(|p| p.path == h.y)?;
    let (nx, ny) = (
        def.parameters[ix].values.len(),
        def.parameters[iy].values.len(),
    );
    let metric = h.value.as_str();
    let (base, norm) = match def
        .tables
        .normalize
        .iter()
        .find(|m| metric == format!("{m}_normalized"))
    {
        Some(m) => (m.as_str(), super::results::normalizer(def, recs, m)),
        None => (metric, None),
    };
    // (runs, failures, sum, count) per cell.
    let mut acc = vec![vec![(0usize, 0usize, 0.0f64, 0usize); nx]; ny];
    for r in recs {
        let v = def.cell_values(r.cell);
        let a = &mut acc[v[iy]][v[ix]];
        a.0 += 1;
        if success(def, r) {
            if let Some(x) = number(r, base) {
                a.2 += norm.map_or(x, |n| x / n);
                a.3 += 1;
            }
        } else {
            a.1 += 1;
        }
    }
    let cells = acc
        .iter()
        .map(|row| {
            row.iter()
                .map(|&(n, fails, sum, count)| {
                    if n > 0 && 2 * fails > n {
                        CellValue::Fail
                    } else if count > 0 {
                        CellValue::Mean(sum / count as f64)
                    } else {
                        CellValue::Empty
                    }
                })
                .collect()
        })
        .collect();
    Some(Grid {
        x_labels: def.parameters[ix].values.iter().map(label).collect(),
        y_labels: def.parameters[iy].values.iter().map(label).collect(),
        cells,
    })
}

/// `x` with enough significant digits (3 to 8) to tell apart values `span` apart.
fn short(x: f64, span: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let e = x.abs().log10().floor();
    let sig = if span > 0.0 {
        (e - span.log10().floor() + 2.0).clamp(3.0, 8.0)
    } else {
        3.0
    } as i32;
    if (-3.0..5.0).contains(&e) {
        let decimals = (sig - 1 - e as i32).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        let d = (sig - 1) as usize;
        format!("{x:.d$e}")
    }
}

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            epaint_default_fonts::HACK_REGULAR,
        );
    });
}

/// Draws `grid` to `path` (PNG); `title` above, axes labelled with the parameter paths.
pub fn draw(path: &Path, title: &str, h: &HeatmapConfig, grid: &Grid) -> Result<(), String> {
    register_font();
    let nx = grid.x_labels.len().max(1) as i32;
    let ny = grid.y_labels.len().max(1) as i32;
    let cell_w = (720 / nx).clamp(24, 150);
    let cell_h = (520 / ny).clamp(18, 90);
    let (left, right, top, bottom) = (190, 130, 80, 110);
    let (gw, gh) = (cell_w * nx, cell_h * ny);
    let subtitle = format!(
        "mean of {} over the successful trials of each cell",
        h.value
    );
    let longest = title.chars().count().max(subtitle.chars().count()) as i32;
    let (w, ht) = ((left + gw + right).max(longest * 9 + 40), top + gh + bottom);
    let root = BitMapBackend::new(path, (w as u32, ht as u32)).into_drawing_area();
    let e = |e: DrawingAreaErrorKind<_>| format!("drawing {}: {e}", path.display());
    root.fill(&WHITE).map_err(e)?;
    let font = |size: f64| ("sans-serif", size).into_font();
    let text = |_s: &str, size: f64, pos: Pos, color: &'static RGBColor| {
        TextStyle::from(font(size)).pos(pos).color(color)
    };
    root.draw(&Text::new(
        title.to_owned(),
        (w / 2, 22),
        text(title, 18.0, Pos::new(HPos::Center, VPos::Center), &BLACK),
    ))
    .map_err(e)?;
    root.draw(&Text::new(
        subtitle.clone(),
        (w / 2, 48),
        text(
            &subtitle,
            14.0,
            Pos::new(HPos::Center, VPos::Center),
            &BLACK,
        ),
    ))
    .map_err(e)?;

    let values: Vec<f64> = grid
        .cells
        .iter()
        .flatten()
        .filter_map(|c| match c {
            CellValue::Mean(v) => Some(*v),
            _ => None,
        })
        .collect();
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let span = if hi > lo { hi - lo } else { 1.0 };
    let colour = |v: f64| ViridisRGB::get_color_normalized(v, lo, lo + span);
    let small = ((cell_h as f64) * 0.32).clamp(9.0, 14.0);
    for (iy, row) in grid.cells.iter().enumerate() {
        for (ix, c) in row.iter().enumerate() {
            let x0 = left + ix as i32 * cell_w;
            // Row 0 at the bottom.
            let y0 = top + (ny - 1 - iy as i32) * cell_h;
            let (fill, label, ink) = match c {
                CellValue::Mean(v) => {
                    let col = colour(*v);
                    let lum = 0.299 * col.0 as f64 + 0.587 * col.1 as f64 + 0.114 * col.2 as f64;
                    let ink: &'static RGBColor = if lum > 140.0 { &BLACK } else { &WHITE };
                    (col, short(*v, hi - lo), ink)
                }
                CellValue::Fail => (RGBColor(170, 170, 170), "Fail".to_owned(), &BLACK),
                CellValue::Empty => (RGBColor(245, 245, 245), String::new(), &BLACK),
            };
            root.draw(&Rectangle::new(
                [(x0, y0), (x0 + cell_w, y0 + cell_h)],
                fill.filled(),
            ))
            .map_err(e)?;
            root.draw(&Rectangle::new(
                [(x0, y0), (x0 + cell_w, y0 + cell_h)],
                WHITE.stroke_width(1),
            ))
            .map_err(e)?;
            if !label.is_empty() && cell_w >= 30 {
                root.draw(&Text::new(
                    label.clone(),
                    (x0 + cell_w / 2, y0 + cell_h / 2),
                    text(&label, small, Pos::new(HPos::Center, VPos::Center), ink),
                ))
                .map_err(e)?;
            }
        }
    }
    // Axes: tick labels at the cell centres, then the parameter paths.
    let tick = 12.0;
    for (ix, l) in grid.x_labels.iter().enumerate() {
        let x = left + ix as i32 * cell_w + cell_w / 2;
        let style = if cell_w < 60 && l.len() > 3 {
            text(l, tick, Pos::new(HPos::Right, VPos::Center), &BLACK)
                .transform(FontTransform::Rotate270)
        } else {
            text(l, tick, Pos::new(HPos::Center, VPos::Top), &BLACK)
        };
        root.draw(&Text::new(l.clone(), (x, top + gh + 6), style))
            .map_err(e)?;
    }
    for (iy, l) in grid.y_labels.iter().enumerate() {
        let y = top + (ny - 1 - iy as i32) * cell_h + cell_h / 2;
        root.draw(&Text::new(
            l.clone(),
            (left - 8, y),
            text(l, tick, Pos::new(HPos::Right, VPos::Center), &BLACK),
        ))
        .map_err(e)?;
    }
    root.draw(&Text::new(
        h.x.clone(),
        (left + gw / 2, top + gh + 70),
        text(&h.x, 15.0, Pos::new(HPos::Center, VPos::Center), &BLACK),
    ))
    .map_err(e)?;
    root.draw(&Text::new(
        h.y.clone(),
        (24, top + gh / 2),
        text(&h.y, 15.0, Pos::new(HPos::Center, VPos::Center), &BLACK)
            .transform(FontTransform::Rotate270),
    ))
    .map_err(e)?;
    // Colour bar with 5 labelled ticks.
    let (bx, bw) = (left + gw + 30, 22);
    let steps = 100;
    for k in 0..steps {
        let f0 = k as f64 / steps as f64;
        let y1 = top + gh - (f0 * gh as f64) as i32;
        let y0 = top + gh - (((k + 1) as f64 / steps as f64) * gh as f64) as i32;
        root.draw(&Rectangle::new(
            [(bx, y0), (bx + bw, y1)],
            ViridisRGB::get_color_normalized(f0 + 0.5 / steps as f64, 0.0, 1.0).filled(),
        ))
        .map_err(e)?;
    }
    root.draw(&Rectangle::new(
        [(bx, top), (bx + bw, top + gh)],
        BLACK.stroke_width(1),
    ))
    .map_err(e)?;
    if !values.is_empty() {
        for k in 0..=4 {
            let f = k as f64 / 4.0;
            let y = top + gh - (f * gh as f64) as i32;
            let v = if hi > lo { lo + f * span } else { lo };
            root.draw(&PathElement::new(
                vec![(bx + bw, y), (bx + bw + 5, y)],
                BLACK,
            ))
            .map_err(e)?;
            let s = short(v, hi - lo);
            root.draw(&Text::new(
                s.clone(),
                (bx + bw + 8, y),
                text(&s, tick, Pos::new(HPos::Left, VPos::Center), &BLACK),
            ))
            .map_err(e)?;
        }
    }
    root.present().map_err(e)?;
    Ok(())
}

/// One polyline of [`draw_lines`]: a legend label, its points and its colour.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// (x, y) points, drawn in order.
    pub points: Vec<(f64, f64)>,
    /// Line colour.
    pub color: RGBColor,
    /// Dashed (e.g. a command) instead of solid.
    pub dashed: bool,
}

/// Draws `series` as lines on one pair of linear axes (ranges from the data, y from 0 when
/// the data are non-negative), with a legend, to `path` (PNG). Used for time series such as
/// the running speed study (Diss. Fig. 4.15).
pub fn draw_lines(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<(), String> {
    let panel = Panel {
        y_label,
        series,
        from_zero: true,
    };
    draw_panels(path, title, x_label, &[panel])
}

/// One panel of [`draw_panels`]: its y-axis label and lines.
#[derive(Debug, Clone, Copy)]
pub struct Panel<'a> {
    /// The y-axis label.
    pub y_label: &'a str,
    /// The lines.
    pub series: &'a [Series],
    /// Start the y axis at 0 when the data are non-negative (else it spans the data).
    pub from_zero: bool,
}

/// Draws `panels` stacked over one shared x axis (its range from all panels' data), each with
/// its own y range and legend, to `path` (PNG). Used for the tray runs' trajectories (Diss.
/// Figs. 5.9, 5.11: one panel per coordinate).
pub fn draw_panels(
    path: &Path,
    title: &str,
    x_label: &str,
    panels: &[Panel],
) -> Result<(), String> {
    register_font();
    let n = panels.len().max(1) as i32;
    let (left, right, top, bottom) = (80, 30, 60, 70);
    let (gh, gap) = if n == 1 { (390, 0) } else { (300, 44) };
    let w = 900i32;
    let h = top + n * gh + (n - 1) * gap + bottom;
    let gw = w - left - right;
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
    for &(x, _) in panels
        .iter()
        .flat_map(|p| p.series.iter().flat_map(|s| s.points.iter()))
        .filter(finite)
    {
        (x0, x1) = (x0.min(x), x1.max(x));
    }
    if x0.partial_cmp(&x1) != Some(std::cmp::Ordering::Less) {
        (x0, x1) = (0.0, 1.0);
    }
    let px = |x: f64| left + ((x - x0) / (x1 - x0) * gw as f64).round() as i32;
    let root = BitMapBackend::new(path, (w as u32, h as u32)).into_drawing_area();
    let e = |e: DrawingAreaErrorKind<_>| format!("drawing {}: {e}", path.display());
    root.fill(&WHITE).map_err(e)?;
    let style = |size: f64, pos: Pos| {
        TextStyle::from(("sans-serif", size).into_font())
            .pos(pos)
            .color(&BLACK)
    };
    let centre = Pos::new(HPos::Center, VPos::Center);
    root.draw(&Text::new(
        title.to_owned(),
        (w / 2, 24),
        style(17.0, centre),
    ))
    .map_err(e)?;
    let ticks = |a: f64, b: f64| {
        let raw = (b - a) / 6.0;
        let mag = 10f64.powf(raw.log10().floor());
        let step = [1.0, 2.0, 5.0, 10.0]
            .iter()
            .map(|m| m * mag)
            .find(|s| *s >= raw)
            .unwrap_or(10.0 * mag);
        let mut v = (a / step).ceil() * step;
        let mut out = Vec::new();
        while v <= b + 1e-9 * step {
            // Not "-0" for a tick that only rounding put below zero.
            out.push(if v.abs() < 1e-9 * step { 0.0 } else { v });
            v += step;
        }
        out
    };
    let grey = RGBColor(225, 225, 225);
    for (k, panel) in panels.iter().enumerate() {
        let top = top + k as i32 * (gh + gap);
        let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
        for &(_, y) in panel
            .series
            .iter()
            .flat_map(|s| s.points.iter())
            .filter(finite)
        {
            (y0, y1) = (y0.min(y), y1.max(y));
        }
        if y0
            .partial_cmp(&y1)
            .is_none_or(|o| o == std::cmp::Ordering::Greater)
        {
            (y0, y1) = (0.0, 1.0);
        }
        if y1 - y0 < 1e-12 {
            // A constant: a band around it, not a range of rounding noise.
            let d = (0.05 * y0.abs()).max(1e-3);
            (y0, y1) = (y0 - d, y1 + d);
        }
        if panel.from_zero && y0 >= 0.0 {
            y0 = 0.0;
        }
        let pad = 0.05 * (y1 - y0).max(1e-9);
        y1 += pad;
        if y0 < 0.0 || !panel.from_zero {
            y0 -= pad;
        }
        let py = |y: f64| top + gh - ((y - y0) / (y1 - y0) * gh as f64).round() as i32;
        // Grid, ticks and frame.
        for x in ticks(x0, x1) {
            root.draw(&PathElement::new(
                vec![(px(x), top), (px(x), top + gh)],
                grey,
            ))
            .map_err(e)?;
            root.draw(&Text::new(
                short(x, x1 - x0),
                (px(x), top + gh + 6),
                style(12.0, Pos::new(HPos::Center, VPos::Top)),
            ))
            .map_err(e)?;
        }
        for y in ticks(y0, y1) {
            root.draw(&PathElement::new(
                vec![(left, py(y)), (left + gw, py(y))],
                grey,
            ))
            .map_err(e)?;
            root.draw(&Text::new(
                short(y, y1 - y0),
                (left - 6, py(y)),
                style(12.0, Pos::new(HPos::Right, VPos::Center)),
            ))
            .map_err(e)?;
        }
        root.draw(&Rectangle::new(
            [(left, top), (left + gw, top + gh)],
            BLACK.stroke_width(1),
        ))
        .map_err(e)?;
        root.draw(&Text::new(
            panel.y_label.to_owned(),
            (18, top + gh / 2),
            style(14.0, centre).transform(FontTransform::Rotate270),
        ))
        .map_err(e)?;
        // Lines (dashed: every other segment of ~8 px), then the legend.
        for s in panel.series {
            let line: Vec<(i32, i32)> = s
                .points
                .iter()
                .filter(finite)
                .map(|&(x, y)| (px(x), py(y)))
                .collect();
            if s.dashed {
                let mut acc = 0.0;
                for seg in line.windows(2) {
                    let (a, b) = (seg[0], seg[1]);
                    let len = (((b.0 - a.0).pow(2) + (b.1 - a.1).pow(2)) as f64).sqrt();
                    if (acc / 8.0) as i64 % 2 == 0 {
                        root.draw(&PathElement::new(vec![a, b], s.color.stroke_width(2)))
                            .map_err(e)?;
                    }
                    acc += len.max(1.0);
                }
            } else {
                root.draw(&PathElement::new(line, s.color.stroke_width(2)))
                    .map_err(e)?;
            }
        }
        for (i, s) in panel.series.iter().enumerate() {
            let y = top + 14 + 20 * i as i32;
            let x = left + 14;
            root.draw(&PathElement::new(
                vec![(x, y), (x + 28, y)],
                s.color.stroke_width(if s.dashed { 1 } else { 2 }),
            ))
            .map_err(e)?;
            root.draw(&Text::new(
                s.label.clone(),
                (x + 36, y),
                style(13.0, Pos::new(HPos::Left, VPos::Center)),
            ))
            .map_err(e)?;
        }
    }
    root.draw(&Text::new(
        x_label.to_owned(),
        (left + gw / 2, h - 22),
        style(14.0, centre),
    ))
    .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Width and height from a PNG's IHDR chunk.
    fn png_size(path: &Path) -> (u32, u32) {
        let b = std::fs::read(path).unwrap();
        assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n");
        let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        (be(16), be(20))
    }

    /// One panel keeps the 900 x 520 figure of `draw_lines`; stacked panels add 300 px each
    /// plus a 44 px gap; a constant series, a NaN and an empty panel are drawn, not refused.
    #[test]
    fn panels_stack_and_take_constants_and_gaps() {
        let dir = std::env::temp_dir().join(format!("ctl-plot-panels-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let line = |points: Vec<(f64, f64)>| Series {
            label: "a".into(),
            points,
            color: RGBColor(0, 0, 0),
            dashed: false,
        };
        let ramp = [line(vec![(0.0, 1.0), (1.0, f64::NAN), (2.0, 3.0)])];
        let flat = [
            line(vec![(0.0, 0.49), (2.0, 0.49)]),
            line(vec![(0.5, -0.0)]),
        ];
        let one = dir.join("one.png");
        draw_lines(&one, "t", "x", "y", &ramp).unwrap();
        assert_eq!(png_size(&one), (900, 520));
        let panels =
            [(&ramp[..], true), (&flat[..], false), (&[][..], false)].map(|(series, from_zero)| {
                Panel {
                    y_label: "y",
                    series,
                    from_zero,
                }
            });
        let three = dir.join("three.png");
        draw_panels(&three, "t", "x", &panels).unwrap();
        assert_eq!(png_size(&three), (900, 60 + 3 * 300 + 2 * 44 + 70));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
