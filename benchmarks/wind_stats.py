"""The Dryden wind's figures: variance and spectrum against MIL-F-8785C at 25 and 250 Hz (the
records and formulas of tests/test_wind.py), what a naive ZOH filter gives, the cost of one
sample, and the peak wind speed of the scenarios' settings over many seeds. Prints; asserts
nothing.

    python benchmarks/wind_stats.py               # about a minute on 2 cores
    python benchmarks/wind_stats.py --seeds 200   # the seeds of docs/disturbances.md's table
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import scipy.signal

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]  # pil_bench from this tree, installed or not
import test_wind as tw  # noqa: E402  (the test's records and continuous-time formulas)

from pil_bench.scenario import load_scenario  # noqa: E402
from pil_bench.wind import DrydenWind, filter_table  # noqa: E402


def record(fs: float) -> np.ndarray:
    wind = tw.make(fs)
    dt = 1.0 / fs
    return tw.to_wind_frame(np.array([wind.sample(k * dt, tw.H)
                                      for k in range(int(tw.DURATION * fs))]))


def psd_bands(gusts: np.ndarray, fs: float) -> np.ndarray:
    f, psd = scipy.signal.welch(gusts, fs=fs, nperseg=int(100 * fs))
    log_ratio = np.log10(psd[:, 1:] / tw.dryden_psd_one_sided_hz(f[1:]))
    f = f[1:]
    return np.array([log_ratio[:, (f >= lo) & (f < hi)].mean(axis=1)
                     for lo, hi in zip(tw.PSD_BANDS[:-1], tw.PSD_BANDS[1:])]).T


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, default=50)
    a = p.parse_args()
    print(f"record: {tw.DURATION:g} s at h = {tw.H} m, W20 = mean = {tw.W20} m/s, seed {tw.SEED}")
    recs = {fs: record(fs) for fs in (25, 250)}
    for fs, g in recs.items():
        r = tw.variance_ratios(g)
        bands = 10.0 ** psd_bands(g, fs) - 1.0
        print(f"{fs:>4} Hz  variance / sigma^2  u {r[0]:.3f}  v {r[1]:.3f}  w {r[2]:.3f}   "
              f"PSD worst band u {abs(bands[0]).max():.1%} v {abs(bands[1]).max():.1%} "
              f"w {abs(bands[2]).max():.1%}   band average "
              f"{', '.join(f'{abs(x):.1%}' for x in 10.0 ** psd_bands(g, fs).mean(axis=1) - 1)}")
    rng = np.random.default_rng(tw.SEED)
    n25, n250 = tw.naive_gusts(25, 2000.0, rng), tw.naive_gusts(250, 2000.0, rng)
    print("naive ZOH filter, variance / sigma^2 at 25 -> 250 Hz: "
          + ", ".join(f"{x:.4f} -> {y:.4f}" for x, y in zip(tw.variance_ratios(n25),
                                                             tw.variance_ratios(n250))))
    cfg = load_scenario("scenario2").data["wind"]
    builds = []
    for seed in range(5):
        filter_table.cache_clear()  # a process's first wind: the table is computed
        t0 = time.perf_counter()
        wind = DrydenWind.from_config(cfg, 0.04, np.random.default_rng(seed))
        builds.append((time.perf_counter() - t0) * 1e3)
    print(f"the filter table (a process's first wind), 25 Hz: median "
          f"{statistics.median(builds):.1f} ms of 5")
    costs = []
    for _ in range(5):
        t0 = time.perf_counter()
        for k in range(2500):
            wind.sample(k * 0.04, 1.0 + 14.0 * k / 2500)  # climbing from 1 to 15 m
        costs.append((time.perf_counter() - t0) / 2500 * 1e6)
    print(f"one sample, 25 Hz, climbing 1-15 m: median {statistics.median(costs):.2f} us "
          f"of 5 flights of 2500 steps")
    print(f"peak total wind speed between 15 and 100 s over {a.seeds} seeds, the scenarios' "
          f"[wind] (w20 {cfg['w20']}, mean {cfg['mean_speed']} m/s):")
    for h in (1.0, 3.0, 5.0, 15.0):
        peaks, means = [], []
        for seed in range(a.seeds):
            w = DrydenWind.from_config(cfg, 0.04, np.random.default_rng(seed))
            v = np.array([w.sample(k * 0.04, h) for k in range(2500)])[375:]
            speed = np.sqrt((v ** 2).sum(axis=1))
            peaks.append(float(speed.max()))
            means.append(float(speed.mean()))
        q = np.percentile(peaks, [5, 50, 95])
        print(f"  at {h:>4g} m: peak median {q[1]:.1f} m/s (5-95 %: {q[0]:.1f}-{q[2]:.1f}), "
              f"mean speed {statistics.mean(means):.1f} m/s")


if __name__ == "__main__":
    main()
