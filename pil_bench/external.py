"""Flying an autopilot the bench does not start: ``pil-run --print-firmware-config`` writes the
pil-fw command the bench would have started for a flight (pil-fw in C's executable with
``--firmware c``), and the pil-run line that flies it as
an external autopilot, so that starting it by hand is one copy-paste."""

from __future__ import annotations

import dataclasses
import shlex
from pathlib import Path

from mavhil.airframes import vehicle_file

from .errors import ConfigError

PIL_FW_PORT = 14560  # pil-fw's default UDP port
# two pseudo-terminals joined, for a serial flight on one machine (socat is not a dependency)
PTY_PAIR = "socat -d -d pty,raw,echo=0,link=/tmp/pil-fw pty,raw,echo=0,link=/tmp/pil-run"


def airframe_argument(sc) -> str:
    """What pil-fw's --airframe is given for the scenario's vehicle: its name if it is a vehicle
    shipped with the bench, else the vehicle file's path (pil-fw, in Python or in C, reads
    either)."""
    name = sc.data["vehicle"]
    shipped = vehicle_file(name)
    if shipped is not None and shipped.resolve() == Path(sc.vehicle_path).resolve():
        return name
    return str(Path(sc.vehicle_path).resolve())


def firmware_config(sc, opt, argv: list[str]) -> str:
    """The pil-fw line the bench would start for ``sc`` flown with ``opt`` (pil-run's
    ``argv`` without --print-firmware-config), and the pil-run line that flies it as external,
    as a shell script with comments."""
    from .bench import firmware_spec

    if opt.firmware == "qemu":
        raise ConfigError("--print-firmware-config", "--firmware qemu flies the image inside "
                          "QEMU, which the bench starts and stops itself: there is no pil-fw "
                          "to start by hand (for the C autopilot by hand: --firmware c --link "
                          "udp)")
    if opt.link not in ("udp", "serial"):
        raise ConfigError("--print-firmware-config", f"the bench starts pil-fw for --link udp "
                          f"or serial; --link {opt.link} starts none (give --link udp)")
    lines = []
    program = ("pil-fw",)
    if opt.firmware == "c":  # pil-fw in C: the same flags, its executable from the build cache
        from .link.cfirmware import host_program

        program = host_program()
    spec = dataclasses.replace(firmware_spec(sc, opt, airframe_argument(sc)), program=program)
    run = ["pil-run", *argv] + ([] if opt.external else ["--external"])
    if opt.link == "udp":
        host, port = (opt.peer.rsplit(":", 1) if opt.peer else ("127.0.0.1", str(PIL_FW_PORT)))
        fw = spec.argv("--link", "udp", "--bind", host or "127.0.0.1", "--port", port)
        run += [] if opt.peer else ["--peer", f"127.0.0.1:{port}"]
    else:
        fw = spec.argv("--link", "serial", "--device", "/tmp/pil-fw", "--baud", str(opt.baud))
        run += [] if opt.device else ["--device", "/tmp/pil-run"]
        lines += ["# a serial line between the two; on one machine, a pair of pseudo-terminals "
                  "(/tmp/pil-fw for pil-fw, /tmp/pil-run for pil-run) in a terminal of its own:",
                  PTY_PAIR]
    return "\n".join(lines + [
        "# the autopilot the bench would start for this flight; start it first, in a terminal "
        "of its own:",
        shlex.join(fw),
        "# then fly it as an external autopilot:",
        shlex.join(run)]) + "\n"
