"""Hold one point with one heading."""

from __future__ import annotations

import math

import numpy as np

from ..schema import POSITION_UP, Field
from .base import YAW_DEG, Reference, up_to_ned


class HoverTrajectory:
    """A point and a yaw for the whole flight; velocity and acceleration zero.

    The reference is there from t = 0: a vehicle starting elsewhere (on the ground) is asked for
    a step, as scenario 2 asks for its altitude.
    """

    schema = {
        "position": Field("vec", size=3, **POSITION_UP, unit="m",
                          doc="The point held, [x, y, z up]."),
        "yaw_deg": YAW_DEG,
    }

    def __init__(self, position, yaw_deg: float = 0.0) -> None:
        self.position = up_to_ned(position)
        self.yaw = math.radians(yaw_deg)

    def sample(self, t: np.ndarray) -> Reference:
        zeros = np.zeros((t.size, 3))
        return Reference(t, np.tile(self.position, (t.size, 1)), zeros, zeros.copy(),
                         np.full(t.shape, self.yaw), np.zeros(t.shape))
