"""Who may steer the autopilot and feed the bench: loopback by default; after the handshake only
the peer's address and system/component id; with a signing key, only messages signed with it.
Every refusal is counted and recorded in run.json's timing."""

import json
import secrets
import socket
import time
from datetime import datetime

import numpy as np
import pytest
from fake_autopilot import FakeAutopilot, endpoint
from pymavlink.dialects.v20 import common as mavlink

from firmware_stub.main import build_parser as fw_parser
from mavhil.contract import FW_SYSID
from mavhil.ports import UdpPort
from mavhil.signing import load_key, new_key
from pil_bench.bench import COLUMNS_TIMING, RunOptions, run
from pil_bench.cli import build_parser
from pil_bench.errors import ConfigError
from pil_bench.hil import HostEncoder
from pil_bench.link.udp import UdpLink
from pil_bench.recorder import read_steps
from pil_bench.scenario import load_scenario

SC = load_scenario("scenario2")
DURATION = 4.0


def _key(tmp_path, name="link.key"):
    path = tmp_path / name
    path.write_text(new_key() + "\n")
    return path


def _rows(result):
    c = read_steps(result.run_dir)
    return {n: v for n, v in c.items() if n not in COLUMNS_TIMING}


def _same(a, b):
    ra, rb = _rows(a), _rows(b)
    return [n for n in ra if not np.array_equal(ra[n], rb[n], equal_nan=True)]


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    return run(SC, RunOptions(link="inproc", duration=DURATION,
                              out=tmp_path_factory.mktemp("clean")))


def test_udp_binds_loopback_unless_told_otherwise():
    assert UdpLink().bind == "127.0.0.1"
    assert build_parser().parse_args(["scenario1"]).bind is None  # RunOptions' default, then
    assert RunOptions().bind == "127.0.0.1"
    assert fw_parser().parse_args(["--airframe", "x"]).bind == "127.0.0.1"


def test_autopilot_hears_only_the_address_that_shook_hands():
    ep, port = endpoint(), UdpPort("127.0.0.1", 0)
    host, intruder = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    try:
        enc = HostEncoder()
        host.sendto(enc.heartbeat(), port.address)
        data = port.recv(1.0)
        assert ep.receive(data) and ep.peer == (250, 1)
        port.lock()
        # the intruder speaks the simulator's ids, from another address
        intruder.sendto(enc.heartbeat() + enc.origin(1.0, 2.0, 3.0), port.address)
        time.sleep(0.05)
        assert port.recv(0.2) == b"" and port.foreign == 1
        assert not ep.estimator.has_origin
    finally:
        for s in (host, intruder):
            s.close()
        port.close()


def test_autopilot_refuses_other_system_ids_after_the_handshake():
    ep = endpoint()
    ep.receive(HostEncoder().heartbeat())
    other = mavlink.MAVLink(None, srcSystem=251, srcComponent=1)
    ep.receive(other.set_gps_global_origin_encode(FW_SYSID, 1, 2, 3).pack(other))
    assert ep.rejected == {"foreign_id": 1} and not ep.estimator.has_origin


def test_host_drops_datagrams_from_another_address(clean, tmp_path):
    """A forged answer (motors full) from another socket to the bench's port changes nothing;
    run.json names that socket, the ids it claimed, how many and when the first came (the
    address filter is not authentication: this record is what shows the attempt)."""
    forger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    forger.bind(("127.0.0.1", 0))
    where = f"127.0.0.1:{forger.getsockname()[1]}"
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    forged = []

    def spoof(ep, reply):
        if ap.host_addr is not None and ep.last_usec >= 0:
            forger.sendto(mav.hil_actuator_controls_encode(ep.last_usec, [1.0] * 16, 0, 0)
                          .pack(mav), ap.host_addr)
            forged.append(1)
        return None
    try:
        with FakeAutopilot("udp", hook=spoof) as ap:
            r = run(SC, RunOptions(link="udp", external=True, peer=ap.address,
                                   duration=DURATION, out=tmp_path))
    finally:
        forger.close()
    assert r.status == "completed", r.reason
    assert r.timing["rejected"]["foreign_address"] > 0 and forged
    assert _same(clean, r) == []
    info = json.loads((r.run_dir / "run.json").read_text())
    (row,) = info["timing"]["refused_sources"]
    assert (row["source"], row["sysid"], row["compid"], row["reason"]) == (
        where, 1, 1, "foreign_address")
    assert 0 < row["count"] <= len(forged)
    assert datetime.fromisoformat(row["first"]) <= datetime.fromisoformat(info["finished"])


@pytest.mark.parametrize("link", ["inproc", "udp", "serial"])
def test_signed_run_flies_like_an_unsigned_one(clean, tmp_path, link):
    r = run(SC, RunOptions(link=link, duration=DURATION, out=tmp_path,
                           signing_key=_key(tmp_path)))
    assert r.status == "completed", r.reason
    assert _same(clean, r) == []
    info = json.loads((r.run_dir / "run.json").read_text())
    assert info["link"]["signing"] is True
    assert (r.run_dir / "mavlink.tlog").read_bytes().count(b"\xfd") > 0
    key_text = (tmp_path / "link.key").read_text().strip()
    for f in r.run_dir.iterdir():  # the key itself is written nowhere in the run folder
        assert key_text not in f.read_text(errors="replace")


def test_signed_realtime_run_refuses_nothing_of_its_own(tmp_path):
    """Over seconds of wall-clock time heartbeats interleave with the steps; every frame either
    side sends is newer than the last, so nothing of the pair's own is taken for a replay (the
    heartbeat once went first in a bundle packed before it, and the step was refused). What is
    asserted is what each side refused, never how late the wall clock let an answer be."""
    r = run(SC, RunOptions(link="udp", pace="realtime", duration=3.0, out=tmp_path,
                           signing_key=_key(tmp_path)))
    assert r.status == "completed", r.reason
    assert r.timing["rejected"] == {}
    log = (r.run_dir / "firmware.log").read_text().strip().splitlines()
    assert log[-1].endswith("rejected: none"), log[-1]
    ap = json.loads((r.run_dir / "run.json").read_text())["timing"]["autopilot"]
    assert ap["rejected"] == {} and ap["steps"] == 75


def test_signed_lockstep_survives_faults(clean, tmp_path):
    """Re-sent steps and answers are signed afresh; replayed frames are refused and counted."""
    r = run(SC, RunOptions(link="udp", duration=DURATION, out=tmp_path,
                           signing_key=_key(tmp_path), answer_timeout=0.02, retries=30,
                           faults=dict(loss=0.1, duplicate=0.1, reorder=0.1)))
    assert r.status == "completed", r.reason
    assert _same(clean, r) == []
    assert r.timing["rejected"].get("replayed", 0) > 0
    ap = r.timing["autopilot"]  # the autopilot's side, from pil-fw's summary in firmware.log
    assert ap["steps"] == 100 and ap["answered_again"] > 0 and ap["rejected"]["replayed"] > 0


def test_autopilot_with_another_key_is_refused(tmp_path):
    with FakeAutopilot("udp", key=load_key(str(_key(tmp_path, "theirs.key")))) as ap:
        r = run(SC, RunOptions(link="udp", external=True, peer=ap.address, out=tmp_path,
                               handshake_timeout=1.0, signing_key=_key(tmp_path)))
    assert r.status == "failed"  # each refuses the other's heartbeat: silence, said so
    assert "no HEARTBEAT from the autopilot within 1 s" in r.reason
    assert ap.ep.rejected["bad_signature"] > 0 and ap.ep.peer is None


def test_unsigned_autopilot_is_refused_by_a_signing_bench(tmp_path):
    with FakeAutopilot("udp") as ap:
        r = run(SC, RunOptions(link="udp", external=True, peer=ap.address, out=tmp_path,
                               handshake_timeout=1.0, signing_key=_key(tmp_path)))
    assert r.status == "failed" and "unsigned frames" in r.reason
    assert r.timing["rejected"]["unsigned"] > 0


def test_forged_unsigned_and_wrongly_signed_answers_are_refused_mid_run(clean, tmp_path):
    key_path = _key(tmp_path)
    plain = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    wrong = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    from mavhil.signing import enable
    enable(wrong, secrets.token_bytes(32))

    def forge(ep, reply):
        if not reply:
            return None
        bad = [m.hil_actuator_controls_encode(max(ep.last_usec, 0), [1.0] * 16, 0, 0).pack(m)
               for m in (plain, wrong)]
        return bad[0] + bad[1] + reply  # the forgeries first: they would win if heard
    with FakeAutopilot("udp", key=load_key(str(key_path)), hook=forge) as ap:
        r = run(SC, RunOptions(link="udp", external=True, peer=ap.address, duration=DURATION,
                               out=tmp_path, signing_key=key_path))
    assert r.status == "completed", r.reason
    assert _same(clean, r) == []
    rej = r.timing["rejected"]
    assert rej["unsigned"] >= r.timing["steps_flown"] and rej["bad_signature"] >= \
        r.timing["steps_flown"]


def test_a_forged_far_future_timestamp_does_not_lock_the_autopilot_out(clean, tmp_path):
    """A frame with a wrong signature must not move the replay clock of the sender it claims."""
    key_path = _key(tmp_path)
    from mavhil.signing import enable
    liar = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    enable(liar, secrets.token_bytes(32))
    liar.signing.timestamp = 2 ** 47  # years ahead

    def forge(ep, reply):
        return liar.heartbeat_encode(2, 0, 0, 0, 0).pack(liar) + reply if reply else None
    with FakeAutopilot("udp", key=load_key(str(key_path)), hook=forge) as ap:
        r = run(SC, RunOptions(link="udp", external=True, peer=ap.address, duration=DURATION,
                               out=tmp_path, signing_key=key_path, answer_timeout=0.2))
    assert r.status == "completed", r.reason
    assert _same(clean, r) == [] and r.timing["rejected"]["bad_signature"] > 0


def test_signed_autopilot_refuses_unsigned_steps():
    key = secrets.token_bytes(32)
    ep = endpoint(key=key)
    enc = HostEncoder()
    assert ep.receive(enc.heartbeat()) == b"" and ep.peer is None
    assert ep.rejected == {"unsigned": 1}


@pytest.mark.parametrize("text,reason", [
    ("abc", "must hold 32 bytes as 64 hexadecimal digits"),
    ("zz" * 32, "must hold 32 bytes"),
    ("00" * 31, "must hold 32 bytes"),
])
def test_bad_key_files_are_refused_before_anything_runs(tmp_path, text, reason):
    path = tmp_path / "bad.key"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        run(SC, RunOptions(link="inproc", duration=1.0, out=tmp_path / "runs",
                           signing_key=path))
    assert info.value.key == "--signing-key" and reason in info.value.reason
    assert not (tmp_path / "runs").exists()
