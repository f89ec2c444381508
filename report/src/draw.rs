//! Rendering a [`Figure`] with plotters, on any backend (PNG or SVG).

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::figures::{Figure, Kind, Rgb};

/// The embedded font (DejaVu Sans; its licence is next to it).
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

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

/// Draws one figure on a drawing area.
pub fn draw<DB: DrawingBackend>(f: &Figure, root: &DrawingArea<DB, Shift>) -> Result<()> {
    root.fill(&WHITE).map_err(e(&f.file))?;
    if !f.bars.is_empty() {
        return draw_bars(f, root);
    }
    let mut chart = ChartBuilder::on(root)
        .caption(&f.title, ("sans-serif", 26))
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(90)
        .build_cartesian_2d(f.x_range.0..f.x_range.1, f.y_range.0..f.y_range.1)
        .map_err(e(&f.file))?;
    chart
        .configure_mesh()
        .x_desc(&f.x_label)
        .y_desc(&f.y_label)
        .label_style(("sans-serif", 18))
        .axis_desc_style(("sans-serif", 20))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(e(&f.file))?;
    if let Some(h) = &f.heat {
        let (lo, hi) = h.range;
        let edges = |v: &[f64], i: usize| {
            let a = if i == 0 { v[0] } else { 0.5 * (v[i - 1] + v[i]) };
            let b = if i + 1 == v.len() { v[i] } else { 0.5 * (v[i] + v[i + 1]) };
            (a, b)
        };
        let mut cells = Vec::new();
        for (j, row) in h.values.iter().enumerate() {
            for (i, v) in row.iter().enumerate() {
                if !v.is_finite() {
                    continue;
                }
                let x = ((v - lo) / (hi - lo).max(1e-12)).clamp(0.0, 1.0);
                let c = ViridisRGB::get_color(x);
                let ((x0, x1), (y0, y1)) = (edges(&h.xs, i), edges(&h.ys, j));
                cells.push(Rectangle::new([(x0, y0), (x1, y1)], c.mix(0.85).filled()));
            }
        }
        chart
            .draw_series(cells)
            .map_err(e(&f.file))?
            .label(&h.label)
            .legend(|(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], ViridisRGB::get_color(0.5).filled()));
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
        }
        .map_err(e(&f.file))?;
        anno.label(&s.label).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 18))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(e(&f.file))?;
    root.present().map_err(e(&f.file))?;
    Ok(())
}

fn draw_bars<DB: DrawingBackend>(f: &Figure, root: &DrawingArea<DB, Shift>) -> Result<()> {
    let n = f.bars.len();
    let labels: Vec<String> = f.bars.iter().map(|b| b.label.clone()).collect();
    let mut chart = ChartBuilder::on(root)
        .caption(&f.title, ("sans-serif", 26))
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..n as f64 + 1.6, f.y_range.0..f.y_range.1)
        .map_err(e(&f.file))?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(4 * n + 7)
        .x_label_formatter(&|x| {
            let i = x.floor() as usize;
            if (x - i as f64 - 0.5).abs() < 0.1 { labels.get(i).cloned().unwrap_or_default() } else { String::new() }
        })
        .y_desc(&f.y_label)
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 20))
        .draw()
        .map_err(e(&f.file))?;
    // one colour per segment name, in order of first appearance
    let mut names: Vec<String> = Vec::new();
    for b in &f.bars {
        for (l, _) in &b.segments {
            if !names.contains(l) {
                names.push(l.clone());
            }
        }
    }
    for (k, name) in names.iter().enumerate() {
        let c = Palette99::pick(k).to_rgba();
        let mut rects = Vec::new();
        let mut texts = Vec::new();
        for (i, b) in f.bars.iter().enumerate() {
            let below: f64 = b.segments.iter().take_while(|s| &s.0 != name).map(|s| s.1).sum();
            let Some((_, v)) = b.segments.iter().find(|s| &s.0 == name) else { continue };
            if v.abs() < 1e-9 {
                continue;
            }
            let (x0, x1) = (i as f64 + 0.15, i as f64 + 0.85);
            rects.push(Rectangle::new([(x0, below), (x1, below + v)], c.filled()));
            if v.abs() > 0.04 * (f.y_range.1 - f.y_range.0) {
                texts.push(Text::new(
                    format!("{name} {v:.2}"),
                    (x0 + 0.02, below + 0.5 * v),
                    ("sans-serif", 15).into_font(),
                ));
            }
        }
        chart
            .draw_series(rects)
            .map_err(e(&f.file))?
            .label(name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], c.filled()));
        chart.draw_series(texts).map_err(e(&f.file))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(e(&f.file))?;
    root.present().map_err(e(&f.file))?;
    Ok(())
}
