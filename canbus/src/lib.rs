//! The network as a CAN bus, for the tools that look at one (CANalyzer,
//! CANoe, PCAN-View, SavvyCAN, cantools, python-can): every frame of a tick
//! as CAN (FD) messages of fixed identifiers and scaled signals
//! ([`layout`], [`signals`]), the DBC that describes them ([`dbc`]), bus
//! logs of every tick (Vector ASC: [`asc`]; ASAM MDF 4.1 bus logging:
//! [`mdf_log`]) and the socketcand protocol's pure part ([`socketcand`]).
//! No transport: the plant's recorder writes the logs, the launcher serves
//! socketcand.

pub mod asc;
pub mod dbc;
pub mod layout;
pub mod mdf_log;
pub mod signals;
pub mod socketcand;

use std::path::{Path, PathBuf};
use std::time::SystemTime;

use bus::{BusFrames, TICK_S};

pub use layout::{Bus, Layout, Message};
pub use mdf_log::CanFrame;

/// The spacing of a tick's messages in a log: message `j` of tick `k` is stamped `k ms + j * 10 us` (in identifier
/// order), as they would follow each other on a bus.
pub const MESSAGE_SPACING_S: f64 = 10e-6;

/// Encodes every tick's frames as the layout's messages.
#[derive(Debug, Clone)]
pub struct Codec {
    pub layout: Layout,
    values: Vec<[f64; bus::MAX_FIELDS]>,
    data: Vec<u8>,
    /// Values sent as their range's end because they were outside it (or not finite).
    pub saturated: u64,
}

impl Codec {
    pub fn new(bus: Bus) -> Codec {
        Codec { layout: Layout::new(bus), values: vec![[0.0; bus::MAX_FIELDS]; 6], data: vec![0; 64], saturated: 0 }
    }

    /// Calls `visit(message, payload, time_s)` for every message of `row` (every frame of one tick), in
    /// identifier order.
    pub fn each(&mut self, row: &BusFrames, mut visit: impl FnMut(&Message, &[u8], f64)) {
        let inputs = row.inputs(&row.sensors);
        for (f, values) in self.values.iter_mut().enumerate() {
            inputs.write_frame_values(f, values);
        }
        let t0 = row.sensors.tick as f64 * TICK_S;
        for (j, m) in self.layout.messages.iter().enumerate() {
            let data = &mut self.data[..m.len];
            self.saturated += m.encode(&self.values[m.frame], data) as u64;
            visit(m, data, t0 + j as f64 * MESSAGE_SPACING_S);
        }
    }
}

/// A bus log's format, from its file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogFormat {
    Asc,
    Mf4,
}

/// What a bus log request is wrong in.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error(
        "{0}: a bus log is Vector ASC (.asc) or MDF 4 bus logging (.mf4); for BLF, write the .asc and convert it: python -m can.logconvert FILE.asc FILE.blf"
    )]
    Format(PathBuf),
    #[error("{path}: {err}")]
    Io { path: PathBuf, err: std::io::Error },
}

impl LogFormat {
    pub fn of(path: &Path) -> Result<LogFormat, LogError> {
        match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref() {
            Some("asc") => Ok(LogFormat::Asc),
            Some("mf4") | Some("mdf") => Ok(LogFormat::Mf4),
            _ => Err(LogError::Format(path.to_path_buf())),
        }
    }
}

#[derive(Debug)]
enum Sink {
    Asc(asc::AscLog),
    Mf4(mdf_log::MdfBusLog),
}

/// Bus logs of every tick: each row's messages into every file.
#[derive(Debug)]
pub struct BusLogs {
    codec: Codec,
    sinks: Vec<(PathBuf, Sink)>,
    ticks: u64,
}

/// What the logs hold, once written.
#[derive(Debug, Clone, PartialEq)]
pub struct LogsWritten {
    pub files: Vec<PathBuf>,
    pub ticks: u64,
    pub frames_per_file: u64,
    pub saturated: u64,
}

impl BusLogs {
    /// Creates every file (each by its extension); `comment` says what run they log.
    pub fn create(paths: &[PathBuf], bus: Bus, comment: &str) -> Result<BusLogs, LogError> {
        let started = SystemTime::now();
        let mut sinks = Vec::new();
        for p in paths {
            let io = |err| LogError::Io { path: p.clone(), err };
            let format = LogFormat::of(p)?;
            if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(io)?;
            }
            let sink = match format {
                LogFormat::Asc => Sink::Asc(asc::AscLog::create(p, started, comment).map_err(io)?),
                LogFormat::Mf4 => Sink::Mf4(mdf_log::MdfBusLog::create(p, bus.max_payload(), comment).map_err(io)?),
            };
            sinks.push((p.clone(), sink));
        }
        Ok(BusLogs { codec: Codec::new(bus), sinks, ticks: 0 })
    }

    /// Every message of one tick's frames.
    pub fn write(&mut self, row: &BusFrames) -> Result<(), LogError> {
        let fd = self.codec.layout.bus == Bus::Fd;
        let mut failed = None;
        let sinks = &mut self.sinks;
        self.codec.each(row, |m, data, time_s| {
            let frame = CanFrame { time_s, id: m.id, data, fd };
            for (i, (_, s)) in sinks.iter_mut().enumerate() {
                let r = match s {
                    Sink::Asc(a) => a.append(&frame, &m.name),
                    Sink::Mf4(w) => w.append(&frame),
                };
                if let Err(e) = r {
                    failed.get_or_insert((i, e));
                }
            }
        });
        if let Some((i, err)) = failed {
            return Err(LogError::Io { path: self.sinks[i].0.clone(), err });
        }
        self.ticks += 1;
        Ok(())
    }

    /// Finishes every file.
    pub fn finish(self) -> Result<LogsWritten, LogError> {
        let mut frames = 0;
        let mut files = Vec::new();
        for (p, s) in self.sinks {
            let io = |err| LogError::Io { path: p.clone(), err };
            frames = match s {
                Sink::Asc(a) => a.finish().map_err(io)?,
                Sink::Mf4(w) => w.finish().map_err(io)?,
            };
            files.push(p);
        }
        Ok(LogsWritten { files, ticks: self.ticks, frames_per_file: frames, saturated: self.codec.saturated })
    }
}

/// About how many bytes a log of `ticks` ticks takes in `format` (what a run checks against its record limit).
pub fn log_bytes(ticks: u64, bus: Bus, format: LogFormat) -> f64 {
    let layout = Layout::new(bus);
    let per_tick: usize = layout
        .messages
        .iter()
        .map(|m| match (format, bus) {
            (LogFormat::Asc, Bus::Classic) => 42 + 3 * m.len,
            (LogFormat::Asc, Bus::Fd) => 80 + 3 * m.len,
            (LogFormat::Mf4, _) => 20 + bus.max_payload(),
        })
        .sum();
    ticks as f64 * per_tick as f64
}
