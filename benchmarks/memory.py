"""Memory of a long flight: the resident set size (VmRSS of /proc/self/status) sampled during
the flight, and the peak (resource's ru_maxrss, the flight's end included), for this tree and,
beside it, a checkout of main flying a shorter flight. Each flight in a process of its own,
in-process link, lockstep. Prints figures; asserts nothing.

    python benchmarks/memory.py                                # 3600 s at 400 Hz, FCS1; main 120 s
    python benchmarks/memory.py --main /work/main --main-duration 120
    python benchmarks/memory.py --duration 600 --main ''       # this tree only

Target (issue 19.1): 3600 s at 400 Hz with peak RSS under 300 MB and RSS flat (+-10 %) from
minute 5 to the end.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]

FLIGHT = """if True:
    import json, resource, sys, time
    from pathlib import Path
    from pil_bench.bench import RunOptions, run
    from pil_bench.scenario import load_scenario

    scenario, controller, duration, rate, out, every = sys.argv[1:7]
    rate, every = float(rate), float(every)
    samples = []

    def rss_mb():
        for line in open("/proc/self/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    stride = max(1, round(every * rate / 50)) * 50  # progress comes every 50 steps
    def progress(done, total):
        if done % stride == 1 or done == total:
            samples.append(((done - 1) / rate, rss_mb()))
    cpu = time.process_time()
    r = run(load_scenario(scenario), RunOptions(controller=controller, rate=rate,
            duration=float(duration), out=Path(out), progress=progress))
    samples.append(((r.timing["steps_flown"]) / rate, rss_mb()))  # after the run's end
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"status": r.status, "reason": r.reason, "samples": samples,
                      "peak_mb": peak, "cpu_s": time.process_time() - cpu,
                      "steps": r.timing["steps_flown"]}))
"""


def fly(tree: Path, scenario: str, controller: str, duration: float, rate: float,
        every: float) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    with tempfile.TemporaryDirectory() as out:
        done = subprocess.run([sys.executable, "-c", FLIGHT, scenario, controller, str(duration),
                               str(rate), out, str(every)], env=env, capture_output=True,
                              text=True, cwd=tree)
    if done.returncode != 0:
        raise SystemExit(f"{tree}: the flight failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def summary(name: str, tree: Path, r: dict, rate: float, flat_from: float) -> None:
    samples = r["samples"]
    print(f"\n{name} ({tree}): {r['steps']} steps at {rate:g} Hz, {r['status']}, "
          f"{r['cpu_s']:.0f} s CPU")
    print("  flight time s   RSS MB")
    end = samples[-1][0]
    marks = sorted({0.0, 60.0, flat_from, end / 2, end} | {m for m in (600.0, 1200.0, 1800.0,
                                                                       2400.0, 3000.0) if m < end})
    for m in marks:
        t, rss = min(samples[:-1], key=lambda s: abs(s[0] - m))
        print(f"  {t:12.0f}   {rss:7.1f}")
    print(f"  after the end    {samples[-1][1]:7.1f}")
    flying = [s for s in samples[:-1] if s[0] >= flat_from]
    if flying:
        lo, hi = min(s[1] for s in flying), max(s[1] for s in flying)
        mid = (lo + hi) / 2
        print(f"  from {flat_from:.0f} s to the end of the flight: {lo:.1f}..{hi:.1f} MB "
              f"(+-{100 * (hi - lo) / 2 / mid:.1f} % about {mid:.1f}), {len(flying)} samples")
    first, last = samples[0], samples[-2]
    if last[0] > first[0]:
        per_step = (last[1] - first[1]) * 2**20 / ((last[0] - first[0]) * rate)
        print(f"  growth over the flight: {per_step:.0f} bytes per step")
    print(f"  peak RSS (ru_maxrss, the end included): {r['peak_mb']:.1f} MB")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="scenario2")
    p.add_argument("--controller", default="fcs1")
    p.add_argument("--rate", type=float, default=400.0)
    p.add_argument("--duration", type=float, default=3600.0, help="s, this tree's flight")
    p.add_argument("--main", default="/work/main",
                   help="a checkout of main to fly beside ('' to skip)")
    p.add_argument("--main-duration", type=float, default=120.0, help="s, main's flight")
    p.add_argument("--every", type=float, default=10.0, help="s of flight between RSS samples")
    p.add_argument("--flat-from", type=float, default=300.0,
                   help="s of flight from which RSS should stay flat")
    a = p.parse_args()
    cases = [("this tree", HERE, a.duration)]
    if a.main:
        cases.append(("main", Path(a.main).resolve(), a.main_duration))
    for name, tree, duration in cases:
        r = fly(tree, a.scenario, a.controller, duration, a.rate, a.every)
        summary(name, tree, r, a.rate, min(a.flat_from, duration / 2))


if __name__ == "__main__":
    main()
