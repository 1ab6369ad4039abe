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
    from ..flights import Engine  # after the parser: --help loads no numerics, no MAVLink
    from ..recorder import check_folder
    from . import draws, spec
    from .run import campaign

    try:
        c = spec.load(a.campaign)
        draws.check_first(c)
        if a.search and not c.data["search"]:
            raise ConfigError("search", "--search needs a [search] table in the campaign file",
                              str(a.campaign))
        folder = a.out / f"campaign-{c.name}"
        check_folder(folder)
        text = _folder(folder, a.campaign, a.resume, a.search)
        with Engine(a.jobs, a.scheduler) as engine:
            # written once the engine is up: a refused --scheduler leaves no folder to block
            # the next attempt
            folder.mkdir(parents=True, exist_ok=True)
            (folder / "campaign.toml").write_bytes(text)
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


def _folder(folder: Path, path: Path, resume: bool, search: bool) -> bytes:
    """The campaign file's bytes, refused if its folder was flown from another file, or if this
    mode (the campaign, or its --search) has rows there already and --resume is not given: the
    campaign's table and the search's are apart, so either may follow the other. Writes
    nothing."""
    text = path.read_bytes()
    saved = folder / "campaign.toml"
    if saved.is_file() and saved.read_bytes() != text:
        raise ConfigError("--resume", f"{path} is not the file {folder} was flown from "
                                      f"({saved}): a changed file is a new campaign")
    tables = (folder / "search" / "table", folder / "held-back" / "table") if search \
        else (folder / "table",)
    if not resume and any(any(t.glob("part-*.parquet")) for t in tables):
        mode = "--search " if search else ""
        raise ConfigError("--resume", f"{folder} holds this {'search' if search else 'campaign'}"
                                      f" already: pil-campaign {path} {mode}--resume flies what "
                                      f"it is missing, or remove the folder")
    return text


if __name__ == "__main__":
    sys.exit(main())
