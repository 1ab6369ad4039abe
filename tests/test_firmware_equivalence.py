"""Issue 20's acceptance (point 5b), the C firmware against the Python reference: each controller's
default set on both scenarios, disturbed, 25 Hz, and FCS4 with §4.2's gains at 50 Hz.

tools/c_equivalence.py flies and judges (docs/firmware.md, "Equivalence", states the criterion and
its derivation): per configuration the Python reference, pil-fw in C over UDP (float32), the C
controllers' double build in place of the Python ones, and the Python flight with its estimate
moved by +-u (``DRAWS`` seeds, flown only for the configurations where C is more than 1 % off on
some axis, the one place the judgement reads their band). The ten configurations are flown once
per run of the suite, in the README's suite (CI's), the tests that read them in one xdist group
so that one worker flies them; the judgement's arithmetic is tested here on numbers worked by
hand.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest
from test_firmware_link import require

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import c_equivalence as eq  # noqa: E402

AXES = eq.AXES
pytestmark = pytest.mark.xdist_group("c_equivalence")  # one worker flies the module's table


def _flight(ise, status="completed"):
    return {"status": status, "reason": "", "ise": dict(zip(AXES, ise)), "run": ""}


def test_the_band_is_students_prediction_interval():
    """Population 1.0 (the reference) and draws 1.02, 0.98, 1.01, 0.99: mean 1.0, sample
    deviation sqrt(0.001 / 4) = 0.0158114; t(0.9995, 4) = 8.610 (a printed table's value);
    half-width 8.610 * 0.0158114 * sqrt(1 + 1/5) = 0.14913."""
    b = eq.band(1.0, [1.02, 0.98, 1.01, 0.99], alpha=0.001)
    assert b["mean"] == pytest.approx(1.0)
    assert b["sd"] == pytest.approx(math.sqrt(0.001 / 4))
    assert b["half_width"] == pytest.approx(8.610 * math.sqrt(0.001 / 4) * math.sqrt(1.2),
                                            rel=1e-4)


def test_the_judgement_of_one_configuration():
    flight = {"scenario": "s", "controller": "fcs9", "param_set": None, "rate": 25.0}
    py = _flight((1.0, 2.0, 3.0))
    draws = [_flight((1.0 + d, 2.0, 3.0)) for d in (0.02, -0.02, 0.01, -0.01)]
    # x 5 % off: outside 1 %, inside the band (1 +- 0.149); y, z within 1 %
    row = eq.judge(flight, py, _flight((1.05, 2.01, 2.99)), py, draws)
    assert row["exact"] and row["accepted"]
    assert [row["axes"][a]["within_1_percent"] for a in AXES] == [False, True, True]
    assert row["axes"]["x"]["in_band"]
    json.dumps(row)  # what the tool writes to equivalence.json: Python numbers, not numpy's
    # within 1 % on every axis, no draws flown (compare's every_band=False): accepted, no band
    row = eq.judge(flight, py, _flight((1.005, 2.01, 2.99)), py, [])
    assert row["accepted"] and row["axes"]["x"]["band"] is None
    # the same C, but the double build does not fly the Python flight: not accepted
    assert not eq.judge(flight, py, _flight((1.05, 2.01, 2.99)), _flight((1.0, 2.0, 3.0001)),
                        draws)["accepted"]
    # y 2 % off where the draws do not move y at all: not accepted
    assert not eq.judge(flight, py, _flight((1.0, 2.04, 3.0)), py, draws)["accepted"]
    # a C flight that does not complete is not accepted; a Python one that does not is not judged
    assert not eq.judge(flight, py, _flight((1.0, 2.0, 3.0), "diverged"), py, draws)["accepted"]
    assert eq.judge(flight, _flight((1.0, 2.0, 3.0), "diverged"), py, py, draws)["accepted"] \
        is None


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    require("gcc")
    # the judged flights only (CI's time): no block-rounded flights, no in-process core column,
    # the draws only where C is more than 1 % off (the one place the judgement reads their band)
    result = eq.compare(eq.flights(), tmp_path_factory.mktemp("equivalence"), blocks=False,
                        core=False, every_band=False)
    print("\n" + eq.render(result))
    return result["comparisons"]


def _where(table, failing) -> list:
    return [(r["scenario"], r["controller"], r["param_set"], r["rate"]) for r in table
            if failing(r)]


def test_every_flight_completes(table):
    """Python, C over UDP, the double build and every draw flown: none diverges or is lost."""
    assert not _where(table, lambda r: not set(r["statuses"]["draws"]) <= {"completed"}
                      or {r["statuses"][k] for k in ("python", "c", "c_double")}
                      != {"completed"})


def test_the_double_build_flies_the_python_flight_exactly(table):
    """The port, operation for operation: the same C in double precision, the same ISE."""
    assert not _where(table, lambda r: not r["exact"])


def test_each_axis_within_1_percent_or_inside_the_band_of_float32s_resolution(table):
    """Issue 20's 5b: the float32 C's ISE per axis within 1 % of the Python reference, or, where
    float32 decides, inside the prediction interval of the reference and its +-u draws."""
    bad = [(r["scenario"], r["controller"], r["param_set"], a, v["ratio"], v["band_ratio"])
           for r in table for a, v in r["axes"].items()
           if not (v["within_1_percent"] or v["in_band"])]
    assert not bad


def test_fcs1_is_within_1_percent(table):
    """The PID cascade has no switching law: rounding does not decide its flight."""
    assert not _where(table, lambda r: r["controller"] == "fcs1" and not all(
        v["within_1_percent"] for v in r["axes"].values()))
