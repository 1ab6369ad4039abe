"""pil-run: fly one scenario with one flight control system over one link, and log it.

    pil-run scenario1 --link udp
    pil-run scenario2 --controller fcs4 --link serial
    pil-run scenario1 --link serial --external --device /dev/ttyACM0 --baud 921600
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import signal
import sys
from pathlib import Path

from . import options
from .errors import BenchError, ConfigError, StorageError
from .stop import EX_IOERR, signal_status


def build_parser() -> argparse.ArgumentParser:
    from .link import REGISTRY
    from .link.loopback import controllers as names

    p = argparse.ArgumentParser(prog="pil-run", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario",
                   help="scenario name (scenario1, scenario2, ...) or path to a TOML file")
    p.add_argument("--link", choices=list(REGISTRY), default="inproc",
                   help="transport to the controller: inproc (same process, model-in-the-loop), "
                        "direct (the same, handed the messages' values without their bytes: "
                        "the same rows, faster), udp (loopback), serial (pty pair, or "
                        "--device), tcp (PX4 SITL connects to 127.0.0.1:4560, or to --bind) or "
                        "qemu (the one --firmware qemu flies on, set by it); default inproc")
    p.add_argument("--autopilot", choices=options.AUTOPILOTS, default="pil",
                   help="who is on the other end: pil (our contract: pil-fw, the C firmware) or "
                        "px4 (stock PX4: HITL over serial, SITL over tcp; docs/pixhawk.md); "
                        "default pil")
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
    p.add_argument("--baud", type=int, default=None,
                   help="--link serial: baud rate (default 921600)")
    p.add_argument("--peer", default=None, help="HOST:PORT of an external UDP autopilot")
    p.add_argument("--bind", default=None,
                   help="--link udp or tcp: local address, HOST or HOST:PORT (default "
                        "127.0.0.1; tcp --external: port 4560, PX4 SITL instance 0's)")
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
    p.add_argument("--max-miss-rate", type=float, default=0.5,
                   help="realtime: the failsafe also trips when this fraction of the answers of "
                        "the last --miss-window seconds missed their deadline (default 0.5)")
    p.add_argument("--miss-window", type=float, default=1.0,
                   help="realtime: seconds over which --max-miss-rate is counted (default 1)")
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
    p.add_argument("--handshake", type=float, default=15.0, metavar="S",
                   help="seconds to wait for the autopilot's first HEARTBEAT (default 15)")
    p.add_argument("--json", action="store_true",
                   help="print the summary as JSON on stdout (in place of the table)")
    p.add_argument("--print-firmware-config", action="store_true",
                   help="fly nothing: print the pil-fw command the bench would start for this "
                        "flight (--link udp or serial) and the pil-run line that flies it as "
                        "--external")
    px4 = p.add_argument_group("--autopilot px4", "stock PX4 in HITL (--link serial) or SITL "
                               "(--link tcp); docs/pixhawk.md")
    px4.add_argument("--plant-rate", type=float, default=None, metavar="HZ",
                     help="plant step and HIL_SENSOR rate, a whole multiple of the scenario's "
                          "rate (default 250, PX4's simulator IMU rate)")
    px4.add_argument("--log-rows", choices=("decimated", "every-step"), default="decimated",
                     help="decimated: a row per scenario period (default); every-step: a row "
                          "per plant step")
    px4.add_argument("--px4-end", choices=("land", "disarm", "none"), default="land",
                     help="after the scenario: land (AUTO.LAND until PX4 disarms, default), "
                          "disarm (forced, in the air) or none")
    px4.add_argument("--thin", action="store_true",
                     help="over 80 %% of the baud: send HIL_STATE_QUATERNION and HIL_GPS less "
                          "often instead of refusing to fly")
    px4.add_argument("--api-bind", default="127.0.0.1:14540", metavar="HOST:PORT",
                     help="SITL: where PX4's API link sends (default 127.0.0.1:14540)")
    px4.add_argument("--api-peer", default="127.0.0.1:14580", metavar="HOST:PORT",
                     help="SITL: where PX4's API link listens (default 127.0.0.1:14580)")
    px4.add_argument("--px4-ready-timeout", type=float, default=60.0, metavar="S",
                     help="seconds for PX4's estimator to report a position (default 60)")
    px4.add_argument("--emulation-gps-check", type=float, default=None, metavar="S",
                     help="without --external: seconds the PX4 emulation's GPS must pass its "
                          "checks before its position counts (default 10, EKF2's)")
    shown = p.add_argument_group(
        "where the flight is watched (docs/outputs.md); nothing sent back reaches the flight")
    shown.add_argument("--gcs", action="append", default=[], metavar="URL",
                       help="a ground station's port, any pymavlink connection string (e.g. "
                            "udpout:127.0.0.1:14550 for QGroundControl, udpin:0.0.0.0:14551); "
                            "repeatable")
    shown.add_argument("--flightgear", default=None, metavar="HOST:PORT",
                       help="stream the vehicle to FlightGear's native-FDM input (fgfs "
                            "--fdm=null --native-fdm=socket,in,60,,PORT,udp)")
    shown.add_argument("--flightgear-version", type=int, choices=(24, 25), default=24,
                       help="FlightGear's net-FDM version: 24 (FlightGear 2020.3), 25 (2024.1); "
                            "default 24")
    p.add_argument("--firmware", choices=("python", "c", "qemu"), default="python",
                   help="the autopilot the bench starts: python (pil-fw), c (pil-fw in C, with "
                        "--link udp or serial) or qemu (the C on an emulated Cortex-M4F, "
                        "qemu-system-arm); default python")
    p.add_argument("--qemu-channel", choices=("semihosting", "usart"), default="semihosting",
                   help="--firmware qemu: the guest's link, semihosting (fast, default) or its "
                        "USART1 (as a Pixhawk's TELEM port; slow under QEMU)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress bar, no live view of a realtime run")
    return p


def _check_args(a) -> None:
    from .bench import OPTION_FIELDS, check_options
    from .recorder import check_folder
    from .schema import check_field

    check_options(a)  # every number within its range (bench.OPTION_FIELDS)
    check_field("--handshake", a.handshake, OPTION_FIELDS["handshake_timeout"])
    if a.external and a.link == "serial" and not a.device:
        raise ConfigError("--device", "--external --link serial needs the autopilot's serial "
                          "device, e.g. --device /dev/ttyACM0")
    if a.plant_rate is not None and not (math.isfinite(a.plant_rate) and a.plant_rate > 0):
        raise ConfigError("--plant-rate", f"must be a positive rate in Hz, got {a.plant_rate!r}")
    if a.emulation_gps_check is not None and not 0.0 <= a.emulation_gps_check <= 600.0:
        raise ConfigError("--emulation-gps-check", f"must be 0 to 600 s, got "
                          f"{a.emulation_gps_check!r}")
    if not (math.isfinite(a.px4_ready_timeout) and a.px4_ready_timeout > 0):
        raise ConfigError("--px4-ready-timeout", f"must be positive, got {a.px4_ready_timeout!r}")
    if a.external and a.link == "udp" and not a.peer:
        raise ConfigError("--peer", "--external --link udp needs the autopilot's HOST:PORT")
    if a.external and a.link == "inproc":
        raise ConfigError("--external", "needs --link udp or serial (inproc runs the loopback "
                          "firmware in this process)")
    _check_autopilot_args(a)  # a flag of another link refused before its value is read
    from .errors import LinkError
    from .link.udp import _address, bind_address

    for flag, value, parse in (("--peer", a.peer, _address), ("--bind", a.bind, bind_address),
                               ("--api-bind", a.api_bind, bind_address),
                               ("--api-peer", a.api_peer, _address)):
        if value is not None:
            try:
                parse(value)
            except LinkError as err:
                raise ConfigError(flag, str(err).split(" ", 1)[1]) from None
    check_folder(a.out)
    from .gcs import check_urls

    check_urls(a.gcs)
    if a.flightgear is not None:
        from .flightgear import check_address

        check_address(a.flightgear)
    if a.signing_key is not None and not a.signing_key.is_file():
        raise ConfigError("--signing-key", f"no such file {str(a.signing_key)!r}")
    from .link.faults import Faults

    for name, value in _fault_args(a).items():
        try:
            Faults.from_mapping({name: value})
        except ConfigError as err:
            raise ConfigError("--" + name.replace("_", "-"), err.reason) from None


def _check_autopilot_args(a) -> None:
    """Options of another link, or of an autopilot the bench does not start, are refused, never
    ignored: --device and --peer without --external (the bench would fly its own loopback
    autopilot instead), --baud off serial, --bind off udp and tcp."""
    for flag, value, links in (("--baud", a.baud, ("serial",)), ("--bind", a.bind, ("udp", "tcp"))):
        if value is not None and a.link not in links:
            raise ConfigError(flag, f"is for --link {' or '.join(links)}, not --link {a.link}")
    for flag, value, link in (("--device", a.device, "serial"), ("--peer", a.peer, "udp")):
        if value is None:
            continue
        if not a.external:
            raise ConfigError(flag, f"names an external autopilot ({value}); add --external to "
                              f"fly it (without --external the bench starts its own loopback "
                              f"autopilot and would ignore {flag})")
        if a.link != link:
            raise ConfigError(flag, f"is for --link {link}, not --link {a.link}")


def _fault_args(a) -> dict:
    """The fault flags given on the command line, by their [faults] names."""
    from .link.faults import FAULT_FIELDS

    return {n: getattr(a, n) for n in FAULT_FIELDS if getattr(a, n) is not None}


@functools.cache
def _stderr():
    """pil-run's console for progress and refusals, made when first needed: a --quiet run needs
    rich for its summary only, after the flight (docs/notebooks/2026-12-17-startup.md)."""
    from rich.console import Console

    return Console(stderr=True)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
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
                         external=args.external, device=args.device, peer=args.peer,
                         **{k: v for k, v in (("baud", args.baud), ("bind", args.bind))
                            if v is not None},  # else RunOptions' defaults
                         answer_timeout=args.answer_timeout,
                         retries=args.retries, deadline=args.deadline,
                         max_misses=args.max_misses, max_miss_rate=args.max_miss_rate,
                         miss_window=args.miss_window, internals=not args.no_internals,
                         signing_key=args.signing_key, faults=_fault_args(args),
                         handshake_timeout=args.handshake,
                         firmware=args.firmware, qemu_channel=args.qemu_channel,
                         autopilot=args.autopilot, plant_rate=args.plant_rate,
                         log_rows=args.log_rows, px4_end=args.px4_end, thin=args.thin,
                         api_bind=args.api_bind, api_peer=args.api_peer,
                         ready_timeout=args.px4_ready_timeout,
                         emulation_gps_check=args.emulation_gps_check,
                         notify=lambda text: _stderr().print(text, markup=False,
                                                             highlight=False),
                         outputs=_outputs(args))
        if args.print_firmware_config:
            from .external import firmware_config

            given = list(sys.argv[1:] if argv is None else argv)
            sys.stdout.write(firmware_config(sc, opt, [a for a in given
                                                       if a != "--print-firmware-config"]))
            return 0
        result = _run_with_progress(sc, opt, quiet=args.quiet)
    except StorageError as err:  # the run folder could not even be started
        options.error(_stderr(), f"pil-run: {err}")
        return EX_IOERR
    except BenchError as err:
        options.error(_stderr(), f"pil-run: {err}")
        return 2
    except KeyboardInterrupt as sig:  # before the run folder exists (a run handles its own)
        options.error(_stderr(), "pil-run: interrupted before the run started")
        return signal_status(getattr(sig, "signum", signal.SIGINT))
    try:
        _print_summary(result, args.json)
    except OSError:  # the terminal is gone (SIGHUP): run.json says it all
        pass
    return result.exit_status


def _print_summary(result, as_json: bool) -> None:
    """The run's summary on stdout (progress and refusals go to stderr): from its run.json, or,
    when a full disk kept less of run.json than the run knew, from what it was written from
    (said on stderr, and as ``unrecorded`` in --json)."""
    from rich.console import Console

    from .recorder import jsonable
    from .report import autopilot_line, summary, summary_table

    if result.unrecorded:
        options.error(Console(stderr=True), f"pil-run: {result.unrecorded}; the summary below "
                                            f"is what the bench knew")
        s = summary(jsonable(result.record), result.run_dir) | {"unrecorded": result.unrecorded}
    else:
        s = summary(json.loads((result.run_dir / "run.json").read_text()), result.run_dir)
    if as_json:
        sys.stdout.write(json.dumps(s, indent=2) + "\n")
        _output_failures(result)
        if not result.ok:
            _status(s, False)
        return
    out = Console(width=None if sys.stdout.isatty() else 200)  # not cut to 80 in logs
    table = summary_table(s)
    if table is not None:
        out.print(table)
    out.print(autopilot_line(s), markup=False, highlight=False, soft_wrap=True)
    _output_failures(result)
    _status(s, result.ok, out)
    out.print(f"run folder: {s['run_dir']}", markup=False, highlight=False, soft_wrap=True)


def _output_failures(result) -> None:
    """An output that stopped (a ground station gone, FlightGear's port refused): the flight
    flew on without it; said on stderr, one line each."""
    from rich.console import Console

    for name, why in result.outputs.get("failures", {}).items():
        Console(stderr=True).print(f"pil-run: output {name} stopped: {why}", style="yellow",
                                   markup=False, highlight=False, soft_wrap=True)


def _status(s: dict, ok: bool, out=None) -> None:
    """How the run ended: with the summary on stdout when it completed, else on stderr (an
    error, seen when stdout goes to a file), once."""
    from rich.console import Console

    text = f"{s['status']}: {s['reason']}"
    if ok:
        out.print(text, style="green", markup=False, highlight=False, soft_wrap=True)
    else:
        options.error(Console(stderr=True), text)


def _outputs(a) -> list:
    """The outputs the command line asks for: ground stations, FlightGear."""
    out = []
    if a.gcs:
        from .gcs import GcsOutput

        out.append(GcsOutput(a.gcs))
    if a.flightgear:
        from .flightgear import FlightGearOutput

        out.append(FlightGearOutput(a.flightgear, a.flightgear_version))
    return out


def _run_with_progress(sc, opt, quiet: bool):
    from .bench import run

    if quiet:
        return run(sc, opt)
    console = _stderr()
    # the live view shows the progress too; px4 HITL is paced by the wall clock whatever --pace
    if opt.pace == "realtime" or (opt.autopilot == "px4" and opt.link == "serial"):
        from .live import LiveView

        opt.outputs.append(LiveView(console))
        return run(sc, opt)
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    bar = Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                   TextColumn("{task.completed}/{task.total} steps"), TimeElapsedColumn(),
                   console=console, transient=False)
    task = bar.add_task(f"{sc.name} {opt.controller or sc.data['controller']} {opt.link}",
                        total=None)

    def progress(done: int, total: int) -> None:
        if not bar.live.is_started:  # from the first step: a run refused before it prints
            bar.start()  # its error alone
        bar.update(task, completed=done, total=total)

    opt.progress = progress
    try:
        return run(sc, opt)
    finally:
        if bar.live.is_started:
            bar.stop()


def sweep_main(argv: list[str] | None = None) -> int:
    """pil-sweep: fly one controller at several control rates and seeds and tabulate what held."""
    from datetime import datetime
    from statistics import mean

    from rich.console import Console

    from . import flights
    from .link.loopback import controllers as names

    console = Console(stderr=True)
    p = argparse.ArgumentParser(
        prog="pil-sweep",
        description="Fly one controller and parameter set at several control rates and seeds on "
                    "one or more scenarios and tabulate diverged/stable, ISE and IADU, with the "
                    "mean over the seeds. E.g. pil-sweep scenario1 scenario2 --controller fcs4 "
                    "--param-set paper; pil-sweep scenario2 --controller fcs2 --rates 25 "
                    "--seeds scenario,11,12,13,14,15 --without uncertainty")
    p.add_argument("scenarios", nargs="+")
    p.add_argument("--controller", required=True, choices=names(),
                   help="flight control system of Table 2 to fly")
    p.add_argument("--param-set", default=None,
                   help="named parameter set of the controller (e.g. fcs4: paper), or a "
                        "parameter-set file FILE.toml (default: the scenario's, else the "
                        "controller's default)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="override one controller parameter (repeatable)")
    p.add_argument("--rates", default="25,33,40,50,100",
                   help="comma-separated control rates, Hz (default 25,33,40,50,100)")
    p.add_argument("--link", choices=options.FLEET_LINKS, default="inproc",
                   help="transport to the loopback autopilot the bench starts for each flight: "
                        "inproc, direct, udp or serial, as pil-run's (default inproc)")
    p.add_argument("--seeds", default="scenario",
                   help="comma-separated run seeds; 'scenario' is each scenario's own "
                        "(default: scenario)")
    p.add_argument("--duration", type=float, default=None,
                   help="seconds each flight flies (default: the scenario's)")
    p.add_argument("--nominal", action="store_true",
                   help="switch off every disturbance, uncertainty and sensor error")
    options.add_set_option(p)
    p.add_argument("--without", default="", metavar="SOURCE[,SOURCE...]",
                   help="switch these sources of error off (e.g. uncertainty, wind, "
                        "sensors.position)")
    options.add_jobs_option(p, "flights at once, each in a process of its own (default 1)")
    p.add_argument("--out", type=Path, default=Path("runs"),
                   help="folder for the sweep's folder sweep-<time>-<controller>/ (default "
                        "./runs)")
    a = p.parse_args(argv)
    from rich.table import Table  # after the parser: --help loads no numerics

    from .bench import RunOptions, resolve
    from .metrics import WRENCH
    from .recorder import check_folder, write_json
    from .report import markdown_table
    from .scenario import load_scenario, parse_overrides

    try:
        check_folder(a.out)
        rates = options.rates(a.rates)
        params = options.params(a.param)
        seeds = options.seeds(a.seeds)
        off = [k for k in a.without.split(",") if k]
        scenarios = [load_scenario(s, parse_overrides(a.set)).without(*off) for s in a.scenarios]
        scenarios = [s.nominal() for s in scenarios] if a.nominal else scenarios
        # each flight as its run would resolve it (a set the controller lacks, a duration of no
        # step), before the cluster starts: a refusal flies nothing
        for sc in scenarios:
            for rate in rates:
                resolve(sc, RunOptions(link=a.link, controller=a.controller,
                                       param_set=a.param_set, params=params, rate=rate,
                                       duration=a.duration))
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
    except BenchError as err:  # a flight refused as it started: those in the air stop, kept
        pool.shutdown(wait=True, cancel_futures=True, why=flights.REFUSED)
        kept = f"; the flights flown before it are in {folder}" if folder.is_dir() else ""
        options.error(console, f"pil-sweep: {err}{kept}")
        return 2
    except KeyboardInterrupt:  # the flights in the air end as interrupted, their data kept
        pool.hush()  # a second SIGINT of the same Ctrl-C must not cut the stopping short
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
    out = Console(width=None if sys.stdout.isatty() else 200)  # not cut to 80 in logs
    out.print(table)
    out.print(f"sweep folder: {folder}", markup=False, highlight=False, soft_wrap=True)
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
