"""The PX4 emulation (firmware_stub/px4.py) in a thread, as an external PX4 for the bench's px4
profile: HITL on the master side of a pseudo-terminal (the bench opens the tty, as a Pixhawk's
/dev/ttyACM0), SITL as the TCP client of the bench plus its UDP API link. Hooks make it fail the
way a PX4 can: never speak, fail a preflight check, fall silent, or pull the cable."""

from __future__ import annotations

import os
import select
import socket
import threading
import time
import tty

from fake_autopilot import _airframe

from firmware_stub.airframe import Airframe
from firmware_stub.px4 import Px4Emulator
from mavhil.ports import TcpClientPort, UdpPort


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Pty:
    """The autopilot's end of a pseudo-terminal: the master side; the bench opens the tty."""

    def __init__(self) -> None:
        self.fd, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.device = os.ttyname(self.slave)

    def recv(self, timeout: float) -> bytes:
        if not select.select([self.fd], [], [], timeout)[0]:
            return b""
        try:
            return os.read(self.fd, 65536)
        except OSError:
            return b""

    def send(self, data: bytes) -> None:
        if data:
            os.write(self.fd, data)

    def lock(self) -> None:
        pass

    def close(self) -> None:
        for fd in (self.fd, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


class Px4Thread:
    """``kind`` "hitl" (``.device`` is the tty to give the bench) or "sitl" (connects to
    127.0.0.1:``sim_port``; ``.api_port`` is its API link's UDP port). ``mute``: never send a
    byte. ``fail_when(emulator)``: once true, fall silent (``how`` "silent") or close the line
    ("cut"). Other keywords go to Px4Emulator (gps_check_s, health_failures)."""

    def __init__(self, kind: str, sim_port: int | None = None, mute: bool = False,
                 fail_when=None, how: str = "silent", emulator_class=Px4Emulator,
                 **emulator) -> None:
        emulator.setdefault("gps_check_s", 0.3)
        self.emu = emulator_class(Airframe.from_mapping(_airframe()), kind, 250.0, **emulator)
        self.kind, self.sim_port = kind, sim_port
        self.mute, self.fail_when, self.how = mute, fail_when, how
        self.stop = threading.Event()
        self.ports: dict = {}
        if kind == "hitl":
            self.ports["api"] = _Pty()
            self.device = self.ports["api"].device
        else:
            self.ports["api"] = UdpPort("127.0.0.1", 0)
            self.api_port = self.ports["api"].address[1]
        self.thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> Px4Thread:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join(timeout=5)
        for port in self.ports.values():
            port.close()

    def _run(self) -> None:
        emu = self.emu
        if self.kind == "sitl":
            try:
                self.ports["sim"] = TcpClientPort("127.0.0.1", self.sim_port, timeout=10.0)
            except OSError:
                return
            emu.connect(time.monotonic())
        try:
            self._serve()
        except OSError:  # the bench closed its end
            pass

    def _serve(self) -> None:
        emu = self.emu
        first = self.ports.get("sim", self.ports["api"])
        while not self.stop.is_set():
            failing = self.fail_when is not None and self.fail_when(emu)
            if failing and self.how == "cut":
                for port in self.ports.values():
                    port.close()  # the cable is pulled
                return
            emu.tick(time.monotonic())
            for channel, port in self.ports.items():
                data = port.recv(0.002 if port is first else 0.0)
                if data:
                    emu.receive(channel, data, time.monotonic())
                    port.lock()
            silent = self.mute or (failing and self.how == "silent")
            for channel, port in self.ports.items():
                data = emu.take(channel)
                if data and not silent:
                    port.send(data)
