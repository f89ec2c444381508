//! A sweep file and the runs it makes: its axes (each a list or a range of
//! values, optionally only where an earlier axis has a value), combined as
//! a product or side by side (`zip`), Monte Carlo draws per seed, cut to
//! `limit`; each run a [`Row`] with its index, its values and its name.
//!
//! ```toml
//! network = "udds.toml"                # the base network, relative to this file
//! combine = "product"                  # or "zip": the i-th value of every axis
//! in_process = true                    # one process per run (the default), or the network's processes
//! limit = 100                          # optional: the first N runs
//! duration_s = 60.0                    # optional: every run this long (else the cycle's length)
//! raster_ms = 100                      # optional: the records' raster (else the network's)
//! record = false                       # optional: summaries only, no record.mf4 (default true)
//!
//! [axes]                               # in this order, the last varying fastest
//! vehicle = ["../vehicles/seed-2013.toml", "../vehicles/prius-2010.toml"]
//! cycle = ["udds", "hwfet"]
//! "build.hvc_ecu" = ["hvc_ecu", "hvc_ecu_ecms"]
//! "hvc_ecu.equivalence_factor" = { from = 2.0, to = 3.5, count = 7, when = { "build.hvc_ecu" = "hvc_ecu_ecms" } }
//! initial_soc_frac = [0.6, 0.65]
//! seed = { count = 10 }
//!
//! [sample]                             # drawn per seed (needs a `seed` axis)
//! "driver.speed_kp_per_s" = { uniform = [1.5, 2.5] }
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use bus::UnitId;
use input::InputError;
use serde::Deserialize;

use rig::Failure;
use rig::spec::{Overrides, RunSpec};

/// The file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    description: Option<String>,
    network: String,
    #[serde(default)]
    combine: Combine,
    #[serde(default = "yes")]
    in_process: bool,
    limit: Option<usize>,
    duration_s: Option<f64>,
    raster_ms: Option<u64>,
    #[serde(default = "yes")]
    record: bool,
    axes: BTreeMap<String, toml::Spanned<toml::Value>>,
    #[serde(default)]
    sample: BTreeMap<String, toml::Spanned<Draw>>,
}

fn yes() -> bool {
    true
}
/// A sweep file, expanded.
#[derive(Debug, Clone)]
pub struct Plan {
    pub path: PathBuf,
    pub description: Option<String>,
    /// The base network.
    pub network: PathBuf,
    pub in_process: bool,
    pub combine: Combine,
    pub columns: Vec<Column>,
    pub rows: Vec<Row>,
    duration_s: Option<f64>,
    raster_ms: Option<u64>,
    /// Each run writes record.mf4 (else only its summary).
    record: bool,
}

impl Plan {
    /// Reads and expands a sweep file; every error names the file, the key
    /// and the value.
    pub fn load(path: &Path) -> Result<Plan, InputError> {
        let text = std::fs::read_to_string(path).map_err(|e| InputError::io(path, &e))?;
        let file: SweepFile = input::parse_toml(&text, path, "a sweep needs `network` and `[axes]`")?;
        let line = |at: usize| text[..at.min(text.len())].matches('\n').count() + 1;
        let base = path.parent().unwrap_or(Path::new("."));
        let mut axes: Vec<(String, toml::Spanned<toml::Value>)> = file.axes.into_iter().collect();
        axes.sort_by_key(|(_, v)| v.span().start);
        if axes.is_empty() {
            return Err(InputError::new(path, format!("[axes] is empty; give at least one of {KINDS}")));
        }
        let mut columns = Vec::new();
        let mut parsed: Vec<Axis> = Vec::new();
        for (key, spanned) in &axes {
            let err =
                |why: String| InputError::new(path, why).at_line(line(spanned.span().start)).key(format!("axes.{key}"));
            let kind = Kind::of(key).map_err(err)?;
            let axis = axis::parse(&kind, spanned.get_ref(), &columns, &parsed).map_err(|(why, v)| match v {
                Some(v) => err(why).value(v),
                None => err(why),
            })?;
            if file.combine == Combine::Zip && !axis.when.is_empty() {
                return Err(err("`when` needs combine = \"product\" (a zip pairs every axis's i-th value)".into()));
            }
            let when = axis.when.iter().map(|(i, _)| columns[*i].key.clone()).collect::<Vec<String>>();
            columns.push(Column { key: key.clone(), kind, sampled: false, when });
            parsed.push(axis);
        }
        let seed = columns.iter().position(|c| c.kind == Kind::Seed);
        let mut samples: Vec<(String, toml::Spanned<Draw>)> = file.sample.into_iter().collect();
        samples.sort_by_key(|(_, v)| v.span().start);
        for (key, d) in &samples {
            let err =
                |why: String| InputError::new(path, why).at_line(line(d.span().start)).key(format!("sample.{key}"));
            let kind = Kind::of(key).map_err(err)?;
            if !matches!(kind, Kind::InitialSoc | Kind::Param(..)) {
                return Err(err("a draw sets a number: initial_soc_frac or UNIT.PARAM".into()));
            }
            if columns.iter().any(|c| &c.key == key) {
                return Err(err("is an axis too; give it one or the other".into()));
            }
            match seed {
                None => return Err(err("draws are per seed: give a `seed` axis (e.g. seed = { count = 10 })".into())),
                Some(s) if !parsed[s].when.is_empty() => {
                    return Err(err("draws are per seed: the `seed` axis cannot have a `when`".into()));
                }
                Some(_) => {}
            }
            check_draw(d.get_ref()).map_err(|why| err(why).value(format!("{:?}", d.get_ref())))?;
            columns.push(Column { key: key.clone(), kind, sampled: true, when: Vec::new() });
        }
        let limit = match file.limit {
            Some(0) => return Err(InputError::new(path, "at least 1 run").key("limit").value(0)),
            Some(n) => n.min(MAX_RUNS),
            // one more, to tell too many
            None => MAX_RUNS + 1,
        };
        let mut combos = match file.combine {
            Combine::Product => product(&parsed, limit).map_err(|why| InputError::new(path, why))?,
            Combine::Zip => zip(&parsed, &columns, limit).map_err(|(k, why)| InputError::new(path, why).key(k))?,
        };
        if let Some(s) = seed {
            for c in combos.iter_mut() {
                let seed = match &c[s] {
                    Some(Value::Int(i)) => *i as u64,
                    _ => 0,
                };
                for (key, d) in &samples {
                    c.push(Some(Value::Num(draw(d.get_ref(), seed, key))));
                }
            }
        }
        if let Some(d) = file.duration_s
            && !(d.is_finite() && d > 0.0)
        {
            return Err(InputError::new(path, "a positive number of seconds").key("duration_s").value(d));
        }
        let width = (combos.len().saturating_sub(1)).to_string().len().max(3);
        let rows = combos
            .into_iter()
            .enumerate()
            .map(|(index, values)| Row { index, name: row_name(index, width, &columns, &values), values })
            .collect();
        Ok(Plan {
            path: path.to_path_buf(),
            description: file.description,
            network: base.join(&file.network),
            in_process: file.in_process,
            combine: file.combine,
            columns,
            rows,
            duration_s: file.duration_s,
            raster_ms: file.raster_ms,
            record: file.record,
        })
    }

    /// The overrides of the base network a row runs with.
    pub fn overrides(&self, row: &Row) -> Overrides {
        let base = self.path.parent().unwrap_or(Path::new("."));
        let mut o = Overrides { duration_s: self.duration_s, raster_ms: self.raster_ms, ..Overrides::default() };
        for (c, v) in self.columns.iter().zip(&row.values) {
            let Some(v) = v else { continue };
            match (&c.kind, v) {
                (Kind::Vehicle, Value::Text(p)) => o.vehicle = Some(base.join(p)),
                (Kind::Cycle, Value::Text(s)) => {
                    o.cycle = Some(match driver::cycle::built_in_name(s) {
                        Some(name) => name.to_string(),
                        None => base.join(s).to_string_lossy().into_owned(),
                    })
                }
                (Kind::InitialSoc, v) => o.initial_soc_frac = v.number(),
                (Kind::Duration, v) => o.duration_s = v.number(),
                (Kind::Build(unit), Value::Text(b)) => {
                    // the optimum's row is solved, not run: the base network's HVC checks the rest
                    if let Some(u) = UnitId::from_name(unit)
                        && b != unit
                        && !is_optimum_build(unit, b)
                    {
                        let binary = if b.contains('/') {
                            base.join(b)
                        } else {
                            rig::builds::default_binary(u).with_file_name(b)
                        };
                        o.swaps.push((u, binary));
                    }
                }
                (Kind::Param(unit, param), v) => {
                    if let Some(u) = UnitId::from_name(unit) {
                        o.params.push((u, param.clone(), v.toml()));
                    }
                }
                _ => {}
            }
        }
        o
    }

    /// Whether the row is the optimum's (`"build.hvc_ecu" = "optimum"`):
    /// solved by dynamic programming, not run.
    pub fn is_optimum(&self, row: &Row) -> bool {
        self.columns
            .iter()
            .zip(&row.values)
            .any(|(c, v)| matches!((&c.kind, v), (Kind::Build(u), Some(Value::Text(b))) if is_optimum_build(u, b)))
    }

    /// "cycle = hwfet, hvc_ecu.equivalence_factor = 2.5": a row's values.
    pub fn describe(&self, row: &Row) -> String {
        let parts: Vec<String> = self
            .columns
            .iter()
            .zip(&row.values)
            .filter_map(|(c, v)| v.as_ref().map(|v| format!("{} = {v}", c.key)))
            .collect();
        parts.join(", ")
    }

    /// The row's `vehicle.SECTION.KEY` values.
    fn vehicle_edits(&self, row: &Row) -> Vec<(String, Value)> {
        let edits = self.columns.iter().zip(&row.values);
        edits
            .filter_map(|(c, v)| match (&c.kind, v) {
                (Kind::VehicleKey(k), Some(v)) => Some((k.clone(), v.clone())),
                _ => None,
            })
            .collect()
    }

    /// The row's vehicle with its `vehicle.SECTION.KEY` values set (`None`:
    /// it sets none), checked as every vehicle file is.
    fn derived_vehicle(&self, row: &Row, o: &Overrides) -> Result<Option<String>, String> {
        let edits = self.vehicle_edits(row);
        if edits.is_empty() {
            return Ok(None);
        }
        let base = match &o.vehicle {
            Some(p) => p.clone(),
            None => rig::network::Network::load(&self.network).map_err(|e| e.to_string())?.vehicle_path,
        };
        let text = vehicle_keys::derive(&base, &edits)?;
        vehicle::Vehicle::from_toml_str(&text, &base).map_err(|e| format!("with its vehicle keys set: {e}"))?;
        Ok(Some(text))
    }

    /// A row's run, resolved and checked as `launch run` would (every
    /// value in range, every parameter one its unit's build takes; a row
    /// that sets vehicle keys has its vehicle checked with them, and is
    /// resolved on the base vehicle: [`Plan::spec_into`] runs it).
    pub fn spec(&self, row: &Row) -> Result<RunSpec, Failure> {
        self.resolve(row, None)
    }

    /// A row's run as [`Plan::spec`], its derived vehicle (if it sets
    /// vehicle keys) written into `dir` as `vehicle.toml`.
    pub fn spec_into(&self, row: &Row, dir: &Path) -> Result<RunSpec, Failure> {
        self.resolve(row, Some(dir))
    }

    fn resolve(&self, row: &Row, dir: Option<&Path>) -> Result<RunSpec, Failure> {
        let context = |e: String| {
            Failure::Input(format!("{}: run {} ({}): {e}", self.path.display(), row.index, self.describe(row)))
        };
        let mut o = self.overrides(row);
        if let (Some(text), Some(dir)) = (self.derived_vehicle(row, &o).map_err(context)?, dir) {
            let path = dir.join(vehicle_keys::VEHICLE_FILE);
            std::fs::write(&path, text).map_err(|e| context(format!("writing {}: {e}", path.display())))?;
            o.vehicle = Some(path);
        }
        let mut spec = RunSpec::resolve(&self.network, &o).map_err(|e| context(e.to_string()))?;
        spec.record = self.record;
        if self.in_process {
            rig::in_process::check_in_process(&spec)
                .map_err(|e| context(format!("{e} (or set in_process = false in the sweep file)")))?;
        }
        Ok(spec)
    }

    /// Checks every row before any runs.
    pub fn check(&self) -> Result<(), Failure> {
        for row in &self.rows {
            self.spec(row)?;
        }
        Ok(())
    }

    /// The row of `index`, or why there is none.
    pub fn row(&self, index: usize) -> Result<&Row, Failure> {
        self.rows.get(index).ok_or_else(|| {
            Failure::Input(format!(
                "{}: --index {index}: the sweep has {} runs (0 to {})",
                self.path.display(),
                self.rows.len(),
                self.rows.len().saturating_sub(1)
            ))
        })
    }

    /// Column key -> value of a row (`None`: does not apply).
    pub fn values(&self, row: &Row) -> BTreeMap<String, Option<Value>> {
        values_of(&self.columns, row)
    }
}

/// Column key -> value of a row (`None`: does not apply).
pub fn values_of(columns: &[Column], row: &Row) -> BTreeMap<String, Option<Value>> {
    columns.iter().zip(&row.values).map(|(c, v)| (c.key.clone(), v.clone())).collect()
}

/// Every combination, the last axis fastest, at most `limit`; an axis
/// whose `when` does not hold takes no value.
fn product(axes: &[Axis], limit: usize) -> Result<Vec<Vec<Option<Value>>>, String> {
    fn go(axes: &[Axis], cur: &mut Vec<Option<Value>>, out: &mut Vec<Vec<Option<Value>>>, limit: usize) -> bool {
        if out.len() >= limit {
            return false;
        }
        let Some(axis) = axes.get(cur.len()) else {
            out.push(cur.clone());
            return true;
        };
        let applies = axis.when.iter().all(|(i, v)| cur[*i].as_ref() == Some(v));
        if !applies {
            cur.push(None);
            let more = go(axes, cur, out, limit);
            cur.pop();
            return more;
        }
        for v in &axis.values {
            cur.push(Some(v.clone()));
            let more = go(axes, cur, out, limit);
            cur.pop();
            if !more {
                return false;
            }
        }
        true
    }
    let mut out = Vec::new();
    go(axes, &mut Vec::new(), &mut out, limit);
    if out.len() > MAX_RUNS {
        return Err(format!("the axes make more than {MAX_RUNS} runs; give `limit` or fewer values"));
    }
    Ok(out)
}

/// The i-th value of every axis.
fn zip(axes: &[Axis], columns: &[Column], limit: usize) -> Result<Vec<Vec<Option<Value>>>, (String, String)> {
    let n = axes[0].values.len();
    if let Some((a, c)) = axes.iter().zip(columns).find(|(a, _)| a.values.len() != n) {
        return Err((
            format!("axes.{}", c.key),
            format!("has {} values, the first axis {n}: combine = \"zip\" pairs axes of one length", a.values.len()),
        ));
    }
    Ok((0..n.min(limit)).map(|i| axes.iter().map(|a| Some(a.values[i].clone())).collect()).collect())
}

fn check_draw(d: &Draw) -> Result<(), String> {
    match *d {
        Draw::Uniform([lo, hi]) if lo.is_finite() && hi.is_finite() && lo < hi => Ok(()),
        Draw::Uniform(_) => Err("uniform = [LOW, HIGH], finite, LOW below HIGH".into()),
        Draw::Normal([m, sd]) if m.is_finite() && sd.is_finite() && sd > 0.0 => Ok(()),
        Draw::Normal(_) => Err("normal = [MEAN, SD], finite, SD above 0".into()),
    }
}

/// A draw for a seed and a key: the same on every machine (splitmix64 of
/// the seed and the key's FNV-1a hash).
pub fn draw(d: &Draw, seed: u64, key: &str) -> f64 {
    let mut state =
        seed ^ key.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3));
    let mut next = || {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    };
    match *d {
        Draw::Uniform([lo, hi]) => lo + (hi - lo) * next(),
        Draw::Normal([m, sd]) => {
            let (u1, u2) = (1.0 - next(), next());
            m + sd * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        }
    }
}

/// `build.UNIT = b` names the optimum (only the HVC's axis can).
fn is_optimum_build(unit: &str, b: &str) -> bool {
    unit == UnitId::HvcEcu.name() && b == crate::optimum_row::OPTIMUM_BUILD
}

/// `0012-seed-2013_udds_hvc_ecu_ecms_equivalence_factor=2.5`.
fn row_name(index: usize, width: usize, columns: &[Column], values: &[Option<Value>]) -> String {
    let mut parts = Vec::new();
    for (c, v) in columns.iter().zip(values) {
        let Some(v) = v else { continue };
        let s = match (&c.kind, v) {
            _ if c.sampled => continue,
            (Kind::Vehicle | Kind::Cycle | Kind::Build(_), Value::Text(p)) => {
                Path::new(p).file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| p.clone())
            }
            (Kind::Param(_, p), v) => format!("{p}={v}"),
            (Kind::VehicleKey(k), v) => format!("{}={v}", k.rsplit('.').next().unwrap_or(k)),
            (Kind::InitialSoc, v) => format!("soc={v}"),
            (Kind::Duration, v) => format!("{v}s"),
            (Kind::Seed, v) => format!("seed={v}"),
            (_, v) => v.to_string(),
        };
        parts.push(s);
    }
    let slug: String = parts
        .join("_")
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || "._=-+".contains(c) { c } else { '-' })
        .take(96)
        .collect();
    if slug.is_empty() { format!("{index:0width$}") } else { format!("{index:0width$}-{slug}") }
}

mod axis;
#[cfg(test)]
mod tests;
mod values;
mod vehicle_keys;

use values::{Axis, KINDS};
pub use values::{Column, Combine, Draw, Kind, MAX_RUNS, Row, Value};
