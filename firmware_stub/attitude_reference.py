"""From a desired acceleration to thrust and desired attitude, and the desired attitude's rate and
acceleration: the outer-to-inner-loop interface that FCS 2 and FCS 3 share, with what their
parameter sets and state have in common."""

from __future__ import annotations

import math

from .fcs.base import Range, span

GROUPS = ("xy", "z", "rp", "yaw")  # a cascade's parameter groups: x and y, z, roll and pitch, yaw
CHANNEL_GROUPS = ("xy", "xy", "z", "rp", "rp", "yaw")  # the group of channels x, y, z, phi, ...

# The cascade's own parameters, in every set of FCS 2 and FCS 3 alike, and their ranges.
CASCADE_PARAMS = {
    "tilt_max_deg": 35.0,   # deg: largest thrust-vector tilt eq. (80) may ask for
    "w_min": 2.0,           # m/s^2: least upward specific force eq. (80) may ask for
    "td_omega": 12.0,       # rad/s: bandwidth of the desired-angle rate/acceleration filter
}
CASCADE_RANGES = {"tilt_max_deg": span(0.0, 89.0), "w_min": span(0.0, 30.0),
                  "td_omega": span(0.1, 1e4)}


def cascade_params(group_ranges: dict[str, Range], xy: dict, z: dict, rp: dict,
                   yaw: dict) -> dict[str, float]:
    """A parameter set: each group's gains (named as ``group_ranges`` names them, every one
    given) as ``<group>_<gain>``, then the cascade's own parameters."""
    p = {}
    for group, gains in zip(GROUPS, (xy, z, rp, yaw)):
        if set(gains) != set(group_ranges):
            raise ValueError(f"group {group}: gains {sorted(gains)}, need {sorted(group_ranges)}")
        p.update({f"{group}_{k}": gains[k] for k in group_ranges})
    p.update(CASCADE_PARAMS)
    return p


def cascade_ranges(group_ranges: dict[str, Range]) -> dict[str, Range]:
    """Every parameter's range: each group's gains, then the cascade's own."""
    return {f"{g}_{k}": r for g in GROUPS for k, r in group_ranges.items()} | CASCADE_RANGES


def per_channel(params: dict[str, float], gain: str) -> list[float]:
    """One gain for each channel x, y, z, phi, theta, psi, from its group (firmware: a const
    array)."""
    return [params[f"{g}_{gain}"] for g in CHANNEL_GROUPS]


def cascade_init(fcs, airframe, dt: float) -> None:
    """The state and constants every cascade keeps: eq. (80)'s limits and vehicle, its output
    (u_z, phi_d, theta_d), the desired-angle filter and the last desired angles."""
    p = fcs.params
    fcs.tilt_max = math.radians(p["tilt_max_deg"])
    fcs.w_min = p["w_min"]
    fcs.m = airframe.mass
    fcs.g = airframe.g
    fcs.jxx, fcs.jyy, fcs.jzz = airframe.jxx, airframe.jyy, airframe.jzz
    fcs.uz_max = 4.0 * airframe.rotor_thrust_max
    fcs.att_ref = [0.0, 0.0, 0.0]  # u_z, phi_d, theta_d from eq. (80)
    fcs.angle_ref = AngleReferenceFilter(p["td_omega"], dt)
    fcs.phi_d = 0.0
    fcs.theta_d = 0.0


def thrust_and_attitude(fx: float, fy: float, fz: float, psi_d: float, m: float, g: float,
                        tilt_max: float, w_min: float, uz_max: float, out: list) -> list:
    """Paper eq. (80), NED: desired acceleration F^d (m/s^2, world NED, without gravity: the plant's
    z'' = -u_z c(phi)c(theta)/m + g) to total thrust and desired roll and pitch.

      u_z     = m sqrt(Fx^2 + Fy^2 + (Fz - g)^2)
      phi_d   = arcsin(-(m/u_z)(Fx s(psi_d) - Fy c(psi_d)))
      theta_d = arctan((Fx c(psi_d) + Fy s(psi_d)) / (Fz - g))

    Guards (not in the paper): the upward specific force g - Fz is held >= w_min > 0 (so u_z > 0 and
    the arctan's denominator never vanishes); the horizontal part is scaled down so the tilt of the
    thrust vector is <= tilt_max (rad); the arcsin argument is clipped to [-1, 1]; u_z is clipped to
    uz_max after the angles are computed. Writes out[0] = u_z (N), out[1] = phi_d, out[2] = theta_d
    (rad) and returns ``out``.
    """
    w = g - fz
    if w < w_min:
        w = w_min
    h = math.sqrt(fx * fx + fy * fy)
    h_max = w * math.tan(tilt_max)
    if h > h_max:
        k = h_max / h
        fx *= k
        fy *= k
    uz = m * math.sqrt(fx * fx + fy * fy + w * w)
    sp = math.sin(psi_d)
    cp = math.cos(psi_d)
    arg = -(m / uz) * (fx * sp - fy * cp)
    if arg > 1.0:
        arg = 1.0
    elif arg < -1.0:
        arg = -1.0
    out[1] = math.asin(arg)
    out[2] = math.atan((fx * cp + fy * sp) / (-w))
    out[0] = uz if uz < uz_max else uz_max
    return out


class AngleReferenceFilter:
    """Critically damped second-order filter (natural frequency ``omega``, rad/s) of phi_d and
    theta_d, stepped by explicit Euler: the attitude loop tracks its output triple (angle, rate,
    acceleration), which the position loop alone cannot supply."""

    def __init__(self, omega: float, dt: float) -> None:
        self.w = omega
        self.dt = dt
        self.reset()

    def reset(self) -> None:
        # filter states (angle, rate) and this step's outputs
        self._phi = self._phi_rate = self._theta = self._theta_rate = 0.0
        self.phi = self.phi_rate = self.phi_acc = 0.0
        self.theta = self.theta_rate = self.theta_acc = 0.0
        self.started = False

    def update(self, phi_d: float, theta_d: float) -> None:
        """This step's outputs are the state before the Euler step, and its acceleration."""
        if not self.started:
            self._phi, self._theta = phi_d, theta_d
            self.started = True
        w, dt = self.w, self.dt
        self.phi, self.phi_rate = self._phi, self._phi_rate
        self.phi_acc = w * w * (phi_d - self._phi) - 2.0 * w * self._phi_rate
        self.theta, self.theta_rate = self._theta, self._theta_rate
        self.theta_acc = w * w * (theta_d - self._theta) - 2.0 * w * self._theta_rate
        self._phi += dt * self.phi_rate
        self._phi_rate += dt * self.phi_acc
        self._theta += dt * self.theta_rate
        self._theta_rate += dt * self.theta_acc


def cascade_update(fcs, est, sp, out, error_sign: float):
    """One period of a position-attitude cascade (the paper's Figure 2) for a controller that
    provides ``channel(axis, e, e_dot, feed_forward, f)`` and ``attitude(...)``: the position
    channels give a desired acceleration, eq. (80) turns it into thrust and desired roll and
    pitch, the filter supplies their rates and accelerations, the attitude channels the torques.
    ``error_sign`` is +1 for errors taken as measured - reference, -1 for reference - measured."""
    s = error_sign
    fx = fcs.channel(fcs.X, s * (est.x - sp.x), s * (est.vx - sp.vx), sp.ax, 0.0)
    fy = fcs.channel(fcs.Y, s * (est.y - sp.y), s * (est.vy - sp.vy), sp.ay, 0.0)
    fz = fcs.channel(fcs.Z, s * (est.z - sp.z), s * (est.vz - sp.vz), sp.az, 0.0)
    ref = thrust_and_attitude(fx, fy, fz, sp.yaw, fcs.m, fcs.g, fcs.tilt_max, fcs.w_min,
                              fcs.uz_max, fcs.att_ref)                                  # (80)
    fcs.phi_d = ref[1]
    fcs.theta_d = ref[2]
    f = fcs.angle_ref
    f.update(ref[1], ref[2])
    fcs.attitude(est, f.phi, f.theta, sp.yaw, f.phi_rate, f.theta_rate, sp.yaw_rate,
                 f.phi_acc, f.theta_acc, 0.0, out)
    out.u_z = ref[0]
    return out
