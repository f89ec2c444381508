//! The decisions of the tick contract, with no transport and no clock: the checks of the frames a unit receives, the
//! plant's roll call before tick 0, and (real time) its account of misses, losses and rejoins, fed one tick at a time.
//! A transport carries the frames and measures the time; what they mean is decided here.

use std::fmt;

use crate::{Announce, BusFrames, PerUnit, Spread, UnitId, check_announcement};

/// Why a unit is refused or a run cannot go on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Breach {
    /// A unit the run will not take (another build, another unit's claim).
    Refused(String),
    /// A frame the tick contract does not allow (a lost, stale or repeated one).
    Protocol(String),
}

impl fmt::Display for Breach {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Breach::Refused(m) => f.write_str(m),
            Breach::Protocol(m) => write!(f, "protocol error: {m}"),
        }
    }
}

impl std::error::Error for Breach {}

/// Which controllers are live processes of a run.
pub type Live = PerUnit<bool>;

/// Every controller is a live process.
pub const ALL_LIVE: Live = PerUnit::new([true; 5]);

fn is_live(live: &Live, u: UnitId) -> bool {
    u != UnitId::Plant && live[u]
}

/// A controller's check of the bus frame it got for tick `k` (`n` of them since the last): in lockstep exactly one,
/// `Sensors(k)` with every controller frame of `k - 1`; in real time the newest, of `k` or later.
pub fn check_bus_frame(f: &BusFrames, k: u64, n: usize, realtime: bool) -> Result<(), Breach> {
    let (s, prev) = (f.sensors.tick, k.saturating_sub(1));
    if realtime {
        return if s < k {
            Err(Breach::Protocol(format!("expected the bus frame of tick {k} or later, got Sensors({s})")))
        } else {
            Ok(())
        };
    }
    let ticks = [f.driver.tick, f.hvc.tick, f.engine.tick, f.mg1.tick, f.mg2.tick];
    if n != 1 || s != k || ticks.iter().any(|&t| t != prev) {
        return Err(Breach::Protocol(format!(
            "expected the bus frame of tick {k} (controller frames of {prev}), got {n} frame(s), the last with Sensors({s}) and controller ticks {ticks:?}"
        )));
    }
    Ok(())
}

/// The plant's check of a controller frame (`name`, of tick `tick`) while it collects tick `k`: `Ok(true)` takes it,
/// `Ok(false)` drops it (real time: it came after its deadline, and was held).
pub fn accept_frame(name: &str, tick: u64, k: u64, already: bool, realtime: bool) -> Result<bool, Breach> {
    if realtime && tick < k {
        return Ok(false);
    }
    if tick != k || already {
        return Err(Breach::Protocol(format!("unexpected `{name}` frame of tick {tick} while collecting tick {k}")));
    }
    Ok(true)
}

/// Whether the frames of a tick are complete: every controller's is in or waived, and every lost one that may rejoin is
/// in, unless the tick's deadline has passed.
pub fn complete(got: &PerUnit<bool>, waived: &PerUnit<bool>, rejoinable: &PerUnit<bool>, past_deadline: bool) -> bool {
    let all = |f: &dyn Fn(UnitId) -> bool| UnitId::CONTROLLERS.into_iter().all(f);
    all(&|u| got[u] || waived[u]) && (all(&|u| got[u] || !rejoinable[u]) || past_deadline)
}

/// The plant's roll call before tick 0: every live unit announces itself ready, with this network's interface, once per
/// unit.
#[derive(Debug, Clone)]
pub struct RollCall {
    live: Live,
    heard: PerUnit<Option<Announce>>,
}

impl RollCall {
    pub fn new(live: Live) -> RollCall {
        RollCall { live, heard: PerUnit::default() }
    }

    /// Takes an announcement; `Err` refuses the run.
    pub fn hear(&mut self, a: &Announce) -> Result<(), Breach> {
        let unit = check_announcement(a)?;
        let (name, pid, bin) = (unit.name(), a.pid, a.binary());
        if unit == UnitId::Plant {
            return Err(Breach::Refused(format!("a second plant announced itself (pid {pid}, binary {bin})")));
        }
        if !is_live(&self.live, unit) {
            let expected: Vec<&str> =
                UnitId::ALL.iter().filter(|u| is_live(&self.live, **u)).map(|u| u.name()).collect();
            let (build, expected) = (a.build(), expected.join(", "));
            let m = format!(
                "{name} announced itself (pid {pid}, binary {bin}, build {build}), but this run expects only {expected}"
            );
            return Err(Breach::Refused(m));
        }
        if let Some(prev) = self.heard[unit].filter(|p| p.pid != pid) {
            let (p, pbin) = (prev.pid, prev.binary());
            return Err(Breach::Refused(format!("two processes claim {name}: pid {p} ({pbin}) and pid {pid} ({bin})")));
        }
        self.heard[unit] = Some(*a);
        Ok(())
    }

    /// The live units not yet ready (empty: tick 0 may start).
    pub fn missing(&self) -> Vec<&'static str> {
        UnitId::CONTROLLERS
            .iter()
            .filter(|u| is_live(&self.live, **u) && self.heard[**u].is_none_or(|a| a.state != Announce::READY))
            .map(|u| u.name())
            .collect()
    }

    /// The announcements heard, in unit order.
    pub fn announcements(&self) -> Vec<Announce> {
        self.heard.values().flatten().copied().collect()
    }
}

/// Something that happened to a unit during a real-time run.
#[derive(Debug, Clone, PartialEq)]
pub struct NetEvent {
    /// The tick it happened on (a loss: the first tick of the safe state; a rejoin: the first tick of the unit's own
    /// frames again).
    pub tick: u64,
    pub unit: UnitId,
    pub kind: NetEventKind,
    pub detail: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NetEventKind {
    /// Declared lost: its safe state applies from this tick.
    Lost,
    /// Its frames are back: the safe state ends at this tick.
    Rejoined,
    /// A process (a restart, a swap) announced itself as the unit, with this network's interface.
    Announced,
    /// A process announced itself as the unit during the run and was refused.
    Refused,
    /// The roster hands the unit to another process from this tick (a swap).
    HandedOver,
}

impl NetEventKind {
    pub fn name(self) -> &'static str {
        ["lost", "rejoined", "announced", "refused", "handover"][self as usize]
    }
}

impl fmt::Display for NetEvent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} {} at tick {}: {}", self.unit.name(), self.kind.name(), self.tick, self.detail)?;
        if self.kind == NetEventKind::Lost {
            f.write_str("; its safe state applies")?;
        }
        Ok(())
    }
}

/// A real-time run's account, per controller: misses (ticks its frame was held) and their longest run, ticks lost, its
/// frames' response after the bus frame; each tick's lateness; the events.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RealtimeStats {
    pub ticks: u64,
    pub misses: PerUnit<u64>,
    pub longest_miss_run: PerUnit<u64>,
    /// Ticks on which at least one controller (not lost) missed.
    pub ticks_with_a_miss: u64,
    /// Ticks each unit was lost (the plant applied its safe state).
    pub lost_ticks: PerUnit<u64>,
    /// Per unit, per answered tick: its frame's arrival after the bus frame (ns).
    pub response_ns: PerUnit<Spread>,
    /// Per tick: how late the plant woke at its deadline (ns).
    pub lateness_ns: Spread,
    /// Wall time from tick 0's deadline to the end of the last tick's period.
    pub span_ns: u64,
    pub events: Vec<NetEvent>,
}

/// What a real-time tick ends with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TickEnd {
    /// Controllers whose frame was held (bit i: frame order).
    pub held_bits: u32,
    /// Controllers lost now: the plant applies their safe state.
    pub lost: PerUnit<bool>,
    /// Ticks in a row on which no unit that is not lost answered.
    pub silent_ticks: u64,
}

/// The real-time plant's account of its units, fed one tick at a time. A unit is lost when the launcher reports its
/// process gone, or after `lost_after` consecutive misses of its own: ticks on which the plant was on time and most of
/// the other units answered (several missing together, or a late plant, is the machine stalling, nobody's loss). A lost
/// unit's first frame on time rejoins it.
#[derive(Debug, Clone, Default)]
pub struct Liveness {
    live: Live,
    lost_after: u64,
    miss_run: PerUnit<u64>,
    own_miss_run: PerUnit<u64>,
    silent_run: u64,
    /// The tick each lost unit was lost at.
    lost: PerUnit<Option<u64>>,
    /// Per unit: the hand-over last reported (pid, tick).
    handed: PerUnit<(u32, u64)>,
    heard: Vec<Announce>,
    later: Vec<Announce>,
    pub stats: RealtimeStats,
}

impl Liveness {
    /// `heard`: the announcements of the roll call.
    pub fn new(live: Live, lost_after: u64, heard: Vec<Announce>) -> Liveness {
        Liveness { live, lost_after: lost_after.max(1), heard, ..Liveness::default() }
    }

    /// Frames not waited for: controllers not live, and lost ones.
    pub fn waived(&self) -> PerUnit<bool> {
        PerUnit::from_fn(|u| !self.live[u] || self.lost[u].is_some())
    }

    /// Lost controllers whose frames are still taken (and waited for until the deadline).
    pub fn rejoinable(&self) -> PerUnit<bool> {
        PerUnit::from_fn(|u| self.live[u] && self.lost[u].is_some())
    }

    fn event(&mut self, tick: u64, unit: UnitId, kind: NetEventKind, detail: String) {
        self.stats.events.push(NetEvent { tick, unit, kind, detail });
    }

    /// An announcement heard during the run on tick `k`: a restarted or swapped-in process of a live unit, checked as
    /// before tick 0 (an event either way; a refused process's frames cannot reach the plant, its frame services refuse
    /// it).
    pub fn announced(&mut self, a: &Announce, k: u64) {
        let known = self.heard.iter().chain(&self.later).any(|h| h.pid == a.pid);
        if known || a.state != Announce::READY {
            return;
        }
        let (pid, bin, build, hash) = (a.pid, a.binary(), a.build(), a.interface_hash);
        let (unit, kind, detail) = match check_announcement(a) {
            Ok(u) if is_live(&self.live, u) => {
                let detail = format!("pid {pid}, binary {bin}, build {build}, interface {hash:016x} (this network's)");
                (u, NetEventKind::Announced, detail)
            }
            Ok(u) => (u, NetEventKind::Refused, format!("pid {pid} ({bin}): not a unit this run has live")),
            Err(e) => (a.unit_id().unwrap_or(UnitId::Plant), NetEventKind::Refused, e.to_string()),
        };
        self.event(k, unit, kind, detail);
        self.later.push(*a);
    }

    /// On tick `k`, the roster hands unit `u` from process `prev` to `pid` from tick `since`: an event once that tick
    /// is reached.
    pub fn hand_over(&mut self, u: UnitId, prev: u32, pid: u32, since: u64, k: u64) {
        if prev != 0 && pid != 0 && k >= since && self.handed[u] != (pid, since) {
            self.handed[u] = (pid, since);
            let detail = format!("from pid {prev} to pid {pid} from tick {since}");
            self.event(since, u, NetEventKind::HandedOver, detail);
        }
    }

    /// The launcher saw the process `pid` of unit number `unit` end (`how`): lost on tick `k`, if it is the unit's
    /// current process.
    pub fn down(&mut self, unit: u32, pid: u32, how: &str, k: u64) {
        let Some(u) = UnitId::ALL.get(unit as usize).copied().filter(|u| is_live(&self.live, *u)) else {
            return;
        };
        let current = self.later.iter().rev().chain(self.heard.iter()).find(|a| a.unit_id() == Some(u));
        if self.lost[u].is_some() || current.is_some_and(|a| a.pid != pid) {
            return;
        }
        self.event(k, u, NetEventKind::Lost, format!("its process (pid {pid}) {how}"));
        self.lost[u] = Some(k);
    }

    /// The end of tick `k`'s wait: which frames are in (`got`), when they came after the bus frame (`arrived_ns`), and
    /// whether the plant sent the bus frame on time.
    pub fn end_tick(&mut self, k: u64, got: &PerUnit<bool>, arrived_ns: &PerUnit<u32>, on_time: bool) -> TickEnd {
        self.stats.ticks += 1;
        let lost_before = self.lost;
        let live = self.live;
        let answered = |u: UnitId| {
            let others = UnitId::CONTROLLERS.into_iter().filter(|&o| o != u && live[o] && lost_before[o].is_none());
            let (n, yes) = others.fold((0, 0), |(n, y), o| (n + 1, y + got[o] as u32));
            on_time && n > 0 && 2 * yes > n
        };
        let mut any_miss = false;
        let mut held = PerUnit::<bool>::default();
        for u in UnitId::CONTROLLERS.into_iter().filter(|&u| live[u]) {
            if got[u] {
                if let Some(at) = self.lost[u].take() {
                    let detail = format!("its frames are back after {} ticks lost", k - at);
                    self.event(k, u, NetEventKind::Rejoined, detail);
                }
                self.miss_run[u] = 0;
                self.own_miss_run[u] = 0;
                self.stats.response_ns[u].record(arrived_ns[u] as u64);
                continue;
            }
            held[u] = true;
            if self.lost[u].is_some() {
                self.stats.lost_ticks[u] += 1;
                continue;
            }
            any_miss = true;
            self.stats.misses[u] += 1;
            self.miss_run[u] += 1;
            self.stats.longest_miss_run[u] = self.stats.longest_miss_run[u].max(self.miss_run[u]);
            if answered(u) {
                self.own_miss_run[u] += 1;
            }
            if self.own_miss_run[u] >= self.lost_after {
                let n = self.own_miss_run[u];
                let detail =
                    format!("{n} consecutive deadlines missed while the plant was on time and most others answered");
                self.event(k, u, NetEventKind::Lost, detail);
                self.lost[u] = Some(k);
                self.stats.lost_ticks[u] += 1;
            }
        }
        self.stats.ticks_with_a_miss += any_miss as u64;
        let alive = UnitId::CONTROLLERS.into_iter().any(|u| live[u] && self.lost[u].is_none());
        let silent = UnitId::CONTROLLERS.into_iter().all(|u| !live[u] || self.lost[u].is_some() || !got[u]);
        self.silent_run = if alive && silent { self.silent_run + 1 } else { 0 };
        TickEnd { held_bits: held.bits(), lost: self.lost.map(|_, l| l.is_some()), silent_ticks: self.silent_run }
    }

    /// The account, and the processes that announced themselves during the run.
    pub fn finish(self) -> (RealtimeStats, Vec<Announce>) {
        (self.stats, self.later)
    }
}
