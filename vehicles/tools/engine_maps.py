#!/usr/bin/env python3
"""Synthesise an engine's BSFC map and zero-torque fuel flow for a vehicle file.

Neither the report nor public Toyota data give a full BSFC map, so the maps in
vehicles/*.toml are computed from a physical (Willans-type) model whose few
parameters are set from published figures (displacement, peak brake
efficiency, idle fuel flow):

  brake torque T, speed n, displacement V
  friction torque   T_f(n) = FMEP(n) * V / (4 pi),  FMEP = a + b n + c n^2   (Chen-Flynn form)
  pumping torque    T_p(n, T) = PMEP * V / (4 pi) * (1 - T / T_max(n))     (throttling at part load)
  indicated eff.    eta_i(n, T) = eta_i0 * heat(n) * rich(T / T_max(n))
  brake eff.        eta_b = eta_i * T / (T + T_f + T_p)
  BSFC [g/kWh]      = 3.6e6 / (eta_b * LHV [J/g])
  fuel at T = 0     = (T_f + T_p) * omega / (eta_i * LHV)
  motoring torque   = -(T_f + T_p) at zero load (throttle closed or fuel cut)

Run: python3 engine_maps.py prius   |   python3 engine_maps.py seed
and paste the printed arrays into the vehicle file.
"""
import math
import sys

LHV_J_PER_G = 43_000.0  # J/g, EPA tier 2 certification gasoline (about 43 MJ/kg)

ENGINES = {
    # Toyota 2ZR-FXE, 1.8 L Atkinson: 73 kW at 5200 rpm, 142 Nm at 4000 rpm,
    # peak brake thermal efficiency about 38 % (Toyota; ORNL/TM-2010/253).
    "prius": dict(
        disp_l=1.798, eta_i0=0.445, fmep=(0.75, 0.04, 0.025), pmep_bar=0.25,
        speeds=[800, 1000, 1500, 2000, 2500, 3000, 3500, 4000, 4500, 5000, 5200],
        torques=[5, 10, 20, 30, 40, 50, 60, 70, 80, 90, 100, 110, 120, 130, 142],
        full_load=([0, 1000, 1500, 2000, 2500, 3000, 3500, 4000, 4500, 5000, 5200],
                   [90, 105, 115, 122, 128, 133, 138, 142, 141, 138, 134]),
    ),
    # The report's dSPACE ASM gasoline engine: 2.9 L, 6 cylinders, EGR, no
    # turbocharging (section 4.3.2). Torque curve and efficiency assumed for a
    # naturally aspirated 2.9 L V6 (peak brake efficiency about 34 %).
    "seed": dict(
        disp_l=2.9, eta_i0=0.390, fmep=(0.90, 0.05, 0.030), pmep_bar=0.55,
        speeds=[800, 1000, 1500, 2000, 2500, 3000, 3500, 4000, 4500, 5000, 5500, 6000, 6500],
        torques=[5, 10, 20, 40, 60, 80, 100, 125, 150, 175, 200, 225, 250, 270],
        full_load=([0, 1000, 1500, 2000, 2500, 3000, 3500, 4000, 4500, 5000, 5500, 6000, 6500],
                   [170, 205, 225, 240, 252, 260, 266, 270, 268, 262, 252, 238, 215]),
    ),
}


def interp(xs, ys, x):
    if x <= xs[0]:
        return ys[0]
    for i in range(1, len(xs)):
        if x <= xs[i]:
            w = (x - xs[i - 1]) / (xs[i] - xs[i - 1])
            return ys[i - 1] + w * (ys[i] - ys[i - 1])
    return ys[-1]


def model(e, rpm, torque):
    v = e["disp_l"] / 1000.0
    k = rpm / 1000.0
    a, b, c = e["fmep"]
    t_f = (a + b * k + c * k * k) * 1e5 * v / (4 * math.pi)
    t_max = interp(*e["full_load"], rpm)
    load = min(max(torque / t_max, 0.0), 1.2)
    t_p = e["pmep_bar"] * 1e5 * v / (4 * math.pi) * max(0.0, 1.0 - load)
    heat = 1.0 - 0.10 * math.exp(-(rpm - 1000.0) / 900.0)  # heat loss at low speed
    rich = 1.0 - 0.12 * max(0.0, load - 0.90) / 0.10  # enrichment near full load
    eta_i = e["eta_i0"] * heat * rich
    return t_f, t_p, eta_i


def bsfc(e, rpm, torque):
    t_f, t_p, eta_i = model(e, rpm, torque)
    eta_b = eta_i * torque / (torque + t_f + t_p)
    return 3.6e6 / (eta_b * LHV_J_PER_G)


def zero_torque_fuel_gps(e, rpm):
    t_f, t_p, eta_i = model(e, rpm, 0.0)
    omega = rpm * math.pi / 30.0
    return (t_f + t_p) * omega / (eta_i * LHV_J_PER_G)


def main():
    name = sys.argv[1] if len(sys.argv) > 1 else "prius"
    e = ENGINES[name]
    print("bsfc_speed_rpm = [" + ", ".join(f"{s:.1f}" for s in e["speeds"]) + "]")
    print("bsfc_torque_nm = [" + ", ".join(f"{t:.1f}" for t in e["torques"]) + "]")
    print("bsfc_g_per_kwh = [")
    for t in e["torques"]:
        print("    [" + ", ".join(f"{min(bsfc(e, s, t), 4999.0):.1f}" for s in e["speeds"]) + "],")
    print("]")
    print("zero_torque_fuel_rate_gps = [" + ", ".join(f"{zero_torque_fuel_gps(e, s):.4f}" for s in e["speeds"]) + "]")
    fl_speeds = e["full_load"][0]
    motoring = [-sum(model(e, s, 0.0)[:2]) for s in fl_speeds]
    print("motoring_torque_nm = [" + ", ".join(f"{m:.1f}" for m in motoring) + "]")
    best = min((bsfc(e, s, t), s, t) for s in e["speeds"] for t in e["torques"] if t <= interp(*e["full_load"], s))
    print(f"# minimum BSFC {best[0]:.1f} g/kWh at {best[1]} rpm, {best[2]} Nm "
          f"(brake efficiency {3.6e6 / (best[0] * LHV_J_PER_G):.3f})")


if __name__ == "__main__":
    main()
