//! Recording a run: every signal of every frame, on the run's raster, to an
//! ASAM MDF 4 file (and optionally CSV), and the run's summary computed from
//! every tick. Used alike by the in-process run and by the plant process,
//! which holds the lockstep barrier and so sees every frame of every tick.

pub mod context;
pub mod csv;
pub mod mdf;
pub mod quantiles;
pub mod run;
pub mod summary;

use std::path::{Path, PathBuf};
use std::sync::mpsc::{SyncSender, sync_channel};
use std::thread::JoinHandle;

use anyhow::{Context, Result, anyhow};
use bus::{BusFrames, FieldInfo, FieldType, Frame, TICK_S};

pub use summary::{Summary, SummaryBuilder};

/// Something that writes record rows.
pub trait RowWriter: Send {
    fn write(&mut self, row: &BusFrames) -> Result<()>;
    /// Completes the file; returns the number of rows.
    fn finish(self: Box<Self>) -> Result<u64>;
}

/// The MDF channels of a record row: the time master, then every field of
/// every frame, named `frame.field`, with the unit its name ends in.
pub fn mdf_channels() -> Vec<mdf::Channel> {
    let mut offset = 0u32;
    csv::columns()
        .into_iter()
        .enumerate()
        .map(|(i, (name, unit, kind))| {
            let c = mdf::Channel { name, unit: unit.to_string(), kind, byte_offset: offset, master: i == 0 };
            offset += kind.size() as u32;
            c
        })
        .collect()
}

/// A frame from its bytes in a record; `None` if there are too few.
fn frame_from_bytes<F: Frame>(b: &[u8]) -> Option<F> {
    let mut v = [0.0; bus::MAX_FIELDS];
    for (x, field) in v.iter_mut().zip(F::FIELDS) {
        let at = b.get(field.offset..field.offset + field.ty.size())?;
        *x = match field.ty {
            FieldType::F64 => f64::from_le_bytes(at.try_into().ok()?),
            FieldType::U64 => u64::from_le_bytes(at.try_into().ok()?) as f64,
            FieldType::U32 => u32::from_le_bytes(at.try_into().ok()?) as f64,
        };
    }
    F::from_values(&v[..F::FIELDS.len()])
}

/// Calls `visit` with every frame of a row in record order (sensors,
/// driver, hvc, engine, mg1, mg2): its values and its fields.
pub fn each_frame(f: &BusFrames, mut visit: impl FnMut(&[f64], &'static [FieldInfo])) {
    fn one<F: Frame>(frame: &F, visit: &mut impl FnMut(&[f64], &'static [FieldInfo])) {
        let mut v = [0.0; bus::MAX_FIELDS];
        frame.write_values(&mut v);
        visit(&v[..F::FIELDS.len()], F::FIELDS);
    }
    one(&f.sensors, &mut visit);
    one(&f.driver, &mut visit);
    one(&f.hvc, &mut visit);
    one(&f.engine, &mut visit);
    one(&f.mg1, &mut visit);
    one(&f.mg2, &mut visit);
}

/// A record row's bytes: the time (f64 s), then every field of every frame,
/// little-endian in its type: the frames' `#[repr(C)]` layouts back to back.
pub fn row_bytes(f: &BusFrames, out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&(f.sensors.tick as f64 * TICK_S).to_le_bytes());
    each_frame(f, |values, fields| {
        for (x, field) in values.iter().zip(fields) {
            match field.ty {
                FieldType::F64 => out.extend_from_slice(&x.to_le_bytes()),
                FieldType::U64 => out.extend_from_slice(&(*x as u64).to_le_bytes()),
                FieldType::U32 => out.extend_from_slice(&(*x as u32).to_le_bytes()),
            }
        }
    });
}

/// A record row from its bytes.
pub fn row_from_bytes(b: &[u8]) -> Option<BusFrames> {
    let mut at = 8;
    let mut next = |size: usize| {
        let s = b.get(at..at + size);
        at += size;
        s
    };
    Some(BusFrames {
        sensors: frame_from_bytes(next(bus::Sensors::SIZE)?)?,
        driver: frame_from_bytes(next(bus::DriverCmd::SIZE)?)?,
        hvc: frame_from_bytes(next(bus::HvcCmd::SIZE)?)?,
        engine: frame_from_bytes(next(bus::EngineCmd::SIZE)?)?,
        mg1: frame_from_bytes(next(bus::Mg1Cmd::SIZE)?)?,
        mg2: frame_from_bytes(next(bus::Mg2Cmd::SIZE)?)?,
    })
}

/// Writes MDF rows.
#[derive(Debug)]
pub struct MdfRows {
    w: mdf::MdfWriter,
    buf: Vec<u8>,
}

impl MdfRows {
    pub fn create(path: &Path, info: &mdf::FileInfo) -> Result<MdfRows> {
        let w = mdf::MdfWriter::create(path, &mdf_channels(), info)
            .with_context(|| format!("creating {}", path.display()))?;
        Ok(MdfRows { buf: Vec::with_capacity(w.record_size()), w })
    }
}

impl RowWriter for MdfRows {
    fn write(&mut self, f: &BusFrames) -> Result<()> {
        row_bytes(f, &mut self.buf);
        self.w.append(&self.buf)?;
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<u64> {
        Ok(self.w.finish()?)
    }
}

const BATCH: usize = 1024;

/// A [`RowWriter`] on a thread of its own: rows go over in batches through a
/// bounded channel, so the simulation waits rather than drop one.
pub struct Threaded {
    what: PathBuf,
    batch: Vec<BusFrames>,
    tx: Option<SyncSender<Vec<BusFrames>>>,
    worker: Option<JoinHandle<Result<u64>>>,
}

impl std::fmt::Debug for Threaded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Threaded").field("what", &self.what).field("pending", &self.batch.len()).finish()
    }
}

impl Threaded {
    pub fn start(what: &Path, mut w: Box<dyn RowWriter>) -> Result<Threaded> {
        let (tx, rx) = sync_channel::<Vec<BusFrames>>(16);
        let worker = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || -> Result<u64> {
                for batch in rx {
                    for f in &batch {
                        w.write(f)?;
                    }
                }
                w.finish()
            })
            .with_context(|| format!("starting the recorder for {}", what.display()))?;
        Ok(Threaded { what: what.to_path_buf(), batch: Vec::with_capacity(BATCH), tx: Some(tx), worker: Some(worker) })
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
                Ok(r) => r.with_context(|| format!("writing {}", self.what.display())),
                Err(_) => Err(anyhow!("the recorder for {} panicked", self.what.display())),
            },
            None => Err(anyhow!("the recorder for {} already stopped", self.what.display())),
        }
    }

    /// Writes what is left and waits until the file is complete.
    pub fn finish(mut self) -> Result<u64> {
        if !self.batch.is_empty() {
            self.send()?;
        }
        self.join()
    }
}

impl Drop for Threaded {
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

/// What and where to record.
#[derive(Debug, Clone)]
pub struct RecordOptions {
    pub dir: PathBuf,
    /// Record every Nth tick.
    pub raster_ms: u64,
    pub mdf: bool,
    pub csv: bool,
    pub info: mdf::FileInfo,
}

/// The record of a run: `record.mf4` and/or `signals.csv` on the raster.
#[derive(Debug)]
pub struct Recorder {
    raster: u64,
    sinks: Vec<Threaded>,
}

impl Recorder {
    pub fn create(o: &RecordOptions) -> Result<Recorder> {
        std::fs::create_dir_all(&o.dir).with_context(|| format!("creating {}", o.dir.display()))?;
        let mut sinks = Vec::new();
        if o.mdf {
            let p = o.dir.join("record.mf4");
            sinks.push(Threaded::start(&p, Box::new(MdfRows::create(&p, &o.info)?))?);
        }
        if o.csv {
            let p = o.dir.join("signals.csv");
            sinks.push(Threaded::start(&p, Box::new(csv::CsvWriter::create(&p)?))?);
        }
        Ok(Recorder { raster: o.raster_ms.max(1), sinks })
    }

    /// Tick `k`'s frames: recorded when `k` is on the raster.
    #[inline]
    pub fn observe(&mut self, row: &BusFrames) -> Result<()> {
        if row.sensors.tick.is_multiple_of(self.raster) {
            for s in &mut self.sinks {
                s.push(row)?;
            }
        }
        Ok(())
    }

    /// Completes every file.
    pub fn finish(self) -> Result<()> {
        for s in self.sinks {
            s.finish()?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_row_round_trips_through_its_bytes() {
        let mut f = BusFrames::default();
        f.sensors.tick = 5;
        f.sensors.battery_soc_frac = 0.6;
        f.hvc.hvc_state_enum = 3;
        f.mg2.q_current_ref_a = -12.5;
        let mut b = Vec::new();
        row_bytes(&f, &mut b);
        assert_eq!(b.len(), mdf_channels().iter().map(|c| c.kind.size()).sum::<usize>());
        assert_eq!(row_from_bytes(&b), Some(f));
        assert_eq!(row_from_bytes(&b[..b.len() - 1]), None);
    }

    #[test]
    fn channels_are_named_with_units_and_tile_the_record() {
        let ch = mdf_channels();
        assert!(ch[0].master && ch[0].name == "time_s" && ch[0].unit == "s");
        let mut end = 0;
        for c in &ch {
            assert_eq!(c.byte_offset as usize, end, "{}", c.name);
            end += c.kind.size();
            if !c.master {
                let field = c.name.rsplit('.').next().unwrap_or("");
                assert_eq!(Some(c.unit.as_str()), bus::unit_of(field), "{}", c.name);
            }
        }
    }
}
