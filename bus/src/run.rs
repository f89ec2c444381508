//! The run file: everything a unit needs to take part in a run, written by
//! the launcher into the run's output directory (`run.toml`) and read by
//! every unit (`<unit> --run DIR/run.toml`). One file, so a unit started by
//! hand sees exactly what the launcher's would.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::{Deserialize, Serialize};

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
    pub units: BTreeMap<String, UnitRun>,
}

/// A run file that cannot be used.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct RunFileError {
    pub path: PathBuf,
    pub message: String,
}

impl RunFile {
    pub fn load(path: &Path) -> Result<RunFile, RunFileError> {
        let fail = |m: String| RunFileError { path: path.to_path_buf(), message: m };
        let text = std::fs::read_to_string(path).map_err(|e| fail(format!("cannot read it: {e}")))?;
        toml::from_str(&text).map_err(|e| fail(e.message().split_whitespace().collect::<Vec<_>>().join(" ")))
    }

    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        let text = toml::to_string_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(path, text)
    }

    /// A unit's CPUs (empty: unpinned).
    pub fn cpus(&self, unit: crate::UnitId) -> Vec<usize> {
        self.units.get(unit.name()).map(|u| u.cpus.clone()).unwrap_or_default()
    }

    /// A unit's parameters (empty when the network gives none).
    pub fn params(&self, unit: crate::UnitId) -> toml::Table {
        self.units.get(unit.name()).map(|u| u.params.clone()).unwrap_or_default()
    }

    pub fn stall_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.stall_timeout_s.max(0.001))
    }

    pub fn announce_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.announce_timeout_s.max(0.001))
    }
}

/// Parses a unit's parameter table into its typed parameters (unknown keys
/// are errors, as everywhere).
pub fn parse_params<T: serde::de::DeserializeOwned>(unit: crate::UnitId, table: &toml::Table) -> Result<T, String> {
    T::deserialize(toml::Value::Table(table.clone())).map_err(|e| {
        format!("[units.{}.params]: {}", unit.name(), e.message().split_whitespace().collect::<Vec<_>>().join(" "))
    })
}
