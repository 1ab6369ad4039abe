"""udp: MAVLink over UDP datagrams, loopback unless told otherwise; one datagram per write."""

from __future__ import annotations

import errno
import socket

from mavhil.ports import resolve, wait_readable
from mavhil.sources import RefusedSources

from ..errors import LinkError
from .base import FirmwareProcess, FirmwareSpec, Link


def _address(text: str) -> tuple[str, int]:
    """--peer's HOST:PORT as the address its datagrams come from: a name resolved once."""
    try:
        return resolve(text)
    except ValueError as err:
        raise LinkError(f"--peer {err}") from None


def bind_address(text: str) -> tuple[str, int]:
    """``HOST`` (any free port) or ``HOST:PORT``."""
    host, sep, port = text.rpartition(":")
    if not sep:
        return text, 0
    if not port.isdigit() or not 0 <= int(port) < 65536 or not host:
        raise LinkError(f"--bind must be HOST or HOST:PORT, got {text!r}")
    return host, int(port)


class UdpLink(Link):
    name = "udp"

    def __init__(self, bind: str = "127.0.0.1", peer: str | None = None, **_options) -> None:
        self.bind = bind
        self.peer = _address(peer) if peer else None
        self.sock: socket.socket | None = None
        self.firmware: FirmwareProcess | None = None
        self.foreign = 0  # datagrams from any address but the peer's, dropped
        self.refused = RefusedSources()  # the same, by address and claimed ids

    def open(self, firmware: FirmwareSpec | None) -> None:
        if firmware is None and self.peer is None:
            raise LinkError("--external --link udp needs --peer HOST:PORT of the autopilot")
        # bound before an autopilot is started: an address that cannot be had starts nothing
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        host, port = bind_address(self.bind)
        try:
            sock.bind((host, port))
        except OSError as err:
            sock.close()
            taken = " (another program holds that port)" if err.errno == errno.EADDRINUSE else ""
            raise LinkError(f"cannot bind UDP on {host}:{port}: {err.strerror}{taken}") from None
        sock.setblocking(False)
        self.sock = sock
        if firmware is not None:
            self.firmware = FirmwareProcess(
                firmware.argv("--link", "udp", "--bind", "127.0.0.1", "--port", "0"),
                firmware.log_file)
            # "pil-fw: listening on udp HOST:PORT"
            self.peer = _address(self.firmware.banner.rsplit(" ", 1)[-1])

    def describe(self) -> str:
        return f"udp {self.source()}" if self.peer else "udp"

    def source(self) -> str:
        return f"{self.peer[0]}:{self.peer[1]}" if self.peer else "udp"

    def send(self, data: bytes) -> None:
        try:
            self.sock.sendto(data, self.peer)
        except OSError as err:
            raise LinkError(f"UDP send to {self.peer[0]}:{self.peer[1]} failed: "
                            f"{err.strerror}") from None

    def recv(self, timeout: float) -> bytes:
        sock = self.sock
        try:
            if not wait_readable(sock, max(timeout, 0.0)):
                return b""
            chunks = []
            while True:
                try:
                    data, addr = sock.recvfrom(65535)
                except BlockingIOError:
                    break
                if addr != self.peer:
                    self.foreign += 1
                    self.refused.add_datagram("foreign_address", addr, data)
                    continue
                chunks.append(data)
            return b"".join(chunks)
        except ConnectionRefusedError:
            return b""  # ICMP port unreachable: the peer is not (yet) listening
        except OSError as err:
            raise LinkError(f"UDP receive failed: {err.strerror}") from None

    def peer_alive(self) -> bool:
        return self.firmware is None or self.firmware.alive()

    def close(self) -> None:
        if self.sock is not None:
            self.sock.close()
            self.sock = None
        if self.firmware is not None:
            self.firmware.stop()
