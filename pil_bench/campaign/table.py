"""The result table: one row per flight, appended as flights end, as Parquet parts in
``table/`` (each written whole under a temporary name, then renamed: a killed client leaves
whole parts only). ``pyarrow.parquet.read_table("<campaign>/table")`` or pandas'
``read_parquet`` read the folder as one table; ``read`` here does, one row per flight key."""

from __future__ import annotations

import os
import time
from pathlib import Path

PART = "part-{:06d}.parquet"


class Table:
    def __init__(self, folder: Path, flush_rows: int = 200, flush_s: float = 5.0) -> None:
        self.dir = Path(folder) / "table"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.pending: list[dict] = []
        self.flush_rows, self.flush_s = flush_rows, flush_s
        self._last = time.monotonic()
        self.keys = {r["key"] for r in read(folder)}
        self._n = len(list(self.dir.glob("part-*.parquet")))

    def append(self, row: dict) -> bool:
        """Add one flight's row (False, and nothing added, if its key is in the table already:
        a flight is counted once)."""
        if row["key"] in self.keys:
            return False
        self.keys.add(row["key"])
        self.pending.append(row)
        if len(self.pending) >= self.flush_rows or time.monotonic() - self._last > self.flush_s:
            self.flush()
        return True

    def flush(self) -> None:
        self._last = time.monotonic()
        if not self.pending:
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        while (self.dir / PART.format(self._n)).exists():
            self._n += 1
        path = self.dir / PART.format(self._n)
        tmp = path.with_suffix(".tmp")
        # every column of every pending row (Table.from_pylist would take the first row's
        # keys for all, dropping e.g. the cells of flown rows after a refused one), a row
        # without one null there
        names = dict.fromkeys(k for r in self.pending for k in r)
        pq.write_table(pa.table({n: [r.get(n) for r in self.pending] for n in names}), tmp)
        os.replace(tmp, path)
        self._n += 1
        self.pending = []


def read(folder: Path) -> list[dict]:
    """Every row of a campaign's table, one per flight key (the first written), in the order
    written."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = sorted((Path(folder) / "table").glob("part-*.parquet"))
    if not parts:
        return []
    table = pa.concat_tables([pq.read_table(p) for p in parts], promote_options="default")
    seen, rows = set(), []
    for r in table.to_pylist():
        if r["key"] not in seen:
            seen.add(r["key"])
            rows.append(r)
    return rows
