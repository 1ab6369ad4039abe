"""The simulated vehicle as an autopilot streams it to a ground station: MAVLink messages made from
the step rows, at PX4's rates, in simulated time (docs/outputs.md).

Rates: PX4's ``streams_mode_normal``, the default of a GCS MAVLink instance
(PX4-Autopilot src/modules/mavlink/mavlink_main.cpp, commit 002d0ab), HEARTBEAT at the constant
1 Hz of Mavlink::task_main and MISSION_CURRENT at the 1 s of MavlinkMissionManager. A stream
whose rate is above the step rate goes out at every step. Time is the step's: time_boot_ms and
time_usec count simulated time from the first step, so a lockstep run streams as fast as it
flies and a realtime run streams in real time.

What is sent is the truth of the simulation (ATTITUDE, LOCAL_POSITION_NED,
GLOBAL_POSITION_INT, VFR_HUD), the GPS the autopilot was sent (GPS_RAW_INT: the measured
position, as HIL_GPS carried it), the reference (POSITION_TARGET_LOCAL_NED) and the bench's state
(HEARTBEAT, SYS_STATUS, EXTENDED_SYS_STATE, HOME_POSITION, MISSION_CURRENT).
"""

from __future__ import annotations

import math
from operator import itemgetter

from mavhil import mavlink
from mavhil import px4 as P
from mavhil.codec import Packer
from mavhil.contract import FW_COMPID, FW_SYSID, TARGET_TYPEMASK

from .hil import GPS_EPH, GPS_EPV, GPS_FIX, GPS_NO_COG, GPS_SATELLITES
from .outputs import Flight, Output
from .sensors import ned_to_geodetic

STREAM_HZ = {
    "HEARTBEAT": 1.0, "SYS_STATUS": 1.0, "EXTENDED_SYS_STATE": 1.0, "ATTITUDE": 15.0,
    "LOCAL_POSITION_NED": 1.0, "GLOBAL_POSITION_INT": 5.0, "GPS_RAW_INT": 5.0, "VFR_HUD": 4.0,
    "POSITION_TARGET_LOCAL_NED": 1.5, "HOME_POSITION": 0.5, "MISSION_CURRENT": 1.0,
}
TLOG_STREAMS = ("GPS_RAW_INT", "GLOBAL_POSITION_INT")  # what every run's tlog carries
STREAM_CLASSES = {name: getattr(mavlink, f"MAVLink_{name.lower()}_message") for name in STREAM_HZ}
STREAM_PACKERS = {name: Packer(cls) for name, cls in STREAM_CLASSES.items()}
_FIELDS = {name: "_" + name.lower() for name in STREAM_HZ}  # Vehicle's method of each stream

# PX4's custom mode (mavhil.px4, from src/modules/commander/px4_custom_mode.h). The bench streams
# the reference as setpoints: PX4 calls that Offboard.
OFFBOARD = P.custom_mode(P.MAIN_OFFBOARD)
READY = P.custom_mode(P.MAIN_AUTO, P.SUB_AUTO_READY)
# the base_mode flags PX4 sets for its auto modes and Offboard (get_mavlink_navigation_mode)
AUTO_FLAGS = (mavlink.MAV_MODE_FLAG_AUTO_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
              | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED)
BASE_MODE = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_HIL_ENABLED \
    | AUTO_FLAGS
# the run's end as the vehicle's state
END_STATE = {"completed": mavlink.MAV_STATE_STANDBY, "interrupted": mavlink.MAV_STATE_STANDBY,
             "failed": mavlink.MAV_STATE_CRITICAL, "diverged": mavlink.MAV_STATE_EMERGENCY,
             "crashed": mavlink.MAV_STATE_CRITICAL}
END_SEVERITY = {"completed": mavlink.MAV_SEVERITY_INFO, "interrupted": mavlink.MAV_SEVERITY_NOTICE}
_SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            | mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
            | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
            | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
            | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
            | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
            | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
UNKNOWN_U16 = 65535
MISSION_ITEMS_MAX = 100  # the reference shown as at most this many waypoints, one a second


def new_mav() -> mavlink.MAVLink:
    """The vehicle's MAVLink channel: the autopilot's ids, a sequence of its own."""
    mav = mavlink.MAVLink(None, srcSystem=FW_SYSID, srcComponent=FW_COMPID)
    mav.robust_parsing = True
    return mav


def _cdeg(rad: float) -> int:
    return int(round(math.degrees(rad) * 100.0)) % 36000


def _e7(deg: float) -> int:
    return int(round(deg * 1e7))


class Schedule:
    """When each stream is due, in simulated time: at t = 0, then every 1/rate, or every step
    when the rate is above the step rate. A rate of 0 stops a stream."""

    def __init__(self, rates: dict[str, float]) -> None:
        self.rates = dict(rates)
        self.next = {name: 0.0 for name in rates}
        self.soonest = 0.0  # no stream is due before this (most steps have none due)

    def set_rate(self, name: str, hz: float) -> None:
        self.rates[name] = hz
        self.next[name] = 0.0
        self.soonest = 0.0

    def due(self, t: float) -> list[str]:
        if t < self.soonest - 1e-9:
            return []
        out = []
        for name, hz in self.rates.items():
            if hz > 0.0 and t >= self.next[name] - 1e-9:
                out.append(name)
                self.next[name] = max(self.next[name] + 1.0 / hz, t)
        self.soonest = min((self.next[n] for n, hz in self.rates.items() if hz > 0.0),
                           default=math.inf)
        return out


class Vehicle:
    """The messages of the vehicle at one step, from its row."""

    COLUMNS = ("t", "x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r",
               "meas_x", "meas_y", "meas_z", "meas_vx", "meas_vy", "meas_vz",
               "ref_x", "ref_y", "ref_z", "ref_vx", "ref_vy", "ref_vz", "ref_ax", "ref_ay",
               "ref_az", "ref_yaw", "ref_yaw_rate", "m0", "m1", "m2", "m3", "armed",
               "wind_n", "wind_e", "wind_d", "rtt_ms", "retries", "missed")

    def __init__(self, flight: Flight, mission: list[tuple] | None = None) -> None:
        self.flight = flight
        self.columns_of = itemgetter(*flight.index(*self.COLUMNS))  # a row -> COLUMNS' values
        self.i_retries, self.i_missed = flight.index("retries", "missed")
        # --autopilot px4: the mode PX4's HEARTBEAT says (OFFBOARD in the mission, AUTO.LAND
        # after it), in place of the bench's own
        self.i_mode = flight.index("px4_custom_mode")[0] if "px4_custom_mode" in flight.columns \
            else None
        self.home = flight.home
        self.mission = mission or []
        self.errors = 0  # steps retried or missed so far: SYS_STATUS.errors_comm
        self.steps = 0
        self.state = None  # the row's values by name, of the last step

    def count(self, row: list) -> None:
        """Every step's row: the counts SYS_STATUS reports."""
        self.steps += 1
        self.errors += int(row[self.i_retries]) + int(row[self.i_missed])

    def values(self, row: list) -> dict:
        """The row's values by name, for the messages of one step."""
        self.state = dict(zip(self.COLUMNS, self.columns_of(row)))
        if self.i_mode is not None and math.isfinite(row[self.i_mode]):
            self.state["custom_mode"] = int(row[self.i_mode])
        return self.state

    def fields(self, name: str, v: dict) -> tuple:
        """Stream ``name``'s message of the values ``v``, as its *_encode arguments."""
        return getattr(self, _FIELDS[name])(v)

    def message(self, name: str, v: dict):
        return STREAM_CLASSES[name](*self.fields(name, v))

    def frame(self, name: str, v: dict, mav) -> bytes:
        """``mavhil.framing.frame(self.message(name, v), mav)``'s bytes, packed from the fields
        (mavhil.codec.Packer) without building pymavlink's message object."""
        return STREAM_PACKERS[name].pack(mav, *self.fields(name, v))

    def heartbeat(self, armed: bool, custom_mode: int, state: int):
        return mavlink.MAVLink_heartbeat_message(*_heartbeat_fields(armed, custom_mode, state))

    # -- the streams: each message's *_encode arguments -------------------------------------
    def _heartbeat(self, v):
        armed = v["armed"] > 0.5
        return _heartbeat_fields(armed, v.get("custom_mode", OFFBOARD),
                                 mavlink.MAV_STATE_ACTIVE if armed else mavlink.MAV_STATE_STANDBY)

    def _sys_status(self, v):
        # load: the autopilot's round trip as a share of the control period, in 0.1 %
        rtt = v["rtt_ms"]
        load = 0 if not math.isfinite(rtt) else min(1000, int(rtt * 1e-3 * self.flight.rate
                                                                * 1000))
        drop = min(10000, int(round(1e4 * self.errors / self.steps))) if self.steps else 0
        return (_SENSORS, _SENSORS, _SENSORS, load, UNKNOWN_U16, -1, -1, drop,
                min(self.errors, UNKNOWN_U16), 0, 0, 0, 0)

    def _extended_sys_state(self, v):
        landed = (mavlink.MAV_LANDED_STATE_IN_AIR if v["z"] > 0.0
                  else mavlink.MAV_LANDED_STATE_ON_GROUND)
        return (mavlink.MAV_VTOL_STATE_UNDEFINED, landed)

    def _ms(self, v) -> int:
        return int(round(v["t"] * 1e3)) & 0xFFFFFFFF

    def _attitude(self, v):
        return (self._ms(v), v["phi"], v["theta"], v["psi"], v["p"], v["q"], v["r"])

    def _local_position_ned(self, v):  # rows give z and vz altitude up
        return (self._ms(v), v["x"], v["y"], -v["z"], v["vx"], v["vy"], -v["vz"])

    def _global_position_int(self, v):
        lat, lon, alt = ned_to_geodetic(v["x"], v["y"], -v["z"], self.home)
        return (self._ms(v), _e7(lat), _e7(lon), int(round(alt * 1e3)),
                int(round(v["z"] * 1e3)), _cm(v["vx"]), _cm(v["vy"]), _cm(-v["vz"]),
                _cdeg(v["psi"]))

    def _gps_raw_int(self, v):
        lat, lon, alt = ned_to_geodetic(v["meas_x"], v["meas_y"], -v["meas_z"], self.home)
        vel = int(round(math.hypot(v["meas_vx"], v["meas_vy"]) * 100.0))
        return (int(round(v["t"] * 1e6)), GPS_FIX, _e7(lat), _e7(lon), int(round(alt * 1e3)),
                GPS_EPH, GPS_EPV, vel, GPS_NO_COG, GPS_SATELLITES)

    def _vfr_hud(self, v):
        air = math.dist((v["vx"], v["vy"], -v["vz"]), (v["wind_n"], v["wind_e"], v["wind_d"]))
        throttle = int(round(100.0 * (v["m0"] + v["m1"] + v["m2"] + v["m3"]) / 4.0))
        return (air, math.hypot(v["vx"], v["vy"]), _cdeg(v["psi"]) // 100,
                max(0, min(100, throttle)), self.home[2] + v["z"], v["vz"])

    def _position_target_local_ned(self, v):
        return (self._ms(v), mavlink.MAV_FRAME_LOCAL_NED, TARGET_TYPEMASK, v["ref_x"],
                v["ref_y"], -v["ref_z"], v["ref_vx"], v["ref_vy"], -v["ref_vz"], v["ref_ax"],
                v["ref_ay"], -v["ref_az"], v["ref_yaw"], v["ref_yaw_rate"])

    def _home_position(self, v):
        lat, lon, alt = self.home
        return (_e7(lat), _e7(lon), int(round(alt * 1e3)), 0.0, 0.0, 0.0, (1.0, 0.0, 0.0, 0.0),
                0.0, 0.0, 0.0, int(round(v["t"] * 1e6)))

    def _mission_current(self, v):
        n = len(self.mission)
        seq = 0
        for i, item in enumerate(self.mission):
            if item[0] <= v["t"] + 1e-9:
                seq = i
        return (seq, n, mavlink.MISSION_STATE_ACTIVE if n else mavlink.MISSION_STATE_NO_MISSION)


def _heartbeat_fields(armed: bool, custom_mode: int, state: int) -> tuple:
    base = BASE_MODE | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return (mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base, custom_mode, state, 3)


def _cm(v: float) -> int:
    c = int(round(v * 100.0))
    return -32767 if c < -32767 else 32767 if c > 32767 else c


def mission(flight: Flight) -> list[tuple]:
    """The scenario's reference as waypoints: (t s, lat deg, lon deg, altitude above home m,
    yaw deg), one a second of the flight, at most MISSION_ITEMS_MAX, the last at its end."""
    import numpy as np

    n = int(min(MISSION_ITEMS_MAX, max(2, math.floor(flight.duration) + 1)))
    times = np.linspace(0.0, flight.duration, n)
    ref = flight.reference(times)
    out = []
    for t, pos, yaw in zip(times.tolist(), ref.pos.tolist(), ref.yaw.tolist()):
        lat, lon, _ = ned_to_geodetic(pos[0], pos[1], pos[2], flight.home)
        out.append((t, lat, lon, -pos[2], math.degrees(yaw)))
    return out


def mission_item(seq: int, item: tuple, target: tuple, as_int: bool = True):
    """MISSION_ITEM_INT (MISSION_ITEM when asked with the float protocol) of one waypoint."""
    _, lat, lon, alt, yaw = item
    args = (target[0], target[1], seq, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT if as_int
            else mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_CMD_NAV_WAYPOINT,
            1 if seq == 0 else 0, 1, 0.0, 0.0, 0.0, yaw)
    if as_int:
        return mavlink.MAVLink_mission_item_int_message(*args, _e7(lat), _e7(lon), alt, 0)
    return mavlink.MAVLink_mission_item_message(*args, lat, lon, alt, 0)


class TlogStream(Output):
    """GPS_RAW_INT and GLOBAL_POSITION_INT of the GCS stream into every run's tlog, at their
    PX4 rates and stamped with their step's simulated time, so that log tools (mavsummarize,
    MAVExplorer) find the flight's path, GPS and duration."""

    name = "tlog"

    def start(self, flight: Flight) -> None:
        self.flight = flight
        self.vehicle = Vehicle(flight)
        self.schedule = Schedule({n: STREAM_HZ[n] for n in TLOG_STREAMS})
        self.mav = new_mav()
        self.t_index = flight.columns.index("t")

    def step(self, row: list) -> None:
        t = row[self.t_index]
        due = self.schedule.due(t)
        if due:
            v = self.vehicle.values(row)
            self.flight.tlog([self.vehicle.frame(n, v, self.mav) for n in due], t)
