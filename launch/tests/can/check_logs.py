"""Checks a run's bus logs against its record, with the reference tools.

usage: check_logs.py DBC RECORD.mf4 [--asc FILE.asc] [--mf4 FILE.mf4] [--blf FILE.blf]

- the DBC parses with cantools, strictly, with no warning;
- the ASC, read by python-can frame for frame, decoded by cantools: every
  signal of every frame equals the record's value at that frame's tick
  within half its resolution (the tick counter: the tick modulo 65,536);
  every tick of the record has every message of the DBC, in order;
- the MDF 4 bus log, decoded by asammdf's extract_bus_logging with the DBC:
  every signal the same way;
- a BLF (python-can's conversion of the ASC), read by python-can: the ASC's
  frames, frame for frame.
Prints what it checked; exits 1 with the first difference.
"""
import argparse
import logging
import sys
import warnings

import numpy as np

warnings.simplefilter("error")


class Fail(logging.Handler):
    def emit(self, record):
        raise SystemExit(f"{record.name} logged: {record.getMessage()}")


def load_dbc(path):
    import cantools

    h = Fail(logging.WARNING)
    logging.getLogger("cantools").addHandler(h)
    db = cantools.database.load_file(path, strict=True)
    logging.getLogger("cantools").removeHandler(h)
    return db


def record_channels(path):
    from asammdf import MDF

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = MDF(path)
        out = {}
        for g, group in enumerate(m.groups):
            names = [c.name for c in group.channels]
            if "sensors.tick" not in names:
                continue
            for n in names:
                out[n] = m.get(n, group=g).samples.astype(np.float64)
    ticks = out["sensors.tick"].astype(np.int64)
    if not np.array_equal(ticks, np.arange(len(ticks))):
        raise SystemExit(f"{path}: not a record of every tick (--raster-ms 1)")
    return out


def frame_of(message_name):
    return message_name.rsplit("_", 1)[0].lower()


def check_values(what, message, signal, ticks, values, rec):
    frame = frame_of(message.name)
    name = f"{frame}.{signal.name}"
    if len(ticks) == 0:
        raise SystemExit(f"{what}: no {message.name}.{signal.name}")
    if signal.name == "tick":
        want = rec[f"{frame}.tick"][ticks] % 65536
        tol = 0.0
    else:
        want = rec[name][ticks]
        tol = 0.5 * signal.scale * (1 + 1e-9) + 4 * np.finfo(float).eps * np.abs(want)
    diff = np.abs(values - want)
    bad = np.nonzero(diff > tol)[0]
    if len(bad):
        i = bad[0]
        raise SystemExit(
            f"{what}: {message.name}.{signal.name} at tick {ticks[i]}: {values[i]!r} against the record's {want[i]!r} "
            f"(resolution {signal.scale}); {len(bad)} such"
        )


def check_asc(path, db, rec):
    import can

    n_ticks = len(rec["sensors.tick"])
    ids = [m.frame_id for m in sorted(db.messages, key=lambda m: m.frame_id)]
    per = {i: ([], []) for i in ids}
    count = 0
    expect = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for msg in can.ASCReader(path):
            want_id = ids[expect % len(ids)]
            if msg.arbitration_id != want_id:
                raise SystemExit(f"{path}: frame {count} is 0x{msg.arbitration_id:x}, expected 0x{want_id:x} (a tick's messages in order)")
            expect += 1
            tick = int(np.floor(msg.timestamp * 1000 + 1e-6))
            per[msg.arbitration_id][0].append(tick)
            per[msg.arbitration_id][1].append(bytes(msg.data))
            count += 1
    if count != n_ticks * len(ids):
        raise SystemExit(f"{path}: {count} frames, expected {n_ticks} ticks x {len(ids)} messages")
    for fid, (ticks, datas) in per.items():
        m = db.get_message_by_frame_id(fid)
        ticks = np.array(ticks)
        if not np.array_equal(ticks, np.arange(n_ticks)):
            raise SystemExit(f"{path}: 0x{fid:x} not once a tick")
        decoded = [m.decode(d, decode_choices=False, scaling=True) for d in datas]
        for s in m.signals:
            check_values(path, m, s, ticks, np.array([d[s.name] for d in decoded], dtype=np.float64), rec)
    return count


def check_mf4(path, dbc_path, db, rec):
    from asammdf import MDF

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mdf = MDF(path)
        out = mdf.extract_bus_logging({"CAN": [(dbc_path, 0)]})
        checked = 0
        by_name = {}
        for g, group in enumerate(out.groups):
            for c in group.channels:
                by_name.setdefault(c.name, []).append(g)
        for m in db.messages:
            for s in m.signals:
                # asammdf names a message's signals by the signal (tick: in every message's group)
                groups = [g for g in by_name.get(s.name, []) if m.name in (out.groups[g].channel_group.acq_name or "") or
                          m.name in str(out.groups[g].channel_group.comment)]
                if not groups:
                    raise SystemExit(f"{path}: extract_bus_logging gave no {m.name}.{s.name}")
                # an enum comes as its text unless raw (its scaling is 1 and 0)
                sig = out.get(s.name, group=groups[0], raw=bool(s.choices))
                ticks = np.floor(sig.timestamps * 1000 + 1e-6).astype(np.int64)
                if not np.array_equal(ticks, np.arange(len(rec["sensors.tick"]))):
                    raise SystemExit(f"{path}: {m.name} not once a tick")
                check_values(path, m, s, ticks, sig.samples.astype(np.float64), rec)
                checked += 1
    return checked


def check_blf(blf, asc):
    import can

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        n = 0
        for a, b in zip(can.ASCReader(asc), can.BLFReader(blf), strict=True):
            if (a.arbitration_id, bytes(a.data)) != (b.arbitration_id, bytes(b.data)) or abs(a.timestamp - b.timestamp) > 1e-6:
                raise SystemExit(f"{blf}: frame {n} is {b}, the ASC's {a}")
            n += 1
    return n


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dbc")
    ap.add_argument("record")
    ap.add_argument("--asc")
    ap.add_argument("--mf4")
    ap.add_argument("--blf")
    a = ap.parse_args()
    db = load_dbc(a.dbc)
    print(f"{a.dbc}: {len(db.messages)} messages, {sum(len(m.signals) for m in db.messages)} signals, "
          f"{sum(m.is_fd for m in db.messages)} CAN FD")
    rec = record_channels(a.record)
    if a.asc:
        n = check_asc(a.asc, db, rec)
        print(f"{a.asc}: {n} frames, every signal within its resolution of the record")
    if a.mf4:
        n = check_mf4(a.mf4, a.dbc, db, rec)
        print(f"{a.mf4}: {n} signals decoded by asammdf, each within its resolution of the record")
    if a.blf:
        n = check_blf(a.blf, a.asc)
        print(f"{a.blf}: {n} frames, the ASC's")


if __name__ == "__main__":
    sys.exit(main())
