"""Bad calls into the plant FMU through fmpy's own FMI 2.0 or 3.0 classes
(the version the FMU declares): each must come back as an error status
with a message through the FMU's logger, never a crash, and leave the
instance usable.

    bad_calls.py PLANT.fmu BAD_VEHICLE.toml

Prints a JSON object: case -> {"status": 0 ok / 3 error, "message": the
last message logged during it, "value": what it read, if anything}.
"""
import ctypes
import json
import math
import os
import shutil
import sys

from fmpy import extract, fmi2, fmi3, read_model_description
from fmpy.fmi1 import FMICallException

fmu, bad_vehicle = sys.argv[1], sys.argv[2]
md = read_model_description(fmu)
v3 = md.fmiVersion.startswith("3")
vr = {v.name: v.valueReference for v in md.modelVariables}
messages = []


def log2(env, name, status, category, message):
    messages.append(message.decode())


def log3(env, status, category, message):
    messages.append(message.decode())


def instance(unzipdir):
    args = dict(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName="bad")
    if v3:
        s = fmi3.FMU3Slave(**args)
        s.instantiate(logMessage=log3)
        return s
    s = fmi2.FMU2Slave(**args)
    cb = fmi2.fmi2CallbackFunctions()
    cb.logger = fmi2.fmi2CallbackLoggerTYPE(log2)
    cb.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmi2.calloc)
    cb.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmi2.free)
    from fmpy.logging import addLoggerProxy  # formats the variadic message, as fmpy's own logger does
    addLoggerProxy(ctypes.byref(cb))
    s._callbacks_kept = cb
    s.instantiate(callbacks=cb)
    return s


cases = {}


def case(name, f):
    messages.clear()
    status, value = 0, None
    try:
        value = f()
    except FMICallException as e:
        status = e.status
    except Exception as e:  # instantiation refused
        status, value = -1, str(e)
    cases[name] = {"status": status, "message": messages[-1] if messages else "", "value": value}


unzipdir = str(extract(fmu))
s = instance(unzipdir)
real_get, real_set = (s.getFloat64, s.setFloat64) if v3 else (s.getReal, s.setReal)
int_get, int_set = (s.getUInt32, s.setUInt32) if v3 else (s.getInteger, s.setInteger)


def init():
    if v3:
        s.enterInitializationMode(startTime=0.0)
    else:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
    s.exitInitializationMode()


def step(t, h):
    s.doStep(currentCommunicationPoint=t, communicationStepSize=h)


speed, soc, throttle = vr["sensors.vehicle_speed_mps"], vr["plant.initial_soc_frac"], vr["engine.throttle_frac"]
case("doStep before initialization", lambda: step(0.0, 0.001))
case("an output before initialization", lambda: real_get([speed]))
case("initialization", init)
case("set an output", lambda: real_set([speed], [1.0]))
case("an unknown value reference", lambda: real_set([99999], [0.0]))
case("the wrong type", lambda: int_get([speed]))
case("a fixed parameter after initialization", lambda: real_set([soc], [0.5]))
case("a step of 1.5 ms", lambda: step(0.0, 0.0015))
case("a step from another time", lambda: step(5.0, 0.001))
case("a NaN input", lambda: real_set([throttle], [math.nan]))
case("the step after the NaN", lambda: step(0.0, 0.001))
case("fault bits after the NaN", lambda: int_get([vr["sensors.fault_bits"]])[0])
case("an infinite input", lambda: real_set([throttle], [math.inf]))
case("a negative flag", lambda: int_set([vr["hvc.clutch_engage_flag"]], [2**32 - 1] if v3 else [-1]))
case("a finite input again", lambda: real_set([throttle], [0.0]))
case("the step after", lambda: step(0.001, 0.001))
case("fault bits after", lambda: int_get([vr["sensors.fault_bits"]])[0])
case("still stepping", lambda: [step(0.002 + 0.01 * k, 0.01) for k in range(10)] and real_get([speed])[0])
case("terminate", lambda: s.terminate())
case("doStep after terminate", lambda: step(0.102, 0.001))
case("reset", lambda: s.reset())
case("a vehicle file that fails its checks", lambda: (s.setString([vr["plant.vehicle_file"]], [bad_vehicle]), init()))
case("a state of charge of 1.5", lambda: (s.setString([vr["plant.vehicle_file"]], [""]), real_set([soc], [1.5]), s.exitInitializationMode()))
case("a good one after them", lambda: (real_set([soc], [0.6]), s.exitInitializationMode(), step(0.0, 0.005), real_get([vr["sensors.battery_soc_frac"]])[0])[-1])
case("terminate at the end", lambda: s.terminate())
s.freeInstance()

# resources changed after export: the GUID no longer matches; a vehicle that fails its checks
for name, edit in [("a changed vehicle resource", lambda t: t + "\n# edited\n"),
                   ("an embedded vehicle that fails its checks", lambda t: open(bad_vehicle).read())]:
    d = unzipdir + "-edited"
    shutil.copytree(unzipdir, d)
    p = os.path.join(d, "resources", "vehicle.toml")
    text = open(p).read()
    open(p, "w").write(edit(text))
    case(name, lambda: instance(d))
    shutil.rmtree(d)
shutil.rmtree(unzipdir)
print(json.dumps(cases))
