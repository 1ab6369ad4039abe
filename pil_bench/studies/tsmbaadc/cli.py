"""pil-compare and pil-report for the paper's study: parse, check, fly the plan (plan.py), report
(report.py). Ctrl-C stops a comparison; what is on disk is reported."""

from __future__ import annotations

import argparse
import signal
import time
from datetime import datetime
from pathlib import Path

from ... import flights, options
from ...errors import BenchError, ConfigError
from ...stop import signal_status, signals_stop_the_run


def report_main(argv: list[str] | None = None) -> int:
    """pil-report: re-render tables, figures and the report from stored run folders."""
    from rich.console import Console

    console = Console(stderr=True)
    p = argparse.ArgumentParser(
        prog="pil-report",
        description="Re-render the comparison tables (Tables 3-5 layout), the paper's claims and "
                    "the figures from stored run folders, without flying again.")
    p.add_argument("runs", nargs="+", type=Path,
                   help="run folders (each with run.json), or folders holding them (a "
                        "pil-compare folder: every run under it)")
    p.add_argument("--out", type=Path, default=None,
                   help="folder for report.md and figures (default: the single run's "
                        "report/, the single pil-compare folder itself, or ./report)")
    options.add_jobs_option(p, "processes that read the runs and draw the figures (default 1)")
    options.add_figures_option(p)
    a = p.parse_args(argv)
    from ...recorder import check_folder

    runs = []
    for d in a.runs:
        found = [d] if (d / "run.json").is_file() else sorted(
            f.parent for f in d.glob("**/run.json"))
        if not found:
            options.error(console, f"pil-report: {d}: not a run folder (no run.json) and no "
                                   f"run folder under it")
            return 2
        runs += found
    single = len(a.runs) == 1
    out = a.out or (a.runs[0] / "report" if single and runs == a.runs else
                    a.runs[0] if single else Path("report"))
    try:
        check_folder(out)
    except BenchError as err:
        options.error(console, f"pil-report: {err}")
        return 2
    pool = None
    began = time.time() - 0.1  # file times come from the kernel's coarse clock, a tick behind
    try:
        # Ctrl-C, SIGTERM, SIGHUP: one line and 128 + N, as pil-run (one ignored stays ignored)
        with signals_stop_the_run():
            from .report import build_report  # numerics and matplotlib: seconds to load

            try:  # --scheduler: its workers must see the run folders
                pool = flights.pool(a.jobs, a.scheduler) if a.jobs > 1 or a.scheduler else None
                report = build_report(runs, out, pool=pool, draw=not a.no_figures,
                                      note=lambda text: console.print(
                                          f"pil-report: {text}", markup=False,
                                          highlight=False, soft_wrap=True))
            finally:
                if pool is not None:
                    pool.shutdown(wait=True)
    except BenchError as err:
        options.error(console, f"pil-report: {err}")
        return 2
    except KeyboardInterrupt as sig:
        options.error(console, f"pil-report: interrupted; {_written(out, began)}")
        return signal_status(getattr(sig, "signum", None) or signal.SIGINT)
    _result(report)
    return 0


def _written(out: Path, since: float) -> str:
    """What an interrupted pil-report left in ``out``: report.md is written last, after the
    figures and tables.json."""
    report = out / "report.md"
    if report.is_file() and report.stat().st_mtime >= since:
        return f"{report} was being written: it may be incomplete"
    drawn = [p for p in out.glob("figures-*/*.png") if p.stat().st_mtime >= since]
    return ("no report written" + (f"; {len(drawn)} figures drawn in {out}" if drawn else ""))


def _parser(names: list[str]) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="pil-compare",
        description="Fly every flight control system of Table 2 on the scenarios with one seed "
                    "and link, at each rate, and write one comparison report (ISE as Tables 3/5, "
                    "IADU as Table 4, the paper's claims held or not at each rate, figures); "
                    "with --seeds, also at more seeds, each claim counted over them. "
                    "E.g. pil-compare scenario1 scenario2 --rates 25,50 --param-set fcs4@50=paper")
    p.add_argument("scenarios", nargs="+")
    p.add_argument("--controllers", default=",".join(names),
                   help=f"comma-separated (default: {','.join(names)})")
    p.add_argument("--link", choices=options.FLEET_LINKS, default="inproc",
                   help="transport to the loopback autopilot the bench starts for each flight: "
                        "inproc, direct, udp or serial, as pil-run's (default inproc)")
    p.add_argument("--rates", default=None,
                   help="comma-separated control rates, Hz (default: each scenario's)")
    seed = p.add_mutually_exclusive_group()
    seed.add_argument("--seed", type=int, default=None,
                      help="run seed of every flight (default: each scenario's own)")
    seed.add_argument("--seeds", default=None,
                      help="comma-separated run seeds, 'scenario' for each scenario's own: the "
                           "first seed's flights make the tables, figures and 'why'; the claims "
                           "are also counted over every seed (e.g. scenario,11,12,13,14,15)")
    p.add_argument("--duration", type=float, default=None,
                   help="seconds each flight flies (default: the scenario's)")
    p.add_argument("--param-set", action="append", default=[], metavar="FCS[@RATE]=SET",
                   help="parameter set for one controller, at every rate or at one "
                        "(e.g. fcs4@50=paper); repeatable")
    p.add_argument("--nominal", action="store_true",
                   help="switch off every disturbance, uncertainty and sensor error")
    options.add_set_option(p)
    p.add_argument("--no-paper-sets", action="store_true",
                   help="at the paper's rate (25 Hz), do not also fly FCS1 and FCS4 with the "
                        "paper's own gains (PX4's defaults, section 4.2's) where other sets are "
                        "flown (by default they are, into paper-sets/, and the report judges the "
                        "claims with them too: the paper's literal claim)")
    p.add_argument("--no-explain", action="store_true",
                   help="where a claim about FCS4 is not held, do not fly it (and those the "
                        "claim compares it with) again with each source of error off in turn "
                        "(the report's 'why'; by default they are, into explain/)")
    p.add_argument("--explain-tlogs", action="store_true",
                   help="keep the MAVLink tlog of the flights in explain/ too (by default only "
                        "the comparison's own flights keep theirs: half a comparison's size)")
    options.add_jobs_option(p, "flights at once, each in a process of its own (default 1); the "
                               "flights and the report do not depend on it")
    options.add_figures_option(p)
    p.add_argument("--out", type=Path, default=Path("runs"),
                   help="folder for the comparison's folder compare-<time>/ (default ./runs)")
    return p


def _param_sets(items: list[str]) -> dict[tuple, str]:
    """--param-set FCS[@RATE]=SET items: {(controller, rate or None): set}."""
    sets: dict[tuple, str] = {}
    for text in items:
        key, sep, name = text.partition("=")
        fcs, at, rate_text = key.partition("@")
        if not sep or not name or (at and not options.is_number(rate_text)):
            raise ConfigError("--param-set", f"expected FCS=SET or FCS@RATE=SET, got {text!r}")
        where = (fcs, float(rate_text) if at else None)
        if where in sets:
            raise ConfigError("--param-set", f"{key} given twice ({sets[where]}, {name})")
        sets[where] = name
    return sets


def _check(sets: dict, controllers: list[str], names: list[str], rates, scenarios,
           seeds) -> None:
    """What no flight would use, or could not tell apart, is a typo: refused by name."""
    unknown = [c for c in controllers if c not in names]
    if unknown:
        raise ConfigError("--controllers", f"unknown {', '.join(unknown)}; known: "
                          f"{', '.join(names)}")
    flown_rates = set(rates) if rates else {sc.rate for sc in scenarios}
    for fcs, rate in sets:
        if fcs not in controllers:
            raise ConfigError("--param-set", f"{fcs} is not flown (--controllers: "
                              f"{', '.join(controllers)})")
        if rate is not None and rate not in flown_rates:
            raise ConfigError("--param-set", f"{fcs}@{rate:g}: no comparison at {rate:g} "
                              f"Hz (rates flown: "
                              f"{', '.join(f'{r:g}' for r in sorted(flown_rates))})")
    for sc in scenarios:
        resolved = [sc.data["seed"] if s is None else s for s in seeds]
        twice = sorted({s for s in resolved if resolved.count(s) > 1})
        if twice:
            raise ConfigError("--seeds", f"seed {twice[0]} given twice for {sc.name} "
                              f"('scenario' is its own seed, {sc.data['seed']})")


def compare_main(argv: list[str] | None = None) -> int:
    """pil-compare: fly every controller on scenarios at one or more rates and seeds, one link;
    then one report over all of them."""
    from rich.console import Console

    from ...link.loopback import controllers as registry

    console = Console(stderr=True)
    names = registry()
    a = _parser(names).parse_args(argv)
    from ...bench import RunOptions, resolve  # after the parser: --help loads no numerics
    from ...recorder import check_folder
    from ...runs import load_run
    from ...scenario import load_scenario, parse_overrides
    from . import plan
    from .report import build_report

    try:
        rates = options.rates(a.rates) if a.rates else None
        sets = _param_sets(a.param_set)
        controllers = [c for c in a.controllers.split(",") if c]
        scenarios = [load_scenario(s, parse_overrides(a.set)) for s in a.scenarios]
        scenarios = [s.nominal() for s in scenarios] if a.nominal else scenarios
        seeds = options.seeds(a.seeds) if a.seeds else [a.seed]
        _check(sets, controllers, names, rates, scenarios, seeds)
        check_folder(a.out)
        folder = a.out / f"compare-{datetime.now():%Y%m%d-%H%M%S}"

        def run_options(f: plan.Flight) -> RunOptions:
            return RunOptions(
                link=a.link, controller=f.controller, param_set=f.param_set, params=f.params,
                rate=f.rate * f.step, seed=f.seed, duration=a.duration,
                out=folder / f.folder,  # explain/<what was switched>/: a tlog if asked
                tlog=a.explain_tlogs or f.folder.partition("/")[0] != "explain")

        def note(text: str) -> None:  # a flight left out of the report
            console.print(f"pil-compare: {text}", markup=False, highlight=False,
                          soft_wrap=True)

        groups = plan.comparison(scenarios, rates, controllers, seeds, sets,
                                 not a.no_paper_sets)
        # every flight of the plan as its run would resolve it (a set the controller lacks, a
        # duration of no step), before the cluster starts: a refusal flies nothing, writes nothing
        for g in groups:
            for f in g.main + g.paper_main + g.more_seeds + g.paper_more:
                resolve(f.scenario, run_options(f))
        pool = flights.pool(a.jobs, a.scheduler)

        def fly(f: plan.Flight):
            """Start one flight of the plan; its future gives (run folder, status, reason)."""
            sc = f.scenario
            label = (f"{sc.name} at {f.rate * f.step:g} Hz: flying {f.controller} "
                     f"({f.param_set or 'default'})" + (f" {sc.variant}" if sc.variant else "")
                     + "".join(f" {k}={v:g}" for k, v in f.params.items())
                     + (f" seed {f.seed}" if f.seed is not None else ""))
            return flights.start(pool, label, sc, run_options(f))

        try:
            # every group's flights at every seed first, so that all --jobs have work; a
            # group's flights beside it once its first seed is on disk; folders in this order
            started = [[fly(f) for f in flights_] for g in groups
                       for flights_ in (g.main, g.paper_main, g.more_seeds, g.paper_more)]
            beside = []
            for g, main in zip(groups, started[::4]):
                flown = [] if a.no_explain else [load_run(flights.result(f)) for f in main]
                beside.append([fly(f) for f in plan.explain(g, flown, a.nominal)])
            dirs = [flights.result(f) for i, extra in enumerate(beside)
                    for f in started[4 * i] + started[4 * i + 1] + extra
                    + started[4 * i + 2] + started[4 * i + 3]]
            # the title names the runs' scenarios; a cluster's workers do not see these folders
            report = build_report(dirs, folder, pool=pool if pool.local else None,
                                  draw=not a.no_figures, note=note)
        except BenchError:  # a flight refused as it started: those in the air stop, kept
            pool.shutdown(wait=True, cancel_futures=True, why=flights.REFUSED)
            flown = sorted(f.parent for f in folder.glob("**/run.json"))
            if flown:
                console.print(f"pil-compare: the {len(flown)} flights flown before it are in "
                              f"{folder}", markup=False, highlight=False, soft_wrap=True)
            raise
        except KeyboardInterrupt:
            pool.hush()  # a second SIGINT of the same Ctrl-C must not cut the stopping short
            pool.shutdown(wait=True, cancel_futures=True)
            # what is on disk, not what the futures say: a flight that ended between its run
            # and its future's result is in its folder, as is the one in the air (interrupted)
            dirs = sorted(f.parent for f in folder.glob("**/run.json"))
            report = None
            if dirs:
                try:
                    report = build_report(dirs, folder, "pil-bench comparison (interrupted): "
                                          + ", ".join(s.name for s in scenarios),
                                          draw=not a.no_figures, note=note)
                except BenchError:  # every flight on disk flew no step: nothing to report
                    pass
            if report is not None:
                console.print(f"interrupted: report of the {len(dirs)} flights flown: {report}",
                              markup=False, highlight=False, soft_wrap=True)
                _result(report)
            elif dirs:
                console.print(f"interrupted before any flight flew a step: their folders are in "
                              f"{folder}", markup=False, highlight=False, soft_wrap=True)
            else:
                console.print("interrupted before any flight was flown", markup=False,
                              highlight=False)
            return 130
        finally:  # a refused flight stops the rest: what has not started never will
            pool.shutdown(wait=True, cancel_futures=True)
    except BenchError as err:
        options.error(console, f"pil-compare: {err}")
        return 2
    _result(report)
    return 0


def _result(report: Path) -> None:
    """The command's result on stdout, progress and refusals being on stderr (as pil-run's
    summary): ``pil-compare ... > out`` keeps where the report is."""
    print(f"report: {report}", flush=True)
