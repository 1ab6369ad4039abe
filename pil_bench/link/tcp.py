"""tcp: the simulator's end of PX4 SITL's simulator link. The bench listens (127.0.0.1:4560 by
default, PX4's ``simulator_mavlink start -c 4560``) and PX4 connects as the client
(SimulatorMavlink::run); one connection, a byte stream, TCP_NODELAY as PX4 sets it. Without
``--external`` the bench listens on a free port and starts the PX4 emulation (``pil-fw --behave
px4-sitl``) pointed at it."""

from __future__ import annotations

import errno
import socket

from mavhil.ports import wait_readable

from ..errors import LinkError
from .base import FirmwareProcess, FirmwareSpec, Link
from .udp import bind_address


def listen_address(text: str, external: bool) -> tuple[str, int]:
    """``HOST`` or ``HOST:PORT``; without a port PX4's 4560 for an external PX4, any free port
    for the emulation the bench starts."""
    from mavhil.px4 import SIM_TCP_PORT  # with pymavlink: when a run starts, not at --help

    host, port = bind_address(text)
    if ":" not in text:
        return host, SIM_TCP_PORT if external else 0
    return host, port


class TcpLink(Link):
    name = "tcp"
    stream = True

    def __init__(self, bind: str = "127.0.0.1", **_options) -> None:
        self.bind = bind
        self.server: socket.socket | None = None
        self.sock: socket.socket | None = None
        self.address: tuple[str, int] | None = None
        self.client: tuple | None = None
        self.firmware: FirmwareProcess | None = None

    def open(self, firmware: FirmwareSpec | None) -> None:
        host, port = listen_address(self.bind, firmware is None)
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.server.bind((host, port))
        except OSError as err:
            taken = " (another simulator holds that port)" if err.errno == errno.EADDRINUSE \
                else ""
            raise LinkError(f"cannot listen on TCP {host}:{port}: {err.strerror}{taken}") \
                from None
        self.server.listen(1)
        self.server.setblocking(False)
        self.address = self.server.getsockname()
        if firmware is not None:
            self.firmware = FirmwareProcess(
                firmware.argv("--link", "tcp", "--connect",
                              f"{self.address[0]}:{self.address[1]}", "--api-bind",
                              f"{self.address[0]}:0"), firmware.log_file)

    def banner(self) -> str:
        """The loopback autopilot's first line ("" for an external one)."""
        return self.firmware.banner if self.firmware is not None else ""

    def describe(self) -> str:
        where = f"tcp {self.address[0]}:{self.address[1]}" if self.address else "tcp"
        if self.client is None:
            return f"{where} (listening, nobody connected)"
        return f"{where}, client {self.client[0]}:{self.client[1]}"  # also once closed

    def _accept(self, timeout: float) -> bool:
        if not wait_readable(self.server, max(timeout, 0.0)):
            return False
        try:
            sock, self.client = self.server.accept()
        except BlockingIOError:
            return False
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.setblocking(False)
        self.sock = sock
        return True

    def send(self, data: bytes) -> None:
        if self.sock is None:  # nobody connected yet: nothing hears it
            return
        try:
            self.sock.sendall(data)
        except (ConnectionResetError, BrokenPipeError) as err:  # PX4 gone: as recv says it
            raise LinkError(f"the autopilot closed the TCP connection ({self.describe()}: "
                            f"{err.strerror})") from None
        except BlockingIOError:  # the peer does not read: wait for room, as a tty write does
            self.sock.setblocking(True)
            self.sock.settimeout(1.0)
            try:
                self.sock.sendall(data)
            except OSError as err:
                raise LinkError(f"TCP send to {self.client[0]}:{self.client[1]} failed: "
                                f"{err}") from None
            finally:
                self.sock.setblocking(False)
        except OSError as err:
            raise LinkError(f"TCP send to {self.client[0]}:{self.client[1]} failed: "
                            f"{err.strerror}") from None

    def recv(self, timeout: float) -> bytes:
        if self.sock is None and not self._accept(timeout):
            return b""
        if not wait_readable(self.sock, max(timeout, 0.0)):
            return b""
        try:
            data = self.sock.recv(65536)
        except BlockingIOError:
            return b""
        except ConnectionResetError as err:  # closed with data unread: an abortive close
            raise LinkError(f"the autopilot closed the TCP connection ({self.describe()}: "
                            f"{err.strerror})") from None
        except OSError as err:
            raise LinkError(f"TCP connection from {self.client[0]}:{self.client[1]} failed: "
                            f"{err.strerror}") from None
        if not data:
            raise LinkError(f"the autopilot closed the TCP connection ({self.describe()})")
        return data

    def peer_alive(self) -> bool:
        return self.firmware is None or self.firmware.alive()

    def close(self) -> None:
        for s in (self.sock, self.server):
            if s is not None:
                s.close()
        self.sock = self.server = None
        if self.firmware is not None:
            self.firmware.stop()
