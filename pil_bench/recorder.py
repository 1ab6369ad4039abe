"""The run folder: run.json, steps.parquet, the .tlog of both directions, pil-fw's log.

Everything is written as the run goes and flushed every second: the step rows as float64 records
in ``steps.bin`` (with their names in ``columns.json``), the tlog frame by frame. No row is kept
in memory. At the end, also after Ctrl-C or an error, ``steps.parquet`` is written from
``steps.bin`` chunk by chunk and run.json says why the run stopped. A process killed outright
leaves ``steps.bin`` and a run.json whose status is still "running".

``steps.parquet`` is the successor of the ``steps.csv`` of earlier run folders: formatting a
hundred floats as text costs several times more than writing them as Parquet, even in Arrow's C
CSV writer (benchmarks/step_file.py), and Parquet reads back only the columns asked for.
``pil-export`` writes ``steps.csv`` from it (values that read back to the same float64).
``iter_steps``, ``read_steps`` and ``Steps`` read all three forms.
"""

from __future__ import annotations

import json
import math
import os
import struct
import time
from array import array
from collections.abc import Iterator, Mapping
from datetime import UTC, datetime
from pathlib import Path

STEPS = "steps.parquet"
CHUNK_ROWS = 16384  # rows per Parquet row group, and per chunk read or computed on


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
    """``lean``: no tlog, run.json written once, at the end, and the rows left in steps.bin (a
    campaign's flight, whose folder is removed unless kept, and flown again if its worker is
    killed; ``write_parquet`` makes the step file of one kept)."""

    def __init__(self, run_dir: Path, columns: list[str], info: dict, lean: bool = False) -> None:
        self.dir = run_dir
        self.columns = columns
        self.info = dict(info)
        self.info["status"] = "running"
        self.info["started"] = datetime.now(UTC).isoformat()
        self.lean = lean
        if not lean:
            write_json(self.dir / "run.json", self.info)
        (self.dir / "columns.json").write_text(json.dumps(columns) + "\n")
        self._bin = open(self.dir / "steps.bin", "wb")
        self._tlog = None if lean else open(self.dir / "mavlink.tlog", "wb")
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
        if self._tlog is None:
            return
        us = int(time.time() * 1e6) if stamp_us is None else stamp_us
        head = struct.pack(">Q", us)
        self._tlog.write(b"".join(head + f for f in frames))

    def flush(self) -> None:
        self._bin.flush()
        if self._tlog is not None:
            self._tlog.flush()

    def note(self, **fields) -> None:
        """Add to run.json now, not only at the end: what a killed run must still say."""
        self.info.update(fields)
        if not self.lean:
            write_json(self.dir / "run.json", self.info)

    def end_steps(self) -> str:
        """No more rows: steps.parquet from steps.bin, which is then removed. Returns "" or,
        when the disk refuses steps.parquet, why; the rows then stay in steps.bin."""
        if self._bin.closed:
            return ""
        self._bin.close()
        if self.lean:
            return ""
        try:
            write_parquet(self.dir, self.columns)
        except OSError as err:
            tmp = self.dir / (STEPS + ".tmp")
            if tmp.is_file():
                tmp.unlink()
            return f"{STEPS} not written ({err}): the rows stay in steps.bin"
        return ""

    def finish(self, status: str, reason: str, **extra) -> None:
        self.end_steps()
        if self._tlog is not None:
            self._tlog.close()
        self.info.update(extra)
        self.info["status"] = status
        self.info["reason"] = reason
        self.info["finished"] = datetime.now(UTC).isoformat()
        self.info["rows"] = self.rows
        write_json(self.dir / "run.json", self.info)


def _binary_chunks(run_dir: Path, columns: list, rows: int) -> Iterator:
    """steps.bin as consecutive (<= rows, columns) arrays, read in turn (a map of the file would
    make every page read resident in this process); a record cut short by a kill is dropped."""
    import numpy as np

    path = Path(run_dir) / "steps.bin"
    left = path.stat().st_size // (8 * len(columns))
    with open(path, "rb") as fh:
        while left > 0:
            n = min(rows, left)
            yield np.fromfile(fh, dtype=np.float64, count=n * len(columns)).reshape(n, -1)
            left -= n


def write_parquet(run_dir: Path, columns: list) -> None:
    """steps.parquet from steps.bin, one row group per CHUNK_ROWS rows, then steps.bin removed.
    Float64 columns as they were logged; byte-stream-split (the floats of a slow signal share
    their high bytes, which then compress) + LZ4, the cheapest to write of the codecs that
    compress these columns (zstd saves a few per cent more and costs a fifth more time)."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    run_dir = Path(run_dir)
    tmp = run_dir / (STEPS + ".tmp")
    schema = pa.schema([(c, pa.float64()) for c in columns])
    with pq.ParquetWriter(tmp, schema, compression="lz4", use_dictionary=False,
                          use_byte_stream_split=True) as writer:
        for rows in _binary_chunks(run_dir, columns, CHUNK_ROWS):
            block = np.ascontiguousarray(rows.T)
            writer.write_batch(pa.record_batch(list(block), schema=schema))
    os.replace(tmp, run_dir / STEPS)
    os.remove(run_dir / "steps.bin")


def _form(run_dir: Path) -> tuple[str, Path]:
    run_dir = Path(run_dir)
    for form, name in (("parquet", STEPS), ("csv", "steps.csv"), ("bin", "steps.bin")):
        if (run_dir / name).is_file():
            return form, run_dir / name
    raise FileNotFoundError(f"{run_dir}: no {STEPS}, steps.csv or steps.bin")


def _csv_names(path: Path) -> list[str]:
    with open(path, newline="") as fh:
        return fh.readline().rstrip("\r\n").split(",")


def step_columns(run_dir: Path) -> list[str]:
    """The names of a run's step columns, in their logged order, without reading a row."""
    form, path = _form(run_dir)
    if form == "parquet":
        import pyarrow.parquet as pq

        return pq.read_schema(path).names
    if form == "csv":
        return _csv_names(path)
    return json.loads((Path(run_dir) / "columns.json").read_text())


def _numpy(batch, names) -> dict:
    return {n: batch.column(n).to_numpy(zero_copy_only=False) for n in names}


def iter_steps(run_dir: Path, columns=None, rows: int = CHUNK_ROWS) -> Iterator[dict]:
    """A run's step rows in consecutive chunks of at most ``rows`` rows, each a dict of float
    numpy arrays: the ``columns`` asked for (default all), and only those are read."""

    form, path = _form(run_dir)
    names = step_columns(run_dir) if columns is None else list(columns)
    if form == "parquet":
        import pyarrow.parquet as pq

        with pq.ParquetFile(path) as pf:  # a row group at a time: iter_batches reads ahead
            for group in range(pf.num_row_groups):  # of the caller, as far as the file's end
                table = pf.read_row_group(group, columns=names, use_threads=False)
                for a in range(0, table.num_rows, rows):
                    yield _numpy(table.slice(a, rows), names)
    elif form == "csv":  # a run folder from before steps.parquet
        import pyarrow as pa
        import pyarrow.csv as pc

        header = _csv_names(path)
        convert = pc.ConvertOptions(include_columns=names, null_values=[],
                                    column_types={n: pa.float64() for n in header})
        with pc.open_csv(path, parse_options=pc.ParseOptions(
                invalid_row_handler=lambda row: "skip"), convert_options=convert) as reader:
            for batch in reader:
                for a in range(0, batch.num_rows, rows):
                    yield _numpy(batch.slice(a, rows), names)
    else:
        header = step_columns(run_dir)
        index = [header.index(n) for n in names]
        for block in _binary_chunks(run_dir, header, min(rows, CHUNK_ROWS)):
            yield {n: block[:, i].copy() for n, i in zip(names, index)}


def read_steps(run_dir: Path, columns=None) -> dict:
    """A run's step rows as a dict of float numpy arrays, one per column (default: all):
    from steps.parquet, the steps.csv of an earlier run folder, or steps.bin if the run was
    killed before it could end."""
    import numpy as np

    names = step_columns(run_dir) if columns is None else list(columns)
    form, path = _form(run_dir)
    if form == "parquet":
        import pyarrow.parquet as pq

        with pq.ParquetFile(path) as pf:  # (pq.read_table would import pyarrow.dataset)
            return _numpy(pf.read(columns=names, use_threads=False), names)
    chunks = list(iter_steps(run_dir, names, rows=1 << 62))
    if not chunks:
        return {n: np.zeros(0) for n in names}
    return {n: np.concatenate([c[n] for c in chunks]) if len(chunks) > 1 else chunks[0][n]
            for n in names}


class Steps(Mapping):
    """A run's step columns, each read from disk when first asked for. Pickled, it carries only
    the folder: a worker process that draws a figure reads the columns that figure needs."""

    def __init__(self, run_dir: Path) -> None:
        self.dir = Path(run_dir)
        self._names = step_columns(self.dir)
        self._read: dict = {}

    def __getitem__(self, name: str):
        if name not in self._read:
            if name not in self._names:
                raise KeyError(name)
            self._read[name] = read_steps(self.dir, [name])[name]
        return self._read[name]

    def __contains__(self, name) -> bool:  # without reading the column
        return name in self._names

    def __iter__(self):
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

    def __reduce__(self):
        return (Steps, (self.dir,))


def export_csv(run_dir: Path, out: Path | None = None, columns=None) -> Path:
    """steps.csv of a run (default: in its folder): a header line, then one line per step; every
    value in the shortest text that reads back to the same float64 (nan, inf for the
    non-finite), written chunk by chunk by Arrow's CSV writer."""
    import pyarrow as pa
    import pyarrow.csv as pc

    names = step_columns(run_dir) if columns is None else list(columns)
    out = Path(run_dir) / "steps.csv" if out is None else Path(out)
    tmp = out.with_name(out.name + ".tmp")
    schema = pa.schema([(n, pa.float64()) for n in names])
    options = pc.WriteOptions(include_header=False, quoting_style="none", batch_size=CHUNK_ROWS)
    with open(tmp, "wb") as fh:
        fh.write((",".join(names) + "\n").encode())  # unquoted, as steps.csv always was
        with pc.CSVWriter(fh, schema, write_options=options) as w:
            for chunk in iter_steps(run_dir, names):
                w.write_batch(pa.record_batch([chunk[n] for n in names], schema=schema))
    os.replace(tmp, out)
    return out
