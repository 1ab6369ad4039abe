"""ISE and IADU against hand-computed signals; the study's report (pil_bench/studies/tsmbaadc)
judged from stored runs into tables.json, checked as data against the runs' own figures and hand
computations; report.md is that data rendered, and nothing else."""

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import default_signals
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pil_bench.bench import RunOptions, run
from pil_bench.errors import BenchError
from pil_bench.metrics import band_gain, iadu, ise
from pil_bench.runs import RunData, load_run
from pil_bench.scenario import load_scenario
from pil_bench.studies.tsmbaadc import judge, paper, plan, render
from pil_bench.studies.tsmbaadc.report import build_report


def test_ise_of_known_signals():
    t = np.linspace(0.0, 2.0, 2001)
    assert ise(t, np.full_like(t, 3.0)) == pytest.approx(18.0)  # 3^2 * 2
    assert ise(t, t) == pytest.approx(8.0 / 3.0, rel=1e-6)  # int_0^2 t^2 dt
    assert ise(t, np.sin(np.pi * t)) == pytest.approx(1.0, rel=1e-6)  # two half periods


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.floats(0.001, 1.0), st.floats(-1e3, 1e3)), min_size=1, max_size=60))
def test_ise_is_scipys_trapezoid_bit_for_bit(samples):
    """ise integrates with numpy's trapezoid, so a run never imports scipy.integrate; its numbers
    are scipy's trapezoid's exactly (run.json's metrics stay those of earlier runs)."""
    from scipy.integrate import trapezoid

    t = np.cumsum([dt for dt, _ in samples])
    e = np.array([v for _, v in samples])
    assert ise(t, e).hex() == float(trapezoid(e ** 2, t)).hex()


def test_iadu_of_known_signals():
    assert iadu(np.array([0.0, 1.0, 3.0, 2.0, 2.0])) == pytest.approx(4.0)
    t = np.linspace(0.0, 1.0, 1001)
    assert iadu(np.sin(2 * np.pi * t)) == pytest.approx(4.0, rel=1e-5)  # total variation
    assert iadu(np.array([5.0])) == 0.0


def _white_broadband() -> float:
    """The RMS of what the fs/20 low-pass (2nd-order Butterworth, zero phase: |H|^2) removes
    from unit white noise, from the filter's frequency response: sqrt(mean (1 - |H|^2)^2)."""
    from scipy.signal import butter, freqz

    _, h = freqz(*butter(2, 0.1), worN=1 << 14)
    return float(np.sqrt(np.mean((1.0 - np.abs(h) ** 2) ** 2)))


def test_chatter_criterion_on_signals_of_known_construction():
    """smooth + noise: not chattering, its noise all broadband; period-2 switching of amplitude
    a: a switching part of a, chattering from a thousandth of the authority up; both at once:
    each part its own; a constant, or one with float round-off on it: defined, not chattering.
    The expected values are the construction's (a, sigma through the low-pass's response)."""
    from pil_bench.metrics import SWITCHING_FLOOR, chatter

    rng = np.random.default_rng(4)
    t = np.arange(0.0, 100.0, 0.04)
    smooth = 20.0 + 2.0 * np.sin(0.5 * t) + 0.5 * np.sin(2.1 * t)  # below fs/20 = 1.25 Hz
    alternation = np.where(np.arange(t.size) % 2 == 0, 1.0, -1.0)
    authority = 50.0
    for sigma in (0.01, 0.1, 1.0):
        noise = sigma * rng.standard_normal(t.size)
        for name, u in (("white", smooth + noise),
                        ("through a derivative", smooth + np.diff(noise, prepend=0.0))):
            got = chatter(u, authority)
            # the largest of the bins searched: 2.03 at most over 1000 draws of either noise
            assert not got["chattering"] and got["line_ratio"] < 2.2, (name, sigma, got)
        got = chatter(smooth + noise, authority)
        assert got["broadband"] * authority == pytest.approx(sigma * _white_broadband(),
                                                             rel=0.05, abs=2e-3)
    for a in (0.02, 0.2, 2.0):
        got = chatter(smooth + a * alternation, authority)
        assert got["switching"] * authority == pytest.approx(a, rel=1e-3)
        assert got["chattering"] == (a >= SWITCHING_FLOOR * authority)  # 0.05 N here
        # the smooth part leaves 0.5 (1 - |H|^2) / sqrt 2 = 1.8e-3 above fs/20 at 0.33 Hz; the
        # switching leaks a few per cent of itself at most into the broadband part (the parts
        # are amplitudes: an error e in the line's power a^2 leaves sqrt(e) a)
        assert got["broadband"] * authority < 3e-3 + 0.05 * a
    # both: a switching of a under white noise of 2a
    a, sigma = 0.1, 0.2
    got = chatter(smooth + a * alternation + sigma * rng.standard_normal(t.size), authority)
    assert got["chattering"] and got["switching"] * authority == pytest.approx(a, rel=0.1)
    assert got["broadband"] * authority == pytest.approx(sigma * _white_broadband(), rel=0.1)
    # a switching that slips its phase now and then is still one
    slips = alternation * np.where((np.arange(t.size) // 250) % 2 == 0, 1.0, -1.0)
    assert chatter(smooth + a * slips, authority)["switching"] * authority == pytest.approx(
        a, rel=0.1)
    # a limit cycle of another period is switching too, its part the cycle's RMS: period 4 as
    # FCS3's u_psi flies it with the sensors off (+-0.29, +-0.13 N m), period 3, and period 7,
    # whose lines fall between the spectrum's bins
    for cycle in ([0.29, 0.13, -0.29, -0.13], [0.2, -0.1, -0.1],
                  [0.3, -0.1, 0.05, -0.2, 0.1, -0.25, 0.1]):
        cycle = np.asarray(cycle) - np.mean(cycle)
        u = smooth + np.resize(cycle, t.size)
        for noisy in (u, u + 0.05 * rng.standard_normal(t.size)):
            got = chatter(noisy, authority)
            assert got["chattering"] and got["switching"] * authority == pytest.approx(
                np.sqrt(np.mean(cycle ** 2)), rel=0.05), (cycle, got)
    # near-constant
    assert chatter(np.full(t.size, 3.0), authority) == {
        "switching": 0.0, "broadband": 0.0, "line_ratio": 0.0, "chattering": False}
    got = chatter(3.0 + 1e-12 * rng.standard_normal(t.size), authority)
    assert not got["chattering"] and got["switching"] < 1e-12 and got["broadband"] < 1e-12
    got = chatter(3.0 + 1e-4 * alternation, 1.0)  # a tenth of the floor
    assert got["switching"] == pytest.approx(1e-4, rel=1e-6) and not got["chattering"]
    assert all(np.isnan(chatter(smooth[:40], authority)[k]) for k in ("switching", "broadband"))


def test_chatter_spectrum_is_scipys_welch_and_rows_are_chatter_each():
    """chatter's spectrum, its segments taken all at once, is scipy.signal.welch's with chatter's
    settings, for any length (segments that end short of the signal included); chatters of a
    stack of signals gives chatter of each (the short, non-finite and constant ones too)."""
    from scipy.signal import welch

    from pil_bench.metrics import CHATTER_SEGMENT, _spectrum, chatter, chatters

    rng = np.random.default_rng(11)
    for n in (64, 65, 80, 81, 100, 1500, 1517):
        x = rng.standard_normal((3, n)).cumsum(axis=1)
        _, p = welch(x, 1.0, window="hann", nperseg=CHATTER_SEGMENT, detrend="linear",
                     scaling="density", axis=-1)
        assert _spectrum(x) == pytest.approx(p, rel=1e-12, abs=0.0)
        assert _spectrum(x[0]) == pytest.approx(p[0], rel=1e-12, abs=0.0)
    t = np.arange(1500) * 0.04
    us = np.stack([np.sin(t) + 0.1 * rng.standard_normal(t.size),
                   np.where(np.arange(t.size) % 2 == 0, 0.3, -0.3) + np.cos(0.3 * t),
                   np.full(t.size, 2.0), np.where(t > 30.0, np.nan, t)])
    got = chatters(us, [1.0, 2.0, 3.0, 4.0])
    for u, a, parts in zip(us, [1.0, 2.0, 3.0, 4.0], got):
        want = chatter(u, a)
        assert parts.keys() == want.keys()
        assert parts == pytest.approx(want, rel=1e-12, nan_ok=True)
    short = chatters(us[:, :40], [1.0] * 4)
    assert all(np.isnan(p["switching"]) and not p["chattering"] for p in short)


def test_a_sign_of_noise_is_broadband_not_a_line():
    """A sign() of white noise switches at random, not every other sample: its spectrum is flat,
    so all of it is in the broadband part (sign(x) has unit RMS)."""
    from pil_bench.metrics import chatter

    u = 0.3 * np.sign(np.random.default_rng(8).standard_normal(2500))
    got = chatter(u, 1.0)
    assert not got["chattering"]
    assert got["broadband"] == pytest.approx(0.3 * _white_broadband(), rel=0.05)


def _resonance(fs, f0=0.7, zeta=0.2):
    """A unit-DC-gain resonance at f0 (peak about 1/(2 zeta)), discretised at fs."""
    from scipy import signal

    w0 = 2 * np.pi * f0
    return signal.bilinear([w0 * w0], [1.0, 2 * zeta * w0, w0 * w0], fs)


def test_band_gain_recovers_a_known_filter():
    """White noise through a known resonance: the band gains are |H| averaged over the same
    Welch bins, the coherence near 1; output noise uncorrelated with u leaves the H1 gain where
    the coherence stays fair, and lowers the coherence; bad input names the problem."""
    from scipy import signal

    fs, bands = 25.0, [(0.05, 0.2), (0.2, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 5.0)]
    rng = np.random.default_rng(3)
    u = rng.standard_normal(20000)
    b, a = _resonance(fs)
    y = signal.lfilter(b, a, u)
    f = np.fft.rfftfreq(256, 1 / fs)
    h = np.abs(signal.freqz(b, a, worN=f, fs=fs)[1])
    exact = [h[(f >= lo) & (f < hi)].mean() for lo, hi in bands]
    got = band_gain(u, y, fs, bands)
    assert max(exact) > 1.5  # a peak above 1 is in the test
    assert [g for g, _ in got] == pytest.approx(exact, rel=0.08)
    assert all(k > 0.9 for _, k in got)
    noisy = band_gain(u, y + 0.5 * rng.standard_normal(u.size), fs, bands)
    # where the coherence is tiny the magnitude of the noisy cross-spectrum is biased upwards
    assert [g for g, _ in noisy[:4]] == pytest.approx(exact[:4], rel=0.15)
    assert all(k < kk for (_, k), (_, kk) in zip(noisy, got)) and noisy[-1][1] < 0.5
    assert all(np.isnan(v) for v in band_gain(u, y, fs, [(0.01, 0.05)])[0])  # no bin there
    with pytest.raises(ValueError, match="one length"):
        band_gain(u, y[:-1], fs, bands)
    with pytest.raises(ValueError, match="fs/2"):
        band_gain(u, y, fs, [(1.0, 13.0)])
    with pytest.raises(ValueError, match="64 samples"):
        band_gain(u[:10], y[:10], fs, bands)


def test_explain_paths_measure_how_a_sensor_error_reaches_the_vehicle():
    """Hand-built pairs of flights, as flown and with the position error off: FCS4's position
    moves by the error through a resonance (peak ~1.7), FCS2's by a tenth of it. The data's
    gains are those of the filters, its ISE that of the difference; the peak and the
    amplification are named; a flight whose difference is not a response to the error is named
    as such."""
    from scipy import signal

    fs = 25.0
    t = np.arange(0, 100, 1 / fs)
    rng = np.random.default_rng(5)
    err = 0.02 * rng.standard_normal((2, t.size))
    b, a = _resonance(fs)

    def flight(controller, variant, caused):
        ref = np.sin(0.2 * t)
        cols = {"t": t, "x": ref + caused[0], "y": ref + caused[1], "ref_x": ref, "ref_y": ref,
                "pos_err_x": err[0], "pos_err_y": err[1]}
        return RunData(Path("."), {"controller": {"name": controller, "param_set": "default"},
                                   "status": "completed", "rate_hz": fs,
                                   "scenario": {"name": "scenario2", "variant": variant}}, cols)

    resonant = signal.lfilter(b, a, err, axis=1)
    zero = np.zeros_like(err)
    main = {"fcs4": flight("fcs4", None, resonant), "fcs2": flight("fcs2", None, 0.1 * err),
            # a flight that parts from its twin: what differs is not the error's response
            "fcs1": flight("fcs1", None, 0.05 * rng.standard_normal(err.shape))}
    off = {c: flight(c, "-sensors.position", zero) for c in main}
    data = judge._explain_paths(main, {None: main, "-sensors.position": off},
                                ["fcs4", "fcs2", "fcs1"])
    paths = data["paths"]["sensors.position"]
    for c, caused in (("fcs4", resonant), ("fcs2", 0.1 * err)):
        assert [paths[c][a]["ise"] for a in "xy"] == pytest.approx(
            [ise(t, caused[0]), ise(t, caused[1])])
    p4 = paths["fcs4"]["x"]["bands"]
    assert p4[2][0] == pytest.approx(1.5, rel=0.2) and all(k > 0.9 for _, k in p4)
    assert all(g == pytest.approx(0.1, rel=0.05) for g, _ in paths["fcs2"]["y"]["bands"])
    summary = data["path_summary"]["sensors.position"]
    assert summary["peaks"]["fcs4"]["gain"] == pytest.approx(1.7, abs=0.1)
    assert summary["peaks"]["fcs2"]["gain"] == pytest.approx(0.1, rel=0.1)
    assert summary["amplifies"]  # a gain above 1 in m per m
    assert "fcs1" not in summary["peaks"]
    assert summary["apart"]["fcs1"] == {"coherent": 0, "cells": 8}
    assert "wind" not in data["paths"]  # not switched off, not measured
    short = {c: RunData(r.dir, r.info, {k: v[:50] for k, v in r.cols.items()})
             for c, r in main.items()}
    data = judge._explain_paths(short, {None: short, "-sensors.position": off}, ["fcs4"])
    assert data["paths"]["sensors.position"]["fcs4"] == {"x": None, "y": None}


def test_rotor_authority_by_hand():
    """Eqs. (12)-(13) at the rotor limits, PX4 quad-X: all four at Omega_max for u_z, two
    against two for each torque."""
    import tomllib

    from pil_bench.plant import PlantParams, authority

    vehicle = tomllib.loads(load_scenario("scenario1").vehicle_path.read_text())
    p = PlantParams.from_vehicle(vehicle)
    w2 = p.omega_max ** 2
    assert authority(p) == pytest.approx((4 * p.ct * w2, 2 * p.arm * p.ct * w2,
                                          2 * p.arm * p.ct * w2, 2 * p.cd * w2))


@pytest.fixture(scope="module")
def small_runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    sc = load_scenario("scenario2")
    return [run(sc, RunOptions(controller=c, duration=20.0, out=out)).run_dir
            for c in ("fcs1", "fcs2", "fcs3")]


def test_report_refuses_one_comparison_of_runs_flown_differently(small_runs, tmp_path):
    """FCS4 flown 3 s with a --set beside the 20 s runs is another flight, not a rival: the
    report names both kinds and their folders, one line, and writes no report (before, it judged
    FCS4's 3 s ISE against the others' 20 s)."""
    sc = load_scenario("scenario2", {"wind.w20": 20.0})
    short = run(sc, RunOptions(controller="fcs4", duration=3.0, out=tmp_path / "runs",
                               link="direct")).run_dir
    code = "import sys; from pil_bench.cli import report_main; sys.exit(report_main(sys.argv[1:]))"
    done = subprocess.run([sys.executable, "-c", code, *map(str, small_runs), str(short),
                           "--out", str(tmp_path / "report"), "--no-figures"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 2, done.stderr
    line = done.stderr.strip().splitlines()[-1]
    assert line.startswith("pil-report: scenario2 at 25 Hz: runs flown differently (20 s, "
                           "firmware python: ")
    assert (f"3 s, --set wind.w20=20.0, firmware python: {short.name}); give the report runs "
            f"flown alike") in line
    assert not (tmp_path / "report" / "report.md").exists()


def test_report_refuses_one_comparison_flown_on_two_firmwares(small_runs, tmp_path):
    """FCS4 flown by the C firmware on this host (float32, over UDP) beside FCS1-FCS3 flown by
    pil-fw's Python is a comparison of firmwares as well as of controllers: refused, each
    firmware named with its folders, as run.json's firmware.impl names it."""
    from test_firmware_link import require

    require("gcc")
    c_run = run(load_scenario("scenario2"), RunOptions(controller="fcs4", duration=20.0,
                                                       firmware="c", link="udp",
                                                       out=tmp_path / "runs")).run_dir
    assert json.loads((c_run / "run.json").read_text())["firmware"]["impl"] == "c-host"
    names = ", ".join(d.name for d in small_runs)
    with pytest.raises(BenchError) as err:
        build_report([*small_runs, c_run], tmp_path / "report", draw=False)
    assert str(err.value) == (f"scenario2 at 25 Hz: runs flown differently (20 s, firmware "
                              f"python: {names}; 20 s, firmware c-host: {c_run.name}); give "
                              f"the report runs flown alike")


def test_the_tables_seed_is_the_one_with_the_most_controllers(tmp_path):
    """FCS2 alone at seed 11, flown first, then FCS1 and FCS2 at the scenario's seed: the tables
    are the two's, and seed 11 is the one left out (before, the tables were FCS2's alone, the
    first seed flown, and the report said the two's seed lacked a controller of seed 11's)."""
    sc = load_scenario("scenario2")
    fly = [(c, s) for c, s in (("fcs2", 11), ("fcs1", None), ("fcs2", None))]
    dirs = [run(sc, RunOptions(controller=c, duration=20.0, seed=s, out=tmp_path / "runs",
                               link="direct")).run_dir for c, s in fly]
    build_report(dirs, tmp_path / "report", draw=False)
    g = _tables(tmp_path / "report")["scenario2-25hz"]
    assert g["seed"] == sc.data["seed"] != 11 and sorted(g["runs"]) == ["fcs1", "fcs2"]
    assert g["over_seeds"]["left_out"] == [11]
    assert "left out: 11." in (tmp_path / "report" / "report.md").read_text()


def _tables(folder: Path) -> dict:
    return json.loads((folder / "tables.json").read_text())


def test_report_judges_stored_runs_into_data(small_runs, tmp_path):
    """Each controller's figures are its run's; the paper's are Table 5's (typed here from the
    paper); each figure far from the paper's has its reason; report.md is tables.json
    rendered."""
    report = build_report(small_runs, tmp_path / "report")
    tables = _tables(tmp_path / "report")
    assert list(tables) == ["scenario2-25hz"]
    g = tables["scenario2-25hz"]
    info = {c: json.loads((d / "run.json").read_text()) for c, d in
            zip(("fcs1", "fcs2", "fcs3"), small_runs)}
    for c in info:
        assert g["ise"][c] == info[c]["metrics"]["ise"]
        assert g["iadu"][c] == pytest.approx(info[c]["metrics"]["iadu"], rel=1e-12)
        assert g["runs"][c]["folder"] == small_runs[list(info).index(c)].name
        assert g["param_sets"][c] == info[c]["controller"]["reported"]["identity"]["param_set"]
        # how it was flown, stated: seed, link, pacing and rate as run.json has them
        assert [g["runs"][c][k] for k in ("seed", "link", "pace", "rate_hz")] == [
            info[c]["seed"], info[c]["link"]["transport"], info[c]["link"]["pace"],
            info[c]["rate_hz"]] == [2, "inproc", "lockstep", 25.0]
        assert g["runs"][c]["firmware"] == info[c]["firmware"]["impl"] == "python"
    assert g["best_ise"]["x"] == min(info, key=lambda c: info[c]["metrics"]["ise"]["x"])
    assert g["paper"]["ise_table"] == 5
    assert g["paper"]["ise"]["fcs1"] == [50.41, 15.20, 10.83]  # Table 5
    # far below the paper's 8.12, FCS2's x ISE: these runs flew 20 s of scenario 2's 100
    beyond = {(r["controller"], r["figure"]): r for r in g["beyond_paper"]}
    ratio = info["fcs2"]["metrics"]["ise"]["x"] / 8.12
    assert ratio < 1 / 3 and beyond["fcs2", "ISE x"]["ratio"] == pytest.approx(ratio)
    assert beyond["fcs2", "ISE x"]["reason"] == beyond["fcs1", "ISE x"]["reason"] == "shortened"
    assert "the run was flown for 20 s, less than its scenario's" in report.read_text()
    assert not g["claims"].get("smallest_ise_x") and "smallest_ise_x" not in g["claims"]  # no FCS4
    assert g["figures"] == [name for name in g["figures"]
                            if (tmp_path / "report" / "figures-scenario2-25hz" / name).is_file()]
    assert {"trajectory_3d.png", "positions.png", "controls.png", "wind.png"} <= set(g["figures"])
    assert report.read_text() == render.report(tables, "pil-bench comparison: scenario2",
                                               [d.name for d in small_runs])


@pytest.mark.slow
def test_pil_report_cli(small_runs, tmp_path):
    """pil-report as a command: one run folder (its tables alone, --no-figures), a folder of run
    folders, the same report read and drawn in two processes (--jobs 2), and exit status 2 for
    a folder holding no run."""
    code = ("import sys; from pil_bench.cli import report_main; "
            "sys.exit(report_main(sys.argv[1:]))")
    out = subprocess.run([sys.executable, "-c", code, str(small_runs[0]), "--no-figures",
                          "--out", str(tmp_path / "r")], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert list(_tables(tmp_path / "r")["scenario2-25hz"]["runs"]) == ["fcs1"]
    # a folder holding run folders (as pil-compare leaves them): every run under it
    out = subprocess.run([sys.executable, "-c", code, str(small_runs[0].parent),
                          "--out", str(tmp_path / "all")], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert sorted(_tables(tmp_path / "all")["scenario2-25hz"]["folders"]) == sorted(
        d.name for d in small_runs)
    # the runs read and the figures drawn in two processes: the same report
    out = subprocess.run([sys.executable, "-c", code, str(small_runs[0].parent),
                          "--jobs", "2", "--out", str(tmp_path / "two")], capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "two" / "report.md").read_text() == (
        tmp_path / "all" / "report.md").read_text()
    assert (sorted(p.name for p in (tmp_path / "two").glob("figures-*/*.png"))
            == sorted(p.name for p in (tmp_path / "all").glob("figures-*/*.png")))
    bad = subprocess.run([sys.executable, "-c", code, str(tmp_path)],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "not a run folder" in bad.stderr


def _fake_run(controller, status="completed", variant=None, effort=1.0, chatter=0.0,
              overrides=None, seed=2, rate=25.0, duration=20.0, **ise):
    """A stored run as the report sees it: ISE as given, a smooth wrench of total variation
    proportional to ``effort`` on every input, plus a period-2 alternation of ``chatter``."""
    import tomllib

    vehicle = tomllib.loads(load_scenario("scenario2").vehicle_path.read_text())
    t = np.arange(0, duration, 0.04)
    u = effort * np.sin(0.5 * t) + chatter * np.where(np.arange(t.size) % 2 == 0, 1.0, -1.0)
    return RunData(Path(f"{controller}-{seed}-{variant}"), {
        "controller": {"name": controller, "param_set": "default", "overrides": overrides or {}},
        "status": status, "metrics": {"ise": ise},
        "scenario": {"name": "scenario2", "variant": variant},
        "vehicle": {"resolved": vehicle}, "rate_hz": rate, "seed": seed},
        {"t": t, **{n: u for n in ("u_z", "u_phi", "u_theta", "u_psi")}})


def test_a_figure_far_from_the_papers_has_its_reason():
    """Scenario 2's printed ISE (Table 5: FCS2's x 8.12): FCS2 at 1.0 over the whole flight is
    the GPS-velocity floor; the same run flown 20 s of the scenario's 100 is shortened."""
    printed = paper.printed("scenario2")
    whole = _fake_run("fcs2", x=1.0, y=1.0, z=1.0)
    short = _fake_run("fcs2", x=1.0, y=1.0, z=1.0)
    short.info["duration_s"], short.info["scenario"]["resolved"] = 20.0, {"duration": 100.0}
    reasons = [{r["figure"]: r["reason"] for r in judge.beyond_paper(
        ["fcs2"], {"fcs2": run}, printed, {})} for run in (whole, short)]
    assert reasons[0]["ISE x"] == "unstated_floor_gps" and reasons[1]["ISE x"] == "shortened"


def test_claims_over_seeds_are_counted_seed_by_seed():
    """Each seed's claims are judged as the single-seed table judges them; the ISE means and
    ranges are those of the runs; a seed missing a controller is left out, by name."""
    runs = [_fake_run("fcs4", x=1.0, y=1.0, z=5.0, seed=2), _fake_run("fcs2", x=2.0, y=0.5, z=4.0),
            _fake_run("fcs4", x=1.0, y=3.0, z=5.0, seed=11),
            _fake_run("fcs2", "diverged", x=0.1, y=0.1, z=0.1, seed=11),
            _fake_run("fcs4", x=3.0, y=3.0, z=3.0, seed=12),
            _fake_run("fcs2", x=2.0, y=2.0, z=2.0, seed=12),
            _fake_run("fcs4", x=0.1, y=0.1, z=0.1, seed=13)]  # no FCS2 at seed 13
    seeds = judge.split_seeds(runs)
    assert list(seeds) == [2, 11, 12, 13]
    data = judge.over_seeds(seeds)
    assert data["seeds"] == [2, 11, 12]
    # x: FCS4 below FCS2 at 2; FCS2 lost at 11 (a lost run wins nothing); FCS4 above at 12
    assert data["held_at"]["smallest_ise_x"] == [2, 11]
    assert data["held_at"]["smallest_ise_y"] == [11]
    assert data["held_at"]["smallest_ise_z"] == [11]
    assert data["mean"]["fcs4"]["x"] == pytest.approx(5 / 3)
    assert data["mean"]["fcs2"]["y"] == pytest.approx(2.6 / 3)
    assert data["range"]["fcs2"]["x"] == [0.1, 2.0]
    # FCS2 lost a flight: its mean is there and ranks no one, so FCS4's has none to beat
    assert data["not_completed"] == {"fcs2": [11], "fcs4": []}
    assert data["best_mean"] == {"x": None, "y": None, "z": None}
    assert data["left_out"] == [13]
    assert data["paired"] == {}  # FCS2 lost a flight: no paired comparison with it
    # paired over seeds: lower at every one of six seeds is the exact one-sided p of 1/2^6
    got = judge._paired([1.0, 2.0, 3.0, 4.0, 5.0, 6.0], [2.0, 3.0, 4.0, 5.0, 6.0, 7.5], "fcs2")
    assert (got["fcs4_lower_at"], got["seeds"], got["lower"]) == (6, 6, "FCS4")
    assert got["p_value"] == pytest.approx(1 / 64)
    assert (got["ratio_min"], got["ratio_max"]) == pytest.approx((0.5, 5 / 6))
    # differences +1, +2, -3: W+ = 1 + 2 = 3, reached or passed by 5 of the 8 sign patterns
    got = judge._paired([2.0, 3.0, 1.0], [1.0, 1.0, 4.0], "fcs2")
    assert (got["lower"], got["p_value"]) == ("fcs2", pytest.approx(5 / 8))
    with pytest.raises(BenchError, match="seed 2: two runs of fcs4"):
        judge.split_seeds(runs + [_fake_run("fcs4", x=1.0, y=1.0, z=1.0, seed=2)])


def test_each_group_judges_the_claims_it_can_and_counts_them_over_seeds():
    """Per (scenario, rate) group each claim's verdict at the seed of its tables and its count
    over seeds; a claim no run of the group can judge is not there (no FCS3: no IADU ordering,
    no FCS3 chatter); the first seed's claims, judged once, count the same over seeds."""
    at25 = [_fake_run("fcs4", x=1.0, y=1.0, z=5.0), _fake_run("fcs2", x=2.0, y=2.0, z=4.0),
            _fake_run("fcs4", x=1.0, y=3.0, z=5.0, seed=11),
            _fake_run("fcs2", x=2.0, y=2.0, z=4.0, seed=11)]
    at50 = [_fake_run("fcs4", x=3.0, y=1.0, z=1.0, rate=50.0),
            _fake_run("fcs2", x=1.0, y=2.0, z=2.0, rate=50.0)]
    seeds = judge.split_seeds(at25)
    g25 = judge.group(seeds[2], (), seeds)
    assert g25["claims"] == {"smallest_ise_x": True, "smallest_ise_y": True,
                             "smallest_ise_z": False, "chattering_free": True}
    assert g25["over_seeds"]["held_at"] == judge.over_seeds(seeds)["held_at"] == {
        "smallest_ise_x": [2, 11], "smallest_ise_y": [2], "smallest_ise_z": [],
        "chattering_free": [2, 11]}
    assert g25["evidence"]["smallest_ise_z"]["values"] == {"fcs2": 4.0, "fcs4": 5.0}
    assert g25["evidence"]["smallest_ise_z"]["rival_iadu_ratio"] == pytest.approx(
        {u: 1.0 for u in ("u_z", "u_phi", "u_theta", "u_psi")})  # the same effort
    g50 = judge.group(at50, (), judge.split_seeds(at50))
    assert (g50["claims"]["smallest_ise_x"], g50["claims"]["smallest_ise_y"]) == (False, True)
    assert g50["over_seeds"] == {} and g50["with_sources_off"] == {}
    assert g50["param_sets"] == {"fcs2": "default", "fcs4": "default"}
    lost = judge.group([_fake_run("fcs4", "diverged", x=0.1, y=0.1, z=0.1),
                        _fake_run("fcs2", x=1.0, y=1.0, z=1.0)])
    assert not lost["claims"]["smallest_ise_x"]  # a lost run beats no one
    assert lost["evidence"]["smallest_ise_x"]["status"] == "diverged"
    assert lost["best_ise"] == {"x": "fcs2", "y": "fcs2", "z": "fcs2"}
    # FCS4 flown alone is the smallest of one: no "smallest ISE" claim, held or not
    alone = judge.group([_fake_run("fcs4", x=1.0, y=1.0, z=1.0)])
    assert alone["claims"] == {"chattering_free": True}
    assert not any(k.startswith("smallest") for k in alone["evidence"])


def test_a_claim_is_judged_only_on_flights_that_say_something_of_their_controllers():
    """An interrupted (or failed, or crashed) flight judges nothing: FCS4 beside an FCS2 stopped
    by Ctrl-C after a few steps has no smallest-ISE verdict (before: held, against those few
    steps' ISE); beside a diverged FCS2 it holds (a lost run beats no one). The IADU ordering
    needs FCS4, FCS2 and FCS3 completed; a chattering claim, a signal long enough for
    metrics.chatter's two segments (2 x 60 samples). Over seeds, a claim counts at the seeds
    that judge it."""
    fcs4 = _fake_run("fcs4", x=1.0, y=1.0, z=1.0)
    beside_stopped = judge.group([fcs4, _fake_run("fcs2", "interrupted", x=0.1, y=0.1, z=0.1)])
    assert beside_stopped["claims"] == {"chattering_free": True}
    beside_lost = judge.group([fcs4, _fake_run("fcs2", "diverged", x=0.1, y=0.1, z=0.1)])
    assert [beside_lost["claims"][f"smallest_ise_{a}"] for a in "xyz"] == [True] * 3
    three = judge.group([fcs4, _fake_run("fcs2", x=2.0, y=2.0, z=2.0, effort=2.0),
                         _fake_run("fcs3", "failed", x=3.0, y=3.0, z=3.0, effort=3.0)])
    assert not any(k.startswith("iadu_order") or k == "fcs3_chatters" for k in three["claims"])
    assert three["claims"]["smallest_ise_x"] is True
    short = judge.group([_fake_run("fcs4", x=1.0, y=1.0, z=1.0, duration=4.0),
                         _fake_run("fcs3", x=2.0, y=2.0, z=2.0, duration=4.0, chatter=0.5)])
    assert set(short["claims"]) == {"smallest_ise_x", "smallest_ise_y", "smallest_ise_z"}
    seeds = judge.split_seeds([fcs4, _fake_run("fcs2", x=2.0, y=2.0, z=2.0),
                               _fake_run("fcs4", x=1.0, y=1.0, z=1.0, seed=11),
                               _fake_run("fcs2", "interrupted", x=0.1, y=0.1, z=0.1, seed=11)])
    over = judge.over_seeds(seeds)
    assert over["judged_at"]["smallest_ise_x"] == over["held_at"]["smallest_ise_x"] == [2]
    assert over["judged_at"]["chattering_free"] == [2, 11]
    # FCS2 interrupted at seed 11: no mean of another to rank FCS4's against
    text = render.group(judge.group(seeds[2], (), seeds))
    assert "The claims over 2 seeds" in text and "On the means" not in text
    assert ("The same controllers, sets, duration, --set values, firmware and rate flown at "
            "each seed") in text
    # one seed of two with every controller: no counts over seeds, the other named
    one = judge.split_seeds([fcs4, _fake_run("fcs2", x=2.0, y=2.0, z=2.0),
                             _fake_run("fcs4", x=1.0, y=1.0, z=1.0, seed=11)])
    text = render.group(judge.group(one[2], (), one))
    assert "The claims over" not in text and "left out: 11." in text
    # FCS4 alone: nothing in bold, no best
    alone = judge.group([fcs4])
    assert alone["best_ise"] == {"x": None, "y": None, "z": None}
    assert not re.search(r"\*\*[0-9]", render.group(alone))
    # FCS4 flown only with everything off, beside FCS2 as written: said, not silently dropped
    g = judge.group([_fake_run("fcs2", x=2.0, y=2.0, z=2.0)],
                    [_fake_run("fcs4", variant="nominal", x=1.0, y=1.0, z=1.0)])
    assert "does not use: FCS 4 (proposed) (everything (`--nominal`) off)." in render.group(g)
    # nothing to judge (no FCS4, no FCS3): the section says so, not an empty table
    none = judge.group([_fake_run("fcs1", x=1.0, y=1.0, z=1.0),
                        _fake_run("fcs2", x=1.0, y=1.0, z=1.0)])
    assert none["claims"] == {} and "None can be judged from these flights" in render.group(none)


def test_sources_off_plan_flies_fcs4_and_whoever_beat_it():
    """On x or y (z is not asked of FCS4), on the IADU ordering FCS4 < FCS2 < FCS3 (then FCS2
    and FCS3), or on FCS4's chatter (then FCS4 alone); [] when every claim about FCS4 holds."""
    def fly(*runs):
        return plan.sources_off_plan(list(runs))

    f4 = _fake_run("fcs4", x=1.0, y=1.0, z=9.0)
    f2, f3 = _fake_run("fcs2", effort=2.0, x=2.0, y=2.0), _fake_run("fcs3", effort=3.0, x=2, y=2)
    assert fly(f4, f2, f3, _fake_run("fcs1", x=2.0, y=2.0, z=1.0)) == []
    assert fly(f4, _fake_run("fcs1", x=2.0, y=0.8), _fake_run("fcs2", x=0.9, y=0.7)) \
        == ["fcs4", "fcs2"]
    assert fly(f4, _fake_run("fcs1", x=2.0, y=0.5), _fake_run("fcs2", x=0.9, y=3.0)) \
        == ["fcs4", "fcs1", "fcs2"]
    assert fly(f4, _fake_run("fcs2", "diverged", x=0.1, y=0.1)) == []  # a lost run wins nothing
    assert fly(_fake_run("fcs4", "diverged", x=0.1, y=0.1), _fake_run("fcs3", x=5.0, y=5.0)) \
        == ["fcs4", "fcs3"]
    assert fly(_fake_run("fcs1", x=1.0, y=1.0)) == []  # no FCS4, no claim to explain
    assert fly(f4, _fake_run("fcs2", x=0.1, y=0.1, variant="-wind")) == []  # variants aside
    assert fly(f4, _fake_run("fcs2", effort=0.5, x=2, y=2), f3) == ["fcs4", "fcs2", "fcs3"]
    f2, f3 = _fake_run("fcs2", effort=4.0, x=2, y=2), _fake_run("fcs3", effort=6.0, x=2, y=2)
    assert fly(_fake_run("fcs4", chatter=0.015, x=1.0, y=1.0), f2, f3) == ["fcs4"]
    # a flight with parameters over the set is beside the comparison, as a variant is
    assert fly(f4, _fake_run("fcs2", x=0.1, y=0.1, overrides={"k": 1.0})) == []


def test_the_flights_beside_a_group_are_planned_where_fcs4_loses_on_x_or_y():
    """Where FCS4 loses on x or y: every source off in turn and all of them for the sources-off
    plan, FCS4 with each reading, FCS4 and its rival with the position error scaled and at the
    finer step; nothing where it wins, nothing without its flights on disk."""
    sc = load_scenario("scenario2")
    group = plan.comparison([sc], None, ["fcs2", "fcs4"], [None])[0]
    assert [(f.controller, f.seed, f.folder) for f in group.main] == [("fcs2", None, ""),
                                                                      ("fcs4", None, "")]
    f4 = _fake_run("fcs4", x=1.0, y=1.0, z=9.0)
    assert plan.explain(group, [f4, _fake_run("fcs2", x=2.0, y=2.0, z=1.0)], False) == []
    assert plan.explain(group, [], False) == []
    flights = plan.explain(group, [f4, _fake_run("fcs2", x=2.0, y=0.5)], False)
    on = sc.sources_on()
    off = [(f.scenario.variant, f.controller) for f in flights if f.scenario.variant and
           not f.params and f.step == 1 and "*" not in f.scenario.variant]
    assert off == [(v, c) for v in [f"-{k}" for k in on] + ["nominal"] for c in ("fcs4", "fcs2")]
    assert [(f.controller, f.params) for f in flights if f.params] == [
        ("fcs4", {"velocity_source": 1.0})]
    assert [(f.scenario.variant, f.controller) for f in flights if "*" in (f.scenario.variant
                                                                           or "")] == [
        ("sensors.position*0.5", "fcs4"), ("sensors.position*0.5", "fcs2"),
        ("sensors.position*0.25", "fcs4"), ("sensors.position*0.25", "fcs2")]
    assert [(f.controller, f.step, f.rate) for f in flights if f.step > 1] == [
        ("fcs4", 4, 25.0), ("fcs2", 4, 25.0)]
    # each in a folder named by what was switched
    assert {(f.scenario.variant, tuple(f.params), f.step): f.folder for f in flights} == (
        {(f"-{k}", (), 1): f"explain/without-{k}" for k in on}
        | {("nominal", (), 1): "explain/nominal", (None, ("velocity_source",), 1):
           "explain/reading-gps_velocity", ("step/4", (), 4): "explain/step-x4"}
        | {(f"sensors.position*{f:g}", (), 1): f"explain/sensors.position-x{f:g}"
           for f in (0.5, 0.25)})
    # a --nominal comparison has no source to switch off
    assert not any(f.scenario.variant and f.scenario.variant.startswith("-") for f in
                   plan.explain(group, [f4, _fake_run("fcs2", x=2.0, y=0.5)], True))


def test_explain_with_only_the_nominal_flight_says_whether_the_gap_stays():
    main = [_fake_run("fcs4", x=2.0, y=1.0), _fake_run("fcs2", x=1.0, y=2.0)]
    data = judge.explain(main, [_fake_run("fcs4", variant="nominal", x=3.0, y=1.0),
                                _fake_run("fcs2", variant="nominal", x=1.0, y=2.0)])
    # x: 2x behind as flown, 3x with every source off: the gap is in the gains
    assert data["ise_verdict"] == {"x": {"ratio": 2.0, "closes_with": None, "cause": "gains"}}
    assert data["ise"]["nominal"]["fcs4"]["x"] == 3.0
    assert data["ise_ratio"]["nominal"]["x"] == 3.0
    # decided by a source whose size the paper leaves open: the verdict names it
    data = judge.explain(main, [_fake_run(c, variant=v, x=x, y=1.0) for c, v, x in (
        ("fcs4", "-sensors.position", 0.5), ("fcs2", "-sensors.position", 1.0),
        ("fcs4", "nominal", 3.0), ("fcs2", "nominal", 1.0))])
    assert data["ise_verdict"]["x"] == {"ratio": 2.0, "closes_with": "-sensors.position",
                                        "cause": "-sensors.position"}
    assert data["ise_narrowest"]["x"] == {"variant": "-sensors.position", "ratio": 0.5}


def test_the_flights_with_sources_off_are_why_a_claim_is_lost_only_when_one_is():
    """Part of a pil-compare folder: FCS4 and FCS2 flown again with the wind off (pil-compare
    flew them as FCS3 beat FCS4), reported without FCS3. Every claim judged holds: the section
    is the flights with a source off, not why a claim is lost. With FCS4 behind FCS2 on x, it
    is why."""
    def section(fcs4_x):
        runs = [_fake_run("fcs4", x=fcs4_x, y=1.0, z=1.0), _fake_run("fcs2", x=2.0, y=2.0, z=2.0)]
        off = [_fake_run(c, variant="-wind", x=x, y=1.0, z=1.0)
               for c, x in (("fcs4", fcs4_x), ("fcs2", 2.0))]
        g = judge.group(runs, off)
        text = render.group(g)
        assert "### Each source of error switched off in turn" in text or \
            "### Why a claim is not held" in text
        return all(g["claims"].values()), "### Why a claim is not held" in text

    assert section(fcs4_x=1.0) == (True, False)
    assert section(fcs4_x=3.0) == (False, True)


def test_explain_tells_each_row_its_chattering_and_iadu_ordering():
    """Runs built with a known effort and a known period-2 switching: FCS4 switching by 0.02 N m
    as flown and not with the position error off, still by 0.005 N m with everything off. Each
    row's switching part is that amplitude over the input's authority (eqs. 12-13 at the rotor
    limits, by hand), the chattering inputs are those it was built on, the switching stops with
    the position error off; the IADU ordering holds in the row whose efforts were built to rise
    (FCS2's effort 0.5 as flown and with everything off, 2 with the position error off)."""
    import tomllib

    from mavhil.airframes import vehicle_file
    from pil_bench.plant import PlantParams

    p = PlantParams.from_vehicle(tomllib.loads(vehicle_file("paper-quad").read_text()))
    yaw = 2 * p.cd * p.omega_max ** 2  # two rotors against two, at full speed
    off, nom = "-sensors.position", "nominal"
    runs = [_fake_run("fcs4", chatter=0.02, x=2.0, y=2.0),
            _fake_run("fcs2", effort=0.5, x=1.0, y=1.0), _fake_run("fcs3", effort=3.0, x=3, y=3)]
    beside = [_fake_run("fcs4", variant=off, x=2.0, y=2.0),
              _fake_run("fcs2", variant=off, effort=2.0, x=1.0, y=1.0),
              _fake_run("fcs3", variant=off, effort=3.0, x=3.0, y=3.0),
              _fake_run("fcs4", variant=nom, chatter=0.005, x=1.0, y=1.0),
              _fake_run("fcs2", variant=nom, effort=0.5, x=1.0, y=1.0),
              _fake_run("fcs3", variant=nom, effort=3.0, x=1.0, y=1.0)]
    data = judge.explain(runs, beside)
    assert data["fcs4_chatter"]["None"]["u_psi"]["switching"] == pytest.approx(0.02 / yaw,
                                                                              rel=1e-3)
    assert data["fcs4_chatter"][nom]["u_psi"]["switching"] == pytest.approx(0.005 / yaw,
                                                                           rel=1e-3)
    # 0.02 N m is above a thousandth of every torque's authority, below the thrust's (55.8 N);
    # 0.005 N m only above the yaw's (1.39 N m; roll and pitch: 2 l c_t Omega^2 = 6.27 N m)
    roll = 2 * p.arm * p.ct * p.omega_max ** 2
    assert 0.005 / yaw >= 1e-3 > 0.005 / roll
    torques = ["u_phi", "u_theta", "u_psi"]
    assert data["chatter_on"] == {"None": torques, off: [], nom: ["u_psi"]}
    assert data["chatter_stops_with"] == [off]
    everything = ["u_z", "u_phi", "u_theta", "u_psi"]
    assert data["iadu_held_on"] == {"None": [], off: everything, nom: []}
    assert data["iadu_most"] == off


def test_explain_scaled_measures_whether_the_claim_turns_on_a_size_the_paper_leaves_open():
    f4, f2 = _fake_run("fcs4", x=2.0, y=1.0), _fake_run("fcs2", x=1.0, y=2.0)
    flights = [_fake_run(c, variant=v, x=x, y=0.5 if c == "fcs4" else 1.0) for c, v, x in (
        ("fcs4", "sensors.position*0.5", 0.9), ("fcs2", "sensors.position*0.5", 1.0),
        ("fcs4", "sensors.position*0.25", 0.8), ("fcs2", "sensors.position*0.25", 1.0),
        ("fcs4", "-sensors.position", 0.7), ("fcs2", "-sensors.position", 1.0))]
    data = judge.explain([f4, f2], flights)
    ratios = data["scaled"]["sensors.position"]
    assert list(ratios) == ["1", "0.5", "0.25", "0"]
    assert [ratios[f]["x"] for f in ratios] == pytest.approx([2.0, 0.9, 0.8, 0.7])
    assert data["scaled_ise"]["sensors.position"]["0.5"]["fcs4"]["x"] == 0.9
    assert data["scaled_verdict"]["sensors.position"] == {
        "x": {"kind": "at_and_below", "smallest_at": [0.0, 0.25, 0.5]},
        "y": {"kind": "every", "smallest_at": [0.0, 0.25, 0.5, 1.0]}}
    # the scaled flights are not rows of the sources-off table
    assert data["variants"] == ["None", "-sensors.position"]


def test_explain_finer_step_says_whether_the_step_or_the_gains_make_the_gap():
    f4, f2 = _fake_run("fcs4", x=2.0, y=1.0), _fake_run("fcs2", x=1.0, y=2.0)
    assert plan.rivals_of([f4, f2]) == ["fcs4", "fcs2"]
    assert plan.rivals_of([f4, _fake_run("fcs2", x=3.0, y=3.0)]) == []  # FCS4 ahead: no flight
    fine = [_fake_run("fcs4", variant="step/4", rate=100.0, x=0.9, y=1.0),
            _fake_run("fcs2", variant="step/4", rate=100.0, x=1.0, y=2.0)]
    # the finer flights belong to the comparison at the rate they refine
    assert {judge.group_key(r) for r in [f4, f2] + fine} == {("scenario2", 25.0)}
    data = judge.explain([f4, f2], fine)
    assert data["finer_rate"] == {"1": 25.0, "4": 100.0}
    assert data["finer_step"]["4"] == pytest.approx({"x": 0.9, "y": 0.5})
    assert data["finer_verdict"] == {"x": "step_decides"}  # FCS4 is ahead on y as flown
    assert data["finer_gap_stays"] == {"x": False, "y": False}


def test_explain_counts_no_row_whose_rival_or_fcs4_is_missing():
    """An interrupted comparison, or a report on part of its folder: a row with no rival
    completed compares nothing (before, FCS4 over no one was 0x, a win), and a missing flight
    with every source off decides no cause (before, an infinite or NaN ratio was 'the gains' or
    'the sources')."""
    f4, f2 = _fake_run("fcs4", x=2.0, y=2.0), _fake_run("fcs2", x=1.0, y=1.0)
    scaled = [_fake_run("fcs4", variant="sensors.position*0.5", x=0.5, y=0.5),
              _fake_run("fcs2", "interrupted", variant="sensors.position*0.5", x=0.1, y=0.1),
              _fake_run("fcs4", variant="-sensors.position", x=0.5, y=3.0),
              _fake_run("fcs2", variant="-sensors.position", x=1.0, y=1.0)]
    data = judge.explain([f4, f2], scaled)
    assert math.isnan(data["scaled"]["sensors.position"]["0.5"]["x"])
    assert "| ×0.5 |" in "\n".join(render.explain(data, True))  # the row rendered, with dashes
    assert data["scaled_verdict"]["sensors.position"] == {
        "x": {"kind": "at_and_below", "smallest_at": [0.0]},
        "y": {"kind": "none", "smallest_at": []}}
    fine = [_fake_run("fcs4", variant="step/4", rate=100.0, x=0.9, y=1.0),
            _fake_run("fcs2", "interrupted", variant="step/4", rate=100.0, x=1.0, y=1.0)]
    data = judge.explain([f4, f2], fine)
    assert data["finer_verdict"] == {} and data["finer_gap_stays"] == {"x": None, "y": None}
    wind = [_fake_run("fcs4", variant="-wind", x=2.0, y=2.0),
            _fake_run("fcs2", variant="-wind", x=1.0, y=1.0)]
    for nominal in (_fake_run("fcs4", variant="nominal", x=3.0, y=3.0),  # FCS2's missing
                    _fake_run("fcs2", variant="nominal", x=1.0, y=1.0)):  # FCS4's missing
        data = judge.explain([f4, f2], wind + [nominal])
        assert {a: v["cause"] for a, v in data["ise_verdict"].items()} == {"x": None, "y": None}
    # FCS2 stopped by Ctrl-C with the wind off: not a finding about FCS2 ('worse'), not a row
    stopped = [_fake_run("fcs4", variant="-wind", x=0.5, y=0.5),
               _fake_run("fcs2", "interrupted", variant="-wind", x=5.0, y=5.0)]
    data = judge.explain([f4, f2], stopped)
    assert data["worse"] == [] and data["ise"]["-wind"] == {"fcs4": {"x": 0.5, "y": 0.5}}
    assert data["ise_narrowest"] == {} and data["ise_verdict"]["x"]["closes_with"] is None
    # the section names the sources flown off, and no flight with every source off
    assert ("with each of Dryden wind (82) (`wind`) off in turn; not with every source off."
            in "\n".join(render.explain(data, True)))
    assert render.verdict_text(data["ise_verdict"]["x"], None) == (
        "none of the sources flown off puts FCS4 ahead")


@pytest.mark.slow
def test_report_explains_a_lost_claim_source_by_source(tmp_path):
    """Stored flights with sources off judged into the 'why': each row's ISE and IADU are its
    run's (run.json, as the bench recorded them during the flight), the ratio is FCS4 over the
    best other, the error a source causes is the difference of two flights, sample by sample
    (integrated here by the trapezoidal rule); each flight beside the comparison is in a folder
    named by what was switched. The verdict rules are tested on runs built to give a known
    verdict (test_explain_*)."""
    from scipy.integrate import trapezoid

    sc = load_scenario("scenario2")
    out = tmp_path / "runs"
    dirs = {}
    for variant in (sc, sc.without("wind"), sc.nominal()):
        for c in ("fcs2", "fcs3", "fcs4"):
            where = out / (plan.explain_folder(variant.variant, {}) if variant.variant else "")
            dirs[variant.variant, c] = run(variant, RunOptions(controller=c, duration=16.0,
                                                               out=where)).run_dir
    params = {"velocity_source": 1.0}
    reading = run(sc, RunOptions(controller="fcs4", duration=16.0, params=params,
                                 out=out / plan.explain_folder(None, params))).run_dir
    assert reading.parent.name == "reading-gps_velocity"
    assert dirs["-wind", "fcs2"].parent.name == "without-wind"
    assert dirs["nominal", "fcs2"].parent.name == "nominal"
    build_report(list(dirs.values()) + [reading], tmp_path / "report", draw=False)
    tables = _tables(tmp_path / "report")
    assert list(tables) == ["scenario2-25hz"]  # the variants are not a group of their own
    off = tables["scenario2-25hz"]["with_sources_off"]
    info = {k: json.loads((d / "run.json").read_text()) for k, d in dirs.items()}
    ise = {k: i["metrics"]["ise"] for k, i in info.items()}
    keys = {None: "None", "-wind": "-wind", "nominal": "nominal"}
    assert off["variants"] == list(keys.values())
    for variant, key in keys.items():
        for c in ("fcs2", "fcs4"):
            assert off["ise"][key][c] == ise[variant, c]
        assert off["ise_ratio"][key]["x"] == pytest.approx(
            ise[variant, "fcs4"]["x"] / ise[variant, "fcs2"]["x"])
        for c in ("fcs2", "fcs3", "fcs4"):
            assert off["iadu"][key][c] == pytest.approx(info[variant, c]["metrics"]["iadu"],
                                                        rel=1e-12)
    # how the wind reaches x: the error it causes is as flown minus wind off, sample by sample
    on, no_wind = load_run(dirs[None, "fcs4"]).cols, load_run(dirs["-wind", "fcs4"]).cols
    n = min(on["t"].size, no_wind["t"].size)
    assert off["paths"]["wind"]["fcs4"]["x"]["ise"] == pytest.approx(
        trapezoid((on["x"][:n] - no_wind["x"][:n]) ** 2, on["t"][:n]))
    assert list(off["paths"]["wind"]) == ["fcs2", "fcs4"]  # the registry's order
    # FCS4 with parameters over its set: beside the comparison, not one of its runs
    got = json.loads((reading / "run.json").read_text())["metrics"]["ise"]
    row = off["readings"]["velocity_source = 1"]
    assert (row["status"], row["ise"], row["reading"]) == ("completed", got, "gps_velocity")
    assert row["ratio"]["x"] == pytest.approx(got["x"] / ise[None, "fcs2"]["x"])
    assert tables["scenario2-25hz"]["ise"]["fcs4"] == ise[None, "fcs4"]
    # every flight is stated, as its run.json says it was flown
    stated = {f["folder"]: f for f in tables["scenario2-25hz"]["flights"]}
    for d in list(dirs.values()) + [reading]:
        i = json.loads((d / "run.json").read_text())
        f = next(f for name, f in stated.items() if name.endswith(d.name))
        assert (f["seed"], f["link"], f["pace"], f["rate_hz"]) == (
            i["seed"], i["link"]["transport"], i["link"]["pace"], i["rate_hz"])


def test_report_of_flights_beside_the_scenario_alone_is_their_own_comparison(tmp_path):
    """pil-report on a `pil-run --nominal` or `--param` flight alone: nothing to set it beside,
    so it is the comparison, and the data says what sets it apart."""
    sc = load_scenario("scenario2")
    dirs = [run(sc.nominal(), RunOptions(controller="fcs1", duration=2.0, out=tmp_path)).run_dir,
            run(sc, RunOptions(controller="fcs4", duration=2.0, rate=50.0, out=tmp_path,
                               params={"velocity_source": 1.0})).run_dir]
    build_report(dirs, tmp_path / "report", draw=False)
    tables = _tables(tmp_path / "report")
    assert list(tables) == ["scenario2-25hz", "scenario2-50hz"]
    assert tables["scenario2-25hz"]["beside"] == [
        {"controller": None, "overrides": {}, "variant": "nominal"}]
    assert tables["scenario2-50hz"]["beside"] == [
        {"controller": "fcs4", "overrides": {"velocity_source": 1.0}, "variant": None}]
    assert list(tables["scenario2-25hz"]["runs"]) == ["fcs1"]
    assert list(tables["scenario2-50hz"]["runs"]) == ["fcs4"]


def test_report_leaves_out_a_run_that_flew_nothing(tmp_path):
    """A run refused by its link ("failed: nothing flown", the audit's pil-run --link udp --bind
    on an address not this host's) has no metrics: beside a flown run of the same controller it
    is left out, said in one line and named in report.md; alone, pil-report refuses in one line,
    exit 2, nothing written (it gave an IndexError, and beside a flown run "sets 25hz, None")."""
    sc = load_scenario("scenario2")
    bad = run(sc, RunOptions(link="udp", bind="192.0.2.1", duration=2.0, out=tmp_path)).run_dir
    info = json.loads((bad / "run.json").read_text())
    assert (info["status"], info["rows"]) == ("failed", 0) and info["reason"].startswith(
        "nothing flown: ")
    code = "import sys; from pil_bench.cli import report_main; sys.exit(report_main(sys.argv[1:]))"
    alone = subprocess.run([sys.executable, "-c", code, str(bad), "--no-figures"],
                           capture_output=True, text=True, timeout=300)
    assert alone.returncode == 2 and alone.stdout == "", alone.stderr
    assert alone.stderr == (f"pil-report: nothing to report: {bad} flew no step (failed: "
                            f"{info['reason']})\n")
    assert not (bad / "report").exists()
    good = run(sc, RunOptions(duration=2.0, out=tmp_path)).run_dir
    said = []
    report = build_report([bad, good], tmp_path / "both", draw=False, note=said.append)
    assert said == [f"left out {bad}: it flew no step (failed: {info['reason']})"]
    assert _tables(tmp_path / "both")["scenario2-25hz"]["folders"] == [good.name]
    assert f"`{bad.name}` ({info['reason']})" in report.read_text()
    # as a command: the report's path, its result, on stdout; what was left out on stderr
    both = subprocess.run([sys.executable, "-c", code, str(bad), str(good), "--no-figures",
                           "--out", str(tmp_path / "cli")], capture_output=True, text=True,
                          timeout=300)
    assert both.returncode == 0, both.stderr
    assert both.stdout == f"report: {tmp_path / 'cli' / 'report.md'}\n"
    assert both.stderr == f"pil-report: {said[0]}\n"


@pytest.mark.parametrize("command", ["report", "plot"])
def test_report_and_plot_stopped_by_ctrl_c_say_so_in_one_line(small_runs, tmp_path, command):
    """SIGINT once a figure is on disk: one line saying it was interrupted and what was written,
    exit 130 (as pil-run), no KeyboardInterrupt traceback from inside matplotlib."""
    import signal
    import time

    code = {"report": "from pil_bench.cli import report_main as main",
            "plot": "from pil_bench.plot import main"}[command]
    out = tmp_path / "out"
    proc = subprocess.Popen(default_signals.argv(
        [sys.executable, "-c", f"import sys; {code}; sys.exit(main(sys.argv[1:]))",
         str(small_runs[0]), "--out", str(out)]),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = ""
    if command == "plot":  # pil-plot prints each figure once drawn
        first = proc.stdout.readline()
    while not list(out.glob("**/*.png")) and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    stdout = first + stdout
    assert proc.returncode == 130, stderr
    if command == "report":
        assert re.fullmatch(r"pil-report: interrupted; no report written(; \d+ figures drawn "
                            r"in \S+)?\n", stderr), stderr
        assert stdout == "" and not (out / "report.md").exists()
    else:
        drawn = stdout.splitlines()
        assert drawn and all(Path(p).is_file() for p in drawn), stdout
        assert stderr == f"pil-plot: interrupted; {len(drawn)} figures drawn in {out} (listed " \
                         f"above)\n"


COMPARE = ("import sys; from pil_bench.cli import compare_main; "
           "sys.exit(compare_main(sys.argv[1:]))")


def _compare(*args, timeout=600):
    return subprocess.run([sys.executable, "-c", COMPARE, *args], capture_output=True,
                          text=True, timeout=timeout)


@pytest.mark.slow
def test_pil_compare_flies_each_rate_with_the_papers_sets_and_explains(tmp_path):
    """At the paper's rate (25 Hz) FCS1 and FCS4 are flown with the paper's own gains too, and
    judged as a comparison of their own beside the default sets; at 50 Hz FCS4 flies what
    --param-set says; where FCS4 loses, the flights beside it land in explain/<what was
    switched>/."""
    out = _compare("scenario2", "--rates", "25,50", "--controllers", "fcs1,fcs4",
                   "--param-set", "fcs4@50=paper", "--duration", "16", "--no-figures",
                   "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert "at 50 Hz: flying fcs4 (paper)" in out.stderr
    assert "at 25 Hz: flying fcs4 (default)" in out.stderr
    assert "at 25 Hz: flying fcs1 (px4)" in out.stderr and "at 25 Hz: flying fcs4 (paper)" \
        in out.stderr
    folder = next(tmp_path.glob("compare-*"))
    tables = _tables(folder)
    assert list(tables) == ["scenario2-25hz", "scenario2-25hz-paper-sets", "scenario2-50hz"]
    # the explanation flights keep no tlog unless asked (--explain-tlogs); the comparison's do
    explained = [p.parent for p in (folder / "explain").glob("*/*/run.json")]  # explain/<what>/
    assert explained and not any((d / "mavlink.tlog").exists() for d in explained)
    assert all(json.loads((d / "run.json").read_text())["link"]["tlog"] is False
               for d in explained)
    assert all((d / "mavlink.tlog").stat().st_size > 0 for d in folder.glob("*-inproc"))
    # pil-report of the comparison renders the same report, title and all (no figures either)
    first = (folder / "report.md").read_text()
    assert first.startswith("# pil-bench comparison: scenario2\n")
    again = subprocess.run([sys.executable, "-c", COMPARE.replace("compare_main", "report_main"),
                            str(folder), "--no-figures"], capture_output=True, text=True,
                           timeout=300)
    assert again.returncode == 0, again.stderr
    assert (folder / "report.md").read_text() == first
    # its list of run folders names each where it is (explain/<what>/..., paper-sets/...)
    listed = first.split("run folders</summary>\n\n", 1)[1].split("\n", 1)[0]
    assert sorted(n.strip("`") for n in listed.split(", ")) == sorted(
        str(p.parent.relative_to(folder)) for p in folder.rglob("run.json"))
    assert [tables[t]["param_sets"] for t in tables] == [{"fcs1": "25hz", "fcs4": "25hz"},
                                                         {"fcs1": "px4", "fcs4": "paper"},
                                                         {"fcs1": "25hz", "fcs4": "paper"}]
    assert [tables[t]["sets"] for t in tables] == [None, "paper", None]
    assert tables["scenario2-25hz-paper-sets"]["paper_sets"] == {"fcs1": True, "fcs4": True}
    assert all("smallest_ise_x" in tables[t]["claims"] for t in tables)  # one verdict each
    assert sorted(json.loads(p.read_text())["controller"]["param_set"]
                  for p in (folder / "paper-sets").glob("*/run.json")) == ["paper", "px4"]
    explained = {p.name for p in (folder / "explain").iterdir()}
    assert explained and all(n == "nominal" or n.startswith(("without-", "reading-", "step-x",
                                                              "sensors.position-x"))
                             for n in explained), explained
    for g in tables.values():  # every flight stated, each as its run.json has it
        for f in g["flights"]:
            info = json.loads((folder / f["folder"] / "run.json").read_text())
            assert (f["seed"], f["link"], f["pace"], f["rate_hz"], f["param_set"]) == (
                info["seed"], info["link"]["transport"], info["link"]["pace"],
                info["rate_hz"], info["controller"]["param_set"])


def test_pil_compare_refuses_what_no_flight_would_use(tmp_path):
    bad = _compare("scenario2", "--param-set", "fcs4@x=paper", timeout=120)
    assert bad.returncode == 2 and "--param-set: expected FCS=SET or FCS@RATE=SET" in bad.stderr
    for sets, said in ((["fcs2=matched"], "fcs2 is not flown (--controllers: fcs1, fcs4)"),
                       (["fcs4@40=paper"], "fcs4@40: no comparison at 40 Hz (rates flown: 25)"),
                       (["fcs4=paper", "fcs4=readings"], "fcs4 given twice (paper, readings)")):
        bad = _compare("scenario2", "--controllers", "fcs1,fcs4",
                       *(a for t in sets for a in ("--param-set", t)),
                       "--out", str(tmp_path / "no"), timeout=120)
        assert bad.returncode == 2 and said in bad.stderr, bad.stderr
        assert not (tmp_path / "no").exists()  # refused before anything is flown
    # a set the controller lacks: refused by its option before the cluster starts, nothing
    # flown (no flight's line), nothing written
    bad = _compare("scenario2", "--controllers", "fcs1,fcs4", "--param-set", "fcs4=nosuch",
                   "--duration", "2", "--out", str(tmp_path / "no"), timeout=300)
    assert bad.returncode == 2, bad.stderr
    assert bad.stderr.startswith("pil-compare: --param-set: fcs4: unknown parameter set "
                                 "'nosuch'; known:"), bad.stderr
    assert "flying" not in bad.stderr and "Ctrl-C" not in bad.stderr
    assert not (tmp_path / "no").exists()
    # a link it cannot fly (PX4 SITL's tcp, QEMU's), refused by argparse before anything else
    for link in ("tcp", "qemu", "nosuch"):
        bad = _compare("scenario2", "--link", link, "--out", str(tmp_path / "no"), timeout=120)
        assert bad.returncode == 2 and f"argument --link: invalid choice: '{link}'" in bad.stderr
        assert "refused" not in bad.stderr and not (tmp_path / "no").exists()
    bad = _compare("scenario2", "--seeds", "scenario,2", timeout=120)
    assert bad.returncode == 2 and "--seeds: seed 2 given twice for scenario2" in bad.stderr
    bad = _compare("scenario2", "--jobs", "0", timeout=120)
    assert bad.returncode == 2 and "--jobs: must be at least 1, got 0" in bad.stderr


def test_pil_compare_counts_the_claims_over_seeds(tmp_path):
    """More seeds: the tables are the first seed's, the claims are also counted over all.
    --no-figures: the tables and the report, no figure drawn."""
    out = _compare("scenario2", "--controllers", "fcs1,fcs4", "--seeds", "scenario,11",
                   "--duration", "4", "--no-explain", "--no-paper-sets", "--no-figures",
                   "--out", str(tmp_path / "seeds"))
    assert out.returncode == 0, out.stderr
    folder = next((tmp_path / "seeds").glob("compare-*"))
    g = _tables(folder)["scenario2-25hz"]
    assert (g["seed"], g["seeds_flown"], g["over_seeds"]["seeds"]) == (2, 2, [2, 11])
    ise_x = {json.loads((d / "run.json").read_text())["seed"]:
             json.loads((d / "run.json").read_text())["metrics"]["ise"]["x"]
             for d in folder.glob("**/*-fcs4-inproc")}
    assert len(ise_x) == 2 and len(list((folder / "seeds").iterdir())) == 2
    assert g["ise"]["fcs4"]["x"] == ise_x[2]
    assert g["over_seeds"]["mean"]["fcs4"]["x"] == pytest.approx((ise_x[2] + ise_x[11]) / 2)
    assert [f["seed"] for f in g["flights"]] == [2, 2, 11, 11]
    assert g["figures"] == [] and not list(folder.glob("figures-*/*.png"))
    assert (folder / "report.md").is_file()
    # the result on stdout (pil-compare ... > out keeps it), the flights' progress on stderr
    assert out.stdout == f"report: {folder / 'report.md'}\n" and "report:" not in out.stderr


@pytest.mark.slow
def test_pil_compare_with_jobs_gives_the_same_tables(tmp_path):
    """The same flights two at a time, each in a process of its own (a LocalCluster of two dask
    workers): the same tables, figures named in them included, as flown one after another. Two
    controllers over two seeds, the paper's sets left out (the flights of that comparison are
    test_pil_compare_flies_each_rate's claim, and go through the same engine). The one
    pil-compare test that draws the figures."""
    tables = []
    for jobs in ("1", "2"):
        out = _compare("scenario2", "--controllers", "fcs1,fcs4", "--seeds", "scenario,11",
                       "--duration", "4", "--no-explain", "--no-paper-sets", "--jobs", jobs,
                       "--out", str(tmp_path / jobs))
        assert out.returncode == 0, out.stderr
        t = _tables(next((tmp_path / jobs).glob("compare-*")))
        for g in t.values():  # run folders are named by the second they started in
            g.pop("folders")
            g.pop("flights")
            for r in g["runs"].values():
                r.pop("folder")
        tables.append(t)
    assert "scenario2 at 25 Hz: flying fcs4 (default) seed 11" in out.stderr
    assert tables[0] == tables[1] and tables[0]["scenario2-25hz"]["figures"]


def test_iadu_uses_the_commanded_wrench_only_when_the_autopilot_reports_it():
    from pil_bench.metrics import run_metrics
    t = np.arange(5) * 0.04
    base = {"t": t, **{a: np.zeros(5) for a in ("x", "y", "z", "ref_x", "ref_y", "ref_z")}}
    applied = {u: np.array([0.0, 1.0, 0.0, 1.0, 0.0]) for u in ("u_z", "u_phi", "u_theta", "u_psi")}
    reported = {f"cmd_{u}": np.array([2.0, 2.0, 3.0, 3.0, 3.0]) for u in applied}
    silent = {f"cmd_{u}": np.zeros(5) for u in applied}  # a Pixhawk leaves controls[4..7] at 0
    m = run_metrics({**base, **applied, **reported})
    assert m["iadu_signal"] == "commanded" and m["iadu"]["u_z"] == pytest.approx(1.0)
    m = run_metrics({**base, **applied, **silent})
    assert m["iadu_signal"] == "applied" and m["iadu"]["u_z"] == pytest.approx(4.0)


@pytest.mark.slow
def test_pil_sweep_flies_each_rate_and_seed_and_means_them(tmp_path):
    """pil-sweep over two rates and two seeds with a source switched off and a parameter set:
    each flight as asked (run.json), sweep.md's mean the mean of its rows; --jobs 2 flies the
    same flights with the same ISE in the same order; a bad --seeds is refused."""
    code = "import sys; from pil_bench.cli import sweep_main; sys.exit(sweep_main(sys.argv[1:]))"
    out = subprocess.run([sys.executable, "-c", code, "scenario2", "--controller", "fcs1",
                          "--rates", "25,50", "--seeds", "scenario,11", "--duration", "6",
                          "--without", "uncertainty", "--param", "MPC_XY_P=0.9",
                          "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    folder = next(tmp_path.glob("sweep-*"))
    assert out.stdout.splitlines()[-1] == f"sweep folder: {folder}"  # its result, on stdout
    rows = json.loads((folder / "sweep.json").read_text())["rows"]
    assert [(r["rate"], r["seed"]) for r in rows] == [(25.0, 2), (25.0, 11), (50.0, 2), (50.0, 11)]
    assert all(r["variant"] == "-uncertainty" for r in rows)
    run_json = json.loads((Path(rows[0]["run"]) / "run.json").read_text())
    assert run_json["controller"]["reported"]["params"]["MPC_XY_P"] == 0.9
    assert not run_json["scenario"]["resolved"]["uncertainty"]["enabled"]
    md = (folder / "sweep.md").read_text()
    mean_x = (rows[0]["ise"]["x"] + rows[1]["ise"]["x"]) / 2
    assert f"| scenario2 -uncertainty | 25 | mean of 2 | all stable | {mean_x:.3g} |" in md
    # two at a time, in processes of their own: the same flights, in the same order
    out = subprocess.run([sys.executable, "-c", code, "scenario2", "--controller", "fcs1",
                          "--rates", "25,50", "--seeds", "scenario,11", "--duration", "6",
                          "--without", "uncertainty", "--param", "MPC_XY_P=0.9", "--jobs", "2",
                          "--out", str(tmp_path / "jobs")], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    two = json.loads(next((tmp_path / "jobs").glob("sweep-*/sweep.json")).read_text())["rows"]
    assert [(r["rate"], r["seed"], r["ise"]) for r in two] == [(r["rate"], r["seed"], r["ise"])
                                                               for r in rows]
    bad = subprocess.run([sys.executable, "-c", code, "scenario2", "--controller", "fcs1",
                          "--seeds", "1,x"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--seeds: expected integers or 'scenario', got 'x'" in bad.stderr


def test_pil_sweep_refuses_a_set_or_link_before_it_flies(tmp_path):
    """As pil-compare: a set the controller lacks names --param-set, and no flight starts; a
    link it cannot fly is refused by argparse."""
    code = "import sys; from pil_bench.cli import sweep_main; sys.exit(sweep_main(sys.argv[1:]))"
    for args, said in ((["--param-set", "nosuch"], "pil-sweep: --param-set: fcs4: unknown "
                                                   "parameter set 'nosuch'; known:"),
                       (["--link", "tcp"], "argument --link: invalid choice: 'tcp'")):
        bad = subprocess.run([sys.executable, "-c", code, "scenario2", "--controller", "fcs4",
                              "--rates", "25", "--duration", "2", *args,
                              "--out", str(tmp_path / "no")],
                             capture_output=True, text=True, timeout=300)
        assert bad.returncode == 2 and said in bad.stderr, bad.stderr
        assert "flying" not in bad.stderr and not (tmp_path / "no").exists()


@pytest.mark.parametrize("jobs", ["1", pytest.param("2", marks=pytest.mark.slow)])
def test_pil_compare_stopped_by_ctrl_c_reports_what_was_flown(tmp_path, jobs):
    """SIGINT after the first flight: nothing after the flights it meets is flown, the report
    covers every flight on disk (the first at least; those in the air as interrupted), and the
    exit status is 130."""
    import signal

    proc = subprocess.Popen(default_signals.argv(
        [sys.executable, "-c", "import sys; from pil_bench.cli import compare_main; "
         "sys.exit(compare_main(sys.argv[1:]))", "scenario2", "--seeds", "scenario,11,12",
         "--duration", "20", "--jobs", jobs, "--no-figures", "--out", str(tmp_path)]),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = [proc.stderr.readline()]
    while ": completed" not in lines[-1] and lines[-1]:  # with --jobs 2, two start at once
        lines.append(proc.stderr.readline())
    # with --jobs 2 the workers print in either order
    assert any("flying fcs1" in line for line in lines), lines
    assert "(default): completed" in lines[-1], lines
    proc.send_signal(signal.SIGINT)
    rest = proc.stderr.read()
    assert proc.wait(timeout=120) == 130, rest
    # one line, however long the path (it broke at the terminal's width), the path on stdout
    said = re.search(r"^interrupted: report of the \d+ flights flown: (\S+report\.md)$", rest,
                     re.MULTILINE)
    assert said, rest
    assert proc.stdout.read() == f"report: {said[1]}\n"
    flown = list(tmp_path.glob("compare-*/**/run.json"))
    assert 1 <= len(flown) < 12  # twelve flights at least were asked for
    tables = json.loads(next(tmp_path.glob("compare-*/tables.json")).read_text())
    # each run in some comparison (one flown by every comparison of its rate is in each)
    assert {n for g in tables.values() for n in g["folders"]} == {f.parent.name for f in flown}


def test_a_second_ctrl_c_while_pil_compares_flights_stop_still_ends_with_a_report(
        tmp_path, ctrl_c_twice, capsys):
    """One Ctrl-C can reach the command twice (`timeout -s INT` signals the process, then its
    group): a SIGINT once the first flight's result is in, and another while the flights are
    being stopped. It ends as after one: exit 130 and the report of what was flown (before, the
    second raised out of the stopping: a traceback and no report)."""
    from pil_bench import flights
    from pil_bench.cli import compare_main

    seen = ctrl_c_twice(flights, "result")
    code = compare_main(["scenario2", "--controllers", "fcs2,fcs4", "--link", "direct",
                         "--duration", "2", "--no-figures", "--no-explain", "--jobs", "1",
                         "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 130, (err, seen)
    said = re.search(r"^interrupted: report of the \d+ flights flown: (\S+report\.md)$", err,
                     re.MULTILINE)
    assert said and Path(said[1]).is_file(), err
    # pil-sweep's stopping alike: exit 130 and its one line
    from pil_bench.cli import sweep_main

    code = sweep_main(["scenario2", "--controller", "fcs4", "--rates", "25", "--seeds",
                       "scenario,11", "--duration", "2", "--link", "direct", "--jobs", "1",
                       "--out", str(tmp_path / "sweep")])
    assert code == 130, seen
    assert "pil-sweep: interrupted; the flights flown are in" in capsys.readouterr().err


def test_flights_are_listed_in_the_order_of_the_tables_rows():
    """The flights table of a comparison lists them as its other tables do: by seed, then by
    what was switched (as first flown: the 'why' tables' rows), then by controller in the
    registry's order (the ISE tables' rows), whatever order they were flown in."""
    from pil_bench.studies.tsmbaadc.report import in_table_order

    flown = [_fake_run("fcs2"), _fake_run("fcs3"), _fake_run("fcs1"), _fake_run("fcs4"),
             _fake_run("fcs4", seed=11), _fake_run("fcs1", seed=11)]
    assert [(r.seed, r.controller) for r in in_table_order(flown)] == [
        (2, "fcs1"), (2, "fcs2"), (2, "fcs3"), (2, "fcs4"), (11, "fcs1"), (11, "fcs4")]
    beside = [_fake_run("fcs4", variant="-wind"), _fake_run("fcs2", variant="-wind"),
              _fake_run("fcs4", variant="nominal"), _fake_run("fcs3", variant="-wind"),
              _fake_run("fcs2", variant="nominal"),
              _fake_run("fcs4", overrides={"velocity_source": 1.0})]
    assert [(r.variant, r.controller) for r in in_table_order(beside)] == [
        ("-wind", "fcs2"), ("-wind", "fcs3"), ("-wind", "fcs4"), ("nominal", "fcs2"),
        ("nominal", "fcs4"), (None, "fcs4")]


def test_the_glance_says_why_a_comparison_has_no_flights_with_sources_off():
    """Where FCS4 loses on x and y and nothing was flown with sources off, the opening says
    why: beside the paper's own sets none are flown (plan.explain flies them beside the bench's
    sets); beside the bench's, none are among the runs (pil-run's folders, or `--no-explain`).
    A comparison of runs that are themselves flown with every source off is not sent to look
    for flights with sources off."""
    runs = [_fake_run("fcs2", x=1.0, y=1.0, z=1.0), _fake_run("fcs4", x=2.0, y=2.0, z=2.0)]
    g = judge.group(runs, [], {2: runs}, [])
    for sets, said in ((None, "none are among the runs reported (pil-compare flies them, "
                              "unless `--no-explain`)"),
                       ("paper", "they are flown beside the comparison of the bench's sets, "
                                 "not beside the paper's own")):
        text = "\n".join(render.glance({"scenario2-25hz": g | {"sets": sets}}))
        assert f"x and y: not measured with sources off: {said}." in text, text
        assert ("--no-explain" in text) == (sets is None)
    nominal = [_fake_run("fcs2", variant="nominal", x=1.0, y=1.0, z=1.0),
               _fake_run("fcs4", variant="nominal", x=2.0, y=2.0, z=2.0)]
    g = judge.group(nominal, [], {2: nominal}, [])
    text = "\n".join(render.glance({"scenario2-25hz": g | {"sets": None}}))
    assert "not measured with sources off" not in text
    assert "scenario2 at 25 Hz (every controller's default), everything (`--nominal`) off" in text
    # no paper's-own-sets comparison: the opening does not speak of one
    assert "the paper's own gains (FCS1" not in text


def test_the_glance_counts_the_smallest_ise_over_the_comparisons_that_judge_it():
    """FCS4 ahead on x and y in one comparison of two; a third flies FCS4 alone and judges no
    smallest ISE: 1 of 2, and with FCS4 alone only, no count at all."""
    ahead = judge.group([_fake_run("fcs2", x=2.0, y=2.0, z=1.0),
                         _fake_run("fcs4", x=1.0, y=1.0, z=2.0)])
    behind = judge.group([_fake_run("fcs2", x=1.0, y=1.0, z=1.0, rate=50.0),
                          _fake_run("fcs4", x=2.0, y=0.5, z=2.0, rate=50.0)])
    alone = judge.group([_fake_run("fcs4", x=1.0, y=1.0, z=1.0, rate=100.0)])
    text = "\n".join(render.glance({"scenario2-25hz": ahead, "scenario2-50hz": behind,
                                    "scenario2-100hz": alone}))
    assert "FCS4 has the smallest ISE on both x and y in 1 of 2 comparisons: " in text, text
    assert "smallest ISE on both" not in "\n".join(render.glance({"scenario2-100hz": alone}))
    # FCS4 beside FCS2 alone: the verdict says against whom, not as if against Table 2's three
    assert "| held (against FCS2 only) |" in text
    four = judge.group([_fake_run(c, x=x, y=x, z=x) for c, x in (
        ("fcs1", 4.0), ("fcs2", 3.0), ("fcs3", 2.0), ("fcs4", 1.0))])
    assert "only)" not in "\n".join(render.glance({"scenario2-25hz": four}))


def test_figures_hide_no_trace_behind_a_legend_and_share_one_scale(tmp_path, monkeypatch):
    """Every legend of the comparison's figures sits outside its panel's data area; the
    reference is drawn over the flown trace, the true signal under the estimate; the 3-D
    panels share one range per axis."""
    from pil_bench import figures

    t = np.arange(0.0, 20.0, 0.04)
    runs = []
    for j, lift in enumerate((0.0, 0.8)):  # the second flies 0.8 m higher: another z range
        ref = {"ref_x": np.sin(t), "ref_y": np.cos(t), "ref_z": np.full(t.size, 3.0)}
        runs.append((f"fcs{j + 1}", {"t": t, **ref, "x": ref["ref_x"] + 0.01,
                                     "y": ref["ref_y"], "z": ref["ref_z"] + lift,
                                     "fcs_vhat_x": np.sin(t), "true_v_x_ned": np.sin(t)}))
    seen = []
    monkeypatch.setattr(figures, "_save", lambda fig, path: seen.append(fig) or path)
    figures.positions(runs, tmp_path / "p.png", "p")
    figures.xy_plane(runs, tmp_path / "xy.png", "xy")
    figures.internals(runs, tmp_path / "v.png", "v", "vhat_", truth={"vhat_x": "true_v_x_ned"})
    figures.trajectory_3d(runs, tmp_path / "3d.png", "3d")
    legends = 0
    for fig in seen[:3]:
        fig.canvas.draw()
        for ax in fig.axes:
            legend = ax.get_legend()
            if legend is None:
                continue
            legends += 1
            assert not legend.get_window_extent().overlaps(ax.get_window_extent())
            # drawn in the order of (zorder, order of plotting)
            lines = {line.get_label(): (line.get_zorder(), i) for i, line in enumerate(ax.lines)}
            for label, z in lines.items():
                if label == "reference":
                    assert z > max(v for k, v in lines.items() if k != "reference")
                if label == "true":
                    assert z < min(v for k, v in lines.items() if k != "true")
    assert legends == 6  # positions, xy and the estimates: one per run
    spans = [(ax.get_xlim(), ax.get_ylim(), ax.get_zlim()) for ax in seen[3].axes]
    assert spans[0] == spans[1] and spans[0][2][1] > 3.8  # both reach the higher flight


def test_compare_and_sweep_explain_every_option():
    """Each option of pil-compare says what it does (--seed, --duration, --out had nothing),
    and pil-sweep's said ones, --rates with its default (the README's 25, 33, 40, 50, 100 Hz)."""
    from pil_bench.link.loopback import controllers
    from pil_bench.studies.tsmbaadc.cli import _parser

    bare = [a.option_strings for a in _parser(controllers())._actions
            if a.option_strings and not a.help]
    assert bare == []
    code = "import sys; from pil_bench.cli import sweep_main; sys.exit(sweep_main(sys.argv[1:]))"
    out = subprocess.run([sys.executable, "-c", code, "--help"], capture_output=True, text=True,
                         timeout=60, env={**__import__("os").environ, "COLUMNS": "1000"})
    assert out.returncode == 0
    helps, opt = {}, None  # each option's text after it, its help on the next lines or not
    for line in out.stdout.splitlines():
        if line.strip().startswith("-"):
            opt, *rest = line.split()
            metavar = rest and (rest[0].isupper() or rest[0].startswith("{"))
            helps[opt] = rest[1:] if metavar else rest
        elif opt:
            helps[opt] += line.split()
    for opt in ("--controller", "--param-set", "--link", "--duration", "--out", "--rates"):
        assert helps[opt], opt
    assert "(default 25,33,40,50,100)" in " ".join(helps["--rates"])
