

class BusFrames(ctypes.Structure):
    """bus::BusFrames: Sensors(k) and every controller's frame of k-1."""

    _fields_ = [
        ("sensors", Sensors),
        ("driver", DriverCmd),
        ("hvc", HvcCmd),
        ("engine", EngineCmd),
        ("mg1", Mg1Cmd),
        ("mg2", Mg2Cmd),
    ]

    @staticmethod
    def type_name():
        return "bus::BusFrames"


class Announce(ctypes.Structure):
    """bus::Announce.v2: who a unit is, before tick 0."""

    _fields_ = [
        ("interface_hash", ctypes.c_uint64),
        ("frame_hashes", ctypes.c_uint64 * 6),
        ("pid", ctypes.c_uint32),
        ("unit", ctypes.c_uint32),
        ("binary_len", ctypes.c_uint32),
        ("build_len", ctypes.c_uint32),
        ("state", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("binary", ctypes.c_uint8 * 256),
        ("build", ctypes.c_uint8 * 64),
    ]

    @staticmethod
    def type_name():
        return "bus::Announce.v2"


class Roster(ctypes.Structure):
    """bus::Roster.v1: in real time, which process speaks for each unit."""

    _fields_ = [
        ("since_tick", ctypes.c_uint64 * 6),
        ("pid", ctypes.c_uint32 * 6),
        ("prev_pid", ctypes.c_uint32 * 6),
    ]

    @staticmethod
    def type_name():
        return "bus::Roster.v1"


#: the controllers, in frame order, and the frame each sends
UNITS = ["driver", "hvc_ecu", "engine_ecu", "mg1_ecu", "mg2_ecu"]
FRAME_OF = {"driver": DriverCmd, "hvc_ecu": HvcCmd, "engine_ecu": EngineCmd, "mg1_ecu": Mg1Cmd, "mg2_ecu": Mg2Cmd}
EXIT_RUNTIME, EXIT_INPUT, EXIT_TERMINATED = 1, 2, 143
_TICK_EVENT, _END_EVENT = 1, 2
_LEAVE_AFTER_TICKS = 250


class Inputs:
    """What a unit reads for tick k: `sensors` (Sensors(k)) and the
    controllers' frames of tick k-1: `driver`, `hvc`, `engine`, `mg1`, `mg2`."""

    __slots__ = ("sensors", "driver", "hvc", "engine", "mg1", "mg2")

    def __init__(self, bus):
        self.sensors, self.driver, self.hvc = bus.sensors, bus.driver, bus.hvc
        self.engine, self.mg1, self.mg2 = bus.engine, bus.mg1, bus.mg2


class Unit:
    """A controller written in Python, as a unit of the network.

    Subclass it in your script, set `UNIT` (one of UNITS) and write `step`::

        from hev_contract import Unit, DriverCmd

        class MyDriver(Unit):
            UNIT = "driver"

            def __init__(self, params):
                super().__init__(params)
                self.kp = self.params.get("kp", 0.5)

            def step(self, inputs):
                return DriverCmd(accel_pedal_frac=...)

    `params` are the network file's [units.UNIT.params]. `step` runs once per
    tick k with `Inputs` and returns the unit's frame of tick k (the runner
    sets its tick). An exception ends the unit (the run names it).
    """

    UNIT = None
    #: what the unit announces as its build (default: the script's name)
    BUILD = None

    def __init__(self, params):
        self.params = dict(params)

    def step(self, inputs):
        raise NotImplementedError("a Unit's step(inputs) returns its frame of the tick")


def _say(unit, what):
    sys.stderr.write(f"{unit}: {what}\n")
    sys.stderr.flush()


class _Exit(Exception):
    def __init__(self, code, why):
        super().__init__(why)
        self.code = code


def _put(dst, text):
    data = text.encode()[: len(dst)]
    for i, b in enumerate(data):
        dst[i] = b
    return len(data)


def _load_unit(unit, script, params):
    import importlib.util
    import traceback

    name = os.path.splitext(os.path.basename(script))[0]
    # the script's own modules are beside it
    sys.path.insert(0, os.path.dirname(os.path.abspath(script)))
    try:
        spec = importlib.util.spec_from_file_location(name, script)
        if spec is None:
            raise ImportError(f"not a Python file: {script}")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    except BaseException as e:
        last = traceback.format_exception_only(type(e), e)[-1].strip()
        raise _Exit(EXIT_INPUT, f"{script} fails to import: {last}")
    found = [
        c for c in vars(module).values()
        if isinstance(c, type) and issubclass(c, Unit) and c is not Unit and c.__module__ == name
    ]
    mine = [c for c in found if c.UNIT == unit]
    if not mine:
        others = ", ".join(f"{c.__name__} (UNIT = {c.UNIT!r})" for c in found) or "none"
        raise _Exit(EXIT_INPUT, f"{script} has no Unit subclass with UNIT = {unit!r} (it has {others})")
    try:
        return mine[0](params)
    except BaseException as e:
        last = traceback.format_exception_only(type(e), e)[-1].strip()
        raise _Exit(EXIT_INPUT, f"{script}: {mine[0].__name__}(params) failed: {last}")


def _run(unit, script, run_path):
    import signal
    import time
    import tomllib
    import traceback

    import iceoryx2 as iox2

    try:
        with open(run_path, "rb") as f:
            run = tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise _Exit(EXIT_INPUT, f"{run_path}: {e}")
    if unit not in UNITS:
        raise _Exit(EXIT_INPUT, f"`{unit}` is not a controller (one of {', '.join(UNITS)})")
    me = run.get("units", {}).get(unit, {})
    launcher = run.get("launcher_pid")
    if launcher:
        # end with the launcher (PR_SET_PDEATHSIG)
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM, 0, 0, 0)
        if os.getppid() != launcher:
            raise _Exit(EXIT_TERMINATED, f"the launcher (pid {launcher}) is gone; not starting")
    ctl = _load_unit(unit, script, me.get("params", {}))
    frame_type = FRAME_OF[unit]
    index = UNITS.index(unit) + 1
    realtime = bool(run.get("realtime", False))
    restarted = os.environ.get("HEV_UNIT_RESTART") == "1"
    stall_s = float(run.get("stall_timeout_s", 10.0))
    stall_s += max(1.0, stall_s / 2)
    xcp_wait_s = float(run.get("xcp", {}).get("wait_s", 0.0) or 0.0)
    first_wait_s = float(run.get("announce_timeout_s", 10.0)) + stall_s + xcp_wait_s

    cfg = iox2.config.default()
    cfg.global_cfg.prefix = iox2.FileName.new(run["iceoryx_prefix"])
    root = str(run["iceoryx_root"])
    cfg.global_cfg.root_path = iox2.Path.new(root if root.endswith("/") else root + "/")
    cfg.global_cfg.node.cleanup_dead_nodes_on_creation = False
    cfg.global_cfg.node.cleanup_dead_nodes_on_destruction = False
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new(unit))
        .config(cfg)
        .signal_handling_mode(iox2.SignalHandlingMode.HandleTerminationRequests)
        .create(iox2.ServiceType.Ipc)
    )

    def topic(name, payload, history, buffer):
        return (
            node.service_builder(iox2.ServiceName.new(name))
            .publish_subscribe(payload)
            .max_publishers(8)
            .max_subscribers(8)
            .max_nodes(16)
            .history_size(history)
            .subscriber_max_buffer_size(buffer)
            .enable_safe_overflow(True)
            .open_or_create()
        )

    def event(name):
        return (
            node.service_builder(iox2.ServiceName.new(name))
            .event()
            .max_notifiers(8)
            .max_listeners(8)
            .max_nodes(16)
            .event_id_max_value(4)
            .open_or_create()
        )

    me_announce = Announce(interface_hash=INTERFACE_HASH, pid=os.getpid(), unit=index, state=0)
    for i, h in enumerate(FRAME_HASHES):
        me_announce.frame_hashes[i] = h
    me_announce.binary_len = _put(me_announce.binary, f"python:{os.path.abspath(script)}")
    me_announce.build_len = _put(me_announce.build, ctl.BUILD or f"python {os.path.basename(script)}")
    announce = topic("announce", Announce, 0, 8).publisher_builder().create()
    announce.send_copy(me_announce)
    bus = topic("bus", BusFrames, 0, 8).subscriber_builder().create()
    out = topic(frame_type.NAME, frame_type, 0, 8).publisher_builder().create()
    tick = event("tick").listener_builder().create()
    done = event("done").notifier_builder().create()
    out.update_connections()
    me_announce.state = 1
    announce.send_copy(me_announce)
    roster_sub = topic("roster", Roster, 1, 2).subscriber_builder().create() if realtime else None
    _say(unit, f"{unit} is {os.path.abspath(script)} ({type(ctl).__name__}, Python {sys.version.split()[0]})")

    def terminating():
        try:
            node.wait(iox2.Duration.from_millis(0))
            return False
        except Exception:
            return True

    def latest():
        last, n = None, 0
        while True:
            s = bus.receive()
            if s is None:
                return last, n
            last, n = BusFrames.from_buffer_copy(s.payload().contents), n + 1

    def ended(activations):
        for a in activations or []:
            v = a.id.as_value
            if (v() if callable(v) else v) == _END_EVENT:
                return True
        return False

    roster = Roster()
    spoke = False
    k = 0
    last_announce = time.monotonic()
    slice_ = iox2.Duration.from_millis(50)
    while True:
        limit = first_wait_s if k == 0 else stall_s
        t0 = time.monotonic()
        frame, n = latest()
        end = False
        while frame is None:
            if k == 0 and time.monotonic() - last_announce >= 0.1:
                announce.send_copy(me_announce)
                last_announce = time.monotonic()
            end = ended(tick.timed_wait(slice_))
            frame, n = latest()
            if frame is None and end:
                return 0
            if terminating():
                raise _Exit(EXIT_TERMINATED, "stopped (termination request)")
            if frame is None and time.monotonic() - t0 > limit:
                raise _Exit(EXIT_RUNTIME, f"stalled: no bus frame of tick {k} for {limit:.1f} s")
        s = frame.sensors.tick
        if realtime:
            if s < k:
                raise _Exit(EXIT_RUNTIME, f"expected the bus frame of tick {k} or later, got Sensors({s})")
        elif n != 1 or s != k:
            raise _Exit(EXIT_RUNTIME, f"expected the bus frame of tick {k}, got {n} frame(s), the last with Sensors({s})")
        k = s
        try:
            mine = ctl.step(Inputs(frame))
            if not isinstance(mine, frame_type):
                raise TypeError(f"step returned {type(mine).__name__}, not {frame_type.__name__}")
        except Exception:
            lines = traceback.format_exc().strip().splitlines()
            for line in lines[-6:]:
                _say(unit, line)
            raise _Exit(EXIT_RUNTIME, f"{os.path.basename(script)} raised at tick {k}: {lines[-1]}")
        mine.tick = k
        if roster_sub is not None:
            while True:
                r = roster_sub.receive()
                if r is None:
                    break
                roster = Roster.from_buffer_copy(r.payload().contents)
            i = index
            named = roster.pid[i] if k >= roster.since_tick[i] else roster.prev_pid[i]
            if named == os.getpid() or (named == 0 and not restarted):
                voice = "speak"
            elif spoke and k >= roster.since_tick[i] + _LEAVE_AFTER_TICKS:
                _say(unit, f"replaced by pid {roster.pid[i]} from tick {roster.since_tick[i]}; leaving")
                return 0
            else:
                voice = "silent"
        else:
            voice = "speak"
        if voice == "speak":
            spoke = True
            out.send_copy(mine)
            done.notify_with_custom_event_id(iox2.EventId.new(_TICK_EVENT))
        k += 1
        if k % 1024 == 0 and terminating():
            raise _Exit(EXIT_TERMINATED, "stopped (termination request)")


def main(argv=None):
    """`python hev_contract.py --unit UNIT --script SCRIPT --run RUN.toml`:
    runs the script's Unit as UNIT of a network (as `launch run` starts it
    for `[units.UNIT] python = ...`); exit 0, 1 failed, 2 bad input, 143
    stopped."""
    import argparse

    p = argparse.ArgumentParser(prog="hev_contract.py", description=main.__doc__)
    p.add_argument("--unit", required=True)
    p.add_argument("--script", required=True)
    p.add_argument("--run", required=True)
    a = p.parse_args(argv)
    try:
        return _run(a.unit, a.script, a.run)
    except _Exit as e:
        level = "error: " if e.code != EXIT_TERMINATED else ""
        _say(a.unit, f"{level}{e}")
        return e.code

