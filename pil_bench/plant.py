"""The vehicle: the paper's 6-DoF model, eqs. (10)-(11), with its rotor model, eqs. (12)-(14).

State chi (the paper's eq. 17 ordering, written out in NED): position x, y, z (z down), velocity
vx, vy, vz, Euler angles phi, theta, psi (ZYX) and their rates, plus the four rotor speeds.
Pure functions on plain floats: a control step is a few hundred arithmetic operations, far below
what numpy's per-call overhead would cost.

Departures from the print, each argued in docs/plant.md:
- drag and friction are physical (they oppose motion): -K_a v and -c |w| w (ERRATA 12);
- the yaw reaction torque and the residual rotor speed omega_bar follow the rotors' real spin
  (PX4 quad-X: 0 FR CCW, 1 BL CCW, 2 FL CW, 3 BR CW);
- external forces d_P enter with the sign of a force on the vehicle (eq. 82 opposes relative wind).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

# Rotor geometry and spin, PX4 quad-X order: sign of each rotor's thrust in the roll and pitch
# torques (eq. 13), and its spin sign (+1 CCW seen from above: reaction torque yaws FRD positive).
ROLL = (-1.0, 1.0, 1.0, -1.0)
PITCH = (1.0, -1.0, 1.0, -1.0)
SPIN = (1.0, 1.0, -1.0, -1.0)

N_STATE = 16  # 12 rigid-body states + 4 rotor speeds
X, Y, Z, VX, VY, VZ, PHI, THETA, PSI, DPHI, DTHETA, DPSI = range(12)


@dataclass(frozen=True)
class PlantParams:
    mass: float
    jxx: float
    jyy: float
    jzz: float
    g: float
    arm: float
    ct: float
    cd: float
    rotor_inertia: float
    omega_max: float
    motor_tau: float
    c_phi: float
    c_theta: float
    c_psi: float
    k_x: float
    k_y: float
    k_z: float

    @classmethod
    def from_vehicle(cls, vehicle: dict, *, mass_scale: float = 1.0, inertia_scale: float = 1.0,
                     unmodelled: bool = True, axis_scales: tuple = (1.0, 1.0, 1.0),
                     ct_scale: float = 1.0, cd_scale: float = 1.0) -> PlantParams:
        """The plant's true parameters: Table 1 scaled by the uncertainty (section 4.2 iii; each
        inertia by ``inertia_scale`` times its own of ``axis_scales``, the rotor constants by
        theirs), with the unmodelled dynamics of Assumption 8 (15)-(16) present or removed."""
        t1, rot, fr, dr = vehicle["table1"], vehicle["rotor"], vehicle["friction"], vehicle["drag"]
        keep = 1.0 if unmodelled else 0.0
        sx, sy, sz = axis_scales
        return cls(
            mass=t1["mass"] * mass_scale,
            jxx=t1["jxx"] * (inertia_scale * sx), jyy=t1["jyy"] * (inertia_scale * sy),
            jzz=t1["jzz"] * (inertia_scale * sz),
            g=t1["g"], arm=t1["arm"], ct=rot["ct"] * ct_scale, cd=rot["cd"] * cd_scale,
            rotor_inertia=rot["inertia"] * keep, omega_max=rot["omega_max"],
            motor_tau=rot["time_constant"],
            c_phi=fr["c_phi"] * keep, c_theta=fr["c_theta"] * keep, c_psi=fr["c_psi"] * keep,
            k_x=dr["k_x"] * keep, k_y=dr["k_y"] * keep, k_z=dr["k_z"] * keep,
        )


def rotor_wrench(omega, p: PlantParams) -> tuple[float, float, float, float, float]:
    """Thrust u_z (12), torques u_phi, u_theta, u_psi (13), and omega_bar for the gyroscopic
    term."""
    w0, w1, w2, w3 = omega
    s0, s1, s2, s3 = w0 * w0, w1 * w1, w2 * w2, w3 * w3
    u_z = p.ct * (s0 + s1 + s2 + s3)  # eq. (12)
    u_phi = p.arm * p.ct * (ROLL[0] * s0 + ROLL[1] * s1 + ROLL[2] * s2 + ROLL[3] * s3)  # eq. (13)
    u_theta = p.arm * p.ct * (PITCH[0] * s0 + PITCH[1] * s1 + PITCH[2] * s2 + PITCH[3] * s3)
    u_psi = p.cd * (SPIN[0] * s0 + SPIN[1] * s1 + SPIN[2] * s2 + SPIN[3] * s3)
    # omega_bar: net rotor speed about body +z (down); CW rotors spin about +z.
    omega_bar = -(SPIN[0] * w0 + SPIN[1] * w1 + SPIN[2] * w2 + SPIN[3] * w3)
    return u_z, u_phi, u_theta, u_psi, omega_bar


def authority(p: PlantParams) -> tuple[float, float, float, float]:
    """The largest |u_z|, |u_phi|, |u_theta|, |u_psi| the rotors can produce: eqs. (12)-(13) are
    linear in Omega^2, so the extremes lie at the corners of 0 <= Omega_i <= Omega_max."""
    best = [0.0, 0.0, 0.0, 0.0]
    for corner in itertools.product((0.0, p.omega_max), repeat=4):
        for i, u in enumerate(rotor_wrench(corner, p)[:4]):
            best[i] = max(best[i], abs(u))
    return best[0], best[1], best[2], best[3]


def derivatives(s, cmd, p: PlantParams, dist) -> list:
    """Time derivative of the 16-state at state ``s`` with motor commands ``cmd`` (0..1) and
    disturbances ``dist`` = (force N, E, D in N; torque roll, pitch, yaw in N m)."""
    x, y, z, vx, vy, vz, phi, th, psi, dphi, dth, dpsi = s[:12]
    omega = s[12:16]
    u_z, u_phi, u_th, u_psi, wbar = rotor_wrench(omega, p)
    cph, sph = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(th), math.sin(th)
    cps, sps = math.cos(psi), math.sin(psi)
    inv_m = 1.0 / p.mass
    # eq. (11), NED: thrust along body -z, physical drag -K_a v, external force d_P.
    ax = (-(cph * sth * cps + sph * sps) * u_z - p.k_x * vx + dist[0]) * inv_m
    ay = (-(cph * sth * sps - sph * cps) * u_z - p.k_y * vy + dist[1]) * inv_m
    az = _az(cph * cth, u_z, vz, p, dist)
    # eq. (10): Euler-rate form with gyroscopic (J_r omega_bar) and friction (c |w| w) moments.
    jr = p.rotor_inertia
    ddphi = ((p.jyy - p.jzz) * dth * dpsi - p.c_phi * dphi * abs(dphi) - jr * wbar * dth
             + u_phi + dist[3]) / p.jxx
    ddth = ((p.jzz - p.jxx) * dphi * dpsi - p.c_theta * dth * abs(dth) + jr * wbar * dphi
            + u_th + dist[4]) / p.jyy
    ddpsi = ((p.jxx - p.jyy) * dphi * dth - p.c_psi * dpsi * abs(dpsi) + u_psi + dist[5]) / p.jzz
    if z >= 0.0 and az >= 0.0 and vz >= 0.0:
        # Resting on the ground (z = 0 is the ground, NED): the ground carries the vehicle level.
        vx = vy = vz = ax = ay = az = 0.0
        dphi = dth = dpsi = ddphi = ddth = ddpsi = 0.0
    out = [vx, vy, vz, ax, ay, az, dphi, dth, dpsi, ddphi, ddth, ddpsi, 0.0, 0.0, 0.0, 0.0]
    if p.motor_tau > 0.0:
        for i in range(4):
            out[12 + i] = (cmd[i] * p.omega_max - omega[i]) / p.motor_tau
    return out


def _clamp_ground(s: list) -> list:
    if s[Z] > 0.0:
        s[Z] = 0.0
        if s[VZ] > 0.0:
            s[VZ] = 0.0
    return s


def _az(cphi_cth: float, u_z: float, vz: float, p: PlantParams, dist) -> float:
    """Eq. (11)'s vertical acceleration (NED), for derivatives() and the ground's resting test
    alike: the two agree to the bit."""
    return (-cphi_cth * u_z - p.k_z * vz + dist[2]) * (1.0 / p.mass) + p.g


def _hold(s: list, p: PlantParams, dist) -> None:
    # Held still, the vehicle has no velocity and no body rates: derivatives() only stops them
    # changing, and the gyro and GPS would go on reading the motion it touched down with (the
    # estimator of an autopilot left armed on the ground integrating a spin that is not there).
    # The resting test is derivatives()'s, at the state the step ends in.
    if s[Z] < 0.0 or s[VZ] < 0.0:
        return
    if _az(math.cos(s[PHI]) * math.cos(s[THETA]), rotor_wrench(s[12:16], p)[0], s[VZ], p,
           dist) >= 0.0:
        s[VX] = s[VY] = s[VZ] = 0.0
        s[DPHI] = s[DTHETA] = s[DPSI] = 0.0


def _set_instant_rotors(s: list, cmd, p: PlantParams) -> None:
    if p.motor_tau <= 0.0:
        for i in range(4):
            c = cmd[i]
            s[12 + i] = (0.0 if c < 0.0 else 1.0 if c > 1.0 else c) * p.omega_max


def step(s: list, cmd, p: PlantParams, dist, dt: float, method: str = "euler",
         substeps: int = 1) -> list:
    """Advance the state by one control period with the command and disturbances held (ZOH)."""
    s = list(s)
    _set_instant_rotors(s, cmd, p)
    h = dt / substeps
    for _ in range(substeps):
        if method == "euler":
            d = derivatives(s, cmd, p, dist)
            s = [a + h * b for a, b in zip(s, d)]
        else:
            k1 = derivatives(s, cmd, p, dist)
            k2 = derivatives([a + 0.5 * h * b for a, b in zip(s, k1)], cmd, p, dist)
            k3 = derivatives([a + 0.5 * h * b for a, b in zip(s, k2)], cmd, p, dist)
            k4 = derivatives([a + h * b for a, b in zip(s, k3)], cmd, p, dist)
            s = [a + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                 for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
        _clamp_ground(s)
        _hold(s, p, dist)
    return s


def initial_state(position_up, attitude_deg) -> list:
    """State at rest from a scenario's initial position (z altitude up) and attitude (deg)."""
    s = [0.0] * N_STATE
    s[X], s[Y], s[Z] = position_up[0], position_up[1], -position_up[2]
    s[PHI], s[THETA], s[PSI] = (math.radians(a) for a in attitude_deg)
    return s


def tilt(s) -> float:
    """Angle between the body z axis and the vertical, rad (0 level, pi upside down)."""
    c = math.cos(s[PHI]) * math.cos(s[THETA])
    return math.acos(-1.0 if c < -1.0 else 1.0 if c > 1.0 else c)


def body_rates(s) -> tuple[float, float, float]:
    """Body rates (p, q, r) FRD from Euler angles and their rates (ZYX kinematics)."""
    phi, th = s[PHI], s[THETA]
    dphi, dth, dpsi = s[DPHI], s[DTHETA], s[DPSI]
    cph, sph, cth, sth = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th)
    return (dphi - sth * dpsi, cph * dth + sph * cth * dpsi, -sph * dth + cph * cth * dpsi)
