"""Scalar helpers of the sliding-mode laws, written as a C port would have them."""

from __future__ import annotations

import math

_TWO_PI = 2.0 * math.pi


def spow(x: float, a: float) -> float:
    """Signed power [x]^a := |x|^a sign(x), the paper's notation (continuous for a > 0)."""
    if x > 0.0:
        return math.pow(x, a)
    if x < 0.0:
        return -math.pow(-x, a)
    return 0.0


def fal(x: float, a: float, delta: float) -> float:
    """Han's fal(x, a, delta) (ADRC): [x]^a outside |x| <= delta, the straight line through 0 and
    (delta, delta^a) inside, so a power a < 1 keeps a finite slope delta^(a-1) at 0 instead of an
    infinite one; delta = 0 is [x]^a itself."""
    if x > delta:
        return math.pow(x, a)
    if x < -delta:
        return -math.pow(-x, a)
    return x * math.pow(delta, a - 1.0) if delta > 0.0 else 0.0


def fal_slope(x: float, a: float, delta: float) -> float:
    """d fal(x, a, delta)/dx: a |x|^(a-1) outside the linear zone, delta^(a-1) inside it."""
    if x > delta or x < -delta:
        return a * math.pow(abs(x), a - 1.0)
    return math.pow(delta, a - 1.0)


def sign(x: float) -> float:
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


def clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def wrap_pi(a: float) -> float:
    """Angle to (-pi, pi]."""
    w = a - _TWO_PI * math.floor((a + math.pi) / _TWO_PI)  # in [-pi, pi)
    return math.pi if w == -math.pi else w
