"""Who an external pil-fw hears (issue 24.6, 24.7, 24.9): the first to say HEARTBEAT owns an
unpinned pil-fw, so ``pil-fw --peer HOST:PORT`` pins it to one simulator from the start; a
simulator it does not hear is told it is locked, and the bench's error says so; ``--peer`` takes a
name (resolved once); every refused source is recorded with its address, ids, count and first
time, on both sides."""

import select
import socket
import subprocess
import sys
from datetime import datetime

import pytest
from fake_autopilot import (
    FIRMWARES,
    FakeAutopilot,
    PilFw,
    airframe_file,
    free_udp_port,
    pil_fw_program,
)

from mavhil import mavlink
from mavhil.contract import HOST_SYSID, LOCKED_TEXT
from mavhil.params import char_field
from pil_bench.bench import RunOptions, run
from pil_bench.hil import HostEncoder
from pil_bench.link.base import FirmwareSpec
from pil_bench.link.udp import UdpLink
from pil_bench.scenario import load_scenario

SC = load_scenario("scenario2")


def _say_hello(sock, port) -> list:
    """A HEARTBEAT to pil-fw from ``sock``; the messages that come back within 1.5 s."""
    sock.sendto(HostEncoder().heartbeat(), ("127.0.0.1", port))
    reader = mavlink.MAVLink(None)
    got = []
    if select.select([sock], [], [], 1.5)[0]:
        got = reader.parse_buffer(sock.recvfrom(65535)[0]) or []
    return got


@pytest.fixture
def stranger():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    yield s
    s.close()


@pytest.mark.parametrize("firmware", FIRMWARES)
def test_a_pinned_pil_fw_hears_only_its_simulator_and_records_the_stranger(tmp_path, stranger,
                                                                          firmware):
    port = free_udp_port()
    fw = PilFw(tmp_path, "--peer", f"localhost:{port}", firmware=firmware)  # a name: resolved
    # once, by pil-fw
    try:
        answer = _say_hello(stranger, fw.port)  # the stranger says HEARTBEAT first
        assert [m.get_type() for m in answer] == ["STATUSTEXT"]
        assert char_field(answer[0].text) == LOCKED_TEXT
        r = run(SC, RunOptions(link="udp", external=True, peer=fw.address,
                               bind=f"127.0.0.1:{port}", duration=2.0, out=tmp_path))
    finally:
        err = fw.stop()
    assert r.status == "completed", r.reason
    (row,) = [s for s in fw.sources(err) if s["reason"] == "foreign_address"]
    assert row["source"] == f"127.0.0.1:{stranger.getsockname()[1]}"
    assert (row["sysid"], row["compid"]) == (HOST_SYSID, 1) and row["count"] == 1
    datetime.fromisoformat(row["first"])


@pytest.mark.parametrize("firmware", FIRMWARES)
def test_the_bench_is_told_when_the_autopilot_is_locked_to_another_simulator(tmp_path,
                                                                             stranger, firmware):
    fw = PilFw(tmp_path, firmware=firmware)  # not pinned: the first HEARTBEAT owns it
    try:
        answer = _say_hello(stranger, fw.port)
        assert [m.get_type() for m in answer] == ["HEARTBEAT"]  # the stranger shook hands
        r = run(SC, RunOptions(link="udp", external=True, peer=fw.address, duration=2.0,
                               out=tmp_path, handshake_timeout=5.0))
    finally:
        fw.stop()
    assert r.status == "failed"
    assert f"the autopilot on udp {fw.address} is locked to another simulator" in r.reason
    assert "nothing at all was received" not in r.reason


@pytest.mark.parametrize("firmware", FIRMWARES)
def test_the_pil_fw_the_bench_starts_is_pinned_to_the_bench_from_the_start(tmp_path, stranger,
                                                                         firmware):
    """The bench starts pil-fw over UDP on a port a stranger can find (/proc/net/udp): a
    stranger saying HEARTBEAT to it before the bench does is told it is locked, and has not
    shaken hands (an unpinned pil-fw would answer it with its HEARTBEAT and be its own)."""
    link = UdpLink()
    link.open(FirmwareSpec(airframe={}, airframe_file=airframe_file(tmp_path),
                           controller="fcs1", rate=25.0, program=tuple(pil_fw_program(firmware))))
    try:
        answer = _say_hello(stranger, link.peer[1])
    finally:
        link.close()
    assert [m.get_type() for m in answer] == ["STATUSTEXT"]
    assert char_field(answer[0].text) == LOCKED_TEXT


def test_a_peer_given_by_name_is_heard(tmp_path):
    with FakeAutopilot("udp") as ap:
        port = ap.address.rsplit(":", 1)[1]
        r = run(SC, RunOptions(link="udp", external=True, peer=f"localhost:{port}",
                               duration=2.0, out=tmp_path))
    assert r.status == "completed", r.reason
    assert r.timing["rejected"] == {} and r.timing["refused_sources"] == []


@pytest.mark.parametrize("firmware", FIRMWARES)
@pytest.mark.parametrize(("peer", "why"), [
    ("no-such-host.invalid:14560", "--peer cannot resolve 'no-such-host.invalid' to an IPv4 "
                                   "address"),
    ("localhost", "--peer must be HOST:PORT, got 'localhost'"),
    ("127.0.0.1:0", "--peer must be HOST:PORT, got '127.0.0.1:0'")])
def test_pil_fw_refuses_a_peer_it_cannot_pin_in_one_line(tmp_path, firmware, peer, why):
    from fake_autopilot import airframe_file, pil_fw_program

    out = subprocess.run([*pil_fw_program(firmware), "--port", "0", "--airframe",
                          airframe_file(tmp_path), "--peer", peer], capture_output=True,
                         text=True, timeout=30)
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.startswith(f"pil-fw: {why}") and len(out.stderr.splitlines()) == 1


def test_an_unknown_peer_name_is_refused_in_one_line(tmp_path):
    out = subprocess.run([sys.executable, "-m", "pil_bench.cli", "scenario2", "--link", "udp",
                          "--external", "--peer", "no-such-host.invalid:14560", "--quiet",
                          "--out", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "--peer: cannot resolve 'no-such-host.invalid'" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and not any(tmp_path.iterdir())
