//! The report's figures from any run (Figs. 5.2 to 5.11 of the seed report
//! and an energy audit), for one run or two side by side, as PNG or SVG at
//! 1600x900, and `report.html`: one static page with the summary table and
//! every figure, openable from disk.
//!
//! [`figures`] builds each figure as data (series, bands, maps, extents);
//! [`draw`] renders them with plotters and an embedded font, so no system
//! font library is needed.

pub mod data;
pub mod draw;
pub mod figures;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plotters::prelude::*;

pub use data::RunData;
pub use figures::Figure;

/// Size of every figure (px).
pub const WIDTH: u32 = 1600;
pub const HEIGHT: u32 = 900;

/// The image format of the figures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Png,
    Svg,
}

impl Format {
    pub fn ext(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Svg => "svg",
        }
    }
}

/// What [`render`] wrote.
#[derive(Debug, Clone)]
pub struct Written {
    pub figures: Vec<PathBuf>,
    pub html: PathBuf,
    /// The runs whose record is unfinished (stopped or killed): the page
    /// says so; so should whoever shows it.
    pub unfinished: Vec<String>,
    /// The runs cut short before writing their summary: theirs was
    /// recomputed from the record.
    pub recomputed: Vec<String>,
}

/// Renders one figure to a file.
pub fn render_figure(f: &Figure, path: &Path, format: Format) -> Result<()> {
    draw::register_font()?;
    match format {
        Format::Png => {
            let root = BitMapBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area();
            draw::draw(f, &root)?;
        }
        Format::Svg => {
            let root = SVGBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area();
            draw::draw(f, &root)?;
        }
    }
    Ok(())
}

/// Reads `dir` (and `vs`), writes `dir/figures/*` and `dir/report.html`.
pub fn render(dir: &Path, vs: Option<&Path>, format: Format) -> Result<Written> {
    // an older page must not stand for this run's if this one fails
    let html = dir.join("report.html");
    if html.exists() {
        std::fs::remove_file(&html).with_context(|| format!("removing the old {}", html.display()))?;
    }
    let run = RunData::load(dir)?;
    let other = vs.map(RunData::load).transpose()?;
    let mut runs = vec![&run];
    if let Some(o) = &other {
        runs.push(o);
    }
    let out = dir.join("figures");
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let mut written = Vec::new();
    for f in figures::all(&runs) {
        let path = out.join(format!("{}.{}", f.file, format.ext()));
        render_figure(&f, &path, format).with_context(|| format!("writing {}", path.display()))?;
        written.push((path, f.caption));
    }
    std::fs::write(&html, page(&runs, &written, dir)?).with_context(|| format!("writing {}", html.display()))?;
    let written = written.into_iter().map(|w| w.0).collect();
    let unfinished = runs.iter().filter(|r| !r.finished).map(|r| r.label.clone()).collect();
    let recomputed = runs.iter().filter(|r| r.summary.recomputed.is_some()).map(|r| r.label.clone()).collect();
    Ok(Written { figures: written, html, unfinished, recomputed })
}

/// Runs to draw beside an optimum (`launch optimize --vs`): each must be
/// of the optimum's vehicle and cycle (by name).
pub fn runs_of(vehicle: &str, cycle: &str, run_dirs: &[PathBuf]) -> Result<Vec<RunData>> {
    let runs = run_dirs.iter().map(|d| RunData::load(d)).collect::<Result<Vec<_>>>()?;
    for (r, d) in runs.iter().zip(run_dirs) {
        if r.vehicle.name() != vehicle || r.cycle.name != cycle {
            anyhow::bail!(
                "{}: a run of {} over {}, not of this optimum's {vehicle} over {cycle}",
                d.display(),
                r.vehicle.name(),
                r.cycle.name
            );
        }
    }
    Ok(runs)
}

/// The optimum of a cycle beside runs of it ([`runs_of`]): writes
/// `out/optimum_*.EXT`, the paths returned.
pub fn render_optimum(
    out: &Path,
    o: &figures::optimum::OptimalRun,
    runs: &[RunData],
    format: Format,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let refs: Vec<&RunData> = runs.iter().collect();
    let mut written = Vec::new();
    for f in figures::optimum::all(o, &refs) {
        let path = out.join(format!("{}.{}", f.file, format.ext()));
        render_figure(&f, &path, format).with_context(|| format!("writing {}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}

/// Text for HTML: `&`, `<` and `>` escaped.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// The static page: the summary table of each run, then every figure.
fn page(runs: &[&RunData], figures: &[(PathBuf, String)], dir: &Path) -> Result<String> {
    let mut s = String::from("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>");
    let names: Vec<String> = runs.iter().map(|r| r.label.clone()).collect();
    s.push_str(&escape(&names.join(" vs ")));
    s.push_str("</title>\n<style>body{font-family:sans-serif;margin:2em;max-width:1700px}pre{background:#f4f4f4;padding:1em}img{width:100%;max-width:1600px;border:1px solid #ddd}figure{margin:1.5em 0}figcaption{max-width:1600px;color:#333;line-height:1.4}</style></head><body>\n");
    s.push_str(&format!("<h1>{}</h1>\n", escape(&names.join(" vs "))));
    for r in runs {
        s.push_str(&format!("<h2>{}</h2>\n", escape(&r.label)));
        if !r.finished {
            s.push_str(&format!(
                "<p style=\"color:#b00\"><b>Unfinished record</b>: its run was stopped or killed; it holds {:.1} s, \
                 what was written up to then.</p>\n",
                r.time_s.last().copied().unwrap_or(0.0)
            ));
        }
        s.push_str(&format!("<pre>{}</pre>\n", escape(&r.summary.table())));
    }
    for (f, caption) in figures {
        let rel = f.strip_prefix(dir).unwrap_or(f);
        let name = rel.display().to_string();
        s.push_str(&format!(
            "<figure><img src=\"{}\" alt=\"{}\"><figcaption>{}</figcaption></figure>\n",
            escape(&name),
            escape(&name),
            escape(caption)
        ));
    }
    s.push_str("</body></html>\n");
    Ok(s)
}
