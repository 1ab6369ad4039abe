"""The host's half of the link contract (mavhil): measurements and reference to MAVLink bytes.
Every byte goes through pymavlink (MAVLink 2, common dialect).

Per control step the host sends, in one write: HIL_GPS, HIL_STATE_QUATERNION,
SET_POSITION_TARGET_LOCAL_NED, then HIL_SENSOR, whose arrival makes the controller run (as
PX4's lockstep does). The controller answers DEBUG_FLOAT_ARRAY (its internals, optional) and
HIL_ACTUATOR_CONTROLS, echoing HIL_SENSOR's time_usec.
"""

from __future__ import annotations

from mavhil import mavlink
from mavhil.contract import (
    FIELDS_ALL,
    FW_COMPID,
    FW_SYSID,
    HOST_COMPID,
    HOST_SYSID,
    TARGET_TYPEMASK,
)
from mavhil.framing import frame


class HostEncoder:
    """Builds the host's messages; one MAVLink object keeps the sequence numbers. Each step refills
    one message object per type and packs it: building a new one costs a third of the packing."""

    def __init__(self) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=HOST_SYSID, srcComponent=HOST_COMPID)
        self.gps = mavlink.MAVLink_hil_gps_message(0, 3, 0, 0, 0, 100, 100, 0, 0, 0, 0, 65535, 12)
        self.state = mavlink.MAVLink_hil_state_quaternion_message(
            0, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
        self.target = mavlink.MAVLink_set_position_target_local_ned_message(
            0, FW_SYSID, FW_COMPID, mavlink.MAV_FRAME_LOCAL_NED, TARGET_TYPEMASK,
            0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.sensor = mavlink.MAVLink_hil_sensor_message(
            0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, FIELDS_ALL, 0)

    def heartbeat(self) -> bytes:
        return frame(self.mav.heartbeat_encode(mavlink.MAV_TYPE_GENERIC,
                                               mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                               mavlink.MAV_STATE_ACTIVE), self.mav)

    def origin(self, lat: float, lon: float, alt: float, time_usec: int = 0) -> bytes:
        return frame(self.mav.set_gps_global_origin_encode(
            FW_SYSID, int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
            time_usec), self.mav)

    def step(self, time_usec: int, m, ref_pos, ref_vel, ref_acc, ref_yaw: float,
             ref_yaw_rate: float) -> list[bytes]:
        """The four messages of one control step, packed, in sending order."""
        mav = self.mav
        return [frame(msg, mav) for msg in self.fill(time_usec, m, ref_pos, ref_vel, ref_acc,
                                                     ref_yaw, ref_yaw_rate)]

    def fill(self, time_usec: int, m, ref_pos, ref_vel, ref_acc, ref_yaw: float,
             ref_yaw_rate: float) -> tuple:
        """The four message objects of one control step, filled, in sending order."""
        lat, lon, alt = m.geodetic
        lat_e7, lon_e7 = int(round(lat * 1e7)), int(round(lon * 1e7))
        alt_mm = int(round(alt * 1000))
        v = m.velocity
        vn, ve, vd = _cm(v[0]), _cm(v[1]), _cm(v[2])
        gps = self.gps
        gps.time_usec, gps.lat, gps.lon, gps.alt = time_usec, lat_e7, lon_e7, alt_mm
        gps.vel = int(round((v[0] * v[0] + v[1] * v[1]) ** 0.5 * 100))
        gps.vn, gps.ve, gps.vd = vn, ve, vd
        st = self.state
        w = m.gyro_true
        st.time_usec, st.attitude_quaternion = time_usec, m.quaternion
        st.rollspeed, st.pitchspeed, st.yawspeed = w[0], w[1], w[2]
        st.lat, st.lon, st.alt = lat_e7, lon_e7, alt_mm
        st.vx, st.vy, st.vz = vn, ve, vd
        st.xacc, st.yacc, st.zacc = _mg(m.accel[0]), _mg(m.accel[1]), _mg(m.accel[2])
        tg = self.target
        tg.time_boot_ms = (time_usec // 1000) & 0xFFFFFFFF
        tg.x, tg.y, tg.z = ref_pos[0], ref_pos[1], ref_pos[2]
        tg.vx, tg.vy, tg.vz = ref_vel[0], ref_vel[1], ref_vel[2]
        tg.afx, tg.afy, tg.afz = ref_acc[0], ref_acc[1], ref_acc[2]
        tg.yaw, tg.yaw_rate = ref_yaw, ref_yaw_rate
        se = self.sensor
        a, g, b = m.accel, m.gyro, m.mag
        se.time_usec = time_usec
        se.xacc, se.yacc, se.zacc = a[0], a[1], a[2]
        se.xgyro, se.ygyro, se.zgyro = g[0], g[1], g[2]
        se.xmag, se.ymag, se.zmag = b[0], b[1], b[2]
        se.abs_pressure, se.pressure_alt, se.temperature = (m.pressure_hpa, m.pressure_alt,
                                                            m.temperature)
        return gps, st, tg, se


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
