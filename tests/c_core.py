"""The C core for tests: built and loaded once per session, or skipped with the reason when gcc
is missing (failed instead under CI=true, where the toolchain is part of the job)."""

from __future__ import annotations

import math
import os
import random

import numpy as np
import pytest

from firmware import binding, build
from firmware_stub.airframe import Airframe

U = 2.0 ** -24  # float32's unit roundoff (half an ulp at 1): 6e-8

# Table 1 with rotor constants of the order of scenarios/vehicles/paper-quad.toml.
AIRFRAME = Airframe(mass=1.72, arm=0.225, jxx=0.0232, jyy=0.0249, jzz=0.0342, g=9.81,
                    ct=1.1525e-5, cd=5.7625e-7, omega_max=1100.0)


def load(precision: str = "float"):
    """(ffi, lib) of the C core; skips (fails under CI=true) without gcc."""
    try:
        return binding.load(precision)
    except build.ToolchainMissing as exc:
        if os.environ.get("CI") == "true":
            pytest.fail(f"{exc} (CI=true: the C toolchain is required)")
        pytest.skip(str(exc))


def f32(x: float) -> float:
    return float(np.float32(x))


def perturbed(values, seed: int) -> list[float]:
    """Each value moved by float32's resolution, +-u relative, signs drawn from ``seed``."""
    rng = random.Random(seed)
    return [v * (1.0 + rng.choice((-1.0, 1.0)) * U) for v in values]


def smooth_signal(n: int, dt: float, noise: float = 0.0, seed: int = 3) -> list[float]:
    """0.3 sin(0.7 t) + 0.1 sin(2.3 t) (rad or m) plus white noise, float32-exact samples."""
    rng = random.Random(seed)
    return [f32(0.3 * math.sin(0.7 * k * dt) + 0.1 * math.sin(2.3 * k * dt)
                + rng.gauss(0.0, noise)) for k in range(n)]


def to_float32(obj, nested: bool = True, seen=None) -> None:
    """Every float a Python block keeps (state and gains; with ``nested`` its sub-blocks' too)
    rounded to the float32 the C stores it in: the dominant rounding of a recursion (an
    integrator's running sum)."""
    seen = set() if seen is None else seen
    if id(obj) in seen or isinstance(obj, Airframe):  # frozen; controllers copy what they use
        return
    seen.add(id(obj))
    names = getattr(obj, "__slots__", None) or list(getattr(obj, "__dict__", {}))
    for name in names:
        v = getattr(obj, name, None)
        if isinstance(v, float):
            setattr(obj, name, f32(v))
        elif isinstance(v, list):
            v[:] = [f32(x) if isinstance(x, float) else x for x in v]
        elif nested:
            for x in (v if isinstance(v, tuple | list) else (v,)):
                if type(x).__module__.startswith("firmware_stub"):
                    to_float32(x, nested, seen)
