"""fmpy runs the whole-car FMU to STOP_S at a communication step of
STEP_S, with START (a JSON object of start values, e.g.
{"plant.cold_start_flag": true}), and prints the fuel it used, the
distance, the final SOC and speed as JSON (repr of each float: every
digit). With {"driver.cycle": "input"} the driver follows
car.target_speed_mps: a ramp from 0 to 10 m/s over 10 s, then 10 m/s.

    whole_car.py CAR.fmu STOP_S STEP_S [START]
"""
import json
import sys

import numpy as np
from fmpy import simulate_fmu

fmu, stop, step = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
start = json.loads(sys.argv[4]) if len(sys.argv) > 4 else {}
signals = None
if start.get("driver.cycle") == "input":
    signals = np.array([(0.0, 0.0, 1.0), (10.0, 10.0, 0.0), (stop, 10.0, 0.0)],
                       dtype=[("time", np.float64), ("car.target_speed_mps", np.float64),
                              ("car.target_accel_mps2", np.float64)])
names = ["car.fuel_used_g", "sensors.distance_m", "sensors.battery_soc_frac", "sensors.vehicle_speed_mps",
         "sensors.tick", "sensors.engine_coolant_temperature_degc"]
result = simulate_fmu(fmu, start_time=0.0, stop_time=stop, output_interval=step, output=names,
                      start_values=start, input=signals)
last = result[-1]
print(json.dumps({"time": repr(float(last["time"])), "fuel_g": repr(float(last["car.fuel_used_g"])),
                  "distance_m": repr(float(last["sensors.distance_m"])),
                  "soc": repr(float(last["sensors.battery_soc_frac"])),
                  "speed_mps": float(last["sensors.vehicle_speed_mps"]),
                  "coolant_start_degc": float(result[0]["sensors.engine_coolant_temperature_degc"]),
                  "tick": int(last["sensors.tick"])}))
