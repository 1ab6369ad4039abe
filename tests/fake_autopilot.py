"""A stand-in for an external autopilot in tests: the real firmware endpoint in a thread, on a UDP
socket or on the master side of a pseudo-terminal, with hooks to misbehave (fall silent, send
garbage, another protocol version, forged frames, or pull the cable); and a relay that plays back
a recorded autopilot's frames with no autopilot behind it (``Relay``). benchmarks/attacks.py
uses them too."""

from __future__ import annotations

import functools
import os
import select
import socket
import threading
import tty

from pymavlink.dialects.v20 import common as mavlink

from firmware_stub.airframe import Airframe
from firmware_stub.endpoint import Endpoint
from mavhil.airframes import airframe_text
from mavhil.contract import FW_SYSID
from pil_bench.bench import firmware_airframe
from pil_bench.scenario import load_scenario


@functools.lru_cache(maxsize=1)
def _airframe() -> dict:
    return firmware_airframe(load_scenario("scenario2").vehicle)


def airframe_file(folder) -> str:
    """pil-fw's --airframe file for scenario 2's vehicle, written in ``folder``."""
    path = folder / "airframe.toml"
    path.write_text(airframe_text(_airframe()))
    return str(path)


def endpoint(key: bytes | None = None, controller: str = "fcs1", param_set: str | None = None,
             overrides: dict | None = None) -> Endpoint:
    """The loopback autopilot of scenario 2 (25 Hz)."""
    return Endpoint(Airframe.from_mapping(_airframe()), controller, 1.0 / 25.0, param_set,
                    overrides, signing_key=key)


class FakeAutopilot:
    """``hook(ep, data) -> bytes | None``: called with what arrived; returns the bytes to send
    instead of the endpoint's answer (None: the endpoint's answer). ``silent_after``: stop
    answering after this many steps. ``cut_after``: close the line after this many steps.
    ``controller``, ``param_set``, ``overrides``: what it flies, as pil-fw's options."""

    def __init__(self, kind: str = "udp", key: bytes | None = None, hook=None,
                 silent_after: int | None = None, cut_after: int | None = None,
                 controller: str = "fcs1", param_set: str | None = None,
                 overrides: dict | None = None) -> None:
        self.ep = endpoint(key, controller, param_set, overrides)
        self.hook = hook
        self.silent_after = silent_after
        self.cut_after = cut_after
        self.host_addr = None
        self.stop = threading.Event()
        self.kind = kind
        if kind == "udp":
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.sock.bind(("127.0.0.1", 0))
            self.address = f"127.0.0.1:{self.sock.getsockname()[1]}"
            self.fd = self.sock.fileno()
        else:
            self.fd, slave = os.openpty()
            tty.setraw(slave)
            self.address = os.ttyname(slave)
            self.slave = slave
        self.thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> FakeAutopilot:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join(timeout=5)
        if self.kind == "udp":
            self.sock.close()
        elif self.kind == "pty":
            for fd in (self.fd, self.slave):
                os.close(fd)

    def send(self, data: bytes) -> None:
        if not data:
            return
        if self.kind == "udp":
            if self.host_addr is not None:
                self.sock.sendto(data, self.host_addr)
        else:
            os.write(self.fd, data)

    def _run(self) -> None:
        while not self.stop.is_set():
            r, _, _ = select.select([self.fd], [], [], 0.05)
            if not r:
                continue
            try:
                if self.kind == "udp":
                    data, self.host_addr = self.sock.recvfrom(65535)
                else:
                    data = os.read(self.fd, 65536)
            except OSError:
                continue
            if self.cut_after is not None and self.ep.steps >= self.cut_after:
                if self.kind == "pty":
                    self.kind = "cut"
                    os.close(self.fd)  # the cable is pulled: the host's tty goes dead
                    os.close(self.slave)
                return
            reply = self.ep.receive(data)
            if self.silent_after is not None and self.ep.steps > self.silent_after:
                continue
            if self.hook is not None:
                alt = self.hook(self.ep, reply)
                if alt is not None:
                    reply = alt
            self.send(reply)


def mavlink1_heartbeat() -> bytes:
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 0, 3).pack(
        mav, force_mavlink1=True)


def autopilot_frames(run_dir):
    """The autopilot's frames as a run's tlog holds them, byte for byte, in order: what a
    relay on the wire would have captured (read without the key, so nothing is checked)."""
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(run_dir / "mavlink.tlog"), dialect="common")
    out = []
    while (msg := log.recv_match()) is not None:
        if msg.get_srcSystem() == FW_SYSID and msg.get_type() != "BAD_DATA":
            out.append((msg.get_type(), bytes(msg.get_msgbuf())))
    return out


class Relay:
    """Plays back recorded autopilot frames to whoever talks to it, as well as a replay can:
    its HEARTBEATs to a HEARTBEAT, its identity and PARAM_VALUEs to PARAM_REQUEST_LIST, and to
    the n-th step of the new run the n-th recorded answer (its DEBUG_FLOAT_ARRAYs and
    HIL_ACTUATOR_CONTROLS)."""

    def __init__(self, frames) -> None:
        self.heartbeats = [f for t, f in frames if t == "HEARTBEAT"]
        self.params = b"".join(f for t, f in frames if t in ("STATUSTEXT", "PARAM_VALUE"))
        self.answers, pending = [], b""
        for t, f in frames:
            if t == "DEBUG_FLOAT_ARRAY":
                pending += f
            elif t == "HIL_ACTUATOR_CONTROLS":
                self.answers.append(pending + f)
                pending = b""
        self.sent = 0
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.address = f"127.0.0.1:{self.sock.getsockname()[1]}"
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        self.thread.join(timeout=5)
        self.sock.close()

    def _run(self) -> None:
        reader = mavlink.MAVLink(None)  # no key: reads the bench's signed frames unchecked
        reader.robust_parsing = True
        steps: list[int] = []
        while not self.stop.is_set():
            if not select.select([self.sock], [], [], 0.05)[0]:
                continue
            data, bench = self.sock.recvfrom(65535)
            out = b""
            for msg in reader.parse_buffer(data) or ():
                kind = msg.get_type()
                if kind == "HEARTBEAT" and self.heartbeats:
                    out += self.heartbeats[len(steps) % len(self.heartbeats)]
                elif kind == "PARAM_REQUEST_LIST":
                    out += self.params
                elif kind == "HIL_SENSOR":
                    if msg.time_usec not in steps:
                        steps.append(msg.time_usec)
                    n = steps.index(msg.time_usec)
                    if n < len(self.answers):
                        out += self.answers[n]
            if out:
                self.sock.sendto(out, bench)
                self.sent += 1


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 nobody holds now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def autopilots_of(pid: int) -> list[int]:
    """The pil-fw processes (``python -m firmware_stub.main``) whose parent is ``pid``."""
    found = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()
                cmd = open(f"/proc/{d}/cmdline").read()
            except OSError:
                continue
            if int(stat[1]) == pid and "firmware_stub.main" in cmd:
                found.append(int(d))
    return found


def pymavlink_tool(name: str) -> str:
    """One of pymavlink's scripts (mavlogdump.py, mavsummarize.py) as pip installed it for this
    interpreter: the scripts folder of its environment, not whichever is first on PATH."""
    import sysconfig
    from pathlib import Path

    return str(Path(sysconfig.get_path("scripts")) / name)


FIRMWARES = ("python", "c")  # pil-fw as firmware_stub, and pil-fw in C for the host


def pil_fw_program(firmware: str) -> list[str]:
    """The command that starts pil-fw (its flags follow): firmware_stub's, or the C one built
    (or found in the build cache). Without the C toolchain the test is skipped with the reason,
    failed under CI=true (where the toolchain is part of the job), as in test_firmware_link."""
    import sys

    import pytest

    if firmware == "python":
        return [sys.executable, "-m", "firmware_stub.main"]
    from firmware.build import BuildError, ToolchainMissing
    from firmware.build_platform import host_executable

    try:
        return [str(host_executable())]
    except ToolchainMissing as exc:
        if os.environ.get("CI") == "true":
            pytest.fail(f"C firmware toolchain missing: {exc}")
        pytest.skip(f"C firmware toolchain missing: {exc}")
    except BuildError as exc:
        pytest.fail(f"pil-fw in C does not build: {exc}")


class PilFw:
    """pil-fw (``firmware``: python or c) in a process of its own, on a free UDP port, with the
    given options; ``stop`` ends it and gives its stderr."""

    def __init__(self, tmp_path, *options: str, firmware: str = "python") -> None:
        import subprocess

        self.proc = subprocess.Popen(
            [*pil_fw_program(firmware), "--port", "0", "--idle-timeout", "20",
             "--airframe", airframe_file(tmp_path), *options],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        banner = self.proc.stdout.readline().strip()  # "pil-fw: listening on udp HOST:PORT"
        if not banner.startswith("pil-fw: listening on udp "):
            self.proc.kill()
            raise AssertionError(banner + self.proc.communicate(timeout=10)[1])
        self.address = banner.rsplit(" ", 1)[-1]
        self.port = int(self.address.rsplit(":", 1)[1])

    def stop(self) -> str:
        self.proc.terminate()
        _, err = self.proc.communicate(timeout=20)
        return err

    def sources(self, err: str) -> list[dict]:
        import json

        line = next(x for x in err.splitlines() if x.startswith("pil-fw: refused sources "))
        return json.loads(line.split(" ", 3)[3])
