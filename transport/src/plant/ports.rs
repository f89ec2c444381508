//! The plant's ports: the five controller frames' inboxes, the bus, the
//! events and the launcher's news; and what a tick's collection saw.

use std::time::{Duration, Instant};

use bus::calibration::{CalTable, Schedule};
use bus::lockstep::{Live, RollCall, accept_frame};
use bus::{Announce, BusFrames, CalEvent, DriverCmd, EngineCmd, Frame, HvcCmd, Mg1Cmd, Mg2Cmd, PerUnit, UnitId};
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use crate::messages::{FrameOverride, Progress, Roster, UnitDown};
use crate::observe::Timing;
use crate::port::{Inbox, Outbox};
use crate::service::{
    ANNOUNCE, BUS, CALIBRATE, CALIBRATE_IN, DOWN, OVERRIDE_BUFFER, OVERRIDE_IN, PROGRESS, ROSTER, TICK_EVENT, config,
    frame_topic, listener, node, notifier, notify,
};
use crate::settings::NetSettings;
use crate::wait::terminating;
use crate::{NetError, clock};

/// A real-time plant gives every unit at least this long after the bus frame
/// (when the plant itself is late, the deadline may already have passed:
/// that is the plant's lateness, not the units' miss).
pub const MIN_ANSWER_WINDOW: Duration = Duration::from_micros(500);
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
    pub progress: Outbox<S, Progress>,
    bus: Outbox<S, BusFrames>,
    pub frames: Frames<S>,
    pub tick: Notifier<S>,
    pub done: Listener<S>,
    pub down: Inbox<S, UnitDown>,
    pub roster: Inbox<S, Roster>,
    calibrate: Outbox<S, CalEvent>,
    /// The views' calibrations (the desk's), checked and scheduled here.
    calibrate_in: Inbox<S, CalEvent>,
    /// Frame fields a CAN client sent, applied at the next tick.
    override_in: Inbox<S, FrameOverride>,
}

impl<S: Service> Ports<S> {
    pub fn open(net: &NetSettings) -> Result<Ports<S>, NetError> {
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
        let calibrate_in = Inbox::create(&node, &CALIBRATE_IN, bus::calibration::BUFFER)?;
        let override_in = Inbox::create(&node, &OVERRIDE_IN, OVERRIDE_BUFFER)?;
        Ok(Ports {
            node,
            announce,
            progress,
            bus,
            frames,
            tick,
            done,
            down,
            roster,
            calibrate,
            calibrate_in,
            override_in,
        })
    }

    /// Before tick 0: every live unit announces itself ready, with this
    /// network's interface, within the announce timeout.
    pub fn roll_call(&self, live: Live, net: &NetSettings) -> Result<RollCall, NetError> {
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
    pub fn connect(&self) {
        self.bus.connect();
        self.calibrate.connect();
        let _ = self.tick.update_connections();
        self.frames.connect();
    }

    /// Tick `k`'s calibrations, sent so that they reach the units before
    /// its bus frame: the schedule's, and those a view asked for since the
    /// last tick (checked against the run's characteristics: one that does
    /// not fit them is dropped and logged, the run goes on).
    pub fn calibrations(
        &self,
        schedule: &mut Schedule,
        table: &CalTable,
        k: u64,
        due: &mut Vec<CalEvent>,
    ) -> Result<(), NetError> {
        while let Some(e) = self.calibrate_in.next()? {
            match table.check_event(&e) {
                Ok(_) if schedule.push_live(e) => {}
                Ok(c) => tracing::warn!("a view's calibration of {} dropped: too many waiting", c.full_name()),
                Err(why) => tracing::warn!("a view's calibration refused: {why}"),
            }
        }
        schedule.due(k, due);
        for e in due.iter() {
            self.calibrate.send(*e).map_err(|e| NetError::Protocol(format!("a calibration of tick {k}: {e}")))?;
        }
        Ok(())
    }

    /// The overrides a CAN client sent since the last tick, set in `row` (the controllers' frames of this tick)
    /// and kept in `applied`; one for the sensors or no frame is dropped and logged.
    pub fn overrides(&self, row: &mut BusFrames, applied: &mut Vec<FrameOverride>) -> Result<(), NetError> {
        applied.clear();
        while let Some(o) = self.override_in.next()? {
            if row.set_fields(o.frame_index as usize, o.fields_mask & !1, &o.values) {
                applied.push(o);
            } else {
                tracing::warn!(
                    "an override of frame {} (CAN 0x{:x}) refused: not a controller's frame",
                    o.frame_index,
                    o.can_id
                );
            }
        }
        Ok(())
    }

    /// Publishes the bus frame of tick `k` and wakes the units.
    pub fn send_bus(&self, row: &BusFrames, k: u64) -> Result<(), NetError> {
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
