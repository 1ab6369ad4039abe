"""One campaign flight on a worker: a lean, direct (or inproc) flight into a temporary folder,
turned into its row of the table. The folder is kept (steps.parquet written from its rows) only
when asked or when the flight did not complete: moved beside the table on a LocalCluster, sent
back as bytes from a cluster's worker."""

from __future__ import annotations

import gc
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from .. import plant
from ..bench import RunOptions, run
from ..errors import BenchError
from ..flights import NOT_FLOWN, _tick, pack, stopped
from ..metrics import AXES, WRENCH, chatters, wrench
from ..recorder import read_steps, write_parquet
from .draws import Flight

NOT_A_ROW = ("interrupted",)  # a flight stopped by Ctrl-C is flown again by --resume
_flights_here = 0  # flights this process has started


def _settle() -> None:
    """At the second flight of a process (a worker's: its first flight has imported the
    bench, numpy and scipy and filled the caches), every object alive is moved out of the
    cyclic collector's reach (gc.freeze): the full collections that hundreds of flights
    trigger then walk the objects of the flight in hand, not the worker's whole heap
    (measured, 40 flights in one process with dask imported: 0.43 to 0.66 s of full
    collections in all, 0.12 to 0.14 s with it)."""
    global _flights_here
    _flights_here += 1
    if _flights_here == 2:
        gc.freeze()


def fly(flight: Flight, link: str, duration, rate, keep: bool, runs: Path | None,
        token: str | None = None) -> dict | tuple:
    """The flight's row (a dict of table cells), with ``_folder``: the kept run folder's path
    (``runs`` given: this disk) or (name, tar bytes) to land on the client's; NOT_FLOWN if the
    campaign was stopped before it started."""
    if stopped(token):
        return NOT_FLOWN
    _settle()
    t0 = time.perf_counter()
    e = flight.entry
    row = {"key": flight.key, "scenario": flight.scenario.name, "sample": flight.sample,
           "label": e.label, "controller": e.controller, "param_set": e.param_set or "",
           "seed": flight.seed} | {f"d:{k}": v for k, v in flight.draws.items()}
    with tempfile.TemporaryDirectory(prefix="pil-campaign-") as tmp:
        try:
            r = run(flight.scenario, RunOptions(
                link=link, controller=e.controller, param_set=e.param_set, params=e.params,
                rate=rate, duration=duration, seed=flight.seed, out=Path(tmp),
                internals=False, lean=True, progress=lambda done, total: _tick(token)))
        except BenchError as err:  # refused before it flew: a row saying why
            return row | {"status": "refused", "reason": str(err), "_folder": None}
        row |= {"status": r.status, "reason": r.reason} | cells(r, flight.scenario.vehicle)
        folder = None
        if (keep or not r.ok) and r.status not in NOT_A_ROW:
            write_parquet(r.run_dir, _columns(r.run_dir))
            named = r.run_dir.rename(r.run_dir.with_name(flight.key.replace("/", "-")))
            if runs is None:
                folder = (named.name, pack(named))
            else:
                runs.mkdir(parents=True, exist_ok=True)
                folder = str(shutil.move(str(named), runs / named.name))
        return row | {"_folder": folder, "worker_s": time.perf_counter() - t0}


def _columns(run_dir: Path) -> list[str]:
    import json

    return json.loads((run_dir / "columns.json").read_text())


CHATTER_PARTS = ("switching", "broadband", "chattering")  # metrics.chatter's, per input


def measures(row: dict) -> dict:
    """A table row's metrics as one flight's report holds them, read under the names ``cells``
    writes them with (a study judging a campaign reads no column by name): {"ise": {axis: m^2
    s}, "iadu": {input: ...}, "chatter": {input: metrics.chatter's parts}}. A cell the row lacks
    (a refused flight has none) is NaN, its chattering verdict False."""
    def value(name: str) -> float:
        v = row.get(name)
        return float("nan") if v is None else float(v)

    return {"ise": {a: value(f"ise_{a}") for a in AXES},
            "iadu": {u: value(f"iadu_{u}") for u in WRENCH},
            "chatter": {u: {p: bool(row.get(f"{p}_{u}")) if p == "chattering"
                            else value(f"{p}_{u}") for p in CHATTER_PARTS} for u in WRENCH}}


def cells(r, vehicle: dict) -> dict:
    """ISE per axis, IADU and chattering per input (on the commanded wrench when the autopilot
    reports it, as run.json's IADU; metrics.chatter's two parts as fractions of what the
    vehicle's rotors can produce, and its verdict), round-trip percentiles, timing."""
    m, t = r.metrics, r.timing
    out = {f"ise_{a}": m.get("ise", {}).get(a, float("nan")) for a in AXES}
    out |= {f"iadu_{u}": m.get("iadu", {}).get(u, float("nan")) for u in WRENCH}
    cols = read_steps(r.run_dir, list(WRENCH) + [f"cmd_{u}" for u in WRENCH]) \
        if t.get("steps_flown") else {}
    full = dict(zip(WRENCH, plant.authority(plant.PlantParams.from_vehicle(vehicle))))
    flown = chatters(np.stack([wrench(cols, u) for u in WRENCH]),
                     [full[u] for u in WRENCH]) if cols else None
    for k, u in enumerate(WRENCH):
        parts = flown[k] if flown else {
            "switching": float("nan"), "broadband": float("nan"), "chattering": False}
        out |= {f"{part}_{u}": parts[part] for part in CHATTER_PARTS}
    rtt = t.get("rtt_ms", {})
    out |= {"rtt_p50_ms": rtt.get("p50", float("nan")), "rtt_p99_ms": rtt.get("p99", float("nan")),
            "rtt_max_ms": rtt.get("max", float("nan")), "steps": t.get("steps_flown", 0),
            "wall_s": t.get("wall_s", float("nan")), "loop_s": t.get("loop_s", float("nan")),
            "steps_per_s": t.get("steps_per_s", float("nan")), "retries": t.get("retries", 0)}
    return out
