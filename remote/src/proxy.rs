//! `remote_unit`: a remote unit's stand-in on the plant's
//! host. The launcher starts it as it would the unit (`--run RUN.toml`, its
//! stderr in the unit's log, SIGTERM to stop it); it asks the host's agent
//! to start the unit, then forwards the unit's services both ways until the
//! unit ends, and ends with the unit's exit status.
//!
//! Two threads, each with its own iceoryx2 node: `down` waits on the
//! plant's `tick` event and sends the calibrations, the bus frame, the
//! roster (its own PID in it replaced by the unit's) and the end; the main
//! thread waits on the link and publishes the unit's frames (then `done`),
//! its announcements, and copies its stderr. A termination request becomes
//! a stop sent to the agent; a link silent for [`super::LEASE_MS`] ends it
//! with a message naming the host.

use std::process::ExitCode;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use bus::calibration::{self, CalEvent};
use bus::{Announce, DriverCmd, EngineCmd, Frame, HvcCmd, Mg1Cmd, Mg2Cmd, UnitId};
use iceoryx2::prelude::*;
use transport::port::{Inbox, Outbox};
use transport::run::RunFile;
use transport::service::{
    ANNOUNCE, BUS, CALIBRATE, ROSTER, TICK_EVENT, config, frame_topic, listener, node, notifier, notify,
};
use transport::wait::{Waited, terminating, wait_until};
use unit_main::{EXIT_INPUT, EXIT_REFUSED, EXIT_RUNTIME, EXIT_TERMINATED, RESTART_ENV};
use zenoh::Wait;
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;

use crate::link::{client_session, gate_wait, key, request_start};
use crate::wire::{Down, Refusal, StartReply, StartRequest, Up, WIRE_VERSION};
use rig::supervise::child::STOP_GRACE;

type Ipc = ipc::Service;
/// Ports used from zenoh's threads (the same shared memory as `ipc`).
type Shared = ipc_threadsafe::Service;

/// What `remote_unit` is given.
#[derive(Debug, Clone)]
pub struct ProxyArgs {
    pub host: String,
    pub endpoint: String,
    pub security: crate::link::LinkSecurity,
    pub unit: String,
    /// The binary's name in the agent's units dir.
    pub binary: String,
    pub unit_args: Vec<String>,
    pub run: std::path::PathBuf,
}

/// An exit with a message.
struct End(u8, String);

/// The whole of `remote_unit`.
pub fn main(a: &ProxyArgs) -> ExitCode {
    let Some(unit) = UnitId::from_name(&a.unit).filter(|u| *u != UnitId::Plant) else {
        eprintln!("remote_unit: `{}` is not a controller of the network", a.unit);
        return ExitCode::from(EXIT_INPUT);
    };
    let run = match RunFile::load(&a.run) {
        Ok(r) => r,
        Err(e) => {
            tracing::error!("{e}");
            return ExitCode::from(EXIT_INPUT);
        }
    };
    unit_main::die_with_parent(run.launcher_pid);
    // it works for the plant's host: beside the plant
    if let Err(e) = transport::clock::pin(&run.cpus(UnitId::Plant)) {
        tracing::warn!("{e}");
    }
    let r = match unit {
        UnitId::Driver => proxy::<DriverCmd>(unit, a, &run),
        UnitId::HvcEcu => proxy::<HvcCmd>(unit, a, &run),
        UnitId::EngineEcu => proxy::<EngineCmd>(unit, a, &run),
        UnitId::Mg1Ecu => proxy::<Mg1Cmd>(unit, a, &run),
        UnitId::Mg2Ecu | UnitId::Plant => proxy::<Mg2Cmd>(unit, a, &run),
    };
    match r {
        Ok(code) => ExitCode::from(code),
        Err(End(code, msg)) => {
            tracing::error!("{msg}");
            ExitCode::from(code)
        }
    }
}

fn runtime(e: impl std::fmt::Display) -> End {
    End(EXIT_RUNTIME, e.to_string())
}

/// The start request for this run's unit.
fn request(unit: UnitId, a: &ProxyArgs, run: &RunFile) -> Result<StartRequest, End> {
    let read = |p: &std::path::Path, what: &str| {
        std::fs::read_to_string(p).map_err(|e| End(EXIT_INPUT, format!("reading the {what} {}: {e}", p.display())))
    };
    let cycle_csv = match driver::cycle::built_in_name(&run.cycle) {
        Some(_) => None,
        None => Some(read(std::path::Path::new(&run.cycle), "cycle")?),
    };
    Ok(StartRequest {
        wire_version: WIRE_VERSION,
        interface_hash: bus::INTERFACE_HASH,
        prefix: run.iceoryx_prefix.clone(),
        unit: unit.name().to_string(),
        binary: a.binary.clone(),
        args: a.unit_args.clone(),
        run_toml: read(&a.run, "run file")?,
        vehicle_toml: read(&run.vehicle, "vehicle file")?,
        cycle_csv,
        restart: std::env::var(RESTART_ENV).is_ok_and(|v| v == "1"),
    })
}

/// Asks the agent to start the unit: its PID there.
fn start(session: &zenoh::Session, a: &ProxyArgs, req: &StartRequest) -> Result<u32, End> {
    match request_start(session, req).map_err(|e| runtime(format!("host `{}` ({}): {e}", a.host, a.endpoint)))? {
        StartReply::Started { pid, binary } => {
            tracing::info!("started on host `{}` ({}) as pid {pid}: {binary}", a.host, a.endpoint);
            Ok(pid)
        }
        StartReply::Refused { why, message } => {
            let code = if why == Refusal::Interface { EXIT_REFUSED } else { EXIT_INPUT };
            Err(End(code, format!("host `{}` ({}) refused to start {}: {message}", a.host, a.endpoint, req.unit)))
        }
    }
}

/// The unit's ports toward the plant, used from the link's callback (so a
/// frame goes on at once, on the thread that took it off the wire).
struct UpPorts<F: Frame> {
    frames: Outbox<Shared, F>,
    announce: Outbox<Shared, Announce>,
    done: iceoryx2::port::notifier::Notifier<Shared>,
    /// Lines, the exit and errors go to the main thread.
    rest: Mutex<std::sync::mpsc::Sender<Up<F>>>,
    errors: Mutex<std::sync::mpsc::Sender<String>>,
}

impl<F: Frame> UpPorts<F> {
    fn take(&self, bytes: &[u8]) {
        let r = Up::<F>::decode(bytes).map_err(String::from).and_then(|m| match m {
            Up::Frame(f) => {
                self.frames.send(f).and_then(|_| notify(&self.done, TICK_EVENT, "done")).map_err(|e| e.to_string())
            }
            Up::Announce(x) => self.announce.send(*x).map_err(|e| e.to_string()),
            other => {
                if let Ok(tx) = self.rest.lock() {
                    let _ = tx.send(other);
                }
                Ok(())
            }
        });
        if let Err(e) = r
            && let Ok(tx) = self.errors.lock()
        {
            let _ = tx.send(e);
        }
    }
}

fn proxy<F: Frame + Send + Sync>(unit: UnitId, a: &ProxyArgs, run: &RunFile) -> Result<u8, End> {
    let req = request(unit, a, run)?;
    let cfg = config(&run.iceoryx_prefix, &run.iceoryx_root).map_err(runtime)?;
    let node = node::<Shared>(&cfg, &format!("{}_proxy", unit.name())).map_err(runtime)?;
    let (rest_tx, rest) = std::sync::mpsc::channel();
    let (errors_tx, errors) = std::sync::mpsc::channel();
    let ports = Arc::new(UpPorts::<F> {
        frames: Outbox::create(&node, &frame_topic::<F>()).map_err(runtime)?,
        announce: Outbox::create(&node, &ANNOUNCE).map_err(runtime)?,
        done: notifier::<Shared>(&node, "done").map_err(runtime)?,
        rest: Mutex::new(rest_tx),
        errors: Mutex::new(errors_tx),
    });
    let session = client_session(&a.host, &a.endpoint, &a.security).map_err(runtime)?;
    let _up = session
        .declare_subscriber(key(&req.prefix, unit.name(), "up"))
        .callback(move |s| ports.take(&s.payload().to_bytes()))
        .wait()
        .map_err(runtime)?;
    let _token =
        session.liveliness().declare_token(key(&req.prefix, unit.name(), "launcher")).wait().map_err(runtime)?;
    let congestion = if run.realtime { CongestionControl::Drop } else { CongestionControl::Block };
    let down = Arc::new(
        session
            .declare_publisher(key(&req.prefix, unit.name(), "down"))
            .congestion_control(congestion)
            .express(true)
            .wait()
            .map_err(runtime)?,
    );
    // the plant's side is listened to before the unit exists
    let remote_pid = Arc::new(AtomicU32::new(0));
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    {
        let (down, remote_pid, cfg, run) = (Arc::clone(&down), Arc::clone(&remote_pid), cfg.clone(), run.clone());
        std::thread::Builder::new()
            .name("down".into())
            .spawn(move || forward_down(unit, &cfg, &run, &down, &remote_pid, ready_tx))
            .map_err(runtime)?;
    }
    ready_rx.recv().map_err(|_| runtime("the forwarding thread did not start"))?.map_err(runtime)?;
    let pid = start(&session, a, &req)?;
    remote_pid.store(pid, Ordering::Relaxed);
    let alive = session
        .liveliness()
        .declare_subscriber(key(&req.prefix, unit.name(), "unit"))
        .history(true)
        .wait()
        .map_err(runtime)?;
    let mut stop_sent: Option<Instant> = None;
    loop {
        if let Ok(e) = errors.try_recv() {
            return Err(runtime(format!("from host `{}`: {e}", a.host)));
        }
        match rest.recv_timeout(Duration::from_millis(20)) {
            Ok(Up::Log(line)) => eprintln!("{line}"),
            Ok(Up::Exit { code, signal }) => {
                if let Some(s) = signal {
                    tracing::warn!("the unit (pid {pid} on host `{}`) was ended by signal {s}", a.host);
                }
                return Ok(code.map(|c| c as u8).unwrap_or_else(|| 128u8.wrapping_add(signal.unwrap_or(0) as u8)));
            }
            Ok(_) | Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                return Err(runtime("the link's subscriber closed"));
            }
        }
        if let Ok(Some(s)) = alive.try_recv()
            && s.kind() == SampleKind::Delete
        {
            return Err(runtime(format!(
                "lost the link to host `{}` ({}): {} (pid {pid} there) is gone with it; the agent stops it",
                a.host,
                a.endpoint,
                unit.name()
            )));
        }
        match stop_sent {
            None if terminating(&node) => {
                let _ = down.put(Down::Stop.to_bytes()).wait();
                stop_sent = Some(Instant::now());
            }
            Some(t) if t.elapsed() > STOP_GRACE + Duration::from_secs(2) => {
                return Err(End(EXIT_TERMINATED, format!("stopped; host `{}` did not confirm the unit's end", a.host)));
            }
            _ => {}
        }
    }
}

/// The plant's side to the link: calibrations, bus frames, the roster (the
/// proxy's PID replaced by the unit's), the end.
fn forward_down(
    unit: UnitId,
    cfg: &iceoryx2::config::Config,
    run: &RunFile,
    down: &zenoh::pubsub::Publisher<'static>,
    remote_pid: &AtomicU32,
    ready: std::sync::mpsc::Sender<Result<(), String>>,
) {
    let ports = (|| -> Result<_, transport::NetError> {
        let node = node::<Ipc>(cfg, &format!("{}_proxy_down", unit.name()))?;
        let bus = Inbox::<Ipc, bus::BusFrames>::create(&node, &BUS, 8)?;
        let cal = Inbox::<Ipc, CalEvent>::create(&node, &CALIBRATE, calibration::BUFFER)?;
        let roster = if run.realtime { Some(Inbox::create(&node, &ROSTER, 2)?) } else { None };
        let tick = listener::<Ipc>(&node, "tick")?;
        Ok((node, bus, cal, roster, tick))
    })();
    let (node, bus, cal, roster, tick) = match ports {
        Ok(p) => {
            let _ = ready.send(Ok(()));
            p
        }
        Err(e) => {
            let _ = ready.send(Err(e.to_string()));
            return;
        }
    };
    let wait = gate_wait(&run.wait, run.rt_priority);
    let me = std::process::id();
    let i = unit.index();
    let put = |m: Down| {
        down.put(m.to_bytes()).wait().map_err(|e| transport::NetError::Protocol(format!("sending on the link: {e}")))
    };
    loop {
        let woke = wait_until(&node, &tick, &wait, Duration::MAX, || {
            let mut any = false;
            while let Some(e) = cal.next()? {
                put(Down::Cal(e))?;
            }
            if let Some(r) = &roster
                && let (Some(mut r), _) = r.latest()?
            {
                let pid = remote_pid.load(Ordering::Relaxed);
                for p in [&mut r.pid[i], &mut r.prev_pid[i]] {
                    if *p == me {
                        *p = pid;
                    }
                }
                put(Down::Roster(r))?;
            }
            while let Some(f) = bus.next()? {
                put(Down::Bus(Box::new(f)))?;
                any = true;
            }
            Ok(any)
        });
        match woke {
            Ok(Waited::Ready | Waited::Stalled(_)) => {}
            Ok(Waited::End) => {
                let _ = put(Down::End);
                return;
            }
            Err(e) => {
                if !matches!(e, transport::NetError::Terminated) {
                    tracing::error!("{e}");
                }
                return;
            }
        }
    }
}
