//! The MG2 controller (the report's MicroAutoBox): torque control. The HVC's
//! torque request becomes d/q current references for the inverter, within
//! the machine's torque, power and speed limits and the inverter's current
//! and voltage limits; the sampled phase currents (Eq. 26) give the torque
//! estimate its trim loop closes on.

use blocks::foc::{MachineSample, TorqueController};
use bus::{Controller, Inputs, Mg2Cmd, MgControlMode, TICK_S, UnitId, fault};
use vehicle::Vehicle;

/// The MG2 controller.
#[derive(Debug, Clone)]
pub struct Mg2Ecu {
    ctl: TorqueController,
}

impl Mg2Ecu {
    pub fn new(v: &Vehicle) -> Mg2Ecu {
        let (foc, limits) = v.spec.mg2.controller_params();
        Mg2Ecu {
            ctl: TorqueController::new(foc, limits),
        }
    }
}

impl Controller for Mg2Ecu {
    type Output = Mg2Cmd;
    const UNIT: UnitId = UnitId::Mg2Ecu;

    fn step(&mut self, inputs: &Inputs<'_>) -> Mg2Cmd {
        let s = inputs.sensors;
        let sample = MachineSample {
            speed_radps: s.mg2_speed_radps,
            phase_currents_a: [
                s.mg2_phase_a_current_a,
                s.mg2_phase_b_current_a,
                s.mg2_phase_c_current_a,
            ],
            electrical_angle_rad: s.mg2_rotor_angle_rad,
            dc_bus_v: s.dc_bus_voltage_v,
            voltage_limited: s.fault_bits & fault::MG2_VOLTAGE != 0,
        };
        let o = self.ctl.step(inputs.hvc.mg2_torque_req_nm, &sample, TICK_S);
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
        }
    }
}
