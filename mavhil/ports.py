"""Waiting for bytes, and the autopilot's side of the wire: a UDP socket or a serial port
(pyserial), moving bytes only. The bench's transports (pil_bench/link/) wait with the same
``wait_readable``."""

from __future__ import annotations

import errno
import os
import select
import socket
import time

# How long a reader polls before it sleeps in select(). On this class of VM a reader asleep on
# another CPU costs each datagram a wake-up of ~0.1-0.3 ms; in a lockstep exchange the answer or
# the next step comes within a fraction of a millisecond, so a short poll catches it awake. The
# poll yields the CPU at every turn, so a peer on the same CPU is never starved.
SPIN_S = 0.0005


def wait_readable(fd, timeout: float) -> bool:
    """True once ``fd`` (a socket or file descriptor) has data, False after ``timeout`` s."""
    end = time.perf_counter() + min(timeout, SPIN_S)
    while True:
        if select.select([fd], [], [], 0)[0]:
            return True
        if time.perf_counter() >= end:
            break
        os.sched_yield()
    rest = timeout - SPIN_S
    return rest > 0 and bool(select.select([fd], [], [], rest)[0])


class UdpPort:
    """Bound to ``host:port`` (loopback by default). Until the handshake it reads one datagram at
    a time and answers its sender; ``lock()`` (called once the endpoint has shaken hands) fixes
    the peer to the sender of the handshake, and after that datagrams from any other address are
    dropped and counted in ``foreign``."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port))
        except OSError as err:
            self.sock.close()
            taken = " (another program holds that port)" if err.errno == errno.EADDRINUSE else ""
            raise OSError(err.errno, f"cannot bind UDP {host}:{port}: {err.strerror}{taken}") \
                from None
        self.sock.setblocking(False)
        self.address = self.sock.getsockname()
        self.peer: tuple | None = None
        self.sender: tuple | None = None  # before the lock: the sender of the last datagram
        self.foreign = 0  # datagrams from other addresses, dropped

    def lock(self) -> None:
        if self.peer is None and self.sender is not None:
            self.peer = self.sender

    def describe(self) -> str:
        return f"udp {self.address[0]}:{self.address[1]}"

    def recv(self, timeout: float) -> bytes:
        if not wait_readable(self.sock, timeout):
            return b""
        chunks = []
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, ConnectionRefusedError):
                break
            if self.peer is None:  # not yet shaken hands: one sender's datagram at a time
                self.sender = addr
                return data
            if addr != self.peer:
                self.foreign += 1
                continue
            chunks.append(data)
        return b"".join(chunks)

    def send(self, data: bytes) -> None:
        to = self.peer or self.sender
        if to is not None and data:
            try:
                self.sock.sendto(data, to)
            except ConnectionRefusedError:  # the simulator is gone; its silence ends the run
                pass

    def close(self) -> None:
        self.sock.close()


class SerialPort:
    """A serial device, e.g. a USB CDC port or one end of a pseudo-terminal pair."""

    def __init__(self, device: str, baud: int) -> None:
        import serial

        try:
            self.serial = serial.Serial(device, baud, timeout=0, write_timeout=1.0,
                                        exclusive=True)
        except serial.SerialException as err:
            if "exclusively lock" in str(err):
                raise OSError(err.errno, f"serial port {device} is held by another program "
                              f"(it cannot be locked for exclusive use)") from None
            raise OSError(err.errno, f"cannot open serial port {device}: {err}") from None
        self.device = device

    def describe(self) -> str:
        return f"serial {self.device} at {self.serial.baudrate} baud"

    foreign = 0  # a serial line has one peer

    def lock(self) -> None:
        pass

    def recv(self, timeout: float) -> bytes:
        if not wait_readable(self.serial.fileno(), timeout):
            return b""
        return self.serial.read(self.serial.in_waiting or 1)

    def send(self, data: bytes) -> None:
        if data:
            self.serial.write(data)

    def close(self) -> None:
        self.serial.close()
