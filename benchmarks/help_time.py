"""How long each command takes to print its --help (issue 18.6, 19.3): wall and CPU time of the
whole process, medians over --repeat runs, each command's runs alternated with the others'.
Prints figures and the machine's load average; asserts nothing.

    python benchmarks/help_time.py --repeat 5
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def once(entry: str) -> tuple[float, float]:
    module, func = entry.split(":")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", f"import {module} as m\ntry:\n    m.{func}(['--help'])"
                    f"\nexcept SystemExit:\n    pass"], cwd=ROOT, capture_output=True, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    a = p.parse_args()
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    got: dict[str, list] = {name: [] for name in scripts}
    for _ in range(a.repeat):
        for name, entry in scripts.items():
            got[name].append(once(entry))
    for name, runs in got.items():
        print(f"{name:14s} --help  wall {statistics.median(w for w, _ in runs):.3f} s  "
              f"CPU {statistics.median(c for _, c in runs):.3f} s  (median of {a.repeat})")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
