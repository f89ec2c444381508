//! Running a network as one process per unit, and looking after them.
//!
//! The launcher builds nothing: it finds each unit's binary (the network
//! file's, or the workspace's build next to its own executable), gives the
//! run a fresh iceoryx2 prefix, cleans what dead runs left behind, writes the
//! run file, starts the plant and waits for it to say `ready`, starts the five
//! controllers, and then watches ([`supervisor`]): the announcements before
//! tick 0, progress from the plant, the exit of every child, and
//! Ctrl-C/SIGTERM. Stopping sends SIGTERM to every child it started (by
//! PID), then SIGKILL to any still alive 2 s later, and removes the run's
//! shared-memory resources. Children end themselves if the launcher dies
//! (the kernel's parent-death signal; see `transport::unit`).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use bus::UnitId;
use record::Summary;
use transport::run::{RunFile, UnitRun};

use crate::cleanup;
use crate::spec::{Output, RunSpec};
use crate::{Failure, abs};

mod announce;
pub mod child;
mod supervisor;
mod swap;

pub use swap::request as request_swap;

/// The plant waits this much longer for announcements than the launcher.
const PLANT_ANNOUNCE_MARGIN_S: f64 = 3.0;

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

/// What to start: the units of the network, or the bare tick loop (the
/// launcher itself as every unit, no physics) for the benchmark.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Units,
    Bare,
}

/// A unit to start: its binary and extra arguments.
#[derive(Debug, Clone)]
pub(crate) struct UnitBinary {
    pub unit: UnitId,
    pub binary: PathBuf,
    pub args: Vec<String>,
}

/// Runs the network as six processes; returns the summary the plant wrote.
pub fn run_network(spec: &RunSpec, out: &Output, stop: &Arc<AtomicBool>) -> Result<Summary, Failure> {
    start(spec, out, stop, Kind::Units)?;
    Ok(record::summary::read_json(&out.dir)?)
}

/// Runs the bare tick loop as six processes with the spec's wait strategy;
/// returns the plant's wall time from tick 0 to the end (s).
pub fn run_bare(spec: &RunSpec, out: &Output, stop: &Arc<AtomicBool>) -> Result<f64, Failure> {
    start(spec, out, stop, Kind::Bare)?;
    let path = out.dir.join("bare.json");
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let v: crate::bare::BareResult =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    Ok(v.wall_time_s)
}

fn binaries(spec: &RunSpec, kind: Kind) -> Result<Vec<UnitBinary>, Failure> {
    let mut out = Vec::new();
    for unit in UnitId::ALL {
        let cfg = &spec.units[&unit];
        out.push(match kind {
            Kind::Units if cfg.remote.is_some() => remote_unit(unit, cfg)?,
            Kind::Units => {
                let (binary, default) = match &cfg.binary {
                    Some(b) => (b.clone(), false),
                    None => (default_binary(unit), true),
                };
                check_binary(unit, &binary, default)?;
                UnitBinary { unit, binary, args: cfg.args.clone() }
            }
            Kind::Bare => {
                let me = std::env::current_exe().context("finding the launcher's own executable")?;
                UnitBinary { unit, binary: me, args: vec!["bare-unit".to_string(), unit.name().to_string()] }
            }
        });
    }
    Ok(out)
}

/// A unit on another host: this launch's `remote-unit`, which asks the
/// host's agent to start it and stands in for it here.
fn remote_unit(unit: UnitId, cfg: &crate::network::UnitConfig) -> Result<UnitBinary, Failure> {
    let Some(r) = &cfg.remote else {
        return Err(Failure::Input(format!("{}: not a remote unit", unit.name())));
    };
    if !cfg!(feature = "remote") {
        return Err(Failure::Input(format!("{} runs on host `{}`: {}", unit.name(), r.host, crate::NO_REMOTE)));
    }
    let me = std::env::current_exe().context("finding the launcher's own executable")?;
    let mut args = vec!["remote-unit".to_string()];
    for (k, v) in [
        ("--host", &r.host),
        ("--endpoint", &r.endpoint),
        ("--unit", &unit.name().to_string()),
        ("--binary", &r.binary),
    ] {
        args.extend([k.to_string(), v.clone()]);
    }
    for a in &cfg.args {
        args.extend(["--unit-arg".to_string(), a.clone()]);
    }
    Ok(UnitBinary { unit, binary: me, args })
}

/// The run file of a network run.
fn run_file(spec: &RunSpec, prefix: &str, root: &Path, out_dir: &Path, binaries: &[UnitBinary]) -> RunFile {
    // a built-in cycle by its name (`udds`, `hwfet`), a file by its absolute path
    let cycle = match driver::cycle::built_in_name(&spec.cycle_source) {
        Some(name) => name.to_string(),
        None => abs(Path::new(&spec.cycle_source)).display().to_string(),
    };
    let mut run =
        RunFile::new(prefix, root, &abs(&spec.vehicle_path), &cycle, spec.initial_soc_frac, spec.ticks, &abs(out_dir));
    run.network = spec.network_path.display().to_string();
    run.raster_ms = spec.raster_ms;
    run.record_mdf = spec.record;
    run.record_csv = spec.record_csv;
    run.wait = spec.wait;
    run.stall_timeout_s = spec.stall_timeout_s;
    // the launcher judges the announcements first (it knows which process
    // it started as which unit); the plant's own limit is later
    run.announce_timeout_s = spec.announce_timeout_s + PLANT_ANNOUNCE_MARGIN_S;
    run.latency_probe_ticks = spec.latency_probe_ticks;
    run.max_wall_s = spec.max_wall_s;
    run.realtime = spec.realtime;
    run.lost_after_misses = spec.lost_after_misses;
    run.rt_priority = spec.rt_priority;
    run.characteristics = spec.characteristics.clone();
    run.calibration = spec.calibration.clone();
    run.xcp = spec.xcp.clone();
    for b in binaries {
        let unit = UnitRun {
            binary: abs(&b.binary),
            cpus: spec.cpus.get(&b.unit).cloned().unwrap_or_default(),
            params: spec.units[&b.unit].params.clone(),
            fault: spec.units[&b.unit].fault,
        };
        run.units.insert(b.unit.name().to_string(), unit);
    }
    run
}

fn start(spec: &RunSpec, out: &Output, stop: &Arc<AtomicBool>, kind: Kind) -> Result<(), Failure> {
    // held until the run's processes and files are gone
    let held = crate::iox_root::hold()?;
    let root = held.path().to_path_buf();
    cleanup::stale_runs(&root);
    let logs = out.dir.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("creating {}", logs.display()))?;
    let binaries = binaries(spec, kind)?;
    let prefix = run_prefix();
    let run_path = abs(&out.dir.join("run.toml"));
    run_file(spec, &prefix, &root, &out.dir, &binaries)
        .save(&run_path)
        .with_context(|| format!("writing {}", run_path.display()))?;
    let _ = std::fs::remove_file(out.dir.join("summary.json"));
    let _ = std::fs::remove_file(out.dir.join("bare.json"));
    if spec.realtime
        && let Some(p) = spec.rt_priority
    {
        // say it here, plainly, where the units could only say it in their logs
        let probe = std::thread::spawn(move || transport::clock::set_fifo_priority(p));
        if let Ok(Err(e)) = probe.join() {
            tracing::warn!("{e}");
        }
    }
    let paths = supervisor::Paths { run_file: &run_path, logs: &logs, prefix: &prefix, root: &root };
    let result = supervisor::supervise(spec, out, stop, &binaries, &paths);
    // whatever happened: this run's leftovers go
    cleanup::run(&prefix, &root);
    result
}
