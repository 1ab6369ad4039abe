"""A campaign flight's cost in this tree against another checkout's, in one run: a worker process
per tree (each importing its own tree), the same lean direct flights (scenario 2, FCS4 at 25 Hz,
60 s, seeds 0, 1, ...) flown by each in turn, A B A B ..., as pil_bench.campaign.fly flies them
(bench.run, then its row's cells). Prints each tree's medians over the flights of the CPU time
(time.process_time, less disturbed by the other processes of a shared machine than the wall
clock) of the whole flight, of its bench.run and of its row's cells, and of its step loop's wall
time (run.json's loop_s); asserts nothing. The first flight of each worker (imports, caches) is
not counted.

    python benchmarks/flight_ab.py --other /path/to/main --flights 20
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
WORKER = """
import json, sys, tempfile, time
from pathlib import Path
from pil_bench import bench
from pil_bench.campaign.fly import cells
from pil_bench.scenario import load_scenario
sc = load_scenario("scenario2")
with tempfile.TemporaryDirectory() as out:
    for line in sys.stdin:
        seed = int(line)
        c0, w0 = time.process_time(), time.perf_counter()
        r = bench.run(sc, bench.RunOptions(link="direct", controller="fcs4", param_set="25hz",
                                           duration=60, seed=seed, out=Path(out), lean=True,
                                           internals=False))
        c1 = time.process_time()
        cells(r, sc.vehicle)
        c2, w2 = time.process_time(), time.perf_counter()
        print(json.dumps({"cpu": c2 - c0, "wall": w2 - w0, "run": c1 - c0, "cells": c2 - c1,
                          "loop": r.timing["loop_s"], "status": r.status}), flush=True)
"""


def worker(tree: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(tree), PYTHONDONTWRITEBYTECODE="1")
    return subprocess.Popen([sys.executable, "-c", WORKER], env=env, cwd=tree, text=True,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE)


def fly(p: subprocess.Popen, seed: int) -> dict:
    p.stdin.write(f"{seed}\n")
    p.stdin.flush()
    return json.loads(p.stdout.readline())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--other", required=True, help="the checkout to compare this tree with")
    ap.add_argument("--flights", type=int, default=20, help="flights per tree")
    a = ap.parse_args()
    trees = {"other": Path(a.other).resolve(), "here": HERE}
    procs = {k: worker(t) for k, t in trees.items()}
    got: dict = {k: [] for k in trees}
    try:
        for k in procs:  # warm-up
            fly(procs[k], 10_000)
        for seed in range(a.flights):
            order = list(procs) if seed % 2 == 0 else list(procs)[::-1]
            for k in order:
                got[k].append(fly(procs[k], seed))
    finally:
        for p in procs.values():
            p.stdin.close()
            p.wait()
    print(f"{a.flights} flights per tree, scenario 2, FCS4 at 25 Hz, 60 s, lean direct, "
          f"alternated; medians")
    med = {k: {m: statistics.median(f[m] for f in v)
               for m in ("cpu", "wall", "run", "loop", "cells")} for k, v in got.items()}
    for k, t in trees.items():
        m = med[k]
        print(f"  {k:5s} {str(t):40s} flight CPU {m['cpu']:.3f} s (wall {m['wall']:.3f} s), "
              f"loop {m['loop']:.3f} s, cells CPU {m['cells'] * 1e3:.0f} ms")
    print(f"  here / other: flight CPU {med['here']['cpu'] / med['other']['cpu']:.3f}, bench.run "
          f"CPU {med['here']['run'] / med['other']['run']:.3f}, loop "
          f"{med['here']['loop'] / med['other']['loop']:.3f}, cells "
          f"{med['here']['cells'] / med['other']['cells']:.3f}")
    statuses = {k: sorted({f["status"] for f in v}) for k, v in got.items()}
    print(f"  statuses: {statuses}")


if __name__ == "__main__":
    main()
