"""Waiting for bytes, and the autopilot's side of the wire: a UDP socket or a serial port
(pyserial), moving bytes only. The bench's transports (pil_bench/link/) wait with the same
``wait_readable``."""

from __future__ import annotations

import errno
import os
import select
import socket
import time

from .sources import RefusedSources

# How long a reader polls before it sleeps in select(). On this class of VM a reader asleep on
# another CPU costs each datagram a wake-up of ~0.1-0.3 ms; in a lockstep exchange the answer or
# the next step comes within a fraction of a millisecond, so a short poll catches it awake. The
# poll yields the CPU at every turn, so a peer on the same CPU is never starved.
SPIN_S = 0.0005


def wait_readable(fd, timeout: float) -> list:
    """Once ``fd`` (a socket or file descriptor, or a list of them) has data, those of them
    that have (true); [] after ``timeout`` s."""
    fds = fd if isinstance(fd, list) else [fd]
    end = time.perf_counter() + min(timeout, SPIN_S)
    while True:
        ready = select.select(fds, [], [], 0)[0]
        if ready:
            return ready
        if time.perf_counter() >= end:
            break
        os.sched_yield()
    rest = timeout - SPIN_S
    return select.select(fds, [], [], rest)[0] if rest > 0 else []


def resolve(text: str) -> tuple[str, int]:
    """``HOST:PORT`` as the (IPv4 address, port) a datagram's sender is compared with: a name
    (``localhost``) is resolved once, here, for a datagram never comes from a name. A
    ValueError says what is wrong."""
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"must be HOST:PORT, got {text!r}")
    try:
        info = socket.getaddrinfo(host or "127.0.0.1", int(port), socket.AF_INET,
                                  socket.SOCK_DGRAM)
    except (OSError, UnicodeError) as err:
        why = getattr(err, "strerror", None) or str(err)
        raise ValueError(f"cannot resolve {host!r} to an IPv4 address ({why})") from None
    return info[0][4][0], info[0][4][1]


FOREIGN_READS = 64  # datagrams of other senders read at a time: what a flood costs a step
FLOOD_PAUSE_S = 0.002  # after a full batch of them, how long only the peer's socket is watched


class PeerSocket:
    """A bound UDP socket heard as one peer's. Where the system lets two sockets of one user
    share a port (SO_REUSEPORT), a second socket on the same address is connected to the peer:
    the kernel delivers the peer's datagrams to it and nobody else's, and every other sender's
    to the first. A flood from another address then fills the first socket's buffer, never the
    peer's (with one socket, a full buffer made the kernel drop the peer's datagrams with the
    flood's), and each ``recv`` reads at most FOREIGN_READS of it, so a flood costs a bounded
    amount; what it brings is counted in ``foreign`` and by source in ``refused``, and what the
    kernel dropped unread for a full buffer, by socket, in ``drops()``. Without SO_REUSEPORT the
    one socket is read to the end at each receive. The peer's datagrams are taken from either
    socket (a datagram queued before the connection, or a kernel that hands the peer's to the
    first socket)."""

    def __init__(self, sock: socket.socket, peer: tuple, refused: RefusedSources) -> None:
        sock.setblocking(False)
        self.sock = sock
        self.peer = peer
        self.refused = refused
        self.foreign = 0  # datagrams from other addresses, dropped
        self.refused_sender: tuple | None = None  # the last of them since the owner cleared it
        self.unreachable = 0  # ICMP refusals: "port unreachable", nothing listened at the peer
        self.conn = _connected_twin(sock, peer)
        self.dropped: dict | None = None  # drops() as the sockets left it, once closed

    def _read(self, sock: socket.socket, limit: int | None = None) -> list[bytes]:
        """The peer's datagrams waiting on ``sock``, each other sender's counted and recorded;
        at most ``limit`` read (None: until none waits). An ICMP refusal of an earlier datagram
        (reported on a connected socket once its queue is empty) ends the read, counted."""
        chunks = []
        n = 0
        peer = self.peer
        while limit is None or n < limit:
            try:
                data, addr = sock.recvfrom(65535)
            except BlockingIOError:
                break
            except ConnectionRefusedError:
                self.unreachable += 1
                break
            n += 1
            if addr == peer:
                chunks.append(data)
            else:
                self._foreign(addr, data)
        return chunks

    def _foreign(self, addr: tuple, data: bytes) -> None:
        self.foreign += 1
        self.refused.add_datagram("foreign_address", addr, data)
        self.refused_sender = addr

    def recv(self, timeout: float) -> bytes:
        """What the peer sent within ``timeout`` s (b"" if nothing): with a socket of its own,
        its first datagram waiting, and any of its datagrams that came on the shared socket,
        joined; without, all waiting, joined."""
        if self.conn is None:
            if not wait_readable(self.sock, timeout):
                return b""
            return b"".join(self._read(self.sock))
        end = time.perf_counter() + timeout
        flooded = False
        while True:
            left = end - time.perf_counter()
            if flooded:  # more waits on the first socket: the peer's alone, a while, then both
                ready = wait_readable(self.conn, min(left, FLOOD_PAUSE_S)) + [self.sock]
            else:
                ready = wait_readable([self.sock, self.conn], left)
            # only the sockets select() found readable are read: a read of an empty one costs
            # a system call and an exception
            chunks = []
            if self.sock in ready:
                before = self.foreign
                chunks = self._read(self.sock, FOREIGN_READS)
                flooded = self.foreign - before + len(chunks) >= FOREIGN_READS
            else:
                flooded = False
            if self.conn in ready:  # one datagram (a write of the peer's): the next is
                chunks += self._read(self.conn, 1)  # for the next call, without an empty read
            if chunks or time.perf_counter() >= end:
                return b"".join(chunks)

    def send(self, data: bytes) -> None:
        """One datagram to the peer; lost, as any datagram may be, while nobody listens there."""
        try:
            if self.conn is None:
                self.sock.sendto(data, self.peer)
            else:
                self.conn.send(data)
        except ConnectionRefusedError:  # an ICMP refusal of an earlier datagram, now reported
            self.unreachable += 1

    def drops(self) -> dict:
        """The datagrams the kernel dropped unread, its buffer full, by socket: {"others": n,
        "peer": n} where the peer has a socket of its own, {"shared": n} where not; a count is
        None where the system does not say (``kernel_drops``). After ``close``, as they were."""
        if self.dropped is not None:
            return self.dropped
        if self.conn is None:
            return {"shared": kernel_drops(self.sock)}
        return {"others": kernel_drops(self.sock), "peer": kernel_drops(self.conn)}

    def close(self) -> None:
        """The peer's socket closed, the counts of both kept: call it before the bound socket
        is closed."""
        if self.dropped is None:
            self.dropped = self.drops()
        if self.conn is not None:
            self.conn.close()
            self.conn = None


def kernel_drops(sock: socket.socket) -> int | None:
    """How many datagrams the kernel dropped for ``sock`` because its receive buffer was full
    (Linux: the ``drops`` column of /proc/net/udp or udp6, the socket found by its inode), None
    where the system does not say. A flood's datagrams beyond what the buffer held are counted
    only here: no receive ever sees them."""
    try:
        inode = str(os.fstat(sock.fileno()).st_ino)
    except (OSError, ValueError):
        return None
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            with open(table, encoding="ascii") as fh:
                rows = fh.read().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            # sl local rem st tx:rx tr:when retrnsmt uid timeout inode ref pointer drops
            f = row.split()
            if len(f) >= 13 and f[9] == inode:
                return int(f[12])
    return None


def _connected_twin(sock: socket.socket, peer: tuple) -> socket.socket | None:
    """A socket on ``sock``'s address connected to ``peer``, or None where the system cannot
    share the port. ``sock`` was bound without SO_REUSEPORT, so the port was its alone (a second
    bench on it was refused); it is set now, for the twin, and only a process of the same user
    could join the port after it."""
    reuse = getattr(socket, "SO_REUSEPORT", None)
    if reuse is None:
        return None
    twin = socket.socket(sock.family, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, reuse, 1)
        twin.setsockopt(socket.SOL_SOCKET, reuse, 1)
        twin.bind(sock.getsockname())
        twin.connect(peer)
    except OSError:
        twin.close()
        try:
            sock.setsockopt(socket.SOL_SOCKET, reuse, 0)
        except OSError:
            pass
        return None
    twin.setblocking(False)
    return twin


class UdpPort:
    """Bound to ``host:port`` (loopback by default). Until the handshake it reads one datagram at
    a time and answers its sender; ``lock()`` (called once the endpoint has shaken hands) fixes
    the peer to the sender of the handshake, and after that the port is a PeerSocket: datagrams
    from any other address are dropped and counted in ``foreign`` and, by source, in
    ``refused``, and a flood of them cannot crowd the peer's out. Given ``peer`` (pil-fw
    --peer), it is locked to that address from the start: nobody else can shake hands.
    ``refused_sender`` is the last address refused since the caller last cleared it (whom to
    tell that this autopilot is locked)."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0,
                 peer: tuple[str, int] | None = None) -> None:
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
        self.peer: tuple | None = peer
        self.sender: tuple | None = peer  # before the lock: the sender of the last datagram
        self.refused = RefusedSources()
        self.io = PeerSocket(self.sock, peer, self.refused) if peer is not None else None

    @property
    def foreign(self) -> int:
        """Datagrams from other addresses since the lock, dropped."""
        return self.io.foreign if self.io is not None else 0

    @property
    def refused_sender(self) -> tuple | None:
        """The last address refused since the caller cleared it (None before the lock: nobody
        is refused then)."""
        return self.io.refused_sender if self.io is not None else None

    @refused_sender.setter
    def refused_sender(self, address: tuple | None) -> None:
        if self.io is not None:
            self.io.refused_sender = address

    def lock(self) -> None:
        if self.io is None and self.sender is not None:
            self.peer = self.sender
            self.io = PeerSocket(self.sock, self.peer, self.refused)

    def describe(self) -> str:
        return f"udp {self.address[0]}:{self.address[1]}"

    def recv(self, timeout: float) -> bytes:
        if self.io is not None:
            return self.io.recv(timeout)
        if not wait_readable(self.sock, timeout):  # not yet shaken hands: one sender's
            return b""  # datagram at a time, its sender the one answered
        try:
            data, self.sender = self.sock.recvfrom(65535)
        except (BlockingIOError, ConnectionRefusedError):
            return b""
        return data

    def send(self, data: bytes) -> None:
        if self.io is not None:
            if data:
                self.io.send(data)
        else:
            self.send_to(self.sender, data)

    def send_to(self, to: tuple | None, data: bytes) -> None:
        if to is not None and data:
            try:
                self.sock.sendto(data, to)
            except ConnectionRefusedError:  # the simulator is gone; its silence ends the run
                pass

    def close(self) -> None:
        if self.io is not None:
            self.io.close()
        self.sock.close()


class TcpClientPort:
    """The client end of a simulator's TCP port, as PX4's SimulatorMavlink::run connects: try
    again every ``retry`` s until the simulator accepts or ``timeout`` s have passed; TCP_NODELAY.
    """

    def __init__(self, host: str, port: int, timeout: float = 20.0, retry: float = 0.1) -> None:
        deadline = time.monotonic() + timeout
        while True:
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            try:
                sock.connect((host, port))
                break
            except OSError as err:
                sock.close()
                if time.monotonic() >= deadline:
                    raise OSError(err.errno, f"no simulator accepted tcp {host}:{port} within "
                                  f"{timeout:g} s: {err.strerror}") from None
                time.sleep(retry)
        sock.setblocking(False)
        self.sock = sock
        self.peer_address = (host, port)

    foreign = 0  # a connection has one peer

    def describe(self) -> str:
        return f"tcp {self.peer_address[0]}:{self.peer_address[1]}"

    def lock(self) -> None:
        pass

    def recv(self, timeout: float) -> bytes:
        if not wait_readable(self.sock, timeout):
            return b""
        try:
            data = self.sock.recv(65536)
        except BlockingIOError:
            return b""
        if not data:
            raise OSError(errno.ECONNRESET, "the simulator closed the connection")
        return data

    def send(self, data: bytes) -> None:
        if data:
            self.sock.setblocking(True)
            try:
                self.sock.sendall(data)
            finally:
                self.sock.setblocking(False)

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
        self.refused = RefusedSources()  # nothing is refused for where it came from

    def describe(self) -> str:
        return f"serial {self.device} at {self.serial.baudrate} baud"

    foreign = 0  # a serial line has one peer
    refused_sender = None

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


GCS_SCHEMES = ("udpout:", "udpin:", "udp:", "udpbcast:", "tcp:", "tcpin:")
RECV_MAX = 64  # reads per poll: a flooding ground station costs at most this many


def check_gcs_url(url: str) -> str:
    """A ground station's pymavlink connection string, or ValueError saying what is expected."""
    if url.startswith(GCS_SCHEMES):
        host, sep, port = url.split(":", 1)[1].rpartition(":")
        if sep and host and port.isdigit() and 0 <= int(port) < 65536:
            return url
    elif url.startswith("/dev/"):
        return url
    raise ValueError(f"expected a pymavlink connection string (udpout:HOST:PORT, "
                     f"udpin:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT or a serial device "
                     f"/dev/...), got {url!r}")


class MavlinkPort:
    """A ground station's port: any pymavlink connection string (mavutil opens it), moving bytes
    only; what it receives never reaches the simulator's port. ``recv`` never waits."""

    def __init__(self, url: str, source_system: int, source_component: int) -> None:
        from pymavlink import mavutil

        self.url = check_gcs_url(url)
        try:
            self.conn = mavutil.mavlink_connection(url, source_system=source_system,
                                                   source_component=source_component,
                                                   dialect="common", retries=0)
        except Exception as err:  # mavutil raises what the socket or the serial port raised
            raise OSError(getattr(err, "errno", None) or 0,
                          f"cannot open {url}: {getattr(err, 'strerror', None) or err}") from None
        self.sent = self.received = 0  # bytes

    def describe(self) -> str:
        return self.url

    def recv(self) -> bytes:
        chunks = []
        for _ in range(RECV_MAX):
            try:
                data = self.conn.recv(65536)
            except OSError:
                break
            if not data:
                break
            chunks.append(data if isinstance(data, bytes) else bytes(data, "latin-1"))
        out = b"".join(chunks)
        self.received += len(out)
        return out

    def send(self, data: bytes) -> None:
        if data:
            try:
                self.conn.write(data)
            except OSError:  # a ground station gone away is not the flight's concern
                return
            self.sent += len(data)

    def close(self) -> None:
        try:
            self.conn.close()
        except OSError:
            pass
