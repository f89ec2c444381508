//! What a network run starts: each unit's binary and arguments (the
//! workspace's build, the network's, the remote gateway's stand-in, or the
//! launcher itself for the bare loop), the run's prefix, and its run file.

use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

use anyhow::Context;
use bus::UnitId;
use transport::run::{RunFile, UnitRun};

use crate::builds::{check_binary, default_binary, remote_unit_binary};
use crate::cleanup;
use crate::failure::{Failure, abs};
use crate::network::UnitConfig;
use crate::spec::RunSpec;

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

/// A fresh prefix for a run of the iceoryx2 root `root`, marked there from
/// now to its cleanup ([`cleanup::mark`]): every run that makes files in a
/// root starts with this, so a killed launcher's run is always found stale.
pub fn new_run(root: &std::path::Path) -> Result<String, crate::Failure> {
    let prefix = run_prefix();
    cleanup::mark(&prefix, root)
        .map_err(|e| crate::Failure::runtime(format!("marking the run in {}: {e}", root.display())))?;
    Ok(prefix)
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

pub(super) fn binaries(spec: &RunSpec, kind: Kind) -> Result<Vec<UnitBinary>, Failure> {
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

/// A unit on another host: the remote gateway's `remote_unit`, which asks
/// the host's agent to start it and stands in for it here.
fn remote_unit(unit: UnitId, cfg: &UnitConfig) -> Result<UnitBinary, Failure> {
    let Some(r) = &cfg.remote else {
        return Err(Failure::Input(format!("{}: not a remote unit", unit.name())));
    };
    let me =
        remote_unit_binary().map_err(|e| Failure::Input(format!("{} runs on host `{}`: {e}", unit.name(), r.host)))?;
    let mut args = Vec::new();
    for (k, v) in [
        ("--host", &r.host),
        ("--endpoint", &r.endpoint),
        ("--unit", &unit.name().to_string()),
        ("--binary", &r.binary),
    ] {
        args.extend([k.to_string(), v.clone()]);
    }
    args.extend(r.security.args());
    if let Some(w) = r.security.warning(&format!("the link to host `{}`", r.host), &r.endpoint) {
        tracing::warn!("{w}");
    }
    for a in &cfg.args {
        args.extend(["--unit-arg".to_string(), a.clone()]);
    }
    Ok(UnitBinary { unit, binary: me, args })
}

/// The run file of a network run.
pub(super) fn run_file(spec: &RunSpec, prefix: &str, root: &Path, out_dir: &Path, binaries: &[UnitBinary]) -> RunFile {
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
    run.can_logs = spec.can_logs.clone();
    run.can_fd = spec.can_fd;
    run.rows_hold_s = spec.rows_hold_s;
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
            foreign: spec.units[&b.unit].foreign.clone().map(|mut f| {
                f.path = abs(&f.path);
                f
            }),
        };
        run.units.insert(b.unit.name().to_string(), unit);
    }
    run
}
