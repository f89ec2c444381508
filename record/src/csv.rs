//! `signals.csv`: every signal of every frame, one column each, named
//! `frame.signal [unit]`, time first.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use anyhow::{Context, Result, anyhow};
use bus::{BusFrames, FieldType, Frame, TICK_S};

use crate::RowWriter;

/// Column names (`frame.field`), units and types of a record row, time first.
pub fn columns() -> Vec<(String, &'static str, FieldType)> {
    fn add<F: Frame>(out: &mut Vec<(String, &'static str, FieldType)>) {
        for f in F::FIELDS {
            out.push((format!("{}.{}", F::NAME, f.name), f.unit(), f.ty));
        }
    }
    let mut out = vec![("time_s".to_string(), "s", FieldType::F64)];
    add::<bus::Sensors>(&mut out);
    add::<bus::DriverCmd>(&mut out);
    add::<bus::HvcCmd>(&mut out);
    add::<bus::EngineCmd>(&mut out);
    add::<bus::Mg1Cmd>(&mut out);
    add::<bus::Mg2Cmd>(&mut out);
    out
}

/// Every value of a row, in [`columns`] order.
pub fn row_values(f: &BusFrames, out: &mut Vec<f64>) {
    out.clear();
    out.push(f.sensors.tick as f64 * TICK_S);
    crate::each_frame(f, |values, _| out.extend_from_slice(values));
}

/// Writes CSV rows.
pub struct CsvWriter {
    w: BufWriter<File>,
    kinds: Vec<FieldType>,
    values: Vec<f64>,
    line: Vec<u8>,
    fmt: ryu::Buffer,
    rows: u64,
}

impl std::fmt::Debug for CsvWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CsvWriter").field("rows", &self.rows).finish_non_exhaustive()
    }
}

impl CsvWriter {
    pub fn create(path: &Path) -> Result<CsvWriter> {
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut w = BufWriter::with_capacity(1 << 20, file);
        let cols = columns();
        let header: Vec<String> = cols.iter().map(|(n, u, _)| format!("{n} [{u}]")).collect();
        writeln!(w, "{}", header.join(","))?;
        Ok(CsvWriter {
            w,
            kinds: cols.iter().map(|c| c.2).collect(),
            values: Vec::with_capacity(cols.len()),
            line: Vec::with_capacity(cols.len() * 12),
            fmt: ryu::Buffer::new(),
            rows: 0,
        })
    }
}

impl RowWriter for CsvWriter {
    fn write(&mut self, f: &BusFrames) -> Result<()> {
        row_values(f, &mut self.values);
        self.line.clear();
        for (i, (v, k)) in self.values.iter().zip(&self.kinds).enumerate() {
            if i > 0 {
                self.line.push(b',');
            }
            match k {
                FieldType::F64 => self.line.extend_from_slice(self.fmt.format(*v).as_bytes()),
                FieldType::U64 | FieldType::U32 => {
                    let _ = write!(self.line, "{}", *v as u64);
                }
            }
        }
        self.line.push(b'\n');
        self.w.write_all(&self.line)?;
        self.rows += 1;
        Ok(())
    }

    fn finish(mut self: Box<Self>, _events: Option<&crate::mdf::EventGroup>) -> Result<u64> {
        self.w.flush()?;
        let rows = self.rows;
        self.w.into_inner().map_err(|e| anyhow!("{}", e.error()))?.sync_all()?;
        Ok(rows)
    }
}
