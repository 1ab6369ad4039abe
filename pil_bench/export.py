"""pil-export: a run's step rows as steps.csv, for a spreadsheet or any tool that reads CSV.

    pil-export runs/<run>/                     # runs/<run>/steps.csv, every column
    pil-export runs/compare-<time>/            # every run folder under it
    pil-export runs/<run>/ --columns t,x,ref_x
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .recorder import export_csv, step_columns


def _run_folders(paths: list[Path]) -> list[Path]:
    found = []
    for d in paths:
        runs = [d] if (d / "run.json").is_file() else sorted(
            f.parent for f in d.glob("**/run.json"))
        if not runs:
            raise ValueError(f"{d}: not a run folder (no run.json) and no run folder under it")
        found += runs
    return found


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="pil-export",
        description="Write steps.csv in each run folder from its steps.parquet (or the steps.bin "
                    "of a run killed outright): a header line, one line per step, every value "
                    "in the shortest text that reads back to the same float64.")
    p.add_argument("runs", nargs="+", type=Path,
                   help="run folders, or folders holding them (a pil-compare folder)")
    p.add_argument("--columns", default=None, metavar="NAMES",
                   help="comma-separated columns to export, in this order (default: all)")
    a = p.parse_args(argv)
    try:
        for run_dir in _run_folders(a.runs):
            names = None
            if a.columns is not None:
                names = [n.strip() for n in a.columns.split(",") if n.strip()]
                unknown = [n for n in names if n not in step_columns(run_dir)]
                if unknown or not names:
                    raise ValueError(f"--columns: {run_dir} has no column "
                                     f"{', '.join(unknown) or '(none given)'}")
            print(export_csv(run_dir, columns=names))
    except (ValueError, OSError) as err:
        print(f"pil-export: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
