"""pil-fw: the loopback autopilot. Listens on a transport, flies the chosen flight control system.

    pil-fw --link udp --port 14560 --controller fcs1 --rate 25
    pil-fw --link serial --device /dev/ttyUSB0 --controller fcs4 --airframe my-quad.toml
    pil-fw --behave px4-hitl --link serial --device /dev/pts/5 --airframe f.toml --rate 250
    pil-fw --behave px4-sitl --link tcp --connect 127.0.0.1:4560 --airframe f.toml --rate 250

`pil-run SCENARIO --link udp --print-firmware-config` prints the pil-fw line the bench would
start for that flight, and the pil-run line that flies it as an external autopilot.
`pil-fw --airframe FILE --check-config` reads the options and files as at start, prints the
airframe it would fly (an [airframe] table) and exits 0, or refuses them as at start (exit 2).
--behave px4-hitl / px4-sitl: the PX4 emulation (firmware_stub/px4.py) in place of our contract.

Exit status: 0 stopped by Ctrl-C, SIGTERM or SIGHUP; 2 refused at start (an option, a file, a
port); 3 the simulator fell silent for --idle-timeout s after the handshake (how a session ends
when nothing stops pil-fw: the flight itself is the simulator's to judge); 4 the link failed;
5 an internal error. pil-fw in C (pil-run --firmware c) exits with the same 0, 2, 3 and 4
(firmware/endpoint/fw_app.h).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time

from mavhil import airframes
from mavhil.contract import HEARTBEAT_PERIOD_S, LOCKED_NOTICE_S
from mavhil.px4 import API_PX4_PORT, GPS_MIN_HEALTH_S, SIM_TCP_PORT

from .airframe import Airframe
from .endpoint import Endpoint
from .fcs import names
from .paramfile import is_file_name
from .paramfile import read as read_param_set

QUIET_S = 0.01  # a frame still half-read after this long without a byte is dropped
BEHAVIOURS = ("pil", "px4-hitl", "px4-sitl")


def _param(text: str) -> tuple[str, float]:
    key, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        return key.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{key}: value {value!r} is not a number") from None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="pil-fw", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--link", choices=("udp", "serial", "tcp"), default="udp",
                   help="transport (tcp: only with --behave px4-sitl, as PX4's simulator link)")
    p.add_argument("--behave", choices=BEHAVIOURS, default="pil",
                   help="pil: our contract (default); px4-hitl: stock PX4 in HITL on a serial "
                        "link; px4-sitl: stock PX4 SITL, TCP client of the simulator plus the "
                        "UDP API link (the PX4 emulation, firmware_stub/px4.py)")
    p.add_argument("--connect", default=f"127.0.0.1:{SIM_TCP_PORT}", metavar="HOST:PORT",
                   help="px4-sitl: the simulator to connect to (default 127.0.0.1:4560)")
    p.add_argument("--api-bind", default=f"127.0.0.1:{API_PX4_PORT}", metavar="HOST:PORT",
                   help="px4-sitl: where the API link listens (default 127.0.0.1:14580; port 0 "
                        "for any free port)")
    p.add_argument("--gps-check-s", type=float, default=GPS_MIN_HEALTH_S,
                   help="px4-*: seconds a GPS fix must pass PX4's checks before the position "
                        "counts as valid (default 10, EKF2's)")
    p.add_argument("--bind", default="127.0.0.1", help="UDP address to bind (default loopback)")
    p.add_argument("--port", type=int, default=14560, help="UDP port to bind (0: any free port)")
    p.add_argument("--peer", default=None, metavar="HOST:PORT",
                   help="UDP: hear only the simulator at this address, from the start (without "
                        "it, the first to say HEARTBEAT is the one heard)")
    p.add_argument("--device", help="serial device, e.g. /dev/ttyACM0 or a pty")
    p.add_argument("--baud", type=int, default=921600, help="serial baud rate")
    p.add_argument("--controller", default=None, choices=names(),
                   help="flight control system (default: a parameter-set file's, else fcs1)")
    p.add_argument("--param-set", default=None,
                   help="named parameter set of the controller, or a parameter-set file "
                        "(FILE.toml: its controller, base set and values)")
    p.add_argument("--param", action="append", type=_param, default=[], metavar="NAME=VALUE",
                   help="override one controller parameter (repeatable)")
    p.add_argument("--airframe", default=airframes.DEFAULT, metavar="NAME|FILE",
                   help=f"the airframe flown: a vehicle shipped with the bench "
                        f"({', '.join(airframes.names())}), a vehicle file, or a TOML file with "
                        f"an [airframe] table (a run folder's firmware.toml); default "
                        f"{airframes.DEFAULT}")
    p.add_argument("--rate", type=float, default=25.0, help="control rate, Hz")
    p.add_argument("--idle-timeout", type=float, default=10.0,
                   help="exit (status 3) when the simulator has been silent this long after the "
                        "handshake, s (default 10; 0: never)")
    p.add_argument("--no-internals", action="store_true",
                   help="do not send the controller's internal signals (DEBUG_FLOAT_ARRAY)")
    p.add_argument("--gcs", action="append", default=[], metavar="URL",
                   help="a ground station's port (pymavlink connection string, e.g. "
                        "udpout:127.0.0.1:14550): HEARTBEAT and the parameter protocol, "
                        "PARAM_SET until a simulator shakes hands (repeatable)")
    p.add_argument("--signing-key", default=None, metavar="FILE",
                   help="MAVLink 2 signing: sign everything, accept only messages signed with "
                        "this key (64 hex digits in FILE)")
    p.add_argument("--check-config", action="store_true",
                   help="read the options and the files (airframe, parameter set, signing key) "
                        "as at start, print the airframe flown as an [airframe] table and exit "
                        "0, without opening a port (a refusal: as at start, exit 2)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.behave != "pil":
        return _px4_main(args)
    try:
        airframe = Airframe.from_mapping(airframes.load(args.airframe))
        for flag, value, lo, hi in (("--rate", args.rate, 1.0, 2000.0),
                                    ("--port", args.port, 0, 65535),
                                    ("--baud", args.baud, 1, 20_000_000),
                                    ("--idle-timeout", args.idle_timeout, 0.0, 86400.0)):
            if not lo <= value <= hi:  # NaN too
                raise ValueError(f"{flag} must be from {lo:g} to {hi:g}, got {value!r}")
        key = stamps = None
        if args.signing_key:
            from mavhil.contract import FW_SYSID
            from mavhil.signing import SigningStamps, load_key

            key = load_key(args.signing_key)
            stamps = SigningStamps(args.signing_key, key, FW_SYSID)
        controller, param_set, params = args.controller or "fcs1", args.param_set, {}
        if is_file_name(param_set):
            got = read_param_set(param_set)
            if args.controller and args.controller != got["controller"]:
                raise ValueError(f"{param_set} is a set of {got['controller']}, not of "
                                 f"{args.controller}")
            controller, param_set, params = got["controller"], got["base"], got["params"]
        endpoint = Endpoint(airframe, controller, 1.0 / args.rate, param_set,
                            params | dict(args.param), internals=not args.no_internals,
                            signing_key=key, signing_stamps=stamps)
        if args.check_config:
            print(airframes.airframe_text(airframe.as_dict()), end="", flush=True)
            return 0
        if args.link == "tcp":
            raise ValueError("--link tcp is PX4 SITL's simulator link: give --behave px4-sitl")
        if args.link == "udp":
            from mavhil.ports import UdpPort, resolve

            peer = None
            if args.peer is not None:
                try:
                    peer = resolve(args.peer)
                except ValueError as err:
                    raise ValueError(f"--peer {err}") from None
            port = UdpPort(args.bind, args.port, peer)
        else:
            if not args.device:
                raise ValueError("--link serial needs --device")
            from mavhil.ports import SerialPort

            port = SerialPort(args.device, args.baud)
        gcs = _gcs_ports(args.gcs, endpoint)
    except (OSError, ValueError) as err:
        text = err.strerror if isinstance(err, OSError) and err.strerror else err
        print(f"pil-fw: {text}", file=sys.stderr)
        return 2
    except RecursionError:
        print(f"pil-fw: {args.airframe} is nested too deeply to be read", file=sys.stderr)
        return 2
    except Exception as err:  # a bug: one line, never a traceback
        print(f"pil-fw: internal error at start: {type(err).__name__}: {err}", file=sys.stderr)
        return 5
    stop = []
    for signum in (signal.SIGTERM, signal.SIGHUP):  # as Ctrl-C: stop, and say what was refused
        signal.signal(signum, lambda *_: stop.append(True))
    print(f"pil-fw: listening on {port.describe()}", flush=True)
    last_rx = last_hb = time.monotonic()
    told = -LOCKED_NOTICE_S
    try:
        while not stop:
            partial = endpoint.mav.buf_len() > 0
            data = port.recv(QUIET_S if partial else 0.2)
            now = time.monotonic()
            if port.refused_sender is not None:  # one it does not hear: say it is locked
                if now - told >= LOCKED_NOTICE_S:
                    port.send_to(port.refused_sender, endpoint.locked_notice())
                    told = now
                port.refused_sender = None
            if partial and not data:
                endpoint.line_quiet()
            if data:
                last_rx = now
                reply = endpoint.receive(data, _source(port))
                if endpoint.peer is not None:
                    port.lock()  # from now on only the simulator that shook hands is heard
                if reply:
                    port.send(reply)
            for channel, gcs_port in gcs:
                asked = gcs_port.recv()
                if asked:
                    gcs_port.send(channel.receive(asked))
            if now - last_hb >= HEARTBEAT_PERIOD_S:
                last_hb = now
                if endpoint.peer is not None:
                    port.send(endpoint.heartbeat())
                if stamps is not None and stamps.due():
                    endpoint.save_stamps()
                for channel, gcs_port in gcs:
                    gcs_port.send(channel.heartbeat())
            if args.idle_timeout > 0 and endpoint.peer is not None \
                    and now - last_rx > args.idle_timeout:
                print(f"pil-fw: simulator silent for {args.idle_timeout:g} s, exiting",
                      file=sys.stderr)
                return 3
    except KeyboardInterrupt:
        pass
    except OSError as err:
        print(f"pil-fw: link failed: {err}", file=sys.stderr)
        return 4
    except Exception as err:  # a bug: one line, never a traceback
        print(f"pil-fw: internal error: {type(err).__name__}: {err}", file=sys.stderr)
        return 5
    finally:
        endpoint.save_stamps()
        _summary(endpoint, port)
        for closing in [port] + [p for _, p in gcs]:
            try:
                closing.close()
            except Exception:
                pass
    return 0


def _source(port) -> str:
    """Where the bytes just read came from: the address of their datagram, or the device."""
    sender = getattr(port, "peer", None) or getattr(port, "sender", None)
    return f"{sender[0]}:{sender[1]}" if sender else port.describe()


SOURCES = "pil-fw: refused sources "  # then JSON: the list of mavhil.sources.RefusedSources


def _gcs_ports(urls: list[str], endpoint: Endpoint) -> list:
    """(GcsChannel, MavlinkPort) for each --gcs; ValueError or OSError naming a bad one."""
    if not urls:
        return []
    from mavhil.contract import FW_COMPID, FW_SYSID
    from mavhil.ports import MavlinkPort

    from .gcs import GcsChannel

    return [(GcsChannel(endpoint), MavlinkPort(url, FW_SYSID, FW_COMPID)) for url in urls]


def _summary(endpoint: Endpoint, port) -> None:
    """What the autopilot saw, for firmware.log: steps, re-sent steps, refusals by reason, and
    the refused sources (address, ids, reason, count, first time) as one JSON line."""
    rejected = dict(endpoint.rejected)
    if port.foreign:
        rejected["foreign_address"] = port.foreign
    text = ", ".join(f"{k} {v}" for k, v in sorted(rejected.items())) or "none"
    sources = sorted(port.refused.as_list() + endpoint.refused.as_list(),
                     key=lambda r: -r["count"])
    if endpoint.stamps is not None and endpoint.stamps.error:
        print(f"pil-fw: {endpoint.stamps.error}", file=sys.stderr)
    print(f"{SOURCES}{json.dumps(sources)}", file=sys.stderr)
    print(f"pil-fw: {endpoint.steps} steps answered, {endpoint.replayed} answered again, "
          f"{endpoint.stale} stale dropped; rejected: {text}", file=sys.stderr, flush=True)


def _host_port(text: str, flag: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) < 65536:
        raise ValueError(f"{flag} must be HOST:PORT, got {text!r}")
    return host, int(port)


def _px4_main(args) -> int:
    """The PX4 emulation: its ports opened as PX4 opens them, then served until stopped."""
    from .px4 import Px4Emulator

    try:
        mode = args.behave.removeprefix("px4-")
        if args.signing_key:
            raise ValueError(f"--signing-key is not supported with --behave {args.behave}")
        if args.gcs:  # the emulation's GCS is on its API link (SITL) or its one link (HITL)
            raise ValueError("--gcs is for --behave pil; the PX4 emulation talks to a ground "
                             "station on PX4's own links, as PX4 does")
        if not (1.0 <= args.rate <= 2000.0):
            raise ValueError(f"--rate must be between 1 and 2000 Hz, got {args.rate}")
        if not (0.0 <= args.gps_check_s <= 600.0):
            raise ValueError(f"--gps-check-s must be between 0 and 600, got {args.gps_check_s}")
        airframe = Airframe.from_mapping(airframes.load(args.airframe))
        emulator = Px4Emulator(airframe, mode, args.rate, args.controller or "fcs1",
                               args.param_set or "px4", args.gps_check_s)
        if args.check_config:
            print(airframes.airframe_text(airframe.as_dict()), end="", flush=True)
            return 0
        if mode == "hitl":
            if args.link != "serial" or not args.device:
                raise ValueError("--behave px4-hitl flies over a serial link: give --link serial "
                                 "--device DEVICE")
            from mavhil.ports import SerialPort

            ports = {"api": SerialPort(args.device, args.baud)}
            print(f"pil-fw: px4-hitl on {ports['api'].describe()}", flush=True)
        else:
            if args.link != "tcp":
                raise ValueError("--behave px4-sitl is the client of a TCP simulator link: give "
                                 "--link tcp --connect HOST:PORT")
            from mavhil.ports import TcpClientPort, UdpPort

            sim = _host_port(args.connect, "--connect")
            api = UdpPort(*_host_port(args.api_bind, "--api-bind"))
            print(f"pil-fw: px4-sitl api on {api.describe()}, simulator tcp {sim[0]}:{sim[1]}",
                  flush=True)
            ports = {"sim": TcpClientPort(*sim, timeout=max(args.idle_timeout, 1.0)),
                     "api": api}
            emulator.connect(time.monotonic())
    except (OSError, ValueError) as err:
        text = err.strerror if isinstance(err, OSError) and err.strerror else err
        print(f"pil-fw: {text}", file=sys.stderr)
        return 2
    stop = []
    for signum in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, lambda *_: stop.append(True))
    code = 0
    try:
        code = _serve_px4(emulator, ports, args.idle_timeout, stop)
    except KeyboardInterrupt:
        pass
    except OSError as err:
        print(f"pil-fw: link failed: {err.strerror or err}", file=sys.stderr)
        code = 4
    except Exception as err:  # a bug: one line, never a traceback
        print(f"pil-fw: internal error: {type(err).__name__}: {err}", file=sys.stderr)
        code = 5
    finally:
        c = emulator.counts
        print(f"pil-fw: {args.behave}: {c['hil_sensor']} HIL_SENSOR, {c['actuator_controls']} "
              f"HIL_ACTUATOR_CONTROLS, {c['commands']} commands, {c['ignored_groups']} partial "
              f"sensor groups ignored, {c['hil_state_quaternion']} HIL_STATE_QUATERNION (not "
              f"flown on), {c['rejected']} frames refused", file=sys.stderr, flush=True)
        for port in ports.values():
            try:
                port.close()
            except Exception:
                pass
    return code


def _serve_px4(emulator, ports: dict, idle_timeout: float, stop: list) -> int:
    """Read each port, feed the emulation, send what it has; in HITL wake for its streams."""
    hitl = emulator.mode == "hitl"
    first = ports["sim"] if "sim" in ports else ports["api"]
    last_rx = time.monotonic()
    heard = False
    while not stop:
        now = time.monotonic()
        emulator.tick(now)
        _flush(emulator, ports)
        wait = min(max(emulator.next_due() - emulator.clock, 0.0), 0.005) if hitl else 0.2
        for channel, port in ports.items():
            data = port.recv(wait if port is first else 0.0)
            if data:
                heard, last_rx = True, time.monotonic()
                emulator.receive(channel, data, last_rx)
                port.lock()
                _flush(emulator, ports)
        if idle_timeout > 0 and heard and time.monotonic() - last_rx > idle_timeout:
            print(f"pil-fw: simulator silent for {idle_timeout:g} s, exiting", file=sys.stderr)
            return 3
    return 0


def _flush(emulator, ports: dict) -> None:
    for channel, port in ports.items():
        data = emulator.take(channel)
        if data:
            port.send(data)


if __name__ == "__main__":
    sys.exit(main())
