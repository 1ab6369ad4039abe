"""ERRATA, "The step size", checked on the bench (docs/fcs4.md, "ERRATA 12 and 13, and the
step-size section").

The ERRATA: with §4.2's gains and explicit Euler everywhere at 0.04 s, all four flights
(scenarios 1 and 2, nominal and disturbed) diverged; at <= 0.025 s all flew. On the bench the
outcome depends on which input the observers (FTO, FXESO) integrate over [t_k-1, t_k]:

* ``observer_input = 0`` (previous: the input of the interval before, one sample late, as a
  Simulink model with the observer ahead of the controller) -> at 25 Hz the vehicle is lost in all
  four flights (the run ends "diverged": lost its reference or hit the ground; or, with looser
  vehicle limits, flies on with errors of hundreds of metres), and all four fly at 50 Hz:
  the ERRATA's finding, confirmed for this reading.
* ``observer_input = 2`` (the input really applied over the interval, as the mixer reports it) ->
  three of the four fly at 25 Hz (poorly, but flown: the run completes within the vehicle's loss
  limits, docs/plant.md), the finding refuted for them; the disturbed scenario 1 is lost after a
  hop at lift-off. This needs
  the ground guard ``takeoff_height`` (0.15 m; the paper's model has no ground): without it the
  FTO winds up on the ground and the disturbed scenario 1 tips over at lift-off (34 deg of tilt
  on the ground at t = 1.44 s), which ends the run since the bench has a crash tilt.

"Explicit Euler everywhere" is the `paper` set with the explicit forms of every block and the
REDBTD's z0 as eta_d (EXPLICIT below) and the REDBTD L = 12 of the first implementation. "Lost"
and "flies" are the bench's verdicts (the run ends "diverged", or completes); thirteen flights,
behind the slow marker, over the direct link (inproc's rows bit for bit, tests/test_direct.py)
and lean: only the verdict is read.
"""

from __future__ import annotations

import pytest

from pil_bench.bench import RunOptions, run
from pil_bench.scenario import load_scenario

pytestmark = pytest.mark.slow

EXPLICIT = {"fto_disc": 0.0, "td_disc": 0.0, "smbf_disc": 0.0, "reach_disc": 0.0, "eso_disc": 0.0,
            "sigmoid_delta_h": 1.0,
            "att_ref_source": 0.0, "td_L": 12.0}
FLIGHTS = [(s, n) for s in ("scenario1", "scenario2") for n in (True, False)]


def _fly(tmp_path, scn, nominal, rate, observer_input, takeoff_height=0.0):
    sc = load_scenario(scn)
    if nominal:
        sc = sc.nominal()
    params = dict(EXPLICIT, observer_input=float(observer_input), takeoff_height=takeoff_height)
    r = run(sc, RunOptions(controller="fcs4", param_set="paper", rate=rate, params=params,
                           out=tmp_path, internals=False, link="direct", lean=True))
    return r.status, r.reason


@pytest.mark.parametrize("scn,nominal", FLIGHTS)
def test_previous_input_loses_the_vehicle_at_25hz(tmp_path, scn, nominal):
    """The ERRATA's finding for the previous-input reading: §4.2's gains, explicit Euler, 25 Hz:
    the vehicle is lost (the bench's verdict "diverged") in each of the four flights."""
    # lost: farther than the vehicle's lost_distance from the reference, or a touchdown above
    # its crash speed
    status, reason = _fly(tmp_path, scn, nominal, 25.0, 0)
    assert status == "diverged", reason


@pytest.mark.parametrize("scn,nominal", FLIGHTS)
def test_previous_input_flies_at_50hz(tmp_path, scn, nominal):
    """The same reading and gains at 50 Hz (0.02 s <= 0.025 s): each of the four flights
    completes, as the ERRATA found."""
    status, reason = _fly(tmp_path, scn, nominal, 50.0, 0)
    assert status == "completed", reason


@pytest.mark.parametrize("scn,nominal", FLIGHTS)
def test_applied_input_flies_at_25hz_but_the_disturbed_scenario1(tmp_path, scn, nominal):
    """The applied-input reading with the ground guard at 25 Hz: three of the four flights
    complete, the ERRATA's finding refuted for them; the disturbed scenario 1 hops at lift-off
    (1.52 s), and after it hits the ground faster than the crash speed (6.32 s). It flew while
    the ground kept a touched-down vehicle's velocity and body rates (docs/plant.md: the ground
    holds it still); the finding is not refuted for that flight."""
    status, reason = _fly(tmp_path, scn, nominal, 25.0, 2, takeoff_height=0.15)
    if (scn, nominal) == ("scenario1", False):
        assert status == "diverged" and "hit the ground" in reason, reason
    else:
        assert status == "completed", reason


def test_applied_input_without_the_ground_guard_tips_over_at_lift_off(tmp_path):
    """Why the guard: without takeoff_height the FTO winds up on the ground and the disturbed
    scenario 1 tips over before lift-off (the run ends "on the ground at")."""
    sc = load_scenario("scenario1")
    r = run(sc, RunOptions(controller="fcs4", param_set="paper", rate=25.0, duration=5.0,
                           params=dict(EXPLICIT, observer_input=2.0), out=tmp_path,
                           internals=False, link="direct", lean=True))
    assert r.status == "diverged" and "on the ground at" in r.reason, r.reason
