"""A live CAN client of `launch run --can-server`, over python-can's socketcand interface.

usage: live_client.py PORT DBC OUT.asc [--override NAME:SIGNAL=VALUE --at-tick K] [--refused ID]

Receives every frame until the server closes, writing them to OUT.asc (python-can's
ASCWriter) for check_logs.py; checks they come a tick at a time, every message of
the DBC in identifier order, the ticks contiguous; at tick K (of what it received)
sends the DBC's message NAME with SIGNAL=VALUE (the others 0); --refused sends a
frame of ID (hex) right after the handshake. Prints a JSON line: the first and last
tick, the frames, the per-message rate over the run's wall time (real time:
1000 a second).
"""
import argparse
import json
import logging
import sys
import time
import warnings

warnings.simplefilter("ignore")
import can  # noqa: E402
import cantools  # noqa: E402

# python-can says "Got incomplete message" whenever a read ends inside one
logging.getLogger("can").setLevel(logging.ERROR)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("port", type=int)
    ap.add_argument("dbc")
    ap.add_argument("out")
    ap.add_argument("--override")
    ap.add_argument("--at-tick", type=int, default=5000)
    ap.add_argument("--refused")
    a = ap.parse_args()
    db = cantools.database.load_file(a.dbc)
    ids = sorted(m.frame_id for m in db.messages)
    bus = can.Bus(interface="socketcand", host="127.0.0.1", port=a.port, channel="can0")
    if a.refused:
        bus.send(can.Message(arbitration_id=int(a.refused, 16), data=bytes(8), is_extended_id=False))
    writer = can.ASCWriter(a.out) if a.out != "-" else None
    expect = 0
    first_tick = last_tick = None
    frames = 0
    t_first = t_last = None
    sent = False
    try:
        while True:
            try:
                msg = bus.recv(timeout=5.0)
            except (can.CanError, OSError, ValueError):
                break
            if msg is None:
                break
            now = time.monotonic()
            t_first = t_first or now
            t_last = now
            if msg.arbitration_id != ids[expect % len(ids)]:
                raise SystemExit(
                    f"frame {frames}: 0x{msg.arbitration_id:x} after tick {last_tick}, expected 0x{ids[expect % len(ids)]:x}"
                )
            tick = int(msg.timestamp * 1000 + 1e-6)
            if expect % len(ids) == 0:
                if last_tick is not None and tick != last_tick + 1:
                    raise SystemExit(f"tick {tick} after tick {last_tick}: {tick - last_tick - 1} ticks missing")
                first_tick = tick if first_tick is None else first_tick
                last_tick = tick
            elif tick != last_tick:
                raise SystemExit(f"frame {frames}: of tick {tick} inside tick {last_tick}")
            expect += 1
            frames += 1
            if writer:
                writer.on_message_received(msg)
            if a.override and not sent and last_tick is not None and last_tick >= a.at_tick:
                name, rest = a.override.split(":")
                sig, value = rest.split("=")
                m = db.get_message_by_name(name)
                values = {s.name: 0 for s in m.signals}
                values[sig] = float(value)
                bus.send(can.Message(arbitration_id=m.frame_id, data=m.encode(values), is_extended_id=False))
                sent = True
    finally:
        if writer:
            writer.stop()
        try:
            bus.shutdown()
        except Exception:
            pass
    if frames % len(ids) != 0:
        raise SystemExit(f"{frames} frames: the last tick is not whole")
    wall = (t_last - t_first) if t_first else 0.0
    print(json.dumps({
        "first_tick": first_tick,
        "last_tick": last_tick,
        "frames": frames,
        "messages": len(ids),
        "per_message_per_s": (frames / len(ids)) / wall if wall > 0 else None,
        "override_sent": sent,
    }))


if __name__ == "__main__":
    sys.exit(main())
