"""What every autopilot profile's step loop shares: the rotor model's inputs, the sanity bound
of the state, waiting for a wall-clock instant."""

from __future__ import annotations

import math
import time

from .. import plant


def with_rotors(state: list, cmd, p) -> list:
    if p.motor_tau > 0.0:
        return state
    s = list(state)
    s[12:16] = clip_speeds(cmd, p)
    return s


def clip_speeds(cmd, p) -> list:
    return [(0.0 if c < 0.0 else 1.0 if c > 1.0 else c) * p.omega_max for c in cmd]


def sane(s: list) -> bool:
    for v in s:
        if not math.isfinite(v):
            return False
    return (abs(s[plant.X]) < 1e4 and abs(s[plant.Y]) < 1e4 and abs(s[plant.Z]) < 1e4
            and abs(s[plant.DPHI]) < 1e3 and abs(s[plant.DTHETA]) < 1e3
            and abs(s[plant.DPSI]) < 1e3)


def sleep_until(when: float) -> None:
    while True:
        remaining = when - time.perf_counter()
        if remaining <= 0:
            return
        # sleep most of the way, then yield in short slices for a sub-millisecond edge
        time.sleep(remaining - 0.001 if remaining > 0.002 else 0)
