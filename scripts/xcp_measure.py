#!/usr/bin/env python3
"""Measure and calibrate a running network over XCP, with pyxcp.

Start a network with XCP on, write its A2L, then run this script:

    ./target/release/launch run networks/udds.toml --xcp 5555 --xcp-wait &
    ./target/release/launch a2l networks/udds.toml --out udds.a2l
    .venv/bin/python scripts/xcp_measure.py --a2l udds.a2l \
        --signals sensors.vehicle_speed_mps,sensors.battery_soc_frac,hvc.hvc_state_enum \
        --set mg1_ecu.speed_bandwidth_radps=80 --set-at-s 30 --out samples.csv

A run whose XCP is locked (`launch run --xcp-secret FILE`, needed beyond
127.0.0.1) wants --secret FILE here: the same file, whose bytes key
pyxcp's seed-and-key hook (General.seed_n_key_function: the key to a seed
is its HMAC-SHA256 under the secret); the script unlocks calibration and
DAQ right after CONNECT (pyxcp's cond_unlock).

It connects (TCP by default, --udp for UDP), prints the slave's GET_ID,
reads each --read measurement or characteristic once by upload, sets up a
DAQ list of the --signals on the --event channel (tick_1ms, raster_10ms or
raster_100ms) with timestamps (the tick), starts it, optionally writes a
characteristic (--set NAME=VALUE, at once or once the run passes
--set-at-s seconds of simulated time), reads the --watch measurements by
upload now and then (one upload per frame, so their values are of one
tick; --watch-out writes them), and writes every DAQ sample it gets to
--out (CSV: tick, then the signals) until --seconds of simulated time have
passed or the run ends. In lockstep over TCP no sample is lost: the run
waits for this script.

Exit status: 0 done, 1 the slave refused something (the XCP error is
printed), 2 bad arguments or A2L.
"""

import argparse
import csv
import hashlib
import hmac
import logging
import re
import struct
import sys
import threading
import time

from pyxcp import Master
from pyxcp.config import create_application_from_config, set_application
from pyxcp.transport.base import FrameCategory
from pyxcp.types import XcpResponseError, XcpTimeoutError

# A2L datatypes: struct format and size
TYPES = {"FLOAT64_IEEE": ("<d", 8), "A_UINT64": ("<Q", 8), "ULONG": ("<I", 4)}
EVENTS = {"tick_1ms": 0, "raster_10ms": 1, "raster_100ms": 2}


def read_a2l(path):
    """{name: (kind, datatype, address)} of every MEASUREMENT and CHARACTERISTIC, and the XCP port."""
    text = open(path, encoding="utf-8").read()
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    objects = {}
    for kind, body in re.findall(r"/begin (MEASUREMENT|CHARACTERISTIC)\s+(.*?)/end \1", text, flags=re.S):
        name = body.split()[0]
        rest = re.sub(r'"(?:\\.|[^"\\])*"', '""', body)  # the long identifier may hold anything
        tokens = rest.split()
        if kind == "MEASUREMENT":
            datatype = tokens[2]
            addr = re.search(r"ECU_ADDRESS\s+(\S+)", rest)
            address = int(addr.group(1), 0) if addr else None
        else:
            datatype = "FLOAT64_IEEE"
            address = int(tokens[3], 0)
        objects[name] = (kind, datatype, address)
    port = re.search(r"/begin XCP_ON_TCP_IP\s+\S+\s+(\d+)\s+ADDRESS\s+\"([^\"]+)\"", text)
    return objects, (port.group(2), int(port.group(1))) if port else None


class Samples:
    """A pyxcp frame policy that decodes the one DAQ list's packets."""

    def __init__(self, odts, first_pid):
        self.odts = odts  # per ODT: [(name, fmt, size)]
        self.first_pid = first_pid
        self.rows = []
        self.current = None
        self.lock = threading.Lock()
        self.last_tick = -1

    def feed(self, category, counter, timestamp, payload):
        if category != FrameCategory.DAQ:
            return
        pid = payload[0]
        odt = pid - self.first_pid
        if odt < 0 or odt >= len(self.odts):
            return
        at = 1
        if odt == 0:
            tick = struct.unpack_from("<I", payload, 1)[0]
            at = 5
            self.current = [tick]
        if self.current is None:
            return
        for _, fmt, size in self.odts[odt]:
            self.current.append(struct.unpack_from(fmt, payload, at)[0])
            at += size
        if odt == len(self.odts) - 1:
            with self.lock:
                self.rows.append(self.current)
                self.last_tick = self.current[0]
            self.current = None

    def finalize(self):
        pass


def read_secret(path):
    """The secret's bytes, as the slave reads them: a trailing newline not counted."""
    data = open(path, "rb").read()
    if data.endswith(b"\n"):
        data = data[:-1]
        if data.endswith(b"\r"):
            data = data[:-1]
    return data


def seed_and_key(secret):
    """pyxcp's seed-and-key hook: (resource, seed) -> key, HMAC-SHA256 of the seed."""

    def key(resource, seed):
        return hmac.new(secret, bytes(seed), hashlib.sha256).digest()

    return key


def pack_odts(signals, objects, max_dto):
    """The signals in ODTs of at most max_dto bytes (the first with its 4-byte timestamp)."""
    odts, cur, used = [], [], 5
    for s in signals:
        _, datatype, address = objects[s]
        fmt, size = TYPES[datatype]
        if used + size > max_dto:
            odts.append(cur)
            cur, used = [], 1
        cur.append((s, fmt, size, address))
        used += size
    odts.append(cur)
    return odts


def watch_blocks(names, objects):
    """The watched measurements grouped by frame: (start, length, [(name, fmt, offset)])."""
    frames = {}
    for n in names:
        frames.setdefault(n.split(".")[0], []).append(n)
    blocks = []
    for members in frames.values():
        start = min(objects[n][2] for n in members)
        end = max(objects[n][2] + TYPES[objects[n][1]][1] for n in members)
        if end - start > 254:
            raise ValueError(f"--watch {','.join(members)}: more than one upload apart")
        blocks.append((start, end - start, [(n, TYPES[objects[n][1]][0], objects[n][2] - start) for n in members]))
    return blocks


def read_watch(x, blocks):
    values = {}
    for start, length, members in blocks:
        data = x.shortUpload(length, start, 0)
        for n, fmt, off in members:
            values[n] = struct.unpack_from(fmt, data, off)[0]
    return values


def connect(app, policy, timeout_s):
    """A connected master, trying until the slave is up (a run that is starting); None if it never is."""
    deadline = time.time() + timeout_s
    while True:
        x = Master("eth", config=app, policy=policy)
        try:
            x.transport.connect()
            x.connect()
            return x
        except (OSError, XcpTimeoutError):
            try:
                x.close()
            except Exception:  # noqa: BLE001
                pass
            if time.time() > deadline:
                return None
            time.sleep(0.2)


def setup_daq(x, odts, event):
    x.freeDaq()
    x.allocDaq(1)
    x.allocOdt(0, len(odts))
    for i, odt in enumerate(odts):
        x.allocOdtEntry(0, i, len(odt))
    for i, odt in enumerate(odts):
        x.setDaqPtr(0, i, 0)
        for _, _, size, address in odt:
            x.writeDaq(0xFF, size, 0, address)
    x.setDaqListMode(0x10, 0, event, 1, 0)  # timestamps on
    first_pid = x.startStopDaqList(2, 0).firstPid
    x.startStopSynch(1)
    return first_pid


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--a2l", required=True, help="the network's A2L (launch a2l NETWORK)")
    ap.add_argument("--host", help="the slave's address [default: the A2L's]")
    ap.add_argument("--port", type=int, help="the slave's port [default: the A2L's]")
    ap.add_argument("--udp", action="store_true", help="XCP on UDP instead of TCP")
    ap.add_argument("--read", default="", help="measurements or characteristics to read once, comma-separated")
    ap.add_argument("--signals", default="", help="measurements to sample by DAQ, comma-separated")
    ap.add_argument("--event", default="tick_1ms", choices=sorted(EVENTS), help="the DAQ's event channel")
    ap.add_argument("--seconds", type=float, default=None, help="stop after this much simulated time")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="write a characteristic")
    ap.add_argument("--set-at-s", type=float, default=0.0, help="write it once the run passes this time (s)")
    ap.add_argument("--out", help="write the samples here (CSV)")
    ap.add_argument("--watch", default="", help="measurements to read by upload now and then, comma-separated")
    ap.add_argument("--watch-every-s", type=float, default=0.2, help="how often (wall-clock seconds)")
    ap.add_argument("--watch-out", help="write the watched values here (CSV)")
    ap.add_argument("--secret", help="the run's --xcp-secret file: unlock calibration and DAQ by seed and key")
    ap.add_argument("--connect-timeout-s", type=float, default=30.0, help="how long to try to reach the slave")
    a = ap.parse_args()
    try:
        objects, where = read_a2l(a.a2l)
    except OSError as e:
        print(f"xcp_measure: {a.a2l}: {e}", file=sys.stderr)
        return 2
    host = a.host or (where[0] if where else "127.0.0.1")
    port = a.port or (where[1] if where else 5555)
    signals = [s for s in a.signals.split(",") if s]
    sets = []
    for item in a.set:
        name, _, value = item.partition("=")
        sets.append((name, float(value)))
    watched = [s for s in a.watch.split(",") if s]
    for name in signals + watched + [s for s in a.read.split(",") if s] + [n for n, _ in sets]:
        if name not in objects:
            print(f"xcp_measure: `{name}` is not in {a.a2l}", file=sys.stderr)
            return 2
    proto = "UDP" if a.udp else "TCP"
    general = {"disable_error_handling": True}
    if a.secret:
        try:
            general["seed_n_key_function"] = seed_and_key(read_secret(a.secret))
        except OSError as e:
            print(f"xcp_measure: --secret {a.secret}: {e}", file=sys.stderr)
            return 2
    cfg = {
        "General": general,
        "Transport": {"Eth": {"host": host, "port": port, "protocol": proto, "tcp_nodelay": True}},
    }
    app = create_application_from_config(cfg, log_level=logging.WARNING)
    set_application(app)
    odts = pack_odts(signals, objects, 1400) if signals else []
    try:
        blocks = watch_blocks(watched, objects)
    except ValueError as e:
        print(f"xcp_measure: {e}", file=sys.stderr)
        return 2
    watch_rows, refused = [], False
    t_wall = time.time()
    samples = Samples([[(n, f, s) for n, f, s, _ in o] for o in odts], 0)
    x = connect(app, samples, a.connect_timeout_s)
    if x is None:
        print(f"xcp_measure: no XCP slave answered at {host}:{port} ({proto}) within {a.connect_timeout_s} s", file=sys.stderr)
        return 1
    try:
        print(f"connected to {host}:{port} ({proto}): GET_ID {x.identifier(1)!r}")
        locked = [r for r, on in x.getCurrentProtectionStatus().items() if on]
        if locked and a.secret:
            try:
                x.cond_unlock("calpag,daq")
            except XcpResponseError as e:
                print(f"xcp_measure: the slave refused the key from {a.secret} ({e}): is it the run's --xcp-secret?", file=sys.stderr)
                return 1
            print(f"unlocked {', '.join(locked)} by seed and key")
        elif locked:
            print(f"locked: {', '.join(locked)} (give --secret, the run's --xcp-secret file, to unlock)")
        for name in [s for s in a.read.split(",") if s]:
            _, datatype, address = objects[name]
            fmt, size = TYPES[datatype]
            print(f"{name} = {struct.unpack(fmt, x.shortUpload(size, address, 0))[0]}")
        try:
            if odts:
                samples.first_pid = setup_daq(x, odts, EVENTS[a.event])
            pending = list(sets)
            last_seen = (-1, time.time())
            next_watch = time.time()
            while True:
                time.sleep(0.01)
                tick = samples.last_tick
                if blocks and time.time() >= next_watch:
                    try:
                        v = read_watch(x, blocks)
                    except (XcpTimeoutError, OSError):
                        break  # the run has ended
                    watch_rows.append([v[n] for n in watched])
                    next_watch = time.time() + a.watch_every_s
                if pending and (not odts or tick >= a.set_at_s * 1000):
                    for name, value in pending:
                        try:
                            x.shortDownload(objects[name][2], 0, struct.pack("<d", value))
                            print(f"set {name} = {value} (around tick {tick})")
                        except XcpResponseError as e:
                            print(f"refused {name} = {value}: {e}")
                            refused = True
                    pending = []
                if not odts and not pending:
                    break
                if a.seconds is not None and tick >= a.seconds * 1000:
                    break
                if tick != last_seen[0]:
                    last_seen = (tick, time.time())
                elif time.time() - last_seen[1] > (30.0 if tick < 0 else 2.0):
                    break  # the run has ended (or never started)
            if odts:
                try:
                    x.startStopSynch(0)
                    x.disconnect()
                except (XcpTimeoutError, XcpResponseError, OSError):
                    pass  # the run, and its slave, may be gone already
        except XcpResponseError as e:
            print(f"xcp_measure: the slave refused: {e}", file=sys.stderr)
            return 1
    finally:
        try:
            x.close()
        except Exception:  # noqa: BLE001 - the run, and its slave, may be gone already
            pass
    with samples.lock:
        rows = list(samples.rows)
    if a.out:
        with open(a.out, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["tick"] + signals)
            w.writerows(rows)
    if a.watch_out:
        with open(a.watch_out, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(watched)
            w.writerows(watch_rows)
    span = f", ticks {rows[0][0]} to {rows[-1][0]}" if rows else ""
    print(f"{len(rows)} samples of {len(signals)} signals{span} in {time.time() - t_wall:.1f} s")
    return 1 if refused else 0


if __name__ == "__main__":
    sys.exit(main())
