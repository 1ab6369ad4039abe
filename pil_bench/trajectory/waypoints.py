"""Points with the times they are passed, joined by a quintic spline."""

from __future__ import annotations

import math

from ..errors import ConfigError
from ..schema import POSITION_UP, TIME_S, Field
from .base import ENDS, QUINTIC, YAW_DEG, SplineReference, min_points, up_to_ned


class WaypointsTrajectory(SplineReference):
    """Time law: point i is passed at times[i], and between the points the reference is the
    interpolating quintic spline (scipy.interpolate.make_interp_spline, k = 5) with `ends`. With
    `rest` ends it is the minimum-jerk path through the points at their times, starting and
    stopping at rest; position to snap are continuous, so acceleration is smooth enough for
    FCS4's differentiators. A point given twice at two times is a hover between them. Before
    times[0] and after the last time the reference holds the end point."""

    schema = {
        "points": Field("vec_list", size=3, **POSITION_UP, unit="m",
                        doc="The points [x, y, z up], in flying order (at least two)."),
        "times": Field("vec", minimum=0.0, maximum=TIME_S, unit="s",
                       doc="When each point is passed, one per point, increasing."),
        "ends": ENDS,
        "yaw_deg": YAW_DEG,
    }

    def __init__(self, points, times, ends: str = "rest", yaw_deg: float = 0.0) -> None:
        if len(times) != len(points):
            raise ConfigError("trajectory.times", f"has {len(times)} times for {len(points)} "
                                                  f"points: give one time per point")
        need = min_points(QUINTIC, ends)
        if len(points) < need:
            raise ConfigError("trajectory.points", f"has {len(points)} points; ends = {ends!r} "
                                                   f"needs at least {need}")
        for i in range(1, len(times)):
            if times[i] <= times[i - 1]:
                raise ConfigError("trajectory.times", f"must increase: times[{i}] = "
                                  f"{times[i]:g} is not after times[{i - 1}] = {times[i - 1]:g}")
        super().__init__(times, up_to_ned(points), QUINTIC, ends, math.radians(yaw_deg))
