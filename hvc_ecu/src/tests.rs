//! The statechart of Fig. 4.2 under scripted inputs, and the torque
//! coordination of each state.

use super::modes::*;
use super::*;
use bus::{DriverCmd, EngineCmd, Mg1Cmd, Mg2Cmd, Sensors, start_reason};
use statig::blocking::StateMachine;
use std::path::Path;

fn params() -> ModeParams {
    ModeParams {
        soc_low_frac: 0.60,
        soc_high_frac: 0.70,
        soc_emergency_frac: 0.45,
        hybrid_min_speed_mps: 20.0 * MPH_TO_MPS,
        hybrid_exit_speed_mps: 15.0 * MPH_TO_MPS,
        brake_clutch_time_s: 1.0,
        engine_start_power_w: None,
        engine_stop_power_w: None,
        ev_max_speed_mps: 40.0,
        engine_started_radps: 75.0,
        engine_stopped_radps: 3.0,
        clutch_waits_for_lock: false,
    }
}

/// Calm conditions: SOC in the window, cruising at 30 mph, light torque.
fn calm() -> Conditions {
    Conditions {
        dt_s: 0.001,
        soc_frac: 0.65,
        torque_req_nm: 100.0,
        power_req_w: 5000.0,
        speed_mps: 30.0 * MPH_TO_MPS,
        braking_time_s: 0.0,
        engine_running: false,
        engine_speed_radps: 0.0,
        engine_cold: false,
        engine_wanted: None,
        clutch_engaged: true,
    }
}

fn machine(p: ModeParams) -> StateMachine<ModeLogic> {
    ModeLogic::new(p).state_machine()
}

fn state(sm: &StateMachine<ModeLogic>) -> HvcState {
    sm.state().id()
}

/// Drives the machine to `target` by the normal path.
fn reach(target: HvcState) -> StateMachine<ModeLogic> {
    reach_with(params(), target)
}

fn reach_with(p: ModeParams, target: HvcState) -> StateMachine<ModeLogic> {
    let mut sm = machine(p);
    sm.handle(&calm());
    assert_eq!(state(&sm), HvcState::EvEngineOff);
    if target == HvcState::EvEngineOff {
        return sm;
    }
    sm.handle(&Conditions { soc_frac: 0.59, ..calm() });
    assert_eq!(state(&sm), HvcState::EngineStarting);
    if target == HvcState::EngineStarting {
        return sm;
    }
    sm.handle(&Conditions {
        soc_frac: 0.59,
        engine_running: true,
        engine_speed_radps: 80.0,
        speed_mps: 10.0,
        ..calm()
    });
    assert_eq!(state(&sm), HvcState::EngineIdle);
    if target == HvcState::EngineIdle {
        return sm;
    }
    if target == HvcState::EngineStopping {
        sm.handle(&Conditions { braking_time_s: 1.001, torque_req_nm: -50.0, engine_running: true, ..calm() });
        assert_eq!(state(&sm), HvcState::EngineStopping);
        return sm;
    }
    sm.handle(&Conditions { soc_frac: 0.59, engine_running: true, engine_speed_radps: 80.0, ..calm() });
    assert_eq!(state(&sm), HvcState::Hybrid);
    sm
}

#[test]
fn off_to_starting_on_positive_torque_with_soc_below_low() {
    let mut sm = reach(HvcState::EvEngineOff);
    // SOC low but braking: no start
    sm.handle(&Conditions { soc_frac: 0.59, torque_req_nm: -10.0, ..calm() });
    assert_eq!(state(&sm), HvcState::EvEngineOff);
    // SOC fine and torque positive: no start
    sm.handle(&Conditions { soc_frac: 0.61, ..calm() });
    assert_eq!(state(&sm), HvcState::EvEngineOff);
    // zero torque: no start
    sm.handle(&Conditions { soc_frac: 0.59, torque_req_nm: 0.0, ..calm() });
    assert_eq!(state(&sm), HvcState::EvEngineOff);
    sm.handle(&Conditions { soc_frac: 0.59, ..calm() });
    assert_eq!(state(&sm), HvcState::EngineStarting);
    assert_eq!(sm.inner().start_reason, start_reason::SOC_LOW);
}

#[test]
fn off_to_starting_below_emergency_soc_whatever_the_torque() {
    let mut sm = reach(HvcState::EvEngineOff);
    sm.handle(&Conditions { soc_frac: 0.44, torque_req_nm: -100.0, speed_mps: 0.0, ..calm() });
    assert_eq!(state(&sm), HvcState::EngineStarting);
    assert_eq!(sm.inner().start_reason, start_reason::SOC_EMERGENCY);
}

#[test]
fn power_demand_start_only_where_enabled() {
    let mut sm = reach(HvcState::EvEngineOff);
    sm.handle(&Conditions { power_req_w: 50_000.0, ..calm() });
    assert_eq!(state(&sm), HvcState::EvEngineOff, "not in Fig. 4.2 unless the vehicle enables it");
    let mut sm = machine(ModeParams { engine_start_power_w: Some(20_000.0), ..params() });
    sm.handle(&Conditions { power_req_w: 19_000.0, ..calm() });
    assert_eq!(state(&sm), HvcState::EvEngineOff);
    sm.handle(&Conditions { power_req_w: 21_000.0, ..calm() });
    assert_eq!(state(&sm), HvcState::EngineStarting);
    assert_eq!(sm.inner().start_reason, start_reason::POWER_DEMAND);
}

#[test]
fn too_fast_for_ev_starts_the_engine_and_keeps_it() {
    let mut sm = reach(HvcState::EvEngineOff);
    sm.handle(&Conditions { speed_mps: 41.0, torque_req_nm: -10.0, power_req_w: 0.0, ..calm() });
    assert_eq!(state(&sm), HvcState::EngineStarting);
    assert_eq!(sm.inner().start_reason, start_reason::EV_SPEED);
    // in hybrid a full battery does not stop it while EV is impossible
    let mut sm = reach(HvcState::Hybrid);
    sm.handle(&Conditions { speed_mps: 41.0, soc_frac: 0.72, ..calm() });
    assert_eq!(state(&sm), HvcState::Hybrid);
    sm.handle(&Conditions { speed_mps: 35.0, soc_frac: 0.72, ..calm() });
    assert_eq!(state(&sm), HvcState::EngineStopping);
}

#[test]
fn the_engine_stops_on_low_demand_only_where_enabled_and_after_a_while() {
    let low = Conditions { power_req_w: 1000.0, ..calm() };
    let mut sm = reach(HvcState::Hybrid);
    for _ in 0..3000 {
        sm.handle(&low);
    }
    assert_eq!(state(&sm), HvcState::Hybrid, "Fig. 4.2 has no demand stop");
    let mut sm =
        machine(ModeParams { engine_start_power_w: Some(6000.0), engine_stop_power_w: Some(3000.0), ..params() });
    sm.handle(&Conditions { power_req_w: 7000.0, ..calm() });
    assert_eq!(state(&sm), HvcState::EngineStarting);
    sm.handle(&Conditions { engine_running: true, engine_speed_radps: 84.0, ..calm() });
    sm.handle(&Conditions { engine_running: true, engine_speed_radps: 84.0, ..calm() });
    assert_eq!(state(&sm), HvcState::Hybrid);
    for _ in 0..1900 {
        sm.handle(&low);
    }
    assert_eq!(state(&sm), HvcState::Hybrid, "a moment's lift does not stop it");
    for _ in 0..200 {
        sm.handle(&Conditions { engine_running: true, engine_speed_radps: 84.0, ..low });
    }
    assert_eq!(state(&sm), HvcState::EngineStopping);
    // nor while the engine warms up
    let mut sm =
        machine(ModeParams { engine_start_power_w: Some(6000.0), engine_stop_power_w: Some(3000.0), ..params() });
    sm.handle(&Conditions { engine_cold: true, torque_req_nm: -10.0, speed_mps: 0.0, ..calm() });
    assert_eq!(sm.inner().start_reason, start_reason::WARM_UP);
    sm.handle(&Conditions { engine_cold: true, engine_running: true, engine_speed_radps: 84.0, ..calm() });
    sm.handle(&Conditions { engine_cold: true, engine_running: true, engine_speed_radps: 84.0, ..calm() });
    assert_eq!(state(&sm), HvcState::Hybrid);
    for _ in 0..3000 {
        sm.handle(&Conditions { engine_cold: true, ..low });
    }
    assert_eq!(state(&sm), HvcState::Hybrid);
}

#[test]
fn starting_to_idle_once_the_engine_runs_at_idle_speed() {
    let mut sm = reach(HvcState::EngineStarting);
    sm.handle(&Conditions { engine_running: false, engine_speed_radps: 80.0, ..calm() });
    assert_eq!(state(&sm), HvcState::EngineStarting, "not fired yet");
    sm.handle(&Conditions { engine_running: true, engine_speed_radps: 60.0, ..calm() });
    assert_eq!(state(&sm), HvcState::EngineStarting, "fired, below idle");
    sm.handle(&Conditions { engine_running: true, engine_speed_radps: 76.0, ..calm() });
    assert_eq!(state(&sm), HvcState::EngineIdle);
}

#[test]
fn starting_gives_up_on_long_braking_and_on_timeout() {
    let mut sm = reach(HvcState::EngineStarting);
    sm.handle(&Conditions { braking_time_s: 1.01, torque_req_nm: -5.0, ..calm() });
    assert_eq!(state(&sm), HvcState::EngineStopping);
    let mut sm = reach(HvcState::EngineStarting);
    let mut ticks = 0;
    while state(&sm) == HvcState::EngineStarting && ticks < 10_000 {
        sm.handle(&calm());
        ticks += 1;
    }
    assert_eq!(state(&sm), HvcState::EngineStopping);
    assert!((ticks as f64 * 0.001 - START_TIMEOUT_S).abs() < 0.01, "gave up after {ticks} ticks");
}

#[test]
fn idle_to_hybrid_only_above_20_mph_with_positive_torque() {
    let mut sm = reach(HvcState::EngineIdle);
    let running = Conditions { engine_running: true, engine_speed_radps: 84.0, soc_frac: 0.59, ..calm() };
    sm.handle(&Conditions { speed_mps: 19.9 * MPH_TO_MPS, ..running });
    assert_eq!(state(&sm), HvcState::EngineIdle);
    sm.handle(&Conditions { torque_req_nm: 0.0, ..running });
    assert_eq!(state(&sm), HvcState::EngineIdle);
    sm.handle(&Conditions { speed_mps: 20.1 * MPH_TO_MPS, ..running });
    assert_eq!(state(&sm), HvcState::Hybrid);
}

#[test]
fn idle_to_hybrid_at_any_speed_below_emergency_soc() {
    let mut sm = reach(HvcState::EngineIdle);
    sm.handle(&Conditions { engine_running: true, soc_frac: 0.44, speed_mps: 0.0, torque_req_nm: 0.0, ..calm() });
    assert_eq!(state(&sm), HvcState::Hybrid);
}

#[test]
fn braking_longer_than_1_s_stops_the_engine_from_idle() {
    let mut sm = reach(HvcState::EngineIdle);
    let braking = Conditions { torque_req_nm: -80.0, engine_running: true, speed_mps: 10.0, ..calm() };
    sm.handle(&Conditions { braking_time_s: 0.999, ..braking });
    assert_eq!(state(&sm), HvcState::EngineIdle);
    sm.handle(&Conditions { braking_time_s: 1.001, ..braking });
    assert_eq!(state(&sm), HvcState::EngineStopping);
}

#[test]
fn charged_to_the_upper_limit_stops_the_engine() {
    let mut sm = reach(HvcState::EngineIdle);
    sm.handle(&Conditions { soc_frac: 0.70, engine_running: true, speed_mps: 10.0, ..calm() });
    assert_eq!(state(&sm), HvcState::EngineStopping);
    let mut sm = reach(HvcState::Hybrid);
    sm.handle(&Conditions { soc_frac: 0.6999, engine_running: true, ..calm() });
    assert_eq!(state(&sm), HvcState::Hybrid);
    sm.handle(&Conditions { soc_frac: 0.70, engine_running: true, ..calm() });
    assert_eq!(state(&sm), HvcState::EngineStopping);
}

#[test]
fn braking_in_hybrid_returns_to_ev_with_the_engine_idling() {
    let mut sm = reach(HvcState::Hybrid);
    sm.handle(&Conditions { torque_req_nm: -1.0, engine_running: true, ..calm() });
    assert_eq!(state(&sm), HvcState::EngineIdle);
}

#[test]
fn slowing_below_the_exit_speed_leaves_hybrid() {
    let mut sm = reach(HvcState::Hybrid);
    let running = Conditions { engine_running: true, ..calm() };
    sm.handle(&Conditions { speed_mps: 16.0 * MPH_TO_MPS, ..running });
    assert_eq!(state(&sm), HvcState::Hybrid, "hysteresis between 15 and 20 mph");
    sm.handle(&Conditions { speed_mps: 14.9 * MPH_TO_MPS, ..running });
    assert_eq!(state(&sm), HvcState::EngineIdle);
}

#[test]
fn stopping_engages_the_clutch_once_the_engine_is_at_rest() {
    let mut sm = reach(HvcState::EngineStopping);
    sm.handle(&Conditions { engine_speed_radps: 30.0, ..calm() });
    assert_eq!(state(&sm), HvcState::EngineStopping);
    sm.handle(&Conditions { engine_speed_radps: 2.0, ..calm() });
    assert_eq!(state(&sm), HvcState::EvEngineOff);
    // and on timeout even if the engine still turns
    let mut sm = reach(HvcState::EngineStopping);
    for _ in 0..(STOP_TIMEOUT_S * 1000.0) as usize + 2 {
        sm.handle(&Conditions { engine_speed_radps: 30.0, ..calm() });
    }
    assert_eq!(state(&sm), HvcState::EvEngineOff);
}

#[test]
fn with_a_friction_clutch_stopping_waits_for_the_plant_to_report_it_locked() {
    let mut sm = reach_with(ModeParams { clutch_waits_for_lock: true, ..params() }, HvcState::EngineStopping);
    let at_rest = Conditions { engine_speed_radps: 0.0, clutch_engaged: false, ..calm() };
    for _ in 0..(STOP_TIMEOUT_S * 1000.0) as usize + 2 {
        sm.handle(&at_rest);
        assert_eq!(state(&sm), HvcState::EngineStopping, "EV needs the clutch locked");
    }
    assert!(sm.inner().engine_at_rest(&at_rest), "so the clutch is told to engage");
    sm.handle(&Conditions { clutch_engaged: true, ..at_rest });
    assert_eq!(state(&sm), HvcState::EvEngineOff);
}

// ---- torque coordination ----

fn seed() -> Vehicle {
    Vehicle::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles/seed-2013.toml")).unwrap()
}

struct Bench {
    hvc: HvcEcu,
    sensors: Sensors,
    driver: DriverCmd,
    engine: EngineCmd,
    mg1: Mg1Cmd,
    mg2: Mg2Cmd,
}

impl Bench {
    fn new(v: &Vehicle, soc: f64, speed_mps: f64) -> Bench {
        let r = v.ratios;
        let wheel = speed_mps / v.spec.body.wheel_radius_m;
        let mg2 = r.mg2_speed_from_wheel(wheel);
        Bench {
            hvc: HvcEcu::new(v),
            sensors: Sensors {
                vehicle_speed_mps: speed_mps,
                wheel_speed_radps: wheel,
                mg2_speed_radps: mg2,
                mg1_speed_radps: r.mg1_speed_radps(0.0, mg2),
                battery_soc_frac: soc,
                battery_discharge_limit_w: 80_000.0,
                battery_charge_limit_w: 80_000.0,
                dc_bus_voltage_v: 360.0,
                clutch_engaged_flag: 1,
                ..Sensors::default()
            },
            driver: DriverCmd::default(),
            engine: EngineCmd::default(),
            mg1: Mg1Cmd::default(),
            mg2: Mg2Cmd::default(),
        }
    }

    fn step(&mut self) -> HvcCmd {
        let i = Inputs {
            sensors: &self.sensors,
            driver: &self.driver,
            hvc: &HvcCmd::default(),
            engine: &self.engine,
            mg1: &self.mg1,
            mg2: &self.mg2,
        };
        self.hvc.step(&i)
    }
}

#[test]
fn ev_splits_the_wheel_torque_1_to_1_between_mg2_and_mg1() {
    let v = seed();
    let r = v.ratios;
    let mut b = Bench::new(&v, 0.65, 8.0);
    b.driver.accel_pedal_frac = 0.2;
    let out = b.step();
    assert_eq!(out.hvc_state_enum, HvcState::EvEngineOff as u32);
    assert_eq!(out.clutch_engage_flag, 1);
    let from_mg2 = out.mg2_torque_req_nm * r.wheel_per_mg2_torque();
    let from_mg1 = out.mg1_torque_req_nm * r.wheel_per_mg1_torque_ev();
    assert!((from_mg2 - from_mg1).abs() < 1e-9, "{from_mg2} vs {from_mg1}");
    assert!((from_mg2 + from_mg1 - out.wheel_torque_req_nm).abs() < 1e-6);
    assert!(out.wheel_torque_req_nm > 0.0 && out.mg2_torque_req_nm < 0.0, "forward torque is negative at the machines");
}

#[test]
fn braking_blends_regeneration_then_friction() {
    let v = seed();
    let mut b = Bench::new(&v, 0.65, 15.0);
    b.driver.brake_pedal_frac = 0.05;
    let light = b.step();
    assert!(light.regen_wheel_torque_nm > 0.0);
    assert!(light.friction_brake_torque_req_nm.abs() < 1e-9, "light braking is all regenerative");
    assert!(
        light.mg2_torque_req_nm > 0.0 && light.mg1_torque_req_nm > 0.0,
        "both machines regenerate with the clutch in"
    );
    b.driver.brake_pedal_frac = 1.0;
    let hard = b.step();
    let total = hard.regen_wheel_torque_nm + hard.friction_brake_torque_req_nm;
    assert!((total + hard.wheel_torque_req_nm).abs() < 1e-6, "regen + friction = request");
    assert!(hard.friction_brake_torque_req_nm > 0.0);
    // a full battery takes nothing: all friction
    let mut b = Bench::new(&v, 0.65, 15.0);
    b.sensors.battery_charge_limit_w = 0.0;
    b.driver.brake_pedal_frac = 0.05;
    let full = b.step();
    assert!(full.regen_wheel_torque_nm.abs() < 1e-9 && full.friction_brake_torque_req_nm > 0.0);
    // near standstill regeneration fades out
    let mut b = Bench::new(&v, 0.65, 0.5);
    b.driver.brake_pedal_frac = 0.05;
    let slow = b.step();
    let total = slow.regen_wheel_torque_nm + slow.friction_brake_torque_req_nm;
    assert!(slow.regen_wheel_torque_nm <= 0.25 * total + 1e-9, "0.5 m/s is a quarter of the 2 m/s fade speed");
}

#[test]
fn ev_respects_the_battery_discharge_limit() {
    let v = seed();
    let mut b = Bench::new(&v, 0.65, 15.0);
    b.sensors.battery_discharge_limit_w = 5_000.0;
    b.driver.accel_pedal_frac = 1.0;
    let out = b.step();
    let mech = out.mg2_torque_req_nm * b.sensors.mg2_speed_radps + out.mg1_torque_req_nm * b.sensors.mg1_speed_radps;
    assert!(mech < 5_000.0 && mech > 3_000.0, "{mech} W");
}

#[test]
fn clutch_released_mg2_cancels_mg1_reaction() {
    let v = seed();
    let r = v.ratios;
    let mut b = Bench::new(&v, 0.59, 10.0);
    b.driver.accel_pedal_frac = 0.2;
    let first = b.step();
    assert_eq!(first.hvc_state_enum, HvcState::EngineStarting as u32);
    assert_eq!(first.clutch_engage_flag, 0);
    assert_eq!(first.mg1_speed_mode_flag, 1, "MG1 cranks in speed control");
    // MG1 pushes 30 N*m while cranking: MG2 adds what cancels k2 * 30 at the ring
    b.sensors.clutch_engaged_flag = 0;
    b.sensors.mg1_torque_nm = 30.0;
    let out = b.step();
    let q_req = out.wheel_torque_req_nm / r.wheel_per_mg2_torque();
    assert!((out.mg2_torque_req_nm + r.k2 * 30.0 - q_req).abs() < 1e-9);
}

#[test]
fn hybrid_sends_surplus_engine_power_to_mg1_not_the_wheels() {
    let v = seed();
    let r = v.ratios;
    let mut b = Bench::new(&v, 0.55, 15.0);
    b.driver.accel_pedal_frac = 0.05;
    b.step(); // starting
    b.engine.engine_state_enum = EngineState::Running as u32;
    b.sensors.engine_speed_radps = 84.0;
    b.sensors.clutch_engaged_flag = 0;
    b.step(); // idle
    let out = b.step(); // hybrid
    assert_eq!(out.hvc_state_enum, HvcState::Hybrid as u32);
    assert_eq!(out.vehicle_mode_enum, VehicleMode::Hybrid as u32);
    assert_eq!(out.engine_mode_enum, EngineMode::Power as u32);
    let power_req = out.wheel_torque_req_nm * b.sensors.wheel_speed_radps;
    assert!(
        out.engine_power_req_w > power_req + 1000.0,
        "charging at SOC 55 %: {} W for {} W",
        out.engine_power_req_w,
        power_req
    );
    // with the engine making torque and MG1 reacting it, the wheels get what the driver asked
    b.sensors.engine_torque_nm = 100.0;
    b.sensors.mg1_torque_nm = -100.0 / r.k1;
    let out = b.step();
    let wheel = (out.mg2_torque_req_nm + r.k2 * b.sensors.mg1_torque_nm) * r.wheel_per_mg2_torque();
    assert!((wheel - out.wheel_torque_req_nm).abs() < 1e-6, "{wheel} vs {}", out.wheel_torque_req_nm);
    assert!(out.mg2_torque_req_nm > 0.0, "MG2 absorbs the surplus (generates)");
    // the engine runs on its optimal line, within MG1's speed limit
    assert!(out.engine_speed_target_radps >= 83.0);
}

#[test]
fn with_a_friction_clutch_mg1_lets_the_engine_land_and_ev_waits_for_the_lock() {
    let v = Vehicle::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles/prius-2010.toml")).unwrap();
    assert!(v.spec.clutch.is_some());
    let mut b = Bench::new(&v, 0.50, 10.0);
    b.sensors.engine_coolant_temperature_degc = 90.0; // warm: no warm-up keeps it running
    b.driver.accel_pedal_frac = 0.05;
    b.step(); // starting: SOC below the low limit
    b.engine.engine_state_enum = EngineState::Running as u32;
    b.sensors.engine_speed_radps = 110.0;
    b.sensors.clutch_engaged_flag = 0;
    b.step(); // idle
    b.sensors.battery_soc_frac = 0.75;
    b.engine.engine_state_enum = EngineState::FuelCut as u32;
    let out = b.step(); // the SOC high: stopping
    assert_eq!(out.hvc_state_enum, HvcState::EngineStopping as u32);
    assert_eq!((out.mg1_speed_mode_flag, out.clutch_engage_flag), (1, 0), "MG1 pulls the engine down");
    b.sensors.engine_speed_radps = 3.0;
    let out = b.step();
    assert_eq!((out.mg1_speed_mode_flag, out.clutch_engage_flag), (0, 0), "MG1's speed loop lets it go");
    let pull = out.mg1_torque_req_nm * v.ratios.k1;
    assert!((pull + LANDING_PULL_NM).abs() < 1e-9, "MG1 pulls it gently to rest: {pull} N*m on carrier 1");
    b.sensors.engine_speed_radps = 0.01;
    for _ in 0..100 {
        let out = b.step();
        assert_eq!(out.hvc_state_enum, HvcState::EngineStopping as u32, "EV waits for the lock");
        assert_eq!(out.clutch_engage_flag, 1, "at rest: the clutch engages");
    }
    b.sensors.engine_speed_radps = 0.0;
    b.sensors.clutch_engaged_flag = 1;
    let out = b.step();
    assert_eq!(out.hvc_state_enum, HvcState::EvEngineOff as u32);
    assert_eq!(out.clutch_engage_flag, 1);
}
