"""The tlog as log tools read it (docs/outputs.md): stamped in simulated time, carrying the GCS
stream's GPS_RAW_INT and GLOBAL_POSITION_INT, read by pymavlink's own mavsummarize.py and
mavlogdump.py run as a user would run them."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest
from fake_autopilot import pymavlink_tool
from pymavlink.mavextra import gps_offset

from pil_bench.bench import RunOptions, run
from pil_bench.recorder import read_steps
from pil_bench.scenario import load_scenario
from pil_bench.sensors import HOME

DURATION = 30.0  # s of scenario 1's spline, flown in lockstep in a fraction of that
PX4_GPS_HZ = 5.0  # GPS_RAW_INT and GLOBAL_POSITION_INT (PX4's streams_mode_normal)




@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    r = run(load_scenario("scenario1"), RunOptions(duration=DURATION,
                                                   out=tmp_path_factory.mktemp("tlog")))
    assert r.status == "completed", r.reason
    return r


def _dump(result, types: str) -> list[dict]:
    out = subprocess.run([sys.executable, pymavlink_tool("mavlogdump.py"), "--format", "json",
                          "--types", types, str(result.run_dir / "mavlink.tlog")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]


def test_mavsummarize_shows_the_true_duration_path_and_gps(flight):
    out = subprocess.run([sys.executable, pymavlink_tool("mavsummarize.py"),
                          str(flight.run_dir / "mavlink.tlog")],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert "No GPS data found" not in text
    minutes, seconds = re.search(r"Total time \(mm:ss\):\s+(\d+):(\d+)", text).groups()
    # mavsummarize formats "{:3.0f}:{:02.0f}" of (total / 60, total % 60): its minutes are
    # rounded, not floored (a 110 s tlog prints 2:50), so each field is checked on its own
    assert abs(int(seconds) - DURATION % 60) <= 1
    assert int(minutes) in (DURATION // 60, DURATION // 60 + 1)
    # the path: the measured positions of the steps the GPS went out at, 5 a second
    rows = read_steps(flight.run_dir, ["t", "meas_x", "meas_y"])
    at = np.arange(0, len(rows["t"]), int(round(25 / PX4_GPS_HZ)))
    start = gps_offset(HOME[0], HOME[1], rows["meas_y"][0], rows["meas_x"][0])  # pymavlink's
    end = gps_offset(HOME[0], HOME[1], rows["meas_y"][at[-1]], rows["meas_x"][at[-1]])
    path = re.search(r"Travelled from \(([-\d.]+), ([-\d.]+)\) to \(([-\d.]+), ([-\d.]+)\)",
                     text).groups()
    assert [float(v) for v in path] == pytest.approx([*start, *end], abs=1.5e-7)
    # distance: sum of the horizontal steps between GPS fixes; each fix is off by at most half
    # of 1e-7 degree (0.56 cm north, 0.38 cm east here), so each step by at most 1.4 cm
    dist = float(re.search(r"Total distance : ([\d.]+)m", text).group(1))
    want = float(np.sum(np.hypot(np.diff(rows["meas_x"][at]), np.diff(rows["meas_y"][at]))))
    assert dist == pytest.approx(want, abs=0.014 * len(at))
    assert want > 5.0  # the spline moves: the comparison has something to compare


def test_mavlogdump_reads_simulated_time_stamps_and_the_gcs_position(flight):
    msgs = _dump(flight, "GPS_RAW_INT,GLOBAL_POSITION_INT,HIL_SENSOR")
    by = {t: [m for m in msgs if m["meta"]["type"] == t]
          for t in ("GPS_RAW_INT", "GLOBAL_POSITION_INT", "HIL_SENSOR")}
    steps = int(DURATION * 25)
    assert len(by["HIL_SENSOR"]) == steps
    for t in ("GPS_RAW_INT", "GLOBAL_POSITION_INT"):
        assert len(by[t]) == DURATION * PX4_GPS_HZ
    # the stamp of every step's frames is the run's start plus the step's simulated time: for
    # HIL_SENSOR, its time_usec less the session's time base (docs/link.md, "One control step")
    base = json.loads((flight.run_dir / "run.json").read_text())["link"]["time_base_usec"]
    t0 = by["HIL_SENSOR"][0]["meta"]["timestamp"]
    for k, m in enumerate(by["HIL_SENSOR"]):
        assert m["data"]["time_usec"] - base == round(k * 1e6 / 25)
        assert m["meta"]["timestamp"] - t0 == pytest.approx(k / 25, abs=2e-6)
    for m in by["GPS_RAW_INT"]:
        assert m["meta"]["timestamp"] - t0 == pytest.approx(m["data"]["time_usec"] * 1e-6,
                                                            abs=2e-6)
    rows = read_steps(flight.run_dir, ["x", "y", "z"])
    for m in by["GLOBAL_POSITION_INT"]:
        k = int(round(m["data"]["time_boot_ms"] / 40.0))
        assert m["meta"]["timestamp"] - t0 == pytest.approx(k / 25.0, abs=2e-6)
        lat, lon = gps_offset(HOME[0], HOME[1], rows["y"][k], rows["x"][k])
        assert (m["data"]["lat"] * 1e-7, m["data"]["lon"] * 1e-7) == pytest.approx(
            (lat, lon), abs=1.5e-7)
        assert m["data"]["relative_alt"] == pytest.approx(rows["z"][k] * 1e3, abs=1)
    assert math.isclose(by["GPS_RAW_INT"][-1]["meta"]["timestamp"] - t0,
                        DURATION - 1 / PX4_GPS_HZ, abs_tol=1e-5)


def test_each_frame_is_stamped_with_its_time_and_nothing_is_written_for_no_frame(tmp_path):
    """Recorder.tlog's bytes as pymavlink's tlog reader reads them: every frame after its own
    64-bit time, the frames of one call at the same time, an empty call leaving no bytes."""
    from pymavlink import mavutil

    from mavhil import mavlink
    from mavhil.framing import frame
    from pil_bench.recorder import Recorder

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = [frame(mav.heartbeat_encode(2, 12, 0, n, 4), mav) for n in range(3)]
    rec = Recorder(tmp_path, ["t"], {"what": "test"}, dt=0.04)
    rec.tlog(frames[:2], t=1.0)
    rec.tlog([], t=2.0)
    rec.tlog(frames[2:], t=3.0)
    rec.flush()
    data = (tmp_path / "mavlink.tlog").read_bytes()
    assert len(data) == sum(8 + len(f) for f in frames)
    log = mavutil.mavlink_connection(str(tmp_path / "mavlink.tlog"))
    got = []
    while (m := log.recv_match(type="HEARTBEAT")) is not None:
        got.append((m.custom_mode, round(m._timestamp * 1e6) - rec.epoch_us))
    assert got == [(0, 1_000_000), (1, 1_000_000), (2, 3_000_000)]


@pytest.mark.parametrize("link", ["inproc", "udp"])
def test_the_frames_are_in_time_order(tmp_path, link):
    """Each frame's stamp is at or after the one before it, whatever the link: the step's row
    and GCS stream are logged while the next step's answer is computed, before that step's
    frames."""
    from pymavlink import mavutil

    r = run(load_scenario("scenario1"), RunOptions(duration=8.0, link=link, out=tmp_path))
    assert r.status == "completed", r.reason
    log = mavutil.mavlink_connection(str(r.run_dir / "mavlink.tlog"))
    stamps, kinds = [], set()
    while (m := log.recv_msg()) is not None:
        stamps.append(m._timestamp)
        kinds.add(m.get_type())
    assert {"HIL_SENSOR", "HIL_ACTUATOR_CONTROLS", "GPS_RAW_INT"} <= kinds
    assert all(b >= a for a, b in zip(stamps, stamps[1:]))
    assert stamps[-1] - stamps[0] == pytest.approx(8.0 - 1 / 25, abs=1e-5)
