"""What every trajectory kind gives the bench, and the pieces several kinds share.

Scenario files give positions with z as altitude up (the paper's convention); a kind's ``sample``
returns NED (z down), the frame of SET_POSITION_TARGET_LOCAL_NED, converting once where it reads
the file's numbers.

Why the interpolating kinds are quintic: the message carries position, velocity, acceleration and
yaw, and FCS4 turns the acceleration into its desired roll and pitch by (77) and (80), then
differentiates those twice with the REDBTD (19), whose gains assume a bounded third derivative
(its ``td_L``). That is a bounded fifth derivative of the position. A quintic spline has one
(piecewise constant; position to snap continuous); a cubic spline's jerk jumps at every point,
which (19) meets as impulses in the second derivative it estimates, and a piecewise-linear one
has no acceleration at all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..schema import Field


@dataclass(frozen=True)
class Reference:
    """Reference at each sample time: position, velocity, acceleration (N, 3) NED; yaw (N,) rad
    and its rate (N,) rad/s, the fields of SET_POSITION_TARGET_LOCAL_NED."""

    t: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    yaw: np.ndarray
    yaw_rate: np.ndarray


def up_to_ned(a) -> np.ndarray:
    out = np.array(a, dtype=float)
    out[..., 2] *= -1.0
    return out


def wrap_pi(a: np.ndarray) -> np.ndarray:
    """Angles to (-pi, pi], as firmware_stub.scalar.wrap_pi (the range of the message's yaw)."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


YAW_DEG = Field("float", default=0.0, minimum=-180.0, maximum=180.0, unit="deg",
                doc="Yaw of the reference: the heading of the nose, clockwise from north.")

ENDS = Field("str", default="rest", choices=("rest", "not-a-knot"), doc=(
    "End conditions of the quintic spline. `rest`: velocity and acceleration zero at the first "
    "and last point (clamped), so the vehicle starts from and stops at a hover; with them the "
    "spline is the minimum-jerk path through the points at their times; on points of a motion "
    "already under way they bend the first and last interval. `not-a-knot`: scipy's default, "
    "no condition on the ends, for such points (dense recorded rows); needs 6 points or more."))

QUINTIC = 5


def min_points(degree: int, ends: str) -> int:
    """Points an interpolating spline of this degree needs: two with the ends' (degree-1)/2
    conditions each, one more than the degree without them."""
    return 2 if ends == "rest" else degree + 1


class SplineReference:
    """Positions (and yaw) through given points at given times by an interpolating spline of odd
    degree (scipy's make_interp_spline). ``ends`` "rest" sets the first (degree-1)/2 derivatives
    to zero at both ends; "not-a-knot" is scipy's condition. Before the first time and after
    the last the reference holds the end point, at rest."""

    def __init__(self, times, pos_ned, degree: int, ends: str, yaw) -> None:
        self.knot_times = np.asarray(times, dtype=float)
        self.spline = _interpolate(self.knot_times, np.asarray(pos_ned, dtype=float), degree, ends)
        # yaw: one angle (rad) for the whole flight, or one per point (unwrapped), splined alike
        scalar = np.ndim(yaw) == 0
        self.yaw = yaw if scalar else None
        self.yaw_spline = None if scalar else _interpolate(self.knot_times, yaw, degree, ends)

    @property
    def start_time(self) -> float:
        return float(self.knot_times[0])

    @property
    def end_time(self) -> float:
        return float(self.knot_times[-1])

    def sample(self, t: np.ndarray) -> Reference:
        tc = np.clip(t, self.start_time, self.end_time)
        moving = ((t >= self.start_time) & (t <= self.end_time))[:, None]  # else hold, at rest
        pos = self.spline(tc)
        vel = self.spline(tc, 1) * moving
        acc = self.spline(tc, 2) * moving
        if self.yaw_spline is None:
            yaw, yaw_rate = np.full(t.shape, self.yaw), np.zeros(t.shape)
        else:
            yaw, yaw_rate = wrap_pi(self.yaw_spline(tc)), self.yaw_spline(tc, 1) * moving[:, 0]
        return Reference(t, pos, vel, acc, yaw, yaw_rate)


def _interpolate(times: np.ndarray, values, degree: int, ends: str):
    from scipy.interpolate import make_interp_spline  # the spline kinds only

    if ends == "not-a-knot":
        return make_interp_spline(times, values, k=degree, bc_type="not-a-knot")
    n_bc = (degree - 1) // 2
    bc = [(d, np.zeros(np.shape(values)[1:])) for d in range(1, n_bc + 1)]
    return make_interp_spline(times, values, k=degree, bc_type=(bc, bc) if bc else None)
