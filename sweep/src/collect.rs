//! `launch sweep collect DIR`: every complete run of a sweep tabulated
//! ([`crate::table`]) into `sweep.csv` and `sweep.parquet`, the figures of
//! the headline metrics ([`crate::figures`]) and `sweep.html`.

use std::path::{Path, PathBuf};

use anyhow::Context;
use rig::Failure;

use crate::figures::{page, render};
use crate::row::{PlanRecord, write_atomic};
use crate::table::{Table, table, to_csv, write_parquet};

/// What collect found.
#[derive(Debug)]
pub struct Collected {
    pub plan: PlanRecord,
    pub table: Table,
    /// Rows with no complete run: (index, name).
    pub missing: Vec<(usize, String)>,
    pub csv: PathBuf,
    pub parquet: PathBuf,
    pub html: PathBuf,
    pub figures: Vec<PathBuf>,
}

/// Collects a sweep's output directory: the table, its files, its figures
/// and its page.
pub fn collect(dir: &Path) -> Result<Collected, Failure> {
    let plan = PlanRecord::read(dir)?;
    let (table, missing) = table(dir, &plan)?;
    let csv = dir.join("sweep.csv");
    write_atomic(&csv, &to_csv(&table))?;
    let parquet = dir.join("sweep.parquet");
    let tmp = dir.join("sweep.parquet.tmp");
    write_parquet(&table, &tmp)?;
    std::fs::rename(&tmp, &parquet).with_context(|| format!("writing {}", parquet.display()))?;
    let figures = render(dir, &plan, &table)?;
    let html = dir.join("sweep.html");
    write_atomic(&html, &page(&plan, &table, &missing, &figures, dir))?;
    Ok(Collected { plan, table, missing, csv, parquet, html, figures })
}
