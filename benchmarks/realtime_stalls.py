"""Where a realtime flight's deadline misses fall: one pil-run flight over UDP at wall-clock pace,
then every step sent more than 1 ms late and every missed answer, by step; beside it the same
pace with no flight at all (sleep_until alone, as the step loop sleeps), a loop that never
sleeps, and one that sleeps 1 ms at a time (each wake-up more than 2.5 ms after the last, and the
seconds between those: a stall of the machine's that comes at a period shows as one interval
repeated), to tell the bench's own stalls from the machine's. Prints; asserts nothing.

    python benchmarks/realtime_stalls.py                       # scenario2, fcs1, 250 Hz, 90 s
    python benchmarks/realtime_stalls.py --controller fcs4 --rate 400 --duration 60
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pil_bench.autopilot.base import sleep_until  # noqa: E402
from pil_bench.recorder import read_steps  # noqa: E402


def stalls(late_ms: np.ndarray, over_ms: float = 1.0) -> list[tuple[int, float]]:
    return [(int(k), round(float(late_ms[k]), 1)) for k in np.nonzero(late_ms > over_ms)[0]]


def flight(a) -> None:
    with tempfile.TemporaryDirectory() as out:
        done = subprocess.run([sys.executable, "-m", "pil_bench.cli", a.scenario, "--controller",
                               a.controller, "--link", "udp", "--pace", "realtime", "--rate",
                               str(a.rate), "--duration", str(a.duration), "--quiet", "--out",
                               out], cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)),
                              capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"pil-run failed:\n{done.stderr[-2000:]}")
        (run,) = Path(out).iterdir()
        c = read_steps(run, ["late_ms", "missed"])
    missed = np.nonzero(np.asarray(c["missed"]) > 0)[0]
    print(f"flight: {a.scenario} {a.controller} {a.rate:g} Hz {a.duration:g} s over UDP: "
          f"{missed.size} misses at steps {missed.tolist()}")
    print(f"  sent > 1 ms late (step, ms): {stalls(np.asarray(c['late_ms']))}")


def bare_pace(a) -> None:
    dt, n = 1.0 / a.rate, int(a.duration * a.rate)
    t0 = time.perf_counter() + 0.05
    late = np.empty(n)
    for k in range(n):
        sleep_until(t0 + k * dt)
        late[k] = (time.perf_counter() - (t0 + k * dt)) * 1e3
    print(f"sleep_until alone at {a.rate:g} Hz for {a.duration:g} s, late > 1 ms (step, ms): "
          f"{stalls(late)}")


def gaps(duration: float, nap: float, over: float) -> list:
    """(t s, ms) of each pass of a loop that sleeps ``nap`` s (0: never) and took more than
    ``over`` s since the one before, for ``duration`` s."""
    out, last = [], time.perf_counter()
    start, end = last, last + duration
    while last < end:
        if nap:
            time.sleep(nap)
        now = time.perf_counter()
        if now - last > over:
            out.append((round(now - start, 3), round((now - last) * 1e3, 2)))
        last = now
    return out


def spin(a) -> None:
    print(f"a loop that never sleeps, {a.duration:g} s: gaps > 0.5 ms (t s, ms): "
          f"{gaps(a.duration, 0.0, 0.0005)}")


def naps(a) -> None:
    woke = gaps(a.duration, 0.001, 0.0025)
    between = [round(b[0] - g[0], 3) for g, b in zip(woke, woke[1:])]
    print(f"a loop that sleeps 1 ms, {a.duration:g} s: wake-ups > 2.5 ms apart (t s, ms): {woke}")
    print(f"  seconds between them: {between}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="scenario2")
    p.add_argument("--controller", default="fcs1")
    p.add_argument("--rate", type=float, default=250.0)
    p.add_argument("--duration", type=float, default=90.0)
    a = p.parse_args()
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    flight(a)
    bare_pace(a)
    spin(a)
    naps(a)
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
