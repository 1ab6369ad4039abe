"""Scenario 1's kind: waypoints timed by a cruise speed, joined by an interpolating B-spline."""

from __future__ import annotations

import math

import numpy as np

from ..schema import POSITION_UP, Field
from .base import YAW_DEG, SplineReference, up_to_ned


def _increasing_waypoint_count(v):
    return None if len(v) >= 2 else "needs at least two waypoints"


class BSplineTrajectory(SplineReference):
    """Scenario 1: the waypoints joined by an interpolating B-spline (scipy).

    Time law: a leg between distinct waypoints lasts max(length / cruise_speed, min_leg); a
    repeated waypoint is a hover lasting `hold`. The spline has odd degree k and (k-1)/2 zero
    derivatives (velocity, acceleration, ...) at both ends, so the vehicle starts and ends at rest
    and position, velocity and acceleration are continuous. After the last waypoint the
    reference holds it.
    """

    schema = {
        "waypoints": Field("vec_list", size=3, check=_increasing_waypoint_count, unit="m",
                           **POSITION_UP,
                           doc="The points [x, y, z up] in flying order; a point repeated is a "
                               "hover there for `hold`."),
        "cruise_speed": Field("float", positive=True, maximum=50.0, unit="m/s",
                              doc="Speed that times each leg: its length over this speed."),
        "min_leg": Field("float", positive=True, maximum=3600.0, unit="s",
                         doc="Shortest time a leg between distinct waypoints takes."),
        "hold": Field("float", minimum=0.0, maximum=3600.0, unit="s",
                      doc="Time spent at a repeated waypoint."),
        "degree": Field("int", default=5, minimum=3, maximum=7,
                        check=lambda v: None if v % 2 == 1 else "must be odd (3, 5 or 7)",
                        doc="Degree of the spline, odd: 5 keeps the acceleration smooth "
                            "enough for FCS4's differentiators."),
        "yaw_deg": YAW_DEG,
    }

    def __init__(self, waypoints, cruise_speed: float, min_leg: float, hold: float,
                 degree: int = 5, yaw_deg: float = 0.0) -> None:
        wp = np.asarray(waypoints, dtype=float)
        times = [0.0]
        for a, b in zip(wp[:-1], wp[1:]):
            length = float(np.linalg.norm(b - a))
            leg = hold if length == 0.0 else max(length / cruise_speed, min_leg)
            times.append(times[-1] + max(leg, 1e-3))
        self.waypoints = wp
        super().__init__(times, up_to_ned(wp), degree, "rest", math.radians(yaw_deg))
