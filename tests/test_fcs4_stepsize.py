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
  all four fly at 25 Hz (x ISE 28-50 m^2 s: poorly, but flown): the finding refuted. This needs
  the ground guard ``takeoff_height`` (0.15 m; the paper's model has no ground): without it the
  FTO winds up on the ground and the disturbed scenario 1 tips over at lift-off (34 deg of tilt
  on the ground at t = 1.44 s), which ends the run since the bench has a crash tilt.

"Explicit Euler everywhere" is the `paper` set with the explicit forms of every block and the
REDBTD's z0 as eta_d (EXPLICIT below) and the REDBTD L = 12 of the first implementation. About
25 s.
"""

from __future__ import annotations

import numpy as np
import pytest

from pil_bench.bench import RunOptions, run
from pil_bench.recorder import read_steps
from pil_bench.scenario import load_scenario

EXPLICIT = {"fto_disc": 0.0, "td_disc": 0.0, "smbf_disc": 0.0, "reach_disc": 0.0, "eso_disc": 0.0,
            "sigmoid_delta_h": 1.0,
            "att_ref_source": 0.0, "td_L": 12.0}
FLIGHTS = [(s, n) for s in ("scenario1", "scenario2") for n in (True, False)]
LOST = 1.0e3  # m^2 s: ISE x or y above this is a lost vehicle (the flown ones are below 70)


def _fly(tmp_path, scn, nominal, rate, observer_input, takeoff_height=0.0):
    sc = load_scenario(scn)
    if nominal:
        sc = sc.nominal()
    params = dict(EXPLICIT, observer_input=float(observer_input), takeoff_height=takeoff_height)
    r = run(sc, RunOptions(controller="fcs4", param_set="paper", rate=rate, params=params,
                           out=tmp_path, internals=False))
    cols = read_steps(r.run_dir)
    err = max(float(np.max(np.abs(cols[a] - cols["ref_" + a]))) for a in ("x", "y"))
    ise = max(r.metrics["ise"]["x"], r.metrics["ise"]["y"])
    return r.status, ise, err


@pytest.mark.parametrize("scn,nominal", FLIGHTS)
def test_previous_input_loses_the_vehicle_at_25hz(tmp_path, scn, nominal):
    status, ise, err = _fly(tmp_path, scn, nominal, 25.0, 0)
    # lost: the run ends "diverged" (out of bounds, or a touchdown above the crash speed), or it
    # flies on with a huge error
    assert status == "diverged" or (ise > LOST and err > 10.0), (status, ise, err)


@pytest.mark.parametrize("scn,nominal", FLIGHTS)
def test_previous_input_flies_at_50hz(tmp_path, scn, nominal):
    status, ise, err = _fly(tmp_path, scn, nominal, 50.0, 0)
    assert status == "completed"
    assert ise < 10.0 and err < 2.0, (ise, err)


@pytest.mark.parametrize("scn,nominal", FLIGHTS)
def test_applied_input_flies_at_25hz(tmp_path, scn, nominal):
    status, ise, err = _fly(tmp_path, scn, nominal, 25.0, 2, takeoff_height=0.15)
    assert status == "completed"
    assert ise < 100.0 and err < 5.0, (ise, err)


def test_applied_input_without_the_ground_guard_tips_over_at_lift_off(tmp_path):
    sc = load_scenario("scenario1")
    r = run(sc, RunOptions(controller="fcs4", param_set="paper", rate=25.0, duration=5.0,
                           params=dict(EXPLICIT, observer_input=2.0), out=tmp_path,
                           internals=False))
    assert r.status == "diverged" and "on the ground at" in r.reason, r.reason
