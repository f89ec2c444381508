//! Where the desk's values come from. Live: a thread subscribed to the
//! run (the monitor's snapshots, shared with `launch monitor`, and the
//! plant's rows of every tick), which also hands the pages' calibrations
//! to the plant; it never waits for a page, and the plant never waits for
//! it. Recorded: a finished run's `record.mf4` (and its summary's events).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::Receiver;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use bus::CalEvent;
use record::mdf::{MdfFile, MdfReader};
use transport::Ipc;
use transport::monitor::{Snapshot, Watch, engine_mode_name, hvc_state_name};
use transport::port::{Endpoint, Inbox, Outbox};
use transport::run::RunFile;
use transport::service::{CALIBRATE_IN, ROWS};

use crate::Failure;
use crate::state::{Desk, Mode};
use crate::store::Series;

/// How often the live source looks for rows (they wait in their service:
/// 64 batches, 2048 ticks, 64 ms of the lockstep at its fastest here).
const POLL: Duration = Duration::from_millis(15);

/// Locks the desk (a page's thread that panicked holding it leaves it usable).
pub fn lock(d: &Mutex<Desk>) -> MutexGuard<'_, Desk> {
    d.lock().unwrap_or_else(|p| p.into_inner())
}

/// A running network's ports the desk reads and writes.
pub struct Live {
    watch: Watch,
    rows: Inbox<Ipc, transport::messages::Rows>,
    calibrate: Outbox<Ipc, CalEvent>,
    _endpoint: Endpoint<Ipc>,
    /// The next tick expected (a batch after a gap counts the gap).
    next_tick: Option<u64>,
    pub run: RunFile,
}

impl std::fmt::Debug for Live {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Live").field("network", &self.run.network).finish_non_exhaustive()
    }
}

impl Live {
    /// Subscribes to the run in `dir`, waiting up to `timeout` for it to start.
    pub fn attach(dir: &Path, timeout: Duration) -> Result<Live, Failure> {
        let watch = Watch::attach(dir, timeout).map_err(|e| Failure::Input(e.to_string()))?;
        let run = RunFile::load(&dir.join("run.toml")).map_err(|e| Failure::Input(e.to_string()))?;
        let name = format!("desk_{}", std::process::id());
        let endpoint = Endpoint::<Ipc>::open(&run.iceoryx_prefix, &run.iceoryx_root, &name)
            .map_err(|e| Failure::Runtime(format!("watching {}: {e}", dir.display())))?;
        let rows = endpoint.inbox_buffered(&ROWS).map_err(|e| Failure::Runtime(e.to_string()))?;
        let calibrate = endpoint.outbox(&CALIBRATE_IN).map_err(|e| Failure::Runtime(e.to_string()))?;
        Ok(Live { watch, rows, calibrate, _endpoint: endpoint, next_tick: None, run })
    }

    /// Takes what came: rows into the desk, the latest snapshot into its
    /// state, the pages' calibrations to the plant. `true` once the run's
    /// last rows are in.
    fn pump(&mut self, desk: &Mutex<Desk>, requests: &Receiver<CalEvent>) -> bool {
        let mut over = false;
        let mut batches = Vec::new();
        while let Ok(Some(b)) = self.rows.next() {
            batches.push(b);
        }
        let snapshot = self.watch.poll().copied();
        let mut d = lock(desk);
        for b in &batches {
            let rows = b.rows();
            if let (Some(next), Some(first)) = (self.next_tick, rows.first())
                && first.sensors.tick > next
            {
                d.stats.rows_missed += first.sensors.tick - next;
            }
            d.push_rows(rows);
            for e in b.calibrations() {
                d.applied(e);
            }
            if let Some(last) = rows.last() {
                self.next_tick = Some(last.sensors.tick + 1);
            }
            over |= b.final_flag != 0;
        }
        if let Some(s) = snapshot {
            state_of(&mut d, &s, &self.run.network);
        }
        d.run.over |= over;
        drop(d);
        while let Ok(e) = requests.try_recv() {
            if self.calibrate.send(e).is_err() {
                tracing::warn!("the desk: a calibration could not be sent to the plant");
            }
        }
        over
    }

    /// Feeds `desk` until the run ends or `stop` is set.
    pub fn run(mut self, desk: &Mutex<Desk>, requests: Receiver<CalEvent>, stop: &AtomicBool) {
        let mut over_at: Option<Instant> = None;
        while !stop.load(Ordering::Relaxed) {
            if self.pump(desk, &requests) {
                over_at.get_or_insert_with(Instant::now);
            }
            // the last snapshot comes after the last rows
            if over_at.is_some_and(|t| t.elapsed() > Duration::from_millis(200)) || self.watch.over() {
                let _ = self.pump(desk, &requests);
                lock(desk).run.over = true;
                return;
            }
            std::thread::sleep(POLL);
        }
    }
}

fn state_of(d: &mut Desk, s: &Snapshot, network: &str) {
    let names = bus::UnitId::CONTROLLERS;
    let r = &mut d.run;
    r.network = network.to_string();
    r.tick = s.row.sensors.tick;
    r.ticks_total = s.ticks_total;
    r.realtime = s.realtime_flag != 0;
    r.wall_s = s.wall_ns as f64 * 1e-9;
    r.misses = names.iter().zip(s.misses).map(|(u, m)| (u.name().to_string(), m)).collect();
    r.lost =
        names.iter().enumerate().filter(|(i, _)| s.lost_bits & (1 << i) != 0).map(|(_, u)| u.name().into()).collect();
    r.hvc_state = hvc_state_name(s.row.hvc.hvc_state_enum).into();
    r.engine_mode = engine_mode_name(s.row.hvc.engine_mode_enum).into();
    r.events = s.events();
    r.events_count = s.events_count;
    r.over |= s.final_flag != 0;
}

/// A finished run's record, from which a desk plots.
#[derive(Debug)]
pub struct Recorded {
    pub dir: PathBuf,
    mdf: MdfFile,
    /// The record's rows' ticks: the first, and the raster.
    first_tick: u64,
    step_ticks: u64,
}

impl Recorded {
    /// Reads `dir/record.mf4`.
    pub fn open(dir: &Path) -> Result<Recorded, Failure> {
        let path = dir.join("record.mf4");
        if !path.exists() {
            return Err(Failure::Input(format!(
                "{}: no record.mf4 (a run's output directory, written by `launch run --out DIR`)",
                dir.display()
            )));
        }
        let mdf = MdfReader::read(&path).map_err(|e| Failure::Input(e.to_string()))?;
        let tick = mdf.channel("sensors.tick").cloned();
        let Some(tick) = tick.filter(|_| mdf.records() > 0) else {
            return Err(Failure::Input(format!("{}: no rows with a sensors.tick channel", path.display())));
        };
        let first_tick = mdf.value(&tick, 0) as u64;
        let step_ticks = if mdf.records() > 1 { (mdf.value(&tick, 1) as u64).saturating_sub(first_tick) } else { 1 };
        Ok(Recorded { dir: dir.to_path_buf(), mdf, first_tick, step_ticks: step_ticks.max(1) })
    }

    /// Puts the record's `names` into the desk (those it has).
    pub fn fill(&self, d: &mut Desk, names: &[String]) {
        let n = self.mdf.records();
        if d.mode != Mode::Recorded {
            d.set_recorded(self.step_ticks, n);
        }
        for name in names {
            let Some(c) = self.mdf.channel(name) else { continue };
            let mut s = Series::new(self.step_ticks, n);
            for i in 0..n {
                s.push(self.first_tick + i as u64 * self.step_ticks, self.mdf.value(c, i));
            }
            d.put_series(name, s);
        }
        let last = self.first_tick + (n.saturating_sub(1)) as u64 * self.step_ticks;
        d.last_tick = Some(last);
    }

    /// The desk's state of a finished run: its summary's figures and events.
    pub fn state(&self, d: &mut Desk) {
        let r = &mut d.run;
        r.over = true;
        r.tick = d.last_tick.unwrap_or(0);
        r.ticks_total = r.tick + 1;
        let text = std::fs::read_to_string(self.dir.join("summary.json")).unwrap_or_default();
        let Ok(s) = serde_json::from_str::<record::Summary>(&text) else {
            r.events = vec!["no summary.json: the run did not finish".into()];
            return;
        };
        r.network = s.network.clone();
        r.realtime = s.mode == "realtime";
        r.wall_s = s.wall_time_s;
        if let Some(rt) = &s.realtime {
            r.misses = rt.units.iter().map(|(u, m)| (u.clone(), m.miss_ticks)).collect();
        }
        r.events = s
            .calibration
            .iter()
            .rev()
            .map(|e| format!("tick {}: {}.{} = {}", e.tick, e.unit, e.param, e.value))
            .collect();
        r.events_count = r.events.len() as u32;
        d.applied = s
            .calibration
            .iter()
            .map(|e| crate::state::Applied { name: format!("{}.{}", e.unit, e.param), value: e.value, tick: e.tick })
            .collect();
    }
}

/// Feeds a live desk, in a thread of its own (iceoryx2's ports stay in
/// the thread that made them): waits for the run in `dir` to start (until
/// `stop`), then takes its rows until it ends. With `then_record`, the
/// desk then turns to the run's record (once its summary is written) so
/// the page plots the whole run.
pub fn feed_live(
    dir: PathBuf,
    desk: Arc<Mutex<Desk>>,
    requests: Receiver<CalEvent>,
    stop: Arc<AtomicBool>,
    then_record: bool,
) -> Result<std::thread::JoinHandle<()>, Failure> {
    let go = move || {
        // at normal priority, not SCHED_IDLE: a lockstep unit that spins
        // yields and never wakes, so it cannot take back a core an idle-class
        // thread got (measured: the desk cost 24 % of the lockstep so, 11 % not)

        while !dir.join("run.toml").exists() {
            if stop.load(Ordering::Relaxed) {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        match Live::attach(&dir, Duration::from_secs(5)) {
            Ok(live) => live.run(&desk, requests, &stop),
            Err(e) => {
                tracing::error!("the desk: {e}");
                lock(&desk).run.events.insert(0, format!("the desk could not watch the run: {e}"));
                return;
            }
        }
        if then_record {
            to_record(&dir, &desk, &stop);
        }
    };
    std::thread::Builder::new()
        .name("desk-rows".into())
        .spawn(go)
        .map_err(|e| Failure::Runtime(format!("the desk: no thread for the run's rows: {e}")))
}

/// After a live run: the desk plots its record, once the plant has written it (its summary comes last).
fn to_record(dir: &Path, desk: &Mutex<Desk>, stop: &AtomicBool) {
    let t0 = Instant::now();
    while !dir.join("summary.json").exists() {
        if stop.load(Ordering::Relaxed) || t0.elapsed() > Duration::from_secs(60) {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    match Recorded::open(dir) {
        Ok(rec) => {
            let mut d = lock(desk);
            let names = d.kept();
            rec.fill(&mut d, &names);
            rec.state(&mut d);
            d.recorded = Some(rec);
        }
        Err(e) => tracing::warn!("the desk: the run's record: {e}"),
    }
}
