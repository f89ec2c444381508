//! Running a network as one process per unit, and looking after them.
//!
//! The launcher builds nothing: it finds each unit's binary (the network
//! file's, or the workspace's build next to its own executable), gives the
//! run a fresh iceoryx2 prefix, cleans what dead runs left behind, writes the
//! run file, starts the plant and waits for it to say `ready`, starts the five
//! controllers, and then watches: progress from the plant, the exit of every
//! child, and Ctrl-C/SIGTERM. Any unit that ends before the plant has
//! finished ends the run, with a message naming it, its exit status and the
//! last lines of its stderr. Stopping sends SIGTERM to every child it started
//! (by PID), then SIGKILL to any still alive 2 s later, and removes the run's
//! shared-memory resources. Children end themselves if the launcher dies
//! (the kernel's parent-death signal; see `bus::unit`).

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use anyhow::Context;
use bus::net::{AnnounceWatch, DownNotices, ProgressWatch, differing_frames};
use bus::run::{RunFile, UnitRun};
use bus::unit::{EXIT_INPUT, EXIT_REFUSED, EXIT_TERMINATED};
use bus::{Announce, INTERFACE_HASH, UnitId};
use iceoryx2::prelude::ipc;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use record::Summary;

use crate::Failure;
use crate::cleanup;

mod swap;
use crate::run::{Output, RunSpec, progress_bar};
pub use swap::request as request_swap;

/// Where iceoryx2 keeps node files and event sockets for this tool's runs
/// (short: socket paths have a length limit).
pub const IOX_ROOT: &str = "/tmp/hev/";
/// How long the plant may take to say `ready`.
const READY_TIMEOUT: Duration = Duration::from_secs(10);
/// How long children get between SIGTERM and SIGKILL.
const STOP_GRACE: Duration = Duration::from_secs(2);
/// The plant waits this much longer for announcements than the launcher.
const PLANT_ANNOUNCE_MARGIN_S: f64 = 3.0;
/// Lines of a failed unit's stderr to show.
const TAIL_LINES: usize = 12;

/// A fresh prefix for a run: the launcher's PID (so a later run can tell a
/// dead run's leftovers from a live one's) and a counter.
pub fn run_prefix() -> String {
    static COUNTER: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos() % 100_000)
        .unwrap_or(0);
    format!("{}{}_{}{:05}_", cleanup::PREFIX_TAG, std::process::id(), n, nanos)
}

/// The workspace's build of a unit: next to this executable.
pub fn default_binary(unit: UnitId) -> PathBuf {
    let dir = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("."));
    dir.join(unit.name())
}

/// Checks that a unit's binary exists and is executable.
pub fn check_binary(unit: UnitId, path: &Path, default: bool) -> Result<(), Failure> {
    use std::os::unix::fs::PermissionsExt;
    let hint = if default {
        "; build the workspace first (`cargo build --release --workspace`), or name a binary in the network file's [units.UNIT] binary"
            .replace("UNIT", unit.name())
    } else {
        String::new()
    };
    match std::fs::metadata(path) {
        Err(_) => Err(Failure::Input(format!("{}: binary {} not found{hint}", unit.name(), path.display()))),
        Ok(m) if !m.is_file() => Err(Failure::Input(format!("{}: {} is not a file", unit.name(), path.display()))),
        Ok(m) if m.permissions().mode() & 0o111 == 0 => {
            Err(Failure::Input(format!("{}: {} is not executable (chmod +x it)", unit.name(), path.display())))
        }
        Ok(_) => Ok(()),
    }
}

struct Unit {
    id: UnitId,
    binary: PathBuf,
    log: PathBuf,
    child: Child,
    status: Option<ExitStatus>,
    started: Instant,
    /// Its announcement, once the launcher has seen one that checks out.
    announced: bool,
    /// Real time: how often it has been started again.
    restarts: u32,
    /// Real time: ended and not started again (the plant holds its safe state).
    gone: bool,
}

impl Unit {
    fn pid(&self) -> u32 {
        self.child.id()
    }

    fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }
}

/// "exited with status 3", "was killed by signal 9 (SIGKILL)".
pub fn describe(status: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exited with status {c}"),
        (None, Some(s)) => {
            let name = Signal::try_from(s).map(|s| s.as_str().to_string()).unwrap_or_else(|_| format!("signal {s}"));
            format!("was killed by signal {s} ({name})")
        }
        _ => "ended".to_string(),
    }
}

/// The last lines of a log.
pub fn tail(path: &Path, n: usize) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(n)..].iter().map(|s| s.to_string()).collect()
}

fn spawn(
    id: UnitId,
    binary: &Path,
    args: &[String],
    run_file: &Path,
    logs: &Path,
    stdout: Stdio,
) -> Result<Unit, Failure> {
    spawn_logged(id, binary, args, run_file, &logs.join(format!("{}.log", id.name())), stdout)
}

fn spawn_logged(
    id: UnitId,
    binary: &Path,
    args: &[String],
    run_file: &Path,
    log: &Path,
    stdout: Stdio,
) -> Result<Unit, Failure> {
    let log = log.to_path_buf();
    let err = File::create(&log).with_context(|| format!("creating {}", log.display()))?;
    // its own process group: stopping the unit stops whatever it started
    // (a wrapper script's children too)
    // a process started during the run (a restart, a swap) injects no one-shot faults
    let restart = log.file_name().is_some_and(|n| {
        let n = n.to_string_lossy();
        n.contains(".restart") || n.contains(".swap")
    });
    let child = Command::new(binary)
        .env(bus::unit::RESTART_ENV, if restart { "1" } else { "0" })
        .process_group(0)
        .args(args)
        .arg("--run")
        .arg(run_file)
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(err)
        .spawn()
        .map_err(|e| Failure::Input(format!("{}: cannot start {}: {e}", id.name(), binary.display())))?;
    Ok(Unit {
        id,
        binary: binary.to_path_buf(),
        log,
        child,
        status: None,
        started: Instant::now(),
        announced: false,
        restarts: 0,
        gone: false,
    })
}

/// Sends SIGTERM to every child's process group, waits up to
/// [`STOP_GRACE`] for the children, then SIGKILLs the groups. Only these
/// groups, which this launcher started (each child leads its own).
fn stop_all(units: &mut [Unit]) {
    let group = |u: &Unit| Pid::from_raw(-(u.pid() as i32));
    for u in units.iter_mut() {
        // also when the child itself is gone: what it started may not be
        let _ = kill(group(u), Signal::SIGTERM);
    }
    let t0 = Instant::now();
    while t0.elapsed() < STOP_GRACE && units.iter_mut().any(|u| u.poll().is_none()) {
        std::thread::sleep(Duration::from_millis(10));
    }
    for u in units.iter_mut() {
        let _ = kill(group(u), Signal::SIGKILL);
        if u.poll().is_none() {
            u.status = u.child.wait().ok();
        }
    }
}

/// Matches announcements to the processes the launcher started: each must
/// name the unit it was started as and carry this build's interface hash.
fn check_announcements(units: &mut [Unit], heard: &[Announce]) -> Result<(), Failure> {
    for a in heard {
        let claimed = a.unit_id();
        // the process itself, or (a wrapper that did not exec) the unit it claims
        let Some(u) = units.iter_mut().skip(1).find(|u| u.pid() == a.pid) else {
            if let Some(c) = claimed
                && let Some(u) = units.iter_mut().skip(1).find(|u| u.id == c)
            {
                check_interface(u, a, " before tick 0")?;
                u.announced = true;
            }
            continue;
        };
        if claimed != Some(u.id) {
            let as_what = claimed.map(|c| c.name().to_string()).unwrap_or_else(|| format!("unit number {}", a.unit));
            return Err(Failure::Input(format!(
                "{} (pid {}, {}) announced itself as {as_what} (build {}); the binary given for {} must be a build of {}",
                u.id.name(),
                u.pid(),
                u.binary.display(),
                a.build(),
                u.id.name(),
                u.id.name()
            )));
        }
        check_interface(u, a, " before tick 0")?;
        u.announced = true;
    }
    Ok(())
}

/// `when`: " before tick 0", or empty during a run.
fn check_interface(u: &Unit, a: &Announce, when: &str) -> Result<(), Failure> {
    if a.interface_hash == INTERFACE_HASH {
        return Ok(());
    }
    let diff = differing_frames(a);
    let frames = if diff.is_empty() {
        "the frame layouts differ".to_string()
    } else {
        format!("frames that differ: {}", diff.join(", "))
    };
    Err(Failure::Input(format!(
        "refusing {} (pid {}, {}, build {}){when}: its interface hash is {:016x}, this network's is {:016x}; {frames}; rebuild it against this workspace's `bus`",
        u.id.name(),
        a.pid,
        u.binary.display(),
        a.build(),
        a.interface_hash,
        INTERFACE_HASH
    )))
}

fn failure_message(u: &Unit, status: &ExitStatus, when: &str) -> String {
    let mut msg = format!("{} (pid {}, {}) {} {when}", u.id.name(), u.pid(), u.binary.display(), describe(status));
    let t = tail(&u.log, TAIL_LINES);
    if t.is_empty() {
        msg.push_str("; its stderr is empty");
    } else {
        msg.push_str(&format!("; last lines of its stderr ({}):", u.log.display()));
        for l in t {
            msg.push_str("\n    ");
            msg.push_str(&l);
        }
    }
    msg
}

/// Real time: a controller's process ended while the plant runs. Starts it
/// again under `restart = "on-failure"` (within its limit), else leaves it
/// lost. Either way the plant carries on.
#[allow(clippy::too_many_arguments)]
fn restart_or_leave(
    u: &mut Unit,
    spec: &RunSpec,
    last_tick: u64,
    down: Option<&DownNotices<ipc::Service>>,
    run_file: &Path,
    logs: &Path,
    prefix: &str,
    root: &Path,
) {
    let st = u.status.unwrap_or_default();
    let cfg = &spec.units[&u.id];
    eprintln!(
        "launch: {} (pid {}) {} at about {:.1} s simulated; the plant applies its safe state",
        u.id.name(),
        u.pid(),
        describe(&st),
        last_tick as f64 * bus::TICK_S
    );
    if let Some(d) = down {
        use std::os::unix::process::ExitStatusExt;
        let notice = bus::UnitDown {
            unit: u.id.index() as u32,
            pid: u.pid(),
            exit_code: st.code().unwrap_or(-1),
            signal: st.signal().unwrap_or(0),
        };
        if let Err(e) = d.send(notice) {
            eprintln!("launch: telling the plant {} is gone: {e}", u.id.name());
        }
    }
    if cfg.restart != crate::network::Restart::OnFailure {
        u.gone = true;
        return;
    }
    if u.restarts >= cfg.restart_limit {
        eprintln!("launch: {} was restarted {} times (restart_limit); it stays lost", u.id.name(), u.restarts);
        u.gone = true;
        return;
    }
    // the dead process's ports go, so they do not count against the services' limits
    let _ = bus::net::cleanup_dead_nodes(prefix, root);
    let n = u.restarts + 1;
    let log = logs.join(format!("{}.restart{n}.log", u.id.name()));
    match spawn_logged(u.id, &u.binary, &cfg.args, run_file, &log, Stdio::null()) {
        Ok(mut new) => {
            new.restarts = n;
            eprintln!(
                "launch: restarted {} as pid {} (restart {n} of at most {}; log {})",
                u.id.name(),
                new.pid(),
                cfg.restart_limit,
                log.display()
            );
            *u = new;
        }
        Err(e) => {
            eprintln!("launch: restarting {}: {e}", u.id.name());
            u.gone = true;
        }
    }
}

/// What to start: the units of the network, or the bare tick loop (the
/// launcher itself as every unit, no physics) for the benchmark.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Units,
    Bare,
}

/// Runs the network as six processes; returns the summary the plant wrote.
pub fn run_network(spec: &RunSpec, out: &Output, stop: &Arc<AtomicBool>) -> Result<Summary, Failure> {
    start(spec, out, stop, Kind::Units)?;
    let path = out.dir.join("summary.json");
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading the plant's {}", path.display()))?;
    let summary: Summary = serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    Ok(summary)
}

/// Runs the bare tick loop as six processes with the spec's wait strategy;
/// returns the plant's wall time from tick 0 to the end (s).
pub fn run_bare(spec: &RunSpec, out: &Output, stop: &Arc<AtomicBool>) -> Result<f64, Failure> {
    start(spec, out, stop, Kind::Bare)?;
    let path = out.dir.join("bare.json");
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    v["wall_time_s"].as_f64().ok_or_else(|| Failure::Runtime(anyhow::anyhow!("{}: no wall_time_s", path.display())))
}

fn start(spec: &RunSpec, out: &Output, stop: &Arc<AtomicBool>, kind: Kind) -> Result<(), Failure> {
    let root = PathBuf::from(IOX_ROOT);
    cleanup::stale_runs(&root);
    std::fs::create_dir_all(&root).with_context(|| format!("creating {}", root.display()))?;
    let logs = out.dir.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    // binaries
    let mut binaries = Vec::new();
    for u in UnitId::ALL {
        let cfg = &spec.units[&u];
        match kind {
            Kind::Units => {
                let (path, default) = match &cfg.binary {
                    Some(b) => (b.clone(), false),
                    None => (default_binary(u), true),
                };
                check_binary(u, &path, default)?;
                binaries.push((u, path, cfg.args.clone()));
            }
            Kind::Bare => {
                let me = std::env::current_exe().context("finding the launcher's own executable")?;
                binaries.push((u, me, vec!["bare-unit".to_string(), u.name().to_string()]));
            }
        }
    }
    let prefix = run_prefix();
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let run = RunFile {
        iceoryx_prefix: prefix.clone(),
        iceoryx_root: root.clone(),
        launcher_pid: Some(std::process::id()),
        network: spec.network_path.display().to_string(),
        vehicle: abs(&spec.vehicle_path),
        cycle: if spec.cycle_source == "udds" {
            "udds".into()
        } else {
            abs(Path::new(&spec.cycle_source)).display().to_string()
        },
        initial_soc_frac: spec.initial_soc_frac,
        ticks: spec.ticks,
        out_dir: abs(&out.dir),
        raster_ms: spec.raster_ms,
        record_mdf: spec.record,
        record_csv: spec.record_csv,
        wait: spec.wait,
        stall_timeout_s: spec.stall_timeout_s,
        // the launcher judges the announcements first (it knows which
        // process it started as which unit); the plant's own limit is later
        announce_timeout_s: spec.announce_timeout_s + PLANT_ANNOUNCE_MARGIN_S,
        latency_probe_ticks: spec.latency_probe_ticks,
        max_wall_s: spec.max_wall_s,
        realtime: spec.realtime,
        lost_after_misses: spec.lost_after_misses,
        rt_priority: spec.rt_priority,
        units: binaries
            .iter()
            .map(|(u, p, _)| {
                let unit = UnitRun {
                    binary: abs(p),
                    cpus: spec.cpus.get(u).cloned().unwrap_or_default(),
                    params: spec.units[u].params.clone(),
                    fault: spec.units[u].fault,
                };
                (u.name().to_string(), unit)
            })
            .collect(),
    };
    let run_file = abs(&out.dir.join("run.toml"));
    run.save(&run_file).with_context(|| format!("writing {}", run_file.display()))?;
    let _ = std::fs::remove_file(out.dir.join("summary.json"));
    let _ = std::fs::remove_file(out.dir.join("bare.json"));

    if spec.realtime
        && let Some(p) = spec.rt_priority
    {
        // say it here, plainly, where the units could only say it in their logs
        let probe = std::thread::spawn(move || bus::clock::set_fifo_priority(p));
        if let Ok(Err(e)) = probe.join() {
            eprintln!("launch: {e}");
        }
    }
    let result = supervise(spec, out, stop, &binaries, &run_file, &logs, &prefix, &root);
    // whatever happened: this run's leftovers go
    cleanup::run(&prefix, &root);
    result
}

#[allow(clippy::too_many_arguments)]
fn supervise(
    spec: &RunSpec,
    out: &Output,
    stop: &Arc<AtomicBool>,
    binaries: &[(UnitId, PathBuf, Vec<String>)],
    run_file: &Path,
    logs: &Path,
    prefix: &str,
    root: &Path,
) -> Result<(), Failure> {
    let mut units: Vec<Unit> = Vec::new();
    // the plant first: it owns the barrier, and says when its ports exist
    let (_, plant_bin, plant_args) = &binaries[0];
    let mut plant = spawn(UnitId::Plant, plant_bin, plant_args, run_file, logs, Stdio::piped())?;
    let (tx, rx) = mpsc::channel::<String>();
    if let Some(stdout) = plant.child.stdout.take() {
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
    }
    let t0 = Instant::now();
    loop {
        if rx.try_recv().is_ok_and(|l| l.trim() == "ready") {
            break;
        }
        if let Some(st) = plant.poll() {
            let msg = failure_message(&plant, &st, "before it was ready");
            return Err(if st.code() == Some(EXIT_INPUT as i32) {
                Failure::Input(msg)
            } else {
                Failure::Runtime(anyhow::anyhow!(msg))
            });
        }
        if stop.load(Ordering::Relaxed) {
            stop_all(std::slice::from_mut(&mut plant));
            return Err(Failure::Interrupted);
        }
        if t0.elapsed() > READY_TIMEOUT {
            stop_all(std::slice::from_mut(&mut plant));
            return Err(Failure::Runtime(anyhow::anyhow!(
                "the plant ({}) did not say it was ready within {} s",
                plant.binary.display(),
                READY_TIMEOUT.as_secs()
            )));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    units.push(plant);
    // the launcher listens to the announcements too: it knows which process
    // it started as which unit
    let announcements = AnnounceWatch::<ipc::Service>::open(prefix, root, "launch_announce").ok();
    for (u, bin, args) in &binaries[1..] {
        match spawn(*u, bin, args, run_file, logs, Stdio::null()) {
            Ok(x) => units.push(x),
            Err(e) => {
                stop_all(&mut units);
                return Err(e);
            }
        }
    }
    let watch = ProgressWatch::<ipc::Service>::open(prefix, root, "launch").ok();
    let down = if spec.realtime { DownNotices::<ipc::Service>::open(prefix, root, "launch_down").ok() } else { None };
    let mut swapper = if spec.realtime { swap::Swapper::open(prefix, root) } else { None };
    let bar = progress_bar(spec.ticks, out.progress);
    let started = Instant::now();
    let announce_limit = Duration::from_secs_f64(spec.announce_timeout_s);
    let mut last_tick = 0u64;
    // the plant reports progress from tick 0 on (after every unit is ready)
    let mut ticking = false;
    let outcome: Result<(), Failure> = loop {
        if stop.load(Ordering::Relaxed) {
            break Err(Failure::Interrupted);
        }
        if let Some(p) = watch.as_ref().and_then(|w| w.latest()) {
            last_tick = p.tick;
            ticking = true;
            crate::run::update_bar(&bar, p.tick, started);
        }
        let heard: Vec<Announce> = announcements.as_ref().map(|w| w.drain()).unwrap_or_default();
        // before tick 0: is every controller the unit it was started as, of
        // this interface, and has it said so in time?
        if !ticking && announcements.is_some() {
            if let Err(e) = check_announcements(&mut units, &heard) {
                break Err(e);
            }
            for u in units.iter_mut() {
                u.poll();
            }
            if let Some(u) =
                units[1..].iter().find(|u| !u.announced && u.started.elapsed() > announce_limit && u.status.is_none())
            {
                break Err(Failure::Input(format!(
                    "{} (pid {}, {}) did not announce itself within {:.1} s of starting; a unit binary of this network announces its unit and interface on the run's `announce` service before tick 0 (is it a build of this project's {}?)",
                    u.id.name(),
                    u.pid(),
                    u.binary.display(),
                    spec.announce_timeout_s,
                    u.id.name()
                )));
            }
        }
        // real time: a restarted unit must announce the unit it was started as, of this interface
        if ticking && units.iter().any(|u| !u.announced && !u.gone) {
            if let Err(e) = check_announcements(&mut units, &heard) {
                eprintln!("launch: {e}");
                for u in units[1..].iter_mut().filter(|u| !u.announced && !u.gone) {
                    let _ = kill(Pid::from_raw(-(u.pid() as i32)), Signal::SIGKILL);
                    u.gone = true;
                }
            }
            for u in units[1..].iter_mut().filter(|u| !u.announced && !u.gone) {
                if u.started.elapsed() > announce_limit {
                    eprintln!(
                        "launch: restarted {} (pid {}) did not announce itself within {:.1} s; stopping it, it stays lost",
                        u.id.name(),
                        u.pid(),
                        spec.announce_timeout_s
                    );
                    let _ = kill(Pid::from_raw(-(u.pid() as i32)), Signal::SIGKILL);
                    u.gone = true;
                }
            }
        }
        // real time: `launch swap` from another terminal
        if let Some(sw) = swapper.as_mut() {
            sw.requests(&units, ticking, run_file, logs);
            sw.refresh();
            sw.advance(&mut units, &heard, last_tick, announce_limit);
        }
        // the plant done: the controllers follow it out
        if let Some(st) = units[0].poll() {
            if st.success() {
                let t = Instant::now();
                while t.elapsed() < Duration::from_secs(3) && units.iter_mut().any(|u| u.poll().is_none()) {
                    std::thread::sleep(Duration::from_millis(5));
                }
                let late: Vec<String> =
                    units.iter_mut().filter_map(|u| u.poll().is_none().then(|| u.id.name().to_string())).collect();
                if !late.is_empty() {
                    eprintln!("launch: {} did not end after the run; stopping them", late.join(", "));
                }
                break Ok(());
            }
            // a refusal: the launcher's account names the binary it started
            if !ticking
                && let Some(w) = &announcements
                && let Err(e) = check_announcements(&mut units, &w.drain())
            {
                break Err(e);
            }
            let when = if !ticking {
                "before tick 0".to_string()
            } else {
                format!("at about {:.1} s simulated", last_tick as f64 * bus::TICK_S)
            };
            let msg = failure_message(&units[0], &st, &when);
            break Err(match st.code() {
                Some(c) if c == EXIT_REFUSED as i32 || c == EXIT_INPUT as i32 => Failure::Input(msg),
                Some(c) if c == EXIT_TERMINATED as i32 && stop.load(Ordering::Relaxed) => Failure::Interrupted,
                _ => Failure::Runtime(anyhow::anyhow!(msg)),
            });
        }
        // a controller gone while the plant runs ends the run (status 0
        // included: a unit ends only after the plant has ended the run)
        let handing_over = |i: usize| swapper.as_ref().is_some_and(|s| s.is_handing_over(i));
        if let Some(i) = (1..units.len()).find(|&i| !units[i].gone && !handing_over(i) && units[i].poll().is_some()) {
            if let Some(p) = watch.as_ref().and_then(|w| w.latest()) {
                last_tick = p.tick;
            }
            if last_tick >= spec.ticks && units[i].status.is_some_and(|st| st.success()) {
                // the plant has ended the run: the controllers leave first
                if units[0].poll().is_none() {
                    std::thread::sleep(Duration::from_millis(5));
                }
                continue;
            }
            // real time: the plant goes on with the unit's safe state; the
            // launcher starts it again if the network says so
            if spec.realtime && ticking && units[0].poll().is_none() {
                restart_or_leave(&mut units[i], spec, last_tick, down.as_ref(), run_file, logs, prefix, root);
                if !units[i].gone
                    && let Some(sw) = swapper.as_mut()
                {
                    sw.restarted(units[i].id, units[i].pid());
                }
                continue;
            }
            // the plant may be ending the run, or have a better account (a refusal): give it a moment
            let t = Instant::now();
            while t.elapsed() < Duration::from_millis(1500) && units[0].poll().is_none() {
                std::thread::sleep(Duration::from_millis(5));
            }
            let plant_st = units[0].poll();
            let st = units[i].status.unwrap_or_default();
            if st.success() && plant_st.is_some_and(|p| p.success()) {
                continue; // the run ended; the plant's branch above reports it
            }
            if let Some(pst) = plant_st
                && pst.code() == Some(EXIT_REFUSED as i32)
            {
                break Err(Failure::Input(failure_message(&units[0], &pst, "before tick 0")));
            }
            let when = if !ticking && !units[i].announced {
                "before it announced itself".to_string()
            } else if !ticking {
                "before tick 0".to_string()
            } else if last_tick == 0 {
                "at the start of the run".to_string()
            } else {
                format!("at about {:.1} s simulated", last_tick as f64 * bus::TICK_S)
            };
            let mut msg = failure_message(&units[i], &st, &when);
            if st.success() {
                msg.push_str("\n  (a unit ends only when the plant ends the run)");
            }
            break Err(if st.code() == Some(EXIT_INPUT as i32) || st.code() == Some(EXIT_REFUSED as i32) || !ticking {
                Failure::Input(msg)
            } else {
                Failure::Runtime(anyhow::anyhow!(msg))
            });
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    bar.finish_and_clear();
    drop(watch);
    if let Some(u) = swapper.as_mut().and_then(|s| s.take_pending()) {
        units.push(u);
    }
    stop_all(&mut units);
    outcome
}
