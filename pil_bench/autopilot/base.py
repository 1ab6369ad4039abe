"""What every autopilot profile shares: the plan of a run (``Plan``), what a profile is given to
fly it (``Flight``), and the pieces of a step every loop needs: the rotor model's inputs, the
sanity bound of the state, waiting for a wall-clock instant."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from .. import plant

if TYPE_CHECKING:
    from ..bench import RunOptions, World
    from ..link import Link
    from ..recorder import Recorder
    from ..session import HostSession


@dataclass
class Plan:
    """What a profile makes of a scenario and the options, before anything starts."""

    autopilot: str  # the profile's name
    controller: str  # run.json's controller.name and the run folder's name
    param_set: str | None  # the set asked for (run.json)
    overrides: dict  # parameters over the set, for the loopback autopilot
    rate: float  # Hz: rows per second of the log (the control rate of our contract)
    dt: float  # s: the plant's step
    steps: int  # plant steps of the scenario
    rows: int  # rows the scenario's flight logs (run.json's "steps")
    columns: list  # the step file's columns
    n_internals: int = 0  # controller internals logged (DEBUG_FLOAT_ARRAY)
    # how the bench starts the loopback autopilot (pil-fw) for this profile
    firmware_controller: str = ""
    firmware_param_set: str | None = None
    firmware_rate: float = 0.0
    behave: str | None = None  # pil-fw --behave
    extra: dict = field(default_factory=dict)  # the profile's own settings


@dataclass
class Flight:
    """One run as a profile flies it; bench.run builds it and reads it back when the run ends."""

    world: World
    link: Link
    rec: Recorder
    opt: RunOptions
    info: dict
    plan: Plan
    signing_key: bytes | None = None
    timing: dict = field(default_factory=lambda: {"misses": 0, "retries": 0})
    session: HostSession | None = None  # the profile's session on ``link``, once opened
    others: list[Any] = field(default_factory=list)  # further links the profile opened

    def close(self) -> None:
        for link in [self.link, *self.others]:
            try:
                link.close()
            except Exception:
                pass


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
