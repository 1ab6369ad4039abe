"""pil-run: fly one scenario with one flight control system over one link, and log it.

    pil-run scenario1 --link udp
    pil-run scenario2 --controller fcs4 --link serial
    pil-run scenario1 --link serial --external --device /dev/ttyACM0 --baud 921600
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import Future
from pathlib import Path

from .errors import BenchError, ConfigError


def _error(console, text: str) -> None:
    """A refusal or failure for the user: one line, whatever the terminal's width."""
    console.print(text, style="bold red", markup=False, highlight=False, soft_wrap=True)


def _add_set_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one scenario value, VALUE in TOML syntax (repeatable; e.g. "
                        "--set wind.w20=30 --set sensors.velocity.enabled=true)")


def _params(items: list[str]) -> dict:
    out = {}
    for text in items:
        key, sep, value = text.partition("=")
        try:
            if not sep:
                raise ValueError
            out[key.strip()] = float(value)
        except ValueError:
            raise ConfigError("--param", f"expected NAME=NUMBER, got {text!r}") from None
    return out


def build_parser() -> argparse.ArgumentParser:
    from firmware_stub.fcs import names

    from .bench import PACES
    from .link import REGISTRY

    p = argparse.ArgumentParser(prog="pil-run", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario",
                   help="scenario name (scenario1, scenario2, ...) or path to a TOML file")
    p.add_argument("--link", choices=list(REGISTRY), default="inproc",
                   help="transport to the controller: inproc (same process, model-in-the-loop), "
                        "udp (loopback) or serial (pty pair, or --device); default inproc")
    p.add_argument("--controller", choices=names(), default=None,
                   help="flight control system of Table 2 (default: the scenario's)")
    p.add_argument("--param-set", default=None,
                   help="named parameter set of the controller (e.g. fcs1: px4, 25hz)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="override one controller parameter (repeatable)")
    p.add_argument("--pace", choices=PACES, default="lockstep",
                   help="lockstep: wait for every answer (deterministic, as fast as possible); "
                        "realtime: wall-clock period, late answers are misses (default lockstep)")
    p.add_argument("--rate", type=float, default=None,
                   help="control and logging rate in Hz (default: the scenario's, 25 Hz)")
    p.add_argument("--duration", type=float, default=None,
                   help="seconds to fly (default: the scenario's)")
    p.add_argument("--seed", type=int, default=None,
                   help="random seed of the run (default: the scenario's)")
    p.add_argument("--out", type=Path, default=Path("runs"),
                   help="folder for run folders (default ./runs)")
    p.add_argument("--external", action="store_true",
                   help="do not start pil-fw: wait for an autopilot already on the link "
                        "(a Pixhawk)")
    p.add_argument("--device", default=None,
                   help="serial device for --external (e.g. /dev/ttyACM0)")
    p.add_argument("--baud", type=int, default=921600, help="serial baud rate (default 921600)")
    p.add_argument("--peer", default=None, help="HOST:PORT of an external UDP autopilot")
    p.add_argument("--bind", default="127.0.0.1", help="local UDP address (default loopback)")
    p.add_argument("--answer-timeout", type=float, default=0.2,
                   help="lockstep: seconds without an answer before a step is re-sent "
                        "(default 0.2)")
    p.add_argument("--retries", type=int, default=10,
                   help="lockstep: re-sends before the controller is declared silent "
                        "(default 10)")
    p.add_argument("--deadline", type=float, default=0.5,
                   help="realtime: answer budget as a fraction of the period (default 0.5)")
    p.add_argument("--max-misses", type=int, default=25,
                   help="realtime: consecutive misses that trip the failsafe (default 25)")
    p.add_argument("--no-internals", action="store_true",
                   help="do not log the controller's internal signals")
    p.add_argument("--nominal", action="store_true",
                   help="switch off every disturbance, uncertainty and sensor error of the "
                        "scenario")
    _add_set_option(p)
    p.add_argument("--signing-key", type=Path, default=None, metavar="FILE",
                   help="MAVLink 2 signing with the key in FILE (64 hex digits), given to pil-fw "
                        "too; unsigned or wrongly signed messages are refused and counted")
    faults = p.add_argument_group(
        "link faults", "injected on every transport, both directions, seeded by the run's seed; "
        "each overrides the scenario's [faults] table (default: off)")
    from .link.faults import FAULT_FIELDS

    for name, (_, _, text) in FAULT_FIELDS.items():
        faults.add_argument("--" + name.replace("_", "-"), type=float, default=None,
                            metavar="MS" if name.endswith("_ms") else "P", help=text)
    p.add_argument("--firmware", choices=("python", "c", "qemu"), default="python",
                   help="the autopilot the bench starts: python (pil-fw), c (pil-fw in C, with "
                        "--link udp or serial) or qemu (the C on an emulated Cortex-M4F, "
                        "qemu-system-arm); default python")
    p.add_argument("--qemu-channel", choices=("semihosting", "usart"), default="semihosting",
                   help="--firmware qemu: the guest's link, semihosting (fast, default) or its "
                        "USART1 (as a Pixhawk's TELEM port; slow under QEMU)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def _check_args(a) -> None:
    from .scenario import check_rate

    if a.rate is not None:
        check_rate(a.rate)
    if a.duration is not None and not (math.isfinite(a.duration) and a.duration > 0):
        raise ConfigError("--duration", f"must be a positive number of seconds, got {a.duration!r}")
    if a.seed is not None and a.seed < 0:
        raise ConfigError("--seed", f"must be a non-negative integer, got {a.seed}")
    if not (math.isfinite(a.answer_timeout) and a.answer_timeout > 0):
        raise ConfigError("--answer-timeout", f"must be positive, got {a.answer_timeout!r}")
    if a.retries < 0:
        raise ConfigError("--retries", f"must be 0 or more, got {a.retries}")
    if not (0.0 < a.deadline <= 1.0):
        raise ConfigError("--deadline", f"must be in (0, 1], got {a.deadline!r}")
    if a.max_misses < 1:
        raise ConfigError("--max-misses", f"must be at least 1, got {a.max_misses}")
    if not 0 < a.baud <= 20_000_000:
        raise ConfigError("--baud", f"must be a positive rate up to 20000000, got {a.baud}")
    if a.external and a.link == "serial" and not a.device:
        raise ConfigError("--device", "--external --link serial needs the autopilot's serial "
                          "device, e.g. --device /dev/ttyACM0")
    if a.external and a.link == "udp" and not a.peer:
        raise ConfigError("--peer", "--external --link udp needs the autopilot's HOST:PORT")
    if a.external and a.link == "inproc":
        raise ConfigError("--external", "needs --link udp or serial (inproc runs the loopback "
                          "firmware in this process)")
    from .errors import LinkError
    from .link.udp import _address, bind_address

    for flag, value, parse in (("--peer", a.peer, _address), ("--bind", a.bind, bind_address)):
        if value is not None:
            try:
                parse(value)
            except LinkError as err:
                raise ConfigError(flag, str(err).split(" ", 1)[1]) from None
    if a.signing_key is not None and not a.signing_key.is_file():
        raise ConfigError("--signing-key", f"no such file {str(a.signing_key)!r}")
    from .link.faults import Faults

    for name, value in _fault_args(a).items():
        try:
            Faults.from_mapping({name: value})
        except ConfigError as err:
            raise ConfigError("--" + name.replace("_", "-"), err.reason) from None


def _fault_args(a) -> dict:
    """The fault flags given on the command line, by their [faults] names."""
    from .link.faults import FAULT_FIELDS

    return {n: getattr(a, n) for n in FAULT_FIELDS if getattr(a, n) is not None}


def main(argv: list[str] | None = None) -> int:
    from rich.console import Console

    console = Console(stderr=True)
    args = build_parser().parse_args(argv)
    try:
        _check_args(args)
        from .bench import RunOptions
        from .scenario import load_scenario, parse_overrides

        sc = load_scenario(args.scenario, parse_overrides(args.set))
        if args.nominal:
            sc = sc.nominal()
        opt = RunOptions(link=args.link, controller=args.controller, param_set=args.param_set,
                         params=_params(args.param), pace=args.pace, rate=args.rate,
                         duration=args.duration, seed=args.seed, out=args.out,
                         external=args.external, device=args.device, baud=args.baud,
                         peer=args.peer, bind=args.bind, answer_timeout=args.answer_timeout,
                         retries=args.retries, deadline=args.deadline,
                         max_misses=args.max_misses, internals=not args.no_internals,
                         signing_key=args.signing_key, faults=_fault_args(args),
                         firmware=args.firmware, qemu_channel=args.qemu_channel)
        result = _run_with_progress(sc, opt, console, quiet=args.quiet)
    except BenchError as err:
        _error(console, f"pil-run: {err}")
        return 2
    except KeyboardInterrupt:  # before the run folder exists (a run in flight handles its own)
        _error(console, "pil-run: interrupted before the run started")
        return 130
    from .report import summary_table

    console.print(summary_table(result))
    style = "green" if result.ok else "bold red"
    console.print(f"{result.status}: {result.reason}", style=style, markup=False, highlight=False,
                  soft_wrap=True)
    console.print(f"run folder: {result.run_dir}", markup=False, highlight=False)
    return 0 if result.ok else 1


def _run_with_progress(sc, opt, console, quiet: bool):
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from .bench import run

    if quiet:
        return run(sc, opt)
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                  TextColumn("{task.completed}/{task.total} steps"), TimeElapsedColumn(),
                  console=console, transient=False) as bar:
        task = bar.add_task(f"{sc.name} {opt.controller or sc.data['controller']} {opt.link}",
                            total=None, visible=False)  # shown from the first step: a run
        # refused before it (a bad parameter set) prints its error alone

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total, visible=True)

        opt.progress = progress
        return run(sc, opt)


def report_main(argv: list[str] | None = None) -> int:
    """pil-report: re-render tables, figures and the report from stored run folders."""
    from rich.console import Console

    from .compare import build_report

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
    _add_jobs_option(p, "processes that read the runs and draw the figures (default 1)")
    a = p.parse_args(argv)
    runs = []
    for d in a.runs:
        found = [d] if (d / "run.json").is_file() else sorted(
            f.parent for f in d.glob("**/run.json"))
        if not found:
            _error(console, f"pil-report: {d}: not a run folder (no run.json) and no run "
                            f"folder under it")
            return 2
        runs += found
    single = len(a.runs) == 1
    out = a.out or (a.runs[0] / "report" if single and runs == a.runs else
                    a.runs[0] if single else Path("report"))
    pool = _pool(a.jobs)
    try:
        report = build_report(runs, out, pool=pool)
    except BenchError as err:
        _error(console, f"pil-report: {err}")
        return 2
    finally:
        pool.shutdown(wait=True)
    console.print(f"report: {report}", markup=False, highlight=False)
    return 0


def compare_main(argv: list[str] | None = None) -> int:
    """pil-compare: fly FCS1-FCS4 on scenarios at one or more rates and seeds, one link; then
    one report over all of them."""
    from datetime import datetime

    from rich.console import Console

    from firmware_stub.fcs import names

    from .bench import RunOptions
    from .compare import (
        FINER_STEP,
        build_report,
        explain_plan,
        explain_readings,
        explain_rivals,
        explain_scalings,
        load_run,
    )
    from .scenario import load_scenario, parse_overrides

    console = Console(stderr=True)
    p = argparse.ArgumentParser(
        prog="pil-compare",
        description="Fly every flight control system of Table 2 on the scenarios with one seed "
                    "and link, at each rate, and write one comparison report (ISE as Tables 3/5, "
                    "IADU as Table 4, the paper's claims held or not at each rate, figures); "
                    "with --seeds, also at more seeds, each claim counted over them. "
                    "E.g. pil-compare scenario1 scenario2 --rates 25,50 --param-set fcs4@50=paper")
    p.add_argument("scenarios", nargs="+")
    p.add_argument("--controllers", default=",".join(names()),
                   help=f"comma-separated (default: {','.join(names())})")
    p.add_argument("--link", default="inproc", help="inproc, udp or serial (default inproc)")
    p.add_argument("--rates", default=None,
                   help="comma-separated control rates, Hz (default: each scenario's)")
    seed = p.add_mutually_exclusive_group()
    seed.add_argument("--seed", type=int, default=None)
    seed.add_argument("--seeds", default=None,
                      help="comma-separated run seeds, 'scenario' for each scenario's own: the "
                           "first seed's flights make the tables, figures and 'why'; the claims "
                           "are also counted over every seed (e.g. scenario,11,12,13,14,15)")
    p.add_argument("--duration", type=float, default=None)
    p.add_argument("--param-set", action="append", default=[], metavar="FCS[@RATE]=SET",
                   help="parameter set for one controller, at every rate or at one "
                        "(e.g. fcs4@50=paper); repeatable")
    p.add_argument("--nominal", action="store_true",
                   help="switch off every disturbance, uncertainty and sensor error")
    _add_set_option(p)
    p.add_argument("--no-explain", action="store_true",
                   help="where a claim about FCS4 is not held, do not fly it (and those the "
                        "claim compares it with) again with each source of error off in turn "
                        "(the report's 'why'; by default they are, into explain/)")
    _add_jobs_option(p, "flights at once, each in a process of its own (default 1); the "
                        "flights and the report do not depend on it")
    p.add_argument("--out", type=Path, default=Path("runs"))
    a = p.parse_args(argv)
    try:
        rates = _rates(a.rates) if a.rates else None
        sets: dict[tuple, str] = {}
        for text in a.param_set:
            key, sep, name = text.partition("=")
            fcs, at, rate_text = key.partition("@")
            if not sep or not name or (at and not _is_number(rate_text)):
                raise ConfigError("--param-set", f"expected FCS=SET or FCS@RATE=SET, got {text!r}")
            where = (fcs, float(rate_text) if at else None)
            if where in sets:
                raise ConfigError("--param-set", f"{key} given twice ({sets[where]}, {name})")
            sets[where] = name
        controllers = [c for c in a.controllers.split(",") if c]
        unknown = [c for c in controllers if c not in names()]
        if unknown:
            raise ConfigError("--controllers", f"unknown {', '.join(unknown)}; known: "
                              f"{', '.join(names())}")
        scenarios = [load_scenario(s, parse_overrides(a.set)) for s in a.scenarios]
        scenarios = [s.nominal() for s in scenarios] if a.nominal else scenarios
        flown_rates = set(rates) if rates else {sc.rate for sc in scenarios}
        for fcs, rate in sets:  # a set no flight would use is a typo, not a choice
            if fcs not in controllers:
                raise ConfigError("--param-set", f"{fcs} is not flown (--controllers: "
                                  f"{', '.join(controllers)})")
            if rate is not None and rate not in flown_rates:
                raise ConfigError("--param-set", f"{fcs}@{rate:g}: no comparison at {rate:g} "
                                  f"Hz (rates flown: "
                                  f"{', '.join(f'{r:g}' for r in sorted(flown_rates))})")
        seeds = _seeds(a.seeds) if a.seeds else [a.seed]
        for sc in scenarios:
            resolved = [sc.data["seed"] if s is None else s for s in seeds]
            twice = sorted({s for s in resolved if resolved.count(s) > 1})
            if twice:
                raise ConfigError("--seeds", f"seed {twice[0]} given twice for {sc.name} "
                                  f"('scenario' is its own seed, {sc.data['seed']})")
        folder = a.out / f"compare-{datetime.now():%Y%m%d-%H%M%S}"
        pool = _pool(a.jobs)

        def fly(sc, rate, scenario, c: str, out: Path, params=None, seed=seeds[0], step=1):
            """Start one flight of the comparison at ``rate`` (flown at ``step`` times it); its
            future gives (run folder, status, reason)."""
            pset = sets.get((c, rate), sets.get((c, None)))
            label = (f"{sc.name} at {rate * step:g} Hz: flying {c} ({pset or 'default'})"
                     + (f" {scenario.variant}" if scenario.variant else "")
                     + "".join(f" {k}={v:g}" for k, v in (params or {}).items())
                     + (f" seed {seed}" if seed is not None else ""))
            return _start(pool, label, scenario, RunOptions(
                link=a.link, controller=c, param_set=pset, params=params or {},
                rate=rate * step, seed=seed, duration=a.duration, out=out))

        try:
            # first every flight that waits for no other, so that all --jobs have work; a
            # group's sources-off flights once its four are flown; folders in this order
            groups = [(sc, rate, [fly(sc, rate, sc, c, folder) for c in controllers],
                       [fly(sc, rate, sc, c, folder / "seeds", seed=s)
                        for s in seeds[1:] for c in controllers])
                      for sc in scenarios for rate in rates or [sc.rate]]
            later = []
            for sc, rate, main, _ in groups:
                flown = [] if a.no_explain else [load_run(_result(f)) for f in main]
                plan = explain_plan(flown) if flown else []
                later.append([fly(sc, rate, variant, c, folder / "explain") for variant in (
                    [sc.without(k) for k in sc.sources_on()] + [sc.nominal()]
                    if plan and not a.nominal else []) for c in plan]
                    + [fly(sc, rate, sc, "fcs4", folder / "explain", params)
                       for params in (explain_readings(flown) if flown else [])]
                    + [fly(sc, rate, sc.scaled(source, keys, f), c, folder / "explain")
                       for source, keys, f, who in (explain_scalings(flown, sc.sources_on())
                                                    if flown else []) for c in who]
                    + [fly(sc, rate, sc.finer_step(FINER_STEP), c, folder / "explain",
                           step=FINER_STEP)
                       for c in (explain_rivals(flown) if flown and _rate_ok(rate * FINER_STEP)
                                 else [])])
            dirs = [_result(f) for (_, _, main, more), extra in zip(groups, later)
                    for f in main + extra + more]
            report = build_report(dirs, folder, "pil-bench comparison: " + ", ".join(
                s.name for s in scenarios), pool)
        except KeyboardInterrupt:
            pool.shutdown(wait=True, cancel_futures=True)
            # what is on disk, not what the futures say: a flight that ended between its run
            # and its future's result is in its folder, as is the one in the air (interrupted)
            dirs = sorted(f.parent for f in folder.glob("**/run.json"))
            if dirs:
                report = build_report(dirs, folder, "pil-bench comparison (interrupted)")
                console.print(f"interrupted: report of the {len(dirs)} flights flown: {report}",
                              markup=False, highlight=False)
            else:
                console.print("interrupted before any flight was flown", markup=False,
                              highlight=False)
            return 130
        finally:  # a refused flight stops the rest: what has not started never will
            pool.shutdown(wait=True, cancel_futures=True)
    except BenchError as err:
        _error(console, f"pil-compare: {err}")
        return 2
    console.print(f"report: {report}", markup=False, highlight=False)
    return 0


def _add_jobs_option(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--jobs", type=_jobs, default=1, help=what)


def _jobs(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {n}")
    return n


def _pool(jobs: int):
    """--jobs N > 1: N worker processes; 1: every task here, in order (``_Here``)."""
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(jobs) if jobs > 1 else _Here()


class _Here:
    """--jobs 1: each flight flown at once, in this process, as submitted."""

    def submit(self, fn, *args) -> Future:
        f = Future()
        try:
            f.set_result(fn(*args))
        except Exception as err:  # as a worker's would, raised again by result()
            f.set_exception(err)
        return f

    map = staticmethod(map)

    def shutdown(self, wait: bool = True, cancel_futures: bool = False) -> None:
        pass


def _fly(label: str, scenario, options) -> tuple:
    """One flight of pil-compare or pil-sweep, in a worker or here: (run folder, status,
    reason), or (None, the error's text) for a BenchError, whose subclasses do not all survive
    pickling."""
    from .bench import run

    _line(label)
    try:
        r = run(scenario, options)
    except BenchError as err:
        return None, str(err)
    return r.run_dir, r.status, r.reason


def _flown(what: str, future: Future) -> None:
    """How a flight ended, once its future holds it (so that what is printed is recorded)."""
    if future.cancelled():
        return
    if future.exception() is not None:
        text = f"failed: {future.exception()!r}"
    else:
        done = future.result()
        text = f"refused: {done[1]}" if done[0] is None else f"{done[1]}: {done[2]}"
    _line(f"  {what}: {text}")


def _line(text: str) -> None:
    """One line to stderr in one write: workers and the parent share it."""
    sys.stderr.write(text + "\n")
    sys.stderr.flush()


def _start(pool, label: str, scenario, options) -> Future:
    """Submit one flight to ``pool``. A flight stopped by Ctrl-C while it is flown here
    (``_Here``) stops what would follow, as in a worker pool."""
    future = pool.submit(_fly, label, scenario, options)
    what = label.split(": flying ", 1)[-1]
    future.add_done_callback(lambda f: _flown(what, f))
    if future.done() and future.exception() is None and future.result()[1] == "interrupted":
        raise KeyboardInterrupt
    return future


def _result(future) -> Path:
    """The run folder of a finished flight; a refused flight stops the comparison, a flight
    stopped by Ctrl-C stops it too."""
    done = future.result()
    if done[0] is None:
        raise BenchError(done[1])
    if done[1] == "interrupted":
        raise KeyboardInterrupt
    return done[0]


def _rate_ok(rate: float) -> bool:
    from .scenario import check_rate

    try:
        check_rate(rate)
    except ConfigError:
        return False
    return True


def _rates(text: str) -> list[float]:
    """--rates: comma-separated control rates, each checked."""
    from .scenario import check_rate

    out = []
    for item in text.split(","):
        try:
            out.append(check_rate(float(item), "--rates"))
        except ValueError:
            raise ConfigError("--rates", f"{item!r} is not a number") from None
    return out


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def sweep_main(argv: list[str] | None = None) -> int:
    """pil-sweep: fly one controller at several control rates and seeds and tabulate what held."""
    from datetime import datetime
    from statistics import mean

    from rich.console import Console
    from rich.table import Table

    from firmware_stub.fcs import names

    from .bench import RunOptions
    from .compare import markdown_table
    from .metrics import WRENCH
    from .recorder import write_json
    from .scenario import load_scenario, parse_overrides

    console = Console(stderr=True)
    p = argparse.ArgumentParser(
        prog="pil-sweep",
        description="Fly one controller and parameter set at several control rates and seeds on "
                    "one or more scenarios and tabulate diverged/stable, ISE and IADU, with the "
                    "mean over the seeds. E.g. pil-sweep scenario1 scenario2 --controller fcs4 "
                    "--param-set paper; pil-sweep scenario2 --controller fcs2 --rates 25 "
                    "--seeds scenario,11,12,13,14,15 --without uncertainty")
    p.add_argument("scenarios", nargs="+")
    p.add_argument("--controller", default="fcs4", choices=names())
    p.add_argument("--param-set", default=None)
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="override one controller parameter (repeatable)")
    p.add_argument("--rates", default="25,33,40,50,100", help="comma-separated Hz")
    p.add_argument("--link", default="inproc")
    p.add_argument("--seeds", default="scenario",
                   help="comma-separated run seeds; 'scenario' is each scenario's own "
                        "(default: scenario)")
    p.add_argument("--duration", type=float, default=None)
    p.add_argument("--nominal", action="store_true",
                   help="switch off every disturbance, uncertainty and sensor error")
    _add_set_option(p)
    p.add_argument("--without", default="", metavar="SOURCE[,SOURCE...]",
                   help="switch these sources of error off (e.g. uncertainty, wind, "
                        "sensors.position)")
    _add_jobs_option(p, "flights at once, each in a process of its own (default 1)")
    p.add_argument("--out", type=Path, default=Path("runs"))
    a = p.parse_args(argv)
    try:
        rates = _rates(a.rates)
        params = _params(a.param)
        seeds = _seeds(a.seeds)
        off = [k for k in a.without.split(",") if k]
        scenarios = [load_scenario(s, parse_overrides(a.set)).without(*off) for s in a.scenarios]
        scenarios = [s.nominal() for s in scenarios] if a.nominal else scenarios
    except BenchError as err:
        _error(console, f"pil-sweep: {err}")
        return 2
    folder = a.out / f"sweep-{datetime.now():%Y%m%d-%H%M%S}-{a.controller}"
    title = f"{a.controller} ({a.param_set or 'default set'}) sweep"
    header = (["scenario", "rate Hz", "seed", "outcome", "ISE x", "ISE y", "ISE z"]
              + [f"IADU {u}" for u in WRENCH])

    def cells(ise_: dict, iadu_: dict) -> list[str]:
        return ([f"{ise_.get(k, math.nan):.3g}" for k in "xyz"]
                + [f"{iadu_.get(u, math.nan):.3g}" for u in WRENCH])

    pool = _pool(a.jobs)

    def start(sc, rate: float, seed: int | None):
        label = (f"{sc.name} at {rate:g} Hz: flying {a.controller} seed "
                 f"{sc.data['seed'] if seed is None else seed}")
        return _start(pool, label, sc, RunOptions(
            link=a.link, controller=a.controller, param_set=a.param_set, params=params,
            rate=rate, seed=seed, duration=a.duration, out=folder))

    try:
        flights = [(sc, rate, [start(sc, rate, s) for s in seeds])
                   for sc in scenarios for rate in rates]
        done = [(sc, rate, [_result(f) for f in futures]) for sc, rate, futures in flights]
    except BenchError as err:
        _error(console, f"pil-sweep: {err}")
        return 2
    except KeyboardInterrupt:  # the flights in the air end as interrupted, their data kept
        pool.shutdown(wait=True, cancel_futures=True)
        console.print(f"pil-sweep: interrupted; the flights flown are in {folder}",
                      markup=False, highlight=False)
        return 130
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    rows, lines = [], []
    for sc, rate, dirs in done:
        label = sc.name + (f" {sc.variant}" if sc.variant else "")
        flown = []
        for d in dirs:
            info = json.loads((d / "run.json").read_text())
            m = info.get("metrics", {})
            flown.append({"scenario": sc.name, "variant": sc.variant, "rate": rate,
                          "seed": info["seed"], "status": info["status"],
                          "reason": info["reason"], "ise": m.get("ise", {}),
                          "iadu": m.get("iadu", {}), "run": str(d)})
            status = info["status"]
            outcome = ("stable" if status == "completed" else info["reason"]
                       if status == "diverged" else status)
            lines.append([label, f"{rate:g}", str(info["seed"]), outcome]
                         + cells(flown[-1]["ise"], flown[-1]["iadu"]))
        rows += flown
        if len(flown) > 1:
            lost = sum(f["status"] != "completed" for f in flown)
            means = ({k: mean(f["ise"].get(k, math.nan) for f in flown) for k in "xyz"},
                     {u: mean(f["iadu"].get(u, math.nan) for f in flown) for u in WRENCH})
            lines.append([label, f"{rate:g}", f"mean of {len(flown)}",
                          f"{lost} not completed" if lost else "all stable"] + cells(*means))
    write_json(folder / "sweep.json", {"controller": a.controller, "param_set": a.param_set,
                                       "params": params, "rows": rows})
    (folder / "sweep.md").write_text(f"# {title}\n\n" + markdown_table(header, lines) + "\n")
    table = Table(title=title)
    for col in header:
        table.add_column(col, justify="right")
    for line in lines:
        table.add_row(*line)
    Console(width=None if sys.stdout.isatty() else 200).print(table)  # not cut to 80 in logs
    console.print(f"sweep folder: {folder}", markup=False, highlight=False)
    return 0


def _seeds(text: str) -> list[int | None]:
    """--seeds: comma-separated run seeds, None for 'scenario' (each scenario's own)."""
    return [None if t == "scenario" else _seed(t) for t in text.split(",")]


def _seed(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise ConfigError("--seeds", f"expected integers or 'scenario', got {text!r}") from None


if __name__ == "__main__":
    sys.exit(main())
