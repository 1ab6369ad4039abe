"""The run folder: run.json, steps.parquet, the .tlog of both directions, pil-fw's log.

Everything is written as the run goes: each step row, as float64 records, to ``steps.bin``
(with their names in ``columns.json``) when it is flown, the tlog frame by frame, flushed every
second. No row is kept in memory. At the end, also after Ctrl-C or an error, ``steps.parquet``
is written from ``steps.bin`` chunk by chunk and run.json says why the run stopped. A process
killed outright leaves ``steps.bin`` and a run.json whose status is still "running".

A write the disk refuses (full, or a file-size limit) raises StorageError at once: the flight
stops there, ``steps.bin`` keeps exactly the rows written before (a row cut short is cut off),
and the folder is still finished: a reserve (``RESERVE``, written when the run starts) is given
back for run.json; if even that does not fit, a run.json of status and reason only, written
over the first; and the caller learns what could not be recorded (``unrecorded``).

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
from collections.abc import Iterator, Mapping
from datetime import UTC, datetime
from pathlib import Path

from .errors import ConfigError, StorageError

STEPS = "steps.parquet"
CHUNK_ROWS = 16384  # rows per Parquet row group, and per chunk read or computed on
RESERVE = ".reserve"  # space held for the end of the run: run.json with its reason
RESERVE_BYTES = 64 * 1024  # twice a run.json (its tmp and itself), refused sources and all
NAME_MAX_BYTES = 100  # of a scenario's name: the run folder's name stays far below 255
_STAMP = struct.Struct(">Q").pack  # a tlog frame's time: big-endian Unix microseconds
# bytes the tlog holds before a write to the file: a step's frames come in two or three pieces
# of a few hundred bytes, and with io's default 8 KiB a write of the file came every few steps
# (benchmarks/step_parts.py times Recorder.tlog); the tlog is flushed every second whatever
# the size, so a process killed outright loses at most its last second, as the module says
TLOG_BUFFER = 64 * 1024


def jsonable(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_json(path: Path, data: dict) -> None:
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(jsonable(data), indent=2, sort_keys=False) + "\n")
    os.replace(tmp, path)  # never a half-written run.json


def name_problem(name: str) -> str | None:
    """Why ``name`` cannot be part of a run folder's name, or None: one path component, never
    "..", "/" or NUL, short enough for any filesystem."""
    if not name:
        return "must not be empty (it names the run folder)"
    if not all(ch.isalnum() or ch in "-_." for ch in name):
        return "must be letters, digits, '-', '_' or '.' (it names the run folder)"
    size = len(name.encode("utf-8"))
    if size > NAME_MAX_BYTES:
        return (f"is {size} bytes long, at most {NAME_MAX_BYTES} (it names the run folder)")
    return None


def make_run_dir(root: Path, scenario: str, fcs: str, link: str) -> Path:
    """A new folder ``<time>-<scenario>-<fcs>-<link>`` directly under ``root``, whatever the
    names hold (one refused is a ConfigError)."""
    for key, name in (("name", scenario), ("controller", fcs), ("--link", link)):
        problem = name_problem(name)
        if problem:
            raise ConfigError(key, f"{name[:40]!r}{'...' if len(name) > 40 else ''} {problem}")
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{stamp}-{scenario}-{fcs}-{link}"
    make_folder(base.parent)
    path, n = base, 1
    while True:
        try:
            path.mkdir()  # its parent made (or refused as --out) by make_folder
            return path
        except FileExistsError:
            n += 1
            path = base.with_name(f"{base.name}-{n}")
        except OSError as err:
            raise StorageError(f"cannot make the run folder {path}: {err.strerror}") from None


def make_folder(path: Path, flag: str = "--out") -> Path:
    """``path`` and its parents made (or there already), else a ConfigError of ``flag`` that
    says why not in one line: a file in the way, a folder that cannot be written."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise ConfigError(flag, f"{path} is a file, not a folder") from None
    except OSError as err:
        there = next((p for p in path.parents if p.exists()), None)
        why = (f"{there} is a file, not a folder" if there is not None and not there.is_dir()
               else f"cannot make the folder {path}: {err.strerror}")
        raise ConfigError(flag, why) from None
    return path


def check_folder(path: Path, flag: str = "--out") -> None:
    """Refuse (ConfigError of ``flag``) a folder that could not be made or written, before
    anything is: a file in the way, a place where no folder can be made. Writes nothing that
    stays: where ``path`` does not exist yet, a folder is made in its nearest existing parent
    and removed."""
    import tempfile

    path = Path(path)
    there = next(p for p in (path, *path.parents) if p.exists() or p == Path(p.anchor))
    if not there.is_dir():
        raise ConfigError(flag, f"{there} is a file, not a folder")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".pil-probe-", dir=there))
    except OSError as err:
        raise ConfigError(flag, f"cannot make a folder in {there}: {err.strerror}") from None


class Recorder:
    """The tlog is stamped in simulated time (docs/outputs.md): the run's start is its time 0,
    the frames of step k carry t_k = k dt after it, in lockstep as at realtime pacing; the
    frames before the first step (handshake, parameters) carry time 0, when the simulation has
    not yet begun. Wall-clock time stays in the step rows (t_send, t_recv).

    ``lean``: no tlog, run.json written once, at the end, and the rows left in steps.bin (a
    campaign's flight, whose folder is removed unless kept, and flown again if its worker is
    killed; ``write_parquet`` makes the step file of one kept)."""

    def __init__(self, run_dir: Path, columns: list[str], info: dict, tlog: bool = True,
                 dt: float | None = None, lean: bool = False) -> None:
        """``tlog``: keep mavlink.tlog (without it, the frames go nowhere)."""
        self.dir = run_dir
        self.columns = columns
        self.info = dict(info)
        self.info["status"] = "running"
        self.info["started"] = datetime.now(UTC).isoformat()
        self.lean = lean
        self.rows = 0
        self.unrecorded: str | None = None  # what the disk kept from run.json, if not all
        self._row_bytes = 8 * len(columns)
        # a row as array("d", values).tobytes() makes it (native float64s), in one call
        self._row = struct.Struct(f"={len(columns)}d").pack
        self._fd = -1
        self._tlog = None
        try:
            if not lean:
                write_json(self.dir / "run.json", self.info)
            (self.dir / "columns.json").write_text(json.dumps(columns) + "\n")
            self._fd = os.open(self.dir / "steps.bin", os.O_WRONLY | os.O_CREAT | os.O_TRUNC,
                               0o644)
            self._tlog = (open(self.dir / "mavlink.tlog", "wb", buffering=TLOG_BUFFER)
                          if tlog and not lean else None)
            with open(self.dir / RESERVE, "wb") as fh:  # incompressible, so really held
                fh.write(os.urandom(RESERVE_BYTES))
        except OSError as err:
            self._close()
            raise StorageError(f"cannot start the run folder {self.dir}: {err.strerror} "
                               f"(nothing was flown)") from None
        self._last_flush = time.monotonic()
        self.epoch_us = int(time.time() * 1e6)  # simulated time 0, in Unix microseconds
        self._dt = dt
        self._tlog_us = self.epoch_us

    def refused(self, what: str, err: OSError) -> StorageError:
        """The error that stops a flight when the disk refuses a write of its folder."""
        return StorageError(f"the disk refused to write {what} ({err.strerror or err}): the "
                            f"flight stopped there, every row flown before is on disk")

    def row(self, values: list) -> None:
        """One step's row, its time t first, written now: a flown step is a step on disk. The
        tlog's frames that follow are the next step's."""
        data = self._row(*values)
        try:
            done = os.write(self._fd, data)
            while done < len(data):  # a write the disk cut short: the rest, or its error
                done += os.write(self._fd, data[done:])
        except OSError as err:
            os.ftruncate(self._fd, self.rows * self._row_bytes)  # no row cut short on disk
            raise self.refused("steps.bin", err) from None
        self.rows += 1
        if self._dt is not None:
            self._tlog_us = self.epoch_us + int(round((values[0] + self._dt) * 1e6))
        now = time.monotonic()
        if now - self._last_flush > 1.0:
            self.flush()
            self._last_flush = now

    def settled_rows(self) -> int:
        """The rows on disk, counted from the step file, once the flight has stopped: a signal
        that stops it between a row's write and its count, or inside a write, would leave the
        count one short, or a row cut short on disk (cut off here)."""
        if self._fd >= 0:
            size = os.fstat(self._fd).st_size
            whole = size // self._row_bytes
            if size != whole * self._row_bytes:
                os.ftruncate(self._fd, whole * self._row_bytes)
            self.rows = whole
        return self.rows

    def tlog(self, frames, t: float | None = None) -> None:
        """Append MAVLink frames (bytes as pymavlink packed or received them) in tlog form: each
        frame preceded by its 64-bit big-endian time in Unix microseconds, the simulated time
        ``t`` (s) or, without it, the step's in flight (without a ``dt``: wall-clock time)."""
        if self._tlog is None or not frames:
            return
        if t is not None:
            us = self.epoch_us + int(round(t * 1e6))
        elif self._dt is not None:
            us = self._tlog_us
        else:
            us = int(time.time() * 1e6)
        head = _STAMP(us)
        try:
            self._tlog.write(head + head.join(frames))  # each frame after its time
        except OSError as err:
            raise self.refused("mavlink.tlog", err) from None

    def flush(self) -> None:
        if self._tlog is None:
            return
        try:
            self._tlog.flush()
        except OSError as err:
            raise self.refused("mavlink.tlog", err) from None

    def write_file(self, name: str, text: str) -> Path:
        """A small file of the run folder (e.g. the autopilot's airframe), or StorageError."""
        path = self.dir / name
        try:
            path.write_text(text)
        except OSError as err:
            raise self.refused(name, err) from None
        return path

    def note(self, **fields) -> None:
        """Add to run.json now, not only at the end: what a killed run must still say."""
        self.info.update(fields)
        if self.lean:
            return
        try:
            write_json(self.dir / "run.json", self.info)
        except OSError as err:
            raise self.refused("run.json", err) from None

    def _close(self) -> str:
        """Close the step file and the tlog; "" or what the tlog lost."""
        lost = ""
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
        if self._tlog is not None and not self._tlog.closed:
            try:
                self._tlog.close()
            except OSError as err:
                lost = f"the last frames of mavlink.tlog were not written ({err.strerror})"
        return lost

    def end_steps(self) -> str:
        """No more rows: the files closed, the reserve given back, steps.parquet from
        steps.bin, which is then removed. Returns "" or what the disk would not keep (the rows
        then stay in steps.bin)."""
        if self._fd < 0 and (self._tlog is None or self._tlog.closed):
            return ""
        lost = [self._close()]
        try:
            os.remove(self.dir / RESERVE)
        except OSError:
            pass
        if self.lean:  # the rows stay in steps.bin (write_parquet, for a flight kept)
            return "; ".join(x for x in lost if x)
        try:
            write_parquet(self.dir, self.columns)
        except OSError as err:
            tmp = self.dir / (STEPS + ".tmp")
            if tmp.is_file():
                tmp.unlink()
            lost.append(f"{STEPS} not written ({err.strerror or err}): the rows stay in "
                        f"steps.bin")
        return "; ".join(x for x in lost if x)

    def finish(self, status: str, reason: str, **extra) -> None:
        """run.json says how and why the run ended: whole if it fits, else its status, reason
        and rows over the first run.json; ``unrecorded`` says what the disk kept of it."""
        self.end_steps()
        self.info.update(extra)
        self.info["status"] = status
        self.info["reason"] = reason
        self.info["finished"] = datetime.now(UTC).isoformat()
        self.info["rows"] = self.rows
        path = self.dir / "run.json"
        try:
            write_json(path, self.info)
            return
        except OSError as err:
            why = err.strerror or str(err)
        brief = {k: self.info[k] for k in ("status", "reason", "rows", "started", "finished")}
        brief["note"] = f"the full run.json did not fit ({why}): this is its end only"
        try:
            with open(path, "r+b") as fh:  # over blocks the disk already holds
                fh.write(json.dumps(jsonable(brief)).encode() + b"\n")
                fh.truncate()
            self.unrecorded = f"run.json holds only status, reason and rows ({why})"
        except OSError as err2:
            self.unrecorded = f"run.json could not be written ({err2.strerror or err2})"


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
    # steps.bin is a killed run's record; a steps.csv beside it is an export, maybe of a few
    # columns (pil-export --columns); only a folder from before steps.parquet has steps.csv alone
    for form, name in (("parquet", STEPS), ("bin", "steps.bin"), ("csv", "steps.csv")):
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
