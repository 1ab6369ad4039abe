"""A circle that climbs (or descends) at a constant rate."""

from __future__ import annotations

import numpy as np

from ..schema import ALTITUDE_M, Field
from .circle import CircleTrajectory


class HelixTrajectory(CircleTrajectory):
    """The circle of `circle` with the altitude altitude + climb_rate t: z' = -climb_rate (NED)
    and no vertical acceleration. A descending helix does not stop at the ground: keep the
    duration under altitude / -climb_rate."""

    schema = CircleTrajectory.schema | {
        "altitude": Field("float", minimum=0.0, maximum=ALTITUDE_M, unit="m",
                          doc="Altitude at t = 0 (up)."),
        "climb_rate": Field("float", minimum=-10.0, maximum=10.0, unit="m/s",
                            doc="Rate of climb, up positive (negative descends)."),
    }

    def __init__(self, climb_rate: float, **circle) -> None:
        super().__init__(**circle)
        self.climb_rate = climb_rate

    def vertical(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return -(self.h + self.climb_rate * t), np.full_like(t, -self.climb_rate)
