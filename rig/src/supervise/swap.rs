//! A unit swapped for another build during a running real-time session
//! (`launch swap RUN UNIT=BINARY`, from another terminal), without stopping
//! the plant.
//!
//! `launch swap` sends a [`SwapRequest`] on the run's `swap` service; the
//! launcher of the run checks the binary, starts it as the unit and waits
//! for its announcement (the unit it was started as, this network's
//! interface hash). The new process steps in the shadow of the old one
//! meanwhile, sending nothing. Then the launcher publishes a [`Roster`]
//! that names the new process from a tick a little ahead (both processes
//! read it before that tick): on that tick the old process goes silent and
//! the new one speaks, so the unit changes hands at a tick boundary with no
//! frame missing and none twice. The old process leaves (status 0) 250
//! ticks later, so that its teardown does not fall on the new one's first
//! ticks, at the lowest priority. A binary that fails a check is
//! stopped and the old process never stops speaking. Every step is
//! answered on `swap_reply`, which `launch swap` prints.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bus::{Announce, INTERFACE_HASH, UnitId};
use nix::sys::signal::kill;
use nix::unistd::Pid;
use transport::Ipc;
use transport::messages::{Roster, SwapReply, SwapRequest};
use transport::port::{Endpoint, Inbox, Outbox};
use transport::run::RunFile;
use transport::service::{ROSTER, SWAP, SWAP_REPLY};

use super::announce::{Unit, check_interface, wrong_unit};
use super::child::{Child, Spawn, Start, describe};
use crate::builds::check_binary;
use crate::failure::Failure;

/// The new process takes over this many ticks after its announcement
/// checked out (the launcher knows the tick to within the plant's progress
/// reports, every 100 ticks in real time).
const TAKEOVER_TICKS: u64 = 300;
/// How long the old process may take to leave after the takeover tick.
const LEAVE_TICKS: u64 = 3000;

struct Pending {
    request_id: u64,
    /// The unit's place in the launcher's list.
    index: usize,
    new: Unit,
    /// The first tick the new process speaks, once its announcement checked out.
    from_tick: Option<u64>,
}

/// The launcher's ports of a real-time session: it publishes the
/// [`Roster`], takes `launch swap`'s [`SwapRequest`]s and answers them.
struct Control {
    roster: Outbox<Ipc, Roster>,
    requests: Inbox<Ipc, SwapRequest>,
    replies: Outbox<Ipc, SwapReply>,
}

/// The launcher's side of hot swaps (and the roster restarts update).
pub(super) struct Swapper {
    control: Control,
    roster: Roster,
    pending: Option<Pending>,
    swaps: u32,
    last_publish: Instant,
}

/// How often the launcher publishes an unchanged roster again.
const REPUBLISH_EVERY: Duration = Duration::from_millis(20);

/// An FMU or a C library swapped in (by its extension): the unit host that
/// runs it and its arguments, once the FMU's description binds to the unit
/// (with the run's parameters and the unit's map); `None` for a binary.
fn foreign_swap(unit: UnitId, file: &Path, run_file: &Path) -> Result<Option<(PathBuf, Vec<String>)>, String> {
    use transport::run::ForeignKind;
    let Some(kind) = crate::network::foreign_kind_of(file) else {
        return Ok(None);
    };
    let flag = match kind {
        ForeignKind::Fmu => "--fmu",
        ForeignKind::Library => "--library",
        ForeignKind::Python => {
            return Err(format!(
                "{}: a Python unit is swapped in at the start (launch run --swap), not live",
                file.display()
            ));
        }
    };
    if !file.is_file() {
        return Err(format!("{}: no such file", file.display()));
    }
    let abs = std::fs::canonicalize(file).map_err(|e| format!("{}: {e}", file.display()))?;
    if kind == ForeignKind::Fmu {
        let run = RunFile::load(run_file).map_err(|e| e.to_string())?;
        let map = run.foreign(unit).map(|f| f.fmu_map.clone()).unwrap_or_default();
        let fmu = foreign::FmuFile::open(&abs).map_err(|e| e.to_string())?;
        foreign::bind(&fmu.desc, unit, &map, &run.params(unit)).map_err(|e| format!("{}: {e}", abs.display()))?;
    }
    let args = ["--unit", unit.name(), flag].iter().map(|s| s.to_string()).chain([abs.display().to_string()]).collect();
    Ok(Some((crate::builds::unit_host_binary(), args)))
}

impl Swapper {
    /// Its ports, on the launcher's node of the run.
    pub(super) fn open(ep: &Endpoint<Ipc>) -> Option<Swapper> {
        let control = (|| -> Result<Control, transport::NetError> {
            let (roster, requests, replies) = (ep.outbox(&ROSTER)?, ep.inbox(&SWAP)?, ep.outbox(&SWAP_REPLY)?);
            Ok(Control { roster, requests, replies })
        })();
        match control {
            Ok(control) => Some(Swapper {
                control,
                roster: Roster::default(),
                pending: None,
                swaps: 0,
                last_publish: Instant::now(),
            }),
            Err(e) => {
                tracing::warn!("`launch swap` will not reach this run: {e}");
                None
            }
        }
    }

    fn say(&self, id: u64, status: u32, msg: &str) {
        if status == SwapReply::FAILED {
            tracing::warn!("{msg}");
        } else {
            tracing::info!("{msg}");
        }
        let _ = self.control.replies.send(SwapReply::new(id, status, msg));
    }

    /// Takes new requests: checks the binary and starts it as the unit.
    pub(super) fn requests(&mut self, units: &[Unit], ticking: bool, run_file: &Path, logs: &Path) {
        for r in self.control.requests.drain().unwrap_or_default() {
            let id = r.request_id;
            if let Some(p) = &self.pending {
                self.say(id, SwapReply::FAILED, &format!("swap refused: a swap of {} is in progress", p.new.id.name()));
                continue;
            }
            if !ticking {
                self.say(
                    id,
                    SwapReply::FAILED,
                    "swap refused: the run has not reached tick 0 yet; try again in a moment",
                );
                continue;
            }
            let Some(unit) = r.unit_id().filter(|u| *u != UnitId::Plant) else {
                self.say(id, SwapReply::FAILED, "swap refused: not a controller of this network");
                continue;
            };
            let Some(index) = units.iter().position(|u| u.id == unit) else {
                self.say(id, SwapReply::FAILED, &format!("swap refused: this run has no {}", unit.name()));
                continue;
            };
            let requested = PathBuf::from(r.binary());
            let (binary, args) = match foreign_swap(unit, &requested, run_file) {
                Ok(Some(host)) => host,
                Ok(None) => (requested, Vec::new()),
                Err(e) => {
                    self.say(id, SwapReply::FAILED, &format!("swap refused: {e}"));
                    continue;
                }
            };
            if let Err(e) = check_binary(unit, &binary, false) {
                self.say(id, SwapReply::FAILED, &format!("swap refused: {e}"));
                continue;
            }
            // the process that speaks now is named (until the new one takes over)
            let i = unit.index();
            (self.roster.pid[i], self.roster.prev_pid[i], self.roster.since_tick[i]) = (units[index].pid(), 0, 0);
            self.publish();
            self.swaps += 1;
            let log = logs.join(format!("{}.swap{}.log", unit.name(), self.swaps));
            match Child::spawn(Spawn::unit(unit.name(), &binary, &args, run_file, &log, Start::Swap)) {
                Ok(new) => {
                    let new = Unit::new(unit, new);
                    self.say(
                        id,
                        SwapReply::PROGRESS,
                        &format!(
                            "started {} as pid {} for {}; waiting for its announcement (log {})",
                            r.binary(),
                            new.pid(),
                            unit.name(),
                            log.display()
                        ),
                    );
                    self.pending = Some(Pending { request_id: id, index, new, from_tick: None });
                }
                Err(e) => self.say(id, SwapReply::FAILED, &format!("swap failed: {e}")),
            }
        }
    }

    /// Moves the pending swap on: its announcement checked, the roster
    /// published, the old process gone and the new one in its place.
    pub(super) fn advance(&mut self, units: &mut [Unit], heard: &[Announce], last_tick: u64, announce_limit: Duration) {
        let Some(mut p) = self.pending.take() else {
            return;
        };
        let (id, unit) = (p.request_id, p.new.id);
        if let Some(st) = p.new.proc.poll() {
            let t = p.new.proc.tail(6).join(" | ");
            let msg = format!(
                "swap failed: {} (pid {}) {} before it took over; {} stays as it was; its stderr: {t}",
                p.new.proc.binary().display(),
                p.new.pid(),
                describe(&st),
                unit.name()
            );
            self.say(id, SwapReply::FAILED, &msg);
            return;
        }
        if p.from_tick.is_none() {
            for a in heard.iter().filter(|a| a.pid == p.new.pid()) {
                let refused = if a.unit_id() != Some(unit) {
                    Some(wrong_unit(&p.new, p.new.pid(), a, "").to_string())
                } else {
                    check_interface(&p.new, a, "").err().map(|e| e.to_string())
                };
                if let Some(why) = refused {
                    p.new.proc.kill();
                    self.say(id, SwapReply::FAILED, &format!("swap: {why}; {} stays as it was", unit.name()));
                    return;
                }
                if a.state == Announce::READY {
                    let from = last_tick + TAKEOVER_TICKS;
                    let i = unit.index();
                    self.roster.prev_pid[i] = units[p.index].pid();
                    self.roster.pid[i] = p.new.pid();
                    self.roster.since_tick[i] = from;
                    self.publish();
                    p.new.announced = true;
                    p.from_tick = Some(from);
                    self.say(
                        id,
                        SwapReply::PROGRESS,
                        &format!(
                            "pid {} (build {}) announced itself as {} with this network's interface {INTERFACE_HASH:016x}; it takes over at tick {from}",
                            p.new.pid(),
                            a.build(),
                            unit.name()
                        ),
                    );
                    break;
                }
            }
            if p.from_tick.is_none() && p.new.proc.age() > announce_limit {
                p.new.proc.kill();
                let msg = format!(
                    "swap failed: {} (pid {}) did not announce itself within {:.1} s; {} stays as it was",
                    p.new.proc.binary().display(),
                    p.new.pid(),
                    announce_limit.as_secs_f64(),
                    unit.name()
                );
                self.say(id, SwapReply::FAILED, &msg);
                return;
            }
        }
        if let Some(from) = p.from_tick {
            let old = &mut units[p.index];
            // the old process leaves by itself after the takeover tick; a lost one has nothing to hand over
            let left = old.gone || old.proc.poll().is_some();
            let late = last_tick > from + LEAVE_TICKS;
            if left || late {
                if !left {
                    tracing::warn!("{} (pid {}) did not leave after tick {from}; stopping it", unit.name(), old.pid());
                    old.proc.kill();
                }
                let old_pid = old.pid();
                let msg = format!(
                    "swapped: {} is pid {} ({}) from tick {from}; pid {old_pid} left",
                    unit.name(),
                    p.new.pid(),
                    p.new.proc.binary().display()
                );
                *old = p.new;
                self.say(id, SwapReply::DONE, &msg);
                return;
            }
        }
        self.pending = Some(p);
    }

    /// Whether unit `i`'s process ending is the pending swap's old process
    /// leaving (not a failure).
    pub(super) fn is_handing_over(&self, i: usize) -> bool {
        self.pending.as_ref().is_some_and(|p| p.index == i && p.from_tick.is_some())
    }

    /// A unit restarted as `pid`: the roster names it from now on (a
    /// process started during the run speaks only once named).
    pub(super) fn restarted(&mut self, unit: UnitId, pid: u32) {
        let i = unit.index();
        (self.roster.pid[i], self.roster.prev_pid[i], self.roster.since_tick[i]) = (pid, 0, 0);
        self.publish();
    }

    /// Publishes the roster again now and then, so that a process that has
    /// just subscribed gets it (iceoryx2 hands a late subscriber the
    /// history when the publisher next acts).
    pub(super) fn refresh(&mut self) {
        if self.roster != Roster::default() && self.last_publish.elapsed() > REPUBLISH_EVERY {
            self.publish();
        }
    }

    fn publish(&mut self) {
        self.last_publish = Instant::now();
        tracing::debug!("roster: {:?}", self.roster);
        if let Err(e) = self.control.roster.send(self.roster) {
            tracing::warn!("publishing the roster: {e}");
        }
    }

    /// The pending swap's new process, if any (the run is ending: it is stopped with the others).
    pub(super) fn take_pending(&mut self) -> Option<Unit> {
        self.pending.take().map(|p| {
            self.say(p.request_id, SwapReply::FAILED, "swap failed: the run ended first");
            p.new
        })
    }
}

/// `launch swap RUN UNIT=BINARY`: asks the launcher of the real-time run
/// whose output directory is `run_dir` to swap the unit, printing its
/// answers through `say`; returns the final one.
pub fn request(
    run_dir: &Path,
    unit: UnitId,
    binary: &Path,
    timeout: Duration,
    mut say: impl FnMut(&str),
) -> Result<String, Failure> {
    // a real-time session runs on this machine: this process takes only what it leaves idle
    transport::clock::set_idle_priority();
    let run_file = run_dir.join("run.toml");
    if !run_file.exists() {
        return Err(Failure::Input(format!(
            "{}: no run.toml; give the output directory of a running `launch run` (its --out)",
            run_dir.display()
        )));
    }
    let run = RunFile::load(&run_file).map_err(|e| Failure::Input(e.to_string()))?;
    if !run.realtime {
        return Err(Failure::Input(format!(
            "{}: that run is in lockstep; units are swapped during a real-time run (mode = \"realtime\" or --realtime), or between runs with `launch run --swap`",
            run_dir.display()
        )));
    }
    let alive = run.launcher_pid.is_some_and(|p| kill(Pid::from_raw(p as i32), None).is_ok());
    if !alive || run_dir.join("summary.json").exists() {
        return Err(Failure::Input(format!(
            "{}: that run is not running (its launcher{} is gone, or it has finished)",
            run_dir.display(),
            run.launcher_pid.map(|p| format!(", pid {p},")).unwrap_or_default()
        )));
    }
    check_binary(unit, binary, false)?;
    let abs = std::path::absolute(binary).unwrap_or_else(|_| binary.to_path_buf());
    let nanos =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.subsec_nanos()).unwrap_or(0);
    let id = ((std::process::id() as u64) << 32) | nanos as u64;
    let req = SwapRequest::new(id, unit, &abs.display().to_string())
        .ok_or_else(|| Failure::Input(format!("{}: the path is longer than 1024 bytes", abs.display())))?;
    let connect = || -> Result<_, transport::NetError> {
        let ep = Endpoint::<Ipc>::open(&run.iceoryx_prefix, &run.iceoryx_root, "launch_swap")?;
        let (replies, requests) = (ep.inbox(&SWAP_REPLY)?, ep.outbox(&SWAP)?);
        Ok((ep, replies, requests))
    };
    let (_ep, replies, requests) = connect().map_err(|e| Failure::runtime(format!("connecting to the run: {e}")))?;
    // the reply subscription must see the request's answers: send after subscribing
    requests.send(req).map_err(Failure::runtime)?;
    let t0 = Instant::now();
    loop {
        for r in replies.drain().map_err(Failure::runtime)?.into_iter().filter(|r| r.request_id == id) {
            let m = r.message();
            match r.status {
                SwapReply::DONE => return Ok(m),
                SwapReply::FAILED => return Err(Failure::runtime(m)),
                _ => say(&m),
            }
        }
        if t0.elapsed() > timeout {
            return Err(Failure::runtime(format!(
                "no answer from the run's launcher within {:.0} s (is {} a running real-time run?)",
                timeout.as_secs_f64(),
                run_dir.display()
            )));
        }
        if kill(Pid::from_raw(run.launcher_pid.unwrap_or(0) as i32), None).is_err() {
            return Err(Failure::runtime("the run's launcher ended before the swap completed"));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}
