//! Recording every signal of every frame: a CSV file written by a thread of
//! its own, so formatting runs beside the simulation. Rows arrive in batches
//! over a bounded channel (the simulation waits rather than drop a row).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{SyncSender, sync_channel};
use std::thread::JoinHandle;

use anyhow::{Context, Result, anyhow};
use bus::{BusFrames, FieldType, Frame, TICK_S};

const BATCH: usize = 2048;

/// Column names (`frame.field`) and units of a record row, time first.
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
    fn put<F: Frame>(frame: &F, out: &mut Vec<f64>) {
        let start = out.len();
        out.resize(start + F::FIELDS.len(), 0.0);
        frame.write_values(&mut out[start..]);
    }
    out.clear();
    out.push(f.sensors.tick as f64 * TICK_S);
    put(&f.sensors, out);
    put(&f.driver, out);
    put(&f.hvc, out);
    put(&f.engine, out);
    put(&f.mg1, out);
    put(&f.mg2, out);
}

/// Writes `signals.csv` on a thread of its own.
#[derive(Debug)]
pub struct CsvRecorder {
    path: PathBuf,
    batch: Vec<BusFrames>,
    tx: Option<SyncSender<Vec<BusFrames>>>,
    worker: Option<JoinHandle<Result<u64>>>,
}

impl CsvRecorder {
    pub fn create(path: &Path) -> Result<CsvRecorder> {
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let (tx, rx) = sync_channel::<Vec<BusFrames>>(16);
        let shown = path.to_path_buf();
        let worker = std::thread::Builder::new()
            .name("csv-recorder".into())
            .spawn(move || -> Result<u64> {
                let mut w = BufWriter::with_capacity(1 << 20, file);
                let cols = columns();
                let header: Vec<String> = cols.iter().map(|(n, u, _)| format!("{n} [{u}]")).collect();
                writeln!(w, "{}", header.join(","))?;
                let kinds: Vec<FieldType> = cols.iter().map(|c| c.2).collect();
                let mut values = Vec::with_capacity(cols.len());
                let mut line = Vec::with_capacity(cols.len() * 12);
                let mut fmt = ryu::Buffer::new();
                let mut rows = 0u64;
                for batch in rx {
                    for f in &batch {
                        row_values(f, &mut values);
                        line.clear();
                        for (i, (v, k)) in values.iter().zip(&kinds).enumerate() {
                            if i > 0 {
                                line.push(b',');
                            }
                            match k {
                                FieldType::F64 => line.extend_from_slice(fmt.format(*v).as_bytes()),
                                FieldType::U64 | FieldType::U32 => {
                                    let _ = write!(line, "{}", *v as u64);
                                }
                            }
                        }
                        line.push(b'\n');
                        w.write_all(&line)?;
                        rows += 1;
                    }
                }
                w.flush()?;
                w.into_inner().map_err(|e| anyhow!("{}", e.error()))?.sync_all()?;
                Ok(rows)
            })
            .with_context(|| format!("starting the recorder for {}", shown.display()))?;
        Ok(CsvRecorder {
            path: path.to_path_buf(),
            batch: Vec::with_capacity(BATCH),
            tx: Some(tx),
            worker: Some(worker),
        })
    }

    #[inline]
    pub fn push(&mut self, f: &BusFrames) -> Result<()> {
        self.batch.push(*f);
        if self.batch.len() >= BATCH {
            self.send()?;
        }
        Ok(())
    }

    fn send(&mut self) -> Result<()> {
        let batch = std::mem::replace(&mut self.batch, Vec::with_capacity(BATCH));
        if let Some(tx) = &self.tx
            && tx.send(batch).is_err()
        {
            // the writer stopped: its error says why
            return self.join().map(|_| ());
        }
        Ok(())
    }

    fn join(&mut self) -> Result<u64> {
        self.tx = None;
        match self.worker.take() {
            Some(h) => match h.join() {
                Ok(r) => r.with_context(|| format!("writing {}", self.path.display())),
                Err(_) => Err(anyhow!("the recorder for {} panicked", self.path.display())),
            },
            None => Err(anyhow!("the recorder for {} already stopped", self.path.display())),
        }
    }

    /// Writes what is left and waits for the file to be complete. Returns
    /// the number of rows written.
    pub fn finish(mut self) -> Result<u64> {
        if !self.batch.is_empty() {
            self.send()?;
        }
        self.join()
    }
}

impl Drop for CsvRecorder {
    fn drop(&mut self) {
        // on an early return, still write what was recorded
        if self.worker.is_some() {
            if !self.batch.is_empty() {
                let _ = self.send();
            }
            let _ = self.join();
        }
    }
}
