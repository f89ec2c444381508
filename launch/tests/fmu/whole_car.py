"""fmpy runs the whole-car FMU over its default cycle to STOP_S, at a
communication step of STEP_S, and prints the fuel it used, the distance
and the final SOC as JSON (repr of each float: every digit).

    whole_car.py CAR.fmu STOP_S STEP_S
"""
import json
import sys

from fmpy import simulate_fmu

fmu, stop, step = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
names = ["car.fuel_used_g", "sensors.distance_m", "sensors.battery_soc_frac", "sensors.tick"]
result = simulate_fmu(fmu, start_time=0.0, stop_time=stop, output_interval=step, output=names)
last = result[-1]
print(json.dumps({"time": repr(float(last["time"])), "fuel_g": repr(float(last["car.fuel_used_g"])),
                  "distance_m": repr(float(last["sensors.distance_m"])),
                  "soc": repr(float(last["sensors.battery_soc_frac"])), "tick": int(last["sensors.tick"])}))
