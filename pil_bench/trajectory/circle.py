"""A horizontal circle flown at constant speed."""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from ..schema import ALTITUDE_M, HORIZONTAL_M, TIME_S, Field
from .base import Reference, wrap_pi

YAW_LAWS = ("fixed", "tangent", "centre")


class CircleTrajectory:
    """P = c + r (cos theta, sin theta) at a fixed altitude, theta = theta0 + s w t: the bearing
    theta of the vehicle from the centre, clockwise from north, grows (s = +1, clockwise seen from
    above) or shrinks (s = -1) at w = 2 pi / period = speed / radius.

    Derivatives in closed form: v = r s w (-sin theta, cos theta), a = -w^2 (P - c), at every t
    from t = 0, where the reference already moves at full speed (the vehicle starts with a
    step, as in scenario 2). Yaw laws: `fixed` (yaw_deg), `tangent` (nose along the direction
    of travel, plus yaw_deg) or `centre` (nose to the centre, plus yaw_deg); with the last two
    the yaw turns at the rate s w, which the reference carries.
    """

    schema = {
        "centre": Field("vec", size=2, default=[0.0, 0.0], minimum=-HORIZONTAL_M,
                        maximum=HORIZONTAL_M, unit="m",
                        doc="Centre [x, y] of the circle."),
        "radius": Field("float", positive=True, maximum=1000.0, unit="m", doc="Radius."),
        "period": Field("float", default=None, positive=True, maximum=TIME_S, unit="s",
                        doc="Time of one turn; give this or `speed`, not both."),
        "speed": Field("float", default=None, positive=True, maximum=50.0, unit="m/s",
                       doc="Speed along the circle; give this or `period`, not both."),
        "altitude": Field("float", minimum=0.0, maximum=ALTITUDE_M, unit="m",
                          doc="Altitude of the circle (up)."),
        "direction": Field("str", default="clockwise", choices=("clockwise", "counterclockwise"),
                           doc="Sense of turning, seen from above."),
        "start_deg": Field("float", default=0.0, minimum=-180.0, maximum=180.0, unit="deg",
                           doc="Bearing of the start point from the centre, clockwise from "
                               "north (0: north of the centre)."),
        "yaw_law": Field("str", default="fixed", choices=YAW_LAWS,
                         doc="Where the nose points: `fixed` at yaw_deg, `tangent` along the "
                             "direction of travel, `centre` to the centre (both plus yaw_deg)."),
        "yaw_deg": Field("float", default=0.0, minimum=-180.0, maximum=180.0, unit="deg",
                         doc="Yaw with `fixed` (clockwise from north); the offset added to "
                             "the other laws."),
    }

    def __init__(self, radius: float, altitude: float, centre=(0.0, 0.0), period=None,
                 speed=None, direction: str = "clockwise", start_deg: float = 0.0,
                 yaw_law: str = "fixed", yaw_deg: float = 0.0) -> None:
        if period is None and speed is None:
            raise ConfigError("trajectory.period", "is required but missing (or give speed)")
        if period is not None and speed is not None:
            raise ConfigError("trajectory.speed", "cannot be given with period: give one of them")
        self.centre = np.asarray(centre, dtype=float)
        self.radius = radius
        self.h = altitude
        self.omega = 2.0 * math.pi / period if period is not None else speed / radius
        self.sense = 1.0 if direction == "clockwise" else -1.0
        self.theta0 = math.radians(start_deg)
        self.yaw_law = yaw_law
        self.yaw_offset = math.radians(yaw_deg)

    def vertical(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """z and z' (NED) at the times t: the circle's plane."""
        return np.full_like(t, -self.h), np.zeros_like(t)

    def sample(self, t: np.ndarray) -> Reference:
        r, w, s = self.radius, self.omega, self.sense
        theta = self.theta0 + s * w * t
        c, si = np.cos(theta), np.sin(theta)
        z, vz = self.vertical(t)
        zeros = np.zeros_like(t)
        pos = np.stack([self.centre[0] + r * c, self.centre[1] + r * si, z], axis=1)
        vel = np.stack([-r * s * w * si, r * s * w * c, vz], axis=1)
        acc = np.stack([-r * w * w * c, -r * w * w * si, zeros], axis=1)
        if self.yaw_law == "fixed":
            yaw, yaw_rate = np.full(t.shape, self.yaw_offset), zeros.copy()
        else:
            # the direction of travel is the bearing turned a quarter in the sense of turning
            base = theta + s * math.pi / 2.0 if self.yaw_law == "tangent" else theta + math.pi
            yaw, yaw_rate = wrap_pi(base + self.yaw_offset), np.full(t.shape, s * w)
        return Reference(t, pos, vel, acc, yaw, yaw_rate)
