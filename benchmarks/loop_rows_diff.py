"""Whether a change to the step loop left our contract's rows as they were: the same lockstep
flights flown by this checkout and by another (e.g. main, exported with
``git archive main | tar -x -C /tmp/main``), their rows compared column by column, the wall-clock
columns left out. Prints how many columns were compared and which differ.

    python benchmarks/loop_rows_diff.py --against /tmp/main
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
FLIGHTS = [("scenario2", "fcs1", "inproc"), ("scenario1", "fcs4", "inproc"),
           ("scenario2", "fcs2", "serial")]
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
for name, fcs, link in FLIGHTS:
    r = run(load_scenario(name), RunOptions(link=link, controller=fcs, out=runs,
                                            duration=duration))
    assert r.status == "completed", r.reason
    for c, v in read_steps(r.run_dir).items():
        if c not in COLUMNS_TIMING:
            data[f"{name}-{fcs}-{link}/{c}"] = v
np.savez(out, **data)
"""


def rows(checkout: Path, tmp: Path, tag: str, duration: float) -> dict:
    out = tmp / f"{tag}.npz"
    env = dict(os.environ, PYTHONPATH=str(checkout), PYTHONDONTWRITEBYTECODE="1")
    subprocess.run([sys.executable, "-c", FLY, str(out), str(tmp / f"runs-{tag}"),
                    str(duration), json.dumps(FLIGHTS)], check=True, env=env, cwd=tmp)
    return dict(np.load(out))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--against", type=Path, required=True, help="the other checkout's root")
    p.add_argument("--duration", type=float, default=20.0, help="seconds per flight")
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        mine = rows(ROOT, Path(tmp), "this", a.duration)
        theirs = rows(a.against.resolve(), Path(tmp), "other", a.duration)
    if sorted(mine) != sorted(theirs):
        print("the columns differ:", sorted(set(mine) ^ set(theirs)))
        return 1
    differ = [k for k in mine if not np.array_equal(mine[k], theirs[k], equal_nan=True)]
    print(f"{len(FLIGHTS)} flights of {a.duration:g} s, {len(mine)} columns compared, "
          f"{len(differ)} differ{': ' + ', '.join(differ) if differ else ''}")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
