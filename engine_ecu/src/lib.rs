//! The engine soft-ECU: the HVC's engine mode and torque request become a
//! throttle command and a fuel enable, with
//!
//! - start: fuel stays cut while MG1 cranks, and is enabled once the engine
//!   turns faster than the ECU's firing speed;
//! - idle speed control: a PI on the throttle holds the idle speed (800 rpm)
//!   while MG1 is not holding the engine speed itself;
//! - torque control: throttle from the torque request through the
//!   full-load and motoring curves;
//! - stop and fuel cut: the fuel is cut when the HVC turns the engine off, or
//!   above the engine's maximum speed.

use blocks::{Pi, PiGains, Table1d};
use bus::{Controller, EngineCmd, EngineMode, EngineState, Inputs, ParamSpec, TICK_S, UnitId};
use vehicle::{RPM_TO_RADPS, Vehicle};

/// The build label its unit binary announces.
pub const BUILD: &str = concat!(env!("CARGO_PKG_NAME"), " ", env!("CARGO_PKG_VERSION"));

/// The engine ECU's tunable parameters (`[units.engine_ecu.params]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EngineTuning {
    /// Bandwidth of the idle speed loop.
    pub idle_bandwidth_radps: f64,
}

/// What [`EngineTuning`] allows, in calibration order.
pub const PARAMS: &[ParamSpec] = &[ParamSpec {
    name: "idle_bandwidth_radps",
    min: 0.0,
    max: 100.0,
    min_exclusive: true,
    doc: "bandwidth of the engine ECU's idle speed loop",
}];

impl Default for EngineTuning {
    fn default() -> Self {
        EngineTuning { idle_bandwidth_radps: 6.0 }
    }
}

/// The engine ECU.
#[derive(Debug, Clone)]
pub struct EngineEcu {
    full_load: Table1d,
    motoring: Table1d,
    idle_radps: f64,
    fire_radps: f64,
    stall_radps: f64,
    stopped_radps: f64,
    max_radps: f64,
    idle_pi: Pi,
    tuning: EngineTuning,
    /// The idle loop's `kp` per rad/s of bandwidth.
    idle_kp_per_bw: f64,
    state: EngineState,
    idle_control: bool,
    last_throttle: f64,
}

impl EngineEcu {
    pub fn new(v: &Vehicle) -> EngineEcu {
        EngineEcu::tuned(v, &EngineTuning::default())
    }

    /// The engine ECU of a run, with `[units.engine_ecu.params]`.
    pub fn from_params(v: &Vehicle, params: &toml::Table) -> Result<EngineEcu, input::ParamError> {
        let t: EngineTuning = input::params(UnitId::EngineEcu.name(), params)?;
        let p = &PARAMS[0];
        input::param_in("engine_ecu", p.name, t.idle_bandwidth_radps, (p.min, p.max), p.min_exclusive)?;
        Ok(EngineEcu::tuned(v, &t))
    }

    pub fn tuned(v: &Vehicle, t: &EngineTuning) -> EngineEcu {
        let e = &v.spec.engine;
        let idle = e.idle_speed_rpm * RPM_TO_RADPS;
        // inertia the idle loop accelerates: engine and carrier, MG1 free on the sun
        let [[m00, _], _] = v.mass_matrix_kgm2();
        let torque_span = v.engine_maps.full_load_nm.eval(idle) - v.engine_maps.motoring_nm.eval(idle);
        let idle_kp_per_bw = m00 / torque_span.max(1.0);
        EngineEcu {
            full_load: v.engine_maps.full_load_nm.clone(),
            motoring: v.engine_maps.motoring_nm.clone(),
            idle_radps: idle,
            // the ECU fires a little above the plant's minimum firing speed
            fire_radps: (e.firing_speed_rpm * 1.25).min(0.9 * e.idle_speed_rpm) * RPM_TO_RADPS,
            stall_radps: 0.5 * e.firing_speed_rpm * RPM_TO_RADPS,
            stopped_radps: 30.0 * RPM_TO_RADPS,
            max_radps: e.max_speed_rpm * RPM_TO_RADPS,
            idle_pi: Pi::new(idle_gains(idle_kp_per_bw, t.idle_bandwidth_radps)),
            tuning: *t,
            idle_kp_per_bw,
            state: EngineState::Stopped,
            idle_control: false,
            last_throttle: 0.0,
        }
    }

    /// Throttle for a brake torque at a speed.
    fn throttle_for(&self, torque_nm: f64, w: f64) -> f64 {
        let full = self.full_load.eval(w);
        let mot = self.motoring.eval(w);
        ((torque_nm - mot) / (full - mot).max(1e-6)).clamp(0.0, 1.0)
    }

    pub fn state(&self) -> EngineState {
        self.state
    }
}

/// The idle PI of a bandwidth: the integral's corner at half of it.
fn idle_gains(kp_per_bw: f64, bw_radps: f64) -> PiGains {
    let kp = kp_per_bw * bw_radps;
    PiGains { kp, ki_per_s: kp * bw_radps / 2.0 }
}

impl Controller for EngineEcu {
    type Output = EngineCmd;
    const UNIT: UnitId = UnitId::EngineEcu;

    fn params(&self) -> &'static [ParamSpec] {
        PARAMS
    }

    fn param(&self, index: usize) -> Option<f64> {
        (index == 0).then_some(self.tuning.idle_bandwidth_radps)
    }

    fn calibrate(&mut self, index: usize, value: f64) -> Result<(), bus::CalibrationError> {
        if index != 0 {
            return Err(bus::CalibrationError::NotSettable { unit: "engine_ecu", index });
        }
        self.tuning.idle_bandwidth_radps = value;
        self.idle_pi.set_gains(idle_gains(self.idle_kp_per_bw, value));
        Ok(())
    }

    fn step(&mut self, inputs: &Inputs<'_>) -> EngineCmd {
        let s = inputs.sensors;
        let hvc = inputs.hvc;
        let w = s.engine_speed_radps;
        let on = hvc.engine_mode_enum != EngineMode::Off as u32;
        self.state = match self.state {
            EngineState::Stopped if on => EngineState::Cranking,
            EngineState::Stopped => EngineState::Stopped,
            EngineState::Cranking if !on => {
                if w > self.stopped_radps {
                    EngineState::FuelCut
                } else {
                    EngineState::Stopped
                }
            }
            EngineState::Cranking if w >= self.fire_radps => EngineState::Running,
            EngineState::Cranking => EngineState::Cranking,
            EngineState::Running if !on || w > self.max_radps => EngineState::FuelCut,
            EngineState::Running if w < self.stall_radps => EngineState::Cranking,
            EngineState::Running => EngineState::Running,
            EngineState::FuelCut if on && w >= self.fire_radps && w <= self.max_radps => EngineState::Running,
            EngineState::FuelCut if on && w < self.fire_radps => EngineState::Cranking,
            EngineState::FuelCut if w <= self.stopped_radps => EngineState::Stopped,
            EngineState::FuelCut => EngineState::FuelCut,
        };
        let running = self.state == EngineState::Running;
        // idle speed control only while MG1 is not holding the engine speed
        let idle_control = running && hvc.engine_mode_enum == EngineMode::Idle as u32 && hvc.mg1_speed_mode_flag == 0;
        let (throttle, target) = if !running {
            (0.0, 0.0)
        } else if idle_control {
            let ff = self.throttle_for(0.0, w);
            if !self.idle_control {
                self.idle_pi.reset_to(self.last_throttle - ff);
            }
            let t = ff + self.idle_pi.step(self.idle_radps - w, TICK_S, -ff, 1.0 - ff);
            (t, 0.0)
        } else {
            let req =
                if hvc.engine_mode_enum == EngineMode::Power as u32 { hvc.engine_torque_req_nm.max(0.0) } else { 0.0 };
            (self.throttle_for(req, w), req)
        };
        self.idle_control = idle_control;
        self.last_throttle = throttle;
        EngineCmd {
            tick: s.tick,
            throttle_frac: throttle,
            torque_target_nm: target,
            fuel_enable_flag: running as u32,
            engine_state_enum: self.state as u32,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::{DriverCmd, HvcCmd, Mg1Cmd, Mg2Cmd, Sensors};
    use std::path::Path;

    fn vehicle() -> Vehicle {
        Vehicle::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles/prius-2010.toml")).unwrap()
    }

    fn step(ecu: &mut EngineEcu, speed_radps: f64, hvc: &HvcCmd) -> EngineCmd {
        let s = Sensors { engine_speed_radps: speed_radps, ..Sensors::default() };
        ecu.step(&Inputs {
            sensors: &s,
            driver: &DriverCmd::default(),
            hvc,
            engine: &EngineCmd::default(),
            mg1: &Mg1Cmd::default(),
            mg2: &Mg2Cmd::default(),
        })
    }

    #[test]
    fn start_fuels_only_above_the_firing_speed() {
        let v = vehicle();
        let mut ecu = EngineEcu::new(&v);
        let idle = HvcCmd { engine_mode_enum: EngineMode::Idle as u32, mg1_speed_mode_flag: 1, ..HvcCmd::default() };
        let c = step(&mut ecu, 0.0, &idle);
        assert_eq!(c.engine_state_enum, EngineState::Cranking as u32);
        assert_eq!(c.fuel_enable_flag, 0);
        let c = step(&mut ecu, 300.0 * RPM_TO_RADPS, &idle);
        assert_eq!(c.fuel_enable_flag, 0, "still cranking at 300 rpm");
        let c = step(&mut ecu, 600.0 * RPM_TO_RADPS, &idle);
        assert_eq!(c.engine_state_enum, EngineState::Running as u32);
        assert_eq!(c.fuel_enable_flag, 1);
        // while MG1 holds the speed, the ECU asks for zero brake torque
        let t = v.engine_maps.motoring_nm.eval(600.0 * RPM_TO_RADPS)
            + c.throttle_frac
                * (v.engine_maps.full_load_nm.eval(600.0 * RPM_TO_RADPS)
                    - v.engine_maps.motoring_nm.eval(600.0 * RPM_TO_RADPS));
        assert!(t.abs() < 1e-9, "{t}");
    }

    #[test]
    fn off_cuts_the_fuel_then_stops() {
        let v = vehicle();
        let mut ecu = EngineEcu::new(&v);
        let power =
            HvcCmd { engine_mode_enum: EngineMode::Power as u32, engine_torque_req_nm: 80.0, ..HvcCmd::default() };
        step(&mut ecu, 0.0, &power);
        let c = step(&mut ecu, 2000.0 * RPM_TO_RADPS, &power);
        assert_eq!(c.fuel_enable_flag, 1);
        assert!(c.throttle_frac > 0.0 && c.throttle_frac < 1.0);
        let off = HvcCmd::default();
        let c = step(&mut ecu, 1500.0 * RPM_TO_RADPS, &off);
        assert_eq!(c.engine_state_enum, EngineState::FuelCut as u32);
        assert_eq!((c.fuel_enable_flag, c.throttle_frac), (0, 0.0));
        let c = step(&mut ecu, 10.0 * RPM_TO_RADPS, &off);
        assert_eq!(c.engine_state_enum, EngineState::Stopped as u32);
    }

    #[test]
    fn fuel_cut_above_the_maximum_speed() {
        let v = vehicle();
        let mut ecu = EngineEcu::new(&v);
        let power =
            HvcCmd { engine_mode_enum: EngineMode::Power as u32, engine_torque_req_nm: 80.0, ..HvcCmd::default() };
        step(&mut ecu, 0.0, &power);
        step(&mut ecu, 2000.0 * RPM_TO_RADPS, &power);
        let c = step(&mut ecu, 5300.0 * RPM_TO_RADPS, &power);
        assert_eq!(c.fuel_enable_flag, 0);
    }

    #[test]
    fn torque_request_maps_to_throttle_through_the_curves() {
        let v = vehicle();
        let ecu = EngineEcu::new(&v);
        let w = 3000.0 * RPM_TO_RADPS;
        assert_eq!(ecu.throttle_for(v.engine_maps.full_load_nm.eval(w), w), 1.0);
        assert_eq!(ecu.throttle_for(v.engine_maps.motoring_nm.eval(w), w), 0.0);
        assert_eq!(ecu.throttle_for(1e6, w), 1.0);
    }

    #[test]
    fn idle_speed_control_holds_800_rpm() {
        // the engine and its carrier on their own, MG1 free: J w' = brake torque
        let v = vehicle();
        let mut ecu = EngineEcu::new(&v);
        let j = v.mass_matrix_kgm2()[0][0];
        let idle = HvcCmd { engine_mode_enum: EngineMode::Idle as u32, ..HvcCmd::default() };
        let mut w = 650.0 * RPM_TO_RADPS;
        step(&mut ecu, 0.0, &idle);
        let mut lag = 0.0;
        for k in 0..5000 {
            let c = step(&mut ecu, w, &idle);
            let target = c.throttle_frac * (v.engine_maps.full_load_nm.eval(w) - v.engine_maps.motoring_nm.eval(w));
            lag += (target - lag) * (1.0 - (-0.001f64 / v.spec.engine.torque_time_constant_s).exp());
            // a 5 N*m load after 2 s
            let load = if k > 2000 { 5.0 } else { 0.0 };
            w += 0.001 * (v.engine_maps.motoring_nm.eval(w) + lag - load) / j;
        }
        assert!((w / RPM_TO_RADPS - 800.0).abs() < 5.0, "{} rpm", w / RPM_TO_RADPS);
    }
}
