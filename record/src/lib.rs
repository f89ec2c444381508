//! Recording a run: every signal of every frame, on the run's raster, to an
//! ASAM MDF 4 file (and optionally CSV), and the run's summary computed from
//! every tick. Used alike by the in-process run and by the plant process,
//! which holds the lockstep barrier and so sees every frame of every tick.

pub mod context;
pub mod csv;
pub mod mdf;
pub mod run;
pub mod summary;

use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use anyhow::{Context, Result, anyhow};
use bus::{BusFrames, FieldInfo, FieldType, Frame, TICK_S};

pub use summary::{Summary, SummaryBuilder};

/// Something that writes record rows.
pub trait RowWriter: Send {
    fn write(&mut self, row: &BusFrames) -> Result<()>;
    /// Completes the file (with the run's calibration events, where the
    /// format holds them); returns the number of rows.
    fn finish(self: Box<Self>, events: Option<&mdf::EventGroup>) -> Result<u64>;
    /// After a write failed (a full disk): makes what the file holds whole
    /// readable without one more byte, and says what that is.
    fn salvage(self: Box<Self>) -> String {
        String::from("what was written before it is in the file")
    }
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
    out.resize(8 + BusFrames::LE_SIZE, 0);
    f.write_le(&mut out[8..]);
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

    fn finish(self: Box<Self>, events: Option<&mdf::EventGroup>) -> Result<u64> {
        Ok(self.w.finish_with(events)?)
    }

    fn salvage(self: Box<Self>) -> String {
        match self.w.salvage() {
            Ok((rows, last)) => {
                let tick = last.as_deref().and_then(row_from_bytes).map(|r| r.sensors.tick);
                match tick {
                    Some(t) => format!("the record holds its first {rows} rows, to tick {t}, readable (unfinished)"),
                    None => format!("the record holds {rows} rows"),
                }
            }
            Err(e) => format!("the record could not be closed ({e}); readers see the rows up to its last flush"),
        }
    }
}

const BATCH: usize = 1024;

/// A [`RowWriter`] on a thread of its own: rows go over in batches through a
/// bounded channel, so the simulation waits rather than drop one.
pub struct Threaded {
    what: PathBuf,
    batch: Vec<BusFrames>,
    tx: Option<SyncSender<ToWriter>>,
    /// Batches the writer is done with, to fill again (a long run
    /// allocates its batches once).
    spare: Receiver<Vec<BusFrames>>,
    worker: Option<JoinHandle<Result<u64>>>,
}

impl std::fmt::Debug for Threaded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Threaded").field("what", &self.what).field("pending", &self.batch.len()).finish()
    }
}

/// What the recorder's thread is handed.
enum ToWriter {
    Rows(Vec<BusFrames>),
    /// The run's calibration events, for the file's end.
    Events(mdf::EventGroup),
}

impl Threaded {
    pub fn start(what: &Path, mut w: Box<dyn RowWriter>) -> Result<Threaded> {
        let (tx, rx) = sync_channel::<ToWriter>(16);
        let (spare_tx, spare) = sync_channel::<Vec<BusFrames>>(4);
        let worker = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || -> Result<u64> {
                let mut events = None;
                for m in rx {
                    match m {
                        ToWriter::Rows(mut batch) => {
                            for f in &batch {
                                if let Err(e) = w.write(f) {
                                    let tick = f.sensors.tick;
                                    return Err(e.context(format!("at tick {tick}; {}", w.salvage())));
                                }
                            }
                            batch.clear();
                            let _ = spare_tx.try_send(batch);
                        }
                        ToWriter::Events(g) => events = Some(g),
                    }
                }
                w.finish(events.as_ref())
            })
            .with_context(|| format!("starting the recorder for {}", what.display()))?;
        Ok(Threaded {
            what: what.to_path_buf(),
            batch: Vec::with_capacity(BATCH),
            tx: Some(tx),
            spare,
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
        let next = self.spare.try_recv().unwrap_or_else(|_| Vec::with_capacity(BATCH));
        let batch = std::mem::replace(&mut self.batch, next);
        if let Some(tx) = &self.tx
            && tx.send(ToWriter::Rows(batch)).is_err()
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

    /// Writes what is left (and the events) and waits until the file is complete.
    pub fn finish(mut self, events: Option<&mdf::EventGroup>) -> Result<u64> {
        if !self.batch.is_empty() {
            self.send()?;
        }
        if let (Some(g), Some(tx)) = (events, &self.tx)
            && tx.send(ToWriter::Events(g.clone())).is_err()
        {
            return self.join();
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
    /// The run's calibratable parameters (`unit.param`) and their values at tick 0.
    pub characteristics: Vec<(String, f64)>,
}

/// The calibration events of a run, as the record keeps them: after each,
/// the time, the tick, which characteristic it set (`changed_enum`, its
/// column among the `cal.` channels) and every characteristic's value.
#[derive(Debug, Default)]
struct CalRecord {
    names: Vec<String>,
    values: Vec<f64>,
    records: Vec<Vec<u8>>,
}

impl CalRecord {
    fn new(characteristics: &[(String, f64)]) -> CalRecord {
        let (names, values) = characteristics.iter().cloned().unzip();
        CalRecord { names, values, records: Vec::new() }
    }

    fn event(&mut self, tick: u64, name: &str, value: f64) {
        match self.names.iter().position(|n| n == name) {
            Some(i) => self.values[i] = value,
            None => {
                self.names.push(name.to_string());
                self.values.push(value);
                // earlier records lack the column: give them this value's NaN
                let n = self.names.len();
                for r in &mut self.records {
                    r.extend_from_slice(&f64::NAN.to_le_bytes());
                    debug_assert_eq!(r.len(), CAL_HEAD + 8 * n);
                }
            }
        }
        let changed = self.names.iter().position(|n| n == name).unwrap_or(0) as u64;
        let mut r = Vec::with_capacity(CAL_HEAD + 8 * self.values.len());
        r.extend_from_slice(&(tick as f64 * TICK_S).to_le_bytes());
        r.extend_from_slice(&tick.to_le_bytes());
        r.extend_from_slice(&changed.to_le_bytes());
        self.values.iter().for_each(|v| r.extend_from_slice(&v.to_le_bytes()));
        self.records.push(r);
    }

    /// The MDF group (`calibration`: `time_s`, `tick`, then `cal.unit.param`), if there were events.
    fn group(&self) -> Option<mdf::EventGroup> {
        if self.records.is_empty() {
            return None;
        }
        let ch = |name: String, unit: &str, kind, at: u32, master| mdf::Channel {
            name,
            unit: unit.to_string(),
            kind,
            byte_offset: at,
            master,
        };
        let mut channels = vec![
            ch("time_s".into(), "s", FieldType::F64, 0, true),
            ch("tick".into(), "1", FieldType::U64, 8, false),
            ch("changed_enum".into(), "1", FieldType::U64, 16, false),
        ];
        for (i, n) in self.names.iter().enumerate() {
            let unit = bus::unit_of(n.rsplit('.').next().unwrap_or(n)).unwrap_or("?");
            channels.push(ch(format!("cal.{n}"), unit, FieldType::F64, (CAL_HEAD + 8 * i) as u32, false));
        }
        Some(mdf::EventGroup { name: CAL_GROUP.into(), channels, records: self.records.clone() })
    }
}

/// The bytes before the values in a calibration record: time, tick, changed.
const CAL_HEAD: usize = 24;
/// The name of the record's calibration group.
pub const CAL_GROUP: &str = "calibration";

/// The calibration events a record holds: (tick, `unit.param`, value), in order.
pub fn calibration_events(f: &mdf::MdfFile) -> Vec<(u64, String, f64)> {
    let Some(g) = f.events.as_ref().filter(|g| g.name == CAL_GROUP) else {
        return Vec::new();
    };
    let names: Vec<&str> = g.channels.iter().filter_map(|c| c.name.strip_prefix("cal.")).collect();
    (0..g.records())
        .filter_map(|i| {
            let tick = g.value("tick", i)? as u64;
            let name = *names.get(g.value("changed_enum", i)? as usize)?;
            Some((tick, name.to_string(), g.value(&format!("cal.{name}"), i)?))
        })
        .collect()
}

/// The record of a run: `record.mf4` and/or `signals.csv` on the raster,
/// and the calibration events (a group of their own in `record.mf4`).
#[derive(Debug)]
pub struct Recorder {
    raster: u64,
    sinks: Vec<Threaded>,
    calibration: CalRecord,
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
        Ok(Recorder { raster: o.raster_ms.max(1), sinks, calibration: CalRecord::new(&o.characteristics) })
    }

    /// A calibration event applied at `tick`: `name` (`unit.param`) is `value`.
    pub fn calibrated(&mut self, tick: u64, name: &str, value: f64) {
        self.calibration.event(tick, name, value);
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
        let events = self.calibration.group();
        for s in self.sinks {
            s.finish(events.as_ref())?;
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
