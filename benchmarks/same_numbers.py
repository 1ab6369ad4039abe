"""The same flight flown by this tree and by a checkout of main beside it, with `pil-run`: their
run.json metrics and their step rows compared value by value (float64 bit patterns, NaN equal
to NaN), the wall-clock timing columns left out, and for each column that differs its largest
difference. Main's steps.csv is read with Python's csv module and float(); this tree's
steps.parquet with pyarrow. Their mavlink.tlog messages too, as pymavlink's tlog reader decodes
them (sender and fields), less what follows the wall clock: the fields that carry the run's
time base (time_usec, time_boot_ms), and the 1 Hz HEARTBEATs of both ends (each sends its own by
wall-clock time: where one falls among the step's frames changes from run to run of one tree,
and the bench's advance its sequence numbers), counted apart. Prints what differs; asserts
nothing.

    python benchmarks/same_numbers.py                          # pil-run scenario2 --controller fcs4
    python benchmarks/same_numbers.py --main /work/main -- scenario1 --controller fcs2 --rate 50
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(HERE))  # this tree's readers (step file, contract), imported where used
TIMING = ("t_send", "t_recv", "rtt_ms", "late_ms")  # wall-clock; retries and missed are not
WALL_CLOCK = ("time_usec", "time_boot_ms")  # tlog fields from the session's time base


def fly(tree: Path, args: list[str], out: Path) -> Path:
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run([sys.executable, "-m", "pil_bench.cli", *args, "--out", str(out)],
                          env=env, capture_output=True, text=True, cwd=tree)
    if done.returncode != 0:
        raise SystemExit(f"{tree}: pil-run {' '.join(args)} failed:\n{done.stderr[-2000:]}")
    return next(out.iterdir())


def rows(folder: Path) -> dict:
    if (folder / "steps.csv").is_file():
        with open(folder / "steps.csv", newline="") as fh:
            lines = list(csv.reader(fh))
        data = np.array([[float(v) for v in line] for line in lines[1:]])
        return {name: data[:, i] for i, name in enumerate(lines[0])}
    from pil_bench.recorder import read_steps

    return read_steps(folder)


def tlog_messages(folder: Path) -> tuple[list[str], int]:
    """Each message of the run's tlog as text (repr: a NaN is the same text as a NaN), and how
    many HEARTBEATs were left out."""
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(folder / "mavlink.tlog"))
    out, beats = [], 0
    while (m := log.recv_msg()) is not None:
        if m.get_type() == "HEARTBEAT":
            beats += 1
            continue
        fields = {k: v for k, v in m.to_dict().items() if k not in WALL_CLOCK}
        out.append(repr((m.get_srcSystem(), m.get_srcComponent(), fields)))
    return out, beats


def same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.all((a.view(np.int64) == b.view(np.int64))
                                              | (np.isnan(a) & np.isnan(b))))


def largest_difference(a: np.ndarray, b: np.ndarray) -> str:
    """The largest |a - b| of a column, and relative to the column's largest |a| (NaNs apart)."""
    if a.shape != b.shape:
        return f"{a.shape} / {b.shape} rows"
    d = np.abs(a - b)
    d = d[~np.isnan(d)]
    scale = np.nanmax(np.abs(a)) if np.any(~np.isnan(a)) else 0.0
    if not d.size:
        return "NaNs apart"
    return f"{d.max():.1e}" + (f" ({d.max() / scale:.1e} of its largest)" if scale > 0 else "")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--main", default="/work/main", help="a checkout of main")
    p.add_argument("args", nargs="*", default=["scenario2", "--controller", "fcs4"],
                   help="pil-run's arguments (after --)")
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        before = fly(Path(a.main).resolve(), a.args, Path(tmp) / "main")
        after = fly(HERE, a.args, Path(tmp) / "here")
        info = [json.loads((d / "run.json").read_text()) for d in (before, after)]
        cols = [rows(d) for d in (before, after)]
        files = [sorted(f.name for f in d.iterdir()) for d in (before, after)]
        tlogs = [tlog_messages(d) if (d / "mavlink.tlog").is_file() else None
                 for d in (before, after)]
    print(f"pil-run {' '.join(a.args)}: main {a.main} against {HERE}")
    print(f"  run folder: main {files[0]}, here {files[1]}")
    for k in ("status", "reason", "steps", "seed", "rate_hz"):
        verdict = "identical" if info[0].get(k) == info[1].get(k) else (
            f"DIFFERENT: {info[0].get(k)!r} / {info[1].get(k)!r}")
        print(f"  run.json {k}: {verdict}")
    m0, m1 = info[0].get("metrics", {}), info[1].get("metrics", {})
    leaves = [(g, k) for g, v in m0.items() if isinstance(v, dict) for k in v]
    off = [f"{g}.{k} {m0[g][k]!r} / {m1.get(g, {}).get(k)!r} (relative "
           f"{abs(m1[g][k] - m0[g][k]) / abs(m0[g][k]):.1e})" for g, k in leaves
           if m0[g][k] != m1.get(g, {}).get(k)]
    same_keys = m0.keys() == m1.keys() and m0.get("iadu_signal") == m1.get("iadu_signal")
    print(f"  run.json metrics ({len(leaves)} figures): "
          + ("identical" if not off and same_keys else "DIFFERENT: " + "; ".join(off)))
    t0, t1 = info[0].get("timing", {}), info[1].get("timing", {})
    counts = [k for k in ("misses", "retries", "steps_flown", "rejected_frames", "stale_answers")
              if t0.get(k) != t1.get(k)]
    print(f"  run.json timing counts: {'identical' if not counts else 'DIFFERENT ' + str(counts)}")
    names = [n for n in cols[0] if n not in TIMING]
    missing = sorted(set(cols[0]) ^ set(cols[1]))
    differ = [n for n in names if n in cols[1] and not same(cols[0][n], cols[1][n])]
    n_rows = len(cols[0]["t"])
    print(f"  rows: {n_rows} / {len(cols[1]['t'])}; columns compared {len(names)} "
          f"(left out: {', '.join(TIMING)}); in one only: {missing or 'none'}; "
          f"differing: {differ or 'none'}")
    for n in differ:
        print(f"    {n}: largest difference {largest_difference(cols[0][n], cols[1][n])}")
    if None in tlogs:
        print(f"  tlog: {'main' if tlogs[0] is None else 'here'} has none")
    else:
        (m0, b0), (m1, b1) = tlogs
        off = [i for i, (x, y) in enumerate(zip(m0, m1)) if x != y]
        print(f"  tlog: {len(m0)} / {len(m1)} messages (less {b0} / {b1} HEARTBEATs, "
              f"and {', '.join(WALL_CLOCK)}); "
              + (f"differing: {len(off)}, the first at message {off[0]}: {m0[off[0]]} / "
                 f"{m1[off[0]]}" if off else "differing: none"))


if __name__ == "__main__":
    main()
