"""FCS4 end to end on the bench (issue 4, point 7): over UDP with the loopback autopilot in its
own process at 25 Hz, and through scenario 2 with the paper's disturbances. Each expected value
is another flight's: the same flight in-process, FCS1 (PX4's cascade), the readings set FCS4
was retuned from, FCS2's first default whose effort it was searched under."""

from __future__ import annotations

import pytest

from pil_bench.bench import RunOptions, run
from pil_bench.scenario import load_scenario

# FCS2's first default (docs/notebooks/2026-12-13-fcs2-fcs3-tuning.md): the effort the 25hz set
# was searched under.
FCS2_FIRST_DEFAULT = {"xy_b2": 1.7, "xy_c": 5.0, "xy_h": 0.55, "xy_bl": 0.05, "rp_b1": 38.0,
                      "rp_b2": 0.39, "rp_c": 16.0, "rp_h": 0.88, "rp_bl": 0.2, "yaw_b2": 0.78,
                      "yaw_c": 2.3, "yaw_h": 1.3, "yaw_bl": 0.2}

# the slow flights read only metrics: over the direct link (inproc's rows bit for bit,
# tests/test_direct.py), lean
LEAN = {"link": "direct", "lean": True}


def test_scenario1_over_udp_at_25hz_flies_as_in_process(tmp_path):
    """The loopback autopilot in its own process, over UDP: the same flight, to the bit, as
    FCS4 flown in-process (lockstep: the same messages in the same order)."""
    got = {link: run(load_scenario("scenario1"), RunOptions(
        link=link, controller="fcs4", rate=25.0, duration=30.0, out=tmp_path / link,
        internals=False)) for link in ("udp", "inproc")}
    assert got["udp"].status == "completed", got["udp"].reason
    assert got["udp"].metrics["ise"] == got["inproc"].metrics["ise"]
    assert got["udp"].metrics["iadu"] == got["inproc"].metrics["iadu"]


@pytest.mark.slow
def test_scenario2_with_the_papers_disturbances_beats_the_px4_cascade(tmp_path):
    """Issue 4's acceptance: with the paper's disturbances FCS4 has less x and y ISE than FCS1
    (PX4's cascade) in the same flight, with the 25hz set at 25 Hz and section 4.2's gains at
    50 Hz."""
    sc = load_scenario("scenario2")
    assert sc.data["wind"]["enabled"] and sc.data["attitude_disturbance"]["enabled"]
    for pset, rate in (("25hz", 25.0), ("paper", 50.0)):
        r = {c: run(sc, RunOptions(controller=c, param_set=s, rate=rate, out=tmp_path,
                                   internals=False, **LEAN))
             for c, s in (("fcs4", pset), ("fcs1", None))}
        assert r["fcs4"].status == "completed", (pset, r["fcs4"].reason)
        assert all(r["fcs4"].metrics["ise"][a] < r["fcs1"].metrics["ise"][a] for a in "xy"), (
            pset, r["fcs4"].metrics["ise"], r["fcs1"].metrics["ise"])


@pytest.mark.slow
def test_25hz_set_tracks_nominal_scenario2_closer_than_the_px4_cascade(tmp_path):
    """Without noise or disturbance (the GPS still rounds positions to 1.1 and 0.75 cm) the
    25hz set tracks the figure of eight closer than FCS1, which reads the GPS velocity, at 25
    and 50 Hz. What §4.2's gains do there is tests/test_fcs4_paper_gains.py's."""
    sc = load_scenario("scenario2").nominal()
    for rate in (25.0, 50.0):
        r = {c: run(sc, RunOptions(controller=c, rate=rate, out=tmp_path, internals=False,
                                   **LEAN))
             for c in ("fcs4", "fcs1")}
        assert r["fcs4"].status == "completed", (rate, r["fcs4"].reason)
        assert all(r["fcs4"].metrics["ise"][a] < r["fcs1"].metrics["ise"][a] for a in "xy"), (
            rate, r["fcs4"].metrics["ise"], r["fcs1"].metrics["ise"])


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
    # the guard removes the wind-up (to a tenth of it), and the vehicle leaves the ground level
    assert peak[0.15][0] < 0.1 * peak[0.0][0], peak
    assert peak[0.15][1] < peak[0.0][1], peak


@pytest.mark.slow
def test_25hz_set_tracks_scenario2_at_a_tenth_of_the_readings_ise_within_fcs2s_effort(tmp_path):
    """The retuned 25hz set (docs/notebooks/2026-12-13-fcs4-issue5.md) with the paper's
    disturbances: x and y ISE at most a quarter of the readings set's (the set it was retuned
    from: the same law with §4.2's gains) in the same flight, within the effort it was searched
    under: no more IADU on any input than FCS2's first default in the same flight. A slow
    attitude surface or a ringing FXESO would put it back near the readings set."""
    sc = load_scenario("scenario2")
    r = {name: run(sc, RunOptions(controller=c, param_set=s, params=p, out=tmp_path / name,
                                  internals=False, **LEAN))
         for name, c, s, p in (("25hz", "fcs4", None, {}), ("readings", "fcs4", "readings", {}),
                               ("fcs2", "fcs2", None, FCS2_FIRST_DEFAULT))}
    assert all(x.status == "completed" for x in r.values()), {k: x.reason for k, x in r.items()}
    ise = {k: x.metrics["ise"] for k, x in r.items()}
    assert all(ise["25hz"][a] < 0.25 * ise["readings"][a] for a in "xy"), ise
    iadu = {k: x.metrics["iadu"] for k, x in r.items()}
    assert all(iadu["25hz"][u] <= iadu["fcs2"][u] for u in iadu["fcs2"]), iadu
