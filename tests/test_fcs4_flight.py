"""FCS4 end to end on the bench (issue 4, point 7): over UDP with the loopback autopilot in its
own process at 25 Hz, and through scenario 2 with the paper's disturbances."""

from __future__ import annotations

import math

from pil_bench.bench import RunOptions, run
from pil_bench.scenario import load_scenario


def test_scenario1_over_udp_at_25hz_completes(tmp_path):
    r = run(load_scenario("scenario1"), RunOptions(link="udp", controller="fcs4", rate=25.0,
                                                    duration=30.0, out=tmp_path))
    assert r.status == "completed", r.reason
    ise = r.metrics["ise"]
    assert all(math.isfinite(ise[a]) for a in "xyz")
    assert ise["x"] < 5.0 and ise["y"] < 5.0, ise


def test_scenario2_with_the_papers_disturbances_completes(tmp_path):
    sc = load_scenario("scenario2")
    assert sc.data["wind"]["enabled"] and sc.data["attitude_disturbance"]["enabled"]
    for pset, rate in (("25hz", 25.0), ("paper", 50.0)):
        r = run(sc, RunOptions(controller="fcs4", param_set=pset, rate=rate, out=tmp_path))
        assert r.status == "completed", (pset, r.reason)
        assert r.metrics["ise"]["x"] < 10.0 and r.metrics["ise"]["y"] < 10.0, (pset, r.metrics)


def test_25hz_set_tracks_nominal_scenario2_within_centimetres(tmp_path):
    """Without noise or disturbance (the GPS still rounds positions to 1.1 and 0.75 cm) the
    25hz set tracks the figure of eight within centimetres at 25 and 50 Hz. What §4.2's gains do
    there is tests/test_fcs4_paper_gains.py's."""
    sc = load_scenario("scenario2").nominal()
    for rate in (25.0, 50.0):
        r = run(sc, RunOptions(controller="fcs4", param_set="25hz", rate=rate, out=tmp_path,
                               internals=False))
        assert r.status == "completed", (rate, r.reason)
        assert r.metrics["ise"]["x"] < 0.2 and r.metrics["ise"]["y"] < 0.2, (rate, r.metrics)


def test_takeoff_height_keeps_the_fto_from_winding_up_on_the_ground(tmp_path):
    """Scenario 1 starts on the ground, which holds the vehicle level whatever the torques: an FTO
    fed g u there reads the ground's reaction as a disturbance. With takeoff_height the FTO is
    told the torques move nothing until the vehicle has climbed 15 cm: d^_eta stays near zero
    through lift-off and the vehicle leaves the ground less tilted."""
    import numpy as np

    from pil_bench.recorder import read_steps
    sc = load_scenario("scenario1")
    peak = {}
    for h in (0.0, 0.15):
        r = run(sc, RunOptions(controller="fcs4", param_set="paper", rate=50.0, duration=6.0,
                               params={"takeoff_height": h}, out=tmp_path / str(h)))
        assert r.status == "completed", r.reason
        s = read_steps(r.run_dir)
        peak[h] = (float(np.max(np.abs(s["fcs_dhat_phi"]) + np.abs(s["fcs_dhat_theta"]))),
                   float(np.max(np.hypot(s["phi"], s["theta"]))))
    assert peak[0.0][0] > 10.0 and peak[0.15][0] < 3.0, peak
    assert peak[0.15][1] < peak[0.0][1], peak


def test_25hz_set_tracks_scenario2_within_centimetres(tmp_path):
    """The retuned 25hz set (docs/notebooks/2026-12-13-fcs4-issue5.md) with the paper's
    disturbances: x and y ISE 0.15 and 0.13 m^2 s at the scenario seed, about a tenth of the
    readings set's (1.46, 0.94), within the effort it was searched under (the IADU of FCS2's
    first default in this flight, per input). A slow attitude surface or a ringing FXESO would
    put it back near 1."""
    sc = load_scenario("scenario2")
    r = run(sc, RunOptions(controller="fcs4", out=tmp_path, internals=False))
    assert r.status == "completed", r.reason
    assert r.metrics["ise"]["x"] < 0.4 and r.metrics["ise"]["y"] < 0.4, r.metrics
    ceiling = {"u_z": 5415.0, "u_phi": 674.0, "u_theta": 656.0, "u_psi": 122.0}
    assert all(r.metrics["iadu"][u] < ceiling[u] for u in ceiling), r.metrics["iadu"]
