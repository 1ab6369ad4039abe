"""A campaign's plan flown on the engine (pil_bench.flights): each flight's row appended to the
table as it ends, Ctrl-C and a lost scheduler or worker handled, the report written. pil-campaign
(cli.py) and its gain search (search.py) fly through ``fly_all``."""

from __future__ import annotations

from pathlib import Path

from ..flights import NOT_FLOWN, STOP_TIMEOUT_S, Engine, land, line, raise_if_interrupted
from . import draws, report, spec
from .fly import fly
from .table import Table


def campaign(c: spec.Campaign, engine: Engine, folder: Path, console, quiet: bool,
             keep: bool) -> dict:
    """Every flight of the file the table lacks, flown; the report written."""
    plan = draws.flights(c)
    got = fly_all(c, engine, folder, plan, console, quiet, keep, Table(folder))
    engine.hush()  # the flights are over: a Ctrl-C now would leave the table without a report
    path = report.build(folder, f"Campaign {c.name}: {c.data['description']}",
                        c.data["study"], len(plan))
    return _ending(got, len(plan), folder, path)


def _ending(got: dict, planned: int, folder: Path, path: Path) -> dict:
    if got["interrupted"] or got["missing"]:
        why = "interrupted" if got["interrupted"] else f"{got['missing']} flights not flown " \
                                                       f"({got['error']})"
        return {"code": 130 if got["interrupted"] else 1,
                "message": f"pil-campaign: {why}; the table holds {got['rows']} of {planned}: "
                           f"--resume flies the rest. Report: {path}"}
    return {"code": 0, "message": f"campaign: {got['rows']} flights in {folder / 'table'}; "
                                  f"report: {path}"}


def fly_all(c: spec.Campaign, engine: Engine, folder: Path, plan: list, console, quiet: bool,
            keep: bool, tab: Table, title: str | None = None) -> dict:
    """The flights of ``plan`` the table ``tab`` lacks, on the engine, each row appended as it
    ends; Ctrl-C stops them (flights in the air end interrupted and are not rows). The progress
    bar (``title``, default the campaign's name) counts the flights of ``plan`` the table holds,
    not the table's other rows (a search's earlier trials)."""
    from distributed import as_completed, wait
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    todo = [f for f in plan if f.key not in tab.keys]
    runs = folder / "runs" if engine.local else None
    d = c.data
    futures: dict = {}
    got = {"interrupted": False, "missing": 0, "error": "", "rows": len(tab.keys)}
    bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                   console=console, disable=quiet)
    with bar:
        task = bar.add_task(title or c.name, total=len(plan), completed=len(plan) - len(todo))
        try:
            for f in todo:  # a Ctrl-C while submitting stops the flights submitted so far
                futures[engine.submit(fly, f, c.link, d["duration"], d["rate"], keep, runs,
                                      engine.token)] = f
            for future in as_completed(list(futures)):
                if _take(future, tab, got, folder):
                    bar.advance(task)
                raise_if_interrupted()  # its KeyboardInterrupt swallowed in a dask callback
        except KeyboardInterrupt:
            got["interrupted"] = True
            engine.hush()
            engine.stop()
            try:  # the flights in the air end interrupted at their next tick
                wait(list(futures), timeout=STOP_TIMEOUT_S)
            except Exception:  # a lost worker or scheduler: what came back is taken
                pass
            for future in futures:
                if future.done():
                    _take(future, tab, got, folder)
        finally:
            tab.flush()
    got["rows"] = len(tab.keys)
    got["missing"] = sum(1 for f in plan if f.key not in tab.keys) if not got["interrupted"] \
        else 0
    if got["missing"]:
        got["error"] = _lost(engine, got["error"])
    return got


def _lost(engine: Engine, raised: str) -> str:
    """Why flights were not flown: the scheduler gone (whatever a future raised as it went: a
    CommClosedError of dask's connection pool, say), else what a future raised (KilledWorker
    after dask's retries), else their futures were cancelled with the workers lost."""
    client = engine.client
    if client.status != "running":
        return f"the scheduler {client.scheduler.address} was lost"
    return raised or "the scheduler's workers were lost"


def _take(future, tab: Table, got: dict, folder: Path) -> bool:
    """A finished flight's row into the table (once; True if it was added); a flight that
    could not be flown (a worker lost too often, a lost scheduler) is left for --resume."""
    if future.status == "cancelled":
        return False
    try:
        row = future.result()
    except Exception as err:  # KilledWorker after dask's retries, the scheduler gone
        got["error"] = got["error"] or f"{type(err).__name__}: {err}"
        return False
    if row == NOT_FLOWN or row.get("status") == "interrupted":
        return False
    kept = row.pop("_folder")
    if isinstance(kept, tuple):
        kept = str(land(folder / "runs", *kept))
    row["run"] = kept or ""
    if not tab.append(row):
        return False
    if row["status"] != "completed":
        line(f"  {row['key']}: {row['status']}: {row['reason']}")
    return True
