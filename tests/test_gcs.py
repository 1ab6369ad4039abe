"""Ground stations (docs/outputs.md), each side driven by pymavlink's mavutil as a GCS would be:
the bench's --gcs port streams a well-formed PX4-like vehicle at PX4's rates in simulated time,
answers commands, the mission and parameter protocols, and nothing sent to it changes the
flight; pil-fw's own --gcs port serves the parameters and takes PARAM_SET only before a simulator
shakes hands; a ground station's HEARTBEAT never captures the autopilot."""

from __future__ import annotations

import json
import os
import select
import socket
import struct
import subprocess
import threading
import time

import numpy as np
import pytest
from fake_autopilot import (
    FIRMWARES,
    PilFw,
    airframe_file,
    endpoint,
    free_udp_port,
    pil_fw_program,
)

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from pymavlink.mavextra import gps_offset  # noqa: E402

from firmware_stub.gcs import GcsChannel  # noqa: E402
from pil_bench.bench import COLUMNS_TIMING, RunOptions, run  # noqa: E402
from pil_bench.gcs import GcsOutput  # noqa: E402
from pil_bench.hil import HostEncoder  # noqa: E402
from pil_bench.recorder import read_steps  # noqa: E402
from pil_bench.scenario import load_scenario  # noqa: E402
from pil_bench.sensors import HOME  # noqa: E402
from pil_bench.trajectory import from_config  # noqa: E402

SC = load_scenario("scenario1")
# PX4's GCS rates (PX4-Autopilot src/modules/mavlink/mavlink_main.cpp, streams_mode_normal;
# HEARTBEAT the constant 1 Hz stream)
PX4_HZ = {"HEARTBEAT": 1, "ATTITUDE": 15, "GLOBAL_POSITION_INT": 5, "GPS_RAW_INT": 5,
          "LOCAL_POSITION_NED": 1, "SYS_STATUS": 1, "VFR_HUD": 4, "POSITION_TARGET_LOCAL_NED": 1.5}


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


class Gcs:
    """A ground station on mavutil: listens where the bench sends, collects every message."""

    def __init__(self, url: str, on_message=None) -> None:
        self.conn = mavutil.mavlink_connection(url, dialect="common", source_system=255,
                                               source_component=190)
        self.msgs: list = []
        self.on_message = on_message
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        time.sleep(0.2)  # the last datagrams
        self.stop.set()
        self.thread.join(5)
        self.conn.close()

    def _run(self):
        while not self.stop.is_set():
            m = self.conn.recv_match(blocking=True, timeout=0.05)
            if m is not None and m.get_type() != "BAD_DATA":
                self.msgs.append(m)
                if self.on_message:
                    self.on_message(self, m)

    def of(self, mtype: str) -> list:
        return [m for m in self.msgs if m.get_type() == mtype]


def _rows(result):
    return {n: v for n, v in read_steps(result.run_dir).items() if n not in COLUMNS_TIMING}


DURATION = 30.0


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    return run(SC, RunOptions(duration=DURATION, out=tmp_path_factory.mktemp("plain")))


def _steer(gcs, m):
    """At the first HEARTBEAT, everything a ground station could do to take the vehicle."""
    mav = gcs.conn.mav
    if m.get_type() == "HEARTBEAT" and not gcs.of("HEARTBEAT")[:-1]:
        mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                              0, 0, 0, 0, 0, 0, 0)
        mav.set_mode_send(1, 1, 0)
        mav.param_set_send(1, 1, b"MPC_XY_P", 9.0, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
        mav.mission_count_send(1, 1, 3)
        for _ in range(50):
            mav.set_position_target_local_ned_send(0, 1, 1, 1, 0, 50.0, 50.0, -50.0, 0, 0, 0,
                                                   0, 0, 0, 0, 0)
            mav.manual_control_send(1, 1000, 1000, 1000, 1000, 0)


def test_gcs_port_streams_a_px4_vehicle_at_px4_rates_in_simulated_time(plain, tmp_path):
    port = free_udp_port()
    with Gcs(f"udpin:127.0.0.1:{port}", _steer) as gcs:
        r = run(SC, RunOptions(duration=DURATION, out=tmp_path,
                               outputs=[GcsOutput([f"udpout:127.0.0.1:{port}"])]))
    assert r.status == "completed", r.reason
    hb = gcs.of("HEARTBEAT")
    assert {(m.type, m.autopilot) for m in hb} == {(mavutil.mavlink.MAV_TYPE_QUADROTOR,
                                                    mavutil.mavlink.MAV_AUTOPILOT_PX4)}
    assert mavutil.mode_string_v10(hb[len(hb) // 2]) == "OFFBOARD"  # pymavlink's PX4 modes
    armed = read_steps(r.run_dir, ["armed"])["armed"]
    assert bool(hb[len(hb) // 2].base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED) \
        == bool(armed[int(len(armed) // 2)])
    assert not hb[-1].base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # the run ended
    for mtype, hz in PX4_HZ.items():  # in simulated time, flown far faster than real time
        n = len(gcs.of(mtype)) - (1 if mtype == "HEARTBEAT" else 0)  # + the last heartbeat
        assert abs(n - hz * DURATION) <= 1, (mtype, n)
    # the truth of the simulation, in MAVLink's units
    rows = read_steps(r.run_dir)
    att = gcs.of("ATTITUDE")
    k = [int(round(m.time_boot_ms / 40.0)) for m in att]  # 25 Hz steps
    assert np.allclose([m.roll for m in att], rows["phi"][k], atol=1e-6)
    assert np.allclose([m.yaw for m in att], rows["psi"][k], atol=1e-6)
    for m in gcs.of("GLOBAL_POSITION_INT"):
        i = int(round(m.time_boot_ms / 40.0))
        lat, lon = gps_offset(HOME[0], HOME[1], rows["y"][i], rows["x"][i])  # pymavlink's
        assert (m.lat * 1e-7, m.lon * 1e-7) == pytest.approx((lat, lon), abs=1.5e-7)
        assert m.relative_alt == pytest.approx(rows["z"][i] * 1e3, abs=1)
    for m in gcs.of("POSITION_TARGET_LOCAL_NED"):
        i = int(round(m.time_boot_ms / 40.0))
        assert (m.x, m.y, -m.z) == pytest.approx((rows["ref_x"][i], rows["ref_y"][i],
                                                  rows["ref_z"][i]), abs=1e-5)
    # what the flight is and how it ended, whole: a text over STATUSTEXT's 50 characters in
    # chunks of one id, joined in chunk_seq order (MAVLink's STATUSTEXT id and chunk_seq)
    chunks: dict = {}
    for m in gcs.of("STATUSTEXT"):
        assert len(m.text.encode()) <= 50
        chunks.setdefault(m.id, []).append((m.chunk_seq, m.text))
    assert all([seq for seq, _ in c] == list(range(len(c))) for c in chunks.values())
    assert 0 not in chunks  # id 0 would say "the only chunk"
    texts = ["".join(t for _, t in c) for _, c in sorted(chunks.items())]
    assert texts[0] == ("pil-bench: scenario1 fcs1 inproc, lockstep: following the scenario "
                        "(Offboard)")
    assert texts[-1] == f"pil-bench: completed: {r.reason}"
    assert "pil-bench: the scenario flies this vehicle; commands are refused" in texts[1]
    # and the flight is the flight without a ground station, whatever it sent
    out = json.loads((r.run_dir / "run.json").read_text())["outputs"]["gcs"]
    assert out["refused"] == 104 and out["received"]["MANUAL_CONTROL"] == 50
    a, b = _rows(plain), _rows(r)
    assert [n for n in a if not np.array_equal(a[n], b[n], equal_nan=True)] == []


def test_gcs_port_answers_commands_mission_and_parameters_and_refuses_to_steer(tmp_path):
    port = free_udp_port()
    asked = []

    def ask(gcs, m):
        mav = gcs.conn.mav
        if m.get_type() == "HEARTBEAT" and not asked:
            asked.append(1)
            mav.param_request_list_send(1, 1)
            mav.mission_request_list_send(1, 1)
            mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                  0, 0, 0, 0, 0, 0, 0)
            mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE, 0,
                                  mavutil.mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0,
                                  0, 0)
            mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                  mavutil.mavlink.MAVLINK_MSG_ID_VFR_HUD, -1, 0, 0, 0, 0, 0)
            mav.set_mode_send(1, 1, 0)
            mav.param_set_send(1, 1, b"MPC_XY_P", 9.0, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
            mav.mission_count_send(1, 1, 3)
            mav.set_position_target_local_ned_send(0, 1, 1, 1, 0, 50.0, 50.0, -50.0, 0, 0, 0,
                                                   0, 0, 0, 0, 0)
        elif m.get_type() == "MISSION_COUNT":
            for seq in range(m.count):
                mav.mission_request_int_send(1, 1, seq)

    with Gcs(f"udpin:127.0.0.1:{port}", ask) as gcs:
        r = run(SC, RunOptions(duration=4.0, pace="realtime", out=tmp_path,
                               outputs=[GcsOutput([f"udpout:127.0.0.1:{port}"])]))
    assert r.status == "completed", r.reason
    acks = {m.command: m.result for m in gcs.of("COMMAND_ACK")}
    assert acks[mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM] == mavutil.mavlink.MAV_RESULT_DENIED
    assert acks[mavutil.mavlink.MAV_CMD_DO_SET_MODE] == mavutil.mavlink.MAV_RESULT_DENIED
    assert acks[mavutil.mavlink.MAV_CMD_REQUEST_MESSAGE] == mavutil.mavlink.MAV_RESULT_ACCEPTED
    assert acks[mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL] \
        == mavutil.mavlink.MAV_RESULT_ACCEPTED
    assert len(gcs.of("AUTOPILOT_VERSION")) == 1
    # parameters: what the autopilot reported (run.json), as float32; a PARAM_SET changes none
    reported = json.loads((r.run_dir / "run.json").read_text())["controller"]["reported"]
    values = {m.param_id: m.param_value for m in gcs.of("PARAM_VALUE")}
    assert {k: values[k] for k in reported["params"]} \
        == {k: _f32(v) for k, v in reported["params"].items()}
    assert values["FW_RATE_HZ"] == 25.0 and values["FW_FCS_ID"] == 0.0
    assert all(m.param_value != 9.0 for m in gcs.of("PARAM_VALUE") if m.param_id == "MPC_XY_P")
    assert [m.type for m in gcs.of("MISSION_ACK")] == [mavutil.mavlink.MAV_MISSION_DENIED]
    # the mission: the scenario's reference, one waypoint a second
    items = sorted(gcs.of("MISSION_ITEM_INT"), key=lambda m: m.seq)
    count = gcs.of("MISSION_COUNT")[0].count
    assert [m.seq for m in items] == list(range(count)) and count == 5
    ref = from_config(SC.data["trajectory"]).sample(np.linspace(0.0, 4.0, count))
    for m, pos in zip(items, ref.pos):
        lat, lon = gps_offset(HOME[0], HOME[1], pos[1], pos[0])
        assert (m.x * 1e-7, m.y * 1e-7) == pytest.approx((lat, lon), abs=1.5e-7)
        assert m.z == pytest.approx(-pos[2], abs=1e-5)
    out = json.loads((r.run_dir / "run.json").read_text())["outputs"]["gcs"]
    assert out["refused"] == 5 and out["received"]["SET_POSITION_TARGET_LOCAL_NED"] == 1


def test_a_ground_station_heartbeat_never_captures_the_autopilot():
    ep = endpoint()
    gcs = mavutil.mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    hb = gcs.heartbeat_encode(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID,
                              0, 0, 0)
    assert ep.receive(hb.pack(gcs)) == b"" and ep.peer is None
    assert ep.rejected == {"gcs_heartbeat": 1}
    sim = mavutil.mavlink.MAVLink(None, srcSystem=250, srcComponent=1)
    ep.receive(sim.heartbeat_encode(mavutil.mavlink.MAV_TYPE_GENERIC,
                                    mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(sim))
    assert ep.peer == (250, 1)


def test_pil_fw_gcs_channel_takes_param_set_only_before_a_simulator_shakes_hands():
    ep = endpoint()
    channel = GcsChannel(ep)
    gcs = mavutil.mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    parse = mavutil.mavlink.MAVLink(None)

    def set_(value):
        msg = gcs.param_set_encode(1, 1, b"MPC_XY_P", value, mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
        return [m.param_value for m in parse.parse_buffer(channel.receive(msg.pack(gcs)))]

    assert set_(1.25) == [1.25] and ep.fcs.params["MPC_XY_P"] == 1.25  # before the flight
    sim = mavutil.mavlink.MAVLink(None, srcSystem=250, srcComponent=1)
    ep.receive(sim.heartbeat_encode(mavutil.mavlink.MAV_TYPE_GENERIC,
                                    mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(sim))
    assert set_(2.5) == [1.25] and ep.fcs.params["MPC_XY_P"] == 1.25  # the session's now
    assert ep.rejected == {"param_set_in_session": 1}


class GcsClient:
    """A ground station on mavutil where pil-fw's --gcs udpout: sends."""

    def __init__(self) -> None:
        self.port = free_udp_port()
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{self.port}", dialect="common",
                                               source_system=255, source_component=190)
        self.url = f"udpout:127.0.0.1:{self.port}"

    def wait(self, mtype: str, timeout: float = 10.0):
        m = self.conn.recv_match(type=mtype, blocking=True, timeout=timeout)
        assert m is not None, f"no {mtype} from pil-fw's ground-station port"
        return m

    def param_list(self) -> tuple[str, list]:
        """PARAM_REQUEST_LIST: the identity STATUSTEXT and the PARAM_VALUEs, in order."""
        self.conn.mav.param_request_list_send(1, 1)
        text = self.wait("STATUSTEXT").text
        values = [self.wait("PARAM_VALUE")]
        while len(values) < values[0].param_count:
            values.append(self.wait("PARAM_VALUE"))
        return text, values

    def set(self, name: str, value: float):
        self.conn.mav.param_set_send(1, 1, name.encode(), value,
                                     mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
        return self.wait("PARAM_VALUE")

    def close(self) -> None:
        self.conn.close()


def _expected_params(controller="fcs1", param_set=None) -> list:
    """What firmware_stub's endpoint reports for scenario 2's airframe at 25 Hz (mavhil.params),
    as float32: (index, name, value)."""
    from mavhil.params import param_list

    ep = endpoint(controller=controller, param_set=param_set)
    table = param_list(ep.fcs.params, ep.fcs_id, 25.0)
    return [(i, k, _f32(v)) for i, (k, v) in enumerate(table)]


@pytest.mark.parametrize("firmware", FIRMWARES)
def test_pil_fw_gcs_port_serves_the_parameters_and_takes_param_set_only_before_a_handshake(
        tmp_path, firmware):
    """pil-fw's --gcs port, driven by mavutil as a ground station: HEARTBEAT (standby, disarmed),
    the parameter list of firmware_stub's endpoint in its order, a read by name and by index, a
    PARAM_SET taken before a simulator shakes hands and refused after (answered with the value in
    force); a HEARTBEAT sent to the ground-station port never reaches the simulator's channel."""
    gcs = GcsClient()
    fw = PilFw(tmp_path, "--gcs", gcs.url, firmware=firmware)
    sim = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sim.bind(("127.0.0.1", 0))
    try:
        hb = gcs.wait("HEARTBEAT")
        assert (hb.type, hb.system_status) == (mavutil.mavlink.MAV_TYPE_QUADROTOR,
                                               mavutil.mavlink.MAV_STATE_STANDBY)
        assert not hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        impl = {"python": "python", "c": "c-host"}[firmware]
        text, values = gcs.param_list()
        want = _expected_params()
        assert text == f"pil-fw fcs1 {endpoint().fcs.param_set} {impl}"
        assert [(m.param_index, m.param_id, m.param_value) for m in values] == want
        assert {m.param_count for m in values} == {len(want)}
        gcs.conn.mav.param_request_read_send(1, 1, b"FW_RATE_HZ", -1)  # by name
        m = gcs.wait("PARAM_VALUE")
        assert (m.param_index, m.param_id, m.param_value) == want[-1]
        gcs.conn.mav.param_request_read_send(1, 1, b"", 3)  # by index
        m = gcs.wait("PARAM_VALUE")
        assert (m.param_index, m.param_id, m.param_value) == want[3]
        gcs.conn.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)  # counted, unanswered
        gcs.conn.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                       1, 0, 0, 0, 0, 0, 0)
        ack = gcs.wait("COMMAND_ACK")
        assert ack.result == mavutil.mavlink.MAV_RESULT_UNSUPPORTED
        name = want[0][1]
        m = gcs.set(name, 1.25)  # before any simulator: taken
        assert (m.param_id, m.param_value) == (name, 1.25)
        # a heartbeat a simulator would send, but on the ground station's port: not a handshake
        gcs.conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GENERIC,
                                    mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        gcs.wait("HEARTBEAT")  # a turn of pil-fw's loop later
        sim.sendto(HostEncoder().heartbeat(), ("127.0.0.1", fw.port))  # the simulator's
        reader = mavutil.mavlink.MAVLink(None)
        assert select.select([sim], [], [], 10)[0]
        answer = reader.parse_buffer(sim.recvfrom(65535)[0])
        assert [a.get_type() for a in answer] == ["HEARTBEAT"]  # the simulator shook hands
        m = gcs.set(name, 2.5)  # the session's gains now: refused, the value in force
        assert (m.param_id, m.param_value) == (name, 1.25)
        _, values = gcs.param_list()
        assert [(m.param_id, m.param_value) for m in values] == [
            (k, 1.25 if k == name else v) for _, k, v in want]
    finally:
        err = fw.stop()
        gcs.close()
        sim.close()
    summary = err.strip().splitlines()[-1]
    assert summary.endswith("rejected: param_set_in_session 1, unknown_param 1"), summary


@pytest.mark.slow
def test_pil_fw_in_c_reports_every_set_as_the_python_one(tmp_path):
    """For every controller and parameter set of the C core, pil-fw in C's --gcs port reports
    the parameters of firmware_stub's endpoint: names, values (float32), order and count."""
    from c_core import load

    from firmware_stub.fcs import lookup

    ffi, lib = load()
    for controller in [ffi.string(lib.fw_fcs_at(i).name).decode()
                       for i in range(lib.fw_fcs_count())]:
        for param_set in lookup(controller).parameter_sets:
            gcs = GcsClient()
            fw = PilFw(tmp_path, "--gcs", gcs.url, "--controller", controller, "--param-set",
                       param_set, firmware="c")
            try:
                gcs.wait("HEARTBEAT")  # pil-fw's first datagram: now the GCS knows where it is
                text, values = gcs.param_list()
            finally:
                fw.stop()
                gcs.close()
            assert text == f"pil-fw {controller} {param_set} c-host"
            assert [(m.param_index, m.param_id, m.param_value) for m in values] \
                == _expected_params(controller, param_set), (controller, param_set)


@pytest.mark.parametrize("url", ["tcp:127.0.0.1:5760", "udpout:127.0.0.1", "/dev/ttyUSB0",
                                 "udpin:127.0.0.1:99999"])
def test_pil_fw_in_c_refuses_a_gcs_url_it_cannot_open_in_one_line(tmp_path, url):
    out = subprocess.run([*pil_fw_program("c"), "--port", "0", "--airframe",
                          airframe_file(tmp_path), "--gcs", url], capture_output=True, text=True,
                         timeout=20)
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr == (f"pil-fw: --gcs: pil-fw in C takes udpout:HOST:PORT, udpin:HOST:PORT "
                          f"or udp:HOST:PORT, got '{url}'\n")


@pytest.mark.parametrize("firmware", FIRMWARES)
def test_pil_fw_gcs_port_sets_a_gain_before_the_flight_and_run_json_records_it(tmp_path,
                                                                               firmware):
    """pil-fw started by hand with --gcs, a gain set from a ground station before the bench
    comes, then flown by pil-run --external: run.json records the gain flown."""
    gcs = GcsClient()
    fw = PilFw(tmp_path, "--gcs", gcs.url, firmware=firmware)
    try:
        hb = gcs.wait("HEARTBEAT")
        assert hb.type == mavutil.mavlink.MAV_TYPE_QUADROTOR
        answer = gcs.set("MPC_XY_P", 1.125)
        assert (answer.param_id, answer.param_value) == ("MPC_XY_P", 1.125)
        # the ground station speaks to the simulator port too: it is not taken for the simulator
        other = mavutil.mavlink_connection(f"udpout:{fw.address}", dialect="common",
                                           source_system=255, source_component=190)
        other.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS,
                                 mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        time.sleep(0.3)
        r = run(SC, RunOptions(link="udp", external=True, peer=fw.address, duration=2.0,
                               out=tmp_path))
        assert r.status == "completed", r.reason
        flown = json.loads((r.run_dir / "run.json").read_text())["controller"]["reported"]
        assert flown["params"]["MPC_XY_P"] == 1.125
        again = gcs.set("MPC_XY_P", 3.0)
        assert again.param_value == 1.125  # after its flight: refused, the value in force
        other.close()
    finally:
        err = fw.stop()
        gcs.close()
    assert "gcs_heartbeat 1" in err and "param_set_in_flight 1" in err


def test_mavsdk_sees_a_px4_multicopter_in_offboard_with_parameters_and_mission(tmp_path):
    """MAVSDK, as a ground-station application would use it, against the bench's --gcs port."""
    from mavsdk import Autopilot, ComponentType, Configuration, Mavsdk, Vehicle
    from mavsdk.plugins.mission_raw import MissionRaw
    from mavsdk.plugins.param import Param
    from mavsdk.plugins.telemetry import FlightMode, Telemetry

    port = free_udp_port()
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
    done = {}
    flying = threading.Thread(target=lambda: done.setdefault("r", run(SC, RunOptions(
        duration=4.0, pace="realtime", out=tmp_path,
        outputs=[GcsOutput([f"udpout:127.0.0.1:{port}"])]))))
    flying.start()
    try:
        vehicle = sdk.first_autopilot(5.0)
        assert vehicle is not None and vehicle.get_system_id() == 1
        assert (vehicle.autopilot_type(), vehicle.vehicle_type()) == (Autopilot.PX4,
                                                                      Vehicle.MULTICOPTER)
        telemetry = Telemetry(vehicle)
        time.sleep(1.0)
        assert telemetry.flight_mode() == FlightMode.OFFBOARD
        position = telemetry.position()
        params = {p.name: p.value for p in Param(vehicle).get_all_params().float_params}
        items = MissionRaw(vehicle).download_mission()
    finally:
        flying.join()
        sdk.destroy()
    r = done["r"]
    assert r.status == "completed", r.reason
    assert abs(position.latitude_deg - HOME[0]) < 1e-3 and abs(position.longitude_deg
                                                              - HOME[1]) < 1e-3
    reported = json.loads((r.run_dir / "run.json").read_text())["controller"]["reported"]
    assert params == {k: _f32(v) for k, v in reported["params"].items()} | {
        "FW_FCS_ID": 0.0, "FW_RATE_HZ": 25.0}
    assert [i.seq for i in items] == list(range(5))  # a waypoint a second, 0 to 4 s
