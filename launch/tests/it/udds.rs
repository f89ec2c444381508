//! The whole vehicle over the whole UDDS, in one process: the acceptance
//! figures of the report and the physics invariants, checked on every tick.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use crate::common;
use std::path::{Path, PathBuf};

use bus::{BusFrames, HvcState, VehicleMode};
use driver::Cycle;
use inprocess::InProcessNetwork;
use record::summary::{RunInfo, Summary, SummaryBuilder};
use vehicle::{RPM_TO_RADPS, Vehicle};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn vehicle(name: &str) -> Vehicle {
    Vehicle::load(&root().join(format!("vehicles/{name}.toml"))).unwrap()
}

/// Gear ratios straight from the tooth counts, independent of the
/// `vehicle::Ratios` the plant and controllers use.
fn eq15_from_teeth(v: &Vehicle) -> (f64, f64, f64, f64) {
    let g = &v.spec.gears;
    let rho1 = g.ps_sun_teeth as f64 / g.ps_ring_teeth as f64;
    let rho2 = g.msr_sun_teeth as f64 / g.msr_ring_teeth as f64;
    ((1.0 + rho1) / rho1, rho2 / rho1, rho1, rho2)
}

struct Checked {
    summary: Summary,
    hybrid_ticks: u64,
    released_ticks: u64,
    engine_speed_err_rms_rpm: f64,
    /// The largest one-tick change of the vehicle's acceleration as the
    /// clutch engages (the jolt of the slip it takes up), m/s².
    clutch_jolt_max_mps2: f64,
}

/// Runs UDDS with the rule-based HVC, checking the invariants on every tick.
fn run_udds(name: &str) -> Checked {
    run_udds_with(name, false)
}

/// Runs UDDS (with the ECMS build's HVC if `ecms`), checking the invariants
/// on every tick.
fn run_udds_with(name: &str, ecms: bool) -> Checked {
    let v = vehicle(name);
    let (k1, k2, rho1, rho2) = eq15_from_teeth(&v);
    let cycle = Cycle::udds().unwrap();
    let ticks = (cycle.duration_s() * 1000.0) as u64;
    let mut net = InProcessNetwork::new(&v, cycle.clone(), 0.65);
    if ecms {
        net.hvc = hvc_ecu::HvcEcu::with_ecms(&v, &hvc_ecu::ecms::EcmsTuning::default());
    }
    let mut sb = SummaryBuilder::new(cycle, net.plant.sensors());
    let mut prev: Option<BusFrames> = None;
    let (mut hybrid_ticks, mut released_ticks) = (0u64, 0u64);
    let (mut err_sq, mut err_n) = (0.0, 0u64);
    let mut clutch_jolt_max_mps2 = 0.0f64;
    for _ in 0..ticks {
        let row = *net.tick();
        let s = &row.sensors;
        if let Some(p) = &prev
            && p.sensors.clutch_engaged_flag == 0
            && s.clutch_engaged_flag == 1
        {
            clutch_jolt_max_mps2 =
                clutch_jolt_max_mps2.max((s.vehicle_accel_mps2 - p.sensors.vehicle_accel_mps2).abs());
        }
        if s.engine_speed_radps == 0.0
            && s.engine_fuel_rate_gps == 0.0
            && prev.as_ref().is_some_and(|p| p.sensors.engine_speed_radps == 0.0)
        {
            assert_eq!(s.engine_torque_nm, 0.0, "{name} tick {}: a stopped engine makes no torque", s.tick);
        }
        let tol = |x: f64| 1e-9 * (1.0 + x.abs());
        if s.clutch_engaged_flag == 0 {
            released_ticks += 1;
            // Eq. 15 with ratios from the tooth counts
            let eq15 = k1 * s.engine_speed_radps + k2 * s.mg2_speed_radps;
            assert!((s.mg1_speed_radps - eq15).abs() < tol(eq15), "{name} tick {}: Eq. 15", s.tick);
            assert!(s.engine_speed_radps >= 0.0, "{name} tick {}: engine turning backwards", s.tick);
        } else {
            // carrier grounded: engine at rest, MG1, MG2 and the ring in their ratios (Eq. 6)
            assert_eq!(s.engine_speed_radps, 0.0, "{name} tick {}", s.tick);
            assert!((s.ring_speed_radps + rho1 * s.mg1_speed_radps).abs() < tol(s.ring_speed_radps));
            assert!((s.ring_speed_radps + rho2 * s.mg2_speed_radps).abs() < tol(s.ring_speed_radps));
        }
        if row.hvc.vehicle_mode_enum == VehicleMode::Hybrid as u32 {
            hybrid_ticks += 1;
            assert_eq!(s.clutch_engaged_flag, 0, "{name} tick {}: hybrid needs the carrier free", s.tick);
            // MG1's speed loop, through Eq. 15, puts the engine where the HVC asked a tick before
            if let Some(p) = &prev
                && p.hvc.vehicle_mode_enum == VehicleMode::Hybrid as u32
            {
                let e = (s.engine_speed_radps - p.hvc.engine_speed_target_radps) / RPM_TO_RADPS;
                err_sq += e * e;
                err_n += 1;
            }
        }
        sb.observe(&row);
        prev = Some(row);
    }
    let info = RunInfo { mode: "in_process".into(), ..RunInfo::default() };
    let summary = sb.finish(net.plant.sensors(), net.plant.audit(), &v, &info, 1.0);
    // the summary's fuel (from the frames) is the audit's (from the engine model)
    let fuel_from_audit_g = net.plant.audit().fuel_chemical_j / (v.spec.engine.fuel_lhv_j_per_kg / 1000.0);
    assert!((summary.fuel_g - fuel_from_audit_g).abs() < 1e-6 * fuel_from_audit_g, "{name}: fuel books differ");
    Checked {
        summary,
        hybrid_ticks,
        released_ticks,
        engine_speed_err_rms_rpm: if err_n > 0 { (err_sq / err_n as f64).sqrt() } else { f64::NAN },
        clutch_jolt_max_mps2,
    }
}

#[test]
fn seed_2013_meets_the_report_over_udds() {
    let _g = common::shared();
    let c = run_udds("seed-2013");
    let s = &c.summary;
    eprintln!("{}", s.table());
    assert_eq!(s.ticks, 1_369_000);
    assert_eq!(s.trace_violation_ticks, 0, "EPA driver tolerance");
    assert!(s.speed_error_rms_mph <= 0.3, "rms {}", s.speed_error_rms_mph);
    // engine stops and starts at speed included: the HVC counts only the MG1
    // torque that reaches the gear (not what spins MG1's rotor) as wheel torque
    assert!(s.speed_error_max_mph < 0.3, "max {}", s.speed_error_max_mph);
    assert!(s.soc_min_frac >= 0.55 && s.soc_max_frac <= 0.72, "SOC {}..{}", s.soc_min_frac, s.soc_max_frac);
    assert!((s.soc_end_frac - 0.60).abs() <= 0.03, "SOC ends at {}", s.soc_end_frac);
    assert!(s.time_share.ev_frac > 0.0 && s.time_share.hybrid_frac > 0.0, "both modes occur");
    assert!(c.hybrid_ticks > 10_000 && c.released_ticks > c.hybrid_ticks);
    assert!(c.engine_speed_err_rms_rpm < 25.0, "engine speed tracking {} rpm rms", c.engine_speed_err_rms_rpm);
    assert!(s.engine_start_count > 0);
    // every start follows a rule of Fig. 4.2
    let ctl = &vehicle("seed-2013").spec.control;
    for e in &s.engine_start_events {
        match e.reason.as_str() {
            "soc_low_and_torque_request" => {
                assert!(e.soc_frac < ctl.soc_low_frac && e.wheel_torque_req_nm > 0.0, "{e:?}")
            }
            "soc_emergency" => assert!(e.soc_frac < ctl.soc_emergency_frac, "{e:?}"),
            other => panic!("start not by Fig. 4.2: {other} {e:?}"),
        }
    }
    assert!(s.fault_ticks.is_empty(), "the HVC keeps the plant inside its limits: {:?}", s.fault_ticks);
    assert!(s.energy_audit.closure_error_frac < 0.005, "closure {}", s.energy_audit.closure_error_frac);
    assert!(s.energy_audit.losses.engine_j > 0.0 && s.energy_audit.wheel_work_negative_j < 0.0);
}

#[test]
fn prius_2010_closes_its_energy_books_and_reports_fuel_economy() {
    let _g = common::shared();
    let c = run_udds("prius-2010");
    let s = &c.summary;
    eprintln!("{}", s.table());
    assert!(s.mpg.is_some_and(|m| m > 20.0 && m < 200.0), "{:?}", s.mpg);
    assert!(s.soc_corrected_mpg.is_some());
    let a = &s.energy_audit;
    assert!(a.closure_error_frac < 0.001, "closure {}", a.closure_error_frac);
    // every loss is booked as its own sink, each where the physics has it
    let l = &a.losses;
    for (name, j) in [
        ("boost converter", l.boost_converter_j),
        ("accessories", l.accessories_j),
        ("MG1 map", l.mg1_map_j),
        ("MG2 map", l.mg2_map_j),
        ("battery coulombic", l.battery_coulombic_j),
        ("engine start fuel", l.engine_start_fuel_j),
        ("gear meshes", l.gear_mesh_j),
    ] {
        assert!(j > 1e3, "{name}: {j} J");
    }
    // the accessories draw their 300 W the whole run
    assert!((l.accessories_j - 300.0 * s.sim_time_s).abs() < 1.0, "{}", l.accessories_j);
    // start fuel: its grams at every start
    let start_g = vehicle("prius-2010").spec.engine.start_fuel_g;
    let lhv_j_per_g = 43_000.0;
    assert!((l.engine_start_fuel_j - start_g * lhv_j_per_g * s.engine_start_count as f64).abs() < 1.0);
    assert_eq!(s.trace_violation_ticks, 0);
    assert!(s.fault_ticks.is_empty(), "{:?}", s.fault_ticks);
    // the start rules of the Prius file: by demand, not the SOC rule alone
    assert!(s.engine_start_events.iter().any(|e| e.reason == "power_demand"));
    assert!(s.engine_start_events.iter().all(|e| e.reason != "none"));
    // the engine is fuelled for a share of the cycle like the stock car's
    let fuelled = s.time_share.engine_idle_frac + s.time_share.engine_power_frac;
    assert!((0.3..0.6).contains(&fuelled), "engine fuelled {fuelled}");
    // the clutch engages on an engine at rest: no jolt (it was up to 7 m/s² with 30 rpm of slip)
    assert!(c.clutch_jolt_max_mps2 < 0.5, "clutch jolt {} m/s^2", c.clutch_jolt_max_mps2);
    // the friction clutch: its slip booked, its engagements' jerk bounded
    assert!(l.clutch_j > 100.0, "clutch slip {} J", l.clutch_j);
    let j = s.jerk.as_ref().unwrap();
    assert!(j.clutch_max_mps3 < 50.0, "jerk {} m/s^3 at the clutch, at {} s", j.clutch_max_mps3, j.clutch_max_time_s);
    let _ = HvcState::EvEngineOff;
}

#[test]
fn prius_2010_keeps_its_soc_in_the_window_on_a_long_motorway_stretch() {
    let _g = common::shared();
    // 110 km/h for 15 min, 120 km/h for 5 min, 100 km/h for 10 min, a CSV in km/h
    let csv = "time_s,speed_kmh\n0,0\n20,0\n60,110\n960,110\n980,120\n1280,120\n1300,100\n1900,100\n1960,0\n1980,0\n";
    let cycle = Cycle::parse(csv, Path::new("motorway.csv"), "motorway").unwrap();
    let v = vehicle("prius-2010");
    let ticks = (cycle.duration_s() * 1000.0) as u64;
    let mut net = InProcessNetwork::new(&v, cycle.clone(), 0.65);
    let mut sb = SummaryBuilder::new(cycle, net.plant.sensors());
    for _ in 0..ticks {
        sb.observe(net.tick());
    }
    let info = RunInfo { mode: "in_process".into(), ..RunInfo::default() };
    let s = sb.finish(net.plant.sensors(), net.plant.audit(), &v, &info, 1.0);
    let ctl = &v.spec.control;
    // the statechart's limits, with 1 point of SOC for the regeneration of the last stop
    assert!(s.soc_max_frac <= ctl.soc_high_frac + 0.01, "SOC max {}", s.soc_max_frac);
    assert!(s.soc_min_frac >= ctl.soc_emergency_frac, "SOC min {}", s.soc_min_frac);
    assert_eq!(s.trace_violation_ticks, 0);
    assert!(s.fault_ticks.is_empty(), "{:?}", s.fault_ticks);
}

/// Charge-sustaining: the SOC ends within this of where it started.
const SUSTAINED_SOC_FRAC: f64 = 0.01;

/// The ECMS HVC follows the trace as well as the rule-based one: no more
/// violations, and RMS and maximum errors no more than a hair above.
fn tracks_as_well(ecms: &Summary, rules: &Summary) {
    assert!(ecms.trace_violation_ticks <= rules.trace_violation_ticks);
    assert!(
        ecms.speed_error_max_mph <= rules.speed_error_max_mph + 0.05,
        "max error: ECMS {} mph, rules {} mph",
        ecms.speed_error_max_mph,
        rules.speed_error_max_mph
    );
    assert!(
        ecms.speed_error_rms_mph <= 1.1 * rules.speed_error_rms_mph + 0.002,
        "RMS error: ECMS {} mph, rules {} mph",
        ecms.speed_error_rms_mph,
        rules.speed_error_rms_mph
    );
}

#[test]
fn ecms_hvc_is_charge_sustaining_and_beats_the_rules_on_the_seed_vehicle() {
    let _g = common::shared();
    let rules = run_udds("seed-2013").summary;
    let c = run_udds_with("seed-2013", true);
    let s = &c.summary;
    eprintln!("{}", s.table());
    assert!(
        (s.soc_end_frac - s.soc_start_frac).abs() <= SUSTAINED_SOC_FRAC,
        "SOC {} -> {}",
        s.soc_start_frac,
        s.soc_end_frac
    );
    assert!(s.soc_min_frac >= 0.55 && s.soc_max_frac <= 0.72, "SOC {}..{}", s.soc_min_frac, s.soc_max_frac);
    tracks_as_well(s, &rules);
    let (e, r) = (s.soc_corrected_mpg.unwrap(), rules.soc_corrected_mpg.unwrap());
    assert!(e >= 1.05 * r, "ECMS {e:.1} mpg vs rules {r:.1} mpg (SOC-corrected)");
    // every start is the strategy's (or the emergency rule's), and the statechart shell still holds
    assert!(s.engine_start_events.iter().all(|e| e.reason == "ecms_cost" || e.reason == "soc_emergency"));
    assert!(c.hybrid_ticks > 10_000 && c.released_ticks > c.hybrid_ticks);
    assert!(c.engine_speed_err_rms_rpm < 25.0, "engine speed tracking {} rpm rms", c.engine_speed_err_rms_rpm);
    assert!(s.fault_ticks.is_empty(), "{:?}", s.fault_ticks);
    assert!(s.energy_audit.closure_error_frac < 0.005, "closure {}", s.energy_audit.closure_error_frac);
}

#[test]
fn ecms_hvc_is_charge_sustaining_on_the_prius() {
    let _g = common::shared();
    let rules = run_udds("prius-2010").summary;
    let c = run_udds_with("prius-2010", true);
    let s = &c.summary;
    eprintln!("{}", s.table());
    // it sustains the charge around its own target, the middle of the
    // Prius's SOC window (62.5 %), which is below the run's start
    let v = vehicle("prius-2010");
    let target = 0.5 * (v.spec.control.soc_low_frac + v.spec.control.soc_high_frac);
    assert!(
        (s.soc_end_frac - target).abs() <= SUSTAINED_SOC_FRAC,
        "SOC {} -> {} (target {target})",
        s.soc_start_frac,
        s.soc_end_frac
    );
    assert_eq!(s.trace_violation_ticks, 0);
    tracks_as_well(s, &rules);
    assert!(s.fault_ticks.is_empty(), "{:?}", s.fault_ticks);
    assert!(s.energy_audit.closure_error_frac < 0.005, "closure {}", s.energy_audit.closure_error_frac);
}
