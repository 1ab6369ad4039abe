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
from pathlib import Path

from . import flights, options
from .errors import BenchError, ConfigError


def build_parser() -> argparse.ArgumentParser:
    from .link import REGISTRY
    from .link.loopback import controllers as names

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
                   help="named parameter set of the controller (e.g. fcs1: px4, 25hz), or a "
                        "parameter-set file FILE.toml (as pil-campaign --search writes one)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="override one controller parameter (repeatable)")
    p.add_argument("--pace", choices=options.PACES, default="lockstep",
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
    options.add_set_option(p)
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
    args = build_parser().parse_args(argv)
    from rich.console import Console

    console = Console(stderr=True)
    try:
        _check_args(args)
        from .bench import RunOptions
        from .scenario import load_scenario, parse_overrides

        sc = load_scenario(args.scenario, parse_overrides(args.set))
        if args.nominal:
            sc = sc.nominal()
        opt = RunOptions(link=args.link, controller=args.controller, param_set=args.param_set,
                         params=options.params(args.param), pace=args.pace, rate=args.rate,
                         duration=args.duration, seed=args.seed, out=args.out,
                         external=args.external, device=args.device, baud=args.baud,
                         peer=args.peer, bind=args.bind, answer_timeout=args.answer_timeout,
                         retries=args.retries, deadline=args.deadline,
                         max_misses=args.max_misses, internals=not args.no_internals,
                         signing_key=args.signing_key, faults=_fault_args(args),
                         firmware=args.firmware, qemu_channel=args.qemu_channel)
        result = _run_with_progress(sc, opt, console, quiet=args.quiet)
    except BenchError as err:
        options.error(console, f"pil-run: {err}")
        return 2
    except KeyboardInterrupt:  # before the run folder exists (a run in flight handles its own)
        options.error(console, "pil-run: interrupted before the run started")
        return 130
    from .report import summary_table

    console.print(summary_table(result))
    style = "green" if result.ok else "bold red"
    console.print(f"{result.status}: {result.reason}", style=style, markup=False, highlight=False,
                  soft_wrap=True)
    console.print(f"run folder: {result.run_dir}", markup=False, highlight=False)
    return 0 if result.ok else 1


def _run_with_progress(sc, opt, console, quiet: bool):
    from .bench import run

    if quiet:
        return run(sc, opt)
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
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


def sweep_main(argv: list[str] | None = None) -> int:
    """pil-sweep: fly one controller at several control rates and seeds and tabulate what held."""
    from datetime import datetime
    from statistics import mean

    from rich.console import Console
    from rich.table import Table

    from .bench import RunOptions
    from .link.loopback import controllers as names
    from .metrics import WRENCH
    from .recorder import write_json
    from .report import markdown_table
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
    p.add_argument("--controller", required=True, choices=names())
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
    options.add_set_option(p)
    p.add_argument("--without", default="", metavar="SOURCE[,SOURCE...]",
                   help="switch these sources of error off (e.g. uncertainty, wind, "
                        "sensors.position)")
    options.add_jobs_option(p, "flights at once, each in a process of its own (default 1)")
    p.add_argument("--out", type=Path, default=Path("runs"))
    a = p.parse_args(argv)
    try:
        rates = options.rates(a.rates)
        params = options.params(a.param)
        seeds = options.seeds(a.seeds)
        off = [k for k in a.without.split(",") if k]
        scenarios = [load_scenario(s, parse_overrides(a.set)).without(*off) for s in a.scenarios]
        scenarios = [s.nominal() for s in scenarios] if a.nominal else scenarios
    except BenchError as err:
        options.error(console, f"pil-sweep: {err}")
        return 2
    folder = a.out / f"sweep-{datetime.now():%Y%m%d-%H%M%S}-{a.controller}"
    title = f"{a.controller} ({a.param_set or 'default set'}) sweep"
    header = (["scenario", "rate Hz", "seed", "outcome", "ISE x", "ISE y", "ISE z"]
              + [f"IADU {u}" for u in WRENCH])

    def cells(ise_: dict, iadu_: dict) -> list[str]:
        return ([f"{ise_.get(k, math.nan):.3g}" for k in "xyz"]
                + [f"{iadu_.get(u, math.nan):.3g}" for u in WRENCH])

    try:
        pool = flights.pool(a.jobs, a.scheduler)
    except BenchError as err:
        options.error(console, f"pil-sweep: {err}")
        return 2

    def start(sc, rate: float, seed: int | None):
        label = (f"{sc.name} at {rate:g} Hz: flying {a.controller} seed "
                 f"{sc.data['seed'] if seed is None else seed}")
        return flights.start(pool, label, sc, RunOptions(
            link=a.link, controller=a.controller, param_set=a.param_set, params=params,
            rate=rate, seed=seed, duration=a.duration, out=folder))

    try:
        started = [(sc, rate, [start(sc, rate, s) for s in seeds])
                   for sc in scenarios for rate in rates]
        done = [(sc, rate, [flights.result(f) for f in futures]) for sc, rate, futures in started]
    except BenchError as err:
        options.error(console, f"pil-sweep: {err}")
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


def report_main(argv: list[str] | None = None) -> int:
    """pil-report: the study's report re-rendered from stored run folders."""
    from .studies.tsmbaadc.cli import report_main as study

    return study(argv)


def compare_main(argv: list[str] | None = None) -> int:
    """pil-compare: the study's comparison flown and reported."""
    from .studies.tsmbaadc.cli import compare_main as study

    return study(argv)


if __name__ == "__main__":
    sys.exit(main())
