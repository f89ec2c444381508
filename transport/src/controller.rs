//! The controller runner: binds a [`Controller`] to a run. It announces the
//! unit (and keeps announcing until tick 0), then on every bus frame steps
//! the controller and publishes its frame, until the plant ends the run.

use std::time::{Duration, Instant};

use bus::lockstep::check_bus_frame;
use bus::{Announce, BusFrames, Controller, Frame, UnitId};
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use bus::CalEvent;
use bus::calibration;

use crate::messages::Roster;
use crate::port::{Inbox, Outbox};
use crate::run::FaultSpec;
use crate::service::{
    ANNOUNCE, BUS, CALIBRATE, ROSTER, TICK_EVENT, config, frame_topic, listener, node, notifier, notify, setup,
};
use crate::settings::{ControllerEnd, ControllerProbe, NetSettings};
use crate::speaker::{Speaker, Voice};
use crate::wait::{Waited, sleep_until, terminating, wait_until};
use crate::{NetError, clock};

/// How often a unit repeats its announcement until tick 0.
const ANNOUNCE_EVERY: Duration = Duration::from_millis(100);
/// How often a running loop checks for a termination request.
const TERMINATION_CHECK_EVERY: u64 = 1024;

/// A controller's ports.
struct Ports<S: Service, O: Frame> {
    node: Node<S>,
    announce: Outbox<S, Announce>,
    bus: Inbox<S, BusFrames>,
    out: Outbox<S, O>,
    tick: Listener<S>,
    done: Notifier<S>,
    /// Real time: who speaks for the unit.
    roster: Option<Inbox<S, Roster>>,
    calibrate: Inbox<S, CalEvent>,
}

impl<S: Service, O: Frame> Ports<S, O> {
    /// Announces the unit, then opens its ports and announces it ready. The
    /// announcement goes out first, so that a unit of another build can
    /// still say who it is before its frame services refuse it (it keeps
    /// announcing for a moment then, so the plant hears it).
    fn open(unit: UnitId, net: &NetSettings, identity: &mut Announce) -> Result<Ports<S, O>, NetError> {
        let node = node::<S>(&config(&net.prefix, &net.root)?, unit.name())?;
        let announce = Outbox::create(&node, &ANNOUNCE)?;
        announce.send(*identity).map_err(|e| setup("announcing", e))?;
        let ports = (|| -> Result<_, NetError> {
            let bus = Inbox::create(&node, &BUS, 8)?;
            let out = Outbox::create(&node, &frame_topic::<O>())?;
            let tick = listener::<S>(&node, "tick")?;
            let done = notifier::<S>(&node, "done")?;
            Ok((bus, out, tick, done))
        })();
        let (bus, out, tick, done) = match ports {
            Ok(p) => p,
            Err(e) => {
                let t0 = Instant::now();
                while t0.elapsed() < Duration::from_secs(1) {
                    let _ = announce.send(*identity);
                    std::thread::sleep(ANNOUNCE_EVERY);
                }
                return Err(e);
            }
        };
        // connected now, so that the first frames are not the slow ones
        out.connect();
        bus.connect();
        let _ = done.update_connections();
        identity.state = Announce::READY;
        announce.send(*identity).map_err(|e| setup("announcing", e))?;
        let roster = if net.realtime { Some(Inbox::create(&node, &ROSTER, 2)?) } else { None };
        let calibrate = Inbox::create(&node, &CALIBRATE, calibration::BUFFER)?;
        Ok(Ports { node, announce, bus, out, tick, done, roster, calibrate })
    }

    fn connect_out(&self) {
        self.out.connect();
        let _ = self.done.update_connections();
    }
}

/// The faults a controller injects into its own part of the network.
struct Faults {
    spec: FaultSpec,
    frozen: bool,
}

impl Faults {
    /// Before stepping tick `k`: a kill or a freeze that falls due.
    fn before_step(&mut self, unit: UnitId, k: u64) {
        if self.spec.kill_at_tick.is_some_and(|t| k >= t) {
            tracing::warn!("killing itself at tick {k} (fault injection: kill_at_tick)");
            let _ = nix::sys::signal::raise(nix::sys::signal::Signal::SIGKILL);
        }
        if !self.frozen && self.spec.freeze_at_tick.is_some_and(|t| k >= t) {
            self.frozen = true;
            tracing::warn!("{} freezing for {} ms at tick {k} (fault injection)", unit.name(), self.spec.freeze_ms);
            // then the frame of k goes out late (a real-time plant drops it),
            // and the next wait takes the newest bus frame
            std::thread::sleep(Duration::from_millis(self.spec.freeze_ms));
        }
    }

    /// After stepping: the frame is held back this long.
    fn after_step(&self) {
        if self.spec.delay_us > 0 {
            sleep_until(Instant::now() + Duration::from_micros(self.spec.delay_us));
        }
    }
}

/// Runs a controller in a network: announces it, then steps it once per
/// tick until the plant ends the run. Returns when the run is over.
pub fn run_controller<S: Service, C: Controller>(
    ctl: &mut C,
    net: &NetSettings,
    identity: &Announce,
) -> Result<ControllerEnd, NetError> {
    let mut identity = *identity;
    let p = Ports::<S, C::Output>::open(C::UNIT, net, &mut identity)?;
    let mut speaker = Speaker::new(C::UNIT, identity.pid, net.wait_to_be_named);
    let mut roster = Roster::default();
    let mut faults = Faults { spec: net.fault, frozen: false };
    let probe_n = net.probe_ticks as usize;
    let mut probe = (probe_n > 0)
        .then(|| ControllerProbe { bus_in_ns: Vec::with_capacity(probe_n), out_ns: Vec::with_capacity(probe_n) });
    let mut k: u64 = 0;
    let mut calibrations: Vec<CalEvent> = Vec::new();
    let mut last_announce = Instant::now();
    let start = Instant::now();
    loop {
        // the bus frame of k; before tick 0, keep announcing until the plant starts
        let mut frame: Option<BusFrames> = None;
        let stall = if k == 0 { net.announce_timeout + net.stall_timeout + net.start_hold } else { net.stall_timeout };
        let waited = wait_until(&p.node, &p.tick, &net.wait, stall, || {
            if k == 0 && last_announce.elapsed() >= ANNOUNCE_EVERY {
                let _ = p.announce.send(identity);
                last_announce = Instant::now();
            }
            let (f, n) = p.bus.latest()?;
            if let Some(f) = f {
                if let Some(p) = probe.as_mut()
                    && p.bus_in_ns.len() < probe_n
                {
                    p.bus_in_ns.push(clock::monotonic_ns());
                }
                // real time: the newest bus frame (a late unit skips the ticks it missed)
                check_bus_frame(&f, k, n, net.realtime)?;
                frame = Some(f);
            }
            Ok(frame.is_some())
        })?;
        let Some(f) = frame else {
            return match waited {
                Waited::End => Ok(ControllerEnd { ticks: k, probe }),
                Waited::Stalled(after) => Err(NetError::Stalled(format!(
                    "no bus frame of tick {k} (after {:.1} s) for {:.1} s",
                    start.elapsed().as_secs_f64(),
                    after.as_secs_f64()
                ))),
                Waited::Ready => Err(NetError::Protocol("woke without a frame".into())),
            };
        };
        k = f.sensors.tick;
        // the plant sent tick k's calibrations before its bus frame
        while let Some(e) = p.calibrate.next()? {
            calibrations.push(e);
        }
        if !calibrations.is_empty() {
            calibration::apply(ctl, &mut calibrations, k)
                .map_err(|e| NetError::Protocol(format!("refusing a calibration at tick {k}: {e}")))?;
        }
        faults.before_step(C::UNIT, k);
        let mine = ctl.step(&f.inputs(&f.sensors));
        faults.after_step();
        if let Some(p) = probe.as_mut()
            && p.out_ns.len() < probe_n
        {
            p.out_ns.push(clock::monotonic_ns());
        }
        if let Some(r) = &p.roster
            && let (Some(latest), _) = r.latest()?
        {
            roster = latest;
        }
        match if p.roster.is_some() { speaker.voice(&roster, k) } else { Voice::Speak } {
            Voice::Leave => {
                let (i, since) = (C::UNIT.index(), roster.since_tick[C::UNIT.index()]);
                tracing::info!("replaced by pid {} from tick {since}; leaving", roster.pid[i]);
                clock::set_idle_priority();
                return Ok(ControllerEnd { ticks: k, probe });
            }
            // not named: it steps in the shadow of the unit that speaks,
            // connected before its first frame, so that one is not late
            Voice::Silent => p.connect_out(),
            Voice::Speak if !faults.spec.drops(k) => {
                speaker.spoke();
                p.out.send(mine)?;
                notify(&p.done, TICK_EVENT, "done")?;
            }
            Voice::Speak => {}
        }
        k += 1;
        if k.is_multiple_of(TERMINATION_CHECK_EVERY) && terminating(&p.node) {
            return Err(NetError::Terminated);
        }
    }
}
