"""MG2's torque controller (mg2_core.py) as a Python unit of the network,
over iceoryx2's Python binding: `[units.mg2_ecu] python = "mg2_unit.py"`.
With `fail_at_tick_count` in its params it raises at that tick (the
tests' fault)."""
from hev_contract import Mg2Cmd, Unit
from mg2_core import MG2_VOLTAGE_FAULT, Mg2Core


class Mg2Unit(Unit):
    UNIT = "mg2_ecu"
    BUILD = "mg2_unit.py (Python)"

    def __init__(self, params):
        super().__init__(params)
        self.fail_at = int(self.params.pop("fail_at_tick_count", -1))
        self.core = Mg2Core(**self.params)

    def step(self, inputs):
        s = inputs.sensors
        if s.tick == self.fail_at:
            raise ValueError(f"torque table lookup out of range at tick {s.tick} (test fault)")
        o = self.core.step(
            inputs.hvc.mg2_torque_req_nm,
            s.mg2_speed_radps,
            s.mg2_phase_a_current_a,
            s.mg2_phase_b_current_a,
            s.mg2_phase_c_current_a,
            s.mg2_rotor_angle_rad,
            s.dc_bus_voltage_v,
            (s.fault_bits & MG2_VOLTAGE_FAULT) != 0,
        )
        return Mg2Cmd(
            d_current_ref_a=o[0],
            q_current_ref_a=o[1],
            torque_cmd_nm=o[2],
            d_current_meas_a=o[3],
            q_current_meas_a=o[4],
            torque_est_nm=o[5],
            speed_target_radps=0.0,
            torque_limit_nm=o[6],
            control_mode_enum=0,
            derate_flag=1 if o[7] else 0,
        )
