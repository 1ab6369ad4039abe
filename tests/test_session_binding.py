"""A recorded session cannot drive a new one (issue 24.1): a relay that only plays back the
autopilot's frames of an earlier run, with no autopilot behind it, is refused and counted as a
replay, whatever the new run's seed and trajectory; a genuine second run with the same key flies.

Two locks, each tested alone: the signing timestamps both sides keep beside the key (a frame
not newer than one accepted in an earlier session is refused as ``replayed``), and the time base
the bench draws per run (an answer to a step this session never sent is refused as
``replayed_session``, with or without signing)."""

import json
import select
import shutil
import socket

import pytest
from fake_autopilot import FIRMWARES, PilFw, Relay, autopilot_frames, pil_fw_program
from pymavlink import mavutil

from mavhil.contract import FW_SYSID, HOST_SYSID, TIME_BASE_MAX, TIME_BASE_MIN
from mavhil.signing import SigningStamps, load_key, new_key
from pil_bench.bench import RunOptions, run
from pil_bench.recorder import read_steps
from pil_bench.scenario import load_scenario

SC2 = load_scenario("scenario2")
SC1 = load_scenario("scenario1")  # another trajectory (the waypoint spline, not the eight)


def _key(folder):
    folder.mkdir(exist_ok=True)
    path = folder / "link.key"
    path.write_text(new_key() + "\n")
    return path


@pytest.fixture(scope="module", params=FIRMWARES)
def recorded(tmp_path_factory, request):
    """A genuine signed run (the loopback autopilot over UDP: pil-fw in Python, then in C) and
    the key it flew with."""
    pil_fw_program(request.param)  # skipped (failed under CI=true) without the C toolchain
    root = tmp_path_factory.mktemp("recorded")
    key = _key(root / "keys")
    r = run(SC2, RunOptions(link="udp", duration=2.0, out=root / "runs", signing_key=key,
                            firmware=request.param))
    assert r.status == "completed", r.reason
    return r, key


def test_both_sides_keep_their_signing_timestamps_beside_the_key(recorded):
    r, key = recorded
    raw = load_key(str(key))
    for own, peer in ((HOST_SYSID, FW_SYSID), (FW_SYSID, HOST_SYSID)):
        stamps = SigningStamps(str(key), raw, own)
        assert stamps.path.parent == key.parent and stamps.path.is_file()
        mine, streams = stamps.load()
        # each side holds the last timestamp it accepted from the other: the tlog's last frame
        # of the other's (a signature's timestamp is its bytes -12..-6, little-endian)
        sent = [f for t, f in autopilot_frames(r.run_dir)] if peer == FW_SYSID else None
        if sent:
            assert streams[(0, FW_SYSID, 1)] == int.from_bytes(sent[-1][-12:-6], "little")
        assert (0, peer, 1) in streams and mine > 0
    assert raw.hex() not in (key.parent / f"{key.name}.{HOST_SYSID}.stamps").read_text()


def test_a_recorded_signed_session_replayed_to_a_new_bench_is_refused_as_replayed(recorded,
                                                                                 tmp_path):
    """Another seed and another trajectory; the relay answers every step it is asked with the
    recording. The bench's stamps (kept from the recorded run) refuse every frame of it."""
    r, key = recorded
    with Relay(autopilot_frames(r.run_dir)) as relay:
        new = run(SC1, RunOptions(link="udp", external=True, peer=relay.address, seed=99,
                                  duration=2.0, out=tmp_path, signing_key=key,
                                  handshake_timeout=1.0, answer_timeout=0.05, retries=2))
    assert relay.sent > 0
    assert new.status == "failed" and "signed frames replayed" in new.reason, new.reason
    assert new.timing["rejected"]["replayed"] > 0 and new.timing["steps_flown"] == 0
    info = json.loads((new.run_dir / "run.json").read_text())
    assert info["status"] == "failed" and info["rows"] == 0 == len(read_steps(new.run_dir)["t"])
    refused = [s for s in info["timing"]["refused_sources"] if s["reason"] == "replayed"]
    assert refused and refused[0]["sysid"] == FW_SYSID and refused[0]["count"] > 0


def _host_frames_raw(run_dir) -> list[bytes]:
    """The bench's frames of a run, byte for byte (read without the key)."""
    log = mavutil.mavlink_connection(str(run_dir / "mavlink.tlog"), dialect="common")
    out = []
    while (msg := log.recv_match()) is not None:
        if msg.get_srcSystem() == HOST_SYSID and msg.get_type() != "BAD_DATA":
            out.append(bytes(msg.get_msgbuf()))
    return out


@pytest.mark.parametrize("kept", [True, False])
def test_the_bench_s_recorded_frames_replayed_to_an_autopilot_are_refused_as_replayed(
        recorded, tmp_path, kept):
    """The other direction: the bench's signed frames of the recorded run played to a new
    pil-fw of the same firmware and key. With the timestamps it kept beside the key, every one
    is refused as replayed and nothing is answered; the same key in a folder without them
    (kept=False) accepts the recording, which is what the stamps are for."""
    r, key = recorded
    if not kept:
        fresh = tmp_path / "fresh" / "link.key"
        fresh.parent.mkdir()
        shutil.copy(key, fresh)
        key = fresh
    frames = _host_frames_raw(r.run_dir)
    firmware = json.loads((r.run_dir / "run.json").read_text())["firmware"]["impl"]
    fw = PilFw(tmp_path, "--signing-key", str(key),
               firmware={"python": "python", "c-host": "c"}[firmware])
    relay = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    relay.bind(("127.0.0.1", 0))
    answered = []
    try:
        for f in frames[:40]:  # the handshake, the parameters, the first steps
            relay.sendto(f, ("127.0.0.1", fw.port))
            if select.select([relay], [], [], 0.05)[0]:
                answered.append(relay.recv(65535))
    finally:
        err = fw.stop()
        relay.close()
    summary = err.strip().splitlines()[-1]
    if kept:
        assert answered == [] and summary.endswith("rejected: replayed 40"), summary
    else:
        assert answered and "replayed" not in summary, summary


@pytest.mark.parametrize("signed", [True, False])
def test_answers_to_another_sessions_steps_are_refused_by_the_time_base(tmp_path, signed):
    """Without the stamps (a bench on another machine, or no signing at all) the recording's
    heartbeats and parameters are taken, but its answers are to steps of another time base:
    refused and counted, and the run ends without flying a step on them."""
    key = _key(tmp_path / "a") if signed else None
    first = run(SC2, RunOptions(link="udp", duration=2.0, out=tmp_path / "a", signing_key=key))
    assert first.status == "completed", first.reason
    fresh = None
    if signed:  # the same key, copied to a folder without stamps
        fresh = tmp_path / "b" / "link.key"
        fresh.parent.mkdir()
        shutil.copy(key, fresh)
    with Relay(autopilot_frames(first.run_dir)) as relay:
        new = run(SC1, RunOptions(link="udp", external=True, peer=relay.address, seed=99,
                                  duration=2.0, out=tmp_path / "runs", signing_key=fresh,
                                  handshake_timeout=1.0, answer_timeout=0.05, retries=2))
    assert new.status == "failed", new.reason
    assert "did not answer step t=0.000 s" in new.reason
    assert "answers to steps this session never sent" in new.reason
    assert new.timing["rejected"]["replayed_session"] > 0 and new.timing["steps_flown"] == 0
    info = json.loads((new.run_dir / "run.json").read_text())
    assert info["controller"]["reported"]["identity"]["controller"] == "fcs1"  # taken: replayed
    assert info["rows"] == 0


def test_a_genuine_second_run_with_the_same_key_flies(recorded, tmp_path):
    _, key = recorded
    for link in ("udp", "inproc"):
        again = run(SC2, RunOptions(link=link, duration=2.0, out=tmp_path, signing_key=key))
        assert again.status == "completed", again.reason
        assert again.timing["rejected"] == {} and again.timing["autopilot"]["rejected"] == {}


def test_each_run_draws_its_own_time_base_and_the_rows_stay_the_same(tmp_path):
    """The time base changes what travels (time_usec), not what is flown: two runs of one seed
    give the same rows under different time bases, each in the contract's range."""
    a = run(SC2, RunOptions(link="inproc", duration=1.0, out=tmp_path))
    b = run(SC2, RunOptions(link="inproc", duration=1.0, out=tmp_path))
    ta, tb = (json.loads((r.run_dir / "run.json").read_text())["link"]["time_base_usec"]
              for r in (a, b))
    assert ta != tb and all(TIME_BASE_MIN <= t < TIME_BASE_MAX for t in (ta, tb))
    ra, rb = read_steps(a.run_dir), read_steps(b.run_dir)
    assert all((ra[c] == rb[c]).all() for c in ("x", "y", "z", "m0", "m1", "m2", "m3"))
    sensors = [m for m in _host_frames(a.run_dir) if m.get_type() == "HIL_SENSOR"]
    # step k carries T0 + round(k 1e6 / rate): 40 000 us apart at 25 Hz, from T0
    assert [m.time_usec - ta for m in sensors[:3]] == [0, 40_000, 80_000]


def _host_frames(run_dir):
    log = mavutil.mavlink_connection(str(run_dir / "mavlink.tlog"), dialect="common")
    out = []
    while (msg := log.recv_match()) is not None:
        if msg.get_srcSystem() == HOST_SYSID:
            out.append(msg)
    return out
