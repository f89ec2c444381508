//! The run file: everything a unit needs to take part in a run, written by
//! the launcher into the run's output directory (`run.toml`) and read by
//! every unit (`<unit> --run DIR/run.toml`). One file, so a unit started by
//! hand sees exactly what the launcher's would.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use bus::UnitId;
use input::calibration::CalEntry;
use serde::{Deserialize, Serialize};

use bus::calibration::Characteristic;

/// How a unit waits for the next frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct WaitStrategy {
    /// Poll, yielding the CPU (`sched_yield`) between polls, for up to this
    /// long before blocking on an event. 0 (the default) blocks at once.
    #[serde(default)]
    pub spin_us: u32,
    /// Poll without ever yielding or blocking (for measurements: with more
    /// processes than cores it starves the ones that must run).
    #[serde(default)]
    pub busy_poll: bool,
}

impl WaitStrategy {
    pub const BLOCK: WaitStrategy = WaitStrategy { spin_us: 0, busy_poll: false };
    pub const BUSY_POLL: WaitStrategy = WaitStrategy { spin_us: 0, busy_poll: true };

    pub fn spin_then_block(spin_us: u32) -> WaitStrategy {
        WaitStrategy { spin_us, busy_poll: false }
    }

    pub fn spin(&self) -> Duration {
        Duration::from_micros(self.spin_us as u64)
    }

    pub fn describe(&self) -> String {
        if self.busy_poll {
            "busy-poll".into()
        } else if self.spin_us == 0 {
            "block".into()
        } else {
            format!("spin {} us then block", self.spin_us)
        }
    }
}

/// Faults a controller injects into its own part of the network (for tests
/// and for users trying what the network does when an ECU misbehaves).
/// Every field is off by default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// Hold each frame this long after stepping, before sending it.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub delay_us: u64,
    /// Do not send a tick's frame with this probability (0..1); which ticks
    /// is fixed by `seed` and the tick, so a run repeats.
    #[serde(default, skip_serializing_if = "is_zero_f")]
    pub drop_frac: f64,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub seed: u64,
    /// Stop answering for `freeze_ms` on reaching this tick.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub freeze_at_tick: Option<u64>,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub freeze_ms: u64,
    /// The unit kills itself (SIGKILL, as `kill -9`) on reaching this tick,
    /// before it sends that tick's frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kill_at_tick: Option<u64>,
}

fn is_zero(v: &u64) -> bool {
    *v == 0
}

fn is_zero_f(v: &f64) -> bool {
    *v == 0.0
}

impl FaultSpec {
    /// No fault set.
    pub fn is_none(&self) -> bool {
        *self == FaultSpec::default()
    }

    /// Checks the values; the error names the key (as `KEY = VALUE: why`).
    pub fn validate(&self) -> Result<(), FaultError> {
        if !(self.drop_frac.is_finite() && (0.0..=1.0).contains(&self.drop_frac)) {
            return Err(FaultError::DropFrac(self.drop_frac));
        }
        if self.delay_us > 10_000_000 {
            return Err(FaultError::DelayUs(self.delay_us));
        }
        if self.freeze_ms > 0 && self.freeze_at_tick.is_none() {
            return Err(FaultError::FreezeWithoutTick(self.freeze_ms));
        }
        if self.freeze_at_tick.is_some() && self.freeze_ms == 0 {
            return Err(FaultError::FreezeWithoutMs);
        }
        if self.freeze_ms > 3_600_000 {
            return Err(FaultError::FreezeMs(self.freeze_ms));
        }
        Ok(())
    }

    /// One line: "delay 300 us, drop 1 % (seed 7), freeze 50 ms at tick 2000, kill at tick 5000".
    pub fn describe(&self) -> String {
        let mut v = Vec::new();
        if self.delay_us > 0 {
            v.push(format!("delay {} us", self.delay_us));
        }
        if self.drop_frac > 0.0 {
            v.push(format!("drop {} % (seed {})", 100.0 * self.drop_frac, self.seed));
        }
        if let Some(t) = self.freeze_at_tick {
            v.push(format!("freeze {} ms at tick {t}", self.freeze_ms));
        }
        if let Some(t) = self.kill_at_tick {
            v.push(format!("kill at tick {t}"));
        }
        if v.is_empty() { "none".into() } else { v.join(", ") }
    }

    /// Whether the frame of tick `k` is dropped: a hash of the seed and the
    /// tick against `drop_frac` (splitmix64).
    pub fn drops(&self, k: u64) -> bool {
        if self.drop_frac <= 0.0 {
            return false;
        }
        let mut z = self.seed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 11) as f64 / (1u64 << 53) as f64) < self.drop_frac
    }
}

/// A fault setting that cannot be used, naming its key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultError {
    #[error("drop_frac = {0}: a probability, 0 to 1")]
    DropFrac(f64),
    #[error("delay_us = {0}: at most 10000000 (10 s)")]
    DelayUs(u64),
    #[error("freeze_ms = {0} needs freeze_at_tick (the tick it starts)")]
    FreezeWithoutTick(u64),
    #[error("freeze_at_tick needs freeze_ms (how long, ms, above 0)")]
    FreezeWithoutMs,
    #[error("freeze_ms = {0}: at most 3600000 (1 h)")]
    FreezeMs(u64),
}

/// A run's XCP slave (the run file's `[xcp]`; the `xcp` crate serves it
/// from the plant).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct XcpConfig {
    /// `ADDR:PORT`, UDP and TCP alike.
    pub address: String,
    /// Hold tick 0 until a master has started its DAQ, at most this long.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wait_s: Option<f64>,
    /// The GET_ID text: the A2L's name.
    pub id: String,
    /// Seed and key: calibration and DAQ stay locked in every session until
    /// the master answers a seed with HMAC-SHA256 of it under this file's
    /// bytes (a trailing newline not counted). `None`: open.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub secret_file: Option<PathBuf>,
}

/// One unit's part of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnitRun {
    pub binary: PathBuf,
    /// CPUs the unit pins itself to (empty: unpinned).
    #[serde(default)]
    pub cpus: Vec<usize>,
    /// Unit-specific parameters (each unit validates its own).
    #[serde(default)]
    pub params: toml::Table,
    /// Faults the unit injects (none by default).
    #[serde(default, skip_serializing_if = "FaultSpec::is_none")]
    pub fault: FaultSpec,
    /// A controller from another toolchain, which `binary` (the unit
    /// host) loads.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub foreign: Option<ForeignUnit>,
}

/// What a foreign unit is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ForeignKind {
    /// An FMU (FMI 2.0 or 3.0 co-simulation).
    Fmu,
    /// A C shared library built against `launch bindings c`'s header.
    Library,
    /// A Python script with a `Unit` (`launch bindings python`'s module).
    Python,
}

impl ForeignKind {
    pub fn name(self) -> &'static str {
        match self {
            ForeignKind::Fmu => "FMU",
            ForeignKind::Library => "library",
            ForeignKind::Python => "Python script",
        }
    }
}

/// A controller from another toolchain: its file, and how it is bound.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForeignUnit {
    pub kind: ForeignKind,
    /// The FMU, library or script (absolute).
    pub path: PathBuf,
    /// An FMU's variables mapped to frame fields (`[units.UNIT.fmu_map]`).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub fmu_map: BTreeMap<String, String>,
    /// The Python interpreter (a Python unit's, or the libpython an FMU
    /// built by pythonfmu needs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub python: Option<PathBuf>,
}

/// The run file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunFile {
    /// Prefix of every shared-memory resource of the run (isolates runs).
    pub iceoryx_prefix: String,
    /// Directory iceoryx2 keeps its node files and event sockets in.
    pub iceoryx_root: PathBuf,
    /// The launcher: units end themselves when it is gone.
    pub launcher_pid: Option<u32>,
    /// The network file, for display.
    pub network: String,
    pub vehicle: PathBuf,
    /// `udds` or a cycle CSV path.
    pub cycle: String,
    pub initial_soc_frac: f64,
    pub ticks: u64,
    pub out_dir: PathBuf,
    pub raster_ms: u64,
    pub record_mdf: bool,
    pub record_csv: bool,
    /// Bus logs of every tick the plant writes (`--can-log`: `.asc`, `.mf4`), as CAN FD when `can_fd`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub can_logs: Vec<PathBuf>,
    #[serde(default)]
    pub can_fd: bool,
    /// The plant holds tick 0 until a view subscribes to its rows, at most this long (the launcher's live CAN
    /// view, so that it gets every tick); 0: it does not wait.
    #[serde(default)]
    pub rows_hold_s: f64,
    pub wait: WaitStrategy,
    /// Give up when no frame arrives for this long.
    pub stall_timeout_s: f64,
    /// The plant gives up when a unit has not announced itself by then.
    pub announce_timeout_s: f64,
    /// If above 0: each unit records monotonic timestamps of its sends and
    /// receipts for this many ticks and writes them to `latency/<unit>.json`.
    #[serde(default)]
    pub latency_probe_ticks: u64,
    /// If set, the plant ends the run early (normally, as after the last
    /// tick) once this much wall time has passed since tick 0: bounds
    /// measurements of slow layouts.
    #[serde(default)]
    pub max_wall_s: Option<f64>,
    /// Paced at 1 kHz of wall clock (tick k starts at t0 + k ms; a frame
    /// not in by the next deadline is a miss, its last frame held) instead
    /// of lockstep as fast as the units go.
    #[serde(default)]
    pub realtime: bool,
    /// Real time: a unit that misses this many consecutive deadlines (while
    /// the others answer) is lost, and the plant applies its safe state.
    #[serde(default = "default_lost_after")]
    pub lost_after_misses: u64,
    /// Real time: the controllers' SCHED_FIFO priority (1..99); the plant
    /// asks for one more ([`crate::clock::priority_of`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rt_priority: Option<u8>,
    pub units: BTreeMap<String, UnitRun>,
    /// The units' calibratable parameters, their ranges and values at tick
    /// 0 (what XCP offers; the launcher lists them from the units).
    #[serde(default, rename = "characteristic", skip_serializing_if = "Vec::is_empty")]
    pub characteristics: Vec<Characteristic>,
    /// Calibration events the plant applies at their ticks (`--calibration`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub calibration: Vec<CalEntry>,
    /// The plant serves XCP on Ethernet (`--xcp`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub xcp: Option<XcpConfig>,
}

/// The default of [`RunFile::stall_timeout_s`].
pub const DEFAULT_STALL_TIMEOUT_S: f64 = 10.0;
/// The default of [`RunFile::announce_timeout_s`]: a unit of this project
/// announces itself within milliseconds.
pub const DEFAULT_ANNOUNCE_TIMEOUT_S: f64 = 5.0;
/// The default of [`RunFile::lost_after_misses`].
pub const DEFAULT_LOST_AFTER_MISSES: u64 = 20;

fn default_lost_after() -> u64 {
    DEFAULT_LOST_AFTER_MISSES
}

impl RunFile {
    /// A run file of `ticks` ticks of `vehicle` over `cycle` (`udds` or a
    /// CSV path) from `initial_soc_frac`, under the iceoryx2 `prefix` and
    /// `root`, writing into `out_dir`, with no units yet and every other
    /// setting at its default: lockstep, blocking waits, no record, a 1 ms
    /// raster, this process as the launcher. The one place a run file is
    /// made; callers set what differs.
    pub fn new(
        prefix: &str,
        root: &Path,
        vehicle: &Path,
        cycle: &str,
        initial_soc_frac: f64,
        ticks: u64,
        out_dir: &Path,
    ) -> RunFile {
        RunFile {
            iceoryx_prefix: prefix.to_string(),
            iceoryx_root: root.to_path_buf(),
            launcher_pid: Some(std::process::id()),
            network: String::new(),
            vehicle: vehicle.to_path_buf(),
            cycle: cycle.to_string(),
            initial_soc_frac,
            ticks,
            out_dir: out_dir.to_path_buf(),
            raster_ms: 1,
            record_mdf: false,
            record_csv: false,
            can_logs: Vec::new(),
            can_fd: false,
            rows_hold_s: 0.0,
            wait: WaitStrategy::default(),
            stall_timeout_s: DEFAULT_STALL_TIMEOUT_S,
            announce_timeout_s: DEFAULT_ANNOUNCE_TIMEOUT_S,
            latency_probe_ticks: 0,
            max_wall_s: None,
            realtime: false,
            lost_after_misses: DEFAULT_LOST_AFTER_MISSES,
            rt_priority: None,
            units: BTreeMap::new(),
            characteristics: Vec::new(),
            calibration: Vec::new(),
            xcp: None,
        }
    }

    /// Adds a unit: its binary and parameters (unpinned, no faults).
    pub fn with_unit(mut self, unit: UnitId, binary: &Path, params: toml::Table) -> RunFile {
        let u = UnitRun {
            binary: binary.to_path_buf(),
            cpus: Vec::new(),
            params,
            fault: FaultSpec::default(),
            foreign: None,
        };
        self.units.insert(unit.name().to_string(), u);
        self
    }

    pub fn load(path: &Path) -> Result<RunFile, input::InputError> {
        input::load_toml(path, "a run file is written by `launch run`")
    }

    /// Writes the run file, readable and writable by this user alone
    /// (0600, also when it replaces an older one): it names the run's
    /// iceoryx2 prefix and root.
    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        use std::io::Write;
        use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
        let text = toml::to_string_pretty(self).map_err(std::io::Error::other)?;
        let mut f = std::fs::OpenOptions::new().write(true).create(true).truncate(true).mode(0o600).open(path)?;
        f.set_permissions(std::fs::Permissions::from_mode(0o600))?;
        f.write_all(text.as_bytes())
    }

    /// A unit's CPUs (empty: unpinned).
    pub fn cpus(&self, unit: UnitId) -> Vec<usize> {
        self.units.get(unit.name()).map(|u| u.cpus.clone()).unwrap_or_default()
    }

    /// A unit's injected faults (none when the network sets none).
    pub fn fault(&self, unit: UnitId) -> FaultSpec {
        self.units.get(unit.name()).map(|u| u.fault).unwrap_or_default()
    }

    /// A unit's parameters (empty when the network gives none).
    /// A unit's foreign controller, if it has one.
    pub fn foreign(&self, unit: UnitId) -> Option<&ForeignUnit> {
        self.units.get(unit.name()).and_then(|u| u.foreign.as_ref())
    }

    pub fn params(&self, unit: UnitId) -> toml::Table {
        self.units.get(unit.name()).map(|u| u.params.clone()).unwrap_or_default()
    }

    pub fn stall_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.stall_timeout_s.max(0.001))
    }

    pub fn announce_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.announce_timeout_s.max(0.001))
    }
}

/// A listening address given as `[ADDR:]PORT`: the address is 127.0.0.1
/// (only this machine) unless given (XCP's, the desk's).
pub fn listen_address(s: &str) -> Option<std::net::SocketAddr> {
    let s = s.trim();
    let full = if s.contains(':') { s.to_string() } else { format!("127.0.0.1:{s}") };
    full.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drops_are_a_fixed_fraction_of_ticks_and_repeat() {
        let f = FaultSpec { drop_frac: 0.01, seed: 7, ..FaultSpec::default() };
        let n = (0..100_000u64).filter(|k| f.drops(*k)).count();
        assert!((800..1200).contains(&n), "{n}");
        let again = (0..100_000u64).filter(|k| f.drops(*k)).count();
        assert_eq!(n, again);
        let other = FaultSpec { seed: 8, ..f };
        assert!((0..1000u64).any(|k| f.drops(k) != other.drops(k)));
        assert!(!(0..1000u64).any(|k| FaultSpec::default().drops(k)));
        assert!((0..1000u64).all(|k| FaultSpec { drop_frac: 1.0, ..f }.drops(k)));
    }

    #[test]
    fn bad_faults_name_their_key() {
        let bad = |f: FaultSpec, key: &str| assert!(f.validate().unwrap_err().to_string().contains(key), "{f:?}");
        bad(FaultSpec { drop_frac: 1.5, ..FaultSpec::default() }, "drop_frac");
        bad(FaultSpec { drop_frac: f64::NAN, ..FaultSpec::default() }, "drop_frac");
        bad(FaultSpec { freeze_ms: 50, ..FaultSpec::default() }, "freeze_at_tick");
        bad(FaultSpec { freeze_at_tick: Some(3), ..FaultSpec::default() }, "freeze_ms");
        assert!(FaultSpec { kill_at_tick: Some(3), delay_us: 300, ..FaultSpec::default() }.validate().is_ok());
        assert_eq!(
            FaultSpec { delay_us: 300, kill_at_tick: Some(5000), ..FaultSpec::default() }.describe(),
            "delay 300 us, kill at tick 5000"
        );
    }
}
