//! The plant's side of a run: the lockstep barrier. It holds the roll call
//! before tick 0 ([`RollCall`]), then for every tick publishes the bus frame
//! (`Sensors(k)` and the controller frames of `k - 1`), collects every
//! controller's frame of `k`, hands the tick to its observers (the
//! recorder, XCP, the monitor's snapshots, the rows for the desk, the
//! probe) and steps the plant. How the
//! ticks are paced, and what a frame that is not in means, is the pace's:
//! lockstep waits for every frame; real time (`pace`) keeps the deadlines
//! and the account of misses, losses and rejoins. The ports are `ports`'.

mod pace;
mod ports;

use std::time::Instant;

use bus::calibration::{CalTable, Schedule};
use bus::lockstep::{Live, complete};
use bus::{BusFrames, CalEvent, PerUnit, PlantSide};
use iceoryx2::prelude::*;

use crate::messages::{FrameOverride, Progress};
use crate::monitor::Monitor;
use crate::observe::{Observer, Probe, Tick, Timing};
use crate::service::{END_EVENT, notify};
use crate::settings::{NetSettings, PlantEnd};
use crate::stream::Streamer;
use crate::wait::{Waited, terminating, wait_until};
use crate::{NetError, clock};
use pace::Realtime;
pub use ports::MIN_ANSWER_WINDOW;
use ports::{Arrivals, Ports};

/// The plant publishes its progress every this many ticks (lockstep).
const PROGRESS_EVERY: u64 = 4096;
/// Real time: often enough that the launcher can say when a unit ended.
const PROGRESS_EVERY_REALTIME: u64 = 100;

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
    let mut streamer = Streamer::open(&ports.node, net.realtime, net.rows_hold)?;
    let mut monitor = Monitor::open(&ports.node, ticks, net.realtime, names.clone())?;
    let mut probe = (net.probe_ticks > 0).then(|| Probe::new(net.probe_ticks.min(ticks)));
    let mut all: Vec<&mut dyn Observer> = Vec::with_capacity(observers.len() + 2);
    for o in observers.iter_mut() {
        all.push(&mut **o);
    }
    all.push(&mut monitor);
    all.push(&mut streamer);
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
    let mut overridden: Vec<FrameOverride> = Vec::new();
    // row: the frames of tick k; before tick 0 the controller frames are the zero defaults
    let mut row = BusFrames::default();
    for k in 0..ticks {
        if out_of_time(net, k, t_start) {
            break;
        }
        if let Some(rt) = pace.as_mut() {
            rt.before_tick(&ports, k)?;
        }
        ports.calibrations(&mut schedule, &names, k, &mut due)?;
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
        ports.overrides(&mut row, &mut overridden)?;
        let t = Tick {
            k,
            row: &row,
            calibrations: &due,
            overrides: &overridden,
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
