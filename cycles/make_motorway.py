#!/usr/bin/env python3
"""Writes cycles/motorway.csv: a synthetic motorway stretch (see README.md).

Every change of speed is a ramp at a stated acceleration from the speed
reached; the wander is whole periods of a sine, so it ends where it began.
"""
import math
from pathlib import Path

kmh = []


def cur():
    return kmh[-1] if kmh else 0.0


def ramp(v1, a_mps2):
    v0 = cur()
    n = max(1, int(round(abs(v1 - v0) / 3.6 / a_mps2)))
    kmh.extend(v0 + (v1 - v0) * k / n for k in range(1, n + 1))


def hold(s):
    kmh.extend([cur()] * s)


def wander(s, amp_kmh, period_s):
    v = cur()
    n = int(round(s / period_s)) * period_s
    kmh.extend(v + amp_kmh * math.sin(2 * math.pi * k / period_s) for k in range(1, n + 1))


hold(10)
ramp(60, 1.4); ramp(110, 0.8)                    # on-ramp
wander(300, 4, 100)
ramp(130, 0.3); wander(420, 3, 120)
ramp(100, 0.5); wander(180, 6, 60)               # traffic
ramp(80, 0.5); hold(150)                         # roadworks
ramp(120, 0.4); wander(480, 4, 120)
ramp(130, 0.3); hold(180)
ramp(60, 0.8); ramp(0, 1.2)                      # off-ramp
hold(10)

out = Path(__file__).with_name("motorway.csv")
out.write_text("time_s,speed_kmh\n" + "".join(f"{t},{abs(v):.2f}\n" for t, v in enumerate(kmh)))
