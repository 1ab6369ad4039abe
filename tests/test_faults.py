"""Faults of the link and of the peer: the run either survives them (lockstep: the same rows as
a clean run; realtime: counted misses, the last command held) or ends with a one-line reason,
a non-zero exit and a complete run folder. Short runs of scenario 2 with FCS1 at 25 Hz."""

import json
import os
import re
import signal
import socket
import subprocess
import sys

import numpy as np
import pytest
from fake_autopilot import (
    FakeAutopilot,
    airframe_file,
    autopilots_of,
    free_udp_port,
    mavlink1_heartbeat,
)

from pil_bench.bench import COLUMNS_TIMING, RunOptions, run
from pil_bench.errors import ConfigError
from pil_bench.link.faults import Faults, FaultyLink
from pil_bench.link.inproc import InprocLink
from pil_bench.recorder import read_steps
from pil_bench.scenario import load_scenario

SC = load_scenario("scenario2")
LOSSY = dict(loss=0.15, duplicate=0.1, reorder=0.1, delay_ms=1.0, jitter_ms=1.0)
# Lockstep under faults: re-send after 20 ms (loopback answers in well under 1 ms), up to 30 times.
FAST = dict(answer_timeout=0.02, retries=30)


def _same_rows(a, b):
    ca, cb = read_steps(a.run_dir), read_steps(b.run_dir)
    return [n for n in ca if n not in COLUMNS_TIMING
            and not np.array_equal(ca[n], cb[n], equal_nan=True)]


def _folder_says(result, status, words):
    info = json.loads((result.run_dir / "run.json").read_text())
    assert info["status"] == status and words in info["reason"], info["reason"]
    folder = result.run_dir
    assert (folder / "steps.parquet").is_file() and not (folder / "steps.bin").exists()
    return info


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    return run(SC, RunOptions(link="inproc", duration=6.0, out=tmp_path_factory.mktemp("clean")))


@pytest.mark.parametrize("link", ["inproc", "udp", "serial"])
def test_lockstep_survives_loss_duplication_reordering_delay_with_the_same_rows(clean, tmp_path,
                                                                               link):
    r = run(SC, RunOptions(link=link, duration=6.0, out=tmp_path, faults=LOSSY, **FAST))
    assert r.status == "completed", r.reason
    assert _same_rows(clean, r) == []  # re-sent steps are answered once: nothing diverges
    f = r.timing["faults"]
    assert f["up"]["lost"] > 0 and f["down"]["lost"] > 0 and f["up"]["reordered"] > 0
    assert r.timing["retries"] > 0
    c = read_steps(r.run_dir)
    assert c["retries"].sum() == r.timing["retries"]
    info = json.loads((r.run_dir / "run.json").read_text())
    assert info["link"]["faults"]["loss"] == 0.15


def test_an_answer_whose_internals_the_link_lost_is_asked_for_again(clean, tmp_path,
                                                                     monkeypatch):
    """A link that splits an answer and loses its DEBUG_FLOAT_ARRAY (a serial read cut between
    two frames, the first part lost) but delivers its HIL_ACTUATOR_CONTROLS: lockstep asks for
    the step again and logs the internals the autopilot computed, so the rows are the clean
    run's, internals included; a step asked for again is counted as a retry."""
    from mavhil import mavlink
    from pil_bench.link.inproc import InprocLink

    recv = InprocLink.recv
    seen: list = []  # the steps whose answer was delivered, in order
    cut: list = []

    def lossy(self, timeout):
        data = recv(self, timeout)
        msgs = mavlink.MAVLink(None).parse_buffer(data) or []
        step = next((m.time_usec for m in msgs if m.get_type() == "HIL_ACTUATOR_CONTROLS"), None)
        if step is None:
            return data
        seen.append(step)
        if len(seen) % 20 or len(cut) == 3:
            return data
        cut.append(step)  # every 20th answer until three: its internals lost
        return b"".join(bytes(m.get_msgbuf()) for m in msgs
                        if m.get_type() != "DEBUG_FLOAT_ARRAY")

    monkeypatch.setattr(InprocLink, "recv", lossy)
    r = run(SC, RunOptions(link="inproc", duration=6.0, out=tmp_path, answer_timeout=0.02))
    assert r.status == "completed", r.reason
    assert len(cut) == 3 and r.timing["retries"] == 3
    assert _same_rows(clean, r) == []
    assert np.isfinite(read_steps(r.run_dir)["fcs_vel_sp_x"]).all()


def test_serial_corruption_is_caught_by_the_crc_and_the_vehicle_still_tracks(tmp_path):
    r = run(SC, RunOptions(link="serial", duration=20.0, out=tmp_path, faults={"corrupt": 2e-4},
                           **FAST))
    assert r.status == "completed", r.reason
    assert r.timing["faults"]["up"]["corrupted_bytes"] + \
        r.timing["faults"]["down"]["corrupted_bytes"] > 0
    assert r.timing["rejected"] and r.timing["retries"] > 0
    c = read_steps(r.run_dir)
    s = c["t"] > 10.0  # the e2e bounds of FCS1 on scenario 2 hold
    for axis, bound in (("x", 0.3), ("y", 0.3), ("z", 0.1)):
        assert np.sqrt(np.mean((c[axis][s] - c[f"ref_{axis}"][s]) ** 2)) < bound, axis


def test_faults_are_reproducible_from_the_seed():
    def decisions(seed):
        link = FaultyLink(InprocLink(), Faults(loss=0.3, duplicate=0.2, reorder=0.2, corrupt=0.01),
                          seed)
        for i in range(200):
            link.up.push(bytes([i]) * 50, 0.0)
        return link.counts(), [d for _, _, d in sorted(link.up.queue)]
    assert decisions(7) == decisions(7)
    assert decisions(7) != decisions(8)


def test_realtime_loss_is_counted_as_misses_and_the_last_command_holds(tmp_path):
    # the failsafe kept out of it (the rate of misses a loaded machine adds is not the point)
    r = run(SC, RunOptions(link="inproc", pace="realtime", duration=4.0, out=tmp_path,
                           faults={"loss": 0.2}, max_misses=1_000_000, max_miss_rate=1.0))
    assert r.status == "completed", r.reason
    c = read_steps(r.run_dir)
    missed = np.flatnonzero(c["missed"] == 1)
    assert r.timing["misses"] == len(missed) > 0
    for k in missed[missed > 0]:
        for m in ("m0", "m1", "m2", "m3"):
            assert c[m][k] == c[m][k - 1]


def test_realtime_failsafe_trips_on_consecutive_misses_motors_to_idle(tmp_path):
    with FakeAutopilot("udp", silent_after=30) as ap:
        r = run(SC, RunOptions(link="udp", external=True, peer=ap.address, pace="realtime",
                               duration=10.0, max_misses=5, out=tmp_path))
    assert r.status == "failed"
    _folder_says(r, "failed", "failsafe: 5 consecutive deadline misses")
    c = read_steps(r.run_dir)
    assert len(c["t"]) == r.timing["failsafe"]["step"] + 1 < 250
    assert [c[m][-1] for m in ("m0", "m1", "m2", "m3", "armed")] == [0.0] * 5
    assert c["m0"][-2] > 0.0  # until then the last command held


def test_lockstep_silent_peer_ends_after_the_stated_retries(tmp_path):
    with FakeAutopilot("udp", silent_after=20) as ap:
        r = run(SC, RunOptions(link="udp", external=True, peer=ap.address, out=tmp_path,
                               answer_timeout=0.05, retries=3))
    _folder_says(r, "failed", "did not answer step t=0.800 s within 0.05 s, 3 retries")
    assert r.timing["retries"] == 3 and r.timing["steps_flown"] == 20


@pytest.mark.parametrize("link", ["udp", "serial"])
@pytest.mark.parametrize("pace", ["lockstep", "realtime"])
def test_firmware_killed_mid_run_is_reported_and_the_folder_is_complete(tmp_path, link, pace):
    def kill(done, total):
        if done > 50:
            for pid in autopilots_of(os.getpid()):
                os.kill(pid, signal.SIGKILL)
    r = run(SC, RunOptions(link=link, pace=pace, duration=6.0 if pace == "realtime" else 20.0,
                           out=tmp_path, progress=kill))
    info = _folder_says(r, "failed", "the loopback firmware exited during the run "
                                     "(killed by signal 9)")
    assert 50 < info["rows"] == len(read_steps(r.run_dir)["t"])


def test_serial_device_vanishing_is_reported(tmp_path):
    with FakeAutopilot("pty", cut_after=40) as ap:
        r = run(SC, RunOptions(link="serial", external=True, device=ap.address, out=tmp_path,
                               answer_timeout=0.2, retries=2))
    info = _folder_says(r, "failed", f"serial port {ap.address} failed or went away")
    assert info["rows"] == 40


def test_garbage_on_the_line_is_skipped_and_counted(clean, tmp_path):
    rng = np.random.default_rng(0)

    def noisy(ep, reply):
        return rng.bytes(40) + reply + rng.bytes(40) if reply else reply
    with FakeAutopilot("udp", hook=noisy) as ap:
        r = run(SC, RunOptions(link="udp", external=True, peer=ap.address, duration=6.0,
                               out=tmp_path, **FAST))
    assert r.status == "completed", r.reason
    assert r.timing["rejected"]["garbage_bytes"] > 1000
    # the flight is the same; only the optional internals of a step whose DEBUG_FLOAT_ARRAY the
    # garbage swallowed are missing (NaN)
    assert [n for n in _same_rows(clean, r) if not n.startswith("fcs_")] == []


def test_a_mavlink1_peer_is_refused_with_a_clear_reason(tmp_path):
    with FakeAutopilot("udp", hook=lambda ep, reply: mavlink1_heartbeat()) as ap:
        r = run(SC, RunOptions(link="udp", external=True, peer=ap.address, out=tmp_path,
                               handshake_timeout=1.0))
    _folder_says(r, "failed", "MAVLink 1 frames (the bench speaks MAVLink 2)")


def test_another_dialect_is_refused_with_a_clear_reason(tmp_path):
    from pymavlink.dialects.v20 import ardupilotmega as apm

    mav = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    frame = mav.ahrs_encode(0, 0, 0, 0, 0, 0, 0).pack(mav)  # not in the common dialect
    with FakeAutopilot("udp", hook=lambda ep, reply: frame) as ap:
        r = run(SC, RunOptions(link="udp", external=True, peer=ap.address, out=tmp_path,
                               handshake_timeout=1.0))
    _folder_says(r, "failed", "frames of an unknown message (another dialect?)")


def test_an_external_udp_peer_where_nothing_listens_is_named_so(tmp_path):
    """--peer names a port nobody holds: the kernel answers the bench's datagrams with ICMP port
    unreachable, and the reason says so, not only that nothing was received."""
    port = free_udp_port()
    r = run(SC, RunOptions(link="udp", external=True, peer=f"127.0.0.1:{port}", out=tmp_path,
                           handshake_timeout=1.0))
    _folder_says(r, "failed", "nothing at all was received")
    said = re.search(rf"; 127\.0\.0\.1:{port} refused the bench's datagrams \((\d+)x ICMP port "
                     rf"unreachable: no program listens on that port\)$", r.reason)
    assert said and int(said[1]) > 0, r.reason


def test_udp_port_already_taken(tmp_path):
    airframe = airframe_file(tmp_path)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    try:
        fw = subprocess.run([sys.executable, "-m", "firmware_stub.main", "--port", str(port),
                             "--airframe", airframe], capture_output=True, text=True,
                            timeout=60)
        out = subprocess.run([sys.executable, "-m", "pil_bench.cli", "scenario2", "--link", "udp",
                              "--bind", f"127.0.0.1:{port}", "--quiet", "--out",
                              str(tmp_path / "runs")],
                             capture_output=True, text=True, timeout=60)
    finally:
        s.close()
    assert fw.returncode == 2 and fw.stdout == ""
    assert fw.stderr.strip() == f"pil-fw: cannot bind UDP 127.0.0.1:{port}: Address already " \
                                f"in use (another program holds that port)"
    assert out.returncode == 1 and "Traceback" not in out.stderr
    assert f"cannot bind UDP on 127.0.0.1:{port}: Address already in use" in out.stderr
    (folder,) = (tmp_path / "runs").iterdir()
    assert json.loads((folder / "run.json").read_text())["status"] == "failed"


def test_serial_port_held_by_another_program(tmp_path):
    import serial

    airframe = airframe_file(tmp_path)
    master, slave = os.openpty()
    device = os.ttyname(slave)
    holder = serial.Serial(device, exclusive=True)
    try:
        out = subprocess.run([sys.executable, "-m", "pil_bench.cli", "scenario2", "--link",
                              "serial", "--external", "--device", device, "--quiet", "--out",
                              str(tmp_path)], capture_output=True, text=True, timeout=60)
        fw = subprocess.run([sys.executable, "-m", "firmware_stub.main", "--link", "serial",
                             "--device", device, "--airframe", airframe],
                            capture_output=True, text=True, timeout=60)
    finally:
        holder.close()
        os.close(master)
        os.close(slave)
    assert out.returncode == 2 and "Traceback" not in out.stderr  # refused before it flew
    assert f"cannot open serial port {device}: it is held by another program" in out.stderr
    assert not any(tmp_path.glob("*-serial*"))  # and no run folder
    assert fw.returncode == 2
    assert fw.stderr.strip() == f"pil-fw: serial port {device} is held by another program " \
                                f"(it cannot be locked for exclusive use)"


def test_scenario_faults_table_is_used_and_validated(write_scenario, tmp_path):
    path = write_scenario("scenario2", lambda t: t + "\n[faults]\nloss = 0.1\nreorder = 0.05\n")
    sc = load_scenario(str(path))
    assert sc.data["faults"]["loss"] == 0.1 and sc.data["faults"]["corrupt"] == 0.0
    r = run(sc, RunOptions(link="inproc", duration=2.0, out=tmp_path, faults={"loss": 0.05},
                           **FAST))
    assert r.status == "completed", r.reason
    info = json.loads((r.run_dir / "run.json").read_text())
    assert info["link"]["faults"]["loss"] == 0.05 and info["link"]["faults"]["reorder"] == 0.05
    assert load_scenario("scenario2").data["faults"] == Faults().as_dict()


@pytest.mark.parametrize("table,key,reason", [
    ("loss = 1.5", "faults.loss", "at most 1"),
    ("delay_ms = -3", "faults.delay_ms", "at least 0"),
    ('corrupt = "some"', "faults.corrupt", "must be a number"),
    ("jitter_ms = nan", "faults.jitter_ms", "finite"),
    ("los = 0.1", "faults.los", "unknown key"),
])
def test_bad_faults_table_is_refused(write_scenario, table, key, reason):
    path = write_scenario("scenario2", lambda t: t + f"\n[faults]\n{table}\n")
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert info.value.key == key and reason in info.value.reason and str(path) in str(info.value)


@pytest.mark.parametrize("args,message", [
    (["--loss", "1.5"], "--loss: must be a number from 0 to 1, got 1.5"),
    (["--delay-ms", "-1"], "--delay-ms: must be a number from 0 to 60000"),
    (["--corrupt", "nan"], "--corrupt: must be a number from 0 to 1"),
    (["--baud", "0"], "--baud: must be at least 1, got 0 (range 1 to 20000000 baud)"),
    (["--link", "serial", "--external"], "--device: --external --link serial needs"),
    (["--link", "udp", "--external"], "--peer: --external --link udp needs"),
    (["--link", "udp", "--external", "--peer", "localhost"], "--peer: must be HOST:PORT"),
    (["--link", "udp", "--external", "--peer", "127.0.0.1:70000"], "--peer: must be HOST:PORT"),
    (["--link", "udp", "--bind", "127.0.0.1:port"], "--bind: must be HOST or HOST:PORT"),
    (["--signing-key", "/no/such/key"], "--signing-key: no such file"),
])
def test_cli_refuses_bad_link_arguments_before_anything_runs(tmp_path, args, message):
    out = subprocess.run([sys.executable, "-m", "pil_bench.cli", "scenario2", *args, "--quiet",
                          "--out", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out.stderr
    assert message in out.stderr and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())  # nothing ran


def test_bench_killed_outright_leaves_rows_that_the_report_integrates(tmp_path):
    """SIGKILL of the bench itself: no handler runs. The folder keeps run.json ("running") and
    the rows flushed to steps.bin; load_run gives them the metrics of the same rows of a clean
    run of the same seed, and a reason that says the run never finished."""
    from pil_bench.metrics import run_metrics
    from pil_bench.runs import load_run
    from pil_bench.studies.tsmbaadc.report import build_report

    code = """if True:
        import os, signal, sys
        from pathlib import Path
        from pil_bench.bench import RunOptions, run
        from pil_bench.scenario import load_scenario
        out = Path(sys.argv[1])
        def kill(done, total):
            binary = list(out.glob("*/steps.bin"))
            if done > 100 and binary and binary[0].stat().st_size > 0:
                os.kill(os.getpid(), signal.SIGKILL)
        run(load_scenario("scenario2"), RunOptions(link="inproc", out=out, progress=kill))
    """
    done = subprocess.run([sys.executable, "-c", code, str(tmp_path / "killed")], timeout=120)
    assert done.returncode == -signal.SIGKILL
    folder = next((tmp_path / "killed").iterdir())
    assert (folder / "steps.bin").is_file() and not (folder / "steps.parquet").exists()
    r = load_run(folder)
    n = len(r.cols["t"])
    assert 0 < n < 2500 and r.info["status"] == "running"
    assert f"never finished (its process was killed, or it is still flying): {n} of 2500" in (
        r.info["reason"])
    assert "metrics" not in json.loads((folder / "run.json").read_text())  # left as it was
    clean = read_steps(run(SC, RunOptions(link="inproc", out=tmp_path / "clean")).run_dir)
    want = run_metrics({k: v[:n] for k, v in clean.items()})
    assert r.info["metrics"]["ise"] == pytest.approx(want["ise"], rel=1e-12)
    assert r.info["metrics"]["ise"]["x"] > 0
    build_report([folder], tmp_path / "report", draw=False)
    row = json.loads((tmp_path / "report" / "tables.json").read_text())["scenario2-25hz"][
        "runs"]["fcs1"]
    # the set the autopilot reported, written to run.json once shaken hands
    assert (row["param_set"], row["status"]) == ("25hz", "running")
    assert row["reason"].startswith("run.json never finished")
