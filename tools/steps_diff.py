"""Whether two runs flew the same rows: steps.csv of run A against run B, column by column, the
wall-clock timing columns left out. Columns only one run has are named (with whether they are all
zero), not compared.

    python tools/steps_diff.py runs/<before> runs/<after>

Exit status 0 when every shared column is identical (NaN equal to NaN), 1 otherwise.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from pil_bench.bench import COLUMNS_TIMING
from pil_bench.recorder import read_steps


def compare(a: dict, b: dict) -> dict:
    """Per shared column the number of rows that differ; the columns only one side has."""
    shared = [n for n in a if n in b and n not in COLUMNS_TIMING]
    rows = min(len(a["t"]), len(b["t"]))
    differ = {n: int(np.count_nonzero(~((a[n][:rows] == b[n][:rows])
                                        | (np.isnan(a[n][:rows]) & np.isnan(b[n][:rows])))))
              for n in shared}
    return {"rows": (len(a["t"]), len(b["t"])), "differ": {n: k for n, k in differ.items() if k},
            "compared": len(shared),
            "only_a": {n: not a[n].any() for n in a if n not in b},
            "only_b": {n: not b[n].any() for n in b if n not in a}}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("a", type=Path)
    p.add_argument("b", type=Path)
    args = p.parse_args(argv)
    r = compare(read_steps(args.a), read_steps(args.b))
    print(f"rows {r['rows'][0]} vs {r['rows'][1]}; {r['compared']} columns compared, "
          f"{len(r['differ'])} differ" + "".join(f"\n  {n}: {k} rows" for n, k in
                                                  r["differ"].items()))
    for side in ("only_a", "only_b"):
        for n, zero in r[side].items():
            print(f"{side.replace('_', ' in ')}: {n}{' (all zero)' if zero else ''}")
    return 0 if not r["differ"] and r["rows"][0] == r["rows"][1] else 1


if __name__ == "__main__":
    sys.exit(main())
