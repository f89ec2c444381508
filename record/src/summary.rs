//! The run's summary (`summary.json`): computed from every tick, whatever
//! the record raster ([`SummaryBuilder`]).

mod builder;
mod table;

use builder::L_PER_US_GALLON;
pub use builder::{FuelFigures, M_PER_MILE, SummaryBuilder, fault_name, recompute, soc_corrected_fuel_g};

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use vehicle::EnergyAudit;

/// Efficiency of turning fuel into stored battery energy assumed by the SOC
/// correction, on top of the run's mean engine efficiency: MG1, its inverter
/// and the battery's charge path.
pub const CHARGE_PATH_EFFICIENCY: f64 = 0.85;

#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct TimeShare {
    #[serde(alias = "ev")]
    pub ev_frac: f64,
    #[serde(alias = "hybrid")]
    pub hybrid_frac: f64,
    #[serde(alias = "engine_off")]
    pub engine_off_frac: f64,
    #[serde(alias = "engine_idle")]
    pub engine_idle_frac: f64,
    #[serde(alias = "engine_power")]
    pub engine_power_frac: f64,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct StartEvent {
    pub tick: u64,
    pub time_s: f64,
    pub reason: String,
    pub soc_frac: f64,
    pub wheel_torque_req_nm: f64,
    pub vehicle_speed_mph: f64,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Losses {
    pub engine_j: f64,
    pub mg1_j: f64,
    pub mg1_copper_j: f64,
    pub mg1_iron_j: f64,
    pub mg1_inverter_j: f64,
    /// The loss map's share (iron, inverter, stray), where the vehicle has one.
    #[serde(default)]
    pub mg1_map_j: f64,
    pub mg2_j: f64,
    pub mg2_copper_j: f64,
    pub mg2_iron_j: f64,
    pub mg2_inverter_j: f64,
    #[serde(default)]
    pub mg2_map_j: f64,
    /// Ohmic loss in the battery.
    pub battery_j: f64,
    /// Charge the battery lost to side reactions while charging.
    #[serde(default)]
    pub battery_coulombic_j: f64,
    /// Fuel the engine's starts burnt beyond its map.
    #[serde(default)]
    pub engine_start_fuel_j: f64,
    /// Friction in the gear meshes.
    #[serde(default)]
    pub gear_mesh_j: f64,
    pub boost_converter_j: f64,
    pub accessories_j: f64,
    pub aerodynamic_j: f64,
    pub rolling_j: f64,
    pub friction_brakes_j: f64,
    pub driveline_j: f64,
    pub clutch_j: f64,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct EnergyAuditSummary {
    pub fuel_chemical_j: f64,
    pub battery_chemical_j: f64,
    pub engine_work_j: f64,
    /// The engine's work while fuelled.
    #[serde(default)]
    pub engine_fuelled_work_j: f64,
    /// The machines' shaft throughput, the integral of |T ω|.
    #[serde(default)]
    pub mg1_shaft_abs_j: f64,
    #[serde(default)]
    pub mg2_shaft_abs_j: f64,
    pub wheel_work_j: f64,
    pub wheel_work_positive_j: f64,
    pub wheel_work_negative_j: f64,
    pub friction_brake_j: f64,
    pub losses: Losses,
    pub grade_work_j: f64,
    pub kinetic_energy_change_j: f64,
    pub magnetic_energy_change_j: f64,
    pub sources_j: f64,
    pub sinks_j: f64,
    pub closure_error_j: f64,
    pub closure_error_frac: f64,
}

impl EnergyAuditSummary {
    pub fn from_audit(a: &EnergyAudit) -> EnergyAuditSummary {
        EnergyAuditSummary {
            fuel_chemical_j: a.fuel_chemical_j,
            battery_chemical_j: a.battery_chemical_j,
            engine_work_j: a.engine_work_j,
            engine_fuelled_work_j: a.engine_fuelled_work_j,
            mg1_shaft_abs_j: a.mg1_shaft_abs_j,
            mg2_shaft_abs_j: a.mg2_shaft_abs_j,
            wheel_work_j: a.wheel_work_positive_j + a.wheel_work_negative_j,
            wheel_work_positive_j: a.wheel_work_positive_j,
            wheel_work_negative_j: a.wheel_work_negative_j,
            friction_brake_j: a.friction_brake_j,
            losses: Losses {
                engine_j: a.engine_loss_j(),
                mg1_j: a.mg1_loss_j(),
                mg1_copper_j: a.mg1_copper_loss_j,
                mg1_iron_j: a.mg1_iron_loss_j,
                mg1_inverter_j: a.mg1_inverter_loss_j,
                mg1_map_j: a.mg1_map_loss_j,
                mg2_j: a.mg2_loss_j(),
                mg2_copper_j: a.mg2_copper_loss_j,
                mg2_iron_j: a.mg2_iron_loss_j,
                mg2_inverter_j: a.mg2_inverter_loss_j,
                mg2_map_j: a.mg2_map_loss_j,
                battery_j: a.battery_loss_j,
                battery_coulombic_j: a.battery_coulombic_loss_j,
                engine_start_fuel_j: a.engine_start_fuel_j,
                gear_mesh_j: a.gear_mesh_loss_j,
                boost_converter_j: a.boost_loss_j,
                accessories_j: a.aux_j,
                aerodynamic_j: a.aero_loss_j,
                rolling_j: a.rolling_loss_j,
                friction_brakes_j: a.friction_brake_j,
                driveline_j: a.driveline_loss_j,
                clutch_j: a.clutch_loss_j,
            },
            grade_work_j: a.grade_work_j,
            kinetic_energy_change_j: a.kinetic_energy_change_j(),
            magnetic_energy_change_j: a.magnetic_energy_change_j(),
            sources_j: a.sources_j(),
            sinks_j: a.sinks_j(),
            closure_error_j: a.closure_error_j(),
            closure_error_frac: a.closure_error_frac(),
        }
    }
}

/// A process of the run.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct ProcessInfo {
    pub unit: String,
    pub pid: u32,
    pub binary: String,
    pub build: String,
    /// Hex, as units print it.
    pub interface_hash: String,
}

impl ProcessInfo {
    pub fn of(unit: bus::UnitId, pid: u32, binary: &str, build: &str, hash: u64) -> ProcessInfo {
        ProcessInfo {
            unit: unit.name().to_string(),
            pid,
            binary: binary.to_string(),
            build: build.to_string(),
            interface_hash: format!("{hash:016x}"),
        }
    }

    pub fn from_announce(a: &bus::Announce) -> ProcessInfo {
        let unit = a.unit_id().map(|u| u.name()).unwrap_or("?").to_string();
        ProcessInfo {
            unit,
            pid: a.pid,
            binary: a.binary(),
            build: a.build(),
            interface_hash: format!("{:016x}", a.interface_hash),
        }
    }
}

/// What `summary.json` holds.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Summary {
    /// `lockstep` (one process per unit) or `in_process`.
    pub mode: String,
    /// How the units waited for frames.
    pub wait: String,
    pub processes: Vec<ProcessInfo>,
    pub network: String,
    pub vehicle: String,
    pub cycle: String,
    pub ticks: u64,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    /// Simulated time over wall time (95: 95x real time).
    #[serde(alias = "realtime_factor")]
    pub realtime_ratio: f64,
    pub distance_km: f64,
    pub distance_mi: f64,
    pub fuel_g: f64,
    pub fuel_l: f64,
    pub fuel_l_per_100km: Option<f64>,
    pub mpg: Option<f64>,
    /// Fuel plus the fuel the net battery energy used would have cost
    /// (`battery chemical energy / (LHV * mean engine efficiency * 0.85)`).
    pub soc_corrected_fuel_g: f64,
    #[serde(alias = "mpg_soc_corrected")]
    pub soc_corrected_mpg: Option<f64>,
    #[serde(alias = "soc_start")]
    pub soc_start_frac: f64,
    #[serde(alias = "soc_end")]
    pub soc_end_frac: f64,
    #[serde(alias = "soc_min")]
    pub soc_min_frac: f64,
    #[serde(alias = "soc_max")]
    pub soc_max_frac: f64,
    pub speed_error_max_mph: f64,
    pub speed_error_rms_mph: f64,
    pub speed_error_ev_max_mph: f64,
    pub speed_error_ev_rms_mph: f64,
    pub speed_error_hybrid_max_mph: f64,
    pub speed_error_hybrid_rms_mph: f64,
    /// Ticks (1 ms samples) outside the EPA driver tolerance.
    #[serde(alias = "trace_violations")]
    pub trace_violation_ticks: u64,
    pub trace_violation_s: f64,
    pub time_share: TimeShare,
    #[serde(alias = "engine_starts")]
    pub engine_start_count: u64,
    pub engine_start_events: Vec<StartEvent>,
    #[serde(alias = "clutch_events")]
    pub clutch_event_count: u64,
    #[serde(alias = "hvc_transitions")]
    pub hvc_transition_count: u64,
    /// Ticks with each plant fault bit set (only bits that occurred).
    pub fault_ticks: BTreeMap<String, u64>,
    pub energy_audit: EnergyAuditSummary,
    /// A real-time run's deadline misses and tick lateness.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub realtime: Option<RealtimeSummary>,
    /// The FTP's bag-weighted fuel economy, when asked for (`--ftp`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ftp: Option<Ftp>,
    /// Every calibration event applied, with its tick (as in `calibration.toml`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub calibration: Vec<input::calibration::CalEntry>,
    /// What the XCP slave did, when the run served XCP (`--xcp`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub xcp: Option<XcpSummary>,
    /// What the browser desk served, when the run had one (`--web`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub web: Option<WebSummary>,
    /// What the live CAN view served, when the run had one (`--can-server`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub can_server: Option<CanServerSummary>,
    /// The run went on past the cycle's end (`--hold-end`): the cycle's
    /// length, after which its last speed was held.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cycle_held_from_s: Option<f64>,
    /// This summary was recomputed from the record of a run cut short (it
    /// wrote none), not accumulated by the run at every tick.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recomputed: Option<Recomputed>,
    /// The jerk at the vehicle, tick to tick (none in a summary recomputed
    /// from a record's rows at a raster above 1 ms).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub jerk: Option<JerkSummary>,
}

/// The jerk at the vehicle: the change of its acceleration from one 1 ms
/// tick to the next (m/s^3), unfiltered.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JerkSummary {
    /// The largest while the vehicle moves (above [`JERK_MOVING_MPS`] on
    /// both ticks), and when.
    pub moving_max_mps3: f64,
    pub moving_max_time_s: f64,
    /// The largest within [`JERK_CLUTCH_WINDOW_S`] of the clutch being told
    /// to engage or release, or of it locking or freeing.
    pub clutch_max_mps3: f64,
    pub clutch_max_time_s: f64,
    /// The largest at all: a stop's is the rigid car's, whose wheels stick
    /// at rest and end its deceleration within a tick.
    pub max_mps3: f64,
    pub max_time_s: f64,
}

/// Below this the vehicle counts as stopping, for [`JerkSummary`].
pub const JERK_MOVING_MPS: f64 = 0.05;
/// How long after a clutch event its jerk counts as the clutch's.
pub const JERK_CLUTCH_WINDOW_S: f64 = 0.1;

/// How a summary was recomputed from a record (see [`Summary::recomputed`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Recomputed {
    /// The record's raster: each row stood for this many ticks.
    pub raster_ms: u64,
    /// Ticks the run was to last, and the ticks the record holds.
    pub planned_ticks: u64,
    pub recorded_ticks: u64,
    /// Whether the record was closed (a killed run's is not).
    pub record_finished: bool,
}

/// A run's XCP slave: where it listened and what it served.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct XcpSummary {
    pub address: String,
    pub sessions_count: u64,
    pub commands_count: u64,
    /// Commands answered with an XCP error.
    pub errors_count: u64,
    /// CONNECTs refused while another master had the session.
    pub refused_count: u64,
    /// Frames that were not XCP on Ethernet (dropped).
    pub malformed_count: u64,
    pub dtos_count: u64,
    /// Real time: ticks not handed to the slave because its queue was full.
    pub dropped_ticks: u64,
    /// Lockstep: how often the plant found the slave's queue full and waited, and for how long in all.
    #[serde(default)]
    pub waits_count: u64,
    #[serde(default)]
    pub waited_s: f64,
    /// The run in spans of ticks whose rows went to the slave (a master connected), with a DAQ running or not, and
    /// spans they did not, in the plant's wall clock from tick 0.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub spans: Vec<XcpSpan>,
}

/// Ticks `from_tick..to_tick` of a run with XCP, from `from_s` to `to_s` after tick 0 began; `handed`: their rows
/// went to the slave (a master connected); `daq`: and a DAQ list ran.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct XcpSpan {
    pub from_tick: u64,
    pub to_tick: u64,
    pub from_s: f64,
    pub to_s: f64,
    pub handed: bool,
    #[serde(default)]
    pub daq: bool,
}

/// A run's live CAN view (socketcand): where it listened and what it served.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CanServerSummary {
    pub address: String,
    pub clients_count: u64,
    /// CAN frames sent to the clients, and frames due that a client too slow to take them did not get (its
    /// queue was full).
    pub frames_sent: u64,
    pub frames_dropped: u64,
    /// Ticks the view did not get from the plant's rows (itself too slow; the record has every one).
    pub rows_missed: u64,
    /// Frames clients sent that were applied (a unit the network file lets be overridden), and refused.
    pub overrides_count: u64,
    pub refused_count: u64,
    /// Client messages that were not socketcand, or a command this server does not serve.
    pub malformed_count: u64,
    pub unsupported_count: u64,
}

/// A run's browser desk: where it listened and what it served.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WebSummary {
    pub address: String,
    /// Pages (WebSocket sessions) that watched.
    pub sessions_count: u64,
    /// Frames sent to the pages, and frames due that a page too slow to
    /// take them did not get (its connection's queue was full).
    pub frames_sent: u64,
    pub frames_dropped: u64,
    /// Ticks the desk did not get from the plant's rows (the desk itself too
    /// slow: the service dropped them; the record has every one).
    pub rows_missed: u64,
    /// Calibrations the pages asked for that went to the plant, and those refused.
    pub calibrations_count: u64,
    pub refused_count: u64,
    /// Requests refused for a missing or wrong token, or a foreign Origin.
    pub unauthorized_count: u64,
}

/// The FTP's fuel economy (40 CFR 600.113): bag 1 is the cold UDDS's first
/// 505 s, bag 2 the rest of it, bag 3 the first 505 s again with the engine
/// warm; the cold UDDS is bags 1 + 2, the hot UDDS bags 3 + 2, weighted
/// 0.43 / 0.57 in fuel per distance. Every bag's fuel is SOC-corrected.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Ftp {
    pub bag1_fuel_g: f64,
    pub bag1_mi: f64,
    pub bag2_fuel_g: f64,
    pub bag2_mi: f64,
    pub bag3_fuel_g: f64,
    pub bag3_mi: f64,
    pub cold_udds_mpg: f64,
    pub hot_udds_mpg: f64,
    pub ftp_mpg: f64,
}

/// US miles per gallon of `fuel_g` grams over `mi` miles (0 without fuel).
pub fn us_mpg(fuel_g: f64, mi: f64, fuel_density_kg_per_l: f64) -> f64 {
    if fuel_g > 0.0 { mi / (fuel_g / 1000.0 / fuel_density_kg_per_l / L_PER_US_GALLON) } else { 0.0 }
}

/// Weight of the cold UDDS in the FTP.
pub const FTP_COLD_WEIGHT: f64 = 0.43;

impl Ftp {
    /// From the runs of bag 1 (cold, 505 s), the whole cold UDDS and bag 3
    /// (warm, 505 s); `fuel_density_kg_per_l` turns grams into gallons.
    pub fn from_runs(bag1: &Summary, cold_udds: &Summary, bag3: &Summary, fuel_density_kg_per_l: f64) -> Ftp {
        let g = |s: &Summary| (s.soc_corrected_fuel_g, s.distance_mi);
        Ftp::from_fuel([g(bag1), g(cold_udds), g(bag3)], fuel_density_kg_per_l)
    }

    /// From the (fuel g, distance mi) of bag 1, the whole cold UDDS and bag 3.
    pub fn from_fuel(runs: [(f64, f64); 3], fuel_density_kg_per_l: f64) -> Ftp {
        let mpg = |g: f64, mi: f64| us_mpg(g, mi, fuel_density_kg_per_l);
        let [(f1, d1), (fc, dc), (f3, d3)] = runs;
        let (f2, d2) = (fc - f1, dc - d1);
        let cold = mpg(f1 + f2, d1 + d2);
        let hot = mpg(f3 + f2, d3 + d2);
        let ftp =
            if cold > 0.0 && hot > 0.0 { 1.0 / (FTP_COLD_WEIGHT / cold + (1.0 - FTP_COLD_WEIGHT) / hot) } else { 0.0 };
        Ftp {
            bag1_fuel_g: f1,
            bag1_mi: d1,
            bag2_fuel_g: f2,
            bag2_mi: d2,
            bag3_fuel_g: f3,
            bag3_mi: d3,
            cold_udds_mpg: cold,
            hot_udds_mpg: hot,
            ftp_mpg: ftp,
        }
    }
}

/// One unit's deadline misses in a real-time run.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct UnitMisses {
    /// Ticks whose frame was not in by its deadline while the unit was not
    /// lost (the plant held its last frame).
    #[serde(alias = "misses")]
    pub miss_ticks: u64,
    #[serde(alias = "longest_miss_run")]
    pub longest_miss_run_ticks: u64,
    /// Ticks the unit was lost (its safe state applied).
    #[serde(default)]
    pub lost_ticks: u64,
    /// How long after the bus frame its frame arrived, over the ticks it answered (us).
    #[serde(default)]
    pub response_p50_us: f64,
    #[serde(default)]
    pub response_p99_us: f64,
    #[serde(default)]
    pub response_max_us: f64,
}

/// A unit lost, back, or announced during a real-time run.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct NetEventInfo {
    pub tick: u64,
    pub time_s: f64,
    pub unit: String,
    /// `lost`, `rejoined`, `announced` or `refused`.
    pub event: String,
    pub detail: String,
}

/// A real-time run: 1 kHz of wall clock, tick k due at t0 + k ms.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct RealtimeSummary {
    pub ticks: u64,
    /// Ticks on which at least one unit missed its deadline, over all ticks.
    pub missed_tick_frac: f64,
    pub units: BTreeMap<String, UnitMisses>,
    /// How late the plant sent each tick's bus frame after its deadline (us).
    pub lateness_p50_us: f64,
    pub lateness_p99_us: f64,
    pub lateness_p999_us: f64,
    pub lateness_max_us: f64,
    #[serde(default)]
    pub events: Vec<NetEventInfo>,
    /// The lateness's whole distribution: `[upper edge ns, count]` of each
    /// bucket that holds a tick (within 0.4 %), so that runs can be pooled
    /// (`launch bench realtime`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lateness_buckets_ns: Vec<[u64; 2]>,
}

impl RealtimeSummary {
    pub fn from_stats(s: &bus::lockstep::RealtimeStats) -> RealtimeSummary {
        let us = |ns: u64| ns as f64 / 1000.0;
        let units = bus::UnitId::CONTROLLERS
            .iter()
            .map(|&u| {
                let r = &s.response_ns[u];
                let m = UnitMisses {
                    miss_ticks: s.misses[u],
                    longest_miss_run_ticks: s.longest_miss_run[u],
                    lost_ticks: s.lost_ticks[u],
                    response_p50_us: us(r.quantile(0.5)),
                    response_p99_us: us(r.quantile(0.99)),
                    response_max_us: us(r.max()),
                };
                (u.name().to_string(), m)
            })
            .collect();
        let events = s
            .events
            .iter()
            .map(|e| NetEventInfo {
                tick: e.tick,
                time_s: e.tick as f64 * bus::TICK_S,
                unit: e.unit.name().to_string(),
                event: e.kind.name().to_string(),
                detail: e.detail.clone(),
            })
            .collect();
        let late = &s.lateness_ns;
        RealtimeSummary {
            ticks: s.ticks,
            missed_tick_frac: if s.ticks > 0 { s.ticks_with_a_miss as f64 / s.ticks as f64 } else { 0.0 },
            units,
            lateness_p50_us: us(late.quantile(0.5)),
            lateness_p99_us: us(late.quantile(0.99)),
            lateness_p999_us: us(late.quantile(0.999)),
            lateness_max_us: us(late.max()),
            events,
            lateness_buckets_ns: late.buckets().map(|(v, n)| [v, n]).collect(),
        }
    }
}

/// How the run was run, for its summary.
#[derive(Debug, Clone, Default)]
pub struct RunInfo {
    pub mode: String,
    pub wait: String,
    pub network: String,
    pub processes: Vec<ProcessInfo>,
}

/// Writes `dir/summary.json`.
/// Reads `dir/summary.json`.
pub fn read_json(dir: &std::path::Path) -> anyhow::Result<Summary> {
    use anyhow::Context;
    let path = dir.join("summary.json");
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// Writes `dir/summary.json`.
pub fn write_json(dir: &std::path::Path, s: &Summary) -> anyhow::Result<()> {
    use anyhow::Context;
    let json = serde_json::to_string_pretty(s).context("serialising the summary")?;
    let path = dir.join("summary.json");
    std::fs::write(&path, json + "\n").with_context(|| format!("writing {}", path.display()))
}
