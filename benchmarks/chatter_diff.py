"""How far this tree's chatter figures are from another checkout's (e.g. main before the
campaign rows' chatter took the four inputs at once): lean direct flights of 60 s (scenario 2
with FCS1..FCS4 at their default sets and FCS4 at 25hz, scenario 1 with FCS4; seeds 0..2), each
input's chatter parts computed by this tree's ``chatters`` on the four stacked inputs and by the
other checkout's ``chatter`` on each input alone, from the same rows. Prints the largest
relative and absolute differences and whether every verdict agrees; asserts nothing.

    python benchmarks/chatter_diff.py --other /path/to/main
"""

from __future__ import annotations

import argparse
import importlib.util
import tempfile
from pathlib import Path

import numpy as np

from pil_bench import bench, plant
from pil_bench.metrics import WRENCH, chatters, wrench
from pil_bench.recorder import read_steps
from pil_bench.scenario import load_scenario

FLIGHTS = [("scenario2", "fcs4", "25hz"), ("scenario2", "fcs1", None), ("scenario1", "fcs4", None),
           ("scenario2", "fcs2", None), ("scenario2", "fcs3", None)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--other", required=True, help="the other checkout's root")
    ap.add_argument("--seeds", type=int, default=3)
    a = ap.parse_args()
    spec = importlib.util.spec_from_file_location(
        "other_metrics", Path(a.other).resolve() / "pil_bench" / "metrics.py")
    other = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(other)
    worst_rel = worst_abs = 0.0
    n = 0
    verdicts = True
    with tempfile.TemporaryDirectory() as out:
        for name, fcs, pset in FLIGHTS:
            sc = load_scenario(name)
            full = dict(zip(WRENCH, plant.authority(plant.PlantParams.from_vehicle(sc.vehicle))))
            for seed in range(a.seeds):
                r = bench.run(sc, bench.RunOptions(link="direct", controller=fcs, param_set=pset,
                                                   duration=60, lean=True, internals=False,
                                                   out=Path(out), seed=seed))
                cols = read_steps(r.run_dir, list(WRENCH) + [f"cmd_{u}" for u in WRENCH])
                us = np.stack([wrench(cols, u) for u in WRENCH])
                here = chatters(us, [full[u] for u in WRENCH])
                for k, u in enumerate(WRENCH):
                    theirs = other.chatter(us[k], full[u])
                    verdicts &= theirs["chattering"] == here[k]["chattering"]
                    for key in ("switching", "broadband", "line_ratio"):
                        x, y = theirs[key], here[k][key]
                        worst_rel = max(worst_rel, abs(x - y) / abs(x) if x else abs(y))
                        if key != "line_ratio":  # fractions of the authority
                            worst_abs = max(worst_abs, abs(x - y))
                        n += 1
    print(f"{len(FLIGHTS) * a.seeds} flights, {n} chatter figures: largest relative difference "
          f"{worst_rel:.1e}, largest absolute difference of a part {worst_abs:.1e} (fraction of "
          f"the authority); verdicts {'all the same' if verdicts else 'DIFFERENT'}")


if __name__ == "__main__":
    main()
