//! `launch sweep collect DIR`: one table of every complete run of a sweep
//! (its values, then its summary's figures, in the plan's order) as
//! `sweep.csv` and `sweep.parquet`, the figures of the headline metrics
//! against every axis, and `sweep.html`.
//!
//! The table holds only what a run determines (no wall time), so a sweep
//! run twice, or interrupted and resumed, collects to the same table.

use std::fs::File;
use std::path::Path;
use std::sync::Arc;

use anyhow::Context;
use parquet::basic::{LogicalType, Repetition, Type as Physical};
use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;
use record::Summary;

use rig::Failure;

use crate::plan::Value;
use crate::row::PlanRecord;

/// A column's cells (`None`: empty, e.g. an axis whose `when` did not hold).
#[derive(Debug, Clone, PartialEq)]
pub enum Data {
    Text(Vec<Option<String>>),
    Float(Vec<Option<f64>>),
    Int(Vec<Option<i64>>),
    Bool(Vec<Option<bool>>),
}

impl Data {
    /// Cell `i` as a number, where it is one.
    pub fn number(&self, i: usize) -> Option<f64> {
        match self {
            Data::Float(v) => v[i],
            Data::Int(v) => v[i].map(|x| x as f64),
            _ => None,
        }
    }

    /// Cell `i` as text (empty when `None`).
    pub fn text(&self, i: usize) -> String {
        match self {
            Data::Text(v) => v[i].clone().unwrap_or_default(),
            Data::Float(v) => v[i].map(|x| x.to_string()).unwrap_or_default(),
            Data::Int(v) => v[i].map(|x| x.to_string()).unwrap_or_default(),
            Data::Bool(v) => v[i].map(|x| x.to_string()).unwrap_or_default(),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    pub name: String,
    pub data: Data,
    /// A swept axis (or a draw), not a figure of the run.
    pub axis: bool,
}

/// The sweep's table.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub columns: Vec<Column>,
    pub rows: usize,
}

impl Table {
    pub fn column(&self, name: &str) -> Option<&Column> {
        self.columns.iter().find(|c| c.name == name)
    }
}

/// A run's figure in the table: its name (with its unit) and its value.
type Metric = (&'static str, fn(&Summary) -> Option<f64>);

/// The summary's figures every row gets, in order (counts are whole numbers).
pub const METRICS: &[Metric] = &[
    ("soc_corrected_mpg", |s| s.soc_corrected_mpg),
    ("mpg", |s| s.mpg),
    ("fuel_g", |s| Some(s.fuel_g)),
    ("soc_corrected_fuel_g", |s| Some(s.soc_corrected_fuel_g)),
    ("fuel_l_per_100km", |s| s.fuel_l_per_100km),
    ("distance_mi", |s| Some(s.distance_mi)),
    ("sim_time_s", |s| Some(s.sim_time_s)),
    ("soc_start_frac", |s| Some(s.soc_start_frac)),
    ("soc_end_frac", |s| Some(s.soc_end_frac)),
    ("soc_min_frac", |s| Some(s.soc_min_frac)),
    ("soc_max_frac", |s| Some(s.soc_max_frac)),
    ("speed_error_rms_mph", |s| Some(s.speed_error_rms_mph)),
    ("speed_error_max_mph", |s| Some(s.speed_error_max_mph)),
    ("trace_violation_s", |s| Some(s.trace_violation_s)),
    ("ev_time_frac", |s| Some(s.time_share.ev_frac)),
    ("hybrid_time_frac", |s| Some(s.time_share.hybrid_frac)),
    ("engine_off_time_frac", |s| Some(s.time_share.engine_off_frac)),
    ("audit_closure_error_frac", |s| Some(s.energy_audit.closure_error_frac)),
];

/// A whole-number figure: its name and its value.
type Count = (&'static str, fn(&Summary) -> u64);

/// Whole-number figures.
pub const COUNTS: &[Count] = &[
    ("engine_start_count", |s| s.engine_start_count),
    ("hvc_transition_count", |s| s.hvc_transition_count),
    ("trace_violation_ticks", |s| s.trace_violation_ticks),
];

/// Reads every complete run of the plan in `dir`.
pub fn table(dir: &Path, plan: &PlanRecord) -> Result<(Table, Vec<(usize, String)>), Failure> {
    let mut done: Vec<(usize, Summary)> = Vec::new();
    let mut missing = Vec::new();
    for (i, row) in plan.rows.iter().enumerate() {
        // complete as a sweep judges it (the row's values in its row.json)
        if super::is_complete(dir, &plan.columns, row) {
            let run = super::row_dir(dir, row);
            let s = record::summary::read_json(&run)
                .with_context(|| format!("run {} ({}) is marked complete", row.index, row.name))?;
            done.push((i, s));
        } else {
            missing.push((row.index, row.name.clone()));
        }
    }
    let n = done.len();
    let mut columns = vec![Column {
        name: "index".into(),
        data: Data::Int(done.iter().map(|(i, _)| Some(plan.rows[*i].index as i64)).collect()),
        axis: false,
    }];
    columns.push(Column {
        name: "name".into(),
        data: Data::Text(done.iter().map(|(i, _)| Some(plan.rows[*i].name.clone())).collect()),
        axis: false,
    });
    for (c, col) in plan.columns.iter().enumerate() {
        let cells: Vec<Option<&Value>> = done.iter().map(|(i, _)| plan.rows[*i].values[c].as_ref()).collect();
        columns.push(Column { name: col.key.clone(), data: axis_data(&cells), axis: true });
    }
    for (name, f) in METRICS {
        let data = Data::Float(done.iter().map(|(_, s)| f(s)).collect());
        columns.push(Column { name: name.to_string(), data, axis: false });
    }
    for (name, f) in COUNTS {
        let data = Data::Int(done.iter().map(|(_, s)| Some(f(s) as i64)).collect());
        columns.push(Column { name: name.to_string(), data, axis: false });
    }
    Ok((Table { columns, rows: n }, missing))
}

/// An axis's cells as one type: text, whole numbers, numbers or booleans
/// (text where they mix).
fn axis_data(cells: &[Option<&Value>]) -> Data {
    let all = |f: fn(&Value) -> bool| cells.iter().flatten().all(|v| f(v));
    if all(|v| matches!(v, Value::Int(_))) {
        Data::Int(cells.iter().map(|v| v.and_then(|v| if let Value::Int(i) = v { Some(*i) } else { None })).collect())
    } else if all(|v| v.number().is_some()) {
        Data::Float(cells.iter().map(|v| v.and_then(Value::number)).collect())
    } else if all(|v| matches!(v, Value::Bool(_))) {
        Data::Bool(cells.iter().map(|v| v.and_then(|v| if let Value::Bool(b) = v { Some(*b) } else { None })).collect())
    } else {
        Data::Text(cells.iter().map(|v| v.map(|v| v.to_string())).collect())
    }
}

/// The table as CSV: a header of column names, empty cells for none,
/// numbers in their shortest exact form.
pub fn to_csv(t: &Table) -> String {
    let quote = |s: String| {
        if s.contains([',', '"', '\n', '\r']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s }
    };
    let mut out = t.columns.iter().map(|c| quote(c.name.clone())).collect::<Vec<_>>().join(",");
    out.push('\n');
    for i in 0..t.rows {
        out += &t.columns.iter().map(|c| quote(c.data.text(i))).collect::<Vec<_>>().join(",");
        out.push('\n');
    }
    out
}

/// Writes the table as Parquet: one row group, a column per column
/// (optional: empty cells are nulls), strings as UTF-8.
pub fn write_parquet(t: &Table, path: &Path) -> anyhow::Result<()> {
    let fields = t
        .columns
        .iter()
        .map(|c| {
            let (physical, logical) = match c.data {
                Data::Text(_) => (Physical::BYTE_ARRAY, Some(LogicalType::String)),
                Data::Float(_) => (Physical::DOUBLE, None),
                Data::Int(_) => (Physical::INT64, None),
                Data::Bool(_) => (Physical::BOOLEAN, None),
            };
            Type::primitive_type_builder(&c.name, physical)
                .with_repetition(Repetition::OPTIONAL)
                .with_logical_type(logical)
                .build()
                .map(Arc::new)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let schema = Arc::new(Type::group_type_builder("sweep").with_fields(fields).build()?);
    let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut w = SerializedFileWriter::new(file, schema, Arc::new(WriterProperties::builder().build()))?;
    let mut group = w.next_row_group()?;
    let mut columns = t.columns.iter();
    while let Some(mut out) = group.next_column()? {
        let c = columns.next().context("more Parquet columns than the table's")?;
        fn split<T: Clone>(v: &[Option<T>]) -> (Vec<T>, Vec<i16>) {
            (v.iter().flatten().cloned().collect(), v.iter().map(|x| i16::from(x.is_some())).collect())
        }
        match &c.data {
            Data::Text(v) => {
                let (values, defs) = split(v);
                let values: Vec<ByteArray> = values.into_iter().map(|s| ByteArray::from(s.into_bytes())).collect();
                out.typed::<ByteArrayType>().write_batch(&values, Some(&defs), None)?;
            }
            Data::Float(v) => {
                let (values, defs) = split(v);
                out.typed::<DoubleType>().write_batch(&values, Some(&defs), None)?;
            }
            Data::Int(v) => {
                let (values, defs) = split(v);
                out.typed::<Int64Type>().write_batch(&values, Some(&defs), None)?;
            }
            Data::Bool(v) => {
                let (values, defs) = split(v);
                out.typed::<BoolType>().write_batch(&values, Some(&defs), None)?;
            }
        }
        out.close()?;
    }
    group.close()?;
    w.close()?;
    Ok(())
}
