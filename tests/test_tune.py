"""The study's tuning tool (python -m pil_bench.studies.tsmbaadc.tune), the random search that
found the FCS2/FCS3 `matched` sets: it logs every evaluation, reports the best it logged (never
worse than its start), penalises effort over the caps, and keeps no run folders."""

from __future__ import annotations

import importlib
import json
import math
import subprocess
import sys

import pytest


def _tune():
    return importlib.reload(importlib.import_module("pil_bench.studies.tsmbaadc.tune"))


def test_the_search_logs_every_evaluation_and_reports_the_best_it_logged(tmp_path, capsys,
                                                                         monkeypatch):
    """On an objective known in closed form (a bowl at xy_c1 = 3, xy_k2 = 0.5, minimum 1), from a
    start away from it: every evaluation is logged with the objective's value at its
    parameters, the best printed is the logged evaluation with the least J, no more than the
    start's J, and the search has found better than the start."""
    tune = _tune()

    def bowl(params):
        return 1.0 + math.log(params["xy_c1"] / 3.0) ** 2 + math.log(params["xy_k2"] / 0.5) ** 2

    monkeypatch.setattr(tune, "objective", lambda sc, c, pset, params, *a: bowl(params))
    rc = tune.main(["fcs3", "--gains", "xy_c1,xy_k2", "--start", "xy_c1=12", "--start",
                    "xy_k2=4", "--budget", "40", "--rng", "3", "--out", str(tmp_path)])
    assert rc == 0
    rows = [json.loads(line) for line in (tmp_path / "tune.jsonl").read_text().splitlines()]
    assert [r["k"] for r in rows] == list(range(41))
    assert all(r["J"] == pytest.approx(bowl(r["params"])) for r in rows)
    assert rows[0]["params"] == {"xy_c1": 12.0, "xy_k2": 4.0}
    best = min(rows, key=lambda r: r["J"])
    printed = capsys.readouterr().out.strip().splitlines()[-1]
    assert printed == "best: " + " ".join(f"--param {n}={v:.4g}"
                                          for n, v in best["params"].items())
    assert best["J"] < rows[0]["J"]


def test_the_objective_penalises_effort_above_the_caps(tmp_path):
    tune = _tune()
    from pil_bench.scenario import load_scenario

    sc = load_scenario("scenario2")
    out = tmp_path
    free = tune.objective([sc], "fcs1", None, {}, 25.0, [3], out, None, 6.0)
    caps = {("scenario2", 3): {"u_z": 1e-9, "u_phi": 1e9, "u_theta": 1e9, "u_psi": 1e9}}
    capped = tune.objective([sc], "fcs1", None, {}, 25.0, [3], out, caps, 6.0)
    assert capped > 100.0 * free > 0.0


def test_bad_arguments_are_refused_by_name(tmp_path, capsys):
    tune = _tune()
    for argv, words in ((["fcs9", "--gains", "x"], "fcs9"),
                        (["fcs3", "--param-set", "nope", "--gains", "xy_c1"], "nope"),
                        (["fcs3", "--gains", "xy_c1,bogus"], "bogus"),
                        (["fcs3", "--gains", "xy_c1", "--start", "xy_c1=abc"], "abc"),
                        (["fcs3", "--gains", "xy_c1", "--scenarios", "scenario9"], "scenario9")):
        with pytest.raises(SystemExit) as err:
            tune.main(argv + ["--out", str(tmp_path)])
        assert err.value.code == 2
        assert words in capsys.readouterr().err


def test_without_adds_the_flights_with_that_source_off(tmp_path, monkeypatch, capsys):
    """--without uncertainty flies each scenario again on the plant of the controller's own
    model; those flights get no IADU cap, the scenario as written does."""
    tune = _tune()
    flown, fly = [], tune._fly

    def record(sc, controller, *args):
        flown.append((sc.name, controller, "uncertainty" in sc.sources_on()))
        return fly(sc, controller, *args)

    monkeypatch.setattr(tune, "_fly", record)
    rc = tune.main(["fcs3", "--gains", "xy_c1", "--scenarios", "scenario2", "--seeds", "3",
                    "--duration", "4", "--budget", "1", "--match-iadu", "fcs4",
                    "--without", "uncertainty", "--out", str(tmp_path)])
    assert rc == 0
    assert flown[0] == ("scenario2", "fcs4", True)  # the only cap: the scenario as written
    assert sorted(set(flown[1:])) == [("scenario2", "fcs3", True),
                                      ("scenario2-uncertainty", "fcs3", False)]
    assert len(flown) == 1 + 2 * 2  # the cap, then start and one trial, each on both flights
    with pytest.raises(SystemExit) as err:
        tune.main(["fcs3", "--gains", "xy_c1", "--without", "rain", "--out", str(tmp_path)])
    assert err.value.code == 2 and "--without" in capsys.readouterr().err


def test_the_command_runs_as_a_module(tmp_path):
    out = subprocess.run([sys.executable, "-m", "pil_bench.studies.tsmbaadc.tune", "fcs1",
                          "--gains", "MPC_XY_P", "--scenarios", "scenario2", "--seeds", "3",
                          "--duration", "2", "--budget", "0", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "best: --param MPC_XY_P=0.95"  # the set's
    assert [p.name for p in tmp_path.iterdir()] == ["tune.jsonl"]  # no run folders left behind
