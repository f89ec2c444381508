//! The desk's state, shared by its source (the live run's rows and
//! snapshots, or a finished run's record) and its pages: the signals'
//! series, the run's state, the characteristics and the calibrations
//! applied, and what it served. A page's [`View`] turns it into a
//! [`Frame`] to send.

use std::collections::BTreeMap;
use std::sync::mpsc::{SyncSender, TrySendError};

use bus::calibration::{CalTable, Characteristic};
use bus::{BusFrames, FieldRef, MAX_FIELDS, field_by_name};
use serde::Serialize;

use crate::layout::{Instrument, Layout};
use crate::store::{Envelope, Series};

/// Live: the ticks of each signal kept (5 minutes at 1 kHz).
pub const LIVE_TICKS: usize = 300_000;
/// A plotter's most columns.
pub const MAX_COLUMNS: usize = 4096;

/// Where the desk's values come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// A running network: its rows as they come.
    Live,
    /// A finished run's record.
    Recorded,
}

/// A calibration the plant applied.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Applied {
    pub name: String,
    pub value: f64,
    pub tick: u64,
}

/// The run's state as the state instrument shows it.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RunState {
    pub network: String,
    pub tick: u64,
    pub ticks_total: u64,
    pub realtime: bool,
    pub wall_s: f64,
    /// Real time: each controller's misses so far, and the lost ones.
    pub misses: BTreeMap<String, u64>,
    pub lost: Vec<String>,
    pub hvc_state: String,
    pub engine_mode: String,
    /// The latest events, newest first (the monitor's), and how many so far.
    pub events: Vec<String>,
    pub events_count: u32,
    pub over: bool,
}

/// What the desk served (the summary's `web`).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Stats {
    pub sessions: u64,
    pub frames_sent: u64,
    pub frames_dropped: u64,
    pub rows_missed: u64,
    pub calibrations: u64,
    pub refused: u64,
    pub unauthorized: u64,
}

/// A signal the desk keeps: where it is in a row, and its values.
#[derive(Debug)]
struct Kept {
    field: FieldRef,
    series: Series,
}

/// The state the source fills and the pages read.
#[derive(Debug)]
pub struct Desk {
    pub mode: Mode,
    pub layout: Layout,
    pub table: CalTable,
    /// The characteristics, with their values now.
    pub characteristics: Vec<Characteristic>,
    pub run: RunState,
    pub applied: Vec<Applied>,
    pub stats: Stats,
    signals: BTreeMap<String, Kept>,
    /// Live: where a page's calibrations go (the source sends them to the plant).
    requests: Option<SyncSender<bus::CalEvent>>,
    /// The latest tick held, and the first.
    pub last_tick: Option<u64>,
    step_ticks: u64,
    capacity: usize,
    /// A recorded desk's record (a page's layout may ask for more of its signals).
    pub recorded: Option<crate::source::Recorded>,
}

impl Desk {
    /// A desk on `layout` with the run's characteristics; live, its
    /// calibrations go into `requests`.
    pub fn new(
        mode: Mode,
        layout: Layout,
        characteristics: Vec<Characteristic>,
        requests: Option<SyncSender<bus::CalEvent>>,
    ) -> Desk {
        let mut d = Desk {
            mode,
            table: CalTable::new(characteristics.clone()),
            characteristics,
            layout,
            run: RunState::default(),
            applied: Vec::new(),
            stats: Stats::default(),
            signals: BTreeMap::new(),
            requests,
            last_tick: None,
            step_ticks: 1,
            capacity: LIVE_TICKS,
            recorded: None,
        };
        d.keep(&d.layout.signals());
        d
    }

    /// Keeps `names` from now on (a layout loaded live adds its signals).
    pub fn keep(&mut self, names: &[String]) {
        for n in names {
            if let (false, Some(field)) = (self.signals.contains_key(n), field_by_name(n)) {
                let series = Series::new(self.step_ticks, self.capacity);
                self.signals.insert(n.clone(), Kept { field, series });
            }
        }
    }

    /// The signals not kept yet, of `names`.
    pub fn missing(&self, names: &[String]) -> Vec<String> {
        names.iter().filter(|n| !self.signals.contains_key(*n)).cloned().collect()
    }

    /// The signals kept.
    pub fn kept(&self) -> Vec<String> {
        self.signals.keys().cloned().collect()
    }

    /// Keeps the signals of a page's layout: live from now on; recorded, from the record.
    pub fn keep_layout(&mut self, layout: &Layout) {
        let missing = self.missing(&layout.signals());
        match self.recorded.take() {
            Some(rec) => {
                rec.fill(self, &missing);
                self.recorded = Some(rec);
            }
            None => self.keep(&missing),
        }
    }

    /// A recorded signal's values (the record's raster), replacing any.
    pub fn put_series(&mut self, name: &str, series: Series) {
        if let Some(field) = field_by_name(name) {
            self.signals.insert(name.to_string(), Kept { field, series });
        }
    }

    /// The record's raster and length (a recorded desk).
    pub fn set_recorded(&mut self, step_ticks: u64, capacity: usize) {
        (self.mode, self.step_ticks, self.capacity) = (Mode::Recorded, step_ticks.max(1), capacity.max(1));
        self.requests = None;
    }

    /// Ticks' frames, in tick order (live).
    pub fn push_rows(&mut self, rows: &[BusFrames]) {
        let mut used = [false; 6];
        for k in self.signals.values() {
            used[k.field.frame] = true;
        }
        // each frame's values once a row, into a buffer written before it is read
        let mut values = [[0.0f64; MAX_FIELDS]; 6];
        for row in rows {
            let tick = row.sensors.tick;
            let inputs = row.inputs(&row.sensors);
            for (f, v) in values.iter_mut().enumerate().filter(|(f, _)| used[*f]) {
                inputs.write_frame_values(f, v);
            }
            for k in self.signals.values_mut() {
                k.series.push(tick, values[k.field.frame][k.field.field]);
            }
            self.last_tick = Some(self.last_tick.map_or(tick, |t| t.max(tick)));
        }
    }

    /// A calibration the plant applied (live: from its rows).
    pub fn applied(&mut self, e: &bus::CalEvent) {
        let (unit, param) = self.table.names(e);
        let name = format!("{unit}.{param}");
        if let Some(c) = self.characteristics.iter_mut().find(|c| c.full_name() == name) {
            c.value = e.value;
        }
        self.applied.push(Applied { name, value: e.value, tick: e.tick });
    }

    /// A page asks to set `name` to `value`: the event goes to the plant
    /// (applied at the next tick boundary), or the reason it is refused.
    pub fn calibrate(&mut self, name: &str, value: f64) -> Result<(), String> {
        let refused = |d: &mut Desk, why: String| {
            d.stats.refused += 1;
            Err(why)
        };
        let Some(tx) = self.requests.clone() else {
            return refused(self, "the run is over: a finished run's record cannot be calibrated".into());
        };
        if self.run.over {
            return refused(self, "the run is over".into());
        }
        let (unit, param) = name.split_once('.').unwrap_or((name, ""));
        let e = match self.table.event(unit, param, value, 0) {
            Ok(e) => e,
            Err(why) => return refused(self, why.to_string()),
        };
        match tx.try_send(e) {
            Ok(()) => {
                self.stats.calibrations += 1;
                Ok(())
            }
            Err(TrySendError::Full(_)) => refused(self, "too many calibrations waiting: try again".into()),
            Err(TrySendError::Disconnected(_)) => refused(self, "the run is over".into()),
        }
    }

    /// The frame a page with `view` is sent now.
    pub fn frame(&self, view: &View) -> Frame {
        let latest = self.last_tick.unwrap_or(0);
        let first = self.signals.values().filter(|k| !k.series.is_empty()).map(|k| k.series.first_tick()).min();
        let end = if view.live { latest } else { view.end_tick.min(latest) };
        let mut plots = Vec::new();
        let mut displays = Vec::new();
        for (i, inst) in view.layout.instruments.iter().enumerate() {
            match inst {
                Instrument::Plotter { signals, window_s, .. } => {
                    let span = ((window_s * 1000.0 / view.zoom).round() as u64).max(2);
                    let t1 = end + 1;
                    let t0 = t1.saturating_sub(span);
                    let columns = view.widths.get(&i).copied().unwrap_or(600).clamp(1, MAX_COLUMNS);
                    let columns = columns.min((t1 - t0) as usize);
                    let series = signals
                        .iter()
                        .map(|s| match self.signals.get(&s.name) {
                            Some(k) => k.series.envelope(t0, t1, columns),
                            None => Envelope { min: vec![f64::NAN; columns], max: vec![f64::NAN; columns] },
                        })
                        .collect();
                    plots.push(Plot { index: i, t0, t1, columns, series_count: signals.len(), series });
                }
                Instrument::Display { signal, .. } => {
                    let k = self.signals.get(&signal.name);
                    let value = k.and_then(|k| k.series.at(end));
                    displays.push(DisplayValue { index: i, tick: end, value });
                }
                _ => {}
            }
        }
        let settings = self.characteristics.iter().map(|c| (c.full_name(), c.value)).collect();
        Frame {
            kind: "frame",
            mode: self.mode,
            tick: latest,
            range: [first.unwrap_or(0), latest],
            end_tick: end,
            live: view.live,
            plots,
            displays,
            state: self.run.clone(),
            settings,
            calibrations: self.applied.clone(),
            stats: self.stats.clone(),
        }
    }
}

/// How a page looks at the desk: its layout, following the latest tick or
/// paused at one, zoomed, and its plotters' widths in pixels.
#[derive(Debug, Clone)]
pub struct View {
    pub layout: Layout,
    pub live: bool,
    pub end_tick: u64,
    /// Windows shown shorter by this factor (1: each plotter's window).
    pub zoom: f64,
    /// Columns (pixels) of each plotter, by instrument index.
    pub widths: BTreeMap<usize, usize>,
}

impl View {
    pub fn new(layout: Layout) -> View {
        View { layout, live: true, end_tick: 0, zoom: 1.0, widths: BTreeMap::new() }
    }
}

/// A plotter's columns; its envelopes go in the frame's binary part.
#[derive(Debug, Serialize)]
pub struct Plot {
    pub index: usize,
    pub t0: u64,
    pub t1: u64,
    pub columns: usize,
    /// The signals it plots (their envelopes are in the binary part).
    pub series_count: usize,
    #[serde(skip)]
    pub series: Vec<Envelope>,
}

#[derive(Debug, Serialize)]
pub struct DisplayValue {
    pub index: usize,
    pub tick: u64,
    pub value: Option<f64>,
}

/// What a page is sent, 10 times a second: this as JSON, then (a binary
/// message) every plotter's envelopes, in plotter and signal order, each
/// its minima then its maxima, `columns` little-endian f64 each (NaN: a
/// column without a value). Binary, because formatting and parsing
/// 40,000 numbers ten times a second is what would cost the run.
#[derive(Debug, Serialize)]
pub struct Frame {
    #[serde(rename = "type")]
    pub kind: &'static str,
    pub mode: Mode,
    pub tick: u64,
    /// The ticks held (a page scrolls within them).
    pub range: [u64; 2],
    pub end_tick: u64,
    pub live: bool,
    pub plots: Vec<Plot>,
    pub displays: Vec<DisplayValue>,
    pub state: RunState,
    pub settings: BTreeMap<String, f64>,
    pub calibrations: Vec<Applied>,
    pub stats: Stats,
}

impl Frame {
    /// The envelopes, as the binary message after the frame.
    pub fn envelopes(&self) -> Vec<u8> {
        let n: usize = self.plots.iter().map(|p| p.columns * p.series.len() * 2).sum();
        let mut out = Vec::with_capacity(n * 8);
        for e in self.plots.iter().flat_map(|p| &p.series) {
            for v in e.min.iter().chain(&e.max) {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        out
    }
}
