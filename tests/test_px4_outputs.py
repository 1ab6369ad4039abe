"""The outputs of issue 23 on a flight of the px4 profile (issue 21): every row the profile logs
is handed to them, a ground station on pymavlink's mavutil sees the vehicle with PX4's own mode
(OFFBOARD in the mission, AUTO.LAND after it), and the tlog carries the GCS position stream in
simulated time. Flown against the PX4 emulation in SITL (tests/px4_autopilot.py)."""

from __future__ import annotations

import os
import threading

import numpy as np
from px4_autopilot import Px4Thread, free_tcp_port

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from mavhil import px4 as P  # noqa: E402
from pil_bench.bench import RunOptions, run  # noqa: E402
from pil_bench.gcs import GcsOutput  # noqa: E402
from pil_bench.outputs import Output  # noqa: E402
from pil_bench.recorder import read_steps  # noqa: E402
from pil_bench.scenario import load_scenario  # noqa: E402

SC = load_scenario("scenario1").nominal()


class Rows(Output):
    name = "rows"

    def __init__(self) -> None:
        self.rows: list = []

    def step(self, row: list) -> None:
        self.rows.append(list(row))


def test_px4_sitl_rows_reach_the_outputs_and_a_ground_station(tmp_path):
    gcs = mavutil.mavlink_connection("udpin:127.0.0.1:0", dialect="common",
                                     source_system=255, source_component=190)
    heard: list = []
    stop = threading.Event()

    def listen():
        while not stop.is_set():
            msg = gcs.recv_match(blocking=True, timeout=0.05)
            if msg is not None and msg.get_type() != "BAD_DATA":
                heard.append(msg)

    where = f"udpout:127.0.0.1:{gcs.port.getsockname()[1]}"
    rows = Rows()
    listener = threading.Thread(target=listen, daemon=True)
    listener.start()
    port = free_tcp_port()
    try:
        with Px4Thread("sitl", sim_port=port) as px4:
            r = run(SC, RunOptions(link="tcp", external=True, bind=f"127.0.0.1:{port}",
                                   api_bind="127.0.0.1:0",
                                   api_peer=f"127.0.0.1:{px4.api_port}", autopilot="px4",
                                   duration=2.0, out=tmp_path, answer_timeout=0.1, retries=20,
                                   outputs=[rows, GcsOutput([where])]))
    finally:
        stop.set()
        listener.join(5)
        gcs.close()
    assert r.status == "completed", r.reason
    assert "failures" not in r.outputs, r.outputs
    steps = read_steps(r.run_dir)
    handed = np.array(rows.rows)
    assert handed.shape[0] == steps["t"].size > 0  # every row logged, and only those
    assert np.array_equal(handed[:, 0], steps["t"])
    # the ground station: PX4's own modes, from the px4_custom_mode column of the rows
    modes = {m.custom_mode for m in heard if m.get_type() == "HEARTBEAT"
             and m.get_srcSystem() == 1}
    assert P.custom_mode(P.MAIN_OFFBOARD) in modes
    assert P.custom_mode(P.MAIN_AUTO, P.SUB_AUTO_LAND) in modes
    # its positions are the rows' (GLOBAL_POSITION_INT.relative_alt: z in mm at time_boot_ms)
    z_at = dict(zip(np.round(steps["t"] * 1e3).astype(int), steps["z"]))
    pos = [m for m in heard if m.get_type() == "GLOBAL_POSITION_INT"]
    assert pos
    for m in pos:
        assert abs(m.relative_alt - z_at[m.time_boot_ms] * 1e3) <= 0.5
    # the tlog: GPS_RAW_INT of the GCS stream, stamped in the rows' simulated time
    log = mavutil.mavlink_connection(str(r.run_dir / "mavlink.tlog"))
    gps = []
    while (msg := log.recv_match(type="GPS_RAW_INT")) is not None:
        gps.append(msg)
    assert gps
    span = gps[-1]._timestamp - gps[0]._timestamp
    assert abs(span - (gps[-1].time_usec - gps[0].time_usec) * 1e-6) < 1e-3
    assert span > 2.0 - 0.2 - 1e-9  # the mission (2 s at GPS_RAW_INT's 5 Hz) and the landing


def test_pil_fw_gcs_is_refused_with_the_px4_emulation(capsys):
    """pil-fw --gcs serves our contract's parameters; the PX4 emulation does not take it rather
    than ignore it (PX4 talks to a ground station on its own links)."""
    from firmware_stub.main import main as pil_fw

    assert pil_fw(["--behave", "px4-sitl", "--link", "tcp", "--airframe", "unused.toml",
                   "--gcs", "udpout:127.0.0.1:14550"]) == 2
    assert "--gcs is for --behave pil" in capsys.readouterr().err
