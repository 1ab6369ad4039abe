"""The same comparison run by this tree and by another checkout, with `pil-compare`: every run
folder's rows compared value by value as benchmarks/same_numbers.py compares one run's (the
wall-clock timing columns left out, a column only one side has named), folders paired in the
order the plan flew them, and tables.json compared leaf by leaf (a leaf is a number, a string,
a boolean or null; a key only one side has is counted, not compared; a run folder's name is
taken as its pair's). Prints what differs (of the numbers that differ, how many and the largest
relative difference); asserts nothing.

    python benchmarks/same_report.py --other /path/to/old/checkout
    python benchmarks/same_report.py --other OLD -- scenario2 --controllers fcs1,fcs4 --no-explain
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from same_numbers import HERE, TIMING, rows, same


def compare(tree: Path, args: list[str], out: Path) -> Path:
    env = dict(os.environ, PYTHONPATH=str(tree))
    code = f"import sys; from pil_bench.cli import compare_main; sys.exit(compare_main({args!r}))"
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, cwd=tree)
    if done.returncode != 0:
        raise SystemExit(f"{tree}: pil-compare {' '.join(args)} failed:\n{done.stderr[-2000:]}")
    return next(out.iterdir())


def folders(report: Path) -> list[Path]:
    """The run folders of one report, comparison flights then explanation flights, each in
    the order they were started (their names begin with their start time)."""
    return [*(d.parent for d in sorted(report.glob("*/run.json"))),
            *(d.parent for d in sorted(report.glob("explain/**/run.json"),
                                       key=lambda p: p.parent.name))]


def leaves(tree, path: str = ""):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from leaves(v, f"{path}/{k}")
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield from leaves(v, f"{path}[{i}]")
    else:
        yield path, tree


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--other", required=True, help="the checkout to compare this tree with")
    p.add_argument("args", nargs="*", default=["scenario1", "scenario2"],
                   help="pil-compare's arguments (after --)")
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        before, after = (compare(tree, [*a.args, "--out", str(Path(tmp) / name)],
                                 Path(tmp) / name)
                         for tree, name in ((Path(a.other).resolve(), "other"), (HERE, "here")))
        runs = [folders(r) for r in (before, after)]
        print(f"pil-compare {' '.join(a.args)}: {a.other} against {HERE}")
        print(f"  run folders: {len(runs[0])} / {len(runs[1])}")
        n_rows = n_values = n_differ = 0
        one_side: set[str] = set()
        for x, y in zip(*runs):
            cx, cy = rows(x), rows(y)
            one_side |= set(cx) ^ set(cy)
            names = [n for n in cx if n in cy and n not in TIMING]
            n_rows += len(cx["t"])
            n_values += len(cx["t"]) * len(names)
            differ = [n for n in names if not same(cx[n], cy[n])]
            if differ:
                n_differ += 1
                print(f"  {x.name} / {y.name}: DIFFERENT in {differ}")
        print(f"  rows {n_rows}, values compared {n_values} (left out: {', '.join(TIMING)}), "
              f"folders differing {n_differ}; columns in one side only: "
              f"{sorted(one_side) or 'none'}")
        renamed = {x.name: y.name for x, y in zip(*runs)}  # names carry their start times
        tables = [dict(leaves(json.loads((r / "tables.json").read_text())))
                  for r in (before, after)]
    tables[0] = {k: renamed.get(v, v) if isinstance(v, str) else v for k, v in tables[0].items()}
    common = tables[0].keys() & tables[1].keys()
    changed = sorted(k for k in common if tables[0][k] != tables[1][k]
                     and not (tables[0][k] != tables[0][k] and tables[1][k] != tables[1][k]))
    print(f"  tables.json: {len(common)} leaves in both, {len(changed)} changed, "
          f"{len(tables[0].keys() - common)} only in {a.other}, "
          f"{len(tables[1].keys() - common)} only here")
    numeric = [k for k in changed if all(isinstance(tables[i][k], (int, float))
                                         and not isinstance(tables[i][k], bool) for i in (0, 1))]
    if numeric:
        rel = max((abs(tables[1][k] - tables[0][k]) / abs(tables[0][k]) if tables[0][k]
                   else abs(tables[1][k]), k) for k in numeric)
        print(f"    numbers among them: {len(numeric)}, the largest relative difference "
              f"{rel[0]:.1e} ({rel[1]}); the other {len(changed) - len(numeric)}:")
    for k in [k for k in changed if k not in numeric][:20]:
        print(f"    {k}: {tables[0][k]!r} / {tables[1][k]!r}")


if __name__ == "__main__":
    main()
