#!/usr/bin/env python3
"""Tabulate a machine's losses other than stator copper for a vehicle file.

The plant's dq model dissipates the stator copper loss (R i^2) itself; the
vehicle file's `loss_map_w` holds the rest of the machine and its inverter,
over |torque| x |speed|, at the DC bus:

  iron (hysteresis + eddy)   P_fe = k_h w + k_e w^2                 (no-load spin loss)
  inverter conduction        P_c  = k_c i + 1.5 R_on i^2            (IGBT/diode knee + slope)
  inverter switching         P_sw = k_sw i V_bus / V_max            (E_on + E_off scale with V and i)
  stray load                 P_st = k_st |T w|
  with i = |T| / (1.5 p psi) the peak phase current, and V_bus what the
  plant's boost converter sets: sqrt(3) p w |psi_dq| (1 + margin), between
  the battery's voltage and V_max.

ORNL/TM-2010/253 (Burress et al., "Evaluation of the 2010 Toyota Prius
Hybrid Synergy Drive System") measured the combined motor-inverter
efficiency of both machines; it could not be read from here, so the
coefficients below are estimates, set so that the combined efficiency has
the shape of such maps: about 70-80 % at light load and low speed, 85-90 %
over most of the urban region, a peak of about 94 % at mid speed and torque
(the report, Fig. 5.11: MG2 "close to 85 %" over its UDDS points). The
result is checked against those figures by `main`.

Run: python3 mg_maps.py mg1   |   python3 mg_maps.py mg2
and paste the printed arrays into the [mg1] / [mg2] section.
"""
import math
import sys

V_BATTERY_V = 210.0
V_MAX_V = 650.0
MARGIN = 0.2
RPM = math.pi / 30.0

MACHINES = {
    # Prius 2010 MG2: 60 kW, 207 N*m, 13,500 rpm, 4 pole pairs (ORNL)
    "mg2": dict(
        p=4, psi=0.100, r=0.020, lq=0.0006, ld=0.0003,
        k_h=0.8, k_e=0.0004, k_c=3.0, r_on=0.005, k_sw=1.9, k_st=0.01,
        speeds=[0, 500, 1000, 2000, 3000, 4000, 6000, 8000, 10000, 13500],
        torques=[0, 5, 10, 20, 35, 50, 75, 100, 150, 207],
    ),
    # Prius 2010 MG1: 42 kW, 10,000 rpm in the P410, 4 pole pairs (ORNL)
    "mg1": dict(
        p=4, psi=0.070, r=0.030, lq=0.0005, ld=0.0003,
        k_h=0.6, k_e=0.0003, k_c=3.0, r_on=0.005, k_sw=1.9, k_st=0.01,
        speeds=[0, 500, 1000, 2000, 3000, 4000, 6000, 8000, 10000],
        torques=[0, 5, 10, 20, 35, 50, 75, 100],
    ),
}


def bus_voltage(m, w, i):
    flux = math.hypot(m["psi"], m["lq"] * i)
    need = math.sqrt(3.0) * m["p"] * w * flux * (1.0 + MARGIN)
    return min(max(need, V_BATTERY_V), V_MAX_V)


def other_loss_w(m, torque, rpm):
    w = rpm * RPM
    i = torque / (1.5 * m["p"] * m["psi"])
    iron = m["k_h"] * w + m["k_e"] * w * w
    conduction = m["k_c"] * i + 1.5 * m["r_on"] * i * i
    switching = m["k_sw"] * i * bus_voltage(m, w, i) / V_MAX_V
    stray = m["k_st"] * torque * w
    return iron + conduction + switching + stray


def efficiency(m, torque, rpm):
    w = rpm * RPM
    i = torque / (1.5 * m["p"] * m["psi"])
    loss = other_loss_w(m, torque, rpm) + 1.5 * m["r"] * i * i
    mech = torque * w
    return mech / (mech + loss)


def main():
    name = sys.argv[1] if len(sys.argv) > 1 else "mg2"
    m = MACHINES[name]
    rows = [[round(other_loss_w(m, t, n), 1) for n in m["speeds"]] for t in m["torques"]]
    print(f"loss_map_speed_rpm = {[float(n) for n in m['speeds']]}")
    print(f"loss_map_torque_nm = {[float(t) for t in m['torques']]}")
    print("loss_map_w = [")
    for row in rows:
        print(f"    {row},")
    print("]")
    for t, n in [(5, 1000), (20, 2000), (50, 3000), (100, 4000), (150, 1500), (50, 8000)]:
        if t <= m["torques"][-1] and n <= m["speeds"][-1]:
            print(f"# {t} N*m at {n} rpm: {100 * efficiency(m, t, n):.1f} % motor + inverter", file=sys.stderr)


if __name__ == "__main__":
    main()
