"""MG2's torque controller as a pythonfmu FMU (FMI 2.0 co-simulation):
the Rust unit's (mg2_ecu) torque limits, ramp, Clarke/Park, PI torque trim
and torque to d/q current references, ported to Python in the same order.

Its variables are named as the network's fields (`sensors.FIELD`,
`hvc.FIELD`, `mg2.FIELD`), so the unit host binds them by name.

    pythonfmu build -f mg2_pi.py    ->  Mg2Pi.fmu
"""
import math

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
    "mg2.speed_target_radps",
    "mg2.torque_limit_nm",
]
# the seed-2013 vehicle's MG2 (vehicles/seed-2013.toml)
PARAMS = {
    "pole_pairs_count": 4.0,
    "pm_flux_linkage_wb": 0.050,
    "d_inductance_h": 0.00015,
    "q_inductance_h": 0.00030,
    "max_current_a": 520.0,
    "max_torque_nm": 140.0,
    "max_power_w": 43000.0,
    "max_speed_rpm": 8700.0,
}
MG2_VOLTAGE_FAULT = 1 << 4
INV_SQRT3 = 0.5773502691896258


def clamp(x, lo, hi):
    if x < lo:
        x = lo
    if x > hi:
        x = hi
    return x


def signum(x):
    return math.copysign(1.0, x)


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
        for name in OUTPUTS:
            setattr(self, name.split(".")[-1], 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output), nested=False)
        self.control_mode_enum = 0
        self.derate_flag = 0
        for name in ["mg2.control_mode_enum", "mg2.derate_flag"]:
            self.register_variable(Integer(name, causality=Fmi2Causality.output), nested=False)
        for name, value in PARAMS.items():
            setattr(self, name, value)
            self.register_variable(
                Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
            )
        self.torque_trim_gain_per_s = 30.0
        self.register_variable(
            Real("torque_trim_gain_per_s", causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)
        )
        # the tests' fault: doStep fails at this tick (-1: never)
        self.fail_at_tick_count = -1.0
        self.register_variable(
            Real("fail_at_tick_count", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        )
        self.trim_integrator = 0.0
        self.last_cmd_nm = 0.0
        self.slew_value = 0.0
        self.last_limited = True
        self.ticks = 0

    def exit_initialization_mode(self):
        self.max_speed_radps = self.max_speed_rpm * (math.pi / 30.0)

    def torque_of(self, i_d, i_q):
        return 1.5 * self.pole_pairs_count * (
            self.pm_flux_linkage_wb * i_q + (self.d_inductance_h - self.q_inductance_h) * i_d * i_q
        )

    def current_refs(self, torque_nm, speed_radps, dc_bus_v):
        psi, ld, lq, pp = self.pm_flux_linkage_wb, self.d_inductance_h, self.q_inductance_h, self.pole_pairs_count
        t = torque_nm if math.isfinite(torque_nm) else 0.0
        we = abs(pp * speed_radps)
        imax = self.max_current_a
        v_max = 0.92 * max(dc_bus_v, 0.0) / math.sqrt(3.0)
        k0 = 1.5 * pp * psi
        iq0 = t / k0
        if abs(iq0) <= imax:
            lq_iq = lq * iq0
            if we * we * (lq_iq * lq_iq + psi * psi) <= v_max * v_max:
                return 0.0, iq0, False
        limited = False
        i_d = 0.0
        i_q = 0.0
        for _ in range(3):
            k = 1.5 * pp * (psi + (ld - lq) * i_d)
            i_q = t / k if k > 0.0 else 0.0
            iq_cap = math.sqrt(max(imax * imax - i_d * i_d, 0.0))
            if abs(i_q) > iq_cap:
                i_q = iq_cap * signum(i_q)
                limited = True
            if we < 1e-3:
                break
            flux_max = v_max / we
            lq_iq = lq * i_q
            room = flux_max * flux_max - lq_iq * lq_iq
            if room <= 0.0:
                i_d = -min(psi / ld, imax)
                cap = min(flux_max / lq, math.sqrt(max(imax * imax - i_d * i_d, 0.0)))
                i_q = signum(i_q) * min(cap, abs(i_q))
                limited = True
                break
            id_v = (math.sqrt(room) - psi) / ld
            i_d = max(min(id_v, 0.0), -imax)
        torque = self.torque_of(i_d, i_q)
        if abs(torque - t) > 1e-6 * (1.0 + abs(t)):
            limited = True
        return i_d, i_q, limited

    def limit_nm(self, speed_radps, torque_sign):
        w = abs(speed_radps)
        t = self.max_torque_nm
        if w * t > self.max_power_w:
            t = self.max_power_w / w
        start = 0.97 * self.max_speed_radps
        if torque_sign * speed_radps > 0.0 and w > start:
            k = clamp((self.max_speed_radps - w) / (self.max_speed_radps - start), 0.0, 1.0)
            return t * k, True
        return t, False

    def trim_step(self, error, dt_s, lo, hi):
        p = 0.0 * error
        candidate = self.trim_integrator + self.torque_trim_gain_per_s * error * dt_s
        unclamped = p + candidate
        pushing_out = (unclamped > hi and error > 0.0) or (unclamped < lo and error < 0.0)
        if not pushing_out:
            self.trim_integrator = candidate
        self.trim_integrator = clamp(self.trim_integrator, lo, hi)
        return clamp(p + self.trim_integrator, lo, hi)

    def do_step(self, current_time, step_size):
        if self.ticks == int(self.fail_at_tick_count):
            self.log(f"torque request out of its table at t = {current_time:.3f} s (test fault)", Fmi2Status.error)
            return False
        dt = 0.001
        req = self.mg2_torque_req_nm if math.isfinite(self.mg2_torque_req_nm) else 0.0
        speed = self.mg2_speed_radps
        voltage_limited = (self.fault_bits & MG2_VOLTAGE_FAULT) != 0
        lim, speed_derated = self.limit_nm(speed, signum(req))
        rate = abs(10.0 * self.max_torque_nm)
        target = clamp(req, -lim, lim)
        self.slew_value += clamp(target - self.slew_value, -rate * dt, rate * dt)
        cmd = clamp(self.slew_value, -lim, lim)
        s = math.sin(self.mg2_rotor_angle_rad)
        co = math.cos(self.mg2_rotor_angle_rad)
        ia, ib, ic = self.mg2_phase_a_current_a, self.mg2_phase_b_current_a, self.mg2_phase_c_current_a
        alpha = (2.0 / 3.0) * (ia - 0.5 * (ib + ic))
        beta = (ib - ic) * INV_SQRT3
        d = alpha * co + beta * s
        q = alpha * s - beta * co
        est = self.torque_of(d, q)
        limited_now = speed_derated or abs(req) > lim or voltage_limited
        trim_limit = 0.03 * self.max_torque_nm
        if self.last_limited or voltage_limited or self.last_cmd_nm == 0.0:
            trim = self.trim_integrator
        else:
            trim = self.trim_step(self.last_cmd_nm - est, dt, -trim_limit, trim_limit)
        i_d, i_q, refs_limited = self.current_refs(0.0 if cmd == 0.0 else cmd + trim, speed, self.dc_bus_voltage_v)
        self.last_cmd_nm = cmd
        self.last_limited = limited_now or refs_limited
        self.d_current_ref_a = i_d
        self.q_current_ref_a = i_q
        self.torque_cmd_nm = cmd
        self.d_current_meas_a = d
        self.q_current_meas_a = q
        self.torque_est_nm = est
        self.speed_target_radps = 0.0
        self.torque_limit_nm = lim
        self.control_mode_enum = 0
        self.derate_flag = 1 if (limited_now or refs_limited) else 0
        self.ticks += 1
        if self.ticks == 1:
            self.log("first step")
        return True
