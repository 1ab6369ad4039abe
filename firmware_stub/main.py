"""pil-fw: the loopback autopilot. Listens on a transport, flies the chosen flight control system.

    pil-fw --link udp --port 14560 --controller fcs1 --airframe firmware.toml --rate 25
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
import tomllib

from mavhil.contract import HEARTBEAT_PERIOD_S

from .airframe import Airframe
from .endpoint import Endpoint
from .fcs import names
from .paramfile import is_file_name
from .paramfile import read as read_param_set

QUIET_S = 0.01  # a frame still half-read after this long without a byte is dropped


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
    p.add_argument("--link", choices=("udp", "serial"), default="udp", help="transport")
    p.add_argument("--bind", default="127.0.0.1", help="UDP address to bind (default loopback)")
    p.add_argument("--port", type=int, default=14560, help="UDP port to bind (0: any free port)")
    p.add_argument("--device", help="serial device, e.g. /dev/ttyACM0 or a pty")
    p.add_argument("--baud", type=int, default=921600, help="serial baud rate")
    p.add_argument("--controller", default=None, choices=names(),
                   help="flight control system (default: a parameter-set file's, else fcs1)")
    p.add_argument("--param-set", default=None,
                   help="named parameter set of the controller, or a parameter-set file "
                        "(FILE.toml: its controller, base set and values)")
    p.add_argument("--param", action="append", type=_param, default=[], metavar="NAME=VALUE",
                   help="override one controller parameter (repeatable)")
    p.add_argument("--airframe", required=True, help="TOML file with an [airframe] table")
    p.add_argument("--rate", type=float, default=25.0, help="control rate, Hz")
    p.add_argument("--idle-timeout", type=float, default=10.0,
                   help="exit when the simulator has been silent this long, s (0: never)")
    p.add_argument("--no-internals", action="store_true",
                   help="do not send the controller's internal signals (DEBUG_FLOAT_ARRAY)")
    p.add_argument("--signing-key", default=None, metavar="FILE",
                   help="MAVLink 2 signing: sign everything, accept only messages signed with "
                        "this key (64 hex digits in FILE)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        with open(args.airframe, "rb") as fh:
            airframe = Airframe.from_mapping(tomllib.load(fh).get("airframe", {}))
        if not (1.0 <= args.rate <= 2000.0):
            raise ValueError(f"--rate must be between 1 and 2000 Hz, got {args.rate}")
        key = None
        if args.signing_key:
            from mavhil.signing import load_key

            key = load_key(args.signing_key)
        controller, param_set, params = args.controller or "fcs1", args.param_set, {}
        if is_file_name(param_set):
            got = read_param_set(param_set)
            if args.controller and args.controller != got["controller"]:
                raise ValueError(f"{param_set} is a set of {got['controller']}, not of "
                                 f"{args.controller}")
            controller, param_set, params = got["controller"], got["base"], got["params"]
        endpoint = Endpoint(airframe, controller, 1.0 / args.rate, param_set,
                            params | dict(args.param), internals=not args.no_internals,
                            signing_key=key)
        if args.link == "udp":
            from mavhil.ports import UdpPort

            port = UdpPort(args.bind, args.port)
        else:
            if not args.device:
                raise ValueError("--link serial needs --device")
            from mavhil.ports import SerialPort

            port = SerialPort(args.device, args.baud)
    except (OSError, ValueError, tomllib.TOMLDecodeError) as err:
        text = err.strerror if isinstance(err, OSError) and err.strerror else err
        print(f"pil-fw: {text}", file=sys.stderr)
        return 2
    except Exception as err:  # a bug: one line, never a traceback
        print(f"pil-fw: internal error at start: {type(err).__name__}: {err}", file=sys.stderr)
        return 5
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    print(f"pil-fw: listening on {port.describe()}", flush=True)
    last_rx = last_hb = time.monotonic()
    try:
        while not stop:
            partial = endpoint.mav.buf_len() > 0
            data = port.recv(QUIET_S if partial else 0.2)
            now = time.monotonic()
            if partial and not data:
                endpoint.line_quiet()
            if data:
                last_rx = now
                reply = endpoint.receive(data)
                if endpoint.peer is not None:
                    port.lock()  # from now on only the simulator that shook hands is heard
                if reply:
                    port.send(reply)
            if now - last_hb >= HEARTBEAT_PERIOD_S:
                last_hb = now
                if endpoint.peer is not None:
                    port.send(endpoint.heartbeat())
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
        _summary(endpoint, port)
        try:
            port.close()
        except Exception:
            pass
    return 0


def _summary(endpoint: Endpoint, port) -> None:
    """What the autopilot saw, for firmware.log: steps, re-sent steps, refusals by reason."""
    rejected = dict(endpoint.rejected)
    if port.foreign:
        rejected["foreign_address"] = port.foreign
    text = ", ".join(f"{k} {v}" for k, v in sorted(rejected.items())) or "none"
    print(f"pil-fw: {endpoint.steps} steps answered, {endpoint.replayed} answered again, "
          f"{endpoint.stale} stale dropped; rejected: {text}", file=sys.stderr, flush=True)


if __name__ == "__main__":
    sys.exit(main())
