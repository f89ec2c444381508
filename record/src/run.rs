//! A run's recording, set up the same way wherever the run steps: in the
//! plant's process (a network) or in one process (`--in-process`). It
//! writes `record.mf4` (and `signals.csv`) on the raster, with the run's
//! context in the header, and builds the summary from every tick.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, Result};
use bus::{BusFrames, Sensors};
use driver::Cycle;
use input::calibration::CalEntry;

use crate::context::RunContext;
use crate::mdf::FileInfo;
use crate::{RecordOptions, Recorder, SummaryBuilder};

/// What a run records and where.
#[derive(Debug, Clone)]
pub struct RecordSetup {
    pub dir: PathBuf,
    pub vehicle_path: PathBuf,
    pub vehicle_name: String,
    /// `udds` or the cycle CSV's path.
    pub cycle_source: String,
    pub initial_soc_frac: f64,
    pub raster_ms: u64,
    pub ticks: u64,
    /// Every unit's parameters, by unit name.
    pub params: BTreeMap<String, toml::Table>,
    pub mdf: bool,
    pub csv: bool,
    /// The network file, for display.
    pub network: String,
    /// How the units ran: "in one process", "lockstep (spin 100 us then block)".
    pub how: String,
    /// The calibratable parameters (`unit.param`) and their values at tick 0.
    pub characteristics: Vec<(String, f64)>,
    /// Bus logs of every tick (`.asc`, `.mf4`), and whether as CAN FD.
    pub can_logs: Vec<PathBuf>,
    pub can_fd: bool,
}

/// The recorder and the summary of a run.
#[derive(Debug)]
pub struct RunRecord {
    recorder: Recorder,
    summary: SummaryBuilder,
    dir: PathBuf,
    /// `calibration.toml`, once there is an event.
    calibration_file: Option<std::fs::File>,
    /// The bus logs, where the run asks for them: every tick, on a writer thread of their own (as the record's).
    can: Option<crate::Threaded>,
    /// `can_overrides.csv`, once a CAN client has set a frame's fields.
    overrides_file: Option<std::fs::File>,
}

/// The calibration entries (unit and parameter by name) of `events`, as a
/// record and `calibration.toml` keep them.
pub fn entries(table: &bus::calibration::CalTable, events: &[bus::CalEvent]) -> Vec<CalEntry> {
    events
        .iter()
        .map(|e| {
            let (unit, param) = table.names(e);
            CalEntry { tick: e.tick, unit: unit.into(), param, value: e.value }
        })
        .collect()
}

impl RunRecord {
    /// Opens the record files; `initial` is the plant's state before tick 0.
    pub fn start(s: &RecordSetup, cycle: Cycle, initial: &Sensors) -> Result<RunRecord> {
        let context = RunContext::gather(
            &s.vehicle_path,
            &s.cycle_source,
            s.initial_soc_frac,
            s.raster_ms,
            s.ticks,
            s.params.clone(),
        )?;
        let recorder = Recorder::create(&RecordOptions {
            dir: s.dir.clone(),
            raster_ms: s.raster_ms,
            mdf: s.mdf,
            csv: s.csv,
            info: FileInfo {
                comment: format!("vehicle {}, cycle {}, network {}, {}", s.vehicle_name, cycle.name, s.network, s.how),
                tool_version: env!("CARGO_PKG_VERSION").to_string(),
                properties: vec![context.property()?],
            },
            characteristics: s.characteristics.clone(),
        })?;
        let can = if s.can_logs.is_empty() {
            None
        } else {
            let bus = if s.can_fd { canbus::Bus::Fd } else { canbus::Bus::Classic };
            let comment = format!("vehicle {}, cycle {}, network {}", s.vehicle_name, cycle.name, s.network);
            let logs = canbus::BusLogs::create(&s.can_logs, bus, &comment)?;
            let what = s.can_logs.first().cloned().unwrap_or_default();
            Some(crate::Threaded::start(&what, Box::new(CanLogs(logs)))?)
        };
        let summary = SummaryBuilder::new(cycle, initial);
        Ok(RunRecord { recorder, summary, dir: s.dir.clone(), calibration_file: None, can, overrides_file: None })
    }

    /// Calibration events applied at their ticks: into the record, the
    /// summary, and `calibration.toml` (written as they come, so a killed
    /// run keeps them; `launch run --calibration` replays the file).
    pub fn calibrated(&mut self, events: &[CalEntry]) -> Result<()> {
        use std::io::Write;
        for e in events {
            self.recorder.calibrated(e.tick, &format!("{}.{}", e.unit, e.param), e.value);
            self.summary.calibrated(e.clone());
            if self.calibration_file.is_none() {
                let p = self.dir.join("calibration.toml");
                let mut f = std::fs::File::create(&p).with_context(|| format!("creating {}", p.display()))?;
                f.write_all(input::calibration::to_text(&[]).as_bytes())?;
                self.calibration_file = Some(f);
            }
            if let Some(f) = self.calibration_file.as_mut() {
                f.write_all(input::calibration::entry_text(e).as_bytes())
                    .and_then(|_| f.flush())
                    .context("writing calibration.toml")?;
            }
        }
        Ok(())
    }

    /// Fields of controller frame `frame` (of [`bus::FRAMES`]) a CAN client set in tick `tick`'s frames, from
    /// message `can_id`: a line a field in `can_overrides.csv` (tick, frame.field, value, the message), written
    /// as they come; the record holds the frames as they were applied.
    pub fn overridden(&mut self, tick: u64, frame: usize, can_id: u32, fields: &[(usize, f64)]) -> Result<()> {
        use std::io::Write;
        if self.overrides_file.is_none() {
            let p = self.dir.join("can_overrides.csv");
            let mut f = std::fs::File::create(&p).with_context(|| format!("creating {}", p.display()))?;
            f.write_all(b"tick,field,value,can_id\n")?;
            self.overrides_file = Some(f);
            tracing::info!(
                "tick {tick}: a CAN client set fields of the {} frame (can_overrides.csv)",
                bus::FRAMES[frame.min(5)].0
            );
        }
        let mut lines = String::new();
        let (name, fields_of) = bus::FRAMES[frame.min(5)];
        for (i, v) in fields {
            let field = fields_of.get(*i).map(|f| f.name).unwrap_or("?");
            lines.push_str(&format!("{tick},{name}.{field},{v:?},0x{can_id:03x}\n"));
        }
        if let Some(f) = self.overrides_file.as_mut() {
            f.write_all(lines.as_bytes()).and_then(|_| f.flush()).context("writing can_overrides.csv")?;
        }
        Ok(())
    }

    /// Tick `k`'s frames: into the summary, into the record on the raster, and into the bus logs every tick.
    #[inline]
    pub fn observe(&mut self, row: &BusFrames) -> Result<()> {
        self.summary.observe(row);
        if let Some(c) = self.can.as_mut() {
            c.push(row)?;
        }
        self.recorder.observe(row)
    }

    /// Completes the record files (whatever happened to the run, they hold
    /// every row observed) and hands over the summary to finish.
    pub fn close(self) -> (Result<()>, SummaryBuilder) {
        let can = self.can.map(|c| c.finish(None));
        let closed = self.recorder.finish().and(can.transpose().map(|_| ()));
        (closed, self.summary)
    }
}

/// The bus logs as a record's writer, so they are written on its thread, off the plant's loop.
struct CanLogs(canbus::BusLogs);

impl crate::RowWriter for CanLogs {
    fn write(&mut self, row: &BusFrames) -> Result<()> {
        Ok(self.0.write(row)?)
    }

    fn finish(self: Box<Self>, _events: Option<&crate::mdf::EventGroup>) -> Result<u64> {
        let w = self.0.finish()?;
        let names: Vec<String> = w.files.iter().map(|p| p.display().to_string()).collect();
        tracing::info!("bus log: {} ticks, {} CAN frames in each of {}", w.ticks, w.frames_per_file, names.join(", "));
        if w.saturated > 0 {
            tracing::warn!(
                "bus log: {} values were outside their signal's range and sent as its end (see launch dbc)",
                w.saturated
            );
        }
        Ok(w.ticks)
    }
}
