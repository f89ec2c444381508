//! The MG2 controller (the report's MicroAutoBox): torque control. The HVC's
//! torque request becomes d/q current references for the inverter, within
//! the machine's torque, power and speed limits and the inverter's current
//! and voltage limits; the sampled phase currents (Eq. 26) give the torque
//! estimate its trim loop closes on.

use blocks::foc::{MachineSample, TorqueController};
use bus::{Controller, Inputs, Mg2Cmd, MgControlMode, ParamSpec, TICK_S, UnitId, fault};
use vehicle::Vehicle;

/// The build label its unit binary announces.
pub const BUILD: &str = concat!(env!("CARGO_PKG_NAME"), " ", env!("CARGO_PKG_VERSION"));

/// MG2's tunable parameters (`[units.mg2_ecu.params]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Mg2Tuning {
    /// Integral gain of the torque trim on the measured currents.
    pub torque_trim_gain_per_s: f64,
}

/// What [`Mg2Tuning`] allows, in calibration order.
pub const PARAMS: &[ParamSpec] = &[ParamSpec {
    name: "torque_trim_gain_per_s",
    min: 0.0,
    max: 1000.0,
    min_exclusive: false,
    doc: "integral gain of MG2's torque trim on the measured currents",
}];

impl Default for Mg2Tuning {
    fn default() -> Self {
        Mg2Tuning { torque_trim_gain_per_s: blocks::foc::DEFAULT_TRIM_GAIN_PER_S }
    }
}

/// The MG2 controller.
#[derive(Debug, Clone)]
pub struct Mg2Ecu {
    ctl: TorqueController,
    tuning: Mg2Tuning,
}

impl Mg2Ecu {
    pub fn new(v: &Vehicle) -> Mg2Ecu {
        Mg2Ecu::tuned(v, &Mg2Tuning::default())
    }

    /// MG2's controller of a run, with `[units.mg2_ecu.params]`.
    pub fn from_params(v: &Vehicle, params: &toml::Table) -> Result<Mg2Ecu, input::ParamError> {
        let t: Mg2Tuning = input::params(UnitId::Mg2Ecu.name(), params)?;
        let p = &PARAMS[0];
        input::param_in("mg2_ecu", p.name, t.torque_trim_gain_per_s, (p.min, p.max), p.min_exclusive)?;
        Ok(Mg2Ecu::tuned(v, &t))
    }

    pub fn tuned(v: &Vehicle, t: &Mg2Tuning) -> Mg2Ecu {
        let (foc, limits) = v.spec.mg2.controller_params();
        Mg2Ecu { ctl: TorqueController::with_trim_gain(foc, limits, t.torque_trim_gain_per_s), tuning: *t }
    }
}

impl Controller for Mg2Ecu {
    type Output = Mg2Cmd;
    const UNIT: UnitId = UnitId::Mg2Ecu;

    fn params(&self) -> &'static [ParamSpec] {
        PARAMS
    }

    fn param(&self, index: usize) -> Option<f64> {
        (index == 0).then_some(self.tuning.torque_trim_gain_per_s)
    }

    fn calibrate(&mut self, index: usize, value: f64) -> Result<(), bus::CalibrationError> {
        if index != 0 {
            return Err(bus::CalibrationError::NotSettable { unit: "mg2_ecu", index });
        }
        self.tuning.torque_trim_gain_per_s = value;
        self.ctl.set_trim_gain(value);
        Ok(())
    }

    fn step(&mut self, inputs: &Inputs<'_>) -> Mg2Cmd {
        let s = inputs.sensors;
        let sample = MachineSample {
            speed_radps: s.mg2_speed_radps,
            phase_currents_a: [s.mg2_phase_a_current_a, s.mg2_phase_b_current_a, s.mg2_phase_c_current_a],
            electrical_angle_rad: s.mg2_rotor_angle_rad,
            dc_bus_v: s.dc_bus_voltage_v,
            voltage_limited: s.fault_bits & fault::MG2_VOLTAGE != 0,
        };
        let o = self.ctl.step(inputs.hvc.mg2_torque_req_nm, &sample, TICK_S);
        #[allow(clippy::needless_update)]
        Mg2Cmd {
            tick: s.tick,
            d_current_ref_a: o.id_ref_a,
            q_current_ref_a: o.iq_ref_a,
            torque_cmd_nm: o.torque_cmd_nm,
            d_current_meas_a: o.id_meas_a,
            q_current_meas_a: o.iq_meas_a,
            torque_est_nm: o.torque_est_nm,
            speed_target_radps: 0.0,
            torque_limit_nm: o.torque_limit_nm,
            control_mode_enum: MgControlMode::Torque as u32,
            derate_flag: o.derated as u32,
            // (the test-only alt-interface build has more fields)
            ..Mg2Cmd::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::{DriverCmd, EngineCmd, HvcCmd, Mg1Cmd, Sensors};
    use std::path::Path;

    fn run(ecu: &mut Mg2Ecu, req: f64, s: &Sensors) -> Mg2Cmd {
        let hvc = HvcCmd { mg2_torque_req_nm: req, ..HvcCmd::default() };
        ecu.step(&Inputs {
            sensors: s,
            driver: &DriverCmd::default(),
            hvc: &hvc,
            engine: &EngineCmd::default(),
            mg1: &Mg1Cmd::default(),
            mg2: &Mg2Cmd::default(),
        })
    }

    #[test]
    fn torque_request_becomes_currents_within_the_limits() {
        let v = Vehicle::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles/prius-2010.toml")).unwrap();
        let (foc, _) = v.spec.mg2.controller_params();
        let mut ecu = Mg2Ecu::new(&v);
        let s = Sensors { mg2_speed_radps: -250.0, dc_bus_voltage_v: 650.0, ..Sensors::default() };
        let mut c = Mg2Cmd::default();
        for _ in 0..200 {
            c = run(&mut ecu, -100.0, &s);
        }
        assert_eq!(c.torque_cmd_nm, -100.0, "ramped up to the request");
        let t = foc.torque_nm(c.d_current_ref_a, c.q_current_ref_a);
        // no plant here, so the sampled currents stay zero and the trim runs to its bound
        assert!((t - -100.0).abs() <= 0.03 * 207.0 + 1e-9, "within the trim's band: {t}");
        assert_eq!(c.derate_flag, 0);
        // beyond the torque and power curve: cut, flagged
        for _ in 0..200 {
            c = run(&mut ecu, -400.0, &s);
        }
        assert_eq!(c.torque_cmd_nm, -207.0);
        assert_eq!(c.derate_flag, 1);
        let fast = Sensors { mg2_speed_radps: -1200.0, dc_bus_voltage_v: 650.0, ..Sensors::default() };
        c = run(&mut ecu, -400.0, &fast);
        assert!((c.torque_limit_nm - 60_000.0 / 1200.0).abs() < 1e-9, "power limit at speed");
    }

    #[test]
    fn measured_currents_come_from_the_phase_samples() {
        let v = Vehicle::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../vehicles/prius-2010.toml")).unwrap();
        let mut ecu = Mg2Ecu::new(&v);
        let theta = 1.234;
        let (a, b, c) =
            blocks::transforms::dq0_to_abc(blocks::transforms::Dq0 { d: -20.0, q: 150.0, zero: 0.0 }, theta);
        let s = Sensors {
            mg2_phase_a_current_a: a,
            mg2_phase_b_current_a: b,
            mg2_phase_c_current_a: c,
            mg2_rotor_angle_rad: theta,
            dc_bus_voltage_v: 650.0,
            ..Sensors::default()
        };
        let out = run(&mut ecu, 0.0, &s);
        assert!((out.d_current_meas_a + 20.0).abs() < 1e-9 && (out.q_current_meas_a - 150.0).abs() < 1e-9);
        let (foc, _) = v.spec.mg2.controller_params();
        assert!((out.torque_est_nm - foc.torque_nm(-20.0, 150.0)).abs() < 1e-9);
    }
}
