//! A row of a sweep: one run of the base network with the row's values,
//! into its own directory `runs/<index>-<values>/` (record, summary, run
//! context, and `row.json` last, which marks it complete); the plan in the
//! output directory (`sweep.json`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use rig::Failure;
use rig::spec::Output;

use crate::plan::{self, Plan, Row};

/// What `row.json` holds: the run's place in its sweep and its values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RowRecord {
    pub sweep: String,
    pub index: usize,
    pub name: String,
    pub in_process: bool,
    pub values: BTreeMap<String, Option<plan::Value>>,
}

/// What `sweep.json` (the plan, in the output directory) holds: what
/// `collect` tabulates, in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanRecord {
    pub sweep: String,
    pub description: Option<String>,
    pub network: String,
    pub columns: Vec<plan::Column>,
    pub rows: Vec<Row>,
}

impl PlanRecord {
    pub fn of(p: &Plan) -> PlanRecord {
        PlanRecord {
            sweep: p.path.display().to_string(),
            description: p.description.clone(),
            network: p.network.display().to_string(),
            columns: p.columns.clone(),
            rows: p.rows.clone(),
        }
    }

    pub fn read(dir: &Path) -> Result<PlanRecord, Failure> {
        let path = dir.join(PLAN_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            Failure::Input(format!(
                "{}: {} (is {} a sweep's output directory? `launch sweep FILE --out DIR` writes it)",
                path.display(),
                input::InputError::io(&path, &e).message,
                dir.display()
            ))
        })?;
        serde_json::from_str(&text).map_err(|e| Failure::Input(format!("{}: {e}", path.display())))
    }
}

/// The plan's file in a sweep's output directory.
pub const PLAN_FILE: &str = "sweep.json";
/// A run's mark of completion, written last.
pub const ROW_FILE: &str = "row.json";

/// `out/<stem>` (`out/sweep-<stem>` where the stem does not say sweep).
pub fn default_out(sweep: &Path) -> PathBuf {
    let stem = sweep.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "sweep".into());
    PathBuf::from("out").join(if stem.starts_with("sweep") { stem } else { format!("sweep-{stem}") })
}

/// A row's directory.
pub fn row_dir(out: &Path, row: &Row) -> PathBuf {
    out.join("runs").join(&row.name)
}

/// Whether a row's run is complete: its `row.json` has this row's values
/// (a sweep file changed since names another run) and its summary is there.
pub fn is_complete(out: &Path, columns: &[plan::Column], row: &Row) -> bool {
    let dir = row_dir(out, row);
    let Ok(text) = std::fs::read_to_string(dir.join(ROW_FILE)) else {
        return false;
    };
    let Ok(r) = serde_json::from_str::<RowRecord>(&text) else {
        return false;
    };
    r.index == row.index && r.values == plan::values_of(columns, row) && dir.join("summary.json").is_file()
}

/// Writes a file whole or not at all (a temporary, then renamed).
pub fn write_atomic(path: &Path, text: &str) -> anyhow::Result<()> {
    let tmp = path.with_extension(format!("tmp{}", std::process::id()));
    std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))
}

/// Writes the plan into the output directory (the same text from every
/// task of a job array).
pub fn write_plan(out: &Path, plan: &Plan) -> Result<(), Failure> {
    std::fs::create_dir_all(out).map_err(|e| Failure::Input(format!("cannot create {}: {e}", out.display())))?;
    let text = serde_json::to_string_pretty(&PlanRecord::of(plan)).context("encoding the plan")?;
    Ok(write_atomic(&out.join(PLAN_FILE), &text)?)
}

/// What became of a row.
#[derive(Debug)]
pub enum Outcome {
    /// Complete from an earlier call.
    Skipped,
    Ran(Box<record::Summary>),
}

/// Runs one row into its directory, unless it is complete.
pub fn run_row(plan: &Plan, row: &Row, out: &Path, stop: &Arc<AtomicBool>) -> Result<Outcome, Failure> {
    if is_complete(out, &plan.columns, row) {
        return Ok(Outcome::Skipped);
    }
    let dir = row_dir(out, row);
    if dir.exists() {
        std::fs::remove_dir_all(&dir).with_context(|| format!("removing the incomplete {}", dir.display()))?;
    }
    std::fs::create_dir_all(&dir).map_err(|e| Failure::Input(format!("cannot create {}: {e}", dir.display())))?;
    let spec = plan.spec_into(row, &dir)?;
    let o = Output { dir: dir.clone(), progress: false };
    let summary = if plan.is_optimum(row) {
        crate::optimum_row::solve_into(&spec, &dir)?
    } else if plan.in_process {
        rig::in_process::run_in_process(&spec, &o)?
    } else {
        rig::supervise::run_network(&spec, &o, stop)?
    };
    let r = RowRecord {
        sweep: plan.path.display().to_string(),
        index: row.index,
        name: row.name.clone(),
        in_process: plan.in_process,
        values: plan.values(row),
    };
    let text = serde_json::to_string_pretty(&r).context("encoding row.json")?;
    write_atomic(&dir.join(ROW_FILE), &text)?;
    Ok(Outcome::Ran(Box::new(summary)))
}
