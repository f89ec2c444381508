//! A sweep's figures: each headline metric against each swept axis, one
//! series per combination of the other axes (runs where the axis does not
//! apply, e.g. the rule-based HVC under an ECMS parameter, as a dashed
//! line across), and `sweep.html` with the table and every figure.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use report::figures::{Figure, Kind, Series, extent};

use rig::Failure;

use crate::plan::Kind as AxisKind;
use crate::row::PlanRecord;
use crate::table::{Data, Table};

/// What each axis is plotted against: (column, what it is, with its unit).
pub const HEADLINE: &[(&str, &str)] = &[
    ("soc_corrected_mpg", "fuel economy, SOC-corrected (mpg)"),
    ("soc_end_frac", "final SOC (fraction)"),
    ("engine_start_count", "engine starts"),
    ("speed_error_rms_mph", "speed error, RMS (mph)"),
];

/// Ten colours that stay apart (matplotlib's tab10).
const COLOURS: [(u8, u8, u8); 10] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
];

/// A series' points (x, y), and its y where the axis does not apply.
type Group = (Vec<(f64, f64)>, Vec<f64>);

/// A cell's short form in a legend: a path's file stem, else the text.
fn short(d: &Data, i: usize) -> String {
    short_text(&d.text(i))
}

/// A path's file stem, else the text.
fn short_text(t: &str) -> String {
    match Path::new(t).file_stem() {
        Some(stem) if t.contains('/') => stem.to_string_lossy().into_owned(),
        _ => t.to_string(),
    }
}

/// Every figure of the table: each headline metric against each axis with
/// more than one value.
pub fn figures(plan: &PlanRecord, t: &Table) -> Vec<Figure> {
    let mut out = Vec::new();
    let axes: Vec<&crate::plan::Column> = plan.columns.iter().collect();
    for (a, axis) in axes.iter().enumerate() {
        // a seed is a name, not a quantity (its draws are plotted)
        if axis.kind == AxisKind::Seed {
            continue;
        }
        let Some(x) = t.column(&axis.key) else { continue };
        let distinct: std::collections::BTreeSet<String> = (0..t.rows).map(|i| x.data.text(i)).collect();
        if distinct.iter().filter(|s| !s.is_empty()).count() < 2 {
            continue;
        }
        // the series: the other axes' values (not draws, not seeds, not the
        // axes this one's `when` looks at: where it does not hold, the
        // series' runs are a dashed line in the same colour)
        let group_cols: Vec<&crate::table::Column> = axes
            .iter()
            .enumerate()
            .filter(|(b, c)| *b != a && !c.sampled && c.kind != AxisKind::Seed && !axis.when.contains(&c.key))
            .filter_map(|(_, c)| t.column(&c.key))
            .collect();
        let view = AxisView {
            axis,
            x,
            group_cols,
            when_cols: axis.when.iter().filter_map(|k| t.column(k)).collect(),
            numeric: matches!(x.data, Data::Float(_) | Data::Int(_)),
            categories: distinct.iter().filter(|s| !s.is_empty()).cloned().collect(),
        };
        out.extend(HEADLINE.iter().filter_map(|(metric, y_label)| view.figure(t, metric, y_label)));
    }
    out
}

/// One axis of the sweep as its figures plot it.
struct AxisView<'a> {
    axis: &'a crate::plan::Column,
    x: &'a crate::table::Column,
    /// The columns whose values make a series.
    group_cols: Vec<&'a crate::table::Column>,
    /// The axes the axis's `when` looks at.
    when_cols: Vec<&'a crate::table::Column>,
    numeric: bool,
    /// The text values, in order (their positions are the x of a text axis).
    categories: Vec<String>,
}

impl AxisView<'_> {
    /// Row `i`'s x, where the axis applies.
    fn xval(&self, i: usize) -> Option<f64> {
        if self.numeric {
            self.x.data.number(i)
        } else {
            self.categories.iter().position(|c| *c == self.x.data.text(i)).map(|p| p as f64)
        }
    }

    /// `metric` (`y_label`) against this axis, a series per combination of
    /// the other axes.
    fn figure(&self, t: &Table, metric: &str, y_label: &str) -> Option<Figure> {
        let y = t.column(metric)?;
        let mut groups: BTreeMap<Vec<String>, Group> = BTreeMap::new();
        // what the `when` axes were, where this one applied and where not
        let (mut present_as, mut absent_as) = (BTreeMap::new(), BTreeMap::new());
        for i in 0..t.rows {
            let Some(yv) = y.data.number(i) else { continue };
            let key: Vec<String> =
                self.group_cols.iter().map(|c| short(&c.data, i)).filter(|s| !s.is_empty()).collect();
            let g = groups.entry(key.clone()).or_default();
            let what: Vec<String> =
                self.when_cols.iter().map(|c| format!("{} = {}", c.name, short(&c.data, i))).collect();
            match self.xval(i) {
                Some(xv) => {
                    g.0.push((xv, yv));
                    present_as.entry(key).or_insert_with(|| what.join(", "));
                }
                None => {
                    g.1.push(yv);
                    absent_as.entry(key).or_insert_with(|| what.join(", "));
                }
            }
        }
        let xs: Vec<f64> = (0..t.rows).filter_map(|i| self.xval(i)).collect();
        let x_range =
            if self.numeric { extent(xs.iter().copied()) } else { (-0.5, self.categories.len() as f64 - 0.5) };
        let mut series = Vec::new();
        for (n, (key, (mut pts, flat))) in groups.into_iter().enumerate() {
            let colour = COLOURS[n % COLOURS.len()];
            let label = if key.is_empty() { "all runs".to_string() } else { key.join(", ") };
            pts.sort_by(|p, q| p.0.total_cmp(&q.0));
            if !pts.is_empty() {
                let kind = if self.axis.sampled { Kind::Markers } else { Kind::LinePoints };
                let label = match present_as.get(&key) {
                    Some(w) if !w.is_empty() => format!("{label} ({w})"),
                    _ => label.clone(),
                };
                series.push(Series { label, color: colour, kind, points: pts });
            }
            if !flat.is_empty() {
                let mean = flat.iter().sum::<f64>() / flat.len() as f64;
                let what: String = match absent_as.get(&key) {
                    Some(w) if !w.is_empty() => w.clone(),
                    _ => format!("no {}", self.axis.key),
                };
                series.push(Series {
                    label: format!("{label} ({what})"),
                    color: colour,
                    kind: Kind::Dashed,
                    points: vec![(x_range.0, mean), (x_range.1, mean)],
                });
            }
        }
        let mut y_range = extent(series.iter().flat_map(|s| s.points.iter().map(|p| p.1)));
        // room above the data for the legend (upper right)
        y_range.1 += (y_range.1 - y_range.0) * 0.06 * series.len() as f64;
        let key = &self.axis.key;
        Some(Figure {
            file: format!("{metric}-vs-{}", key.replace(['.', '/'], "_")),
            title: format!("{y_label} against {key}"),
            x_label: x_label(key, self.numeric, &self.categories),
            y_label: y_label.to_string(),
            x_range,
            y_range,
            series,
            ..Figure::default()
        })
    }
}

/// The x axis's name; for text values, which value each position is.
fn x_label(key: &str, numeric: bool, categories: &[String]) -> String {
    if numeric {
        return key.to_string();
    }
    let named: Vec<String> = categories.iter().enumerate().map(|(i, c)| format!("{i} = {}", short_text(c))).collect();
    format!("{key}: {}", named.join(", "))
}

/// Renders every figure into `dir/figures/` as PNG.
pub fn render(dir: &Path, plan: &PlanRecord, t: &Table) -> Result<Vec<PathBuf>, Failure> {
    let out = dir.join("figures");
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let mut written = Vec::new();
    for f in figures(plan, t) {
        let path = out.join(format!("{}.png", f.file));
        report::render_figure(&f, &path, report::Format::Png).with_context(|| format!("writing {}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}

/// `sweep.html`: what was swept, the table, every figure (paths relative
/// to `dir`, so the page opens from disk).
pub fn page(plan: &PlanRecord, t: &Table, missing: &[(usize, String)], figures: &[PathBuf], dir: &Path) -> String {
    use report::escape;
    let title = format!("Sweep {}", plan.sweep);
    let mut s = format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{}</title>\n<style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse;font-size:12px}}td,th{{border:1px solid #ccc;padding:2px 6px;text-align:right}}img{{width:100%;max-width:1600px;border:1px solid #ddd;margin:1em 0}}</style></head><body>\n<h1>{}</h1>\n",
        escape(&title),
        escape(&title)
    );
    if let Some(d) = &plan.description {
        s += &format!("<p>{}</p>\n", escape(d));
    }
    s += &format!(
        "<p>Base network {}; {} runs, {} complete, {} missing{}.</p>\n",
        escape(&plan.network),
        plan.rows.len(),
        t.rows,
        missing.len(),
        if missing.is_empty() {
            String::new()
        } else {
            let list: Vec<String> = missing.iter().take(20).map(|(i, _)| i.to_string()).collect();
            format!(" (runs {}{})", list.join(", "), if missing.len() > 20 { ", ..." } else { "" })
        }
    );
    for f in figures {
        let rel = f.strip_prefix(dir).unwrap_or(f);
        s += &format!(
            "<img src=\"{}\" alt=\"{}\">\n",
            escape(&rel.display().to_string()),
            escape(&rel.display().to_string())
        );
    }
    s += "<table>\n<tr>";
    for c in &t.columns {
        s += &format!("<th>{}</th>", escape(&c.name));
    }
    s += "</tr>\n";
    for i in 0..t.rows {
        s += "<tr>";
        for c in &t.columns {
            let cell = match &c.data {
                Data::Float(v) => v[i].map(|x| format!("{x:.4}")).unwrap_or_default(),
                _ => c.data.text(i),
            };
            s += &format!("<td>{}</td>", escape(&cell));
        }
        s += "</tr>\n";
    }
    s += "</table>\n</body></html>\n";
    s
}
