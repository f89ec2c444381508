"""fmpy drives the plant FMU with the commands of a record (record.mf4 of
`launch run --in-process --raster-ms 1`), matched to its inputs by name,
and compares its outputs with the record's Sensors.

    replay_plant.py PLANT.fmu RECORD.mf4 STEP_MS

Prints one JSON line: rows compared, outputs, the outputs that differ
with their largest difference, and the first tick of a difference. At
1 ms the FMU is the same code fed the same commands: every output equal,
bit for bit. At a longer step the commands are sampled every STEP_MS
ticks and held (zero-order hold) where the network's controllers answer
every tick, so the outputs drift from the record.
"""
import json
import sys

import numpy as np
from asammdf import MDF
from fmpy import read_model_description, simulate_fmu

fmu, record, step_ms = sys.argv[1], sys.argv[2], int(sys.argv[3])
md = read_model_description(fmu)
inputs = [v for v in md.modelVariables if v.causality == "input"]
outputs = [v for v in md.modelVariables if v.causality == "output"]

mdf = MDF(record)
def channel(name):
    return np.asarray(mdf.get(name).samples)

ticks = channel("sensors.tick").astype(np.int64)
n = len(ticks)
assert np.array_equal(ticks, np.arange(n)), "the record must hold every tick (--raster-ms 1)"
rows = np.arange(0, n, step_ms)
h = step_ms * 0.001
# the inputs at the communication points, at the times fmpy computes them (start + k * h)
dtype = [("time", np.float64)] + [(v.name, np.float64 if v.type in ("Real", "Float64") else np.int64) for v in inputs]
signals = np.zeros(len(rows), dtype=dtype)
signals["time"] = np.arange(len(rows)) * h
for v in inputs:
    signals[v.name] = channel(v.name)[rows]

stop = (len(rows) - 1) * h
result = simulate_fmu(fmu, start_time=0.0, stop_time=stop, output_interval=h, input=signals,
                      output=[v.name for v in outputs])
assert len(result) == len(rows), f"{len(result)} results for {len(rows)} points"
differ = {}
first = None
for v in outputs:
    want = channel(v.name)[rows]
    got = result[v.name]
    if v.type in ("Real", "Float64"):
        same = want.astype(np.float64).view(np.uint64) == got.astype(np.float64).view(np.uint64)
    else:
        same = want.astype(np.int64) == got.astype(np.int64)
    if not same.all():
        bad = np.nonzero(~same)[0]
        differ[v.name] = float(np.max(np.abs(want.astype(np.float64) - got.astype(np.float64))))
        t = int(rows[bad[0]])
        first = t if first is None else min(first, t)
print(json.dumps({"rows": len(rows), "outputs": len(outputs), "inputs": len(inputs), "differ": differ,
                  "first_tick": first}))
