//! The plant's side of a run: the lockstep barrier. It holds the roll call
//! before tick 0 ([`RollCall`]), then for every tick publishes the bus frame
//! (`Sensors(k)` and the controller frames of `k - 1`), collects every
//! controller's frame of `k`, hands the tick's frames to its observer (the
//! recorder) and steps the plant. In real time it paces the ticks at 1 kHz
//! of wall clock, holds what is late, and keeps the account of misses,
//! losses and rejoins ([`Liveness`]).

use std::cell::Cell;
use std::time::{Duration, Instant};

use bus::lockstep::{Live, Liveness, NetEvent, NetEventKind, RollCall, TickEnd, accept_frame, complete};
use bus::{Announce, BusFrames, DriverCmd, EngineCmd, Frame, HvcCmd, Mg1Cmd, Mg2Cmd, PlantSide, UnitId};
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::calibration::{CalEvent, CalTable, Schedule};
use crate::messages::{Progress, Roster, UnitDown};
use crate::monitor::{Snapshot, Watcher};
use crate::port::{Inbox, Outbox};
use crate::service::{
    ANNOUNCE, BUS, CALIBRATE, DOWN, END_EVENT, MONITOR, PROGRESS, ROSTER, TICK_EVENT, config, frame_topic, listener,
    node, notifier, notify,
};
use crate::settings::{NetSettings, PlantEnd, PlantProbe};
use crate::wait::{sleep_until, terminating, wait_until, wait_until_deadline};
use crate::{NetError, clock};

/// A real-time plant gives every unit at least this long after the bus frame
/// (when the plant itself is late, the deadline may already have passed:
/// that is the plant's lateness, not the units' miss).
pub const MIN_ANSWER_WINDOW: Duration = Duration::from_micros(500);
/// The plant publishes its progress every this many ticks (lockstep).
const PROGRESS_EVERY: u64 = 4096;
/// Real time: often enough that the launcher can say when a unit ended.
const PROGRESS_EVERY_REALTIME: u64 = 100;

/// The five controller frames' inboxes.
struct Frames<S: Service> {
    driver: Inbox<S, DriverCmd>,
    hvc: Inbox<S, HvcCmd>,
    engine: Inbox<S, EngineCmd>,
    mg1: Inbox<S, Mg1Cmd>,
    mg2: Inbox<S, Mg2Cmd>,
}

fn collect_one<S: Service, T: Frame>(
    inbox: &Inbox<S, T>,
    k: u64,
    slot: &mut T,
    got: &mut bool,
    realtime: bool,
) -> Result<(), NetError> {
    while let Some(f) = inbox.next()? {
        if accept_frame(T::NAME, f.tick(), k, *got, realtime)? {
            *slot = f;
            *got = true;
        }
    }
    Ok(())
}

impl<S: Service> Frames<S> {
    fn open(node: &Node<S>) -> Result<Frames<S>, NetError> {
        Ok(Frames {
            driver: Inbox::create(node, &frame_topic::<DriverCmd>(), 8)?,
            hvc: Inbox::create(node, &frame_topic::<HvcCmd>(), 8)?,
            engine: Inbox::create(node, &frame_topic::<EngineCmd>(), 8)?,
            mg1: Inbox::create(node, &frame_topic::<Mg1Cmd>(), 8)?,
            mg2: Inbox::create(node, &frame_topic::<Mg2Cmd>(), 8)?,
        })
    }

    /// Takes the live controllers' frames of tick `k` that are in.
    fn collect(&self, k: u64, row: &mut BusFrames, got: &mut [bool; 5], live: Live, rt: bool) -> Result<(), NetError> {
        if live[0] {
            collect_one(&self.driver, k, &mut row.driver, &mut got[0], rt)?;
        }
        if live[1] {
            collect_one(&self.hvc, k, &mut row.hvc, &mut got[1], rt)?;
        }
        if live[2] {
            collect_one(&self.engine, k, &mut row.engine, &mut got[2], rt)?;
        }
        if live[3] {
            collect_one(&self.mg1, k, &mut row.mg1, &mut got[3], rt)?;
        }
        if live[4] {
            collect_one(&self.mg2, k, &mut row.mg2, &mut got[4], rt)?;
        }
        Ok(())
    }

    fn connect(&self) {
        self.driver.connect();
        self.hvc.connect();
        self.engine.connect();
        self.mg1.connect();
        self.mg2.connect();
    }
}

/// The plant's ports.
struct Ports<S: Service> {
    node: Node<S>,
    announce: Inbox<S, Announce>,
    progress: Outbox<S, Progress>,
    bus: Outbox<S, BusFrames>,
    frames: Frames<S>,
    tick: Notifier<S>,
    done: Listener<S>,
    down: Inbox<S, UnitDown>,
    roster: Inbox<S, Roster>,
    calibrate: Outbox<S, CalEvent>,
    monitor: Outbox<S, Snapshot>,
}

impl<S: Service> Ports<S> {
    fn open(net: &NetSettings) -> Result<Ports<S>, NetError> {
        let node = node::<S>(&config(&net.prefix, &net.root)?, UnitId::Plant.name())?;
        let announce = Inbox::create(&node, &ANNOUNCE, 8)?;
        let progress = Outbox::create(&node, &PROGRESS)?;
        let bus = Outbox::create(&node, &BUS)?;
        let frames = Frames::open(&node)?;
        let tick = notifier::<S>(&node, "tick")?;
        let done = listener::<S>(&node, "done")?;
        let down = Inbox::create(&node, &DOWN, 8)?;
        let roster = Inbox::create(&node, &ROSTER, 2)?;
        let calibrate = Outbox::create(&node, &CALIBRATE)?;
        let monitor = Outbox::create(&node, &MONITOR)?;
        Ok(Ports { node, announce, progress, bus, frames, tick, done, down, roster, calibrate, monitor })
    }

    /// Before tick 0: every live unit announces itself ready, with this
    /// network's interface, within the announce timeout.
    fn roll_call(&self, live: Live, net: &NetSettings) -> Result<RollCall, NetError> {
        let mut roll = RollCall::new(live);
        let t0 = Instant::now();
        loop {
            while let Some(a) = self.announce.next()? {
                roll.hear(&a)?;
            }
            let missing = roll.missing();
            if missing.is_empty() {
                return Ok(roll);
            }
            if terminating(&self.node) {
                return Err(NetError::Terminated);
            }
            if t0.elapsed() > net.announce_timeout {
                return Err(NetError::Stalled(format!(
                    "{} did not announce itself ready within {:.1} s",
                    missing.join(", "),
                    net.announce_timeout.as_secs_f64()
                )));
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Every unit is ready: connected now, so that tick 0 is not the slow one.
    fn connect(&self) {
        self.bus.connect();
        self.calibrate.connect();
        let _ = self.tick.update_connections();
        self.frames.connect();
    }

    /// Up to tick 0: the ports, the roll call, the tap's start (which may
    /// wait for a client), then the launcher stops judging announcements.
    fn start(
        net: &NetSettings,
        live: Live,
        ticks: u64,
        ready: impl FnOnce(),
        tap: &mut dyn Tap,
    ) -> Result<(Ports<S>, RollCall), NetError> {
        let ports = Ports::<S>::open(net)?;
        ready();
        let roll = ports.roll_call(live, net)?;
        ports.connect();
        tap.before_start(&|| terminating(&ports.node))?;
        let _ = ports.progress.send(Progress { tick: 0, ticks_total: ticks });
        Ok((ports, roll))
    }

    /// Tick `k`'s calibrations, sent so that they reach the units before its bus frame.
    fn calibrations(&self, schedule: &mut Schedule, k: u64, due: &mut Vec<CalEvent>) -> Result<(), NetError> {
        schedule.due(k, due);
        for e in due.iter() {
            self.calibrate.send(*e).map_err(|e| NetError::Protocol(format!("a calibration of tick {k}: {e}")))?;
        }
        Ok(())
    }

    /// Real time: sleeps to the tick's deadline, notes how late it woke, and
    /// takes the news between ticks.
    fn pace(&self, l: &mut Liveness, deadline: Instant, roster: &mut Roster, k: u64) -> Result<(), NetError> {
        sleep_until(deadline);
        l.stats.lateness_ns.record(Instant::now().saturating_duration_since(deadline).as_nanos() as u64);
        self.news(l, roster, k)
    }

    /// Real time, between ticks: a unit restarted or swapped in says who it
    /// is; the roster names another process from a tick on; the launcher
    /// saw a unit's process end (lost now, not after its misses).
    fn news(&self, liveness: &mut Liveness, roster: &mut Roster, k: u64) -> Result<(), NetError> {
        while let Some(a) = self.announce.next()? {
            liveness.announced(&a, k);
        }
        if let (Some(r), _) = self.roster.latest()? {
            *roster = r;
        }
        for u in UnitId::CONTROLLERS {
            let i = u.index();
            liveness.hand_over(u, roster.prev_pid[i], roster.pid[i], roster.since_tick[i], k);
        }
        while let Some(d) = self.down.next()? {
            let how = if d.signal != 0 {
                format!("was killed by signal {}", d.signal)
            } else {
                format!("exited with status {}", d.exit_code)
            };
            liveness.down(d.unit, d.pid, &how, k);
        }
        Ok(())
    }
}

/// A tick's collection: which frames are in, and (real time) when.
struct Collection {
    got: Cell<[bool; 5]>,
    arrived_ns: Cell<[u32; 5]>,
}

impl Collection {
    /// Real time: the tick's account once its wait is over (a stall when
    /// no unit has answered for the stall timeout).
    fn end(&self, l: &mut Liveness, k: u64, waived: [bool; 5], net: &NetSettings) -> Result<TickEnd, NetError> {
        let on_time = l.stats.lateness_ns.last().is_some_and(|v| v <= MIN_ANSWER_WINDOW.as_nanos() as u64);
        let end = l.end_tick(k, self.got.get(), self.arrived_ns.get(), on_time);
        let stall = net.stall_timeout.as_secs_f64();
        if end.silent_ticks as f64 * 1e-3 > stall {
            return Err(NetError::Stalled(format!("no {} for {stall:.1} s", self.missing(waived, k))));
        }
        Ok(end)
    }

    fn missing(&self, waived: [bool; 5], k: u64) -> String {
        let g = self.got.get();
        let names: Vec<&str> = (0..5).filter(|&i| !g[i] && !waived[i]).map(|i| UnitId::CONTROLLERS[i].name()).collect();
        format!("frame of tick {k} from {}", names.join(", "))
    }
}

impl PlantProbe {
    /// Room for `n` ticks' timestamps (`None`: no probe).
    fn of(n: usize) -> Option<PlantProbe> {
        (n > 0).then(|| PlantProbe {
            bus_out_ns: Vec::with_capacity(n),
            in_ns: std::array::from_fn(|_| Vec::with_capacity(n)),
            all_in_ns: Vec::with_capacity(n),
        })
    }
}

/// Logs the account's events from the `logged`-th on.
fn log_events(events: &[NetEvent], logged: &mut usize) {
    for e in &events[*logged..] {
        match e.kind {
            NetEventKind::Lost | NetEventKind::Refused => tracing::warn!("{e}"),
            _ => tracing::info!("{e}"),
        }
    }
    *logged = events.len();
}

/// Real time: the last tick lasts its full period too (n ticks take n ms
/// from tick 0's deadline `t0`); the account, and who announced themselves.
fn finish_realtime(l: Liveness, t0: Instant, announcements: &mut Vec<Announce>) -> bus::lockstep::RealtimeStats {
    let (mut stats, later) = l.finish();
    sleep_until(t0 + Duration::from_millis(stats.ticks));
    stats.span_ns = Instant::now().saturating_duration_since(t0).as_nanos() as u64;
    announcements.extend(later);
    stats
}

/// Runs the plant's side: waits for every controller's announcement and
/// checks its interface hash, then holds the lockstep barrier for `ticks`
/// ticks, calling `observe` with every tick's frames (before stepping), and
/// ends the run. `ready` is called once the plant's ports exist (before it
/// waits for the announcements). Returns the announcements.
pub fn run_plant<S: Service, P: PlantSide>(
    plant: &mut P,
    net: &NetSettings,
    ticks: u64,
    ready: impl FnOnce(),
    observe: impl FnMut(&BusFrames) -> Result<(), NetError>,
) -> Result<PlantEnd, NetError> {
    run_plant_with::<S, P>(plant, net, ticks, bus::ALL_LIVE, ready, observe)
}

/// [`run_plant`] with only the controllers marked in `live` (frame order)
/// as processes; the others' frames are whatever
/// [`PlantSide::bus_frame`] puts in the row (a replay: the recorded ones),
/// and a process that announces one of them is refused.
pub fn run_plant_with<S: Service, P: PlantSide>(
    plant: &mut P,
    net: &NetSettings,
    ticks: u64,
    live: Live,
    ready: impl FnOnce(),
    mut observe: impl FnMut(&BusFrames) -> Result<(), NetError>,
) -> Result<PlantEnd, NetError> {
    let extras = PlantExtras { schedule: Schedule::default(), tap: None, names: CalTable::default() };
    run_plant_ext::<S, P>(plant, net, ticks, live, extras, ready, |row, _| observe(row))
}

/// Watches every tick of a run from inside the plant (XCP): what it does
/// must not change what the units see.
pub trait Tap {
    /// Before tick 0, once every unit is in: may hold the start (until a
    /// client is ready). `terminating` says whether the run is being stopped.
    fn before_start(&mut self, terminating: &dyn Fn() -> bool) -> Result<(), NetError>;
    /// Tick `k`'s frames, once recorded. Lockstep: may wait (for a
    /// transmit queue), never drop; real time: never waits.
    fn tick(&mut self, row: &BusFrames, realtime: bool) -> Result<(), NetError>;
}

struct NoTap;

impl Tap for NoTap {
    fn before_start(&mut self, _terminating: &dyn Fn() -> bool) -> Result<(), NetError> {
        Ok(())
    }

    fn tick(&mut self, _row: &BusFrames, _realtime: bool) -> Result<(), NetError> {
        Ok(())
    }
}

/// Whether a run bounded in wall time (`max_wall`) is past it (checked every 64 ticks).
fn out_of_time(net: &NetSettings, k: u64, t_start: Instant) -> bool {
    k.is_multiple_of(64) && net.max_wall.is_some_and(|limit| t_start.elapsed() > limit)
}

/// What a plant may do beyond the lockstep: calibration events (and their
/// names, for the monitor's events) and a tap.
pub struct PlantExtras<'a> {
    pub schedule: Schedule,
    pub tap: Option<&'a mut dyn Tap>,
    pub names: CalTable,
}

/// The plant's side of `launch monitor`: a snapshot now and then.
struct Monitoring {
    watcher: Watcher,
    names: CalTable,
    /// Net events (real time) already told.
    told: usize,
    t_start: Instant,
}

impl Monitoring {
    /// After tick `k`'s frames are recorded: its events, and (on a sampled
    /// tick) the snapshot, with the units' answer times.
    fn after<S: Service>(
        &mut self,
        ports: &Ports<S>,
        row: &BusFrames,
        due: &[CalEvent],
        l: Option<&Liveness>,
        arrived: [u32; 5],
        sampled: bool,
    ) {
        self.watcher.look(row);
        for e in due {
            let c = self.names.entry(e);
            self.watcher.event(format!("tick {}: {}.{} = {}", e.tick, c.unit, c.param, e.value));
        }
        if let Some(l) = l {
            for e in &l.stats.events[self.told.min(l.stats.events.len())..] {
                self.watcher.event(e.to_string());
            }
            self.told = l.stats.events.len();
            self.watcher.snapshot.misses = l.stats.misses;
        }
        if sampled {
            self.publish(ports, row, arrived, false);
        }
    }

    fn publish<S: Service>(&mut self, ports: &Ports<S>, row: &BusFrames, arrived: [u32; 5], last: bool) {
        let wall = self.t_start.elapsed().as_nanos() as u64;
        let mut snap = self.watcher.take(row, wall, arrived);
        snap.lost_bits = row.sensors.net_lost_units_bits;
        snap.final_flag = last as u32;
        // nobody watching, or a watcher gone: the run does not care
        let _ = ports.monitor.send(snap);
    }
}

impl std::fmt::Debug for PlantExtras<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlantExtras")
            .field("schedule", &self.schedule)
            .field("tap", &self.tap.is_some())
            .finish_non_exhaustive()
    }
}

/// [`run_plant_with`] with calibration events (sent to the units before
/// the bus frame of their tick, and handed to `observe` with that tick's
/// frames) and a tap that sees every tick.
pub fn run_plant_ext<S: Service, P: PlantSide>(
    plant: &mut P,
    net: &NetSettings,
    ticks: u64,
    live: Live,
    extras: PlantExtras<'_>,
    ready: impl FnOnce(),
    mut observe: impl FnMut(&BusFrames, &[CalEvent]) -> Result<(), NetError>,
) -> Result<PlantEnd, NetError> {
    let PlantExtras { mut schedule, tap, names } = extras;
    let mut no_tap = NoTap;
    let tap: &mut dyn Tap = match tap {
        Some(t) => t,
        None => &mut no_tap,
    };
    let (ports, roll) = Ports::<S>::start(net, live, ticks, ready, tap)?;
    let mut due: Vec<CalEvent> = Vec::new();
    let probe_n = net.probe_ticks.min(ticks) as usize;
    let mut probe = PlantProbe::of(probe_n);
    let t_start = Instant::now();
    let mut mon = Monitoring { watcher: Watcher::new(ticks, net.realtime), names, told: 0, t_start };
    // real time: tick k starts at t0 + k ms
    let t0 = Instant::now() + Duration::from_millis(2);
    let mut liveness = net.realtime.then(|| Liveness::new(live, net.lost_after_misses, roll.announcements()));
    let progress_every = if net.realtime { PROGRESS_EVERY_REALTIME } else { PROGRESS_EVERY };
    let mut roster = Roster::default();
    let mut logged = 0;
    // what Sensors(k) says about tick k - 1 (real time): frames held, units lost
    let mut net_bits = (0u32, 0u32);
    // row: the frames of tick k; before tick 0 the controller frames are the zero defaults
    let mut row = BusFrames::default();
    // lockstep: the frames not waited for are the controllers that are not live
    let not_live: [bool; 5] = std::array::from_fn(|i| !live[i]);
    for k in 0..ticks {
        if out_of_time(net, k, t_start) {
            break;
        }
        let (probing, sampled) = ((k as usize) < probe_n, mon.watcher.due(k));
        if let Some(l) = liveness.as_mut() {
            ports.pace(l, t0 + Duration::from_millis(k), &mut roster, k)?;
            log_events(&l.stats.events, &mut logged);
        }
        ports.calibrations(&mut schedule, k, &mut due)?;
        // the bus frame: Sensors(k) and the controller frames of k - 1 (still in `row`)
        plant.bus_frame(&mut row);
        if liveness.is_some() {
            (row.sensors.net_held_units_bits, row.sensors.net_lost_units_bits) = net_bits;
        }
        if probing && let Some(p) = probe.as_mut() {
            p.bus_out_ns.push(clock::monotonic_ns());
        }
        ports.bus.send(row).map_err(|e| NetError::Protocol(format!("the bus frame of tick {k}: {e}")))?;
        let sent = Instant::now();
        notify(&ports.tick, TICK_EVENT, "tick")?;
        // which frames of k are in; not waited for: controllers that are not
        // live, and (real time) lost ones, whose frames are still taken until the deadline
        let (waived, rejoinable) = match &liveness {
            Some(l) => (l.waived(), l.rejoinable()),
            None => (not_live, [false; 5]),
        };
        let nominal = t0 + Duration::from_millis(k + 1);
        let c = Collection { got: Cell::new([false; 5]), arrived_ns: Cell::new([0; 5]) };
        let realtime = liveness.is_some();
        let mut poll = || -> Result<bool, NetError> {
            let before = c.got.get();
            let mut g = before;
            ports.frames.collect(k, &mut row, &mut g, live, realtime)?;
            c.got.set(g);
            // a lost unit may rejoin: its frame is waited for until the
            // tick's deadline (no longer: a late plant catching up gives it nothing)
            let all = complete(g, waived, rejoinable, realtime && Instant::now() >= nominal);
            if g != before {
                let fresh = |i: usize| g[i] && !before[i];
                if realtime || sampled {
                    let dt = sent.elapsed().as_nanos().min(u32::MAX as u128) as u32;
                    c.arrived_ns.set(std::array::from_fn(|i| if fresh(i) { dt } else { c.arrived_ns.get()[i] }));
                }
                if probing && let Some(p) = probe.as_mut() {
                    let now = clock::monotonic_ns();
                    (0..5).filter(|&i| fresh(i)).for_each(|i| p.in_ns[i].push(now));
                    if all {
                        p.all_in_ns.push(now);
                    }
                }
            }
            Ok(all)
        };
        match liveness.as_mut() {
            None => {
                wait_until(&ports.node, &ports.done, &net.wait, net.stall_timeout, poll, || c.missing(waived, k))?;
            }
            Some(l) => {
                // until the next tick's deadline (and at least the answer
                // window); what is not in by then is held
                wait_until_deadline(&ports.node, &ports.done, nominal.max(sent + MIN_ANSWER_WINDOW), &mut poll)?;
                let end = c.end(l, k, waived, net)?;
                log_events(&l.stats.events, &mut logged);
                plant.safe_state(&mut row, end.lost);
                net_bits = (end.held_bits, (0..5).filter(|&i| end.lost[i]).fold(0, |b, i| b | 1 << i));
            }
        }
        observe(&row, &due)?;
        tap.tick(&row, liveness.is_some())?;
        mon.after(&ports, &row, &due, liveness.as_ref(), c.arrived_ns.get(), sampled);
        plant.step(&row);
        if (k + 1) % progress_every == 0 {
            let _ = ports.progress.send(Progress { tick: k + 1, ticks_total: ticks });
            if terminating(&ports.node) {
                return Err(NetError::Terminated);
            }
        }
    }
    mon.publish(&ports, &row, [0; 5], true);
    let mut announcements = roll.announcements();
    let realtime = liveness.map(|l| finish_realtime(l, t0, &mut announcements));
    let _ = ports.progress.send(Progress { tick: ticks, ticks_total: ticks });
    notify(&ports.tick, END_EVENT, "tick")?;
    Ok(PlantEnd { announcements, probe, realtime })
}
