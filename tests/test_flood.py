"""Floods and late links (issue 24.8): a flooded run says so and names who flooded it; a flood
from another address at full speed, even from before the handshake, does not crowd the
autopilot's datagrams out (mavhil.ports.PeerSocket); in realtime the failsafe trips on a rate of
missed deadlines as well as on consecutive ones, and a vehicle lost while the link is late ends
with the link as its reason, never as a plant divergence. Short runs of scenario 2 with FCS1 at
25 Hz."""

import contextlib
import errno
import json
import os
import select
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from fake_autopilot import FIRMWARES, FakeAutopilot, PilFw, free_udp_port

from mavhil import mavlink
from mavhil.contract import ARMED_MODE, FW_COMPID, FW_SYSID, LOCKSTEP
from mavhil.framing import frame
from mavhil.ports import FOREIGN_READS, PeerSocket, UdpPort
from mavhil.sources import RefusedSources
from pil_bench.bench import COLUMNS_TIMING, RunOptions, run
from pil_bench.hil import HostEncoder
from pil_bench.recorder import read_steps
from pil_bench.report import summary, summary_table
from pil_bench.scenario import load_scenario

SC = load_scenario("scenario2")


def test_a_flooded_run_says_it_was_flooded_and_by_whom(tmp_path):
    """Ten datagrams of random bytes from a stranger to the bench's port for every answer:
    refused, the flight the same as a clean one, and the summary names the stranger."""
    port = free_udp_port()
    flooder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    flooder.bind(("127.0.0.1", 0))
    who = f"127.0.0.1:{flooder.getsockname()[1]}"

    def flood(ep, reply):
        for _ in range(10):
            flooder.sendto(os.urandom(64), ("127.0.0.1", port))
    clean = run(SC, RunOptions(link="inproc", duration=2.0, out=tmp_path / "clean"))
    r = _flown_with(flood, port, tmp_path, flooder)
    assert _same_rows(clean, r)
    info = json.loads((r.run_dir / "run.json").read_text())
    flood_info = info["timing"]["flood"]
    assert flood_info["flooded"] and flood_info["refused"] > flood_info["heard"]
    assert flood_info["by"][0]["source"] == who
    assert flood_info["by"][0]["reason"] == "foreign_address"
    rows = {row[0]: row[1] for row in _cells(summary_table(summary(info, r.run_dir)))}
    assert rows["  most from"].startswith(who)
    assert "link flooded: units refused / heard" in rows


def _flown_with(hook, port: int, out, stranger: socket.socket):
    """A completed 2 s flight over UDP, the bench on 127.0.0.1:``port``, to an external
    autopilot that calls ``hook`` as it answers; ``stranger`` (the hook's socket) closed after
    it."""
    try:
        with FakeAutopilot("udp", hook=hook) as ap:
            r = run(SC, RunOptions(link="udp", external=True, peer=ap.address,
                                   bind=f"127.0.0.1:{port}", duration=2.0, out=out))
    finally:
        stranger.close()
    assert r.status == "completed", r.reason
    return r


# a stranger sending to 127.0.0.1:PORT as fast as Python can, from its own process; it prints
# the port it sends from, then floods until killed
FLOODER = """if True:
    import socket, sys
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    print(s.getsockname()[1], flush=True)
    to, data = ("127.0.0.1", int(sys.argv[1])), bytes(range(64))
    while True:
        try:
            s.sendto(data, to)
        except OSError:
            pass
"""


@contextlib.contextmanager
def _flooding(port: int, n: int = 1):
    """``n`` FLOODER processes sending to 127.0.0.1:``port`` while the block runs; yields the
    addresses they send from."""
    flooders = [subprocess.Popen([sys.executable, "-c", FLOODER, str(port)],
                                 stdout=subprocess.PIPE, text=True) for _ in range(n)]
    try:
        yield {f"127.0.0.1:{f.stdout.readline().strip()}" for f in flooders}
    finally:
        for f in flooders:
            f.kill()
            f.wait()
            f.stdout.close()


def _same_rows(clean, r) -> bool:
    """Whether two runs' step columns (timing apart) are equal, NaN where NaN."""
    a, b = read_steps(clean.run_dir), read_steps(r.run_dir)
    return all(np.array_equal(a[c], b[c], equal_nan=True) for c in a if c not in COLUMNS_TIMING)


def test_a_flood_at_full_speed_from_before_the_start_does_not_crowd_out_the_autopilot(tmp_path):
    """A stranger floods the bench's port from before the autopilot starts until the run is
    over: the run flies every step, its rows those of a clean run, and run.json names the
    stranger. With one socket, read until empty, the flood kept its buffer full and the reader
    busy: "nothing flown: no HEARTBEAT from the autopilot within 15 s"."""
    port = free_udp_port()
    with _flooding(port) as who:
        time.sleep(0.2)  # flooding before the bench binds its port and after
        with FakeAutopilot("udp") as ap:
            r = run(SC, RunOptions(link="udp", external=True, peer=ap.address,
                                   bind=f"127.0.0.1:{port}", duration=2.0,
                                   out=tmp_path / "flooded"))
    assert r.status == "completed", r.reason
    clean = run(SC, RunOptions(link="inproc", duration=2.0, out=tmp_path / "clean"))
    assert _same_rows(clean, r)
    info = json.loads((r.run_dir / "run.json").read_text())
    assert info["timing"]["rejected"]["foreign_address"] > 0
    assert {info["timing"]["refused_sources"][0]["source"]} == who
    assert info["link"]["udp_autopilot_socket"] == "own"


def test_without_so_reuseport_the_link_is_one_socket_and_says_so(tmp_path, monkeypatch):
    """The option taken away (as on Windows): the run flies on the one socket, and run.json's
    link says the autopilot's datagrams shared it."""
    monkeypatch.delattr(socket, "SO_REUSEPORT", raising=False)
    with FakeAutopilot("udp") as ap:
        r = run(SC, RunOptions(link="udp", external=True, peer=ap.address, duration=1.0,
                               out=tmp_path))
    assert r.status == "completed", r.reason
    info = json.loads((r.run_dir / "run.json").read_text())
    assert info["link"]["udp_autopilot_socket"] == "shared"


@pytest.mark.parametrize("firmware", FIRMWARES)
def test_a_flood_of_pil_fw_s_port_does_not_crowd_out_its_simulator(tmp_path, firmware):
    """pil-fw (Python, C) pinned to the bench's port, its own port flooded by three processes
    from before the handshake to the end: every step flown, the rows of a clean run with the
    same firmware, and pil-fw's record names the strangers. (With one socket read until empty,
    c4992fb's C pil-fw failed one of three such flights and both flew them about 10x slower; the
    test below tells the two apart every time.)"""
    bench_port = free_udp_port()
    fw = PilFw(tmp_path, "--peer", f"127.0.0.1:{bench_port}", firmware=firmware)
    try:
        with _flooding(fw.port, 3) as who:
            time.sleep(0.2)
            r = run(SC, RunOptions(link="udp", external=True, peer=fw.address,
                                   bind=f"127.0.0.1:{bench_port}", duration=6.0,
                                   out=tmp_path / "flooded"))
    finally:
        err = fw.stop()
    assert r.status == "completed", r.reason
    clean = run(SC, RunOptions(link="udp", firmware=firmware, duration=6.0,
                               out=tmp_path / "clean"))  # the same firmware, started by the bench
    assert _same_rows(clean, r)
    refused = [s for s in fw.sources(err) if s["reason"] == "foreign_address"]
    assert {s["source"] for s in refused} == who and all(s["count"] > 0 for s in refused)


@pytest.mark.parametrize("firmware", FIRMWARES)
def test_pil_fw_hears_its_simulator_when_a_stranger_has_filled_its_port(tmp_path, firmware):
    """pil-fw (Python, C) pinned to a simulator, stopped (SIGSTOP) while a stranger sends it
    2000 datagrams, more than its socket's buffer holds, then the simulator's PARAM_REQUEST_READ;
    continued (SIGCONT), it answers with PARAM_VALUE. With one socket the full buffer made the
    kernel drop the request: no answer."""
    sim, stranger = _sockets(2)
    fw = PilFw(tmp_path, "--peer", f"127.0.0.1:{sim.getsockname()[1]}", firmware=firmware)
    enc = HostEncoder()
    try:
        sim.sendto(enc.heartbeat(), ("127.0.0.1", fw.port))
        assert "HEARTBEAT" in _types_within(sim, 2.0, "HEARTBEAT")  # shaken hands
        os.kill(fw.proc.pid, signal.SIGSTOP)
        for _ in range(2000):
            stranger.sendto(bytes(64), ("127.0.0.1", fw.port))
        sim.sendto(frame(enc.mav.param_request_read_encode(FW_SYSID, FW_COMPID, b"", 0),
                         enc.mav), ("127.0.0.1", fw.port))
        os.kill(fw.proc.pid, signal.SIGCONT)
        assert "PARAM_VALUE" in _types_within(sim, 2.0, "PARAM_VALUE")
    finally:
        os.kill(fw.proc.pid, signal.SIGCONT)
        fw.stop()
        sim.close()
        stranger.close()


def _types_within(sock, seconds: float, wanted: str) -> list[str]:
    """The types of the messages that reach ``sock`` until one is ``wanted`` or ``seconds``
    have passed."""
    reader, got = mavlink.MAVLink(None), []
    end = time.monotonic() + seconds
    while wanted not in got and time.monotonic() < end:
        if select.select([sock], [], [], 0.1)[0]:
            got += [m.get_type() for m in reader.parse_buffer(sock.recv(65535)) or ()]
    return got


STRANGERS = 100


def _sockets(n: int = 3):
    """Sockets bound on loopback: for a port, a peer and a stranger."""
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
    return socks


@pytest.mark.parametrize("shared", [True, False])
def test_the_peer_is_heard_past_a_queue_of_strangers(monkeypatch, shared):
    """100 strangers' datagrams queued before the peer's one (fewer than a socket's default
    buffer holds, more than FOREIGN_READS): the first receive gives the peer's bytes and nothing
    else. With a port of its own for the peer (SO_REUSEPORT), it has read at most FOREIGN_READS
    of the strangers'; without (the option taken away), all of them. Every stranger's datagram
    read is counted and recorded by address."""
    if not shared:
        monkeypatch.delattr(socket, "SO_REUSEPORT", raising=False)
    bound, peer, stranger = _sockets()
    io = PeerSocket(bound, peer.getsockname(), RefusedSources())
    try:
        assert (io.conn is not None) == shared
        for i in range(STRANGERS):
            stranger.sendto(b"stranger %d" % i, bound.getsockname())
        peer.sendto(b"the peer", bound.getsockname())
        time.sleep(0.05)
        assert io.recv(1.0) == b"the peer"
        if shared:
            assert 0 < io.foreign <= FOREIGN_READS
        else:
            assert io.foreign == STRANGERS
        for _ in range(STRANGERS):
            if io.foreign == STRANGERS or io.recv(0.05) != b"":
                break
        assert io.foreign == STRANGERS
        (row,) = io.refused.as_list()
        assert (row["source"], row["count"], row["reason"]) == (
            f"127.0.0.1:{stranger.getsockname()[1]}", STRANGERS, "foreign_address")
        io.send(b"answer")
        assert peer.recvfrom(100) == (b"answer", bound.getsockname())
    finally:
        io.close()
        for s in (bound, peer, stranger):
            s.close()


def test_the_peer_is_heard_when_strangers_have_filled_the_port():
    """2000 strangers' datagrams, more than a socket's buffer holds, then the peer's one: with
    its own socket the peer's datagram is not among those the kernel drops."""
    bound, peer, stranger = _sockets()
    io = PeerSocket(bound, peer.getsockname(), RefusedSources())
    try:
        assert io.conn is not None
        for _ in range(2000):
            stranger.sendto(bytes(64), bound.getsockname())
        peer.sendto(b"the peer", bound.getsockname())
        assert io.recv(1.0) == b"the peer"
    finally:
        io.close()
        for s in (bound, peer, stranger):
            s.close()


def test_what_the_kernel_dropped_of_a_full_buffer_is_counted_by_socket():
    """2000 strangers' datagrams and 300 of the peer's, none read, more than either socket's
    buffer holds; then everything read. Each sender's datagrams are those read plus those the
    kernel dropped unread, on its own socket. The totals are what the test sent."""
    bound, peer, stranger = _sockets()
    io = PeerSocket(bound, peer.getsockname(), RefusedSources())
    try:
        if io.drops()["others"] is None:
            pytest.skip("the system does not say what it dropped (kernel_drops: not Linux)")
        for _ in range(2000):
            stranger.sendto(bytes(64), bound.getsockname())
        for _ in range(300):
            peer.sendto(b"p" * 64, bound.getsockname())
        heard = 0
        while chunk := io.recv(0.05):
            heard += len(chunk) // 64
        dropped = io.drops()
        assert dropped["others"] > 0 and dropped["peer"] > 0  # both buffers overflowed
        assert io.foreign + dropped["others"] == 2000
        assert heard + dropped["peer"] == 300
    finally:
        io.close()
        for s in (bound, peer, stranger):
            s.close()
    assert io.drops() == dropped  # as the sockets left them


def test_a_burst_the_bench_could_not_hold_is_counted_whole_in_run_json(tmp_path):
    """3000 datagrams from a stranger at once, in one step, to the bench's port: more than the
    socket holds unless the bench reads as they come. run.json's rejected counts those the bench
    read (foreign_address) and those the kernel dropped (foreign_dropped): 3000 in all, and the
    flood is named."""
    port = free_udp_port()
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger.bind(("127.0.0.1", 0))
    sent = [0]

    def burst(ep, reply):
        if ep.steps == 10 and not sent[0]:
            for _ in range(3000):
                stranger.sendto(bytes(64), ("127.0.0.1", port))
            sent[0] = 3000
    r = _flown_with(burst, port, tmp_path, stranger)
    timing = json.loads((r.run_dir / "run.json").read_text())["timing"]
    if timing["kernel_dropped"]["others"] is None:
        pytest.skip("the system does not say what it dropped (kernel_drops: not Linux)")
    # how many the bench read before the buffer filled depends on the threads' timing; that
    # each of the 3000 was read or dropped does not
    read = timing["rejected"].get("foreign_address", 0)
    dropped = timing["rejected"].get("foreign_dropped", 0)
    assert sent[0] == 3000 and read + dropped == 3000
    assert timing["kernel_dropped"]["others"] == dropped
    assert timing["flood"]["flooded"] and timing["flood"]["refused"] >= 3000


def test_the_port_stays_the_bench_s_alone():
    """The peer's socket shares the port; nobody else binds it (a second bench is refused)."""
    bound, peer = _sockets(2)
    io = PeerSocket(bound, peer.getsockname(), RefusedSources())
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        assert io.conn is not None and io.conn.getsockname() == bound.getsockname()
        with pytest.raises(OSError) as err:
            other.bind(bound.getsockname())
        assert err.value.errno == errno.EADDRINUSE
    finally:
        io.close()
        for s in (bound, peer, other):
            s.close()


def test_the_autopilot_s_port_hears_its_simulator_past_a_stranger_s_flood():
    """pil-fw's side: once locked to the simulator that shook hands, a stranger's queue of
    datagrams does not come before the simulator's next one."""
    port = UdpPort("127.0.0.1", 0)
    host, stranger = _sockets(2)
    try:
        host.sendto(b"handshake", port.address)
        assert port.recv(1.0) == b"handshake"
        port.lock()
        for i in range(STRANGERS):
            stranger.sendto(b"stranger %d" % i, port.address)
        host.sendto(b"step", port.address)
        time.sleep(0.05)
        assert port.recv(1.0) == b"step"
        assert port.refused_sender == stranger.getsockname()
        assert 0 < port.foreign <= FOREIGN_READS
        port.send(b"answer")
        assert host.recvfrom(100) == (b"answer", port.address)
    finally:
        port.close()
        for s in (host, stranger):
            s.close()


def _cells(table):
    columns = [list(c.cells) for c in table.columns]
    return list(zip(*columns))


def _full_motors(ep) -> bytes:
    return ep.mav.hil_actuator_controls_encode(ep.last_usec, [1.0] * 4 + [0.0] * 12, ARMED_MODE,
                                               LOCKSTEP).pack(ep.mav)


def _autopilot_hook(every_other: bool, full_motors: bool):
    """An autopilot that lets only every other step's answer through (``every_other``) and,
    with ``full_motors``, answers with the motors at full: a vehicle that climbs away from its
    reference. Its other replies (heartbeat, parameters) go as they are."""
    answered = [0]

    def hook(ep, reply):
        if ep.steps == answered[0]:  # not the answer to a new step
            return None
        answered[0] = ep.steps
        if every_other and ep.steps % 2:
            return b""  # this step's answer never comes: a missed deadline
        return _full_motors(ep) if full_motors else None
    return hook


def test_the_failsafe_trips_on_a_rate_of_misses_that_are_never_consecutive(tmp_path):
    with FakeAutopilot("udp", hook=_autopilot_hook(every_other=True, full_motors=False)) as ap:
        r = run(SC, RunOptions(link="udp", external=True, peer=ap.address, pace="realtime",
                               duration=4.0, max_miss_rate=0.4, out=tmp_path))
    assert r.status == "failed"
    assert "failsafe: " in r.reason and "of the last 25 answers missed their deadline" in r.reason
    assert r.timing["failsafe"]["consecutive_misses"] < 25
    info = json.loads((r.run_dir / "run.json").read_text())
    c = read_steps(r.run_dir)
    assert info["rows"] == len(c["t"]) == r.timing["failsafe"]["step"] + 1
    assert [c[m][-1] for m in ("m0", "m1", "m2", "m3", "armed")] == [0.0] * 5


@pytest.mark.parametrize("late", [True, False])
def test_a_vehicle_lost_while_the_link_is_late_ends_with_the_link_as_its_reason(tmp_path, late):
    """Full motors climb the vehicle away from its reference. With every other answer missing
    (a failsafe rate set too high to trip) the run ends "failed", the link named as the cause;
    with every answer on time the same loss is the plant's, "diverged"."""
    with FakeAutopilot("udp", hook=_autopilot_hook(every_other=late, full_motors=True)) as ap:
        r = run(SC, RunOptions(link="udp", external=True, peer=ap.address, pace="realtime",
                               duration=8.0, max_miss_rate=0.95, out=tmp_path))
    assert "the vehicle lost its reference" in r.reason, r.reason
    if late:
        assert r.status == "failed" and r.reason.startswith("the link was late: ")
    else:
        assert r.status == "diverged" and "link" not in r.reason
