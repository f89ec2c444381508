//! What to run: the network file and the command line's overrides,
//! resolved and checked into a [`RunSpec`] before anything starts. It runs
//! in one process (`in_process::run_in_process`) or as one process per unit
//! (`supervise::run_network`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use bus::calibration::{CalEvent, CalTable, CalibrationError, Characteristic};
use bus::{TICKS_PER_S, UnitId};
use driver::Cycle;
use inprocess::{Alternate, InProcessNetwork};
use input::ParamError;
use input::calibration::CalEntry;
use serde::Deserialize;
use transport::run::{
    DEFAULT_ANNOUNCE_TIMEOUT_S, DEFAULT_STALL_TIMEOUT_S, FaultSpec, ForeignKind, ForeignUnit, WaitStrategy, XcpConfig,
};
use vehicle::Vehicle;

use crate::builds::{check_binary, in_launch_build, unit_host_binary};
use crate::failure::Failure;
use crate::network::{Mode, Network, Restart, UnitConfig, foreign_kind_of};

mod limits;
mod xcp_config;
pub use limits::record_size_bytes;
use limits::{check_record_size, checked_can_logs};
use xcp_config::xcp_config;

/// Default record raster.
pub const DEFAULT_RASTER_MS: u64 = 10;

/// The largest record a run writes unless told more (`--max-record-gb`):
/// the whole UDDS at every tick is 0.87 GB, at the default raster 0.09 GB.
pub const DEFAULT_MAX_RECORD_GB: f64 = 2.0;

/// What to run, after the network file and the command line are combined.
#[derive(Debug, Clone)]
pub struct RunSpec {
    pub network_path: PathBuf,
    pub vehicle: Vehicle,
    pub vehicle_path: PathBuf,
    pub cycle: Cycle,
    /// `udds` or the cycle file's path, as the units load it.
    pub cycle_source: String,
    pub initial_soc_frac: f64,
    pub ticks: u64,
    pub raster_ms: u64,
    pub record_csv: bool,
    pub wait: WaitStrategy,
    pub stall_timeout_s: f64,
    pub announce_timeout_s: f64,
    pub units: BTreeMap<UnitId, UnitConfig>,
    /// Write record.mf4 (a latency measurement turns it off).
    pub record: bool,
    /// Units record timestamps of this many ticks (0: off).
    pub latency_probe_ticks: u64,
    /// CPUs each unit pins itself to (none: unpinned).
    pub cpus: BTreeMap<UnitId, Vec<usize>>,
    /// The plant ends the run early after this much wall time.
    pub max_wall_s: Option<f64>,
    /// Paced at 1 kHz of wall clock (`mode = "realtime"`, `--realtime`).
    pub realtime: bool,
    /// Real time: consecutive misses that make a unit lost.
    pub lost_after_misses: u64,
    /// Real time: the controllers' SCHED_FIFO priority (the plant asks for one more).
    pub rt_priority: Option<u8>,
    /// The units' calibratable parameters (a swapped unit's are its own
    /// build's business: not listed) with their values at tick 0.
    pub characteristics: Vec<Characteristic>,
    /// Calibration events to apply at their ticks (`--calibration`).
    pub calibration: Vec<CalEntry>,
    /// The plant serves XCP (`--xcp`, `[xcp]`).
    pub xcp: Option<XcpConfig>,
    /// Bus logs of every tick (`--can-log`), absolute paths; as CAN FD (`--can-fd`).
    pub can_logs: Vec<PathBuf>,
    pub can_fd: bool,
    /// The plant holds tick 0 until a view subscribes to its rows, at most this long (the launcher sets it
    /// for its live CAN view).
    pub rows_hold_s: f64,
}

/// Overrides from the command line.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    pub vehicle: Option<PathBuf>,
    pub cycle: Option<String>,
    pub duration_s: Option<f64>,
    /// `--hold-end`: a duration past the cycle's end holds its last speed.
    pub hold_end: bool,
    /// `--max-record-gb`: the largest record a run may write (default
    /// [`DEFAULT_MAX_RECORD_GB`]).
    pub max_record_gb: Option<f64>,
    pub raster_ms: Option<u64>,
    pub initial_soc_frac: Option<f64>,
    pub spin_us: Option<u32>,
    /// `--cold-start`.
    pub cold_start: bool,
    pub csv: bool,
    /// `--swap UNIT=BINARY`: these units run these binaries.
    pub swaps: Vec<(UnitId, PathBuf)>,
    /// A unit's parameter set (a sweep's `UNIT.PARAM` axis): over the
    /// network file's.
    pub params: Vec<(UnitId, String, toml::Value)>,
    /// `--realtime`.
    pub realtime: bool,
    /// `--fault UNIT.KEY=VALUE`.
    pub faults: Vec<(UnitId, String, toml::Value)>,
    /// `--lost-after N`.
    pub lost_after_misses: Option<u64>,
    /// `--priority N`.
    pub rt_priority: Option<u8>,
    /// `--calibration FILE`.
    pub calibration: Option<PathBuf>,
    /// `--xcp [ADDR:]PORT`, `--xcp-wait SECONDS`.
    pub xcp: Option<String>,
    pub xcp_wait_s: Option<f64>,
    /// `--xcp-secret FILE`.
    pub xcp_secret: Option<PathBuf>,
    /// Only XCP's address is wanted (`launch a2l`: no slave is served, so
    /// no secret is asked for).
    pub xcp_address_only: bool,
    /// `--can-log FILE` (repeatable), `--can-fd`.
    pub can_logs: Vec<PathBuf>,
    pub can_fd: bool,
}

/// A command-line value that cannot be used: what is wrong and what is expected.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct BadArg(pub String);

/// Parses `UNIT.KEY=VALUE`, a fault a unit injects (see [`FaultSpec`]).
pub fn parse_fault(s: &str) -> Result<(UnitId, String, toml::Value), BadArg> {
    parse_fault_text(s).map_err(BadArg)
}

fn parse_fault_text(s: &str) -> Result<(UnitId, String, toml::Value), String> {
    let example = "e.g. mg2_ecu.kill_at_tick=5000, hvc_ecu.delay_us=300, mg1_ecu.drop_frac=0.01";
    let Some((lhs, value)) = s.split_once('=') else {
        return Err(format!("`{s}`: expected UNIT.KEY=VALUE, {example}"));
    };
    let Some((unit, key)) = lhs.trim().split_once('.') else {
        return Err(format!("`{s}`: expected UNIT.KEY=VALUE, {example}"));
    };
    let Some(u) = UnitId::from_name(unit) else {
        let known = UnitId::ALL[1..].iter().map(|u| u.name()).collect::<Vec<_>>().join(", ");
        return Err(format!("`{unit}` is not a unit; faults go into one of {known}"));
    };
    if u == UnitId::Plant {
        return Err("the plant holds the run's clock; faults go into a controller".into());
    }
    let v = value.trim();
    let value = if let Ok(i) = v.parse::<i64>() {
        toml::Value::Integer(i)
    } else if let Ok(f) = v.parse::<f64>() {
        toml::Value::Float(f)
    } else {
        return Err(format!("`{s}`: the value `{v}` is not a number"));
    };
    Ok((u, key.trim().to_string(), value))
}

/// A unit's faults with `KEY = VALUE` set; the error names the key.
pub fn with_fault(f: &FaultSpec, key: &str, value: &toml::Value) -> Result<FaultSpec, BadArg> {
    let mut t = toml::Table::try_from(f).map_err(|e| BadArg(e.to_string()))?;
    t.insert(key.to_string(), value.clone());
    FaultSpec::deserialize(toml::Value::Table(t)).map_err(|e| BadArg(input::one_line(e.message())))
}

/// The A2L's name (and XCP's GET_ID): the network file's stem.
pub fn a2l_name(network: &Path) -> String {
    network.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "network".into())
}

/// Parses a number of seconds: positive, at most [`driver::cycle::MAX_CYCLE_S`].
pub fn parse_duration(s: &str) -> Result<f64, BadArg> {
    let v: f64 = s.parse().map_err(|_| BadArg(format!("`{s}` is not a number of seconds")))?;
    let max = driver::cycle::MAX_CYCLE_S;
    if v.is_finite() && v > 0.0 && v <= max {
        Ok(v)
    } else {
        Err(BadArg(format!("`{s}`: must be a positive number of seconds, at most {max} (11.6 days)")))
    }
}

/// Parses `UNIT=BINARY` (a controller's name and a path).
pub fn parse_swap(s: &str) -> Result<(UnitId, PathBuf), BadArg> {
    parse_swap_text(s).map_err(BadArg)
}

fn parse_swap_text(s: &str) -> Result<(UnitId, PathBuf), String> {
    let known = || UnitId::ALL[1..].iter().map(|u| u.name()).collect::<Vec<_>>().join(", ");
    let Some((unit, binary)) = s.split_once('=') else {
        return Err(format!(
            "`{s}`: expected UNIT=BINARY (or UNIT=FILE.fmu, UNIT=FILE.so), e.g. hvc_ecu=target/release/hvc_ecu_ecms"
        ));
    };
    let Some(u) = UnitId::from_name(unit.trim()) else {
        return Err(format!("`{unit}` is not a unit; the units that can be swapped are {}", known()));
    };
    if u == UnitId::Plant {
        return Err(format!(
            "the plant cannot be swapped: it is the simulator every ECU is checked against; swap one of {}",
            known()
        ));
    }
    if binary.trim().is_empty() {
        return Err(format!("`{s}`: no binary after `=`"));
    }
    Ok((u, PathBuf::from(binary.trim())))
}

/// A duration past the cycle's end is refused unless its last speed is to
/// be held (`--hold-end`): a run longer than its cycle is a mistake more
/// often than a wish.
fn check_cycle_end(cycle: &Cycle, duration_s: f64, hold_end: bool) -> Result<(), Failure> {
    let end_s = cycle.duration_s();
    if duration_s > end_s + bus::TICK_S / 2.0 && !hold_end {
        let last_mph = cycle.speed_mps(end_s) / vehicle::MPH_TO_MPS;
        return Err(Failure::Input(format!(
            "duration {duration_s} s is past the end of the cycle {} ({end_s:.1} s): give at most {end_s:.1} s, \
             or --hold-end (`hold_end = true` in a network file) to hold its last speed ({last_mph:.1} mph) to {duration_s} s",
            cycle.name
        )));
    }
    Ok(())
}

/// The command line's faults on the network's units, every fault checked,
/// and what only a real-time run can do refused in lockstep.
fn apply_faults(
    units: &mut BTreeMap<UnitId, UnitConfig>,
    faults: &[(UnitId, String, toml::Value)],
    realtime: bool,
) -> Result<(), Failure> {
    for (u, key, value) in faults {
        let c = units.get_mut(u).ok_or_else(|| Failure::Input(format!("no unit {}", u.name())))?;
        c.fault =
            with_fault(&c.fault, key, value).map_err(|e| Failure::Input(format!("--fault {}.{key}: {e}", u.name())))?;
    }
    for (u, c) in units.iter() {
        c.fault.validate().map_err(|e| Failure::Input(format!("{}'s fault: {e}", u.name())))?;
    }
    for (u, c) in units.iter().filter(|_| !realtime) {
        if c.fault.drop_frac > 0.0 {
            return Err(Failure::Input(format!(
                "{}: dropping frames needs a real-time run (mode = \"realtime\" or --realtime): in lockstep the plant waits for every frame",
                u.name()
            )));
        }
        if c.restart != Restart::Never {
            return Err(Failure::Input(format!(
                "{}: restart = \"on-failure\" needs a real-time run (mode = \"realtime\" or --realtime): in lockstep a unit that ends ends the run",
                u.name()
            )));
        }
    }
    Ok(())
}

/// How a Python unit's interpreter starts: the contract's module of this
/// build, which the launcher writes beside the run file
/// (`python/hev_contract.py`), runs the script's `Unit`.
const PYTHON_BOOT: &str = "import os, sys; a = sys.argv; \
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(a[a.index('--run') + 1])), 'python')); \
    import hev_contract; sys.exit(hev_contract.main(a[1:]))";

/// The foreign units checked, before anything starts, as far as can be
/// without running their code: an FMU's archive, description and binding
/// to the unit's frames and parameters; a library's or script's file. Each
/// runs in the unit host (its `binary`, with `--unit UNIT`). Returns the
/// FMUs' tunable parameters as the run's characteristics.
fn host_foreign_units(units: &mut BTreeMap<UnitId, UnitConfig>) -> Result<Vec<Characteristic>, Failure> {
    let mut out = Vec::new();
    for (u, c) in units.iter_mut() {
        // an FMU that needs libpython (pythonfmu's) gets the project's venv's
        if let Some(f) = c.foreign.as_mut()
            && f.kind == ForeignKind::Fmu
            && f.python.is_none()
        {
            f.python = crate::builds::default_python();
        }
        let Some(f) = &c.foreign else { continue };
        let name = u.name();
        let what = f.kind.name();
        match std::fs::metadata(&f.path) {
            Err(e) => return Err(Failure::Input(format!("{name}: {what} {}: {e}", f.path.display()))),
            Ok(m) if !m.is_file() => {
                return Err(Failure::Input(format!("{name}: {what} {} is not a file", f.path.display())));
            }
            Ok(_) => {}
        }
        match f.kind {
            ForeignKind::Fmu => {
                let file = foreign::FmuFile::open(&f.path).map_err(|e| Failure::Input(format!("{name}: {e}")))?;
                let b = foreign::bind(&file.desc, *u, &f.fmu_map, &c.params)
                    .map_err(|why| Failure::Input(format!("{name}: {}: {why}", f.path.display())))?;
                for (i, t) in b.tunables.iter().enumerate() {
                    out.push(Characteristic {
                        unit: name.into(),
                        param: t.name.clone(),
                        index: i as u32,
                        min: t.min,
                        max: t.max,
                        min_exclusive: false,
                        value: t.value,
                        doc: t.doc.clone(),
                    });
                }
            }
            ForeignKind::Library => {}
            ForeignKind::Python => {
                let python = match &f.python {
                    Some(p) => p.clone(),
                    None => crate::builds::default_python().ok_or_else(|| {
                        Failure::Input(format!(
                            "{name}: python = {}: no interpreter: make the project's venv (scripts/test does), or give `python = {{ script, interpreter }}`",
                            f.path.display()
                        ))
                    })?,
                };
                check_binary(*u, &python, false)?;
                c.binary = Some(python);
                let script = std::fs::canonicalize(&f.path).unwrap_or_else(|_| f.path.clone());
                let args = ["-c", PYTHON_BOOT, "--unit", name, "--script"].map(str::to_string);
                c.args.splice(0..0, args.into_iter().chain([script.display().to_string()]));
                continue;
            }
        }
        let host = unit_host_binary();
        check_binary(*u, &host, true)?;
        c.binary = Some(host);
        c.args.splice(0..0, ["--unit".to_string(), name.to_string()]);
    }
    Ok(out)
}

/// The command line's `--swap`s on the network's units: a binary, or by its
/// extension an FMU, a library or a Python script (the network file's
/// `fmu_map` stays for an FMU). A unit given twice is refused.
fn apply_swaps(units: &mut BTreeMap<UnitId, UnitConfig>, swaps: &[(UnitId, PathBuf)]) -> Result<(), Failure> {
    let mut swapped = Vec::new();
    for (u, path) in swaps {
        if swapped.contains(u) {
            return Err(Failure::Input(format!("--swap {}: given twice", u.name())));
        }
        swapped.push(*u);
        let Some(c) = units.get_mut(u) else { continue };
        if let Some(kind) = foreign_kind_of(path) {
            // the network file's map is for the unit's FMU, whichever it is
            let fmu_map = if kind == ForeignKind::Fmu { c.fmu_map.clone() } else { BTreeMap::new() };
            c.foreign = Some(ForeignUnit { kind, path: path.clone(), fmu_map, python: None });
            c.binary = None;
            c.remote = None;
        } else {
            check_binary(*u, path, false)?;
            c.binary = Some(path.clone());
            c.foreign = None;
        }
    }
    Ok(())
}

impl RunSpec {
    pub fn resolve(network: &Path, o: &Overrides) -> Result<RunSpec, Failure> {
        let net = Network::load(network).map_err(|e| Failure::Input(e.to_string()))?;
        let vehicle_path = o.vehicle.clone().unwrap_or_else(|| net.vehicle_path.clone());
        let vehicle = Vehicle::load(&vehicle_path).map_err(|e| Failure::Input(e.to_string()))?;
        let cycle_name = o.cycle.clone().unwrap_or_else(|| net.cycle.clone());
        let cycle = Cycle::by_name_or_path(&cycle_name).map_err(|e| Failure::Input(e.to_string()))?;
        let duration_s = o.duration_s.or(net.file.duration_s).unwrap_or_else(|| cycle.duration_s());
        if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= driver::cycle::MAX_CYCLE_S) {
            return Err(Failure::Input(format!(
                "duration {duration_s} s: must be a positive number of seconds, at most {} (11.6 days)",
                driver::cycle::MAX_CYCLE_S
            )));
        }
        check_cycle_end(&cycle, duration_s, o.hold_end || net.file.hold_end)?;
        let raster_ms = o.raster_ms.or(net.file.raster_ms).unwrap_or(DEFAULT_RASTER_MS);
        if raster_ms == 0 {
            return Err(Failure::Input("--raster-ms 0: must be at least 1 (1 records every tick)".into()));
        }
        let record_csv = o.csv || net.file.record_csv;
        check_record_size(duration_s, raster_ms, record_csv, o.max_record_gb)?;
        let can_logs = checked_can_logs(&o.can_logs, duration_s, o.can_fd, o.max_record_gb)?;
        let initial_soc_frac = o.initial_soc_frac.unwrap_or(net.file.initial_soc_frac);
        let b = &vehicle.spec.battery;
        if !(initial_soc_frac.is_finite() && initial_soc_frac > b.soc_min_frac && initial_soc_frac < b.soc_max_frac) {
            return Err(Failure::Input(format!(
                "initial SOC {initial_soc_frac}: must be inside the battery's window of {} ({} to {})",
                vehicle.source.display(),
                b.soc_min_frac,
                b.soc_max_frac
            )));
        }
        let mut units = net.units.clone();
        if o.cold_start || net.file.cold_start {
            // the plant's parameter: every build of it reads it there
            if let Some(c) = units.get_mut(&UnitId::Plant) {
                c.params.insert("cold_start".into(), toml::Value::Boolean(true));
            }
        }
        for (u, key, value) in &o.params {
            if let Some(c) = units.get_mut(u) {
                c.params.insert(key.clone(), value.clone());
            }
        }
        apply_swaps(&mut units, &o.swaps)?;
        let foreign_characteristics = host_foreign_units(&mut units)?;
        let realtime = o.realtime || net.file.mode == Mode::Realtime;
        apply_faults(&mut units, &o.faults, realtime)?;
        if o.lost_after_misses == Some(0) {
            return Err(Failure::Input("--lost-after 0: at least 1".into()));
        }
        let cpus = units.iter().filter(|(_, c)| !c.cpus.is_empty()).map(|(u, c)| (*u, c.cpus.clone())).collect();
        let mut wait = net.file.wait;
        if let Some(s) = o.spin_us {
            wait.spin_us = s;
        }
        let mut spec = RunSpec {
            network_path: network.to_path_buf(),
            ticks: (duration_s * TICKS_PER_S as f64).round() as u64,
            raster_ms,
            record_csv,
            wait,
            stall_timeout_s: net.file.timeouts.stall_s.unwrap_or(DEFAULT_STALL_TIMEOUT_S),
            announce_timeout_s: net.file.timeouts.announce_s.unwrap_or(DEFAULT_ANNOUNCE_TIMEOUT_S),
            units,
            record: true,
            latency_probe_ticks: 0,
            cpus,
            max_wall_s: None,
            realtime,
            lost_after_misses: o
                .lost_after_misses
                .or(net.file.realtime.lost_after_misses)
                .unwrap_or(transport::run::DEFAULT_LOST_AFTER_MISSES),
            rt_priority: o.rt_priority.or(net.file.realtime.priority),
            vehicle,
            vehicle_path,
            cycle,
            // a built-in cycle by its own name, as every unit's loader spells it
            cycle_source: driver::cycle::built_in_name(&cycle_name).map(str::to_string).unwrap_or(cycle_name),
            initial_soc_frac,
            characteristics: Vec::new(),
            calibration: Vec::new(),
            xcp: xcp_config(network, &net.file.xcp, o)?,
            can_logs,
            can_fd: o.can_fd,
            rows_hold_s: 0.0,
        };
        spec.characteristics = spec.checked_characteristics()?;
        spec.characteristics.extend(foreign_characteristics);
        if let Some(path) = &o.calibration {
            spec.load_calibration(path)?;
        }
        Ok(spec)
    }

    /// The units' characteristics at tick 0, with every unit's parameters
    /// checked here, before anything starts (a unit of another build checks
    /// its own, as it may take other ones, unless this process builds it too).
    fn checked_characteristics(&self) -> Result<Vec<Characteristic>, Failure> {
        let mut params = self.params();
        let builds = self.in_launch_builds();
        for (u, _) in self.swapped() {
            if !builds.contains_key(&u) {
                params.insert(u, toml::Table::new());
            }
        }
        let builds: Vec<Alternate> = builds.into_values().collect();
        let built =
            InProcessNetwork::with_builds(&self.vehicle, self.cycle.clone(), self.initial_soc_frac, &params, &builds)
                .map_err(|e| Failure::Input(format!("{}: {e}", self.network_path.display())))?;
        let swapped: Vec<UnitId> = self.swapped().iter().map(|(u, _)| *u).collect();
        Ok(built.characteristics().into_iter().filter(|c| !swapped.iter().any(|u| u.name() == c.unit)).collect())
    }

    /// Reads a calibration file's events and checks each against the run.
    fn load_calibration(&mut self, path: &Path) -> Result<(), Failure> {
        self.calibration = input::calibration::load(path).map_err(|e| Failure::Input(e.to_string()))?;
        if let Some(e) = self.calibration.iter().find(|e| e.tick >= self.ticks) {
            return Err(Failure::Input(format!(
                "{}: an event at tick {} is after the run's last tick ({})",
                path.display(),
                e.tick,
                self.ticks.saturating_sub(1)
            )));
        }
        self.calibration_events().map_err(|e| Failure::Input(format!("{}: {e}", path.display())))?;
        Ok(())
    }

    /// The calibration events of `calibration`, checked against the characteristics.
    pub fn calibration_events(&self) -> Result<Vec<CalEvent>, CalibrationError> {
        let table = CalTable::new(self.characteristics.clone());
        self.calibration.iter().map(|e| table.event(&e.unit, &e.param, e.value, e.tick)).collect()
    }

    /// This run with the workspace's own build of every foreign unit (an
    /// FMU's, library's or script's unit), its parameters the defaults: what
    /// a benchmark measures a foreign unit against.
    pub fn without_foreign(&self) -> RunSpec {
        let mut s = self.clone();
        for c in s.units.values_mut().filter(|c| c.foreign.is_some()) {
            c.foreign = None;
            c.binary = None;
            c.args.clear();
            c.params = toml::Table::new();
        }
        let foreign: Vec<&str> =
            self.units.iter().filter(|(_, c)| c.foreign.is_some()).map(|(u, _)| u.name()).collect();
        s.characteristics.retain(|c| !foreign.contains(&c.unit.as_str()));
        s
    }

    /// The units that run another binary than the workspace's build.
    pub fn swapped(&self) -> Vec<(UnitId, PathBuf)> {
        self.units.iter().filter_map(|(u, c)| c.binary.clone().map(|b| (*u, b))).collect()
    }

    /// Every unit's parameters.
    pub fn params(&self) -> BTreeMap<UnitId, toml::Table> {
        self.units.iter().map(|(u, c)| (*u, c.params.clone())).collect()
    }

    /// The swapped units whose binary is a build this process also steps
    /// (an [`Alternate`] next to `launch`).
    pub fn in_launch_builds(&self) -> BTreeMap<UnitId, Alternate> {
        self.swapped().iter().filter_map(|(u, b)| in_launch_build(*u, b).map(|a| (*u, a))).collect()
    }

    /// The network built in this process, with the network file's
    /// parameters and the alternate builds of swapped units
    /// ([`RunSpec::in_launch_builds`]).
    pub fn network(&self, builds: &[Alternate]) -> Result<InProcessNetwork, ParamError> {
        InProcessNetwork::with_builds(&self.vehicle, self.cycle.clone(), self.initial_soc_frac, &self.params(), builds)
    }
}

/// Where a run writes, and how loud it is.
#[derive(Debug, Clone)]
pub struct Output {
    pub dir: PathBuf,
    pub progress: bool,
}
