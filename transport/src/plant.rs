//! The plant's side of a run: the lockstep barrier. It holds the roll call
//! before tick 0 ([`RollCall`]), then for every tick publishes the bus frame
//! (`Sensors(k)` and the controller frames of `k - 1`), collects every
//! controller's frame of `k`, hands the tick to its observers (the
//! recorder, XCP, the monitor, the probe) and steps the plant. How the
//! ticks are paced, and what a frame that is not in means, is the pace's:
//! lockstep waits for every frame; real time ([`crate::pace`]) keeps the
//! deadlines and the account of misses, losses and rejoins.

use std::time::{Duration, Instant};

use bus::calibration::{CalTable, Schedule};
use bus::lockstep::{Live, RollCall, accept_frame, complete};
use bus::{
    Announce, BusFrames, CalEvent, DriverCmd, EngineCmd, Frame, HvcCmd, Mg1Cmd, Mg2Cmd, PerUnit, PlantSide, UnitId,
};
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::messages::{Progress, Roster, UnitDown};
use crate::monitor::Monitor;
use crate::observe::{Observer, Probe, Tick, Timing};
use crate::pace::Realtime;
use crate::port::{Inbox, Outbox};
use crate::service::{
    ANNOUNCE, BUS, CALIBRATE, DOWN, END_EVENT, PROGRESS, ROSTER, TICK_EVENT, config, frame_topic, listener, node,
    notifier, notify,
};
use crate::settings::{NetSettings, PlantEnd};
use crate::wait::{Waited, terminating, wait_until};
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
pub(crate) struct Frames<S: Service> {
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

    /// Takes unit `u`'s frames of tick `k` that are in.
    fn collect_unit(&self, u: UnitId, k: u64, row: &mut BusFrames, got: &mut bool, rt: bool) -> Result<(), NetError> {
        match u {
            UnitId::Plant => Ok(()),
            UnitId::Driver => collect_one(&self.driver, k, &mut row.driver, got, rt),
            UnitId::HvcEcu => collect_one(&self.hvc, k, &mut row.hvc, got, rt),
            UnitId::EngineEcu => collect_one(&self.engine, k, &mut row.engine, got, rt),
            UnitId::Mg1Ecu => collect_one(&self.mg1, k, &mut row.mg1, got, rt),
            UnitId::Mg2Ecu => collect_one(&self.mg2, k, &mut row.mg2, got, rt),
        }
    }

    /// Takes the live controllers' frames of tick `k` that are in.
    pub(crate) fn collect(
        &self,
        k: u64,
        row: &mut BusFrames,
        got: &mut PerUnit<bool>,
        live: &Live,
        rt: bool,
    ) -> Result<(), NetError> {
        for u in UnitId::CONTROLLERS.into_iter().filter(|&u| live[u]) {
            self.collect_unit(u, k, row, &mut got[u], rt)?;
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
pub(crate) struct Ports<S: Service> {
    pub node: Node<S>,
    pub announce: Inbox<S, Announce>,
    progress: Outbox<S, Progress>,
    bus: Outbox<S, BusFrames>,
    pub frames: Frames<S>,
    tick: Notifier<S>,
    pub done: Listener<S>,
    pub down: Inbox<S, UnitDown>,
    pub roster: Inbox<S, Roster>,
    calibrate: Outbox<S, CalEvent>,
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
        Ok(Ports { node, announce, progress, bus, frames, tick, done, down, roster, calibrate })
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

    /// Tick `k`'s calibrations, sent so that they reach the units before its bus frame.
    fn calibrations(&self, schedule: &mut Schedule, k: u64, due: &mut Vec<CalEvent>) -> Result<(), NetError> {
        schedule.due(k, due);
        for e in due.iter() {
            self.calibrate.send(*e).map_err(|e| NetError::Protocol(format!("a calibration of tick {k}: {e}")))?;
        }
        Ok(())
    }

    /// Publishes the bus frame of tick `k` and wakes the units.
    fn send_bus(&self, row: &BusFrames, k: u64) -> Result<(), NetError> {
        self.bus.send(*row).map_err(|e| NetError::Protocol(format!("the bus frame of tick {k}: {e}")))?;
        notify(&self.tick, TICK_EVENT, "tick")
    }
}

/// What a tick's collection saw of the frames: which are in, and (when
/// asked for) when each came.
pub(crate) struct Arrivals<'t> {
    pub got: PerUnit<bool>,
    timing: Option<&'t mut Timing>,
}

impl<'t> Arrivals<'t> {
    pub(crate) fn new(timing: Option<&'t mut Timing>) -> Arrivals<'t> {
        Arrivals { got: PerUnit::default(), timing }
    }

    /// After a poll: the frames that are new since `before`, and whether the tick is complete.
    pub(crate) fn note(&mut self, before: &PerUnit<bool>, complete: bool) {
        let Some(t) = self.timing.as_deref_mut() else { return };
        if self.got == *before {
            return;
        }
        let now = clock::monotonic_ns();
        for u in UnitId::CONTROLLERS.into_iter().filter(|&u| self.got[u] && !before[u]) {
            t.in_ns[u] = now;
        }
        if complete && t.all_in_ns == 0 {
            t.all_in_ns = now;
        }
    }

    /// "frame of tick k from driver, mg2_ecu": what is neither in nor waived.
    pub(crate) fn missing(&self, waived: &PerUnit<bool>, k: u64) -> String {
        let names: Vec<&str> =
            UnitId::CONTROLLERS.iter().filter(|&&u| !self.got[u] && !waived[u]).map(|u| u.name()).collect();
        format!("frame of tick {k} from {}", names.join(", "))
    }
}

/// Lockstep: waits for every live controller's frame of tick `k`.
fn collect_lockstep<S: Service>(
    ports: &Ports<S>,
    net: &NetSettings,
    live: &Live,
    k: u64,
    row: &mut BusFrames,
    arrivals: &mut Arrivals<'_>,
) -> Result<(), NetError> {
    // not waited for: the controllers that are not live
    let waived = live.map(|_, l| !l);
    let none = PerUnit::default();
    let poll = || -> Result<bool, NetError> {
        let before = arrivals.got;
        ports.frames.collect(k, row, &mut arrivals.got, live, false)?;
        let all = complete(&arrivals.got, &waived, &none, false);
        arrivals.note(&before, all);
        Ok(all)
    };
    match wait_until(&ports.node, &ports.done, &net.wait, net.stall_timeout, poll)? {
        Waited::Stalled(after) => {
            Err(NetError::Stalled(format!("no {} for {:.1} s", arrivals.missing(&waived, k), after.as_secs_f64())))
        }
        _ => Ok(()),
    }
}

/// Whether a run bounded in wall time (`max_wall`) is past it (checked every 64 ticks).
fn out_of_time(net: &NetSettings, k: u64, t_start: Instant) -> bool {
    k.is_multiple_of(64) && net.max_wall.is_some_and(|limit| t_start.elapsed() > limit)
}

/// What the plant's side of a run does: its ticks, which controllers run
/// as processes, the calibration events, and who watches.
pub struct PlantRun<'a> {
    pub ticks: u64,
    /// The controllers that run as processes; the others' frames are
    /// whatever [`PlantSide::bus_frame`] puts in the row (a replay: the
    /// recorded ones), and a process that announces one of them is refused.
    pub live: Live,
    /// Calibration events: planned ones at their ticks, live ones at the next boundary.
    pub schedule: Schedule,
    /// The run's characteristics (the monitor names the events by them).
    pub names: CalTable,
    /// Called in order with every tick, after the transport's own (the
    /// probe, the monitor's snapshots).
    pub observers: Vec<&'a mut dyn Observer>,
}

impl std::fmt::Debug for PlantRun<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlantRun")
            .field("ticks", &self.ticks)
            .field("live", &self.live)
            .field("observers", &self.observers.len())
            .finish_non_exhaustive()
    }
}

impl<'a> PlantRun<'a> {
    /// `ticks` with every controller live, no calibration, no observer.
    pub fn new(ticks: u64) -> PlantRun<'a> {
        PlantRun {
            ticks,
            live: bus::ALL_LIVE,
            schedule: Schedule::default(),
            names: CalTable::default(),
            observers: Vec::new(),
        }
    }
}

/// Runs the plant's side: opens its ports (then calls `ready`), holds the
/// roll call, lets the observers hold the start, then holds the barrier
/// for every tick and ends the run. Returns the announcements, the probe
/// and (real time) the account.
pub fn run_plant<S: Service, P: PlantSide>(
    plant: &mut P,
    net: &NetSettings,
    run: PlantRun<'_>,
    ready: impl FnOnce(),
) -> Result<PlantEnd, NetError> {
    let PlantRun { ticks, live, mut schedule, names, mut observers } = run;
    let ports = Ports::<S>::open(net)?;
    ready();
    let roll = ports.roll_call(live, net)?;
    ports.connect();
    let mut monitor = Monitor::open(&ports.node, ticks, net.realtime, names)?;
    let mut probe = (net.probe_ticks > 0).then(|| Probe::new(net.probe_ticks.min(ticks)));
    let mut all: Vec<&mut dyn Observer> = Vec::with_capacity(observers.len() + 2);
    for o in observers.iter_mut() {
        all.push(&mut **o);
    }
    all.push(&mut monitor);
    if let Some(p) = probe.as_mut() {
        all.push(p);
    }
    for o in all.iter_mut() {
        o.before_start(&|| terminating(&ports.node))?;
    }
    let _ = ports.progress.send(Progress { tick: 0, ticks_total: ticks });
    let mut pace = net.realtime.then(|| Realtime::new(live, net, roll.announcements()));
    let progress_every = if net.realtime { PROGRESS_EVERY_REALTIME } else { PROGRESS_EVERY };
    let t_start = Instant::now();
    let mut due: Vec<CalEvent> = Vec::new();
    // row: the frames of tick k; before tick 0 the controller frames are the zero defaults
    let mut row = BusFrames::default();
    for k in 0..ticks {
        if out_of_time(net, k, t_start) {
            break;
        }
        if let Some(rt) = pace.as_mut() {
            rt.before_tick(&ports, k)?;
        }
        ports.calibrations(&mut schedule, k, &mut due)?;
        // the bus frame: Sensors(k) and the controller frames of k - 1 (still in `row`)
        plant.bus_frame(&mut row);
        if let Some(rt) = pace.as_ref() {
            rt.stamp(&mut row.sensors);
        }
        let mut timing = all.iter().any(|o| o.wants_timing(k)).then(Timing::default);
        if let Some(t) = timing.as_mut() {
            t.bus_out_ns = clock::monotonic_ns();
        }
        ports.send_bus(&row, k)?;
        let sent = Instant::now();
        let mut arrivals = Arrivals::new(timing.as_mut());
        match pace.as_mut() {
            None => collect_lockstep(&ports, net, &live, k, &mut row, &mut arrivals)?,
            Some(rt) => {
                let lost = rt.collect(&ports, k, sent, &mut row, &mut arrivals)?;
                plant.safe_state(&mut row, &lost);
            }
        }
        let t = Tick {
            k,
            row: &row,
            calibrations: &due,
            realtime: pace.is_some(),
            account: pace.as_ref().map(|rt| rt.account()),
            timing: timing.as_ref(),
        };
        for o in all.iter_mut() {
            o.tick(&t)?;
        }
        plant.step(&row);
        if (k + 1) % progress_every == 0 {
            let _ = ports.progress.send(Progress { tick: k + 1, ticks_total: ticks });
            if terminating(&ports.node) {
                return Err(NetError::Terminated);
            }
        }
    }
    for o in all.iter_mut() {
        o.finish(&row);
    }
    drop(all);
    let mut announcements = roll.announcements();
    let realtime = pace.map(|rt| rt.finish(&mut announcements));
    let _ = ports.progress.send(Progress { tick: ticks, ticks_total: ticks });
    notify(&ports.tick, END_EVENT, "tick")?;
    Ok(PlantEnd { announcements, probe: probe.map(|p| p.probe), realtime })
}
