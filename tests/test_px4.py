"""The px4 profile end to end against the PX4 emulation, as an external PX4 (a thread on a pty
for HITL, a TCP client for SITL) and as pil-fw --behave started by the bench; its failure paths;
the wire budget. Expected values from PX4's source (typed here, see test_px4_emulation.py) or the
MAVLink common message set, never read from the profile."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from fake_autopilot import FakeAutopilot
from px4_autopilot import Px4Thread, free_tcp_port
from pymavlink import mavutil

from pil_bench.autopilot.px4 import thinned, wire_budget
from pil_bench.bench import RunOptions, run
from pil_bench.cli import main as pil_run
from pil_bench.recorder import read_steps
from pil_bench.scenario import load_scenario

SC = load_scenario("scenario1").nominal()  # on the ground at 0, up to 1 m within seconds
DURATION = 2.0
HOST_SYSID = 250
# SimulatorMavlink.hpp, SensorSource
GROUPS = {"accel": 0b111, "gyro": 0b111000, "mag": 0b111000000, "baro": 0b1101000000000}
OFFBOARD = 6 << 16  # px4_custom_mode.h: PX4_CUSTOM_MAIN_MODE_OFFBOARD in custom_mode
# MAVLink common.xml payload lengths, extensions included: HIL_SENSOR 65, HIL_GPS 39,
# HIL_STATE_QUATERNION 64, SET_POSITION_TARGET_LOCAL_NED 53, HEARTBEAT 9; a MAVLink 2 frame
# adds 10 bytes of header and 2 of CRC.
FRAME = {"HIL_SENSOR": 77, "HIL_GPS": 51, "HIL_STATE_QUATERNION": 76,
         "SET_POSITION_TARGET_LOCAL_NED": 65, "HEARTBEAT": 21}


def _fly(tmp, kind: str, thread: dict | None = None, **opts):
    """One flight against a Px4Thread: (result, the thread's emulator)."""
    opts = dict(duration=DURATION, out=tmp, answer_timeout=0.1, retries=20) | opts
    if kind == "hitl":
        with Px4Thread("hitl", **(thread or {})) as px4:
            r = run(SC, RunOptions(link="serial", external=True, device=px4.device,
                                   autopilot="px4", **opts))
    else:
        port = free_tcp_port()
        with Px4Thread("sitl", sim_port=port, **(thread or {})) as px4:
            r = run(SC, RunOptions(link="tcp", external=True, bind=f"127.0.0.1:{port}",
                                   api_bind="127.0.0.1:0", api_peer=f"127.0.0.1:{px4.api_port}",
                                   autopilot="px4", **opts))
    return r, px4.emu


def _tlog(run_dir):
    """Every message of the tlog in order, with who sent it (True: the bench)."""
    log = mavutil.mavlink_connection(str(run_dir / "mavlink.tlog"))
    out = []
    while (msg := log.recv_match()) is not None:
        if msg.get_type() != "BAD_DATA":
            out.append((msg.get_srcSystem() == HOST_SYSID, msg))
    return out


def _events(run_dir) -> list[dict]:
    return [json.loads(line) for line in (run_dir / "events.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def sitl(tmp_path_factory):
    return _fly(tmp_path_factory.mktemp("sitl"), "sitl")


@pytest.fixture(scope="module")
def hitl(tmp_path_factory):
    return _fly(tmp_path_factory.mktemp("hitl"), "hitl", px4_end="disarm",
                log_rows="every-step")


def test_sitl_flies_the_mission_and_lands(sitl):
    r, emu = sitl
    assert r.status == "completed", r.reason
    kinds = [(e["kind"], e.get("phase"), e.get("command"), e.get("result"), e.get("text"))
             for e in _events(r.run_dir)]
    phases = [p for k, p, *_ in kinds if k == "phase"]
    assert phases == ["estimator", "setpoints", "offboard", "arm", "mission", "end"]
    acks = [(c, res) for k, _, c, res, _ in kinds if k == "command_ack"]
    assert acks == [("MAV_CMD_DO_SET_MODE", "MAV_RESULT_ACCEPTED")] * 1 \
        + [("MAV_CMD_COMPONENT_ARM_DISARM", "MAV_RESULT_ACCEPTED"),
           ("MAV_CMD_DO_SET_MODE", "MAV_RESULT_ACCEPTED")]
    assert "Disarmed by landing" in [t for k, *_, t in kinds if k == "statustext"]
    assert not emu.armed
    info = json.loads((r.run_dir / "run.json").read_text())
    assert info["autopilot"]["profile"] == "px4" and info["px4"]["mode"] == "sitl"
    assert info["controller"]["reported"]["autopilot"] == "MAV_AUTOPILOT_PX4"


def test_sitl_next_sensor_only_after_the_lockstep_answer(sitl):
    """Once PX4 has answered, the next HIL_SENSOR goes out only after the HIL_ACTUATOR_CONTROLS
    with the lockstep flag stamped with the previous one's time_usec (PX4's clock under
    lockstep); the sensors' time_usec advance by one 250 Hz step from 4000 us."""
    r, _ = sitl
    seq = [(mine, m.time_usec, m.get_type() == "HIL_ACTUATOR_CONTROLS" and m.flags & 1)
           for mine, m in _tlog(r.run_dir)
           if m.get_type() in ("HIL_SENSOR", "HIL_ACTUATOR_CONTROLS")]
    sensors = [t for mine, t, _ in seq if mine]
    assert sensors == [4000 * (k + 1) for k in range(len(sensors))]
    first = next(i for i, (mine, _, _) in enumerate(seq) if not mine)
    ahead = max(i for i, (mine, _, _) in enumerate(seq[:first]) if mine)  # sent before it
    last, answered = None, True
    for mine, t, lockstep in seq[ahead:]:
        if mine:
            assert answered, f"HIL_SENSOR {t} before the answer to {last}"
            last, answered = t, False
        elif lockstep and t == last:
            answered = True
    assert len(sensors) > 1000


def test_sitl_rates_as_px4_asks(sitl):
    """HIL_GPS at 10 Hz, HIL_STATE_QUATERNION at the 200 Hz PX4 asks for (5000 us), a
    setpoint at the scenario's 25 Hz, per 250 Hz of HIL_SENSOR; every sensor group complete."""
    r, _ = sitl
    out = [m for mine, m in _tlog(r.run_dir) if mine]
    n = sum(m.get_type() == "HIL_SENSOR" for m in out)
    for mtype, hz in (("HIL_GPS", 10), ("HIL_STATE_QUATERNION", 200),
                      ("SET_POSITION_TARGET_LOCAL_NED", 25)):
        assert abs(sum(m.get_type() == mtype for m in out) - n * hz / 250) <= 1, mtype
    for m in out:
        if m.get_type() == "HIL_SENSOR":
            assert all(m.fields_updated & g == g for g in GROUPS.values())


def test_setpoints_stream_before_offboard_and_arming(sitl):
    """At least a second of setpoints before MAV_CMD_DO_SET_MODE (OFFBOARD, custom main mode 6),
    arming only once PX4 has accepted it, setpoints on through the mission."""
    r, _ = sitl
    log = _tlog(r.run_dir)
    order = [(m.get_type(), getattr(m, "command", None), getattr(m, "param2", None))
             for _, m in log if m.get_type() in ("SET_POSITION_TARGET_LOCAL_NED",
                                                 "COMMAND_LONG", "COMMAND_ACK")]
    offboard = order.index(("COMMAND_LONG", 176, 6.0))
    assert sum(t == "SET_POSITION_TARGET_LOCAL_NED" for t, *_ in order[:offboard]) >= 25
    ack = order.index(("COMMAND_ACK", 176, None))
    arm = next(i for i, o in enumerate(order) if o[:2] == ("COMMAND_LONG", 400))
    assert offboard < ack < arm
    assert sum(t == "SET_POSITION_TARGET_LOCAL_NED" for t, *_ in order[arm:]) \
        >= 25 * DURATION


def test_px4s_view_beside_the_truth(sitl):
    """The rows carry what PX4 sent (ATTITUDE, LOCAL_POSITION_NED as z up, the HEARTBEAT's
    modes) beside the true state, and the estimator's error as their difference."""
    r, _ = sitl
    c = read_steps(r.run_dir)
    log = [m for mine, m in _tlog(r.run_dir) if not mine]
    rolls = {np.float32(m.roll) for m in log if m.get_type() == "ATTITUDE"}
    zs = {np.float32(m.z) for m in log if m.get_type() == "LOCAL_POSITION_NED"}
    mission = c["phase"] == 1
    assert mission.sum() == DURATION * 25 and c["t"][mission][0] == 0.0
    assert all(np.float32(v) in rolls for v in c["px4_roll"][mission])
    assert all(np.float32(-v) in zs for v in c["px4_z"][mission])
    assert np.array_equal(c["px4_err_x"], c["px4_x"] - c["x"])
    assert np.array_equal(c["px4_err_z"], c["px4_z"] - c["z"])
    assert np.all(c["px4_custom_mode"][mission] == OFFBOARD)
    assert np.all(c["px4_armed"][mission] == 1.0)


def test_hitl_mission_with_latest_command_and_forced_disarm(hitl):
    """HITL: a row per plant step (--log-rows every-step); the emulation's flags carry its
    motor bitmask 0b1111, whose bit 0 is the LOCKSTEP bit's, and the bench flies on it without
    matching anything; no HIL_STATE_QUATERNION (PX4 asks for none in HITL)."""
    r, emu = hitl
    assert r.status == "completed", r.reason
    c = read_steps(r.run_dir)
    assert (c["phase"] == 1).sum() == DURATION * 250
    log = _tlog(r.run_dir)
    act = [m for mine, m in log if not mine and m.get_type() == "HIL_ACTUATOR_CONTROLS"]
    assert act and all(m.flags == 0b1111 for m in act)
    assert not any(m.get_type() == "HIL_STATE_QUATERNION" for mine, m in log if mine)
    assert np.max(c["z"]) > 0.1  # it took off
    info = json.loads((r.run_dir / "run.json").read_text())
    wire = info["px4"]["wire"]["asked"]
    assert wire["bytes_per_s"] == 250 * 77 + 10 * 51 + 25 * 65 + 21
    assert info["controller"]["reported"]["params"]["SYS_HITL"] == 1
    assert not emu.armed


def test_hitl_motors_at_zero_without_the_armed_bit(tmp_path):
    """An autopilot that runs its motors but reports the armed bit cleared in
    HIL_ACTUATOR_CONTROLS.mode: the bench applies zero."""
    from firmware_stub.px4 import Px4Emulator

    class NoArmedBit(Px4Emulator):
        def _send(self, channel, msg):
            if msg.get_type() == "HIL_ACTUATOR_CONTROLS":
                msg.mode &= ~128
            super()._send(channel, msg)

    r, emu = _fly(tmp_path, "hitl", dict(emulator_class=NoArmedBit), px4_end="disarm",
                  duration=1.0)
    assert r.status == "completed", r.reason
    c = read_steps(r.run_dir)
    assert emu.counts["actuator_controls"] > 0
    for m in ("m0", "m1", "m2", "m3"):
        assert np.all(c[m] == 0.0)
    assert np.all(c["z"] == 0.0)


@pytest.mark.parametrize("link", ["tcp", "serial"])
def test_the_bench_starts_pil_fw_behaving_as_px4(tmp_path, link):
    """Without --external the bench starts pil-fw --behave px4-sitl (over TCP) or px4-hitl (on
    a pty cable): what pil-fw counts is what the bench's tlog holds."""
    r = run(SC, RunOptions(link=link, autopilot="px4", duration=1.0, out=tmp_path,
                           emulation_gps_check=0.3, px4_end="disarm"))
    assert r.status == "completed", r.reason
    summary = (r.run_dir / "firmware.log").read_text().strip().splitlines()[-1]
    sent = sum(mine and m.get_type() == "HIL_SENSOR" for mine, m in _tlog(r.run_dir))
    behave = "px4-sitl" if link == "tcp" else "px4-hitl"
    assert summary.startswith(f"pil-fw: {behave}: {sent} HIL_SENSOR,"), summary


def test_a_shortened_sitl_flight_lands_and_stays_upright_until_disarmed(tmp_path):
    """A scenario cut short ends in AUTO.LAND from wherever it is, drifting and turning, in the
    scenario's wind with its gyro bias: PX4 lands, and on the ground the vehicle is held still
    (no velocity and no body rates for the gyro and GPS to read) and upright (under the
    vehicle's crash tilt) until PX4 disarms by landing, motors at zero."""
    sc = load_scenario("scenario1")
    r = run(sc, RunOptions(link="tcp", autopilot="px4", duration=3.0, out=tmp_path,
                           emulation_gps_check=0.3))
    assert r.status == "completed", r.reason
    texts = [e.get("text") for e in _events(r.run_dir) if e["kind"] == "statustext"]
    assert "Disarmed by landing" in texts
    c = read_steps(r.run_dir)
    flew = np.flatnonzero(c["z"] > 0.0)
    assert flew.size and flew[-1] < len(c["z"]) - 1, "never took off, or never came down"
    ground = slice(flew[-1] + 1, None)
    assert np.all(c["phase"][ground] == 2)  # the touchdown is AUTO.LAND's, after the mission
    assert np.all(c["z"][ground] == 0.0)
    for k in ("p", "q", "r", "vx", "vy", "vz"):
        assert np.all(c[k][ground] == 0.0), k
    tilt = np.degrees(np.arccos(np.cos(c["phi"][ground]) * np.cos(c["theta"][ground])))
    assert np.all(tilt < sc.vehicle["limits"]["crash_tilt_deg"])
    assert c["armed"][-1] == 0.0
    for m in ("m0", "m1", "m2", "m3"):
        assert c[m][-1] == 0.0


def test_pil_run_listens_for_sitl_where_bind_says(tmp_path):
    """--bind picks the TCP port PX4 SITL connects to (instance N's 4560 + N); run.json and the
    summary name it and the client that connected."""
    port = free_tcp_port()
    assert pil_run(["scenario1", "--autopilot", "px4", "--link", "tcp", "--bind",
                    f"127.0.0.1:{port}", "--duration", "1", "--emulation-gps-check", "0.3",
                    "--px4-end", "disarm", "--quiet", "--out", str(tmp_path)]) == 0
    info = json.loads(next(tmp_path.glob("*/run.json")).read_text())
    where, _, client = info["autopilot"]["where"].partition(", client 127.0.0.1:")
    assert where == f"tcp 127.0.0.1:{port}" and client.isdigit()
    assert info["link"]["endpoint"] == info["autopilot"]["where"]


# -- failure paths: a one-line reason, a complete run folder ---------------------------------
def _complete_folder(r) -> dict:
    info = json.loads((r.run_dir / "run.json").read_text())
    assert info["status"] == r.status and info["reason"] == r.reason
    assert "\n" not in r.reason
    for name in ("steps.parquet", "mavlink.tlog", "events.jsonl", "columns.json"):
        assert (r.run_dir / name).is_file(), name
    return info


def test_missing_px4_heartbeat(tmp_path):
    r, _ = _fly(tmp_path, "hitl", dict(mute=True), handshake_timeout=1.0)
    assert r.status == "failed"
    assert r.reason.startswith("nothing flown: no HEARTBEAT from the autopilot within 1 s on "
                               "serial ")
    _complete_folder(r)


def test_refused_arm_ends_with_px4s_words(tmp_path):
    r, _ = _fly(tmp_path, "hitl", dict(health_failures=("Preflight Fail: Accel Sensor 0 "
                                                        "missing",)))
    assert r.status == "failed"
    assert r.reason.startswith("nothing flown: PX4 refused to arm (COMMAND_ACK "
                               "MAV_RESULT_TEMPORARILY_REJECTED): Preflight Fail: Accel Sensor "
                               "0 missing; Arming denied: Resolve system health failures first")
    _complete_folder(r)
    acks = [e for e in _events(r.run_dir) if e["kind"] == "command_ack"]
    assert acks[-1]["result"] == "MAV_RESULT_TEMPORARILY_REJECTED"


@pytest.mark.parametrize("kind,how,says,opts", [
    # HITL holds PX4's last command while it waits (as a real HITL link does): 0.2 s of it, not
    # the default 2 s, so that a vehicle taking off is not flipped by a stale command first
    # (on a loaded machine it was: "diverged", the test's subject never reached)
    ("hitl", "silent", "lost the link to PX4: nothing received for 0.2 s",
     dict(answer_timeout=0.05, retries=4)),
    ("sitl", "silent", "PX4 stopped answering: no HIL_ACTUATOR_CONTROLS", {}),
    ("sitl", "cut", "the autopilot closed the TCP connection", {}),
])
def test_link_lost_mid_flight(tmp_path, kind, how, says, opts):
    r, _ = _fly(tmp_path, kind, dict(fail_when=lambda e: e.armed and e.clock - e.armed_at > 0.5,
                                     how=how), duration=6.0, **opts)
    assert r.status == "failed"
    assert says in r.reason, r.reason
    _complete_folder(r)
    assert read_steps(r.run_dir)["t"].size > 0  # the rows flown until then


def test_not_px4_on_the_line(tmp_path):
    """An autopilot that is not PX4 heartbeats back to the ground station the px4 profile is
    (as ArduPilot does, unprompted); the px4 profile says it is not PX4 and stops."""
    with FakeAutopilot("pty", hook=lambda ep, reply: reply or ep.heartbeat()) as fw:
        r = run(SC, RunOptions(link="serial", external=True, device=fw.address,
                               autopilot="px4", duration=1.0, out=tmp_path))
    assert r.status == "failed"
    assert "is not PX4: its HEARTBEAT says MAV_AUTOPILOT_GENERIC" in r.reason


def test_our_contract_on_the_line_stays_silent_and_the_reason_says_why(tmp_path):
    """Our contract's autopilot never takes a ground station's HEARTBEAT, the px4 profile's, for
    its simulator's (issue 23): it stays silent, and the reason names --autopilot pil."""
    with FakeAutopilot("pty") as fw:
        r = run(SC, RunOptions(link="serial", external=True, device=fw.address,
                               autopilot="px4", duration=1.0, out=tmp_path,
                               handshake_timeout=1.0))
        rejected = dict(fw.ep.rejected)
    assert r.status == "failed"
    assert "no HEARTBEAT" in r.reason and "give them --autopilot pil" in r.reason, r.reason
    assert rejected.get("gcs_heartbeat", 0) >= 1 and fw.ep.peer is None


# -- the wire budget -------------------------------------------------------------------------
def test_wire_budget_by_hand():
    rates = {"HIL_SENSOR": 250.0, "HIL_GPS": 10.0, "SET_POSITION_TARGET_LOCAL_NED": 25.0,
             "HEARTBEAT": 1.0, "HIL_STATE_QUATERNION": 200.0}
    b = wire_budget(rates, 921600)
    need = 250 * 77 + 10 * 51 + 25 * 65 + 21 + 200 * 76
    assert b["bytes_per_s"] == need
    assert b["fraction"] == pytest.approx(need * 10 / 921600)


def test_thinning_takes_the_ground_truth_first_then_gps_down_to_5_hz():
    base = {"HIL_SENSOR": 250.0, "HIL_GPS": 10.0, "SET_POSITION_TARGET_LOCAL_NED": 25.0,
            "HEARTBEAT": 1.0}
    room = 0.8 * 300000 / 10 - (250 * 77 + 10 * 51 + 25 * 65 + 21)  # B/s left at 300000 baud
    got = thinned(base | {"HIL_STATE_QUATERNION": 200.0}, 300000)
    assert got["HIL_STATE_QUATERNION"] == math.floor(room / 76) and got["HIL_GPS"] == 10.0
    got = thinned(base | {"HIL_STATE_QUATERNION": 200.0}, 230400)  # no room: off, GPS 5 Hz
    assert got["HIL_STATE_QUATERNION"] == 0.0 and got["HIL_GPS"] == 5.0
    assert {k: got[k] for k in base if k != "HIL_GPS"} == {k: base[k] for k in base
                                                           if k != "HIL_GPS"}


@pytest.mark.parametrize("thin", [False, True])
def test_a_slow_serial_line_is_refused_before_flying(tmp_path, thin):
    """At 115200 baud the 250 Hz HIL_SENSOR alone needs 19250 B/s, 167 % of the line: refused,
    thinned or not; the figure is in run.json."""
    r, _ = _fly(tmp_path, "hitl", baud=115200, thin=thin)
    assert r.status == "failed" and r.reason.startswith("nothing flown: --baud: ")
    assert "115200 baud" in r.reason
    info = _complete_folder(r)
    assert info["px4"]["wire"]["asked"]["fraction"] == pytest.approx(
        (250 * 77 + 10 * 51 + 25 * 65 + 21) * 10 / 115200)
    assert read_steps(r.run_dir)["t"].size == 0


# -- what the command line refuses -----------------------------------------------------------
@pytest.mark.parametrize("argv,says", [
    (["--autopilot", "px4", "--link", "udp"], "--link: --autopilot px4 flies over serial"),
    (["--autopilot", "px4", "--link", "tcp", "--controller", "fcs2"],
     "--controller: PX4 flies its own controller"),
    (["--autopilot", "px4", "--link", "tcp", "--plant-rate", "260"],
     "--plant-rate: must be a whole multiple of the scenario's rate (25 Hz)"),
    (["--link", "tcp"], "--link: tcp is PX4 SITL's simulator link"),
])
def test_refused_on_the_command_line(tmp_path, capsys, argv, says):
    assert pil_run(["scenario1", "--out", str(tmp_path), "--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1


def test_the_emulations_tilt_stays_within_its_noise_under_the_gyro_bias(tmp_path):
    """Scenario1 with its gyro bias (0.002, -0.002, 0.001) rad/s flown short through the PX4
    emulation, takeoff to landing: PX4's roll and pitch stay within 0.01 rad of the truth. The
    bound: the estimator's attitude noise is about 1 mrad rms (the gyro's 0.005 rad/s at 250 Hz
    through a 1 1/s tilt gain, 0.2 mrad; the GPS velocity's cm/s rounding, 4 mrad per fix
    averaged over ten, 1 mrad), and ATTITUDE is one IMU step (4 ms) from the row's truth, 4 mrad
    at 1 rad/s; 0.01 rad is a few times both. An estimator that only integrated the gyro would
    drift 0.002 rad/s in each of roll and pitch, past 0.01 rad within the flight."""
    sc = load_scenario("scenario1")
    gyro = sc.data["sensors"]["gyro"]
    assert gyro["enabled"] and gyro["bias"][:2] == [0.002, -0.002]
    r = run(sc, RunOptions(link="tcp", autopilot="px4", duration=6.0, out=tmp_path,
                           emulation_gps_check=0.3))
    assert r.status == "completed", r.reason
    c = read_steps(r.run_dir)
    assert c["t"][-1] > 6.0  # the landing is in the rows too
    for k in ("px4_err_roll", "px4_err_pitch"):
        assert np.all(np.isfinite(c[k])), k
        assert np.abs(c[k]).max() < 0.01, (k, np.abs(c[k]).max())
