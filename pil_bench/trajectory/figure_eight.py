"""Scenario 2's kind: the figure of eight of eq. (88)."""

from __future__ import annotations

import math

import numpy as np

from ..schema import ALTITUDE_M, HORIZONTAL_M, Field
from .base import YAW_DEG, Reference


class FigureEightTrajectory:
    """Scenario 2, eq. (88): x = a sin(w t), y = b sin(w t) cos(w t), z = altitude, yaw fixed.

    At t = 0 the reference is at (0, 0, altitude) already moving: the vehicle starts with a step.
    """

    schema = {
        "a": Field("float", minimum=0.0, maximum=HORIZONTAL_M, unit="m",
                   doc="Amplitude along x (north)."),
        "b": Field("float", minimum=0.0, maximum=2 * HORIZONTAL_M, unit="m",
                   doc="Amplitude of y = b sin(w t) cos(w t) (east); y reaches b/2."),
        "omega": Field("float", minimum=0.0, maximum=100.0, unit="rad/s",
                       doc="w: one figure takes 2 pi / w."),
        "altitude": Field("float", minimum=0.0, maximum=ALTITUDE_M, unit="m",
                          doc="Altitude of the figure (up)."),
        "yaw_deg": YAW_DEG,
    }

    def __init__(self, a: float, b: float, omega: float, altitude: float, yaw_deg: float = 0.0):
        self.a, self.b, self.w, self.h = a, b, omega, altitude
        self.yaw = math.radians(yaw_deg)

    def sample(self, t: np.ndarray) -> Reference:
        a, b, w = self.a, self.b, self.w
        s, c = np.sin(w * t), np.cos(w * t)
        s2, c2 = np.sin(2 * w * t), np.cos(2 * w * t)  # sin(wt)cos(wt) = sin(2wt)/2
        zeros = np.zeros_like(t)
        pos = np.stack([a * s, 0.5 * b * s2, np.full_like(t, -self.h)], axis=1)  # eq. (88), NED
        vel = np.stack([a * w * c, b * w * c2, zeros], axis=1)
        acc = np.stack([-a * w * w * s, -2.0 * b * w * w * s2, zeros], axis=1)
        return Reference(t, pos, vel, acc, np.full(t.shape, self.yaw), zeros.copy())
