"""MG2's torque controller in Python: the Rust unit's (mg2_ecu, on
blocks::foc::TorqueController) limits, ramp, Clarke/Park, PI torque trim
and torque to d/q current references, ported in the same order with the
same constants. Used by the pythonfmu FMU (mg2_pi.py) and the Python unit
(mg2_unit.py) of the tests."""
import math

MG2_VOLTAGE_FAULT = 1 << 4
INV_SQRT3 = 0.5773502691896258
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
    "torque_trim_gain_per_s": 30.0,
}


def clamp(x, lo, hi):
    if x < lo:
        x = lo
    if x > hi:
        x = hi
    return x


def signum(x):
    return math.copysign(1.0, x)


class Mg2Core:
    """The controller's state and its step; its parameters are attributes
    (PARAMS' names), read at each step."""

    def __init__(self, **params):
        for name, value in PARAMS.items():
            setattr(self, name, float(params.get(name, value)))
        self.trim_integrator = 0.0
        self.last_cmd_nm = 0.0
        self.slew_value = 0.0
        self.last_limited = True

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

    def step(self, req, speed, ia, ib, ic, angle, dc_bus_v, voltage_limited, dt=0.001):
        """One tick: (id_ref, iq_ref, torque_cmd, id_meas, iq_meas, torque_est, torque_limit, derated)."""
        self.max_speed_radps = self.max_speed_rpm * (math.pi / 30.0)
        req = req if math.isfinite(req) else 0.0
        lim, speed_derated = self.limit_nm(speed, signum(req))
        rate = abs(10.0 * self.max_torque_nm)
        target = clamp(req, -lim, lim)
        self.slew_value += clamp(target - self.slew_value, -rate * dt, rate * dt)
        cmd = clamp(self.slew_value, -lim, lim)
        s = math.sin(angle)
        co = math.cos(angle)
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
        i_d, i_q, refs_limited = self.current_refs(0.0 if cmd == 0.0 else cmd + trim, speed, dc_bus_v)
        self.last_cmd_nm = cmd
        self.last_limited = limited_now or refs_limited
        return i_d, i_q, cmd, d, q, est, lim, limited_now or refs_limited
