"""The host's half of the link contract (mavhil): measurements and reference to MAVLink bytes.
MAVLink 2, common dialect: the step's messages through mavhil.codec (pymavlink's bytes at the
cost of their packing), the rest through pymavlink.

Per control step the host sends, in one write: HIL_GPS, HIL_STATE_QUATERNION,
SET_POSITION_TARGET_LOCAL_NED, then HIL_SENSOR, whose arrival makes the controller run (as
PX4's lockstep does). The controller answers DEBUG_FLOAT_ARRAY (its internals, optional) and
HIL_ACTUATOR_CONTROLS, echoing HIL_SENSOR's time_usec.
"""

from __future__ import annotations

from mavhil import mavlink
from mavhil.codec import Packer
from mavhil.contract import (
    FIELDS_ALL,
    FW_COMPID,
    FW_SYSID,
    HOST_COMPID,
    HOST_SYSID,
    TARGET_TYPEMASK,
)
from mavhil.framing import frame

GPS = Packer(mavlink.MAVLink_hil_gps_message)
STATE = Packer(mavlink.MAVLink_hil_state_quaternion_message)
TARGET = Packer(mavlink.MAVLink_set_position_target_local_ned_message)
SENSOR = Packer(mavlink.MAVLink_hil_sensor_message)
# HIL_GPS as the host fills it: a 3D fix of 1 m accuracy from 12 satellites, course unknown
GPS_FIX, GPS_EPH, GPS_EPV, GPS_NO_COG, GPS_SATELLITES = 3, 100, 100, 65535, 12


class HostEncoder:
    """Builds the host's messages; one MAVLink object keeps the sequence numbers."""

    def __init__(self, component: int = HOST_COMPID) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=HOST_SYSID, srcComponent=component)

    def heartbeat(self, mav_type: int = mavlink.MAV_TYPE_GENERIC) -> bytes:
        """A GCS heartbeats as MAV_TYPE_GCS: PX4 counts only those as its ground station."""
        return frame(self.mav.heartbeat_encode(mav_type, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                               mavlink.MAV_STATE_ACTIVE), self.mav)

    def origin(self, lat: float, lon: float, alt: float, time_usec: int = 0) -> bytes:
        return frame(self.mav.set_gps_global_origin_encode(
            FW_SYSID, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
            time_usec), self.mav)

    def step(self, time_usec: int, m, ref_pos, ref_vel, ref_acc, ref_yaw: float,
             ref_yaw_rate: float) -> list[bytes]:
        """The four messages of one control step, packed, in sending order."""
        mav = self.mav
        gps, state, target, sensor = self.fill(time_usec, m, ref_pos, ref_vel, ref_acc, ref_yaw,
                                               ref_yaw_rate)
        return [GPS.pack(mav, *gps), STATE.pack(mav, *state), TARGET.pack(mav, *target),
                SENSOR.pack(mav, *sensor)]

    def fill(self, time_usec: int, m, ref_pos, ref_vel, ref_acc, ref_yaw: float,
             ref_yaw_rate: float) -> tuple:
        """The four messages of one control step as their fields, in sending order: each a tuple
        in the order of its class's fields (pymavlink's *_encode arguments), unpacked."""
        nav = _nav(m)
        return (_gps_fields(time_usec, m, nav), _state_fields(time_usec, m, nav),
                _target_fields(time_usec, ref_pos, ref_vel, ref_acc, ref_yaw, ref_yaw_rate),
                _sensor_fields(time_usec, m))

    # one message of the step each, for a profile that sends them at rates of their own (px4)
    def hil_gps(self, time_usec: int, m) -> bytes:
        return GPS.pack(self.mav, *_gps_fields(time_usec, m, _nav(m)))

    def hil_state(self, time_usec: int, m) -> bytes:
        return STATE.pack(self.mav, *_state_fields(time_usec, m, _nav(m)))

    def set_target(self, time_usec: int, ref_pos, ref_vel, ref_acc, ref_yaw: float,
                   ref_yaw_rate: float) -> bytes:
        return TARGET.pack(self.mav, *_target_fields(time_usec, ref_pos, ref_vel, ref_acc,
                                                     ref_yaw, ref_yaw_rate))

    def hil_sensor(self, time_usec: int, m) -> bytes:
        return SENSOR.pack(self.mav, *_sensor_fields(time_usec, m))


def _nav(m) -> tuple:
    """What HIL_GPS and HIL_STATE_QUATERNION share: lat, lon (1e-7 deg), alt (mm), vn, ve, vd
    (cm/s)."""
    lat, lon, alt = m.geodetic
    v = m.velocity
    return (int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
            _cm(v[0]), _cm(v[1]), _cm(v[2]))


def _gps_fields(time_usec: int, m, nav: tuple) -> tuple:
    lat_e7, lon_e7, alt_mm, vn, ve, vd = nav
    v = m.velocity
    return (time_usec, GPS_FIX, lat_e7, lon_e7, alt_mm, GPS_EPH, GPS_EPV,
            int(round((v[0] * v[0] + v[1] * v[1]) ** 0.5 * 100)), vn, ve, vd, GPS_NO_COG,
            GPS_SATELLITES, 0, 0)


def _state_fields(time_usec: int, m, nav: tuple) -> tuple:
    lat_e7, lon_e7, alt_mm, vn, ve, vd = nav
    w, a = m.gyro_true, m.accel
    return (time_usec, m.quaternion, w[0], w[1], w[2], lat_e7, lon_e7, alt_mm, vn, ve, vd, 0, 0,
            _mg(a[0]), _mg(a[1]), _mg(a[2]))


def _target_fields(time_usec: int, ref_pos, ref_vel, ref_acc, ref_yaw: float,
                   ref_yaw_rate: float) -> tuple:
    return ((time_usec // 1000) & 0xFFFFFFFF, FW_SYSID, FW_COMPID, mavlink.MAV_FRAME_LOCAL_NED,
            TARGET_TYPEMASK, ref_pos[0], ref_pos[1], ref_pos[2], ref_vel[0], ref_vel[1],
            ref_vel[2], ref_acc[0], ref_acc[1], ref_acc[2], ref_yaw, ref_yaw_rate)


def _sensor_fields(time_usec: int, m) -> tuple:
    a, g, b = m.accel, m.gyro, m.mag
    return (time_usec, a[0], a[1], a[2], g[0], g[1], g[2], b[0], b[1], b[2], m.pressure_hpa,
            0.0, m.pressure_alt, m.temperature, FIELDS_ALL, 0)


def _cm(v: float) -> int:
    """m/s to the int16 cm/s of HIL_GPS / HIL_STATE_QUATERNION, saturated at the field's range."""
    c = int(round(v * 100.0))
    return -32767 if c < -32767 else 32767 if c > 32767 else c


def _mg(a: float) -> int:
    c = int(round(a / 9.80665 * 1000.0))
    return -32767 if c < -32767 else 32767 if c > 32767 else c


def parser() -> mavlink.MAVLink:
    """A receive-side MAVLink object for the host: robust parsing, so garbage is skipped."""
    mav = mavlink.MAVLink(None, srcSystem=HOST_SYSID, srcComponent=HOST_COMPID)
    mav.robust_parsing = True
    return mav
