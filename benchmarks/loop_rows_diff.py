"""Whether a change to the step loop left our contract's rows as they were: the same lockstep
flights flown by this checkout and by another (e.g. main, exported with
``git archive main | tar -x -C /tmp/main``), their rows compared column by column, bit for bit
(the bytes of each column), the wall-clock columns left out. Prints how many columns were
compared and which differ. ``--every-set`` adds a direct flight of scenario 2 for each parameter
set of each controller (a set named after a rate flown at that rate).

    python benchmarks/loop_rows_diff.py --against /tmp/main
    python benchmarks/loop_rows_diff.py --against /tmp/main --every-set --duration 60
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FLIGHTS = [("scenario2", "fcs1", "inproc", None), ("scenario1", "fcs4", "inproc", None),
           ("scenario2", "fcs2", "serial", None)]
FLY = """
import json
import sys
import numpy as np
from pil_bench.bench import COLUMNS_TIMING, RunOptions, run
from pil_bench.recorder import read_steps
from pil_bench.scenario import load_scenario
out, runs, duration = sys.argv[1], sys.argv[2], float(sys.argv[3])
FLIGHTS = json.loads(sys.argv[4])
data = {}
for name, fcs, link, pset in FLIGHTS:
    rate = float(pset[:-2]) if pset and pset.endswith("hz") else None
    r = run(load_scenario(name), RunOptions(link=link, controller=fcs, param_set=pset,
                                            rate=rate, out=runs, duration=duration))
    flight = f"{name}-{fcs}-{pset or ''}-{link}"
    data[f"{flight}/status"] = np.array(f"{r.status}: {r.reason}")  # some sets crash: compared
    for c, v in read_steps(r.run_dir).items():
        if c not in COLUMNS_TIMING:
            data[f"{flight}/{c}"] = v
np.savez(out, **data)
"""


def every_set() -> list:
    """A direct flight of scenario 2 per parameter set of each controller."""
    sys.path.insert(0, str(ROOT))
    from firmware_stub import fcs

    return [("scenario2", name, "direct", pset) for name in fcs.names()
            for pset in fcs.lookup(name).parameter_sets]


def rows(checkout: Path, tmp: Path, tag: str, duration: float, flights: list) -> dict:
    out = tmp / f"{tag}.npz"
    env = dict(os.environ, PYTHONPATH=str(checkout), PYTHONDONTWRITEBYTECODE="1")
    subprocess.run([sys.executable, "-c", FLY, str(out), str(tmp / f"runs-{tag}"),
                    str(duration), json.dumps(flights)], check=True, env=env, cwd=tmp)
    return dict(np.load(out))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--against", type=Path, required=True, help="the other checkout's root")
    p.add_argument("--duration", type=float, default=20.0, help="seconds per flight")
    p.add_argument("--every-set", action="store_true",
                   help="also a direct flight per parameter set of each controller")
    a = p.parse_args()
    flights = FLIGHTS + (every_set() if a.every_set else [])
    with tempfile.TemporaryDirectory() as tmp:
        mine = rows(ROOT, Path(tmp), "this", a.duration, flights)
        theirs = rows(a.against.resolve(), Path(tmp), "other", a.duration, flights)
    if sorted(mine) != sorted(theirs):
        print("the columns differ:", sorted(set(mine) ^ set(theirs)))
        return 1
    differ = [k for k in mine if mine[k].dtype != theirs[k].dtype  # bit for bit
              or mine[k].shape != theirs[k].shape or mine[k].tobytes() != theirs[k].tobytes()]
    values = sum(v.size for v in mine.values())
    print(f"{len(flights)} flights of {a.duration:g} s, {len(mine)} columns ({values} values) "
          f"compared, {len(differ)} differ{': ' + ', '.join(differ) if differ else ''}")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
