//! Network files: which units run which binary with which parameters, and
//! the vehicle, cycle and run settings.
//!
//! ```toml
//! vehicle = "../vehicles/seed-2013.toml"   # relative to this file
//! cycle = "udds"                           # built in, or a CSV path relative to this file
//! initial_soc_frac = 0.65
//! duration_s = 1369.0                      # optional: default the cycle's length, at most it
//! hold_end = false                         # optional: a duration_s past the cycle's end holds its last speed
//! raster_ms = 10                           # optional: record every 10th tick
//! record_csv = false                       # optional: also write signals.csv
//! mode = "lockstep"                        # optional: or "realtime" (1 kHz of wall clock)
//!
//! [wait]
//! spin_us = 20                             # optional: poll (yielding) before blocking; 0 blocks at once
//!
//! [timeouts]
//! stall_s = 10.0                           # optional: give up when no frame comes for this long
//! announce_s = 10.0                        # optional: give up when a unit has not announced itself
//!
//! [realtime]                               # optional: only for mode = "realtime"
//! lost_after_misses = 20                   # a unit missing this many deadlines in a row is lost
//! priority = 50                            # SCHED_FIFO for the controllers (the plant 51), where the OS allows
//!
//! [units.hvc_ecu]
//! binary = "../target/release/hvc_ecu"     # optional: default the workspace's build next to `launch`
//! args = []                                # optional: extra command-line arguments
//! params = { battery_limit_margin_frac = 0.95 }
//! restart = "on-failure"                   # optional (real time): or "never" (the default)
//! restart_limit = 3                        # optional: restarts at most this often
//! fault = { delay_us = 300 }               # optional: faults the unit injects, see `FaultSpec`
//! cpus = [1]                               # optional: pin the unit's process to these CPUs
//! can_override = true                      # optional: `--can-server` clients may send this unit's
//!                                          #   messages; each applied at the next tick, recorded
//!
//! [units.mg2_ecu]                          # a controller from another toolchain (one of):
//! fmu = "mg2.fmu"                          #   an FMU (FMI 2.0 or 3.0 co-simulation)
//! library = "libmg2.so"                    #   a C library (`launch bindings c`)
//! python = "mg2.py"                        #   a Python unit (`launch bindings python`), or
//!                                          #   python = { script = "mg2.py", interpreter = "/usr/bin/python3" }
//! fmu_map = { w = "sensors.mg2_speed_radps" }  # optional: FMU variable -> frame field (else by name);
//!                                          #   also for an FMU `--swap mg2_ecu=FILE.fmu` gives
//! ```
//!
//! Unknown keys are errors, at every level.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use bus::UnitId;
use input::InputError;
use serde::Deserialize;
use transport::run::{FaultSpec, ForeignKind, ForeignUnit, WaitStrategy};

pub use crate::hosts::{EndpointError, HostEntry, LinkSecurity, check_endpoint};

#[derive(Debug, Clone, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct Timeouts {
    pub stall_s: Option<f64>,
    pub announce_s: Option<f64>,
}

#[derive(Debug, Clone, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct UnitEntry {
    pub binary: Option<String>,
    #[serde(default)]
    pub args: Vec<String>,
    #[serde(default)]
    pub params: toml::Table,
    #[serde(default)]
    pub restart: Restart,
    pub restart_limit: Option<u32>,
    #[serde(default)]
    pub fault: FaultSpec,
    /// CPUs the unit's process is pinned to (empty: unpinned).
    #[serde(default)]
    pub cpus: Vec<usize>,
    /// The host it runs on (a `[hosts.NAME]`); absent: the launcher's.
    pub host: Option<String>,
    /// An FMU the unit host runs as this unit.
    pub fmu: Option<String>,
    /// A C library the unit host runs as this unit.
    pub library: Option<String>,
    /// A Python unit: its script, or `{ script, interpreter }`.
    pub python: Option<PythonEntry>,
    /// An FMU's variables mapped to frame fields: `"VARIABLE" = "frame.field"`.
    #[serde(default)]
    pub fmu_map: BTreeMap<String, String>,
    /// `--can-server` clients may send this unit's messages (each applied at the next tick, recorded).
    #[serde(default)]
    pub can_override: bool,
}

/// `python = "x.py"` or `python = { script = "x.py", interpreter = "..." }`.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum PythonEntry {
    Script(String),
    With { script: String, interpreter: Option<String> },
}

/// What the launcher does when a unit's process ends during a real-time run.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Restart {
    /// The unit stays lost (the plant holds its safe state).
    #[default]
    Never,
    /// Started again (at most `restart_limit` times); it rejoins at a tick boundary.
    OnFailure,
}

/// The default of `restart_limit`.
pub const DEFAULT_RESTART_LIMIT: u32 = 3;

/// `[realtime]`: settings of a real-time run.
#[derive(Debug, Clone, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct RealtimeSection {
    pub lost_after_misses: Option<u64>,
    /// SCHED_FIFO priority (1..99) every controller asks for (the plant one more).
    pub priority: Option<u8>,
}

/// `[xcp]`: the plant serves XCP on Ethernet (as `--xcp`).
#[derive(Debug, Clone, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct XcpSection {
    /// `[ADDR:]PORT`; the address defaults to 127.0.0.1.
    pub address: Option<String>,
    /// Hold tick 0 until a master has started its DAQ, at most this long (as `--xcp-wait`).
    pub wait_s: Option<f64>,
    /// Seed and key (as `--xcp-secret`): the secret's file, relative to the
    /// network file; calibration and DAQ are locked until unlocked by it.
    /// Needed off 127.0.0.1; on it, asks for the lock there too.
    pub secret_file: Option<String>,
    /// XCP beyond 127.0.0.1 without seed and key (warned about at every run).
    #[serde(default)]
    pub insecure: bool,
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NetworkFile {
    pub description: Option<String>,
    /// Vehicle file, relative to the network file.
    pub vehicle: String,
    /// `udds`, or a cycle CSV relative to the network file.
    pub cycle: String,
    pub initial_soc_frac: f64,
    pub duration_s: Option<f64>,
    /// A `duration_s` past the cycle's end holds the cycle's last speed
    /// (else it is refused).
    #[serde(default)]
    pub hold_end: bool,
    pub raster_ms: Option<u64>,
    #[serde(default)]
    pub record_csv: bool,
    /// The engine starts cold, at its ambient temperature (the FTP's cold
    /// start; the vehicle needs an `[engine.thermal]` model for it to matter).
    #[serde(default)]
    pub cold_start: bool,
    /// `lockstep` (the default: as fast as the units go) or `realtime`.
    #[serde(default)]
    pub mode: Mode,
    #[serde(default)]
    pub wait: WaitStrategy,
    #[serde(default)]
    pub timeouts: Timeouts,
    #[serde(default)]
    pub realtime: RealtimeSection,
    pub xcp: Option<XcpSection>,
    #[serde(default)]
    pub units: BTreeMap<String, UnitEntry>,
    #[serde(default)]
    pub hosts: BTreeMap<String, HostEntry>,
}

/// How a network keeps time.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Every unit's frame of tick k before tick k + 1, as fast as they go.
    #[default]
    Lockstep,
    /// Tick k starts at t0 + k ms of wall clock; a frame late by the next
    /// deadline is a miss, its unit's last frame held.
    Realtime,
}

/// A unit as the network file configures it, with paths resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct UnitConfig {
    /// `None`: the workspace's own build.
    pub binary: Option<PathBuf>,
    pub args: Vec<String>,
    pub params: toml::Table,
    pub restart: Restart,
    pub restart_limit: u32,
    pub fault: FaultSpec,
    pub cpus: Vec<usize>,
    /// Runs on another host.
    pub remote: Option<RemoteUnit>,
    /// A controller from another toolchain (then `binary` is the unit host
    /// or the interpreter, set when the run is resolved).
    pub foreign: Option<ForeignUnit>,
    /// `fmu_map`: for the unit's FMU, the file's or one `--swap` gives.
    pub fmu_map: BTreeMap<String, String>,
    /// `can_override`: a `--can-server` client may send its frame's messages.
    pub can_override: bool,
}

/// A unit on another host: the host's name and endpoint, and the binary's
/// name in its agent's units dir.
#[derive(Debug, Clone, PartialEq)]
pub struct RemoteUnit {
    pub host: String,
    pub endpoint: String,
    pub binary: String,
    /// How the link to it is secured (its `[hosts.NAME]`'s files).
    pub security: LinkSecurity,
}

impl UnitConfig {
    fn new() -> UnitConfig {
        UnitConfig {
            binary: None,
            args: Vec::new(),
            params: toml::Table::new(),
            restart: Restart::Never,
            restart_limit: DEFAULT_RESTART_LIMIT,
            fault: FaultSpec::default(),
            cpus: Vec::new(),
            remote: None,
            foreign: None,
            fmu_map: BTreeMap::new(),
            can_override: false,
        }
    }
}

/// A loaded network: the file's values, with paths resolved.
#[derive(Debug, Clone)]
pub struct Network {
    pub path: PathBuf,
    pub file: NetworkFile,
    pub vehicle_path: PathBuf,
    /// `udds` or a resolved path.
    pub cycle: String,
    /// Every unit, configured or not.
    pub units: BTreeMap<UnitId, UnitConfig>,
}

impl Network {
    pub fn load(path: &Path) -> Result<Network, InputError> {
        let file: NetworkFile = input::load_toml(path, "a network needs `vehicle`, `cycle` and `initial_soc_frac`")?;
        file.check().map_err(|(key, value, why)| InputError::new(path, why).key(key).value(value))?;
        let base = path.parent().unwrap_or(Path::new("."));
        let mut units: BTreeMap<UnitId, UnitConfig> = UnitId::ALL.iter().map(|u| (*u, UnitConfig::new())).collect();
        for (name, entry) in &file.units {
            let u = entry.check(name).map_err(|why| InputError::new(path, why))?;
            let remote = file.remote(u, entry, base).map_err(|why| InputError::new(path, why))?;
            let foreign = entry.foreign(name, base).map_err(|why| InputError::new(path, why))?;
            units.insert(
                u,
                UnitConfig {
                    binary: if remote.is_some() { None } else { entry.binary.as_ref().map(|b| base.join(b)) },
                    remote,
                    args: entry.args.clone(),
                    params: with_file_paths(&entry.params, base),
                    restart: entry.restart,
                    restart_limit: entry.restart_limit.unwrap_or(DEFAULT_RESTART_LIMIT),
                    fault: entry.fault,
                    cpus: entry.cpus.clone(),
                    foreign,
                    fmu_map: entry.fmu_map.clone(),
                    can_override: entry.can_override,
                },
            );
        }
        let vehicle_path = base.join(&file.vehicle);
        let cycle = if let Some(name) = driver::cycle::built_in_name(&file.cycle) {
            name.to_string()
        } else {
            base.join(&file.cycle).to_string_lossy().into_owned()
        };
        Ok(Network { path: path.to_path_buf(), file, vehicle_path, cycle, units })
    }
}

/// A unit's parameters with every `*_file` parameter's path (a string)
/// made relative to the network file, as its other paths are.
fn with_file_paths(params: &toml::Table, base: &Path) -> toml::Table {
    let mut p = params.clone();
    for (key, value) in p.iter_mut() {
        if let toml::Value::String(path) = value
            && key.ends_with("_file")
            && !path.is_empty()
        {
            *path = base.join(&*path).to_string_lossy().into_owned();
        }
    }
    p
}

impl NetworkFile {
    /// The values a schema cannot check; `Err` is (key, value, what is wrong).
    fn check(&self) -> Result<(), (&'static str, String, &'static str)> {
        let bad = |key, value: &dyn std::fmt::Display, why| Err((key, value.to_string(), why));
        if !(self.initial_soc_frac.is_finite() && (0.0..=1.0).contains(&self.initial_soc_frac)) {
            return bad("initial_soc_frac", &self.initial_soc_frac, "must be between 0 and 1");
        }
        if let Some(d) = self.duration_s
            && !(d.is_finite() && d > 0.0)
        {
            return bad("duration_s", &d, "must be a positive number of seconds");
        }
        if self.raster_ms == Some(0) {
            return bad("raster_ms", &0, "must be at least 1 (1 records every tick)");
        }
        if self.wait.spin_us > 1_000_000 {
            return bad("wait.spin_us", &self.wait.spin_us, "at most 1000000 (1 s)");
        }
        if self.realtime.lost_after_misses == Some(0) {
            return bad("realtime.lost_after_misses", &0, "at least 1");
        }
        if let Some(p) = self.realtime.priority
            && !(1..=99).contains(&p)
        {
            return bad("realtime.priority", &p, "a SCHED_FIFO priority, 1 to 99");
        }
        for (k, v) in [("timeouts.stall_s", self.timeouts.stall_s), ("timeouts.announce_s", self.timeouts.announce_s)] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0 && v <= 3600.0)
            {
                return bad(k, &v, "allowed above 0 to 3600 seconds");
            }
        }
        Ok(())
    }
}

impl NetworkFile {
    /// Where `[units.NAME]` runs: its host's entry, checked.
    fn remote(&self, u: UnitId, entry: &UnitEntry, base: &Path) -> Result<Option<RemoteUnit>, String> {
        let Some(host) = &entry.host else {
            return Ok(None);
        };
        let name = u.name();
        if u == UnitId::Plant {
            return Err(format!(
                "[units.plant] host = \"{host}\": the plant runs on the launcher's host (it holds the run's clock and record)"
            ));
        }
        let Some(h) = self.hosts.get(host) else {
            let known: Vec<&str> = self.hosts.keys().map(String::as_str).collect();
            let known =
                if known.is_empty() { "there is none".to_string() } else { format!("there are {}", known.join(", ")) };
            return Err(format!("[units.{name}] host = \"{host}\": no [hosts.{host}] in this file ({known})"));
        };
        let security = h.security(host, base)?;
        let binary = entry.binary.clone().unwrap_or_else(|| name.to_string());
        let p = Path::new(&binary);
        if p.is_absolute() || !p.components().all(|c| matches!(c, std::path::Component::Normal(_))) {
            return Err(format!(
                "[units.{name}] binary = \"{binary}\": a unit on host `{host}` is a binary of its agent's units dir: give its name there (no absolute path, no `..`)"
            ));
        }
        Ok(Some(RemoteUnit { host: host.clone(), endpoint: h.endpoint.clone(), binary, security }))
    }
}

/// The kind of foreign unit a file is, by its extension (`--swap`):
/// `.fmu`, `.so` (a library) or `.py`; `None` for a binary.
pub fn foreign_kind_of(path: &Path) -> Option<ForeignKind> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("fmu") => Some(ForeignKind::Fmu),
        Some("so") => Some(ForeignKind::Library),
        Some("py") => Some(ForeignKind::Python),
        _ => None,
    }
}

impl UnitEntry {
    /// The foreign controller `[units.NAME]` names (`fmu`, `library` or
    /// `python`), paths resolved against `base`.
    fn foreign(&self, name: &str, base: &Path) -> Result<Option<ForeignUnit>, String> {
        let given: Vec<&str> =
            [("fmu", self.fmu.is_some()), ("library", self.library.is_some()), ("python", self.python.is_some())]
                .into_iter()
                .filter(|(_, g)| *g)
                .map(|(k, _)| k)
                .collect();
        if given.len() > 1 {
            return Err(format!("[units.{name}]: `{}` and `{}`: a unit is one of them", given[0], given[1]));
        }
        let Some(kind) = given.first() else {
            // a map without an `fmu` is for one `--swap` gives
            return Ok(None);
        };
        if name == "plant" {
            return Err(format!(
                "[units.plant] {kind}: the plant is the simulator every controller is checked against; a foreign controller stands in for one of the five controllers"
            ));
        }
        for (k, set) in [("binary", self.binary.is_some()), ("host", self.host.is_some())] {
            if set {
                return Err(format!(
                    "[units.{name}]: `{k}` and `{kind}`: the unit is the {kind} (run by the unit host), not a binary of its own"
                ));
            }
        }
        if !self.fmu_map.is_empty() && *kind != "fmu" {
            return Err(format!("[units.{name}] fmu_map: only an `fmu` has variables to map"));
        }
        let (kind, path, python) = match (&self.fmu, &self.library, &self.python) {
            (Some(f), _, _) => (ForeignKind::Fmu, f.clone(), None),
            (_, Some(l), _) => (ForeignKind::Library, l.clone(), None),
            (_, _, Some(PythonEntry::Script(s))) => (ForeignKind::Python, s.clone(), None),
            (_, _, Some(PythonEntry::With { script, interpreter })) => {
                (ForeignKind::Python, script.clone(), interpreter.as_ref().map(|i| base.join(i)))
            }
            _ => return Ok(None),
        };
        Ok(Some(ForeignUnit { kind, path: base.join(path), fmu_map: self.fmu_map.clone(), python }))
    }

    /// The unit `[units.NAME]` configures, if its entry is usable.
    fn check(&self, name: &str) -> Result<UnitId, String> {
        let Some(u) = UnitId::from_name(name) else {
            let known: Vec<&str> = UnitId::ALL.iter().map(|u| u.name()).collect();
            return Err(format!("unknown unit `[units.{name}]`; the units are {}", known.join(", ")));
        };
        if u == UnitId::Plant && (self.restart != Restart::Never || !self.fault.is_none()) {
            return Err("[units.plant]: the plant holds the run's clock; it takes no `restart` or `fault`".into());
        }
        if u == UnitId::Plant && self.can_override {
            return Err("[units.plant] can_override: the sensors are the plant's state; only a controller's frame can be sent from CAN".into());
        }
        self.fault.validate().map_err(|e| format!("[units.{name}] fault: {e}"))?;
        let have = transport::clock::available_cpus();
        // a unit on another host is pinned there, to that host's CPUs
        if self.host.is_none()
            && let Some(c) = self.cpus.iter().find(|c| !have.contains(c))
        {
            return Err(format!("[units.{name}] cpus: CPU {c} is not one this process may run on ({have:?})"));
        }
        if self.restart_limit == Some(0) {
            return Err(format!("[units.{name}] restart_limit = 0: at least 1 (or restart = \"never\")"));
        }
        Ok(u)
    }
}
