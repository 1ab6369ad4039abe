"""The study's theory (pil_bench/studies/tsmbaadc/theory.py) against closed forms and against
the controller it describes: the bounds are computed from a parameter set as the autopilot
reports it, never by the firmware."""

from __future__ import annotations

import math

import pytest

from firmware_stub.airframe import Airframe
from firmware_stub.fcs.fcs4 import _PAPER, TSMBAADC, CNTSMCAttitude
from pil_bench.bench import firmware_airframe
from pil_bench.scenario import load_scenario
from pil_bench.studies.tsmbaadc.theory import (
    remark13_exponents,
    settling_bounds,
    sliding_decay_time,
)


def test_sliding_decay_time_matches_the_linear_motion_it_reduces_to():
    """With every exponent 1, g_j(x) = 3x and the sliding motion of (28) is e'' + 3 k2 e' + 3 k1 e
    = 0; from 0.02 rad at rest its first passage through 0.005 rad is known in closed form."""
    from scipy.optimize import brentq

    k1, k2 = 1.0, 2.0  # e'' + 6 e' + 3 e = 0: roots -3 +- sqrt(6)
    r1, r2 = -3.0 + math.sqrt(6.0), -3.0 - math.sqrt(6.0)

    def e(t):
        return 0.02 * (r2 * math.exp(r1 * t) - r1 * math.exp(r2 * t)) / (r2 - r1)

    want = brentq(lambda t: e(t) - 0.005, 0.0, 20.0)
    assert sliding_decay_time(k1, k2, (1.0, 1.0, 1.0, 1.0)) == pytest.approx(want, abs=2e-3)
    assert sliding_decay_time(k1, k2, (1.0, 1.0, 1.0, 1.0), t_max=1.0) == 1.0  # never got there


def test_position_T3_is_the_reaching_time_of_the_sliding_motion():
    """(60) with theta = (alpha+1)/2 (the corrected (58)) is exact for (57): simulate
    e' = -(k2/k1)[e]^alpha from e0 = 1 m and compare."""
    b = settling_bounds(_PAPER)
    for axis in "xyz":
        k1, k2, al = _PAPER["k1_" + axis], _PAPER["k2_" + axis], _PAPER["alpha"]
        e, t, h = 1.0, 0.0, 1e-3
        while e > 1e-15 and t < 100.0:
            e -= h * (k2 / k1) * e ** al
            t += h
        assert t == pytest.approx(b["position_T3_" + axis + "_e0_1m"], rel=0.01)


def test_settling_bounds_are_positive_finite_seconds():
    b = settling_bounds(TSMBAADC.parameter_sets[TSMBAADC.default_set])
    assert b["attitude_reaching_T_star"] == pytest.approx(1.0 / (3.5 * 0.25)
                                                          + 1.0 / (12.0 * 0.4995))
    assert all(math.isfinite(v) and v > 0.0 for v in b.values())


def test_bounds_need_the_gains_they_are_of():
    """A run of another controller, or an autopilot that reported nothing: no bounds, not an
    error."""
    assert settling_bounds({}) == {}
    assert settling_bounds({k: v for k, v in _PAPER.items() if k != "k1_phi"}) == {}


@pytest.mark.parametrize("alpha_bar", [0.6, 0.85, 0.95])
def test_remark13_exponents_are_the_ones_the_controller_flies(alpha_bar):
    """Two implementations of Remark 13 (ERRATA 3): the theory's and the controller's own."""
    airframe = Airframe.from_mapping(firmware_airframe(load_scenario("scenario1").vehicle))
    loop = CNTSMCAttitude(airframe, 0.04, dict(_PAPER, alpha_bar=alpha_bar))
    assert remark13_exponents(alpha_bar) == pytest.approx((loop.a11, loop.a21, loop.a12,
                                                           loop.a22), rel=1e-15)
    with pytest.raises(ValueError, match="alpha_bar"):
        remark13_exponents(1.0)
