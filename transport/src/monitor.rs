//! What a watcher of a running network sees (`launch monitor`): the plant
//! publishes a [`Snapshot`] on the `monitor` service now and then (every
//! [`EVERY`] of wall time, and at the end): the latest tick's frames, each
//! unit's answer time on that tick and its misses, and the latest events.
//! The plant's side is an observer of its loop ([`Monitor`]) like the
//! others; a watcher ([`Watch`]: the terminal monitor's and the browser
//! desk's) only subscribes: nothing it does reaches the lockstep.

use std::collections::VecDeque;
use std::path::Path;
use std::time::{Duration, Instant};

use bus::calibration::CalTable;
use bus::{BusFrames, PerUnit};
use iceoryx2::node::Node;
use iceoryx2::prelude::Service;

use crate::Ipc;
use crate::NetError;
pub use crate::messages::{EVENT_TEXT, EVENTS, Snapshot};
use crate::observe::{Observer, Tick};
use crate::port::{Endpoint, Inbox, Outbox};
use crate::run::RunFile;
use crate::service::MONITOR;

/// How often the plant publishes.
pub const EVERY: Duration = Duration::from_millis(50);
const HVC_STATES: [&str; 5] = ["EV, engine off", "engine starting", "engine idle", "hybrid", "engine stopping"];

/// The name of an HVC state value.
pub fn hvc_state_name(v: u32) -> &'static str {
    HVC_STATES.get(v as usize).copied().unwrap_or("?")
}

/// The name of an engine mode value.
pub fn engine_mode_name(v: u32) -> &'static str {
    ["off", "idle", "power"].get(v as usize).copied().unwrap_or("?")
}

/// Why a run could not be watched.
#[derive(Debug, thiserror::Error)]
pub enum WatchFailure {
    /// Not a run's directory (exit 2).
    #[error("{0}")]
    Input(String),
    /// Watching failed while it went.
    #[error("{0}")]
    Runtime(String),
}

impl WatchFailure {
    fn runtime(m: impl Into<String>) -> WatchFailure {
        WatchFailure::Runtime(m.into())
    }
}

/// A subscription to a run's snapshots.
pub struct Watch {
    inbox: Inbox<Ipc, Snapshot>,
    // the node of this watcher in the run (dropped last)
    _endpoint: Endpoint<Ipc>,
    pub network: String,
    pub latest: Option<Snapshot>,
    /// When the last new snapshot came.
    pub heard: Option<Instant>,
}

impl std::fmt::Debug for Watch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Watch").field("network", &self.network).finish_non_exhaustive()
    }
}

impl Watch {
    /// Subscribes to the run in `dir` (its run.toml says where it is),
    /// waiting up to `timeout` for the run to have started.
    pub fn attach(dir: &Path, timeout: Duration) -> Result<Watch, WatchFailure> {
        let path = dir.join("run.toml");
        let t0 = Instant::now();
        while !path.exists() {
            if t0.elapsed() > timeout {
                return Err(WatchFailure::Input(format!(
                    "{}: no run.toml: not the output directory of a run (`launch run --out DIR`), or it has not started",
                    dir.display()
                )));
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let run = RunFile::load(&path).map_err(|e| WatchFailure::Input(e.to_string()))?;
        let name = format!("monitor_{}", std::process::id());
        let endpoint = Endpoint::<Ipc>::open(&run.iceoryx_prefix, &run.iceoryx_root, &name)
            .map_err(|e| WatchFailure::runtime(format!("watching {}: {e}", dir.display())))?;
        let inbox =
            endpoint.inbox(&MONITOR).map_err(|e| WatchFailure::runtime(format!("watching {}: {e}", dir.display())))?;
        Ok(Watch { inbox, _endpoint: endpoint, network: run.network, latest: None, heard: None })
    }

    /// Takes the newest snapshot, if one came.
    pub fn poll(&mut self) -> Option<&Snapshot> {
        if let Ok((Some(s), _)) = self.inbox.latest() {
            self.latest = Some(s);
            self.heard = Some(Instant::now());
        }
        self.latest.as_ref()
    }

    /// The run has published its last snapshot.
    pub fn over(&self) -> bool {
        self.latest.is_some_and(|s| s.final_flag != 0)
    }
}

/// The plant's side: when to publish, and the events since the start.
#[derive(Debug)]
pub struct Watcher {
    last: Option<Instant>,
    events: VecDeque<String>,
    count: u32,
    hvc_state: u32,
    pub snapshot: Snapshot,
}

impl Watcher {
    pub fn new(ticks_total: u64, realtime: bool) -> Watcher {
        let snapshot = Snapshot { ticks_total, realtime_flag: realtime as u32, ..Snapshot::default() };
        Watcher { last: None, events: VecDeque::new(), count: 0, hvc_state: 0, snapshot }
    }

    /// Whether tick `k` is one to publish (checked every 16 ticks).
    pub fn due(&self, k: u64) -> bool {
        k.is_multiple_of(16) && self.last.is_none_or(|t| t.elapsed() >= EVERY)
    }

    /// An event, now.
    pub fn event(&mut self, text: String) {
        self.events.push_front(text);
        self.events.truncate(EVENTS);
        self.count = self.count.saturating_add(1);
    }

    /// Looks at every tick's frames for what is worth an event (the HVC's state).
    pub fn look(&mut self, row: &BusFrames) {
        let s = row.hvc.hvc_state_enum;
        if s != self.hvc_state {
            self.hvc_state = s;
            self.event(format!("tick {}: HVC {}", row.sensors.tick, hvc_state_name(s)));
        }
    }

    /// The snapshot of tick `row`, to publish now.
    pub fn take(&mut self, row: &BusFrames, wall_ns: u64, response_ns: [u32; 5]) -> Snapshot {
        self.last = Some(Instant::now());
        let s = &mut self.snapshot;
        (s.row, s.wall_ns, s.response_ns, s.events_count) = (*row, wall_ns, response_ns, self.count);
        for (slot, e) in s.events.iter_mut().zip(&self.events) {
            *slot = [0; EVENT_TEXT];
            let b = e.as_bytes();
            // whole characters only
            let mut n = b.len().min(EVENT_TEXT);
            while !e.is_char_boundary(n) {
                n -= 1;
            }
            slot[..n].copy_from_slice(&b[..n]);
        }
        self.snapshot
    }
}

/// The plant's side of `launch monitor`, an observer of its loop: every
/// tick's frames are looked at (the HVC's state changes, calibrations and
/// the real-time events become events), and now and then a snapshot goes
/// out, with the units' answer times of that tick.
pub(crate) struct Monitor<S: Service> {
    out: Outbox<S, Snapshot>,
    watcher: Watcher,
    names: CalTable,
    /// Net events (real time) already told.
    told: usize,
    t_start: Instant,
}

impl<S: Service> Monitor<S> {
    pub fn open(node: &Node<S>, ticks: u64, realtime: bool, names: CalTable) -> Result<Monitor<S>, NetError> {
        let out = Outbox::create(node, &MONITOR)?;
        Ok(Monitor { out, watcher: Watcher::new(ticks, realtime), names, told: 0, t_start: Instant::now() })
    }

    fn publish(&mut self, row: &BusFrames, response_ns: [u32; 5], last: bool) {
        let wall = self.t_start.elapsed().as_nanos() as u64;
        let mut snap = self.watcher.take(row, wall, response_ns);
        snap.lost_bits = row.sensors.net_lost_units_bits;
        snap.final_flag = last as u32;
        // nobody watching, or a watcher gone: the run does not care
        let _ = self.out.send(snap);
    }
}

impl<S: Service> Observer for Monitor<S> {
    fn wants_timing(&self, k: u64) -> bool {
        self.watcher.due(k)
    }

    fn tick(&mut self, t: &Tick<'_>) -> Result<(), NetError> {
        self.watcher.look(t.row);
        for e in t.calibrations {
            let (unit, param) = self.names.names(e);
            self.watcher.event(format!("tick {}: {unit}.{param} = {}", e.tick, e.value));
        }
        if let Some(a) = t.account {
            for e in &a.events[self.told.min(a.events.len())..] {
                self.watcher.event(e.to_string());
            }
            self.told = a.events.len();
            self.watcher.snapshot.misses = a.misses.into_array();
        }
        if let Some(timing) = t.timing.filter(|_| self.watcher.due(t.k)) {
            let response = PerUnit::from_fn(|u| timing.response_ns(u)).into_array();
            self.publish(t.row, response, false);
        }
        Ok(())
    }

    fn finish(&mut self, last: &BusFrames) {
        self.publish(last, [0; 5], true);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_are_kept_newest_first_and_cut_at_a_character() {
        let mut w = Watcher::new(10, false);
        let mut row = BusFrames::default();
        for s in [3, 3, 4, 0] {
            row.hvc.hvc_state_enum = s;
            w.look(&row);
        }
        w.event("é".repeat(60));
        let snap = w.take(&row, 5, [1; 5]);
        let ev = snap.events();
        assert_eq!(ev.len(), 4);
        assert_eq!(ev[0], "é".repeat(48));
        assert_eq!(ev[1], "tick 0: HVC EV, engine off");
        assert_eq!(ev[3], "tick 0: HVC hybrid");
        assert!(!w.due(3) && w.due(16) == (w.last.is_none_or(|t| t.elapsed() >= EVERY)));
    }
}
