"""The study's report from run folders: read them, group them by (scenario, rate), judge each
group (judge.py), draw its figures, write tables.json, and render report.md from that data
alone (render.py)."""

from __future__ import annotations

import json
import os
from pathlib import Path

from ... import figures
from ...errors import BenchError
from ...recorder import write_json
from ...runs import RunData, load_run
from . import judge, paper, render, truth

# The figures of each group, in the report's order: (file, drawing, logged-signal prefix for a
# controller's internals); their titles are the paper's figures they stand for (paper.toml).
FIGURES = [("trajectory_3d.png", figures.trajectory_3d, None),
           ("xy_plane.png", figures.xy_plane, None),
           ("tracking_errors.png", figures.tracking_errors, None),
           ("positions.png", figures.positions, None),
           ("attitudes.png", figures.attitudes, None),
           ("controls.png", figures.controls, None),
           ("wind.png", figures.wind, None),
           ("disturbances.png", figures.disturbances, None),
           ("redbtd.png", figures.internals, "td_"),
           ("smbf.png", figures.internals, "smbf_"),
           ("disturbance_estimates.png", figures.internals, "dhat_"),
           ("velocity_estimates.png", figures.internals, "vhat_")]


# The units of FCS4's internals (firmware_stub/fcs/fcs4.py): the FTO's Gamma_1 = g_eta d_eta,
# the FXESO's Gamma_3 and Gamma_2 (NED), the REDBTD's phi_d and its derivatives, the SMBF's
# phi_1 of (67) (a velocity: e1 = s2 - phi_1 of (69), s2 of (61)) and its derivative. The
# differentiators' inputs (td_*_in, smbf_*_in) are drawn as the true signal under z0 (truth.py).
UNITS = ({f"dhat_{a}": "rad/s²" for a in ("phi", "theta", "psi")}
         | {f"dhat_{a}": "m/s² NED" for a in "xyz"} | {f"vhat_{a}": "m/s NED" for a in "xyz"}
         | {f"td_{a}_d{k}": u for a in ("phi", "theta") for k, u in enumerate(
             ("rad", "rad/s", "rad/s²"))}
         | {f"smbf_{a}_z{k}": u for a in "xyz" for k, u in enumerate(("m/s", "m/s²"))})


# What the grey line under each estimate is (truth.py), said under the figure's title.
TRUE_SIGNALS = {"td_": "grey: the (80) angle fed in (d0), its backward differences (d1, d2)",
                "smbf_": "grey: φ1 of (67) fed in (z0), its backward difference (z1)",
                "dhat_": "grey: from the plant's state on the nominal model",
                "vhat_": "grey: the plant's velocity, NED"}


def figure_jobs(runs: list, out: Path) -> list[tuple]:
    """Every figure of these runs as (function, arguments), drawn by figures.draw here or in
    worker processes; a controller's estimates with their true signals under them."""
    out.mkdir(parents=True, exist_ok=True)
    titles = paper.data()["figures"]
    return [(fn, (runs, out / name, titles[name] + (f"\n{TRUE_SIGNALS[prefix]}" if prefix else ""))
             + ((prefix, UNITS, truth.TRUTH) if prefix else ()))
            for name, fn, prefix in FIGURES]


def build_report(run_dirs: list[Path], out: Path, title: str | None = None,
                 pool=None, draw: bool = True, note=None) -> Path:
    """Write ``out/report.md``, ``out/tables.json`` and ``out/figures-*/`` (not with ``draw``
    False: the tables alone); return the report. Its title, unless given, names the scenarios of
    the runs in the order they were flown. ``pool``, an executor, reads the runs and draws each
    group's figures in its workers. A run's columns are read where they are used: a figure's
    worker reads the columns it draws.

    A run that flew no step (refused by its link, killed before its first) has no metric to
    judge: it is left out, said to ``note`` (one line each) and named in report.md, so that the
    flights beside it are still reported; when no run flew a step, BenchError, nothing
    written."""
    each = map if pool is None else pool.map
    out = Path(out)
    # in the order they were flown (run.json's start): the same tables and rows whether
    # pil-compare gives the folders in its plan's order or pil-report finds them on disk
    # (explain/<what was switched>/ sorts by what, not by when)
    runs = sorted(each(load_run, run_dirs), key=lambda r: (r.info.get("started", ""), str(r.dir)))
    unflown = [r for r in runs if not flew(r)]
    if len(unflown) == len(runs):
        raise BenchError(f"nothing to report: {runs[0].dir} {_no_step(runs[0])}"
                         if len(runs) == 1 else
                         f"nothing to report: none of the {len(runs)} runs flew a step")
    for r in unflown:
        if note is not None:
            note(f"left out {r.dir}: it {_no_step(r)}")
    runs = [r for r in runs if flew(r)]
    out.mkdir(parents=True, exist_ok=True)
    groups: dict[tuple, list[RunData]] = {}
    variants: dict[tuple, list[RunData]] = {}
    for r in runs:
        (variants if r.extra else groups).setdefault(judge.group_key(r), []).append(r)
    for key in [k for k in variants if k not in groups]:
        groups[key] = variants.pop(key)  # only flights beside the scenario as written (pil-run
        #                                  --nominal, --param): they are the comparison
    tables, drawn = {}, []
    for (sc, rate), bucket in sorted(groups.items()):
        for sets, runs_ in judge.split_sets(bucket):
            tag = f"{sc}-{rate:g}hz" + (f"-{sets}-sets" if sets else "")
            seeds = judge.split_seeds(runs_)
            # the tables' seed: the one with the most controllers, the first flown of those
            # (pil-compare flies it first); the other seeds are counted against it
            first = max(seeds, key=lambda s: len(seeds[s]))
            seeds = {first: seeds[first]} | {s: r for s, r in seeds.items() if s != first}
            # the flights beside a comparison are flown with the sets it was asked for
            near = variants.get((sc, rate), []) if sets is None else []
            beside = [v for v in near if v.seed == first]
            aside = [v for v in near if v.seed != first]
            tables[tag] = judge.group(seeds[first], beside, seeds, aside)
            tables[tag]["sets"] = sets
            tables[tag]["flights"] = [judge.flight(r) | {"folder": _where(r.dir, out)}
                                      for r in in_table_order(
                                          [r for s in seeds.values() for r in s])
                                      + in_table_order(beside) + in_table_order(aside)]
            drawn.append((tag, [(r.label, _truth_over(r)) for r in seeds[first]]))
    jobs = [figure_jobs(runs_, out / f"figures-{tag}") if draw else [] for tag, runs_ in drawn]
    made = iter(list(each(figures.draw, [job for group in jobs for job in group])))
    for (tag, _), group in zip(drawn, jobs):
        tables[tag]["figures"] = [p.name for p in (next(made) for _ in group) if p is not None]
    write_json(out / "tables.json", tables)
    tables = json.loads((out / "tables.json").read_text())  # what the report says is this data
    report = out / "report.md"
    title = title or "pil-bench comparison: " + ", ".join(dict.fromkeys(r.scenario for r in runs))
    # the folders where they are among themselves (explain/..., seeds/...: the bare names of
    # flights flown again repeat), sorted: the same list whether pil-compare gives them in its
    # plan's order or pil-report finds them on disk, whatever its --out
    base = Path(os.path.commonpath([r.dir.resolve().parent for r in runs + unflown]))
    named = {r.dir: str(r.dir.resolve().relative_to(base)) for r in runs + unflown}
    report.write_text(render.report(tables, title, sorted(named[r.dir] for r in runs),
                                    {named[r.dir]: r.info.get("reason", "") for r in unflown}))
    return report


def flew(r: RunData) -> bool:
    """Whether the run has a step on disk."""
    return "t" in r.cols and len(r.cols["t"]) > 0


def _no_step(r: RunData) -> str:
    reason = r.info.get("reason") or ""
    return f"flew no step ({r.status}{': ' + reason if reason else ''})"


def in_table_order(runs: list[RunData]) -> list[RunData]:
    """Runs as every table of the report lists them: by seed, then by what was switched (in the
    order the first of each was flown, the rows of the 'why' tables), then by controller in
    the registry's order, the rows of the ISE and IADU tables."""
    first: dict = {}
    for r in runs:
        first.setdefault((r.seed, r.variant, json.dumps(r.overrides, sort_keys=True), r.rate),
                         len(first))
    return sorted(runs, key=lambda r: (first[r.seed, r.variant, json.dumps(
        r.overrides, sort_keys=True), r.rate], r.controller))


def _truth_over(r: RunData) -> truth.WithTruth:
    """A run's columns, with the true signals of its controller's estimates: the observers'
    where its run.json gives the controller's nominal airframe, the differentiators' where it
    logs their inputs."""
    return truth.WithTruth(r.cols, r.info.get("vehicle", {}).get("firmware_airframe"))


def _where(run_dir: Path, out: Path) -> str:
    """A run folder as the report names it: relative to the report's folder when under it."""
    try:
        return str(run_dir.resolve().relative_to(out.resolve()))
    except ValueError:
        return str(run_dir)
