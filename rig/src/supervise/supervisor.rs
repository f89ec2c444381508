//! The launcher's watch over a running network, as a state machine:
//!
//! - starting: the plant is started and says `ready` once its ports exist;
//!   then the five controllers are started;
//! - announcing: before tick 0, every controller must announce the unit it
//!   was started as, with this network's interface, within the announce
//!   timeout;
//! - ticking: from the plant's first progress report; a controller that ends
//!   ends the run (lockstep) or is lost, and restarted where the network
//!   says so (real time); `launch swap` requests are served;
//! - ending: the plant has finished; the controllers follow it out.
//!
//! In every state a unit that ends out of turn ends the run with a message
//! naming it, its exit status and the last lines of its stderr, and
//! Ctrl-C/SIGTERM stops every unit.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use bus::{Announce, UnitId};
use indicatif::ProgressBar;
use transport::Ipc;
use transport::messages::{Progress, UnitDown};
use transport::port::{Endpoint, Inbox, Outbox};
use transport::service::{ANNOUNCE, DOWN, PROGRESS};
use unit_main::{EXIT_INPUT, EXIT_REFUSED, EXIT_TERMINATED};

use super::announce::{Unit, check_announcements};
use super::child::{Child, Spawn, Start, describe, stop_all};
use super::plan::UnitBinary;
use super::swap::Swapper;
use crate::failure::Failure;
use crate::network::Restart;
use crate::spec::{Output, RunSpec};

/// How long the plant may take to say `ready`.
const READY_TIMEOUT: Duration = Duration::from_secs(10);
/// How long the controllers may take to leave after the plant has finished.
const LEAVE_TIMEOUT: Duration = Duration::from_secs(3);
/// How long the launcher gives the plant's account of a controller's end.
const PLANT_ACCOUNT_WAIT: Duration = Duration::from_millis(1500);
/// How often the launcher looks.
const POLL: Duration = Duration::from_millis(10);

/// Where a run's files and resources are.
#[derive(Debug)]
pub(super) struct Paths<'a> {
    pub run_file: &'a Path,
    pub logs: &'a Path,
    pub prefix: &'a str,
    pub root: &'a Path,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Announcing,
    Ticking,
    Ending,
}

/// What a look at the run found.
enum Next {
    Stay,
    To(Phase),
    Done(Result<(), Failure>),
}

/// The launcher's ports on the run: it listens to the announcements too
/// (opened before the controllers start), and watches the plant's progress.
struct LauncherPorts {
    endpoint: Endpoint<Ipc>,
    progress: Inbox<Ipc, Progress>,
    announcements: Inbox<Ipc, Announce>,
    down: Option<Outbox<Ipc, UnitDown>>,
}

impl LauncherPorts {
    fn open(spec: &RunSpec, paths: &Paths<'_>) -> Result<LauncherPorts, transport::NetError> {
        let endpoint = Endpoint::<Ipc>::open(paths.prefix, paths.root, "launch")?;
        let progress = endpoint.inbox(&PROGRESS)?;
        let announcements = endpoint.inbox(&ANNOUNCE)?;
        let down = if spec.realtime { Some(endpoint.outbox(&DOWN)?) } else { None };
        Ok(LauncherPorts { endpoint, progress, announcements, down })
    }
}

struct Supervisor<'a> {
    spec: &'a RunSpec,
    stop: &'a AtomicBool,
    paths: &'a Paths<'a>,
    /// The plant first, then the controllers.
    units: Vec<Unit>,
    _endpoint: Endpoint<Ipc>,
    progress: Inbox<Ipc, Progress>,
    announcements: Inbox<Ipc, Announce>,
    /// Real time: tells the plant of a unit whose process ended.
    down: Option<Outbox<Ipc, UnitDown>>,
    swapper: Option<Swapper>,
    bar: ProgressBar,
    started: Instant,
    last_tick: u64,
}

/// Starts the units and watches them until the run ends; every unit is
/// stopped on the way out.
pub(super) fn supervise(
    spec: &RunSpec,
    out: &Output,
    stop: &Arc<AtomicBool>,
    binaries: &[UnitBinary],
    paths: &Paths<'_>,
) -> Result<(), Failure> {
    let mut plant = start_plant(&binaries[0], paths, stop)?;
    let ports = match LauncherPorts::open(spec, paths) {
        Ok(p) => p,
        Err(e) => {
            plant.stop();
            return Err(Failure::runtime(format!("connecting the launcher to the run: {e}")));
        }
    };
    let mut s = Supervisor::new(spec, out, stop, paths, plant, ports);
    let outcome = s.start_controllers(&binaries[1..]).and_then(|()| s.watch());
    s.bar.finish_and_clear();
    let pending = s.swapper.as_mut().and_then(|w| w.take_pending());
    stop_all(s.units.iter_mut().map(|u| &mut u.proc).chain(pending.map(|u| u.proc).as_mut()));
    outcome
}

/// Starting: the plant first (it owns the barrier) until it says its ports exist.
fn start_plant(b: &UnitBinary, paths: &Paths<'_>, stop: &AtomicBool) -> Result<Child, Failure> {
    let log = paths.logs.join("plant.log");
    let mut spawn = Spawn::unit(b.unit.name(), &b.binary, &b.args, paths.run_file, &log, Start::First);
    spawn.stdout = std::process::Stdio::piped();
    let mut plant = Child::spawn(spawn)?;
    let lines = plant.stdout_lines();
    let t0 = Instant::now();
    loop {
        if lines.as_ref().is_some_and(|rx| rx.try_recv().is_ok_and(|l| l.trim() == "ready")) {
            return Ok(plant);
        }
        if let Some(st) = plant.poll() {
            let msg = plant.failure(&st, "before it was ready");
            return Err(if st.code() == Some(EXIT_INPUT as i32) { Failure::Input(msg) } else { Failure::runtime(msg) });
        }
        if stop.load(Ordering::Relaxed) {
            plant.stop();
            return Err(Failure::Interrupted);
        }
        if t0.elapsed() > READY_TIMEOUT {
            plant.stop();
            return Err(Failure::runtime(format!(
                "the plant ({}) did not say it was ready within {} s",
                plant.binary().display(),
                READY_TIMEOUT.as_secs()
            )));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

impl<'a> Supervisor<'a> {
    fn new(
        spec: &'a RunSpec,
        out: &Output,
        stop: &'a AtomicBool,
        paths: &'a Paths<'a>,
        plant: Child,
        ports: LauncherPorts,
    ) -> Supervisor<'a> {
        let swapper = if spec.realtime { Swapper::open(&ports.endpoint) } else { None };
        Supervisor {
            spec,
            stop,
            paths,
            units: vec![Unit::new(UnitId::Plant, plant)],
            _endpoint: ports.endpoint,
            progress: ports.progress,
            announcements: ports.announcements,
            down: ports.down,
            swapper,
            bar: crate::progress::bar(spec.ticks, out.progress),
            started: Instant::now(),
            last_tick: 0,
        }
    }

    fn start_controllers(&mut self, binaries: &[UnitBinary]) -> Result<(), Failure> {
        for b in binaries {
            let log = self.paths.logs.join(format!("{}.log", b.unit.name()));
            let spawn = Spawn::unit(b.unit.name(), &b.binary, &b.args, self.paths.run_file, &log, Start::First);
            self.units.push(Unit::new(b.unit, Child::spawn(spawn)?));
        }
        Ok(())
    }

    fn announce_limit(&self) -> Duration {
        Duration::from_secs_f64(self.spec.announce_timeout_s)
    }

    /// The newest progress report, if one came.
    fn progress(&mut self) -> Option<Progress> {
        let (p, _) = self.progress.latest().ok()?;
        if let Some(p) = p {
            self.last_tick = p.tick;
            crate::progress::update(&self.bar, p.tick, self.started);
        }
        p
    }

    fn watch(&mut self) -> Result<(), Failure> {
        let mut phase = Phase::Announcing;
        loop {
            if self.stop.load(Ordering::Relaxed) {
                return Err(Failure::Interrupted);
            }
            // the plant reports progress from tick 0 on (after every unit is ready)
            if self.progress().is_some() && phase == Phase::Announcing {
                phase = Phase::Ticking;
            }
            let heard = self.announcements.drain().unwrap_or_default();
            let next = match phase {
                Phase::Announcing => self.announcing(&heard),
                Phase::Ticking => self.ticking(&heard),
                Phase::Ending => self.ending(),
            };
            let next = match next {
                Next::Stay => self.exits(phase),
                other => other,
            };
            match next {
                Next::Stay => std::thread::sleep(POLL),
                Next::To(p) => phase = p,
                Next::Done(r) => return r,
            }
        }
    }

    /// Before tick 0: is every controller the unit it was started as, of
    /// this interface, and has it said so in time?
    fn announcing(&mut self, heard: &[Announce]) -> Next {
        if let Err(e) = check_announcements(&mut self.units, heard) {
            return Next::Done(Err(e));
        }
        if let Some(sw) = self.swapper.as_mut() {
            // refused: not yet
            sw.requests(&self.units, false, self.paths.run_file, self.paths.logs);
        }
        let limit = self.announce_limit();
        self.units.iter_mut().for_each(|u| {
            u.proc.poll();
        });
        let silent = self.units[1..].iter().find(|u| !u.announced && u.proc.age() > limit && u.proc.status().is_none());
        match silent {
            Some(u) => Next::Done(Err(Failure::Input(format!(
                "{} (pid {}, {}) did not announce itself within {:.1} s of starting; a unit binary of this network announces its unit and interface on the run's `announce` service before tick 0 (is it a build of this project's {}?)",
                u.id.name(),
                u.pid(),
                u.proc.binary().display(),
                limit.as_secs_f64(),
                u.id.name()
            )))),
            None => Next::Stay,
        }
    }

    /// During the run: a restarted unit must announce the unit it was
    /// started as, of this interface, in time; `launch swap` is served.
    fn ticking(&mut self, heard: &[Announce]) -> Next {
        let limit = self.announce_limit();
        if self.units.iter().any(|u| !u.announced && !u.gone)
            && let Err(e) = check_announcements(&mut self.units, heard)
        {
            tracing::warn!("{e}");
            for u in self.units[1..].iter_mut().filter(|u| !u.announced && !u.gone) {
                u.proc.kill();
                u.gone = true;
            }
        }
        for u in self.units[1..].iter_mut().filter(|u| !u.announced && !u.gone && u.proc.age() > limit) {
            tracing::warn!(
                "restarted {} (pid {}) did not announce itself within {:.1} s; stopping it, it stays lost",
                u.id.name(),
                u.pid(),
                limit.as_secs_f64()
            );
            u.proc.kill();
            u.gone = true;
        }
        if let Some(sw) = self.swapper.as_mut() {
            sw.requests(&self.units, true, self.paths.run_file, self.paths.logs);
            sw.refresh();
            sw.advance(&mut self.units, heard, self.last_tick, limit);
        }
        Next::Stay
    }

    /// The plant has finished: the controllers follow it out.
    fn ending(&mut self) -> Next {
        let t = Instant::now();
        while t.elapsed() < LEAVE_TIMEOUT && self.units.iter_mut().any(|u| u.proc.poll().is_none()) {
            std::thread::sleep(Duration::from_millis(5));
        }
        let late: Vec<&str> =
            self.units.iter_mut().filter_map(|u| u.proc.poll().is_none().then_some(u.id.name())).collect();
        if !late.is_empty() {
            tracing::warn!("{} did not end after the run; stopping them", late.join(", "));
        }
        Next::Done(Ok(()))
    }

    /// Whether a unit has ended, and what that means for the run.
    fn exits(&mut self, phase: Phase) -> Next {
        if phase == Phase::Ending {
            return Next::Stay;
        }
        let ticking = phase == Phase::Ticking;
        if let Some(st) = self.units[0].proc.poll() {
            return self.plant_ended(st, ticking);
        }
        // a controller gone while the plant runs ends the run (status 0
        // included: a unit ends only after the plant has ended the run)
        let handing_over = |s: &Option<Swapper>, i: usize| s.as_ref().is_some_and(|s| s.is_handing_over(i));
        let ended = (1..self.units.len())
            .find(|&i| !self.units[i].gone && !handing_over(&self.swapper, i) && self.units[i].proc.poll().is_some());
        match ended {
            Some(i) => self.controller_ended(i, ticking),
            None => Next::Stay,
        }
    }

    fn plant_ended(&mut self, st: std::process::ExitStatus, ticking: bool) -> Next {
        if st.success() {
            return Next::To(Phase::Ending);
        }
        // a refusal: the launcher's account names the binary it started
        if !ticking
            && let Err(e) = check_announcements(&mut self.units, &self.announcements.drain().unwrap_or_default())
        {
            return Next::Done(Err(e));
        }
        let when = if ticking { self.simulated() } else { "before tick 0".to_string() };
        let msg = self.units[0].proc.failure(&st, &when);
        Next::Done(Err(match st.code() {
            Some(c) if c == EXIT_REFUSED as i32 || c == EXIT_INPUT as i32 => Failure::Input(msg),
            Some(c) if c == EXIT_TERMINATED as i32 && self.stop.load(Ordering::Relaxed) => Failure::Interrupted,
            _ => Failure::runtime(msg),
        }))
    }

    fn simulated(&self) -> String {
        format!("at about {:.1} s simulated", self.last_tick as f64 * bus::TICK_S)
    }

    fn controller_ended(&mut self, i: usize, ticking: bool) -> Next {
        self.progress();
        let st = self.units[i].proc.status().unwrap_or_default();
        if self.last_tick >= self.spec.ticks && st.success() {
            // the plant has ended the run: the controllers leave first
            return Next::Stay;
        }
        // real time: the plant goes on with the unit's safe state; the
        // launcher starts it again if the network says so
        if self.spec.realtime && ticking && self.units[0].proc.poll().is_none() {
            self.restart_or_leave(i);
            return Next::Stay;
        }
        // the plant may be ending the run, or have a better account (a refusal): give it a moment
        let plant_st = self.units[0].proc.wait_for(PLANT_ACCOUNT_WAIT);
        if st.success() && plant_st.is_some_and(|p| p.success()) {
            return Next::Stay; // the run ended; the plant's exit is reported next
        }
        if let Some(pst) = plant_st
            && pst.code() == Some(EXIT_REFUSED as i32)
        {
            return Next::Done(Err(Failure::Input(self.units[0].proc.failure(&pst, "before tick 0"))));
        }
        let u = &self.units[i];
        let when = match (ticking, u.announced, self.last_tick) {
            (false, false, _) => "before it announced itself".to_string(),
            (false, true, _) => "before tick 0".to_string(),
            (true, _, 0) => "at the start of the run".to_string(),
            _ => self.simulated(),
        };
        let mut msg = u.proc.failure(&st, &when);
        if st.success() {
            msg.push_str("\n  (a unit ends only when the plant ends the run)");
        }
        let input = st.code() == Some(EXIT_INPUT as i32) || st.code() == Some(EXIT_REFUSED as i32) || !ticking;
        Next::Done(Err(if input { Failure::Input(msg) } else { Failure::runtime(msg) }))
    }

    /// Real time: a controller's process ended while the plant runs. Tells
    /// the plant (which applies its safe state) and starts it again under
    /// `restart = "on-failure"`, within its limit; else it stays lost.
    fn restart_or_leave(&mut self, i: usize) {
        use std::os::unix::process::ExitStatusExt;
        let when = self.simulated();
        let u = &mut self.units[i];
        let st = u.proc.status().unwrap_or_default();
        tracing::warn!("{} (pid {}) {} {when}; the plant applies its safe state", u.id.name(), u.pid(), describe(&st));
        let notice = UnitDown {
            unit: u.id.index() as u32,
            pid: u.pid(),
            exit_code: st.code().unwrap_or(-1),
            signal: st.signal().unwrap_or(0),
        };
        if let Some(Err(e)) = self.down.as_ref().map(|d| d.send(notice)) {
            tracing::warn!("telling the plant {} is gone: {e}", u.id.name());
        }
        let cfg = &self.spec.units[&u.id];
        if cfg.restart != Restart::OnFailure {
            u.gone = true;
            return;
        }
        if u.restarts >= cfg.restart_limit {
            tracing::warn!("{} was restarted {} times (restart_limit); it stays lost", u.id.name(), u.restarts);
            u.gone = true;
            return;
        }
        // the dead process's ports go, so they do not count against the services' limits
        let _ = transport::service::cleanup_dead_nodes(self.paths.prefix, self.paths.root);
        let n = u.restarts + 1;
        let log = self.paths.logs.join(format!("{}.restart{n}.log", u.id.name()));
        let spawn = Spawn::unit(u.id.name(), u.proc.binary(), &cfg.args, self.paths.run_file, &log, Start::Restart);
        match Child::spawn(spawn) {
            Ok(new) => {
                tracing::info!(
                    "restarted {} as pid {} (restart {n} of at most {}; log {})",
                    u.id.name(),
                    new.pid(),
                    cfg.restart_limit,
                    log.display()
                );
                *u = Unit { restarts: n, ..Unit::new(u.id, new) };
                if let Some(sw) = self.swapper.as_mut() {
                    sw.restarted(u.id, u.pid());
                }
            }
            Err(e) => {
                tracing::warn!("restarting {}: {e}", u.id.name());
                u.gone = true;
            }
        }
    }
}
