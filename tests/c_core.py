"""The C core for tests: built and loaded once per session, or skipped with the reason when gcc
is missing (failed instead under CI=true, where the toolchain is part of the job)."""

from __future__ import annotations

import math
import os
import random

import pytest

from firmware import binding, build
from firmware.twin import U, f32
from firmware_stub.airframe import Airframe

# Table 1 with rotor constants of the order of mavhil/vehicles/paper-quad.toml.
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


def perturbed(values, seed: int) -> list[float]:
    """Each value moved by float32's resolution, +-u relative, signs drawn from ``seed``."""
    rng = random.Random(seed)
    return [v * (1.0 + rng.choice((-1.0, 1.0)) * U) for v in values]


def smooth_signal(n: int, dt: float, noise: float = 0.0, seed: int = 3) -> list[float]:
    """0.3 sin(0.7 t) + 0.1 sin(2.3 t) (rad or m) plus white noise, float32-exact samples."""
    rng = random.Random(seed)
    return [f32(0.3 * math.sin(0.7 * k * dt) + 0.1 * math.sin(2.3 * k * dt)
                + rng.gauss(0.0, noise)) for k in range(n)]
