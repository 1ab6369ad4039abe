"""The PX4 emulation (firmware_stub/px4.py) keeps PX4's rules, driven on a synthetic clock (no
timing is measured). The expected numbers and words are PX4-Autopilot's, typed here from its
source, not read from the emulation or from mavhil.px4:

- streams/HIL_ACTUATOR_CONTROLS.hpp: flags bit i for each motor output; mode from the control
  mode and vehicle status; time_usec = the outputs' timestamp (the autopilot's clock);
- mavlink_main.cpp, Mavlink::set_hil_enabled: configure_stream("HIL_ACTUATOR_CONTROLS", 200.0f);
- SimulatorMavlink.cpp: px4_clock_settime(imu.time_usec); msg->flags |= 1 (lockstep);
  request_hil_state_quaternion: param1 = 115, param2 = 5e3;
- SimulatorMavlink.hpp, SensorSource: ACCEL 0b111, GYRO 0b111000, MAG 0b111000000,
  BARO 0b1101000000000, taken only when (fields_updated & group) == group;
- px4_custom_mode.h: OFFBOARD = 6, AUTO = 4, AUTO_LAND = 6; custom_mode = main << 16 | sub << 24;
- Commander::arm / printRejectMode: "Arming denied: Resolve system health failures first",
  "Switching to Offboard is currently not available" (to component 190 only);
- commander_params.c: COM_OF_LOSS_T 1.0 s.
"""

from __future__ import annotations

import math

import pytest
from fake_autopilot import _airframe
from pymavlink.dialects.v20 import common as mavlink

from firmware_stub.airframe import Airframe
from firmware_stub.inertial import InertialEstimator
from firmware_stub.px4 import Px4Emulator

G = 9.80665
ALL_FIELDS = 0b1111111111111  # every group of HIL_SENSOR, and diff pressure
NO_BARO_TEMPERATURE = ALL_FIELDS & ~(1 << 12)  # the baro group without its temperature bit
OFFBOARD = 6 << 16
AUTO_LAND = (4 << 16) | (6 << 24)
TEMPORARILY_REJECTED, ACCEPTED = 1, 0
ARM, SET_MODE = 400, 176
HOME = (473977420, 85455940, 488000)  # 1e-7 deg, 1e-7 deg, mm


class Host:
    """The simulator's side: packs what it sends, reads what the emulation answers."""

    def __init__(self, emu: Px4Emulator, component: int = 1) -> None:
        self.emu = emu
        self.mav = mavlink.MAVLink(None, srcSystem=250, srcComponent=component)
        self.reader = mavlink.MAVLink(None)
        self.got: list = []
        self.gcs(0.0)

    def gcs(self, t: float) -> None:
        """The ground station's HEARTBEAT: PX4 sends STATUSTEXT only while it hears one."""
        self.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS,
                                                    mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3),
                  t)

    def send(self, msg, t: float, channel: str = "api") -> None:
        self.emu.receive(channel, msg.pack(self.mav), t)
        self.emu.tick(t)
        for ch in ("sim", "api"):
            self.got += self.reader.parse_buffer(self.emu.take(ch)) or []

    def sensor(self, t: float, fields: int = ALL_FIELDS, time_usec: int | None = None,
               channel: str = "api") -> None:
        """At rest on the ground, level, facing north."""
        usec = int(round(t * 1e6)) if time_usec is None else time_usec
        self.send(mavlink.MAVLink_hil_sensor_message(
            usec, 0.0, 0.0, -G, 0.0, 0.0, 0.0, 0.2144, 0.0094, 0.4294, 955.0, 0.0, 488.0,
            12.0, fields, 0), t, channel)

    def gps(self, t: float, channel: str = "api") -> None:
        self.send(mavlink.MAVLink_hil_gps_message(
            int(t * 1e6), 3, HOME[0], HOME[1], HOME[2], 100, 100, 0, 0, 0, 0, 65535, 12),
            t, channel)

    def setpoint(self, t: float) -> None:
        self.send(mavlink.MAVLink_set_position_target_local_ned_message(
            int(t * 1000), 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            0.0, 0.0, 0.0, 0.0, 0.0), t)

    def command(self, t: float, command: int, *params: float) -> int:
        before = len(self.got)
        p = (list(params) + [0.0] * 7)[:7]
        self.send(mavlink.MAVLink_command_long_message(1, 1, command, 0, *p), t)
        acks = [m for m in self.got[before:] if m.get_type() == "COMMAND_ACK"]
        assert len(acks) == 1 and acks[0].command == command
        return acks[0].result

    def texts(self) -> list[str]:
        """STATUSTEXTs, chunks of one id joined (MAVLink's STATUSTEXT id and chunk_seq)."""
        out, last = [], None
        for m in self.of("STATUSTEXT"):
            if last is not None and m.id == last.id and m.chunk_seq == last.chunk_seq + 1:
                out[-1] += m.text
            else:
                out.append(m.text)
            last = m
        return out

    def of(self, mtype: str) -> list:
        return [m for m in self.got if m.get_type() == mtype]

    def fly_preflight(self, t0: float, seconds: float, setpoints: bool,
                      fields: int = ALL_FIELDS) -> float:
        """Sensors at 250 Hz, GPS at 10 Hz (and setpoints at 25 Hz) for ``seconds``."""
        k = 0
        t = t0
        while t < t0 + seconds:
            t = t0 + k / 250.0
            self.sensor(t, fields)
            if k % 25 == 0:
                self.gps(t)
            if setpoints and k % 10 == 0:
                self.setpoint(t)
            if k % 250 == 0:
                self.gcs(t)
            k += 1
        return t


def emulator(mode: str = "hitl", **kw) -> Px4Emulator:
    kw.setdefault("gps_check_s", 0.5)
    return Px4Emulator(Airframe.from_mapping(_airframe()), mode, 250.0, **kw)


def test_arming_and_offboard_are_refused_without_a_setpoint_stream():
    host = Host(emulator())
    t = host.fly_preflight(0.0, 1.0, setpoints=False)
    assert host.command(t, SET_MODE, 1, 6) == TEMPORARILY_REJECTED
    assert host.command(t, ARM, 1) == TEMPORARILY_REJECTED  # POSCTL needs manual control
    assert host.texts()[-1] == "Arming denied: Resolve system health failures first"
    t = host.fly_preflight(t, 1.5, setpoints=True)  # a stream, then OFFBOARD and arming
    assert host.command(t, SET_MODE, 1, 6) == ACCEPTED
    assert host.command(t, ARM, 1) == ACCEPTED
    assert host.of("HEARTBEAT")[-1].custom_mode == OFFBOARD or host.emu.nav == OFFBOARD
    host.fly_preflight(t, 1.5, setpoints=False)  # the stream stops: past COM_OF_LOSS_T
    assert host.emu.nav == AUTO_LAND


def test_a_refused_mode_switch_is_explained_to_a_mission_planner_only():
    for component, explained in ((1, False), (190, True)):
        host = Host(emulator(), component)
        t = host.fly_preflight(0.0, 1.0, setpoints=False)
        assert host.command(t, SET_MODE, 1, 6) == TEMPORARILY_REJECTED
        said = "Switching to Offboard is currently not available" in host.texts()
        assert said == explained, component


def test_a_partial_sensor_group_is_not_taken():
    """HIL_SENSOR without the baro's temperature bit: PX4 takes no baro sample, so its checks
    fail and arming is refused although everything else is as in a good flight."""
    host = Host(emulator())
    t = host.fly_preflight(0.0, 1.5, setpoints=True, fields=NO_BARO_TEMPERATURE)
    assert host.command(t, SET_MODE, 1, 6) == ACCEPTED
    assert host.command(t, ARM, 1) == TEMPORARILY_REJECTED
    assert host.emu.counts["ignored_groups"] > 0


def test_disarming_in_the_air_needs_the_force_code():
    host = Host(emulator())
    t = host.fly_preflight(0.0, 1.5, setpoints=True)
    host.command(t, SET_MODE, 1, 6)
    host.command(t, ARM, 1)
    host.emu.landed = False  # as after a take-off
    assert host.command(t, ARM, 0) == TEMPORARILY_REJECTED
    assert host.texts()[-1] == "Disarming denied: not landed"
    assert host.command(t, ARM, 0, 21196) == ACCEPTED
    assert not host.emu.armed


def test_hitl_actuators_stream_at_200_hz_on_the_autopilots_clock_with_the_motor_bitmask():
    """Sensors at 250 Hz for 2 s of the autopilot's clock, the streams polled at 1 kHz: 200
    HIL_ACTUATOR_CONTROLS a second, stamped with the autopilot's time, not the sensor's
    time_usec (which is held at 42 here), flags 0b1111 on a quadrotor."""
    host = Host(emulator("hitl"))
    for ms in range(2000):
        t = ms / 1000.0
        if ms % 4 == 0:
            host.sensor(t, time_usec=42)
        else:
            host.emu.tick(t)
            host.got += host.reader.parse_buffer(host.emu.take("api")) or []
    act = host.of("HIL_ACTUATOR_CONTROLS")
    assert abs(len(act) - 400) <= 1
    assert all(m.flags == 0b1111 for m in act)
    assert all(m.time_usec != 42 for m in act)
    assert act[-1].time_usec >= 1_990_000  # the autopilot's own clock, us since its boot
    hil, custom = mavlink.MAV_MODE_FLAG_HIL_ENABLED, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert all(m.mode & hil and m.mode & custom for m in act)
    assert not any(m.mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED for m in act)
    assert host.of("HIL_STATE_QUATERNION") == [] and host.of("COMMAND_LONG") == []


def test_sitl_answers_each_sensor_in_lockstep_on_the_simulators_clock():
    host = Host(emulator("sitl"))
    host.emu.connect(0.0)
    host.got += host.reader.parse_buffer(host.emu.take("sim")) or []
    ask = host.of("COMMAND_LONG")  # SimulatorMavlink::request_hil_state_quaternion
    assert [(m.command, m.param1, m.param2) for m in ask] == [(511, 115, 5000)]
    for k in range(1, 51):
        host.sensor(123.0, time_usec=4000 * k, channel="sim")  # the caller's clock is ignored
    act = host.of("HIL_ACTUATOR_CONTROLS")
    assert [m.time_usec for m in act] == [4000 * k for k in range(1, 51)]
    assert all(m.flags & 1 for m in act)
    assert all(m.mode == 1 for m in act)  # custom mode enabled, not armed


def test_sitl_simulator_link_carries_no_commands():
    """SimulatorMavlink::handle_message knows sensors only: an arm command there is not
    answered; the API link answers it."""
    host = Host(emulator("sitl"))
    host.emu.connect(0.0)
    before = len(host.got)
    host.send(mavlink.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0), 0.0,
              "sim")
    assert [m for m in host.got[before:] if m.get_type() == "COMMAND_ACK"] == []
    assert host.command(0.0, ARM, 1) == TEMPORARILY_REJECTED


def test_statustext_goes_out_only_to_a_ground_station_in_chunks():
    """A refusal's 51-character text: two STATUSTEXTs of one id, 50 characters and 1; none
    once the GCS HEARTBEAT has not been heard for 2.5 s (HEARTBEAT_TIMEOUT_US)."""
    host = Host(emulator())
    host.fly_preflight(0.0, 0.5, setpoints=False)
    host.command(0.5, ARM, 1)
    chunks = host.of("STATUSTEXT")
    assert [(len(m.text), m.chunk_seq) for m in chunks] == [(50, 0), (1, 1)]
    assert chunks[0].id == chunks[1].id
    t = 0.5
    for k in range(1, 800):  # 3.2 s of sensors, no GCS HEARTBEAT
        t = 0.5 + k / 250.0
        host.sensor(t)
    before = len(host.of("STATUSTEXT"))
    assert host.command(t, ARM, 1) == TEMPORARILY_REJECTED
    assert len(host.of("STATUSTEXT")) == before


def test_sys_hitl_is_reported_bytewise():
    """PX4's INT32 parameters travel as the int's bytes in the float field."""
    import struct

    for mode, want in (("hitl", 1), ("sitl", 0)):
        host = Host(emulator(mode))
        host.send(mavlink.MAVLink_param_request_read_message(1, 1, b"SYS_HITL", -1), 0.0)
        (value,) = host.of("PARAM_VALUE")
        assert value.param_type == mavlink.MAV_PARAM_TYPE_INT32
        assert struct.unpack("<i", struct.pack("<f", value.param_value))[0] == want


# -- the estimator (firmware_stub/inertial.py) on synthetic IMU samples ----------------------------
# Expected values from the filter's and the motion's mathematics, not from the estimator's output.
# The bench's field (pil_bench/sensors.MAG_NED) and scenario1's gyro bias, typed here.
MAG_NED = (0.2144, 0.0094, 0.4294)
BIAS = (0.002, -0.002, 0.001)  # rad/s
IMU_HZ, GPS_EVERY = 250, 25  # the bench's sensor rate and HIL_GPS at 10 Hz
EARTH_RADIUS = 6378137.0


def _dcm(roll: float, pitch: float, yaw: float):
    """Body FRD to NED (ZYX Euler), as rows."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return ((cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy),
            (cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy),
            (-sp, sr * cp, cr * cp))


def _to_body(r, v):
    return tuple(r[0][i] * v[0] + r[1][i] * v[1] + r[2][i] * v[2] for i in range(3))


def _tilt_error(est: InertialEstimator, r) -> float:
    """The angle between the estimated and the true body down axis, in NED: what gravity and
    the GPS can show (yaw is the magnetometer's)."""
    w, x, y, z = est.q
    d = (2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y))
    t = (r[0][2], r[1][2], r[2][2])
    c = (d[1] * t[2] - d[2] * t[1], d[2] * t[0] - d[0] * t[2], d[0] * t[1] - d[1] * t[0])
    return math.atan2(math.sqrt(sum(v * v for v in c)), sum(a * b for a, b in zip(d, t)))


def _fly_estimator(est: InertialEstimator, seconds: float, r, accel, acc_ned=(0.0, 0.0, 0.0),
                   vel0=(0.0, 0.0, 0.0), gps: bool = True):
    """IMU samples of a vehicle at the constant attitude ``r`` with the constant specific force
    ``accel`` (body), gyro = BIAS, the field rotated into body; with ``gps``, a fix every 10th of
    a second (before that step's IMU sample, as the bench sends them) of the motion
    v = vel0 + acc_ned t from HOME. Yields (t, tilt error) once per fix interval."""
    mag = _to_body(r, MAG_NED)
    lat0, lon0 = HOME[0] * 1e-7, HOME[1] * 1e-7
    for k in range(int(seconds * IMU_HZ)):
        t = k / IMU_HZ
        if gps and k % GPS_EVERY == 0:
            v = [vel0[i] + acc_ned[i] * t for i in range(3)]
            p = [vel0[i] * t + 0.5 * acc_ned[i] * t * t for i in range(3)]
            lat = lat0 + math.degrees(p[0] / EARTH_RADIUS)
            lon = lon0 + math.degrees(p[1] / (EARTH_RADIUS * math.cos(math.radians(lat0))))
            est.on_gps(t, mavlink.MAVLink_hil_gps_message(
                int(t * 1e6), 3, round(lat * 1e7), round(lon * 1e7),
                round(HOME[2] - p[2] * 1000), 100, 100, 0, round(v[0] * 100),
                round(v[1] * 100), round(v[2] * 100), 65535, 12))
        est.on_imu(1.0 / IMU_HZ, BIAS, accel, mag)
        if k % GPS_EVERY == 0:
            yield t, _tilt_error(est, r)


def _set_attitude(est: InertialEstimator, roll: float, pitch: float, yaw: float) -> None:
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    est.q[:] = [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


@pytest.mark.parametrize("gps", [True, False], ids=["gps-at-rest", "no-gps"])
def test_at_rest_the_tilt_error_dies_out_and_the_gyro_bias_is_learned(gps):
    """Level and still, facing north (specific force (0, 0, -g), gyro = the bias), the estimate
    started 0.1 rad off in roll and -0.05 in pitch: with GPS fixes of no motion, or with none
    (gravity alone), the tilt error falls under 0.01 rad within 10 s and stays there, and the
    learned bias is the true one.

    Why these bounds: per axis the error of a proportional-integral complementary filter obeys
    e'' + KP e' + KI e = 0; with KP = 1 1/s, KI = 0.2 1/s^2 its poles are 0.28 and 0.72 1/s, and
    from e(0) = 0.112 rad (the two errors together), e'(0) = -KP e(0) it is 0.112 (1.62 e^-0.72t
    - 0.62 e^-0.28t): 0.004 rad at 10 s; the unlearned bias adds at most 0.002/(0.72 - 0.28)
    e^-0.28t, 0.0003 rad at 10 s. After 60 s both modes have decayed by e^-16 or more, the yaw
    loop's (KP_YAW = 0.5: decay 0.25 1/s) by e^-15: the bias is learned to within 5 % of its
    smallest axis. A filter that never corrects the tilt keeps 0.1 rad and drifts with the bias."""
    est = InertialEstimator(0.3)
    level = _dcm(0.0, 0.0, 0.0)
    est.on_imu(1.0 / IMU_HZ, BIAS, (0.0, 0.0, -G), MAG_NED)  # the alignment, from gravity
    _set_attitude(est, 0.1, -0.05, 0.0)
    errors = list(_fly_estimator(est, 60.0, level, (0.0, 0.0, -G), gps=gps))
    late = [e for t, e in errors if t >= 10.0]
    assert max(late) < 0.01, max(late)
    for learned, true in zip(est.bias, BIAS):
        assert abs(learned - true) < 5e-5, (est.bias, BIAS)


def test_in_constant_acceleration_the_tilt_stays_the_true_one():
    """A straight line at a constant acceleration (1.2, -0.6, -0.3) m/s^2 NED from 1 m/s north,
    GPS fixes consistent with it: the vehicle holds the attitude whose thrust makes that
    acceleration, specific force f = a - g along its body z axis, a tilt of 0.13 rad from level.
    Started at the true attitude with the gyro bias unlearned, the estimate stays within 0.01
    rad of the true tilt for 40 s, where a filter taking the specific force for gravity would
    settle 0.13 rad off (atan(|a_h| / (g - a_d))) and one integrating the gyro alone would drift
    0.11 rad (0.0028 rad/s of horizontal bias). The bound: the unlearned bias's transient is
    under |b_h| / KP = 2.8 mrad (KP = 1 1/s), the GPS velocity's cm/s rounding over a 0.1 s
    interval 0.04 m/s^2, 4 mrad per fix and about 1 mrad once the filter's 1 s averages it. The
    bias is learned as at rest."""
    a = (1.2, -0.6, -0.3)
    f = (a[0], a[1], a[2] - G)
    fn = math.sqrt(sum(v * v for v in f))
    roll, pitch = math.asin(a[1] / fn), math.atan2(-a[0], G - a[2])
    r = _dcm(roll, pitch, 0.0)
    # the attitude's thrust axis carries exactly f: the scene is consistent
    assert [r[i][2] * -fn for i in range(3)] == pytest.approx(f, abs=1e-12)
    est = InertialEstimator(0.3)
    est.on_imu(1.0 / IMU_HZ, BIAS, (0.0, 0.0, -fn), _to_body(r, MAG_NED))
    _set_attitude(est, roll, pitch, 0.0)
    assert _tilt_error(est, r) < 1e-9
    errors = [e for _, e in _fly_estimator(est, 40.0, r, (0.0, 0.0, -fn), acc_ned=a,
                                           vel0=(1.0, 0.0, 0.0))]
    assert max(errors) < 0.01, max(errors)
    for learned, true in zip(est.bias, BIAS):
        assert abs(learned - true) < 1e-4, (est.bias, BIAS)
