//! `launch agent`: a host's stand-in for the launcher. It listens on the
//! one endpoint it is given, and starts a unit when a launcher asks: only a
//! binary of its units dir, only a unit of the network, only for a launcher
//! of its own interface and wire version. For each unit it forwards the
//! unit's services between its own iceoryx2 (a prefix of its own, so an
//! agent on the plant's host does not meet the plant's services) and the
//! link, copies its stderr up the link, and sends its exit status. It stops
//! the unit (SIGTERM to its process group, SIGKILL after the grace) when
//! the launcher asks, when the launcher's side of the link is gone, or when
//! the agent itself is stopped, and removes what the unit left (its
//! iceoryx2 resources, its directory).

use std::io::{BufRead, BufReader};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Component, Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bus::CalEvent;
use bus::{Announce, DriverCmd, EngineCmd, Frame, HvcCmd, INTERFACE_HASH, Mg1Cmd, Mg2Cmd, UnitId};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use transport::messages::Roster;
use transport::port::{Inbox, Outbox};
use transport::run::RunFile;
use transport::service::{
    ANNOUNCE, BUS, CALIBRATE, END_EVENT, ROSTER, TICK_EVENT, frame_topic, listener, notifier, notify, outside_node,
};
use transport::wait::wait_until;
use unit_main::RESTART_ENV;
use zenoh::Wait;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;

use crate::link::{LinkError, START_KEY, agent_session, gate_wait, key};
use crate::wire::{Down, Refusal, StartReply, StartRequest, Up, WIRE_VERSION, from_bytes, to_bytes};
use rig::supervise::child::{STOP_GRACE, TAIL_LINES};
use rig::{Failure, cleanup};

type Ipc = ipc::Service;
/// Ports used from zenoh's threads (the same shared memory as `ipc`).
type Shared = ipc_threadsafe::Service;

/// What `launch agent` is given.
#[derive(Debug, Clone)]
pub struct AgentArgs {
    pub listen: String,
    pub link: crate::link::LinkArgs,
    pub units_dir: PathBuf,
    pub work_dir: Option<PathBuf>,
}

/// What every session of the agent shares.
#[derive(Debug)]
struct Agent {
    units_dir: PathBuf,
    work_dir: PathBuf,
    session: zenoh::Session,
    stop: Arc<AtomicBool>,
    started: std::sync::atomic::AtomicU32,
}

/// Runs the agent until `stop` (Ctrl-C, SIGTERM).
pub fn agent(a: &AgentArgs, stop: &Arc<AtomicBool>) -> Result<ExitCode, Failure> {
    let units_dir = a.units_dir.canonicalize().map_err(|e| {
        Failure::Input(format!(
            "--units-dir {}: {e} (the directory of the unit binaries it may start)",
            a.units_dir.display()
        ))
    })?;
    if !units_dir.is_dir() {
        return Err(Failure::Input(format!("--units-dir {}: not a directory", units_dir.display())));
    }
    let security = a.link.security("--listen", &a.listen).map_err(Failure::input)?;
    if let Some(w) = security.warning("this agent", &a.listen) {
        tracing::warn!("{w}");
    }
    let session = agent_session(&a.listen, &security).map_err(Failure::input)?;
    // its units' iceoryx2 files live there for as long as it serves
    let _root = rig::iox_root::hold()?;
    let work_dir =
        a.work_dir.clone().unwrap_or_else(|| std::env::temp_dir().join(format!("hev-agent-{}", std::process::id())));
    std::fs::create_dir_all(&work_dir).map_err(|e| Failure::Input(format!("creating {}: {e}", work_dir.display())))?;
    let peers = crate::audit::Peers::watch(&session).map_err(Failure::runtime)?;
    let queryable = session.declare_queryable(START_KEY).wait().map_err(Failure::runtime)?;
    tracing::info!(
        "listening on {} and nowhere else; units from {}; interface {INTERFACE_HASH:016x}; Ctrl-C stops it and its units",
        a.listen,
        units_dir.display()
    );
    let me = Arc::new(Agent {
        units_dir,
        work_dir: work_dir.clone(),
        session: session.clone(),
        stop: Arc::clone(stop),
        started: 0.into(),
    });
    let pong = {
        let (session, stop) = (session.clone(), Arc::clone(stop));
        std::thread::spawn(move || {
            if let Err(e) = crate::pingpong::pong(&session, &stop) {
                tracing::warn!("the ping-pong end: {e}");
            }
        })
    };
    let mut sessions: Vec<JoinHandle<()>> = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        let q = match queryable.recv_timeout(Duration::from_millis(200)) {
            Ok(Some(q)) => q,
            Ok(None) => {
                sessions.retain(|h| !h.is_finished());
                continue;
            }
            Err(e) => return Err(Failure::runtime(format!("the start queryable closed: {e}"))),
        };
        let who = peers.who(&q);
        let payload = q.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default();
        let reply = match from_bytes::<StartRequest>(&payload, "start request") {
            Ok(req) => {
                tracing::info!(
                    "{who} asks to start {} (binary `{}`, args {:?}) for run {}",
                    req.unit,
                    req.binary,
                    req.args,
                    req.prefix
                );
                me.start(req, &mut sessions)
            }
            Err(e) => StartReply::Refused { why: Refusal::Input, message: e.into() },
        };
        match &reply {
            StartReply::Refused { message, .. } => tracing::warn!("refused {who}: {message}"),
            StartReply::Started { pid, binary } => tracing::info!("started {binary} as pid {pid} for {who}"),
        }
        if let Err(e) = q.reply(START_KEY, to_bytes(&reply)).wait() {
            tracing::warn!("answering a start request: {e}");
        }
    }
    tracing::info!("stopping: {} unit(s) running", sessions.iter().filter(|h| !h.is_finished()).count());
    for h in sessions {
        let _ = h.join();
    }
    let _ = pong.join();
    let _ = std::fs::remove_dir_all(&work_dir);
    drop(queryable);
    let _ = session.close().wait();
    Ok(ExitCode::SUCCESS)
}

/// `name` as a file of the units dir `dir` (canonical): no absolute path,
/// no `..`, no link that leads out, an executable file.
pub fn resolve_binary(dir: &Path, name: &str) -> Result<PathBuf, LinkError> {
    resolve_text(dir, name).map_err(LinkError)
}

fn resolve_text(dir: &Path, name: &str) -> Result<PathBuf, String> {
    use std::os::unix::fs::PermissionsExt;
    let p = Path::new(name);
    if name.is_empty() || p.is_absolute() || !p.components().all(|c| matches!(c, Component::Normal(_))) {
        return Err(format!(
            "binary `{name}` is not a file of the units dir {}: give a name in it (no absolute path, no `..`)",
            dir.display()
        ));
    }
    let full = dir
        .join(p)
        .canonicalize()
        .map_err(|_| format!("binary `{name}` not found in the units dir {}", dir.display()))?;
    if !full.starts_with(dir) {
        return Err(format!("binary `{name}` leads outside the units dir {} (to {})", dir.display(), full.display()));
    }
    match std::fs::metadata(&full) {
        Ok(m) if m.is_file() && m.permissions().mode() & 0o111 != 0 => Ok(full),
        _ => Err(format!("binary `{name}` in {} is not an executable file", dir.display())),
    }
}

/// Checks a request: wire version, interface, unit, binary.
fn check(req: &StartRequest, units_dir: &Path) -> Result<(UnitId, PathBuf), (Refusal, String)> {
    if req.wire_version != WIRE_VERSION {
        return Err((
            Refusal::Interface,
            format!(
                "the launcher speaks wire version {}, this agent {WIRE_VERSION}: run a launch of the same build on both hosts",
                req.wire_version
            ),
        ));
    }
    if req.interface_hash != INTERFACE_HASH {
        return Err((
            Refusal::Interface,
            format!(
                "the launcher's network has interface hash {:016x}, this agent's units {INTERFACE_HASH:016x}: a launcher of another network",
                req.interface_hash
            ),
        ));
    }
    let unit = UnitId::from_name(&req.unit).filter(|u| *u != UnitId::Plant).ok_or_else(|| {
        let names: Vec<&str> = UnitId::CONTROLLERS.iter().map(|u| u.name()).collect();
        (Refusal::Input, format!("unknown unit `{}`: this agent starts {}", req.unit, names.join(", ")))
    })?;
    let binary = resolve_binary(units_dir, &req.binary).map_err(|e| (Refusal::Input, e.0))?;
    Ok((unit, binary))
}

/// What one started unit needs.
#[derive(Debug)]
struct Session {
    unit: UnitId,
    binary: PathBuf,
    args: Vec<String>,
    restart: bool,
    /// The launcher's prefix (the link's keys) and this host's.
    link_prefix: String,
    prefix: String,
    dir: PathBuf,
    run_file: PathBuf,
    run: RunFile,
}

impl Agent {
    fn start(self: &Arc<Self>, req: StartRequest, sessions: &mut Vec<JoinHandle<()>>) -> StartReply {
        let (unit, binary) = match check(&req, &self.units_dir) {
            Ok(v) => v,
            Err((why, message)) => return StartReply::Refused { why, message },
        };
        let n = self.started.fetch_add(1, Ordering::Relaxed);
        let prefix = format!("{}{}_{n}_r_", cleanup::PREFIX_TAG, std::process::id());
        let s = match self.prepare(&req, unit, &binary, &prefix) {
            Ok(s) => s,
            Err(message) => return StartReply::Refused { why: Refusal::Input, message },
        };
        let (tx, rx) = std::sync::mpsc::channel();
        let me = Arc::clone(self);
        let spawned = std::thread::Builder::new().name(format!("{}-{n}", unit.name())).spawn(move || match s.unit {
            UnitId::Driver => me.session::<DriverCmd>(s, tx),
            UnitId::HvcEcu => me.session::<HvcCmd>(s, tx),
            UnitId::EngineEcu => me.session::<EngineCmd>(s, tx),
            UnitId::Mg1Ecu => me.session::<Mg1Cmd>(s, tx),
            UnitId::Mg2Ecu | UnitId::Plant => me.session::<Mg2Cmd>(s, tx),
        });
        match spawned {
            Ok(h) => sessions.push(h),
            Err(e) => return StartReply::Refused { why: Refusal::Input, message: format!("starting a thread: {e}") },
        }
        match rx.recv() {
            Ok(Ok(pid)) => StartReply::Started { pid, binary: binary.display().to_string() },
            Ok(Err(message)) => StartReply::Refused { why: Refusal::Input, message },
            Err(_) => StartReply::Refused { why: Refusal::Input, message: "the unit's session ended at once".into() },
        }
    }

    /// The unit's directory with its run file (this host's paths), vehicle and cycle.
    fn prepare(&self, req: &StartRequest, unit: UnitId, binary: &Path, prefix: &str) -> Result<Session, String> {
        let dir = self.work_dir.join(format!("{prefix}{}", unit.name()));
        let write = |name: &str, text: &str| -> Result<PathBuf, String> {
            let p = dir.join(name);
            std::fs::write(&p, text).map_err(|e| format!("writing {} on the agent's host: {e}", p.display()))?;
            Ok(p)
        };
        std::fs::create_dir_all(&dir).map_err(|e| format!("creating {}: {e}", dir.display()))?;
        let given = write("launcher-run.toml", &req.run_toml)?;
        let mut run = RunFile::load(&given).map_err(|e| format!("the launcher's run file: {e}"))?;
        run.vehicle = write("vehicle.toml", &req.vehicle_toml)?;
        if let Some(csv) = &req.cycle_csv {
            run.cycle = write("cycle.csv", csv)?.display().to_string();
        }
        run.iceoryx_prefix = prefix.to_string();
        run.iceoryx_root = rig::iox_root::path();
        run.launcher_pid = Some(std::process::id());
        run.out_dir = dir.clone();
        run.xcp = None;
        if let Some(u) = run.units.get_mut(unit.name()) {
            u.binary = binary.to_path_buf();
        }
        let run_file = dir.join("run.toml");
        run.save(&run_file).map_err(|e| format!("writing {}: {e}", run_file.display()))?;
        rig::iox_root::ensure(&run.iceoryx_root).map_err(|e| e.to_string())?;
        Ok(Session {
            unit,
            binary: binary.to_path_buf(),
            args: req.args.clone(),
            restart: req.restart,
            link_prefix: req.prefix.clone(),
            prefix: prefix.to_string(),
            dir,
            run_file,
            run,
        })
    }

    /// One unit, from its start to its end and the clean-up.
    fn session<F: Frame>(&self, s: Session, started: std::sync::mpsc::Sender<Result<u32, String>>) {
        let name = s.unit.name();
        let finished = Arc::new(AtomicBool::new(false));
        let stop_asked = Arc::new(AtomicBool::new(false));
        // lockstep: nothing is dropped (a full queue waits); real time: the newest goes
        let congestion = if s.run.realtime { CongestionControl::Drop } else { CongestionControl::Block };
        let up = self.session.declare_publisher(key(&s.link_prefix, name, "up")).congestion_control(congestion);
        let up = match up.express(true).wait() {
            Ok(p) => Arc::new(p),
            Err(e) => {
                let _ = started.send(Err(format!("declaring the link: {e}")));
                return;
            }
        };
        let gates = Gates { s: &s, link: &self.session, finished: &finished, stop_asked: &stop_asked, up: &up };
        let (down, up_thread) = match gates.spawn::<F>() {
            Ok(t) => t,
            Err(e) => {
                let _ = started.send(Err(e));
                cleanup::run(&s.prefix, &rig::iox_root::path());
                let _ = std::fs::remove_dir_all(&s.dir);
                return;
            }
        };
        let status = self.supervise(&s, &started, &up, &stop_asked);
        finished.store(true, Ordering::Relaxed);
        drop(down);
        let _ = up_thread.join();
        cleanup::run(&s.prefix, &rig::iox_root::path());
        let _ = std::fs::remove_dir_all(&s.dir);
        if let Some(st) = status {
            tracing::info!("{name} of run {} ended ({st}); its resources are removed", s.link_prefix);
        }
    }

    /// Starts the unit's process and looks after it until it ends: its
    /// stderr up the link, a stop when asked or when the launcher is gone,
    /// its exit status up the link.
    fn supervise(
        &self,
        s: &Session,
        started: &std::sync::mpsc::Sender<Result<u32, String>>,
        up: &Arc<Publisher<'static>>,
        stop_asked: &AtomicBool,
    ) -> Option<std::process::ExitStatus> {
        let name = s.unit.name();
        let child = Command::new(&s.binary)
            .args(&s.args)
            .arg("--run")
            .arg(&s.run_file)
            .env(RESTART_ENV, if s.restart { "1" } else { "0" })
            .process_group(0)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn();
        let mut child = match child {
            Ok(c) => c,
            Err(e) => {
                let _ = started.send(Err(format!("cannot start {}: {e}", s.binary.display())));
                return None;
            }
        };
        let pid = child.id();
        let token = self.session.liveliness().declare_token(key(&s.link_prefix, name, "unit")).wait();
        let launcher =
            self.session.liveliness().declare_subscriber(key(&s.link_prefix, name, "launcher")).history(true).wait();
        let _ = started.send(Ok(pid));
        let tail = Arc::new(Mutex::new(std::collections::VecDeque::new()));
        let log = child.stderr.take().map(|err| {
            let (up, tail) = (Arc::clone(up), Arc::clone(&tail));
            std::thread::spawn(move || {
                for line in BufReader::new(err).lines().map_while(Result::ok) {
                    let _ = up.put(Up::<F0>::Log(line.clone()).to_bytes()).wait();
                    if let Ok(mut t) = tail.lock() {
                        t.push_back(line);
                        if t.len() > TAIL_LINES {
                            t.pop_front();
                        }
                    }
                }
            })
        });
        let mut signalled: Option<Instant> = None;
        let status = loop {
            if let Ok(Some(st)) = child.try_wait() {
                break st;
            }
            let mut gone = false;
            if let Ok(l) = &launcher {
                while let Ok(Some(x)) = l.try_recv() {
                    gone |= x.kind() == SampleKind::Delete;
                }
            }
            let why = if gone {
                Some("its launcher's side of the link is gone")
            } else if stop_asked.load(Ordering::Relaxed) {
                Some("the launcher stops it")
            } else if self.stop.load(Ordering::Relaxed) {
                Some("the agent is stopping")
            } else {
                None
            };
            match (why, signalled) {
                (Some(why), None) => {
                    tracing::info!("stopping {name} (pid {pid}): {why}");
                    let _ = kill(Pid::from_raw(-(pid as i32)), Signal::SIGTERM);
                    signalled = Some(Instant::now());
                }
                (_, Some(t)) if t.elapsed() > STOP_GRACE => {
                    let _ = kill(Pid::from_raw(-(pid as i32)), Signal::SIGKILL);
                }
                _ => {}
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        // what it started goes with it
        let _ = kill(Pid::from_raw(-(pid as i32)), Signal::SIGKILL);
        if let Some(h) = log {
            let _ = h.join();
        }
        let _ = up.put(Up::<F0>::Exit { code: status.code(), signal: status.signal() }.to_bytes()).wait();
        drop(token);
        Some(status)
    }
}

/// Log and exit messages carry no frame: any frame type encodes them alike.
type F0 = Mg2Cmd;

/// The unit's services between this host's iceoryx2 and the link.
struct Gates<'a> {
    s: &'a Session,
    link: &'a zenoh::Session,
    finished: &'a Arc<AtomicBool>,
    stop_asked: &'a Arc<AtomicBool>,
    up: &'a Arc<Publisher<'static>>,
}

impl Gates<'_> {
    /// The unit's services, open before it starts: the link's callback
    /// publishes what comes down, a thread sends what goes up.
    fn spawn<F: Frame>(&self) -> Result<(zenoh::pubsub::Subscriber<()>, JoinHandle<()>), String> {
        let name = self.s.unit.name();
        let ports =
            DownPorts::open(&self.s.prefix, name).map_err(|e| format!("{name}'s services on the agent's host: {e}"))?;
        let stop_asked = Arc::clone(self.stop_asked);
        let down = self
            .link
            .declare_subscriber(key(&self.s.link_prefix, name, "down"))
            .callback(move |s| {
                let r = Down::decode(&s.payload().to_bytes()).map_err(|e| transport::NetError::Protocol(e.0));
                if let Err(e) = r.and_then(|m| ports.forward(m, &stop_asked)) {
                    tracing::error!("{name}: {e}; stopping it");
                    stop_asked.store(true, Ordering::Relaxed);
                }
            })
            .wait()
            .map_err(|e| format!("declaring the link: {e}"))?;
        let (tx, rx) = std::sync::mpsc::channel::<Result<(), String>>();
        let (prefix, finished, up, wait) = (
            self.s.prefix.clone(),
            Arc::clone(self.finished),
            Arc::clone(self.up),
            (self.s.run.wait, self.s.run.rt_priority),
        );
        let thread = std::thread::Builder::new()
            .name(format!("{name}-up"))
            .spawn(move || gate_up::<F>(&prefix, name, &up, &wait, &finished, tx))
            .map_err(|e| e.to_string())?;
        if let Err(e) = rx.recv().map_err(|_| "the forwarding thread ended at once".to_string()).and_then(|r| r) {
            self.finished.store(true, Ordering::Relaxed);
            let _ = thread.join();
            return Err(e);
        }
        Ok((down, thread))
    }
}

/// What comes down the link, published on this host: used from the link's
/// callback, so a bus frame goes on at once.
struct DownPorts {
    _node: iceoryx2::node::Node<Shared>,
    bus: Outbox<Shared, bus::BusFrames>,
    cal: Outbox<Shared, CalEvent>,
    roster: Outbox<Shared, Roster>,
    tick: Notifier<Shared>,
}

impl DownPorts {
    fn open(prefix: &str, name: &str) -> Result<DownPorts, transport::NetError> {
        let node = outside_node::<Shared>(prefix, &rig::iox_root::path(), &format!("{name}_agent_down"))?;
        Ok(DownPorts {
            bus: Outbox::create(&node, &BUS)?,
            cal: Outbox::create(&node, &CALIBRATE)?,
            roster: Outbox::create(&node, &ROSTER)?,
            tick: notifier::<Shared>(&node, "tick")?,
            _node: node,
        })
    }

    fn forward(&self, m: Down, stop_asked: &AtomicBool) -> Result<(), transport::NetError> {
        match m {
            // (a send and a notification reach the subscribers and listeners there are now)
            Down::Bus(f) => {
                self.bus.send(*f)?;
                notify(&self.tick, TICK_EVENT, "tick")
            }
            Down::Cal(e) => self.cal.send(e),
            Down::Roster(r) => self.roster.send(r),
            Down::End => notify(&self.tick, END_EVENT, "tick"),
            Down::Stop => {
                stop_asked.store(true, Ordering::Relaxed);
                Ok(())
            }
        }
    }
}

/// This host -> link: the unit's frames (on its `done`) and announcements.
fn gate_up<F: Frame>(
    prefix: &str,
    name: &str,
    up: &Publisher<'static>,
    (wait, rt_priority): &(transport::run::WaitStrategy, Option<u8>),
    finished: &AtomicBool,
    ready: std::sync::mpsc::Sender<Result<(), String>>,
) {
    let ports = (|| -> Result<_, transport::NetError> {
        let node = outside_node::<Ipc>(prefix, &rig::iox_root::path(), &format!("{name}_agent_up"))?;
        let frames = Inbox::<Ipc, F>::create(&node, &frame_topic::<F>(), 8)?;
        let announce = Inbox::<Ipc, Announce>::create(&node, &ANNOUNCE, 8)?;
        let done = listener::<Ipc>(&node, "done")?;
        Ok((node, frames, announce, done))
    })();
    let (node, frames, announce, done) = match ports {
        Ok(p) => {
            let _ = ready.send(Ok(()));
            p
        }
        Err(e) => {
            let _ = ready.send(Err(format!("{name}'s services on the agent's host: {e}")));
            return;
        }
    };
    let wait = gate_wait(wait, *rt_priority);
    let put = |m: Up<F>| {
        up.put(m.to_bytes()).wait().map_err(|e| transport::NetError::Protocol(format!("sending on the link: {e}")))
    };
    let _ = wait_until(&node, &done, &wait, Duration::MAX, || {
        if finished.load(Ordering::Relaxed) {
            return Err(transport::NetError::Terminated);
        }
        while let Some(a) = announce.next()? {
            put(Up::Announce(Box::new(a)))?;
        }
        while let Some(f) = frames.next()? {
            put(Up::Frame(f))?;
        }
        // never "ready": the wait goes on until the session is finished
        Ok(false)
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_executables_of_the_units_dir_are_started() {
        use std::os::unix::fs::PermissionsExt;
        let base = std::env::temp_dir().join(format!("agent-bins-{}", std::process::id()));
        let dir = base.join("units");
        std::fs::create_dir_all(&dir).unwrap();
        let dir = dir.canonicalize().unwrap();
        let exe = dir.join("mg2_ecu");
        std::fs::write(&exe, "#!/bin/sh\n").unwrap();
        std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).unwrap();
        std::fs::write(dir.join("notes.txt"), "x").unwrap();
        let outside = base.join("evil");
        std::fs::write(&outside, "#!/bin/sh\n").unwrap();
        std::fs::set_permissions(&outside, std::fs::Permissions::from_mode(0o755)).unwrap();
        std::os::unix::fs::symlink(&outside, dir.join("link")).unwrap();
        assert_eq!(resolve_binary(&dir, "mg2_ecu").unwrap(), exe);
        for (name, why) in [
            ("/bin/sh", "no absolute path"),
            ("../evil", "no absolute path, no `..`"),
            ("link", "leads outside"),
            ("notes.txt", "not an executable"),
            ("nope", "not found"),
            ("", "give a name"),
        ] {
            let e = resolve_binary(&dir, name).unwrap_err();
            assert!(e.to_string().contains(why), "{name}: {e}");
        }
        std::fs::remove_dir_all(&base).unwrap();
    }
}
