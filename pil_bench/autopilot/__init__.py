"""Autopilot profiles, one file each, one registry line each: who is on the other end of the link
and how a step is exchanged with it (docs/architecture.md)."""

from __future__ import annotations

from . import pil

REGISTRY = {
    "pil": pil,  # our contract: pil-fw and the C firmware, echoed time_usec lockstep
}

__all__ = ["REGISTRY"]
