//! What a unit's runner is told (its settings, from the run file) and what
//! it returns (ticks, the latency probe's timestamps, the plant's account).

use std::time::Duration;

use bus::lockstep::RealtimeStats;
use bus::{Announce, UnitId};

use crate::run::{FaultSpec, RunFile, WaitStrategy};

/// Settings of one unit's connection to a run.
#[derive(Debug, Clone)]
pub struct NetSettings {
    pub prefix: String,
    pub root: std::path::PathBuf,
    pub wait: WaitStrategy,
    pub stall_timeout: Duration,
    pub announce_timeout: Duration,
    /// Record timestamps of the first this many ticks (0: none).
    pub probe_ticks: u64,
    /// The plant ends the run early after this much wall time.
    pub max_wall: Option<Duration>,
    /// Paced at 1 kHz of wall clock, frames late by the next deadline held
    /// (see [`RealtimeStats`]).
    pub realtime: bool,
    /// Real time: a unit is lost after this many consecutive misses of its own.
    pub lost_after_misses: u64,
    /// The faults this unit injects (a controller's; the plant's is none).
    pub fault: FaultSpec,
    /// Real time: started during the run, this controller sends nothing
    /// until the launcher's [`Roster`] names it.
    pub wait_to_be_named: bool,
    /// How long the plant may hold tick 0 after the roll call (an XCP
    /// master's DAQ set-up): the units wait that much longer for it.
    pub start_hold: Duration,
    /// The plant holds tick 0 until a view subscribes to its rows, at most this long.
    pub rows_hold: Duration,
}

/// A run file's rows hold, a finite number of seconds from 0 to 60.
fn rows_hold_s(r: &RunFile) -> f64 {
    if r.rows_hold_s.is_finite() { r.rows_hold_s.clamp(0.0, 60.0) } else { 0.0 }
}

impl NetSettings {
    pub fn from_run(r: &RunFile) -> NetSettings {
        NetSettings {
            prefix: r.iceoryx_prefix.clone(),
            root: r.iceoryx_root.clone(),
            wait: r.wait,
            stall_timeout: r.stall_timeout(),
            announce_timeout: r.announce_timeout(),
            probe_ticks: r.latency_probe_ticks,
            max_wall: r.max_wall_s.map(|s| Duration::from_secs_f64(s.max(0.0))),
            realtime: r.realtime,
            lost_after_misses: r.lost_after_misses,
            fault: FaultSpec::default(),
            wait_to_be_named: false,
            start_hold: Duration::from_secs_f64(
                r.xcp.as_ref().and_then(|x| x.wait_s).unwrap_or(0.0).max(0.0) + rows_hold_s(r),
            ),
            rows_hold: Duration::from_secs_f64(rows_hold_s(r)),
        }
    }

    /// A controller's settings: the run's, with the faults it injects. It
    /// waits longer for a bus frame than the plant waits for the frames of
    /// a tick (half as long again, at least a second more): when a unit
    /// hangs, the plant, which knows whose frame is missing, says so first.
    pub fn for_unit(r: &RunFile, unit: UnitId) -> NetSettings {
        let plant = NetSettings::from_run(r);
        let margin = (plant.stall_timeout / 2).max(Duration::from_secs(1));
        NetSettings { fault: r.fault(unit), stall_timeout: plant.stall_timeout + margin, ..plant }
    }
}

/// A controller's timestamps (CLOCK_MONOTONIC, ns), one per tick: when its
/// bus frame of `k` arrived, and when it sent its own frame of `k`.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ControllerProbe {
    pub bus_in_ns: Vec<u64>,
    pub out_ns: Vec<u64>,
}

/// The plant's timestamps, one per tick: when it sent the bus frame of `k`,
/// when each controller's frame of `k` arrived (driver, hvc_ecu, engine_ecu,
/// mg1_ecu, mg2_ecu), and when the last of them did.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct PlantProbe {
    pub bus_out_ns: Vec<u64>,
    pub in_ns: [Vec<u64>; 5],
    pub all_in_ns: Vec<u64>,
}

/// How a controller's run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControllerEnd {
    /// Ticks stepped.
    pub ticks: u64,
    pub probe: Option<ControllerProbe>,
}

/// How the plant's run ended.
#[derive(Debug, Clone)]
pub struct PlantEnd {
    pub announcements: Vec<Announce>,
    pub probe: Option<PlantProbe>,
    /// In a real-time run: its deadline misses and lateness.
    pub realtime: Option<RealtimeStats>,
}
