//! The MG1 controller. In hybrid mode MG1 holds the engine at the HVC's speed
//! target: its own speed target follows from Eq. 15,
//! `ω_mg1* = k1 ω_engine* + k2 ω_mg2`, closed by a speed PI with the engine
//! torque's reaction (`-T_engine / k1`) as feed-forward. The same loop cranks
//! the engine to start it and pulls it to rest to stop it. In EV mode (clutch
//! engaged) MG1 is torque-controlled and drives alongside MG2.

use blocks::foc::{MachineSample, TorqueController};
use blocks::{Pi, PiGains};
use bus::{Controller, Inputs, Mg1Cmd, MgControlMode, ParamSpec, TICK_S, UnitId, fault};
use vehicle::{Ratios, Vehicle};

/// The build label its unit binary announces.
pub const BUILD: &str = concat!(env!("CARGO_PKG_NAME"), " ", env!("CARGO_PKG_VERSION"));

/// MG1's tunable parameters (`[units.mg1_ecu.params]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Mg1Tuning {
    /// Bandwidth of the speed loop.
    pub speed_bandwidth_radps: f64,
}

/// What [`Mg1Tuning`] allows, in calibration order.
pub const PARAMS: &[ParamSpec] = &[ParamSpec {
    name: "speed_bandwidth_radps",
    min: 0.0,
    max: 300.0,
    min_exclusive: true,
    doc: "bandwidth of MG1's speed loop (holds the engine speed in hybrid mode)",
}];

impl Default for Mg1Tuning {
    fn default() -> Self {
        Mg1Tuning { speed_bandwidth_radps: 40.0 }
    }
}

/// The MG1 controller.
#[derive(Debug, Clone)]
pub struct Mg1Ecu {
    ctl: TorqueController,
    speed_pi: Pi,
    ratios: Ratios,
    tuning: Mg1Tuning,
    inertia_kgm2: f64,
    max_speed_radps: f64,
    was_speed_mode: bool,
    last_torque_nm: f64,
}

/// Inertia MG1 sees when it accelerates its own shaft with the clutch
/// released: `1 / (k M⁻¹ kᵀ)` with `k = (k1, k2)` (MG1's torque acts on both
/// coordinates of the gear train, and its speed is `k1 ω_e + k2 ω_m`).
pub fn mg1_effective_inertia_kgm2(v: &Vehicle) -> f64 {
    let r = &v.ratios;
    let [[m00, m01], [_, m11]] = v.mass_matrix_kgm2();
    let det = m00 * m11 - m01 * m01;
    // k M⁻¹ kᵀ with M⁻¹ = [m11 -m01; -m01 m00] / det
    let kmk = (r.k1 * r.k1 * m11 - 2.0 * r.k1 * r.k2 * m01 + r.k2 * r.k2 * m00) / det;
    1.0 / kmk
}

impl Mg1Ecu {
    pub fn new(v: &Vehicle) -> Mg1Ecu {
        Mg1Ecu::tuned(v, &Mg1Tuning::default())
    }

    /// MG1's controller of a run, with `[units.mg1_ecu.params]`.
    pub fn from_params(v: &Vehicle, params: &toml::Table) -> Result<Mg1Ecu, input::ParamError> {
        let t: Mg1Tuning = input::params(UnitId::Mg1Ecu.name(), params)?;
        let p = &PARAMS[0];
        input::param_in("mg1_ecu", p.name, t.speed_bandwidth_radps, (p.min, p.max), p.min_exclusive)?;
        Ok(Mg1Ecu::tuned(v, &t))
    }

    pub fn tuned(v: &Vehicle, t: &Mg1Tuning) -> Mg1Ecu {
        let (foc, limits) = v.spec.mg1.controller_params();
        let j = mg1_effective_inertia_kgm2(v);
        Mg1Ecu {
            ctl: TorqueController::new(foc, limits),
            speed_pi: Pi::new(speed_gains(j, t.speed_bandwidth_radps)),
            ratios: v.ratios,
            tuning: *t,
            inertia_kgm2: j,
            max_speed_radps: limits.max_speed_radps,
            was_speed_mode: false,
            last_torque_nm: 0.0,
        }
    }
}

/// The speed PI of a bandwidth: `kp = J bw`, the integral's corner at a quarter of it.
fn speed_gains(inertia_kgm2: f64, bw_radps: f64) -> PiGains {
    let kp = inertia_kgm2 * bw_radps;
    PiGains { kp, ki_per_s: kp * bw_radps / 4.0 }
}

impl Controller for Mg1Ecu {
    type Output = Mg1Cmd;
    const UNIT: UnitId = UnitId::Mg1Ecu;

    fn params(&self) -> &'static [ParamSpec] {
        PARAMS
    }

    fn param(&self, index: usize) -> Option<f64> {
        (index == 0).then_some(self.tuning.speed_bandwidth_radps)
    }

    fn calibrate(&mut self, index: usize, value: f64) -> Result<(), bus::CalibrationError> {
        if index != 0 {
            return Err(bus::CalibrationError::NotSettable { unit: "mg1_ecu", index });
        }
        self.tuning.speed_bandwidth_radps = value;
        self.speed_pi.set_gains(speed_gains(self.inertia_kgm2, value));
        Ok(())
    }

    fn step(&mut self, inputs: &Inputs<'_>) -> Mg1Cmd {
        let s = inputs.sensors;
        let hvc = inputs.hvc;
        let speed_mode = hvc.mg1_speed_mode_flag != 0;
        let (lim, _) = self.ctl.limits.limit_nm(s.mg1_speed_radps, 1.0);
        let (torque_req, target) = if speed_mode {
            // Eq. 15: the MG1 speed that puts the engine at its target
            let w_target = self
                .ratios
                .mg1_speed_radps(hvc.engine_speed_target_radps, s.mg2_speed_radps)
                .clamp(-0.98 * self.max_speed_radps, 0.98 * self.max_speed_radps);
            let ff = -s.engine_torque_nm / self.ratios.k1;
            if !self.was_speed_mode {
                // bumpless transfer from torque control
                self.speed_pi.reset_to(self.last_torque_nm - ff);
            }
            let t = ff + self.speed_pi.step(w_target - s.mg1_speed_radps, TICK_S, -lim - ff, lim - ff);
            (t, w_target)
        } else {
            (hvc.mg1_torque_req_nm, 0.0)
        };
        self.was_speed_mode = speed_mode;
        let sample = MachineSample {
            speed_radps: s.mg1_speed_radps,
            phase_currents_a: [s.mg1_phase_a_current_a, s.mg1_phase_b_current_a, s.mg1_phase_c_current_a],
            electrical_angle_rad: s.mg1_rotor_angle_rad,
            dc_bus_v: s.dc_bus_voltage_v,
            voltage_limited: s.fault_bits & fault::MG1_VOLTAGE != 0,
        };
        let o = self.ctl.step(torque_req, &sample, TICK_S);
        self.last_torque_nm = o.torque_cmd_nm;
        Mg1Cmd {
            tick: s.tick,
            d_current_ref_a: o.id_ref_a,
            q_current_ref_a: o.iq_ref_a,
            torque_cmd_nm: o.torque_cmd_nm,
            d_current_meas_a: o.id_meas_a,
            q_current_meas_a: o.iq_meas_a,
            torque_est_nm: o.torque_est_nm,
            speed_target_radps: target,
            torque_limit_nm: o.torque_limit_nm,
            control_mode_enum: if speed_mode { MgControlMode::Speed } else { MgControlMode::Torque } as u32,
            derate_flag: o.derated as u32,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::{DriverCmd, EngineCmd, HvcCmd, Mg2Cmd, Sensors};
    use std::path::Path;

    fn run(ecu: &mut Mg1Ecu, hvc: &HvcCmd, s: &Sensors) -> Mg1Cmd {
        ecu.step(&Inputs {
            sensors: s,
            driver: &DriverCmd::default(),
            hvc,
            engine: &EngineCmd::default(),
            mg1: &Mg1Cmd::default(),
            mg2: &Mg2Cmd::default(),
        })
    }

    fn seed() -> Vehicle {
        Vehicle::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles/seed-2013.toml")).unwrap()
    }

    #[test]
    fn speed_target_is_eq15_of_the_engine_target() {
        let v = seed();
        let r = v.ratios;
        let mut ecu = Mg1Ecu::new(&v);
        let hvc = HvcCmd { mg1_speed_mode_flag: 1, engine_speed_target_radps: 150.0, ..HvcCmd::default() };
        let s = Sensors { mg2_speed_radps: -400.0, dc_bus_voltage_v: 360.0, ..Sensors::default() };
        let out = run(&mut ecu, &hvc, &s);
        assert_eq!(out.control_mode_enum, MgControlMode::Speed as u32);
        assert!((out.speed_target_radps - (r.k1 * 150.0 + r.k2 * -400.0)).abs() < 1e-9);
    }

    #[test]
    fn speed_loop_is_bumpless_feeds_forward_the_engine_torque_and_corrects_errors() {
        let v = seed();
        let r = v.ratios;
        let mut ecu = Mg1Ecu::new(&v);
        let hvc = HvcCmd { mg1_speed_mode_flag: 1, engine_speed_target_radps: 150.0, ..HvcCmd::default() };
        let w_m = -400.0;
        let on_target = Sensors {
            engine_speed_radps: 150.0,
            engine_torque_nm: 100.0,
            mg2_speed_radps: w_m,
            mg1_speed_radps: r.mg1_speed_radps(150.0, w_m),
            dc_bus_voltage_v: 360.0,
            ..Sensors::default()
        };
        // switching from torque control (at 0 N*m) does not bump the torque
        let out = run(&mut ecu, &hvc, &on_target);
        assert!(out.torque_cmd_nm.abs() < 1e-9, "{}", out.torque_cmd_nm);
        // more engine torque is reacted at once by -dT / k1 (after the torque ramp)
        let more = Sensors { engine_torque_nm: 150.0, ..on_target };
        let mut after = Mg1Cmd::default();
        for _ in 0..50 {
            after = run(&mut ecu, &hvc, &more);
        }
        assert!((after.torque_cmd_nm - out.torque_cmd_nm + 50.0 / r.k1).abs() < 0.2, "{}", after.torque_cmd_nm);
        // too fast: more braking torque
        let fast = Sensors { mg1_speed_radps: more.mg1_speed_radps + 20.0, ..more };
        let mut out = Mg1Cmd::default();
        for _ in 0..20 {
            out = run(&mut ecu, &hvc, &fast);
        }
        assert!(out.torque_cmd_nm < after.torque_cmd_nm - 1.0);
    }

    #[test]
    fn torque_mode_passes_the_request() {
        let v = seed();
        let mut ecu = Mg1Ecu::new(&v);
        let hvc = HvcCmd { mg1_torque_req_nm: -20.0, ..HvcCmd::default() };
        let s = Sensors { mg1_speed_radps: -300.0, dc_bus_voltage_v: 360.0, ..Sensors::default() };
        let mut out = Mg1Cmd::default();
        for _ in 0..50 {
            out = run(&mut ecu, &hvc, &s);
        }
        assert_eq!(out.control_mode_enum, MgControlMode::Torque as u32);
        assert_eq!(out.torque_cmd_nm, -20.0);
    }

    #[test]
    fn effective_inertia_is_between_mg1_alone_and_mg1_plus_engine() {
        let v = seed();
        let j = mg1_effective_inertia_kgm2(&v);
        let jg = v.spec.mg1.rotor_inertia_kgm2 + v.spec.gears.ps_sun_inertia_kgm2;
        let je = v.spec.engine.inertia_kgm2 + v.spec.gears.carrier_inertia_kgm2;
        assert!(j > jg && j < jg + je / (v.ratios.k1 * v.ratios.k1) * 1.01, "{j}");
    }
}
