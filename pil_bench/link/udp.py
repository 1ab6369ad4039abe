"""udp: MAVLink over UDP datagrams, loopback unless told otherwise; one datagram per write. The
bench's port is a ``mavhil.ports.PeerSocket``: the autopilot's datagrams come on a socket of
their own, so a flood from another address cannot crowd them out (docs/reliability.md, "Who is
heard")."""

from __future__ import annotations

import errno
import socket

from mavhil.ports import PeerSocket, resolve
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
        self.io: PeerSocket | None = None  # the bound socket heard as the peer's
        self.firmware: FirmwareProcess | None = None
        self.refused = RefusedSources()  # datagrams from any address but the peer's, by source

    @property
    def foreign(self) -> int:
        """Datagrams from any address but the peer's, dropped."""
        return self.io.foreign if self.io is not None else 0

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
            # pinned to this socket from the start (pil-fw --peer): a stranger who found its
            # port can neither shake hands before the bench nor crowd it out with a flood
            me = sock.getsockname()
            me_host = "127.0.0.1" if me[0] == "0.0.0.0" else me[0]
            self.firmware = FirmwareProcess(
                firmware.argv("--link", "udp", "--bind", "127.0.0.1", "--port", "0",
                              "--peer", f"{me_host}:{me[1]}"),
                firmware.log_file)
            # "pil-fw: listening on udp HOST:PORT"
            self.peer = _address(self.firmware.banner.rsplit(" ", 1)[-1])
        self.io = PeerSocket(sock, self.peer, self.refused)

    def describe(self) -> str:
        return f"udp {self.source()}" if self.peer else "udp"

    def source(self) -> str:
        return f"{self.peer[0]}:{self.peer[1]}" if self.peer else "udp"

    def send(self, data: bytes) -> None:
        try:
            self.io.send(data)
        except OSError as err:
            raise LinkError(f"UDP send to {self.peer[0]}:{self.peer[1]} failed: "
                            f"{err.strerror}") from None

    def recv(self, timeout: float) -> bytes:
        try:
            return self.io.recv(max(timeout, 0.0))
        except OSError as err:
            raise LinkError(f"UDP receive failed: {err.strerror}") from None

    def peer_alive(self) -> bool:
        return self.firmware is None or self.firmware.alive()

    def link_info(self) -> dict:
        """For run.json's link: whether the autopilot's datagrams had a socket of their own
        ("own") or shared the bench's one with every other sender's ("shared": no SO_REUSEPORT,
        or the kernel refused the second socket)."""
        own = self.io is not None and self.io.conn is not None
        return {"udp_autopilot_socket": "own" if own else "shared"}

    def unreachable(self) -> str:
        n = self.io.unreachable if self.io is not None else 0
        if not n:
            return ""
        return (f"; {self.source()} refused the bench's datagrams ({n}x ICMP port unreachable: "
                f"no program listens on that port)")

    def dropped(self) -> dict:
        """{"others": n, "peer": n} (the autopilot's socket of its own), or {"shared": n}:
        datagrams the kernel dropped unread for a full buffer, None where it does not say."""
        return self.io.drops() if self.io is not None else {}

    def close(self) -> None:
        if self.io is not None:  # kept: its counts are read for run.json after the close
            self.io.close()
        if self.sock is not None:
            self.sock.close()
            self.sock = None
        if self.firmware is not None:
            self.firmware.stop()
