"""An inertial estimator for the PX4 emulation: attitude from the IMU and magnetometer, position
and velocity from the IMU corrected by GPS, with no ground truth (HIL_STATE_QUATERNION is never
read). It stands where PX4's EKF2 stands; it is not EKF2.

- attitude: a complementary filter on the quaternion (Mahony's passive filter): the gyro
  integrated, corrected towards the specific force the estimated motion predicts (so that the
  thrust of accelerated flight is not taken for gravity) and towards the magnetometer's
  horizontal direction; an integral term learns the gyro bias. The motion is the GPS's, not the
  accelerometer's: over each interval between two fixes, the specific force the GPS velocity's
  change implies (dv/T minus gravity, NED) is compared with the accelerometer's over the same IMU
  samples, rotated to NED by the estimated attitude (the "GPS-aided AHRS" form); at rest it is
  gravity. The angle between the two is the tilt error, held until the next fix; two that differ
  in length by more than REF_GATE (which no attitude error does: a touchdown) correct nothing, as
  EKF2 gates its innovations. This is how EKF2 sees tilt: through its velocity fusion. Without
  a usable fix for GPS_TIMEOUT_S the reference is gravity alone over REF_S windows (a still
  vehicle assumed, as EKF2's fake position fusion assumes when it has no aiding);
- position and velocity: the specific force rotated to NED plus gravity, integrated at the IMU
  rate, pulled towards each GPS fix by fixed gains (a steady-state Kalman filter's form);
- validity as PX4's checks state it: a GPS fix counts once it has passed GnssChecks' thresholds
  (mavhil.px4.GPS_REQ_*) for ``gps_check_s`` without a failing sample.

Written as firmware: scalar floats, state allocated once, nothing allocated per update.
"""

from __future__ import annotations

import math

from mavhil.px4 import GPS_REQ_EPH_M, GPS_REQ_EPV_M, GPS_REQ_FIX, GPS_REQ_NSATS

from .signals import StateEstimate

EARTH_RADIUS = 6378137.0  # m, WGS-84 equatorial, the flat-earth map of the simulator
G = 9.80665  # m/s^2
# The declination a real PX4 takes from its world magnetic model at the home position; here the
# declination of the field the bench simulates (atan2(0.0094, 0.2144), pil_bench/sensors.MAG_NED):
# a real PX4's model and the bench's field may differ by a degree, a heading offset the emulation
# cannot show.
MAG_DECLINATION = math.atan2(0.0094, 0.2144)
# 1/s, 1/s, 1/s^2. Per axis the error obeys e'' + KP e' + KI e = 0: for tilt, poles at 0.28 and
# 0.72 1/s (a 0.1 rad error under 0.01 rad within 10 s, the bias learned within a few tens of
# seconds); for yaw, damping 0.56. A 1/s tilt gain averages the GPS velocity's cm/s steps over
# ten fixes (under 1 mrad) and the bench's gyro noise (0.005 rad/s at 250 Hz, 0.2 mrad).
KP_TILT, KP_YAW, KI_GYRO = 1.0, 0.5, 0.2
KP_POS, KP_VEL = 0.25, 0.25  # share of the GPS innovation taken per fix
ALIGN_S = 0.2  # s of IMU samples before the attitude counts as aligned
# Beyond this without a passing fix the tilt reference falls back to gravity; longer than the 5 Hz
# floor of thinned HIL_GPS and a few lost fixes.
GPS_TIMEOUT_S = 0.5
REF_S = 0.1  # s: the gravity-only reference's window, a GPS interval's length
# m/s^2: beyond the GPS velocity's cm/s rounding over a fix interval (0.1 m/s^2 at 5 Hz) and
# under a touchdown's stop (0.8 m/s of descent in 0.1 s)
REF_GATE = 1.0


class InertialEstimator:
    def __init__(self, gps_check_s: float) -> None:
        self.est = StateEstimate()
        self.q = [1.0, 0.0, 0.0, 0.0]  # body FRD to NED, (w, x, y, z)
        self.bias = [0.0, 0.0, 0.0]  # gyro bias, rad/s
        self.pos = [0.0, 0.0, 0.0]  # NED m from the origin
        self.vel = [0.0, 0.0, 0.0]
        self.acc = [0.0, 0.0, 0.0]  # NED acceleration of the last IMU step
        self.dv = [0.0, 0.0, 0.0]  # NED specific force integrated since the last reference
        self.dv_time = 0.0  # s of IMU samples in dv
        self.gps_vel = [0.0, 0.0, 0.0]  # the last passing fix's velocity, NED m/s
        self.has_gps_vel = False  # gps_vel opens the current dv interval
        self.tilt_err = [0.0, 0.0, 0.0]  # NED rotation vector, rad, from the last reference
        self.gps_check_s = gps_check_s
        self.lat0 = self.lon0 = self.alt0 = 0.0
        self.cos_lat0 = 1.0
        self.has_origin = False
        self.imu_time = 0.0  # s of IMU integrated
        self.initialised = False  # attitude set from the first accel and mag
        self.gps_ok_since: float | None = None  # own clock of the first of the passing fixes
        self.has_fix = False
        self.position_valid = False

    @property
    def attitude_valid(self) -> bool:
        return self.initialised and self.imu_time >= ALIGN_S

    def on_origin(self, lat_e7: int, lon_e7: int, alt_mm: int) -> None:
        """SET_GPS_GLOBAL_ORIGIN, taken while the position is not yet in use (as EKF2 resets its
        origin only before it is in the air)."""
        if not self.position_valid:
            self._set_origin(lat_e7 * 1e-7, lon_e7 * 1e-7, alt_mm * 1e-3)

    def _set_origin(self, lat: float, lon: float, alt: float) -> None:
        self.lat0, self.lon0, self.alt0 = lat, lon, alt
        self.cos_lat0 = math.cos(math.radians(lat))
        self.has_origin = True

    def on_imu(self, dt: float, gyro, accel, mag) -> None:
        """One IMU sample (rad/s, m/s^2 specific force, gauss; body FRD) after ``dt`` s."""
        if not self.initialised:
            self._align(accel, mag)
            return
        q = self.q
        r = _rotation(q)
        t = self.tilt_err
        e = (r[0][0] * t[0] + r[1][0] * t[1] + r[2][0] * t[2],
             r[0][1] * t[0] + r[1][1] * t[1] + r[2][1] * t[2],
             r[0][2] * t[0] + r[1][2] * t[1] + r[2][2] * t[2])
        ex, ey, ez = KP_TILT * e[0], KP_TILT * e[1], KP_TILT * e[2]
        # Heading: the measured field's horizontal direction against the declination.
        mn = r[0][0] * mag[0] + r[0][1] * mag[1] + r[0][2] * mag[2]
        me = r[1][0] * mag[0] + r[1][1] * mag[1] + r[1][2] * mag[2]
        if mn * mn + me * me > 1e-12:
            yaw_err = _wrap(MAG_DECLINATION - math.atan2(me, mn))
            # the NED down axis in body axes carries a yaw correction
            ex += KP_YAW * yaw_err * r[2][0]
            ey += KP_YAW * yaw_err * r[2][1]
            ez += KP_YAW * yaw_err * r[2][2]
        else:
            yaw_err = 0.0
        # the yaw error too: gravity cannot show the bias about the down axis, the field can
        b = self.bias
        b[0] -= KI_GYRO * (e[0] + yaw_err * r[2][0]) * dt
        b[1] -= KI_GYRO * (e[1] + yaw_err * r[2][1]) * dt
        b[2] -= KI_GYRO * (e[2] + yaw_err * r[2][2]) * dt
        wx, wy, wz = gyro[0] - b[0] + ex, gyro[1] - b[1] + ey, gyro[2] - b[2] + ez
        w0, x0, y0, z0 = q
        h = 0.5 * dt
        q[0] = w0 + h * (-x0 * wx - y0 * wy - z0 * wz)
        q[1] = x0 + h * (w0 * wx + y0 * wz - z0 * wy)
        q[2] = y0 + h * (w0 * wy - x0 * wz + z0 * wx)
        q[3] = z0 + h * (w0 * wz + x0 * wy - y0 * wx)
        n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        q[0], q[1], q[2], q[3] = q[0] / n, q[1] / n, q[2] / n, q[3] / n
        # Position and velocity: the specific force in NED plus gravity, integrated.
        r = _rotation(q)
        a = self.acc
        a[0] = r[0][0] * accel[0] + r[0][1] * accel[1] + r[0][2] * accel[2]
        a[1] = r[1][0] * accel[0] + r[1][1] * accel[1] + r[1][2] * accel[2]
        a[2] = r[2][0] * accel[0] + r[2][1] * accel[1] + r[2][2] * accel[2] + G
        dv = self.dv
        for i in range(3):
            self.pos[i] += (self.vel[i] + 0.5 * a[i] * dt) * dt
            self.vel[i] += a[i] * dt
        dv[0] += a[0] * dt
        dv[1] += a[1] * dt
        dv[2] += (a[2] - G) * dt
        self.dv_time += dt
        self.imu_time += dt
        if self.dv_time >= GPS_TIMEOUT_S or (not self.has_gps_vel and self.dv_time >= REF_S):
            # no fix to say how the vehicle moved: taken as still
            self._reference(0.0, 0.0, 0.0)
            self.has_gps_vel = False
        self._publish(gyro)

    def _align(self, accel, mag) -> None:
        """Roll and pitch from gravity, yaw from the magnetometer, as EKF2's tilt alignment."""
        fx, fy, fz = -accel[0], -accel[1], -accel[2]
        roll = math.atan2(fy, fz)
        pitch = math.atan2(-fx, math.hypot(fy, fz))
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        mx = mag[0] * cp + (mag[1] * sr + mag[2] * cr) * sp
        my = mag[1] * cr - mag[2] * sr
        yaw = _wrap(math.atan2(-my, mx) + MAG_DECLINATION)
        cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
        cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
        cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
        q = self.q
        q[0] = cr * cp * cy + sr * sp * sy
        q[1] = sr * cp * cy - cr * sp * sy
        q[2] = cr * sp * cy + sr * cp * sy
        q[3] = cr * cp * sy - sr * sp * cy
        self.initialised = True

    def on_gps(self, now: float, msg) -> None:
        """One HIL_GPS fix at ``now`` (own clock): GnssChecks, then the correction."""
        passing = (msg.fix_type >= GPS_REQ_FIX and msg.satellites_visible >= GPS_REQ_NSATS
                   and msg.eph * 0.01 <= GPS_REQ_EPH_M and msg.epv * 0.01 <= GPS_REQ_EPV_M)
        if not passing:
            self.gps_ok_since = None
            return
        if self.gps_ok_since is None:
            self.gps_ok_since = now
        if not self.has_origin:  # EKF2 takes its origin from the first usable fix
            self._set_origin(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)
        north = math.radians(msg.lat * 1e-7 - self.lat0) * EARTH_RADIUS
        east = math.radians(msg.lon * 1e-7 - self.lon0) * EARTH_RADIUS * self.cos_lat0
        down = self.alt0 - msg.alt * 1e-3
        gp, gv = (north, east, down), (msg.vn * 0.01, msg.ve * 0.01, msg.vd * 0.01)
        if self.has_gps_vel and self.dv_time > 0.0:
            # the mean acceleration over the same samples as dv, so that no lag separates them
            k = 1.0 / self.dv_time
            self._reference((gv[0] - self.gps_vel[0]) * k, (gv[1] - self.gps_vel[1]) * k,
                            (gv[2] - self.gps_vel[2]) * k)
        else:
            self._reset_dv()
        self.gps_vel[0], self.gps_vel[1], self.gps_vel[2] = gv
        self.has_gps_vel = True
        if not self.has_fix:  # the first fix sets the state outright
            for i in range(3):
                self.pos[i], self.vel[i] = gp[i], gv[i]
            self.has_fix = True
        else:
            for i in range(3):
                self.pos[i] += KP_POS * (gp[i] - self.pos[i])
                self.vel[i] += KP_VEL * (gv[i] - self.vel[i])
        if now - self.gps_ok_since >= self.gps_check_s:
            self.position_valid = True

    def _reference(self, an: float, ae: float, ad: float) -> None:
        """The tilt error from the interval dv spans, given the NED acceleration over it: the
        rotation taking the measured specific force onto the one that acceleration implies."""
        k = 1.0 / self.dv_time
        dv, t = self.dv, self.tilt_err
        mx, my, mz = dv[0] * k, dv[1] * k, dv[2] * k
        rx, ry, rz = an, ae, ad - G
        nm = math.sqrt(mx * mx + my * my + mz * mz)
        nr = math.sqrt(rx * rx + ry * ry + rz * rz)
        self._reset_dv()
        # An attitude error only turns the measured specific force; a difference in length is
        # one no attitude explains (a touchdown stopping the vehicle within a fix interval that
        # the accelerometer's samples do not show), and the interval says nothing of the tilt.
        if nm < 1e-9 or nr < 1e-9 or abs(nm - nr) > REF_GATE:
            t[0] = t[1] = t[2] = 0.0
            return
        k = 1.0 / (nm * nr)
        t[0] = (my * rz - mz * ry) * k
        t[1] = (mz * rx - mx * rz) * k
        t[2] = (mx * ry - my * rx) * k

    def _reset_dv(self) -> None:
        self.dv[0] = self.dv[1] = self.dv[2] = 0.0
        self.dv_time = 0.0

    def _publish(self, gyro) -> None:
        e, q = self.est, self.q
        w, x, y, z = q
        e.phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        s = 2.0 * (w * y - z * x)
        e.theta = math.asin(1.0 if s > 1.0 else -1.0 if s < -1.0 else s)
        e.psi = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        e.p, e.q, e.r = gyro[0] - self.bias[0], gyro[1] - self.bias[1], gyro[2] - self.bias[2]
        e.x, e.y, e.z = self.pos
        e.vx, e.vy, e.vz = self.vel


def _rotation(q):
    """Body FRD to NED rotation of a unit quaternion (w, x, y, z), as rows."""
    w, x, y, z = q
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi
