"""The run folder: run.json, steps.csv, the .tlog of both directions, pil-fw's log.

Everything is written as the run goes and flushed every second: the step rows as float64 records
in ``steps.bin`` (formatting a hundred floats as text costs more than a whole control step, so it
is done once, at the end), the tlog frame by frame. At the end, also after Ctrl-C or an error,
``steps.csv`` is written from ``steps.bin`` and run.json says why the run stopped. A process
killed outright leaves ``steps.bin`` and a run.json whose status is still "running";
``read_steps`` reads either form.
"""

from __future__ import annotations

import csv
import json
import math
import os
import struct
import time
from array import array
from datetime import UTC, datetime
from pathlib import Path


def _jsonable(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_json(path: Path, data: dict) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(_jsonable(data), indent=2, sort_keys=False) + "\n")
    os.replace(tmp, path)  # never a half-written run.json


def make_run_dir(root: Path, scenario: str, fcs: str, link: str) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{stamp}-{scenario}-{fcs}-{link}"
    path, n = base, 1
    while True:
        try:
            path.mkdir(parents=True)
            return path
        except FileExistsError:
            n += 1
            path = base.with_name(f"{base.name}-{n}")


class Recorder:
    def __init__(self, run_dir: Path, columns: list[str], info: dict) -> None:
        self.dir = run_dir
        self.columns = columns
        self.info = dict(info)
        self.info["status"] = "running"
        self.info["started"] = datetime.now(UTC).isoformat()
        write_json(self.dir / "run.json", self.info)
        (self.dir / "columns.json").write_text(json.dumps(columns) + "\n")
        self._bin = open(self.dir / "steps.bin", "wb")
        self._tlog = open(self.dir / "mavlink.tlog", "wb")
        self._last_flush = time.monotonic()
        self.rows = 0

    def row(self, values: list) -> None:
        self._bin.write(array("d", values).tobytes())
        self.rows += 1
        now = time.monotonic()
        if now - self._last_flush > 1.0:
            self.flush()
            self._last_flush = now

    def tlog(self, frames, stamp_us: int | None = None) -> None:
        """Append MAVLink frames (bytes as pymavlink packed or received them) in tlog form: each
        frame preceded by its 64-bit big-endian wall-clock time in microseconds."""
        us = int(time.time() * 1e6) if stamp_us is None else stamp_us
        head = struct.pack(">Q", us)
        self._tlog.write(b"".join(head + f for f in frames))

    def flush(self) -> None:
        self._bin.flush()
        self._tlog.flush()

    def note(self, **fields) -> None:
        """Add to run.json now, not only at the end: what a killed run must still say."""
        self.info.update(fields)
        write_json(self.dir / "run.json", self.info)

    def finish(self, status: str, reason: str, **extra) -> None:
        self._bin.close()
        self._tlog.close()
        write_csv(self.dir, self.columns)
        self.info.update(extra)
        self.info["status"] = status
        self.info["reason"] = reason
        self.info["finished"] = datetime.now(UTC).isoformat()
        self.info["rows"] = self.rows
        write_json(self.dir / "run.json", self.info)


def _binary_rows(run_dir: Path, columns: list):
    import numpy as np

    raw = np.fromfile(Path(run_dir) / "steps.bin", dtype=np.float64)
    n = raw.size // len(columns)  # a record cut short by a kill is dropped
    return raw[: n * len(columns)].reshape(n, len(columns))


def write_csv(run_dir: Path, columns: list) -> None:
    """steps.csv from steps.bin: every value with 17 significant digits, so it reads back to
    the same float64, then the binary file is removed."""
    data = _binary_rows(run_dir, columns)
    fmt = ",".join(["%.17g"] * len(columns)) + "\n"
    tmp = Path(run_dir) / "steps.csv.tmp"
    with open(tmp, "w") as fh:
        fh.write(",".join(columns) + "\n")
        for row in data.tolist():
            fh.write(fmt % tuple(row))
    os.replace(tmp, Path(run_dir) / "steps.csv")
    os.remove(Path(run_dir) / "steps.bin")


def read_steps(run_dir: Path) -> dict:
    """A run's step rows as a dict of float numpy arrays, one per column: from steps.csv, or
    from steps.bin if the run was killed before it could write the CSV."""
    import numpy as np

    run_dir = Path(run_dir)
    path = run_dir / "steps.csv"
    if path.is_file():
        with open(path, newline="") as fh:
            reader = csv.reader(fh)
            header = next(reader)
            rows = [r for r in reader if len(r) == len(header)]
        data = np.array(rows, dtype=float) if rows else np.zeros((0, len(header)))
    else:
        header = json.loads((run_dir / "columns.json").read_text())
        data = _binary_rows(run_dir, header)
    return {name: data[:, i] for i, name in enumerate(header)}
