"""End to end: scenario 2 with FCS1 in lockstep over inproc, UDP and a pseudo-terminal pair;
model-in-the-loop equals processor-in-the-loop row for row; the tlog holds every step."""

import json
import subprocess
import sys
from importlib.metadata import version

import numpy as np
import pytest
from pymavlink import mavutil

from pil_bench.bench import COLUMNS_TIMING, RunOptions, run
from pil_bench.recorder import read_steps
from pil_bench.scenario import load_scenario

TRANSPORTS = ("inproc", "udp", "serial")
# Stated tracking error of FCS1 on scenario 2 with the paper's disturbances, after the take-off
# transient (t > 10 s): RMS below 0.3 m horizontally and 0.1 m vertically.
RMS_XY, RMS_Z, T_SETTLED = 0.3, 0.1, 10.0


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    sc = load_scenario("scenario2")
    return {link: run(sc, RunOptions(link=link, out=out)) for link in TRANSPORTS}


@pytest.mark.parametrize("link", TRANSPORTS)
def test_scenario2_flies_within_the_stated_error(flights, link):
    result = flights[link]
    assert result.status == "completed", result.reason
    c = read_steps(result.run_dir)
    assert len(c["t"]) == 2500
    settled = c["t"] > T_SETTLED
    for axis, bound in (("x", RMS_XY), ("y", RMS_XY), ("z", RMS_Z)):
        e = c[axis][settled] - c[f"ref_{axis}"][settled]
        assert np.sqrt(np.mean(e ** 2)) < bound, axis
    assert np.all(c["armed"][1:] == 1.0)


def test_every_transport_gives_identical_rows(flights):
    """Same seed, same messages: apart from wall-clock columns, the rows are bit-identical."""
    cols = {link: read_steps(flights[link].run_dir) for link in TRANSPORTS}
    names = [n for n in cols["inproc"] if n not in COLUMNS_TIMING]
    for link in ("udp", "serial"):
        for name in names:
            a, b = cols["inproc"][name], cols[link][name]
            assert np.array_equal(a, b, equal_nan=True), (link, name)


@pytest.mark.parametrize("link", TRANSPORTS)
def test_tlog_holds_every_step_both_ways(flights, link):
    result = flights[link]
    log = mavutil.mavlink_connection(str(result.run_dir / "mavlink.tlog"))
    counts, stamps, echoed = {}, [], []
    while True:
        msg = log.recv_match()
        if msg is None:
            break
        counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
        stamps.append(msg._timestamp)
        if msg.get_type() == "HIL_ACTUATOR_CONTROLS":
            echoed.append(msg.time_usec)
    steps = result.timing["steps_flown"]
    # a step whose answer is late on a loaded machine is sent again (run.json counts it), and
    # the autopilot answers it again from its cache: how many is the machine's, not the bench's
    resent = result.timing["retries"]
    for mtype in ("HIL_SENSOR", "HIL_GPS", "HIL_STATE_QUATERNION",
                  "SET_POSITION_TARGET_LOCAL_NED"):
        assert counts.get(mtype) == steps + resent, mtype
    assert steps <= counts.get("HIL_ACTUATOR_CONTROLS") <= steps + resent
    assert counts["HEARTBEAT"] >= 2  # both ways, at the handshake at least
    assert counts.get("BAD_DATA", 0) == 0
    # the session's time base T0 (docs/link.md): step k is T0 + k * 40 000 us at 25 Hz; a step
    # sent again is answered again (the answers' distinct stamps, in order)
    t0 = json.loads((result.run_dir / "run.json").read_text())["link"]["time_base_usec"]
    assert list(dict.fromkeys(echoed)) == [t0 + 40_000 * k for k in range(steps)]
    assert all(b >= a for a, b in zip(stamps, stamps[1:]))


def test_run_json_records_the_run(flights):
    info = json.loads((flights["udp"].run_dir / "run.json").read_text())
    assert info["status"] == "completed"
    assert info["seed"] == 2 and info["rate_hz"] == 25.0
    assert info["scenario"]["resolved"]["trajectory"]["kind"] == "figure_eight"
    assert info["vehicle"]["plant"]["mass"] == pytest.approx(1.72 * 1.3)
    assert info["vehicle"]["firmware_airframe"]["mass"] == 1.72
    assert set(info["metrics"]["ise"]) == {"x", "y", "z"}
    assert set(info["timing"]["rtt_ms"]) == {"p50", "p99", "max"}
    assert "pymavlink" in info["versions"]
    assert info["versions"]["scipy"] == version("scipy")  # its distribution's metadata says so
    assert info["versions"]["numpy"] == version("numpy")


def test_interrupted_run_leaves_a_readable_folder(tmp_path):
    def interrupt(done, total):
        if done > 100:
            raise KeyboardInterrupt
    result = run(load_scenario("scenario2"), RunOptions(link="udp", out=tmp_path,
                                                        progress=interrupt))
    assert result.status == "interrupted"
    info = json.loads((result.run_dir / "run.json").read_text())
    assert info["status"] == "interrupted" and "Ctrl-C" in info["reason"]
    c = read_steps(result.run_dir)
    assert 100 < len(c["t"]) < 2500
    assert (result.run_dir / "mavlink.tlog").stat().st_size > 0


def test_silent_peer_ends_the_run_with_a_clear_message(tmp_path):
    import socket
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))  # a port that never answers
    port = s.getsockname()[1]
    try:
        result = run(load_scenario("scenario2"),
                     RunOptions(link="udp", external=True, peer=f"127.0.0.1:{port}",
                                out=tmp_path, handshake_timeout=1.0))
    finally:
        s.close()
    assert result.status == "failed"
    assert "no HEARTBEAT from the autopilot within 1 s" in result.reason
    info = json.loads((result.run_dir / "run.json").read_text())
    assert info["status"] == "failed"


def test_realtime_pace_runs_and_records_lateness(tmp_path):
    result = run(load_scenario("scenario2"),
                 RunOptions(link="udp", pace="realtime", duration=2.0, out=tmp_path))
    assert result.status == "completed", result.reason
    c = read_steps(result.run_dir)
    assert len(c["t"]) == 50 and np.isfinite(c["late_ms"]).all()
    assert "misses" in result.timing


def test_cli_runs_and_exits_zero(tmp_path):
    out = subprocess.run([sys.executable, "-m", "pil_bench.cli", "scenario2", "--link", "udp",
                          "--duration", "2", "--quiet", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "ISE x" in out.stdout and "completed" in out.stdout  # the summary on stdout,
    assert out.stderr == ""  # progress (off with --quiet) and errors on stderr


@pytest.mark.parametrize("args,message", [
    (["nosuch"], "no scenario file 'nosuch'"),
    (["scenario2", "--rate", "0"], "--rate: must be at least 1, got 0 (range 1 to 2000 Hz)"),
    (["scenario2", "--duration", "-1"], "--duration: must be positive, got -1 (range > 0 and "
                                        "≤ 86400 s)"),
    (["scenario2", "--param", "oops"], "--param: expected NAME=NUMBER"),
    # the option named, not the scenario file (which asked for no such set)
    (["scenario2", "--param-set", "nope"], "pil-run: --param-set: fcs1: unknown parameter set "
                                           "'nope'; known: 25hz, px4"),
    # pil-compare's CONTROLLER=SET form, given to a flight of one controller
    (["scenario2", "--param-set", "fcs4=paper"],
     "pil-run: --param-set: fcs1: unknown parameter set 'fcs4=paper'; known: 25hz, px4 (one "
     "controller's set is named alone: --controller fcs4 --param-set paper)"),
    (["scenario2", "--set", "controllers.fcs1.param_set='nope'"],
     "pil-run: scenarios/scenario2.toml with --set: controller: fcs1: unknown parameter set"),
])
def test_cli_refuses_bad_input_in_one_line(tmp_path, args, message):
    out = subprocess.run([sys.executable, "-m", "pil_bench.cli", *args, "--quiet",
                          "--out", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    assert message in out.stderr
    assert "Traceback" not in out.stderr


def test_cli_help_explains_every_option():
    out = subprocess.run([sys.executable, "-m", "pil_bench.cli", "--help"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    for opt in ("--link", "--controller", "--pace", "--rate", "--duration", "--seed", "--out",
                "--external", "--device", "--baud", "--nominal"):
        assert opt in out.stdout


def test_mavlogdump_reads_the_tlog(flights):
    """pymavlink's own tool, as a user would run it."""
    from fake_autopilot import pymavlink_tool

    tool = pymavlink_tool("mavlogdump.py")
    result = flights["udp"]
    out = subprocess.run([sys.executable, tool, "--types", "HIL_ACTUATOR_CONTROLS",
                          str(result.run_dir / "mavlink.tlog")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    lines = [ln for ln in out.stdout.splitlines() if "HIL_ACTUATOR_CONTROLS" in ln]
    assert len(lines) == result.timing["steps_flown"]


def test_pil_fw_runs_the_benchs_firmware_stub_whatever_the_working_folder(tmp_path, monkeypatch):
    """Started from a folder that holds a firmware_stub of its own, the pil-fw the bench starts
    imports the one the bench imported (pil_bench.link.base.firmware_env), not that one."""
    decoy = tmp_path / "firmware_stub"
    decoy.mkdir()
    (decoy / "__init__.py").write_text('raise ImportError("the working folder\'s firmware_stub")\n')
    (decoy / "main.py").write_text("")
    monkeypatch.chdir(tmp_path)
    r = run(load_scenario("scenario2"), RunOptions(link="udp", duration=1.0, out=tmp_path / "runs"))
    assert r.status == "completed", r.reason
