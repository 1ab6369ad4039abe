"""Bytes one pil-compare leaves on disk, by kind of file and for its explain/ flights apart; with
--main, the same comparison flown by a checkout of main beside this tree, in the same run of
this script. Prints figures; asserts nothing.

    python benchmarks/compare_size.py                          # pil-compare scenario1
    python benchmarks/compare_size.py --main ../main-ab        # and main's, side by side
    python benchmarks/compare_size.py -- scenario1 --explain-tlogs
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
KINDS = ("mavlink.tlog", "steps.parquet", ".png", "run.json")


def sizes(folder: Path) -> dict:
    """Bytes under ``folder`` by kind (and "other"), and of the flights in explain/."""
    out = dict.fromkeys((*KINDS, "other", "explain/", "total"), 0)
    for f in folder.rglob("*"):
        if not f.is_file():
            continue
        n = f.stat().st_size
        kind = next((k for k in KINDS if f.name.endswith(k)), "other")
        out[kind] += n
        out["total"] += n
        out["explain/"] += n if "explain" in f.relative_to(folder).parts else 0
    return out


def compare(tree: Path, args: list[str], out: Path) -> dict:
    code = (f"import sys; sys.path.insert(0, {str(tree)!r}); from pil_bench.cli import "
            f"compare_main; sys.exit(compare_main(sys.argv[1:]))")
    done = subprocess.run([sys.executable, "-c", code, *args, "--out", str(out)],
                          capture_output=True, text=True, cwd=tree)
    if done.returncode != 0:
        sys.exit(f"pil-compare in {tree} failed:\n{done.stderr[-2000:]}")
    return sizes(next(out.glob("compare-*")))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--main", type=Path, default=None, help="a checkout of main to compare with")
    p.add_argument("args", nargs="*", default=["scenario1"], help="pil-compare's arguments")
    a = p.parse_args()
    trees = [("this tree", HERE)] + ([("main", a.main.resolve())] if a.main else [])
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, tree in trees:
            rows[name] = compare(tree, a.args, Path(tmp) / name.replace(" ", "-"))
    print(f"pil-compare {' '.join(a.args)}: MB (10^6 bytes) on disk")
    print(f"{'kind':<16}" + "".join(f"{name:>12}" for name in rows))
    for kind in (*KINDS, "other", "explain/", "total"):
        print(f"{kind:<16}" + "".join(f"{r[kind] / 1e6:>12.2f}" for r in rows.values()))


if __name__ == "__main__":
    main()
