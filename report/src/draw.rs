//! Rendering a [`Figure`] with plotters, on any backend (PNG or SVG).

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::figures::{Figure, Heat, Kind, Rgb};

/// The embedded font (DejaVu Sans; its licence is next to it).
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// The plot's coordinates: x and y both `f64`.
type Plane = Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>;

/// Width of the panel beside a map's plot: its colour bar and legend (px).
const SIDE_PX: u32 = 360;

/// Registers the embedded font as plotters' `sans-serif` (once).
pub fn register_font() -> Result<()> {
    static DONE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *DONE.get_or_init(|| plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok());
    if ok { Ok(()) } else { Err(anyhow!("the embedded font does not load")) }
}

fn rgb(c: Rgb) -> RGBColor {
    RGBColor(c.0, c.1, c.2)
}

fn e<E: std::fmt::Debug>(what: &str) -> impl FnOnce(E) -> anyhow::Error + '_ {
    move |err| anyhow!("drawing {what}: {err:?}")
}

/// The colour of a map's value on its scale.
fn heat_colour(h: &Heat, v: f64) -> RGBColor {
    let (lo, hi) = h.range;
    ViridisRGB::get_color(((v - lo) / (hi - lo).max(1e-12)).clamp(0.0, 1.0))
}

/// The name of the lane at `y`, if `y` is one (else no tick label).
fn lane_name(f: &Figure, y: f64) -> String {
    f.y_lanes.iter().find(|(at, _)| (at - y).abs() < 1e-6).map(|l| l.1.clone()).unwrap_or_default()
}

/// Width of the y label area: a lane chart's names need room.
fn y_area(f: &Figure) -> u32 {
    let longest = f.y_lanes.iter().map(|l| l.1.chars().count()).max().unwrap_or(0) as u32;
    (longest * 10 + 30).max(90)
}

/// Draws one figure on a drawing area.
pub fn draw<DB: DrawingBackend>(f: &Figure, root: &DrawingArea<DB, Shift>) -> Result<()> {
    root.fill(&WHITE).map_err(e(&f.file))?;
    let (main, side) = if f.legend_outside || f.heat.is_some() {
        let (w, _) = root.dim_in_pixel();
        let (a, b) = root.split_horizontally(w.saturating_sub(SIDE_PX));
        (a, Some(b))
    } else {
        (root.clone(), None)
    };
    let y_labels = if f.y_lanes.is_empty() { 10 } else { 4 * (f.y_lanes.len() + 2) };
    let mut chart = ChartBuilder::on(&main)
        .caption(&f.title, ("sans-serif", 24))
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(y_area(f))
        .build_cartesian_2d(f.x_range.0..f.x_range.1, f.y_range.0..f.y_range.1)
        .map_err(e(&f.file))?;
    let lanes = |y: &f64| lane_name(f, *y);
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(&f.x_label)
        .y_desc(&f.y_label)
        .y_labels(y_labels)
        .label_style(("sans-serif", 18))
        .axis_desc_style(("sans-serif", 20))
        .light_line_style(RGBColor(235, 235, 235));
    if !f.y_lanes.is_empty() {
        mesh.y_label_formatter(&lanes).disable_y_mesh();
    }
    mesh.draw().map_err(e(&f.file))?;
    if let Some(h) = &f.heat {
        let edges = |v: &[f64], i: usize| {
            let a = if i == 0 { v[0] } else { 0.5 * (v[i - 1] + v[i]) };
            let b = if i + 1 == v.len() { v[i] } else { 0.5 * (v[i] + v[i + 1]) };
            (a, b)
        };
        let mut cells = Vec::new();
        for (j, row) in h.values.iter().enumerate() {
            for (i, v) in row.iter().enumerate() {
                if v.is_finite() {
                    let ((x0, x1), (y0, y1)) = (edges(&h.xs, i), edges(&h.ys, j));
                    cells.push(Rectangle::new([(x0, y0), (x1, y1)], heat_colour(h, *v).filled()));
                }
            }
        }
        chart.draw_series(cells).map_err(e(&f.file))?;
    }
    for b in &f.bands {
        let mut poly: Vec<(f64, f64)> = b.points.iter().map(|p| (p.0, p.2)).collect();
        poly.extend(b.points.iter().rev().map(|p| (p.0, p.1)));
        let c = rgb(b.color);
        chart
            .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.6).filled())))
            .map_err(e(&f.file))?
            .label(&b.label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], c.mix(0.6).filled()));
    }
    if !f.bars.is_empty() {
        draw_bars(f, &mut chart)?;
    }
    for s in &f.series {
        let c = rgb(s.color);
        let anno = match s.kind {
            // 1 px: plotters joins wider polylines with mitres, which spike
            // where a step signal turns back within a pixel
            Kind::Line => chart.draw_series(LineSeries::new(s.points.iter().cloned(), c.stroke_width(1))),
            Kind::Dashed => chart.draw_series(DashedLineSeries::new(s.points.iter().cloned(), 8, 5, c.stroke_width(2))),
            Kind::Points => chart.draw_series(s.points.iter().map(|p| Circle::new(*p, 2, c.filled()))),
            Kind::Markers => chart.draw_series(s.points.iter().map(|p| Circle::new(*p, 5, c.filled()))),
            Kind::LinePoints => {
                chart.draw_series(s.points.iter().map(|p| Circle::new(*p, 5, c.filled()))).map_err(e(&f.file))?;
                chart.draw_series(LineSeries::new(s.points.iter().cloned(), c.stroke_width(2)))
            }
            Kind::Spans => chart.draw_series(
                s.points
                    .chunks_exact(2)
                    .map(|p| Rectangle::new([(p[0].0, p[0].1 - 0.1), (p[1].0, p[1].1 + 0.1)], c.filled())),
            ),
        }
        .map_err(e(&f.file))?;
        // a lane's spans are named on the axis: in the legend only to tell two runs apart
        if !s.label.is_empty() && (s.kind != Kind::Spans || f.runs.len() > 1) {
            anno.label(&s.label).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3)));
        }
    }
    match side {
        Some(side) => draw_side(f, &side)?,
        None if f.bars.is_empty() && (f.series.iter().any(|s| s.kind != Kind::Spans) || f.runs.len() > 1) => {
            legend(f, &mut chart, 18, SeriesLabelPosition::UpperRight)?
        }
        None => {}
    }
    root.present().map_err(e(&f.file))?;
    Ok(())
}

/// The panel beside a map: its colour bar with its ticks, then the legend.
fn draw_side<DB: DrawingBackend>(f: &Figure, side: &DrawingArea<DB, Shift>) -> Result<()> {
    let font = ("sans-serif", 18).into_font();
    let mut y = 60;
    if let Some(h) = &f.heat {
        side.draw(&Text::new(h.label.clone(), (20, y), font.clone())).map_err(e(&f.file))?;
        y += 30;
        let (top, height) = (y, 420);
        let (lo, hi) = h.range;
        for k in 0..height {
            let v = hi - (hi - lo) * k as f64 / height as f64;
            side.draw(&Rectangle::new([(20, top + k), (60, top + k + 1)], heat_colour(h, v).filled()))
                .map_err(e(&f.file))?;
        }
        side.draw(&Rectangle::new([(20, top), (60, top + height)], BLACK)).map_err(e(&f.file))?;
        // the ends are named as such; the ticks between them
        for t in h.ticks.iter().filter(|t| (*t - lo).abs() > 0.04 * (hi - lo) && (hi - *t).abs() > 0.04 * (hi - lo)) {
            let at = top + ((hi - t) / (hi - lo).max(1e-12) * height as f64).round() as i32;
            side.draw(&PathElement::new(vec![(60, at), (68, at)], BLACK)).map_err(e(&f.file))?;
            side.draw(&Text::new(format!("{t}"), (74, at - 9), font.clone())).map_err(e(&f.file))?;
        }
        side.draw(&Text::new(format!("{hi} and above"), (74, top - 9), font.clone())).map_err(e(&f.file))?;
        side.draw(&Text::new(format!("{lo} and below"), (74, top + height - 9), font.clone())).map_err(e(&f.file))?;
        y = top + height + 50;
    }
    for s in &f.series {
        let c = rgb(s.color);
        let style = if s.kind == Kind::Dashed { c.stroke_width(2) } else { c.stroke_width(4) };
        side.draw(&PathElement::new(vec![(20, y), (50, y)], style)).map_err(e(&f.file))?;
        side.draw(&Text::new(s.label.clone(), (58, y - 9), font.clone())).map_err(e(&f.file))?;
        y += 28;
    }
    Ok(())
}

/// A bar chart's bars, horizontal, each in its lane (one per run, the
/// second just below the first), with its value and its share of the
/// sources beside it.
fn draw_bars<'a, DB: DrawingBackend + 'a>(f: &Figure, chart: &mut ChartContext<'a, DB, Plane>) -> Result<()> {
    let runs = f.bars.first().map(|b| b.segments.len()).unwrap_or(1).max(1);
    let h = 0.7 / runs as f64;
    let sources: Vec<f64> = (0..runs)
        .map(|k| f.bars.iter().filter(|b| b.label.starts_with("source")).map(|b| b.segments[k].1).sum())
        .collect();
    for (k, colours) in crate::figures::PALETTE.iter().cycle().take(runs).enumerate() {
        let c = rgb(colours[0]);
        let mut rects = Vec::new();
        let mut texts = Vec::new();
        for (bar, lane) in f.bars.iter().zip(&f.y_lanes) {
            let Some((_, v)) = bar.segments.get(k) else { continue };
            let top = lane.0 + 0.35 - k as f64 * h;
            rects.push(Rectangle::new([(0.0, top), (*v, top - h)], c.filled()));
            let share = if sources[k] > 0.0 { format!("  ({:.1} %)", 100.0 * v / sources[k]) } else { String::new() };
            texts.push(Text::new(
                format!("{v:.3} MJ{share}"),
                (v.max(0.0) + 0.01 * (f.x_range.1 - f.x_range.0), top - 0.5 * h + 0.12),
                ("sans-serif", 15).into_font(),
            ));
        }
        let anno = chart.draw_series(rects).map_err(e(&f.file))?;
        if runs > 1 {
            let name = f.runs.get(k).cloned().unwrap_or_default();
            anno.label(name).legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], c.filled()));
        }
        chart.draw_series(texts).map_err(e(&f.file))?;
    }
    if runs > 1 {
        legend(f, chart, 16, SeriesLabelPosition::LowerRight)?;
    }
    Ok(())
}

/// The legend of the series labelled so far, boxed, over the plot at `at`.
fn legend<'a, DB: DrawingBackend + 'a>(
    f: &Figure,
    chart: &mut ChartContext<'a, DB, Plane>,
    font_px: u32,
    at: SeriesLabelPosition,
) -> Result<()> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", font_px))
        .position(at)
        .draw()
        .map_err(e(&f.file))
}
