"""Wall time of one pil-compare at --jobs 1 and at --jobs N, in one run of this script, and
their ratio; checks that both wrote the same tables. Prints figures; asserts nothing.

    python benchmarks/compare_jobs.py                       # scenario2, 25 Hz, jobs 1 and 2
    python benchmarks/compare_jobs.py --jobs 2 --repeats 3 -- scenario1 scenario2 --rates 25,50
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def compare(args: list[str], jobs: int, out: Path) -> tuple[float, dict]:
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", "import sys; from pil_bench.cli import "
                           "compare_main; sys.exit(compare_main(sys.argv[1:]))", *args,
                           "--jobs", str(jobs), "--out", str(out)], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        sys.exit(f"pil-compare --jobs {jobs} failed:\n{done.stderr[-2000:]}")
    tables = json.loads(next(out.glob("compare-*/tables.json")).read_text())
    return wall, tables


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 2)
    p.add_argument("--repeats", type=int, default=1)
    p.add_argument("compare_args", nargs="*", default=["scenario2"])
    a = p.parse_args()
    walls: dict[int, list[float]] = {1: [], a.jobs: []}
    tables = {}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(a.repeats):
            for jobs in walls:
                out = Path(tmp) / f"r{k}-j{jobs}"
                wall, tables[jobs] = compare(a.compare_args, jobs, out)
                walls[jobs].append(wall)
    one, many = statistics.median(walls[1]), statistics.median(walls[a.jobs])
    print(f"pil-compare {' '.join(a.compare_args)} on {os.cpu_count()} cores, median of "
          f"{a.repeats}: --jobs 1 {one:.1f} s, --jobs {a.jobs} {many:.1f} s, "
          f"ratio {one / many:.2f}; same tables: {tables[1] == tables[a.jobs]}")


if __name__ == "__main__":
    main()
