"""pil-campaign: fly a campaign file's flights on dask (a LocalCluster of --jobs N, or
--scheduler), append each flight's row to the table as it ends, and write the report.

    pil-campaign campaigns/robustness.toml --jobs 2
    pil-campaign campaigns/robustness.toml --resume          # after Ctrl-C or a lost scheduler
    pil-campaign campaigns/robustness.toml --search          # the gain search of [search]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .. import options
from ..errors import BenchError, ConfigError
from ..flights import NOT_FLOWN, Engine, land, line
from . import draws, report, spec
from .fly import fly
from .table import Table


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="pil-campaign", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("campaign", type=Path, help="campaign file (TOML; docs/campaigns.md)")
    options.add_jobs_option(p, "flights at once")
    p.add_argument("--out", type=Path, default=Path("runs"),
                   help="folder of the campaign's folder campaign-<name>/ (default ./runs)")
    p.add_argument("--resume", action="store_true",
                   help="fly only the flights the table does not hold yet")
    p.add_argument("--keep-runs", action="store_true",
                   help="keep every flight's run folder (default: only those that did not "
                        "complete), in runs/ beside the table")
    p.add_argument("--search", action="store_true",
                   help="the gain search of the file's [search] table (Optuna)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def main(argv: list[str] | None = None) -> int:
    from rich.console import Console

    console = Console(stderr=True)
    a = build_parser().parse_args(argv)
    try:
        c = spec.load(a.campaign)
        draws.check_first(c)
        if a.search and not c.data["search"]:
            raise ConfigError("search", "--search needs a [search] table in the campaign file",
                              str(a.campaign))
        folder = a.out / f"campaign-{c.name}"
        _folder(folder, a.campaign, a.resume)
        with Engine(a.jobs, a.scheduler) as engine:
            if a.search:
                from .search import search

                done = search(c, engine, folder, console, a.quiet, a.keep_runs)
            else:
                done = campaign(c, engine, folder, console, a.quiet, a.keep_runs)
    except BenchError as err:
        options.error(console, f"pil-campaign: {err}")
        return 2
    except KeyboardInterrupt:  # before the flights (a campaign in flight handles its own)
        options.error(console, "pil-campaign: interrupted before the flights started")
        return 130
    console.print(done["message"], markup=False, highlight=False, soft_wrap=True)
    return done["code"]


def _folder(folder: Path, path: Path, resume: bool) -> None:
    """The campaign's folder: new, or with --resume the one of this very file."""
    text = path.read_bytes()
    saved = folder / "campaign.toml"
    if saved.is_file() and not resume:
        raise ConfigError("--resume", f"{folder} holds this campaign already: --resume flies "
                                      f"what its table is missing, or remove the folder")
    if saved.is_file() and saved.read_bytes() != text:
        raise ConfigError("--resume", f"{path} is not the file {folder} was flown from "
                                      f"({saved}): a changed file is a new campaign")
    folder.mkdir(parents=True, exist_ok=True)
    saved.write_bytes(text)


def campaign(c: spec.Campaign, engine: Engine, folder: Path, console, quiet: bool,
             keep: bool) -> dict:
    """Every flight of the file the table lacks, flown; the report written."""
    plan = draws.flights(c)
    got = fly_all(c, engine, folder, plan, console, quiet, keep, Table(folder))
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
    from distributed import as_completed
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
    futures = {engine.submit(fly, f, c.link, d["duration"], d["rate"], keep, runs,
                             engine.token): f for f in todo}
    got = {"interrupted": False, "missing": 0, "error": "", "rows": len(tab.keys)}
    bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                   console=console, disable=quiet)
    with bar:
        task = bar.add_task(title or c.name, total=len(plan), completed=len(plan) - len(todo))
        try:
            for future in as_completed(list(futures)):
                if _take(future, tab, got, folder):
                    bar.advance(task)
        except KeyboardInterrupt:
            got["interrupted"] = True
            engine.stop()
            for future in list(futures):
                if not future.done():
                    try:
                        future.result(timeout=60)
                    except Exception:
                        pass
                if future.done():
                    _take(future, tab, got, folder)
        finally:
            tab.flush()
    got["rows"] = len(tab.keys)
    got["missing"] = sum(1 for f in plan if f.key not in tab.keys) if not got["interrupted"] \
        else 0
    if got["missing"] and not got["error"]:  # their futures cancelled under us
        got["error"] = _lost(engine)
    return got


def _lost(engine: Engine) -> str:
    """Why flights were cancelled under the client: its scheduler gone, else its workers."""
    client = engine.client
    if client.status != "running":
        return f"the scheduler {client.scheduler.address} was lost"
    return "the scheduler's workers were lost"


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


if __name__ == "__main__":
    sys.exit(main())
