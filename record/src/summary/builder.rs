//! The summary accumulated tick by tick.

use std::collections::BTreeMap;

use bus::{BusFrames, EngineMode, HvcState, Sensors, TICK_S, VehicleMode, fault, start_reason};
use driver::Cycle;
use vehicle::{EnergyAudit, MPH_TO_MPS, Vehicle};

use super::{
    CHARGE_PATH_EFFICIENCY, EnergyAuditSummary, JERK_CLUTCH_WINDOW_S, JERK_MOVING_MPS, JerkSummary, RunInfo,
    StartEvent, Summary, TimeShare,
};

/// Metres in a statute mile.
pub const M_PER_MILE: f64 = 1609.344;
pub(crate) const L_PER_US_GALLON: f64 = 3.785_411_784;

/// Accumulates the summary tick by tick.
#[derive(Debug, Clone)]
pub struct SummaryBuilder {
    cycle: Cycle,
    now: driver::Cursor,
    band: [driver::Cursor; 2],
    calibration: Vec<input::calibration::CalEntry>,
    ticks: u64,
    fuel_g: f64,
    soc_start: f64,
    soc_min: f64,
    soc_max: f64,
    soc_last: f64,
    distance_m: f64,
    err_max: [f64; 3], // all, ev, hybrid (m/s)
    err_sq: [f64; 3],
    err_n: [u64; 3],
    violations: u64,
    vehicle_mode: [u64; 2],
    engine_mode: [u64; 3],
    starts: Vec<StartEvent>,
    clutch_events: u64,
    hvc_transitions: u64,
    last_state: Option<u32>,
    last_clutch: Option<u32>,
    faults: [u64; 16],
    jerk: JerkTracker,
}

/// The jerk's maxima, tick by tick (see [`JerkSummary`]).
#[derive(Debug, Clone, Default)]
struct JerkTracker {
    last: Option<(f64, f64)>, // speed, acceleration
    last_command: Option<u32>,
    /// The tick of the last clutch command change or lock/free.
    clutch_event_tick: Option<u64>,
    out: JerkSummary,
}

impl JerkTracker {
    fn observe(&mut self, s: &Sensors, clutch_command: u32) {
        let changed = self.last_command.is_some_and(|c| c != clutch_command);
        self.last_command = Some(clutch_command);
        if changed {
            self.clutch_event_tick = Some(s.tick);
        }
        let (v, a) = (s.vehicle_speed_mps, s.vehicle_accel_mps2);
        if let Some((v0, a0)) = self.last.replace((v, a)) {
            let j = (a - a0).abs() / TICK_S;
            let t = s.tick as f64 * TICK_S;
            let o = &mut self.out;
            if j > o.max_mps3 {
                (o.max_mps3, o.max_time_s) = (j, t);
            }
            if v0.abs().min(v.abs()) > JERK_MOVING_MPS && j > o.moving_max_mps3 {
                (o.moving_max_mps3, o.moving_max_time_s) = (j, t);
            }
            let near_clutch =
                self.clutch_event_tick.is_some_and(|k| (s.tick - k) as f64 * TICK_S <= JERK_CLUTCH_WINDOW_S);
            if near_clutch && j > o.clutch_max_mps3 {
                (o.clutch_max_mps3, o.clutch_max_time_s) = (j, t);
            }
        }
    }
}

fn reason_name(r: u32) -> &'static str {
    match r {
        start_reason::SOC_LOW => "soc_low_and_torque_request",
        start_reason::SOC_EMERGENCY => "soc_emergency",
        start_reason::POWER_DEMAND => "power_demand",
        start_reason::EV_SPEED => "ev_speed",
        start_reason::WARM_UP => "warm_up",
        start_reason::ECMS => "ecms_cost",
        _ => "none",
    }
}

pub fn fault_name(bit: u32) -> &'static str {
    match bit {
        fault::BATTERY_CURRENT => "battery_current",
        fault::BATTERY_SOC => "battery_soc",
        fault::BATTERY_POWER => "battery_power",
        fault::MG1_VOLTAGE => "mg1_voltage_limit",
        fault::MG2_VOLTAGE => "mg2_voltage_limit",
        fault::MG1_OVERSPEED => "mg1_overspeed",
        fault::MG2_OVERSPEED => "mg2_overspeed",
        fault::ENGINE_OVERSPEED => "engine_overspeed",
        fault::BAD_COMMAND => "bad_command",
        _ => "other",
    }
}

impl SummaryBuilder {
    pub fn new(cycle: Cycle, initial: &Sensors) -> SummaryBuilder {
        SummaryBuilder {
            cycle,
            now: driver::Cursor::default(),
            band: [driver::Cursor::default(); 2],
            calibration: Vec::new(),
            ticks: 0,
            fuel_g: 0.0,
            soc_start: initial.battery_soc_frac,
            soc_min: initial.battery_soc_frac,
            soc_max: initial.battery_soc_frac,
            soc_last: initial.battery_soc_frac,
            distance_m: 0.0,
            err_max: [0.0; 3],
            err_sq: [0.0; 3],
            err_n: [0; 3],
            violations: 0,
            vehicle_mode: [0; 2],
            engine_mode: [0; 3],
            starts: Vec::new(),
            clutch_events: 0,
            hvc_transitions: 0,
            last_state: None,
            last_clutch: None,
            faults: [0; 16],
            jerk: JerkTracker::default(),
        }
    }

    /// Observes tick `k`: `Sensors(k)` and the controllers' frames of tick `k`.
    /// A calibration event applied (listed in the summary).
    pub fn calibrated(&mut self, e: input::calibration::CalEntry) {
        self.calibration.push(e);
    }

    pub fn observe(&mut self, f: &BusFrames) {
        let s = &f.sensors;
        let h = &f.hvc;
        self.ticks += 1;
        self.observe_sensors(s);
        self.jerk.observe(s, h.clutch_engage_flag);
        let t = s.tick as f64 * TICK_S;
        let v = s.vehicle_speed_mps;
        let err = (v - self.cycle.speed_at(&mut self.now, t)).abs();
        let hybrid = h.vehicle_mode_enum == VehicleMode::Hybrid as u32;
        for i in [0, if hybrid { 2 } else { 1 }] {
            self.err_max[i] = self.err_max[i].max(err);
            self.err_sq[i] += err * err;
            self.err_n[i] += 1;
        }
        let (lo, hi) = self.cycle.tolerance_band_at(&mut self.band, t);
        if v < lo || v > hi {
            self.violations += 1;
        }
        self.vehicle_mode[(h.vehicle_mode_enum as usize).min(1)] += 1;
        self.engine_mode[(h.engine_mode_enum as usize).min(2)] += 1;
        if self.last_state != Some(h.hvc_state_enum) {
            if self.last_state.is_some() {
                self.hvc_transitions += 1;
            }
            if h.hvc_state_enum == HvcState::EngineStarting as u32 {
                self.starts.push(StartEvent {
                    tick: s.tick,
                    time_s: t,
                    reason: reason_name(h.start_reason_enum).to_string(),
                    soc_frac: s.battery_soc_frac,
                    wheel_torque_req_nm: h.wheel_torque_req_nm,
                    vehicle_speed_mph: v / MPH_TO_MPS,
                });
            }
            self.last_state = Some(h.hvc_state_enum);
        }
    }

    /// Fuel, SOC, distance, clutch and faults from a sensor frame (each frame
    /// `Sensors(k)`, k >= 1, carries what happened over `[k-1, k)`).
    fn observe_sensors(&mut self, s: &Sensors) {
        self.fuel_g += s.engine_fuel_rate_gps * TICK_S;
        self.soc_min = self.soc_min.min(s.battery_soc_frac);
        self.soc_max = self.soc_max.max(s.battery_soc_frac);
        self.soc_last = s.battery_soc_frac;
        self.distance_m = s.distance_m;
        if let Some(c) = self.last_clutch
            && c != s.clutch_engaged_flag
        {
            self.clutch_events += 1;
            self.jerk.clutch_event_tick = Some(s.tick);
        }
        self.last_clutch = Some(s.clutch_engaged_flag);
        let mut bits = s.fault_bits;
        while bits != 0 {
            let b = bits.trailing_zeros();
            self.faults[b as usize] += 1;
            bits &= bits - 1;
        }
    }

    /// The summary, given the final sensor frame (after the last step), the
    /// plant's audit and the wall time.
    pub fn finish(
        mut self,
        last: &Sensors,
        audit: &EnergyAudit,
        v: &Vehicle,
        run: &RunInfo,
        wall_time_s: f64,
    ) -> Summary {
        self.observe_sensors(last);
        let e = &v.spec.engine;
        let sim_time_s = self.ticks as f64 * TICK_S;
        let km = self.distance_m / 1000.0;
        let mi = self.distance_m / M_PER_MILE;
        let corrected_g = soc_corrected_fuel_g(
            v,
            self.fuel_g,
            audit.battery_chemical_j,
            (audit.engine_work_j, audit.fuel_chemical_j),
        );
        let fuel = FuelFigures::of(self.fuel_g, corrected_g, self.distance_m, e.fuel_density_kg_per_l);
        let rms = |i: usize| {
            if self.err_n[i] > 0 { (self.err_sq[i] / self.err_n[i] as f64).sqrt() / MPH_TO_MPS } else { 0.0 }
        };
        let n = self.ticks.max(1) as f64;
        let mut fault_ticks = BTreeMap::new();
        for (b, &count) in self.faults.iter().enumerate() {
            if count > 0 {
                fault_ticks.insert(fault_name(1 << b).to_string(), count);
            }
        }
        Summary {
            mode: run.mode.clone(),
            wait: run.wait.clone(),
            processes: run.processes.clone(),
            network: run.network.clone(),
            vehicle: v.name().to_string(),
            cycle: self.cycle.name.clone(),
            ticks: self.ticks,
            sim_time_s,
            wall_time_s,
            realtime_ratio: if wall_time_s > 0.0 { sim_time_s / wall_time_s } else { 0.0 },
            distance_km: km,
            distance_mi: mi,
            fuel_g: self.fuel_g,
            fuel_l: fuel.fuel_l,
            fuel_l_per_100km: fuel.l_per_100km,
            mpg: fuel.mpg,
            soc_corrected_fuel_g: corrected_g,
            soc_corrected_mpg: fuel.corrected_mpg,
            soc_start_frac: self.soc_start,
            soc_end_frac: self.soc_last,
            soc_min_frac: self.soc_min,
            soc_max_frac: self.soc_max,
            speed_error_max_mph: self.err_max[0] / MPH_TO_MPS,
            speed_error_rms_mph: rms(0),
            speed_error_ev_max_mph: self.err_max[1] / MPH_TO_MPS,
            speed_error_ev_rms_mph: rms(1),
            speed_error_hybrid_max_mph: self.err_max[2] / MPH_TO_MPS,
            speed_error_hybrid_rms_mph: rms(2),
            trace_violation_ticks: self.violations,
            trace_violation_s: self.violations as f64 * TICK_S,
            time_share: TimeShare {
                ev_frac: self.vehicle_mode[VehicleMode::Ev as usize] as f64 / n,
                hybrid_frac: self.vehicle_mode[VehicleMode::Hybrid as usize] as f64 / n,
                engine_off_frac: self.engine_mode[EngineMode::Off as usize] as f64 / n,
                engine_idle_frac: self.engine_mode[EngineMode::Idle as usize] as f64 / n,
                engine_power_frac: self.engine_mode[EngineMode::Power as usize] as f64 / n,
            },
            engine_start_count: self.starts.len() as u64,
            engine_start_events: self.starts,
            clutch_event_count: self.clutch_events,
            hvc_transition_count: self.hvc_transitions,
            fault_ticks,
            energy_audit: EnergyAuditSummary::from_audit(audit),
            realtime: None,
            ftp: None,
            calibration: std::mem::take(&mut self.calibration),
            xcp: None,
            web: None,
            can_server: None,
            cycle_held_from_s: (sim_time_s > self.cycle.duration_s() + TICK_S / 2.0).then(|| self.cycle.duration_s()),
            recomputed: None,
            jerk: Some(self.jerk.out),
        }
    }
}

/// A summary from a record's rows alone, for a run cut short that wrote
/// none: each row stands for the `raster_ms` ticks up to the next one (the
/// fuel, the modes, the tracking so weighted), the engine starts and clutch
/// events as the rows show them; no energy audit, processes or wall time.
pub fn recompute(
    rows: impl IntoIterator<Item = BusFrames>,
    (raster_ms, planned_ticks, finished): (u64, u64, bool),
    cycle: Cycle,
    v: &Vehicle,
    network: &str,
) -> Option<Summary> {
    let mut rows = rows.into_iter();
    let first = rows.next()?;
    let mut b = SummaryBuilder::new(cycle, &first.sensors);
    let mut last = first;
    for row in std::iter::once(first).chain(rows) {
        for _ in 0..raster_ms.max(1) {
            b.observe(&row);
        }
        last = row;
    }
    let run =
        RunInfo { mode: "recomputed".into(), wait: String::new(), network: network.to_string(), processes: Vec::new() };
    let mut s = b.finish(&last.sensors, &EnergyAudit::default(), v, &run, 0.0);
    if raster_ms > 1 {
        s.jerk = None;
    }
    s.recomputed =
        Some(super::Recomputed { raster_ms, planned_ticks, recorded_ticks: s.ticks, record_finished: finished });
    Some(s)
}

/// A distance's fuel figures as every summary gives them: the fuel's
/// litres, L/100 km (over 10 m or more) and US mpg, and the mpg of its
/// SOC-corrected amount (none without fuel or distance).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FuelFigures {
    pub fuel_l: f64,
    pub l_per_100km: Option<f64>,
    pub mpg: Option<f64>,
    pub corrected_mpg: Option<f64>,
}

impl FuelFigures {
    pub fn of(fuel_g: f64, corrected_g: f64, distance_m: f64, fuel_density_kg_per_l: f64) -> FuelFigures {
        let (km, mi) = (distance_m / 1000.0, distance_m / M_PER_MILE);
        let litres = |g: f64| g / 1000.0 / fuel_density_kg_per_l;
        let mpg = |l: f64| {
            if l > 0.0 && mi > 0.0 { Some(mi / (l / L_PER_US_GALLON)) } else { None }
        };
        let fuel_l = litres(fuel_g);
        FuelFigures {
            fuel_l,
            l_per_100km: if km > 0.01 { Some(fuel_l / km * 100.0) } else { None },
            mpg: mpg(fuel_l),
            corrected_mpg: mpg(litres(corrected_g)),
        }
    }
}

/// SOC correction: the fuel (g) plus the net chemical energy taken from the
/// battery (J; negative: charged) as fuel, at the run's mean engine
/// efficiency (`engine_work_j / fuel_chemical_j`, the map's best if no fuel
/// burnt) and [`CHARGE_PATH_EFFICIENCY`]. Runs and `launch optimize` alike.
pub fn soc_corrected_fuel_g(
    v: &Vehicle,
    fuel_g: f64,
    battery_chemical_j: f64,
    (engine_work_j, fuel_chemical_j): (f64, f64),
) -> f64 {
    let lhv_j_per_g = v.spec.engine.fuel_lhv_j_per_kg / 1000.0;
    let engine_eff = if fuel_chemical_j > 0.0 {
        (engine_work_j / fuel_chemical_j).clamp(0.05, 0.5)
    } else {
        best_engine_efficiency(v)
    };
    fuel_g + battery_chemical_j / (lhv_j_per_g * engine_eff * CHARGE_PATH_EFFICIENCY)
}

/// The best brake efficiency on the engine's map.
fn best_engine_efficiency(v: &Vehicle) -> f64 {
    let e = &v.spec.engine;
    let best = e.bsfc_g_per_kwh.iter().flatten().cloned().fold(f64::INFINITY, f64::min);
    (3.6e6 / (best * e.fuel_lhv_j_per_kg / 1000.0)).clamp(0.05, 0.5)
}
