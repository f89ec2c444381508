//! The decisions of the tick contract, with no transport and no clock: the checks of the frames a unit receives, the
//! plant's roll call before tick 0, and (real time) its account of misses, losses and rejoins, fed one tick at a time.
//! A transport carries the frames and measures the time; what they mean is decided here.

use std::fmt;

use crate::{Announce, BusFrames, UnitId, check_announcement};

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

/// Which controllers (frame order) are live processes of a run.
pub type Live = [bool; 5];

/// Every controller is a live process.
pub const ALL_LIVE: Live = [true; 5];

fn is_live(live: &Live, u: UnitId) -> bool {
    u != UnitId::Plant && live[u.index() - 1]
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
pub fn complete(got: [bool; 5], waived: [bool; 5], rejoinable: [bool; 5], past_deadline: bool) -> bool {
    (0..5).all(|i| got[i] || waived[i]) && ((0..5).all(|i| got[i] || !rejoinable[i]) || past_deadline)
}

/// The plant's roll call before tick 0: every live unit announces itself ready, with this network's interface, once per
/// unit.
#[derive(Debug, Clone)]
pub struct RollCall {
    live: Live,
    heard: [Option<Announce>; 6],
}

impl RollCall {
    pub fn new(live: Live) -> RollCall {
        RollCall { live, heard: [None; 6] }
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
        if let Some(prev) = self.heard[unit.index()].filter(|p| p.pid != pid) {
            let (p, pbin) = (prev.pid, prev.binary());
            return Err(Breach::Refused(format!("two processes claim {name}: pid {p} ({pbin}) and pid {pid} ({bin})")));
        }
        self.heard[unit.index()] = Some(*a);
        Ok(())
    }

    /// The live units not yet ready (empty: tick 0 may start).
    pub fn missing(&self) -> Vec<&'static str> {
        UnitId::CONTROLLERS
            .iter()
            .filter(|u| is_live(&self.live, **u) && self.heard[u.index()].is_none_or(|a| a.state != Announce::READY))
            .map(|u| u.name())
            .collect()
    }

    /// The announcements heard, in unit order.
    pub fn announcements(&self) -> Vec<Announce> {
        self.heard.iter().flatten().copied().collect()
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

/// The distribution of a run's durations (ns), kept in a fixed number of
/// log-linear buckets (256 per octave: within 0.4 %), so that a run of any
/// length holds it in the same memory (about 117 KiB); the maximum and the
/// latest value exactly.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Spread {
    counts: Vec<u64>,
    n: u64,
    max: u64,
    last: u64,
}

const SUB_BITS: u32 = 8;
const SUB: u64 = 1 << SUB_BITS;

impl Spread {
    fn bucket(v: u64) -> usize {
        if v < SUB {
            return v as usize;
        }
        let e = 63 - v.leading_zeros();
        let sub = (v >> (e - SUB_BITS)) & (SUB - 1);
        (SUB + (e - SUB_BITS) as u64 * SUB + sub) as usize
    }

    /// The largest value of bucket `i`.
    fn upper(i: usize) -> u64 {
        let i = i as u64;
        if i < SUB {
            return i;
        }
        let (e, sub) = ((i - SUB) / SUB + SUB_BITS as u64, (i - SUB) % SUB);
        let edge = ((SUB + sub + 1) as u128) << (e - SUB_BITS as u64);
        u64::try_from(edge - 1).unwrap_or(u64::MAX)
    }

    pub fn record(&mut self, v: u64) {
        if self.counts.is_empty() {
            self.counts = vec![0; Spread::bucket(u64::MAX) + 1];
        }
        self.counts[Spread::bucket(v)] += 1;
        self.n += 1;
        self.max = self.max.max(v);
        self.last = v;
    }

    /// How many values.
    pub fn len(&self) -> u64 {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The latest value (0 before any).
    pub fn last(&self) -> Option<u64> {
        (self.n > 0).then_some(self.last)
    }

    /// The exact maximum (0 for none).
    pub fn max(&self) -> u64 {
        self.max
    }

    /// `n` more values `v`.
    pub fn record_n(&mut self, v: u64, n: u64) {
        if n == 0 {
            return;
        }
        self.record(v);
        self.counts[Spread::bucket(v)] += n - 1;
        self.n += n - 1;
    }

    /// Adds every value of `other` (exactly: the same buckets).
    pub fn merge(&mut self, other: &Spread) {
        if other.n == 0 {
            return;
        }
        if self.counts.is_empty() {
            self.counts = vec![0; other.counts.len()];
        }
        self.counts.iter_mut().zip(&other.counts).for_each(|(a, b)| *a += b);
        (self.n, self.max, self.last) = (self.n + other.n, self.max.max(other.max), other.last);
    }

    /// Every bucket that holds a value: (its upper edge, never above the
    /// maximum; its count), in order.
    pub fn buckets(&self) -> impl Iterator<Item = (u64, u64)> + '_ {
        let max = self.max;
        self.counts.iter().enumerate().filter(|(_, c)| **c > 0).map(move |(i, c)| (Spread::upper(i).min(max), *c))
    }

    /// The share of values above `v` (0 for none).
    pub fn share_above(&self, v: u64) -> f64 {
        if self.n == 0 {
            return 0.0;
        }
        let at_most: u64 = self.counts.iter().take(Spread::bucket(v) + 1).sum();
        (self.n - at_most) as f64 / self.n as f64
    }

    /// The `q` quantile (0..1): its bucket's upper edge, never above the
    /// maximum; 0 for no values.
    pub fn quantile(&self, q: f64) -> u64 {
        if self.n == 0 {
            return 0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return Spread::upper(i).min(self.max);
            }
        }
        self.max
    }
}

/// A real-time run's account, per controller (frame order): misses (ticks its frame was held) and their longest run,
/// ticks lost, its frames' response after the bus frame; each tick's lateness; the events.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RealtimeStats {
    pub ticks: u64,
    pub misses: [u64; 5],
    pub longest_miss_run: [u64; 5],
    /// Ticks on which at least one controller (not lost) missed.
    pub ticks_with_a_miss: u64,
    /// Ticks each unit was lost (the plant applied its safe state).
    pub lost_ticks: [u64; 5],
    /// Per unit, per answered tick: its frame's arrival after the bus frame (ns).
    pub response_ns: [Spread; 5],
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
    pub lost: [bool; 5],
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
    miss_run: [u64; 5],
    own_miss_run: [u64; 5],
    silent_run: u64,
    /// The tick each lost unit was lost at.
    lost: [Option<u64>; 5],
    /// Per unit: the hand-over last reported (pid, tick).
    handed: [(u32, u64); 6],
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
    pub fn waived(&self) -> [bool; 5] {
        std::array::from_fn(|i| !self.live[i] || self.lost[i].is_some())
    }

    /// Lost controllers whose frames are still taken (and waited for until the deadline).
    pub fn rejoinable(&self) -> [bool; 5] {
        std::array::from_fn(|i| self.live[i] && self.lost[i].is_some())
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
        let i = u.index();
        if prev != 0 && pid != 0 && k >= since && self.handed[i] != (pid, since) {
            self.handed[i] = (pid, since);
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
        let i = u.index() - 1;
        let current = self.later.iter().rev().chain(self.heard.iter()).find(|a| a.unit_id() == Some(u));
        if self.lost[i].is_some() || current.is_some_and(|a| a.pid != pid) {
            return;
        }
        self.event(k, u, NetEventKind::Lost, format!("its process (pid {pid}) {how}"));
        self.lost[i] = Some(k);
    }

    /// The end of tick `k`'s wait: which frames are in (`got`), when they came after the bus frame (`arrived_ns`), and
    /// whether the plant sent the bus frame on time.
    pub fn end_tick(&mut self, k: u64, got: [bool; 5], arrived_ns: [u32; 5], on_time: bool) -> TickEnd {
        self.stats.ticks += 1;
        let lost_before = self.lost;
        let live = self.live;
        let answered = |i: usize| {
            let others = (0..5).filter(|&j| j != i && live[j] && lost_before[j].is_none());
            let (n, yes) = others.fold((0, 0), |(n, y), j| (n + 1, y + got[j] as u32));
            on_time && n > 0 && 2 * yes > n
        };
        let mut any_miss = false;
        let mut held_bits = 0u32;
        for (i, u) in UnitId::CONTROLLERS.into_iter().enumerate().filter(|(i, _)| live[*i]) {
            if got[i] {
                if let Some(at) = self.lost[i].take() {
                    let detail = format!("its frames are back after {} ticks lost", k - at);
                    self.event(k, u, NetEventKind::Rejoined, detail);
                }
                self.miss_run[i] = 0;
                self.own_miss_run[i] = 0;
                self.stats.response_ns[i].record(arrived_ns[i] as u64);
                continue;
            }
            held_bits |= 1 << i;
            if self.lost[i].is_some() {
                self.stats.lost_ticks[i] += 1;
                continue;
            }
            any_miss = true;
            self.stats.misses[i] += 1;
            self.miss_run[i] += 1;
            self.stats.longest_miss_run[i] = self.stats.longest_miss_run[i].max(self.miss_run[i]);
            if answered(i) {
                self.own_miss_run[i] += 1;
            }
            if self.own_miss_run[i] >= self.lost_after {
                let n = self.own_miss_run[i];
                let detail =
                    format!("{n} consecutive deadlines missed while the plant was on time and most others answered");
                self.event(k, u, NetEventKind::Lost, detail);
                self.lost[i] = Some(k);
                self.stats.lost_ticks[i] += 1;
            }
        }
        self.stats.ticks_with_a_miss += any_miss as u64;
        let alive = (0..5).any(|i| live[i] && self.lost[i].is_none());
        let silent = (0..5).all(|i| !live[i] || self.lost[i].is_some() || !got[i]);
        self.silent_run = if alive && silent { self.silent_run + 1 } else { 0 };
        TickEnd { held_bits, lost: std::array::from_fn(|i| self.lost[i].is_some()), silent_ticks: self.silent_run }
    }

    /// The account, and the processes that announced themselves during the run.
    pub fn finish(self) -> (RealtimeStats, Vec<Announce>) {
        (self.stats, self.later)
    }
}
