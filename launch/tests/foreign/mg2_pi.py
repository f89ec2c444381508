"""MG2's torque controller (mg2_core.py, the Rust unit's port to Python) as
a pythonfmu FMU, FMI 2.0 co-simulation. Its variables are named as the
network's fields (`sensors.FIELD`, `hvc.FIELD`, `mg2.FIELD`), so the unit
host binds them by name; its machine constants are fixed parameters, the
torque trim's gain a tunable one.

    pythonfmu build -f mg2_pi.py mg2_core.py    ->  Mg2Pi.fmu
"""
from mg2_core import MG2_VOLTAGE_FAULT, PARAMS, Mg2Core
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

INPUTS = [
    "sensors.mg2_speed_radps",
    "sensors.mg2_phase_a_current_a",
    "sensors.mg2_phase_b_current_a",
    "sensors.mg2_phase_c_current_a",
    "sensors.mg2_rotor_angle_rad",
    "sensors.dc_bus_voltage_v",
    "hvc.mg2_torque_req_nm",
]
OUTPUTS = [
    "mg2.d_current_ref_a",
    "mg2.q_current_ref_a",
    "mg2.torque_cmd_nm",
    "mg2.d_current_meas_a",
    "mg2.q_current_meas_a",
    "mg2.torque_est_nm",
    "mg2.torque_limit_nm",
]


class Mg2Pi(Fmi2Slave):
    author = "hev-soft-ecu tests"
    description = "MG2 torque control (the mg2_ecu unit, in Python)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in INPUTS:
            setattr(self, name.split(".")[-1], 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input), nested=False)
        self.fault_bits = 0
        self.register_variable(Integer("sensors.fault_bits", causality=Fmi2Causality.input), nested=False)
        for name in OUTPUTS + ["mg2.speed_target_radps"]:
            setattr(self, name.split(".")[-1], 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output), nested=False)
        self.control_mode_enum = 0
        self.derate_flag = 0
        for name in ["mg2.control_mode_enum", "mg2.derate_flag"]:
            self.register_variable(Integer(name, causality=Fmi2Causality.output), nested=False)
        for name, value in PARAMS.items():
            setattr(self, name, value)
            tunable = name == "torque_trim_gain_per_s"
            v = Fmi2Variability.tunable if tunable else Fmi2Variability.fixed
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=v))
        # the tests' fault: doStep fails at this tick (-1: never)
        self.fail_at_tick_count = -1.0
        self.register_variable(
            Real("fail_at_tick_count", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        )
        self.core = None
        self.ticks = 0

    def exit_initialization_mode(self):
        self.core = Mg2Core(**{name: getattr(self, name) for name in PARAMS})

    def do_step(self, current_time, step_size):
        if self.ticks == int(self.fail_at_tick_count):
            self.log(f"torque request out of its table at t = {current_time:.3f} s (test fault)", Fmi2Status.error)
            return False
        self.core.torque_trim_gain_per_s = self.torque_trim_gain_per_s
        out = self.core.step(
            self.mg2_torque_req_nm,
            self.mg2_speed_radps,
            self.mg2_phase_a_current_a,
            self.mg2_phase_b_current_a,
            self.mg2_phase_c_current_a,
            self.mg2_rotor_angle_rad,
            self.dc_bus_voltage_v,
            (self.fault_bits & MG2_VOLTAGE_FAULT) != 0,
        )
        for name, value in zip(OUTPUTS, out[:7]):
            setattr(self, name.split(".")[-1], value)
        self.speed_target_radps = 0.0
        self.control_mode_enum = 0
        self.derate_flag = 1 if out[7] else 0
        self.ticks += 1
        if self.ticks == 1:
            self.log("first step")
        return True
