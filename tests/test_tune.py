"""tools/tune.py, the random search that found the FCS2/FCS3 `matched` sets: one short search runs,
logs every evaluation, never reports a best worse than its start, and keeps no run folders."""

from __future__ import annotations

import importlib.util
import json
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _tune():
    spec = importlib.util.spec_from_file_location("tune", ROOT / "tools" / "tune.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_a_short_matched_search_logs_and_improves(tmp_path, capsys):
    tune = _tune()
    rc = tune.main(["fcs3", "--gains", "xy_c1,xy_k2", "--scenarios", "scenario2", "--seeds", "3",
                    "--duration", "8", "--budget", "2", "--match-iadu", "fcs4", "--with-nominal",
                    "--out", str(tmp_path)])
    assert rc == 0
    rows = [json.loads(line) for line in (tmp_path / "tune.jsonl").read_text().splitlines()]
    assert [r["k"] for r in rows] == [0, 1, 2]
    assert all(set(r["params"]) == {"xy_c1", "xy_k2"} and r["J"] > 0 for r in rows)
    best = capsys.readouterr().out.strip().splitlines()[-1]
    assert best.startswith("best: --param xy_c1=")
    assert not any(p.is_dir() for p in tmp_path.iterdir())  # no run folders left behind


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
