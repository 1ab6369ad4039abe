"""pil-campaign --search run as a user runs it: every trial flown on every sample and recorded;
the best set is the minimum over the trials the table records (recomputed here from the table's
rows, not read from the search's summary); the parameter-set file it writes, flown by pil-run
through pil-fw in its own process with a sample's seed and draws, gives the ISE the search
recorded for that flight; the same seed gives the same trials; --resume of an interrupted search
flies only what the tables lack, each flight once."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import default_signals
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from scipy.stats import wilcoxon
from test_campaign import CLI, ENV, TIMING, _cells

from pil_bench.campaign import draws, spec, table

TRIALS, SAMPLES, HELD = 3, 2, 2
SEARCH = f"""
name = "gains"
seed = 11
samples = {SAMPLES}
scenarios = ["scenario2"]
duration = 2.0

[[controllers]]
name = "fcs4"
param_set = "25hz"

[dispersions."wind.w20"]
distribution = "uniform"
low = 0.0
high = 25.0

[search]
controller = "fcs4-25hz"
trials = {TRIALS}
held_back = {HELD}
objective = ["ise_x", "ise_y"]
set_name = "found"

[search.gains.k1_x]
low = 0.05
high = 2.0
log = true

[search.gains.k1_y]
low = 0.1
high = 1.5
"""
GAINS = {"k1_x": (0.05, 2.0), "k1_y": (0.1, 1.5)}


def _cli(*args, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", CLI, *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=ENV)


def _raw(folder: Path) -> list[dict]:
    """Every row of every part of a table, as pyarrow reads the folder: a flight counted twice
    would be here twice."""
    return pq.read_table(folder / "table").to_pylist()


def _by_label(rows: list[dict]) -> dict:
    out: dict = {}
    for r in rows:
        out.setdefault(r["label"], []).append(r)
    return out


def _objective(rows: list[dict]) -> float:
    """The objective of [search] (ise_x + ise_y, the mean over the trial's flights), every
    flight completed."""
    assert all(r["status"] == "completed" for r in rows)
    return float(np.mean([r["ise_x"] + r["ise_y"] for r in rows]))


@pytest.fixture(scope="module")
def searched(tmp_path_factory):
    """The search flown once, as a user runs it (progress shown): its file, folder and output."""
    tmp = tmp_path_factory.mktemp("search")
    path = tmp / "gains.toml"
    path.write_text(SEARCH)
    out = _cli(path, "--search", "--jobs", 1, "--out", tmp / "out")
    assert out.returncode == 0, out.stderr
    return path, tmp / "out" / "campaign-gains", out


def test_every_trial_is_recorded_and_the_best_is_their_minimum(searched):
    path, folder, out = searched
    rows = _raw(folder / "search")
    trials = _by_label(rows)
    assert sorted(trials) == [f"fcs4-25hz-trial{k}" for k in range(TRIALS)]
    # every trial on every sample of the campaign: the same samples, draws and seeds
    plan = {f.sample: f for f in draws.flights(spec.load(path))}
    for flown in trials.values():
        assert sorted(r["sample"] for r in flown) == list(range(SAMPLES))
        for r in flown:
            assert r["seed"] == plan[r["sample"]].seed
            assert r["d:wind.w20"] == plan[r["sample"]].draws["wind.w20"]
        gains = {(r["d:gain:k1_x"], r["d:gain:k1_y"]) for r in flown}
        assert len(gains) == 1  # one suggestion per trial, flown on each sample
        for n, v in zip(GAINS, gains.pop()):
            assert GAINS[n][0] <= v <= GAINS[n][1]
    assert len({(r["d:gain:k1_x"], r["d:gain:k1_y"]) for r in rows}) == TRIALS
    j = {label: _objective(flown) for label, flown in trials.items()}
    best = min(j, key=j.get)
    best_gains = {n: trials[best][0][f"d:gain:{n}"] for n in GAINS}
    # the file written: the best trial's gains over the entry's set, read as TOML here
    written = tomllib.loads((folder / "found.toml").read_text())
    assert written == {"controller": "fcs4", "name": "found", "base": "25hz",
                       "params": best_gains}
    summary = json.loads((folder / "search.json").read_text())
    assert len(summary["trials"]) == TRIALS
    assert summary["best"]["params"] == best_gains
    assert summary["best"]["objective"] == pytest.approx(j[best], rel=1e-12)
    assert f"search: best of {TRIALS} trials J = {j[best]:.4g}" in out.stderr
    for k in range(TRIALS):  # each trial's line, as it ends
        assert f"trial {k}: J = {j[f'fcs4-25hz-trial{k}']:.4g} " in out.stderr


def test_the_best_set_and_the_entry_as_given_fly_the_held_back_samples(searched):
    path, folder, _ = searched
    rows = _raw(folder / "held-back")
    written = tomllib.loads((folder / "found.toml").read_text())["params"]
    given = {r["sample"]: r for r in rows if r["label"] == "fcs4-25hz"}
    best = {r["sample"]: r for r in rows if r["label"] == "fcs4-25hz-best"}
    # samples no trial flew, each flown by both
    assert sorted(given) == sorted(best) == list(range(SAMPLES, SAMPLES + HELD))
    assert len(rows) == 2 * HELD
    for r in best.values():
        assert {n: r[f"d:gain:{n}"] for n in GAINS} == written
    a = np.array([best[k]["ise_x"] + best[k]["ise_y"] for k in sorted(best)])
    b = np.array([given[k]["ise_x"] + given[k]["ise_y"] for k in sorted(given)])
    held = json.loads((folder / "search.json").read_text())["held_back"]
    assert held["pairs"] == HELD and held["best_lower_at"] == int(np.sum(a < b))
    assert held["best"]["mean"] == pytest.approx(a.mean(), rel=1e-12)
    assert held["given"]["mean"] == pytest.approx(b.mean(), rel=1e-12)
    assert held["p_value"] == pytest.approx(wilcoxon(a, b, alternative="less").pvalue)
    # recommended only if it holds on the held-back samples: lower mean, one-sided p < 0.05
    p = wilcoxon(a, b, alternative="less").pvalue if np.any(a != b) else 1.0
    assert held["beats_given"] == bool(a.mean() < b.mean() and p < 0.05)
    said = [ln for ln in searched[2].stderr.splitlines() if ln.startswith("search: best of")]
    assert len(said) == 1
    assert (f"--param-set {folder / 'found.toml'})" in said[0]) == held["beats_given"], said


def test_pil_run_flies_the_written_set_to_the_ise_the_search_recorded(searched, tmp_path):
    """The best trial's flight of sample 0 and the best set's flight of a held-back sample,
    flown again by pil-run with the file (over UDP: pil-fw reads it in its own process), the
    flight's seed and its draw as --set: the same ISE, bit for bit."""
    path, folder, _ = searched
    found = folder / "found.toml"
    params = tomllib.loads(found.read_text())["params"]
    trial = [r for r in _raw(folder / "search") if r["sample"] == 0
             and {n: r[f"d:gain:{n}"] for n in GAINS} == params]
    held = [r for r in _raw(folder / "held-back") if r["label"] == "fcs4-25hz-best"][:1]
    assert len(trial) == 1 and len(held) == 1
    for row in trial + held:
        out = subprocess.run(
            [sys.executable, "-m", "pil_bench.cli", "scenario2", "--param-set", str(found),
             "--link", "udp", "--seed", str(row["seed"]), "--duration", "2",
             "--set", f"wind.w20={row['d:wind.w20']!r}", "--json", "--quiet",
             "--out", str(tmp_path)], capture_output=True, text=True, timeout=300, env=ENV)
        assert out.returncode == 0, out.stderr
        flown = json.loads(out.stdout)
        assert flown["controller"] == "fcs4" and flown["param_set"] == "25hz"
        assert flown["status"] == "completed"
        assert [flown["ise"][a] for a in "xyz"] == [row[f"ise_{a}"] for a in "xyz"], row["key"]


def _flights(folder: Path) -> dict:
    """A search's flights by key, both tables, without the wall-clock columns."""
    return {r["key"] + "@" + part: {k: v for k, v in _cells(r).items() if k not in TIMING}
            for part in ("search", "held-back") for r in table.read(folder / part)}


def test_the_same_seed_gives_the_same_search_whatever_the_workers(searched, tmp_path):
    path, folder, _ = searched
    out = _cli(path, "--search", "--jobs", 2, "--out", tmp_path, "--quiet")
    assert out.returncode == 0, out.stderr
    again = tmp_path / "campaign-gains"
    one, two = (json.loads((f / "search.json").read_text()) for f in (folder, again))
    assert one["trials"] == two["trials"] and one["held_back"] == two["held_back"]
    assert _flights(again) == _flights(folder)
    assert (again / "found.toml").read_text() == (folder / "found.toml").read_text()


def test_resume_of_an_interrupted_search_flies_only_what_is_missing(searched, tmp_path):
    """The search's folder as an interruption in trial 1 leaves it (whole parts: trial 0 and
    one flight of trial 1, no held-back flight, no summary): --resume replays trial 0 from the
    table, flies the three trial flights and the held-back flights missing, each once, and
    ends with the search flown whole."""
    path, folder, _ = searched
    copy = tmp_path / "campaign-gains"
    shutil.copytree(folder, copy)
    kept = [r for r in table.read(copy / "search")
            if r["label"] == "fcs4-25hz-trial0"
            or (r["label"] == "fcs4-25hz-trial1" and r["sample"] == 0)]
    assert len(kept) == SAMPLES + 1
    shutil.rmtree(copy / "search" / "table")
    shutil.rmtree(copy / "held-back")
    (copy / "search" / "table").mkdir()
    pq.write_table(pa.Table.from_pylist(kept), copy / "search" / "table" / "part-000000.parquet")
    for name in ("search.json", "found.toml", "report.md"):
        (copy / name).unlink(missing_ok=True)
    out = _cli(path, "--search", "--jobs", 1, "--out", tmp_path, "--quiet", "--resume")
    assert out.returncode == 0, out.stderr
    rows = _raw(copy / "search")
    assert len(rows) == len({r["key"] for r in rows}) == TRIALS * SAMPLES
    new = pq.read_table(sorted((copy / "search" / "table").glob("part-*"))[1:]
                        ).to_pylist()  # the parts --resume wrote: the flights it flew
    assert sorted(r["key"] for r in new) == sorted(
        r["key"] for r in table.read(folder / "search") if r["key"] not in
        {k["key"] for k in kept})
    held = _raw(copy / "held-back")
    assert len(held) == len({r["key"] for r in held}) == 2 * HELD
    # the flights held were not flown again: every cell the same, their wall times too
    by_key = {r["key"]: r for r in rows}
    assert all(_cells(by_key[k["key"]]) == _cells(k) for k in kept)
    assert _flights(copy) == _flights(folder)
    one, two = (json.loads((f / "search.json").read_text()) for f in (folder, copy))
    assert one["trials"] == two["trials"] and one["held_back"] == two["held_back"]
    assert (copy / "found.toml").read_text() == (folder / "found.toml").read_text()


def test_each_trials_progress_counts_its_own_flights(searched):
    """Not --quiet: a progress bar on stderr per trial and one for the held-back flights, each
    counting the flights of its own plan (not the rows of the trials before it)."""
    import re

    _, _, out = searched
    bars = re.findall(r"^(trial \d+|held-back) .*? (\d+)/(\d+) .*ETA", out.stderr, re.M)
    assert [b[0] for b in bars] == [f"trial {k}" for k in range(TRIALS)] + ["held-back"]
    assert [(int(b[1]), int(b[2])) for b in bars] == [(SAMPLES, SAMPLES)] * TRIALS + [
        (2 * HELD, 2 * HELD)]


@pytest.mark.slow
def test_ctrl_c_in_a_search_and_resume_give_the_search_flown_whole(searched, tmp_path):
    """SIGINT to the process group (a terminal's Ctrl-C) once trial 0's flights are in the
    table: exit 130 with --resume named; --resume then flies what is missing, each flight once,
    the rows held not flown again, and ends with the uninterrupted search's trials and set."""
    import os
    import signal
    import time

    path, folder, _ = searched
    proc = subprocess.Popen(default_signals.argv([sys.executable, "-c", CLI, str(path),
                                                  "--search", "--jobs", "1", "--out",
                                                  str(tmp_path), "--quiet"]),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
                            start_new_session=True)
    parts = tmp_path / "campaign-gains" / "search" / "table"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None and not any(
            parts.glob("part-*.parquet")):
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert "--resume replays the trials and flies the rest" in err
    copy = tmp_path / "campaign-gains"
    held = table.read(copy / "search") + table.read(copy / "held-back")
    assert len(held) < TRIALS * SAMPLES + 2 * HELD
    assert all(r["status"] == "completed" for r in held)
    again = _cli(path, "--search", "--jobs", 1, "--out", tmp_path, "--quiet", "--resume")
    assert again.returncode == 0, again.stderr
    for part, n in (("search", TRIALS * SAMPLES), ("held-back", 2 * HELD)):
        rows = _raw(copy / part)
        assert len(rows) == len({r["key"] for r in rows}) == n
    by_key = {r["key"]: r for r in _raw(copy / "search") + _raw(copy / "held-back")}
    assert all(_cells(by_key[r["key"]]) == _cells(r) for r in held)
    assert _flights(copy) == _flights(folder)
    one, two = (json.loads((f / "search.json").read_text()) for f in (folder, copy))
    assert one["trials"] == two["trials"] and one["held_back"] == two["held_back"]
    assert (copy / "found.toml").read_text() == (folder / "found.toml").read_text()
