"""Autopilot profiles, one file each, one registry line each: who is on the other end of the link,
how a run starts with it and how a step is exchanged (docs/architecture.md). A profile is a module
with ``NAME``, ``plan(sc, opt, duration) -> Plan`` and ``fly(flight) -> (status, reason)``."""

from __future__ import annotations

from importlib import import_module
from types import ModuleType

from ..errors import ConfigError
from ..options import AUTOPILOTS
from .base import Flight, Plan

# pil: our contract, pil-fw and the C firmware, echoed time_usec lockstep; px4: stock PX4, HITL
# over serial, SITL over TCP 4560 (docs/pixhawk.md). The names live in pil_bench/options.py, so
# that pil-run --help lists them without importing a profile (and the numerics with it).
REGISTRY: dict[str, ModuleType] = {name: import_module(f".{name}", __name__)
                                   for name in AUTOPILOTS}


def profile(name: str) -> ModuleType:
    try:
        return REGISTRY[name]
    except KeyError:
        raise ConfigError("--autopilot", f"unknown autopilot profile {name!r}; known: "
                          f"{', '.join(REGISTRY)}") from None


__all__ = ["Flight", "Plan", "REGISTRY", "profile"]
