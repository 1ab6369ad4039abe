"""What the autopilot's sensors read, from the true state: IMU specific force and body rates,
magnetometer, barometer, GPS, with the measurement errors of section 4.2 (eqs. 84, 85).

True values stay available beside the measured ones so the log can carry both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import plant
from .rng import NormalTriples, stream

# Earth's field near the home point (NED, gauss): 0.48 G total, 63 deg inclination, as at
# PX4's default SITL home in Zurich.
MAG_NED = (0.2144, 0.0094, 0.4294)
# Home of the local NED frame (PX4 SITL default), WGS-84 degrees and metres above mean sea level.
HOME = (47.397742, 8.545594, 488.0)
EARTH_RADIUS = 6378137.0  # m, WGS-84 equatorial: the flat-earth map is only used within km
_SQRT_HALF = math.sqrt(0.5)


def rotation(phi: float, theta: float, psi: float):
    """Body (FRD) to world (NED) rotation, ZYX Euler angles, as rows."""
    cph, sph, cth, sth = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    cps, sps = math.cos(psi), math.sin(psi)
    return ((cth * cps, sph * sth * cps - cph * sps, cph * sth * cps + sph * sps),
            (cth * sps, sph * sth * sps + cph * cps, cph * sth * sps - sph * cps),
            (-sth, sph * cth, cph * cth))


def to_body(rot, v):
    return (rot[0][0] * v[0] + rot[1][0] * v[1] + rot[2][0] * v[2],
            rot[0][1] * v[0] + rot[1][1] * v[1] + rot[2][1] * v[2],
            rot[0][2] * v[0] + rot[1][2] * v[1] + rot[2][2] * v[2])


def quaternion(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of the ZYX Euler angles, the layout of HIL_STATE_QUATERNION."""
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def ned_to_geodetic(north: float, east: float, down: float, home=HOME):
    """Local NED (m) to latitude, longitude (deg) and altitude AMSL (m), flat earth at home."""
    lat0, lon0, alt0 = home
    lat = lat0 + math.degrees(north / EARTH_RADIUS)
    lon = lon0 + math.degrees(east / (EARTH_RADIUS * math.cos(math.radians(lat0))))
    return lat, lon, alt0 - down


def isa_pressure_hpa(altitude_amsl: float) -> float:
    """International Standard Atmosphere, troposphere."""
    return 1013.25 * (1.0 - 2.25577e-5 * altitude_amsl) ** 5.25588


def _noise(n, scale) -> tuple[float, float, float]:
    """A random triple scaled per axis (a std for a standard-normal triple)."""
    return scale[0] * n[0], scale[1] * n[1], scale[2] * n[2]


@dataclass
class Measurement:
    gyro: tuple  # rad/s, body FRD, with bias and noise (eq. 84)
    gyro_true: tuple
    accel: tuple  # m/s^2, specific force in body FRD
    mag: tuple  # gauss, body FRD
    pressure_hpa: float
    pressure_alt: float  # m AMSL
    temperature: float  # deg C
    position: tuple  # m, NED, with the GPS/baro error (eq. 85)
    position_error: tuple
    velocity: tuple  # m/s NED (GPS), with its error if [sensors.velocity] is on
    quaternion: tuple  # (w, x, y, z), true attitude
    geodetic: tuple  # lat deg, lon deg, alt m AMSL of the measured position


class Sensors:
    def __init__(self, cfg: dict, seed: int) -> None:
        g, pos, vel = cfg["gyro"], cfg["position"], cfg["velocity"]
        self.gyro_on = g["enabled"]
        self.gyro_bias = tuple(g["bias"])
        self.gyro_sigma = (g["sigma"],) * 3
        self.pos_on = pos["enabled"]
        self.pos_uniform = pos["distribution"] == "uniform"
        self.pos_scale = tuple(pos["p_e"] if self.pos_uniform else pos["sigma"])
        self.gyro_noise = NormalTriples(stream(seed, "sensors.gyro"))
        self.pos_noise = NormalTriples(stream(seed, "sensors.position"))
        self.vel_on = vel["enabled"]
        self.vel_sigma = tuple(vel["sigma"])
        self.vel_noise = NormalTriples(stream(seed, "sensors.velocity"))

    def measure(self, s, accel_ned, g: float) -> Measurement:
        phi, theta, psi = s[plant.PHI], s[plant.THETA], s[plant.PSI]
        rot = rotation(phi, theta, psi)
        rates = plant.body_rates(s)
        # Every stream is drawn every step, whether enabled or not, so switching one source
        # off never shifts another's numbers.
        n, e, ev = self.gyro_noise.next(), self.pos_noise.next(), self.vel_noise.next()
        if self.gyro_on:  # eq. (84): zeta = zeta_true + beta + N, N ~ N(0, sigma^2)
            b, n = self.gyro_bias, _noise(n, self.gyro_sigma)
            gyro = (rates[0] + b[0] + n[0], rates[1] + b[1] + n[1], rates[2] + b[2] + n[2])
        else:
            gyro = rates
        # eq. (85): P = P_true + rand(.) P_e (docs/disturbances.md)
        if self.pos_on:
            if self.pos_uniform:  # rand(.) as printed, U(0, 1): the stream's normal by its CDF
                e = tuple(0.5 * math.erfc(-v * _SQRT_HALF) for v in e)
            err = _noise(e, self.pos_scale)
        else:
            err = (0.0, 0.0, 0.0)
        pos = (s[plant.X] + err[0], s[plant.Y] + err[1], s[plant.Z] + err[2])
        vel = (s[plant.VX], s[plant.VY], s[plant.VZ])
        if self.vel_on:  # GPS velocity, N(0, sigma^2) per axis (not in the paper)
            ev = _noise(ev, self.vel_sigma)
            vel = (vel[0] + ev[0], vel[1] + ev[1], vel[2] + ev[2])
        geo = ned_to_geodetic(*pos)
        f_ned = (accel_ned[0], accel_ned[1], accel_ned[2] - g)
        return Measurement(
            gyro=gyro, gyro_true=rates, accel=to_body(rot, f_ned), mag=to_body(rot, MAG_NED),
            pressure_hpa=isa_pressure_hpa(geo[2]), pressure_alt=geo[2],
            temperature=15.0 - 0.0065 * geo[2], position=pos, position_error=err,
            velocity=vel,
            quaternion=quaternion(phi, theta, psi), geodetic=geo,
        )
