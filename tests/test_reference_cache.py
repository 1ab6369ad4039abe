"""A flight's reference samples kept from one run to the next (pil_bench/trajectory/cache.py):
read back bit for bit as the trajectory samples them, keyed by all they depend on, sampled again
when the file is damaged, and a run that finds them does not import scipy.interpolate."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pil_bench.bench import ReferenceChunks
from pil_bench.errors import ConfigError
from pil_bench.trajectory import cache, check, from_config

ROOT = Path(__file__).resolve().parents[1]
BSPLINE = {"kind": "bspline", "waypoints": [[0, 0, 0], [1, 2, 1], [1, 2, 1], [3, 0, 2]],
           "cruise_speed": 0.5, "min_leg": 2.0, "hold": 1.0}


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("PIL_BENCH_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


def _whole(cfg, dt, steps):
    """The trajectory sampled over the whole run at once, built here (no cache involved)."""
    ref = from_config(cfg).sample(np.arange(steps) * dt)
    return [ref.pos.tolist(), ref.vel.tolist(), ref.acc.tolist(), ref.yaw.tolist(),
            ref.yaw_rate.tolist()]


def _chunked(cfg, dt, steps, chunk=61):
    ref = ReferenceChunks(cfg, dt, steps, chunk=chunk)
    got = [ref(k) for k in range(steps)]
    return [[g[i] for g in got] for i in range(5)], ref


def _setpoints(tmp_path, rows):
    path = tmp_path / "points.csv"
    header = "t,x,y,z,yaw_deg"[:None if len(rows[0]) == 5 else 7]
    path.write_text(header + "\n" + "".join(",".join(map(str, r)) + "\n" for r in rows))
    return check({"kind": "setpoints", "file": str(path)}, tmp_path)


def test_the_kept_samples_are_the_trajectorys_bit_for_bit(cache_dir, tmp_path):
    steps, dt = 1000, 1 / 37
    for cfg in (check(BSPLINE, Path(".")),
                _setpoints(tmp_path, [(0, 0, 0, 0, 0), (4, 1, 2, 1, 90), (9, 3, 0, 2, 200)])):
        assert not cache.known(cfg)
        first, ref = _chunked(cfg, dt, steps)
        assert ref._trajectory is not None  # built and sampled: the first run of this table
        assert cache.known(cfg)
        again, ref = _chunked(cfg, dt, steps)
        assert ref._trajectory is None  # read back, never built
        assert first == again == _whole(cfg, dt, steps)


def test_the_key_holds_the_table_the_file_and_the_step(cache_dir, tmp_path):
    cfg = _setpoints(tmp_path, [(0, 0, 0, 0), (4, 1, 2, 1), (9, 3, 0, 2)])
    _chunked(cfg, 0.04, 300)
    got, ref = _chunked(cfg, 0.02, 300)  # another step
    assert ref._trajectory is not None and got == _whole(cfg, 0.02, 300)
    moved = check(dict(BSPLINE, cruise_speed=0.6), Path("."))
    assert cache.key(moved) != cache.key(check(BSPLINE, Path(".")))
    before = cache.key(cfg)
    _setpoints(tmp_path, [(0, 0, 0, 0), (4, 1, 2, 1.5), (9, 3, 0, 2)])  # the same table, new CSV
    assert cache.key(cfg) != before and not cache.known(cfg)
    got, ref = _chunked(cfg, 0.04, 300)
    assert ref._trajectory is not None and got == _whole(cfg, 0.04, 300)


def test_a_flight_of_another_length_reads_the_first_steps_or_samples_on(cache_dir):
    """After a flight of 300 steps (chunks of 61: four whole, one of 56), one of 200 reads the
    first 200 kept; one of 400 samples on from step 244, the last whole chunk's end (its
    trajectory built), and keeps 400; one of 350 then reads them. Each is the whole run's
    sampling."""
    cfg = check(BSPLINE, Path("."))
    _chunked(cfg, 0.04, 300)
    (kept,) = cache.folder(cfg).glob("*.npy")
    original = ReferenceChunks._sampled
    for steps, built, rows in ((200, False, 300), (400, True, 400), (350, False, 400)):
        sampled = []
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(ReferenceChunks, "_sampled",
                       lambda self, start, seen=sampled: seen.append(start) or original(self,
                                                                                        start))
            got, ref = _chunked(cfg, 0.04, steps)
        assert (ref._trajectory is not None) == built
        assert sampled == ([244, 305, 366] if built else [])
        assert got == _whole(cfg, 0.04, steps) and np.load(kept).shape == (rows, cache.COLUMNS)


def test_a_damaged_file_is_sampled_again_and_rewritten(cache_dir):
    cfg = check(BSPLINE, Path("."))
    _chunked(cfg, 0.04, 500)
    (kept,) = cache.folder(cfg).glob("*.npy")
    kept.write_bytes(kept.read_bytes()[:1000])  # cut short
    got, ref = _chunked(cfg, 0.04, 500)
    assert ref._trajectory is not None and got == _whole(cfg, 0.04, 500)
    assert np.load(kept).shape == (500, cache.COLUMNS)


def test_a_cache_that_cannot_be_written_costs_nothing_but_the_keeping(tmp_path, monkeypatch):
    (tmp_path / "file").write_text("")  # the cache folder's parent is a file: mkdir refuses
    monkeypatch.setenv("PIL_BENCH_CACHE", str(tmp_path / "file" / "cache"))
    cfg = check(BSPLINE, Path("."))
    got, _ = _chunked(cfg, 0.04, 200)
    assert got == _whole(cfg, 0.04, 200) and not cache.known(cfg)


def test_past_the_cap_the_least_recently_used_samples_are_deleted(cache_dir, monkeypatch):
    """Three references of 300 steps where two fit: the one flown least recently goes, its
    folder with it (so it is built again), the one read again since and the newest stay."""
    first, second, third = (check(dict(BSPLINE, cruise_speed=v), Path(".")) for v in (0.4, 0.5,
                                                                                       0.6))
    _chunked(first, 0.04, 300)
    _chunked(second, 0.04, 300)
    (one,) = cache.folder(first).glob("*.npy")
    (two,) = cache.folder(second).glob("*.npy")
    size = one.stat().st_size
    assert size == two.stat().st_size > 300 * cache.COLUMNS * 8  # the samples and npy's header
    now = time.time_ns()
    os.utime(one, ns=(now - 2 * 10**12, now - 2 * 10**12))  # flown long ago ...
    os.utime(two, ns=(now - 10**12, now - 10**12))
    monkeypatch.setattr(cache, "MAX_BYTES", 2 * size + size // 2)
    again, ref = _chunked(first, 0.04, 300)  # ... but the first read again now
    assert ref._trajectory is None
    _chunked(third, 0.04, 300)  # a third file: past the cap
    assert cache.known(first) and cache.known(third) and not cache.known(second)
    assert sorted(p.stat().st_size for p in cache_dir.glob("reference-*/*.npy")) == [size] * 2
    got, ref = _chunked(second, 0.04, 300)
    assert ref._trajectory is not None and got == _whole(second, 0.04, 300)


def test_a_flight_longer_than_the_cache_keeps_is_sampled_as_it_flies(cache_dir, monkeypatch):
    monkeypatch.setattr(cache, "MAX_STEPS", 100)
    cfg = check(BSPLINE, Path("."))
    got, ref = _chunked(cfg, 0.04, 101)
    assert got == _whole(cfg, 0.04, 101) and ref._kept is None and not cache.known(cfg)


def test_a_table_not_kept_is_still_built_by_the_check(cache_dir, tmp_path):
    """Only a table built and sampled before skips the check's building: one that no run kept
    is refused there, a missing file by its kind's own words."""
    with pytest.raises(ConfigError, match="trajectory.file"):
        check({"kind": "setpoints", "file": "absent.csv"}, tmp_path)
    with pytest.raises(ConfigError, match="trajectory.file"):  # one row: no spline
        _setpoints(tmp_path, [(0, 0, 0, 0, 0)])


def test_a_run_that_finds_its_samples_does_not_import_scipy_interpolate(tmp_path):
    """Scenario 1 flown for two seconds and then for one, each in a process of its own: the
    first fits the spline (scipy.interpolate imported), the second reads the first of the
    samples the first kept."""
    code = ("import sys; from pil_bench.cli import main; "
            f"code = main(['scenario1', '--duration', sys.argv[1], '--quiet', '--out', "
            f"{str(tmp_path)!r}]); print(code, 'scipy.interpolate' in sys.modules)")
    env = dict(os.environ, PIL_BENCH_CACHE=str(tmp_path / "cache"))
    outs = [subprocess.run([sys.executable, "-c", code, seconds], cwd=ROOT, env=env,
                           capture_output=True, text=True, timeout=120) for seconds in "21"]
    assert [o.stdout.split()[-2:] for o in outs] == [["0", "True"], ["0", "False"]], \
        [o.stderr[-2000:] for o in outs]
