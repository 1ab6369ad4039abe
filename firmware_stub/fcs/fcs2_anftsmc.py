"""FCS 2 of the paper's Table 2: adaptive nonsingular fast terminal sliding mode control (ANFTSMC),
the paper's ref. [53], for the position and the attitude loops.

Source of the law (docs/fcs2_fcs3.md gives the derivation and the reading):
  M. Labbadi, M. Cherkaoui, "Robust adaptive nonsingular fast terminal sliding-mode tracking control
  for an uncertain quadrotor UAV subjected to disturbances", ISA Transactions 99 (2020) 290-304.
  Equation numbers "L(n)" below are that paper's, as read through the public reconstruction
  github.com/Ghaith-Chamaa/Quadrotor-RANFTSMC-Control-System (the paper itself was not available
  here); the surface is the nonsingular fast terminal surface of Yang & Yang (2011).

Per channel q (x, y, z, phi, theta, psi), with e = q - q_d, e' = q' - q_d' and the channel model
q'' = f_q + g_q u_q + d_q (position: model (11), f = 0, g = 1, u a desired acceleration fed to
eq. (80); attitude: model (20)-(21), g = 1/J):

  sigma = e + b1 |e|^alpha sign(e) + b2 |e'|^beta sign(e')                       L(26), L(56)
  u_eq  = q_d'' - f - (1/(beta b2)) |e'|^(2-beta) (1 + alpha b1 |e|^(alpha-1)) sign(e')   L(28)
  u_sw  = -c sigma - K sign(sigma),  K = a0^ + a1^ |e| + a2^ |e'| + h               L(29)
  a0^'  = mu0 |sigma| |e'|^(beta-1)                                                 L(44), L(60)
  a1^'  = mu1 |sigma| |e| |e'|^(beta-1)                                             L(45), L(61)
  a2^'  = mu2 |sigma| |e'|^beta                                                     L(46), L(62)
  u     = g^-1 (u_eq + u_sw)                                                        L(41)-(43)

with 1 < beta < 2 and alpha > beta. Two practical additions, not in the source, both standard for
adaptive SMC in discrete time and both switchable off: the adaptation stops inside a dead zone
|sigma| < sigma_dz (the quasi-sliding band of an Euler-discretised SMC never reaches 0, so the
source's laws would grow the gains forever), and each a_i^ is held in [0, a_max].
The switching term is the source's sign(sigma); with `bl` > 0 it is sat(sigma/bl) instead.

Position loop -> desired acceleration -> thrust and desired roll/pitch by the paper's eq. (80)
(``firmware_stub.attitude_reference``, shared with FCS 3). Desired-angle rates and accelerations
come from a second-order linear tracking filter (the source differentiates the virtual commands
analytically; here, as on a real autopilot, they are filtered numerically).

Firmware form: fixed state allocated in __init__; update() allocates nothing; explicit Euler at dt.
"""

from __future__ import annotations

import math

from ..attitude_reference import (
    cascade_init,
    cascade_params,
    cascade_ranges,
    cascade_update,
    per_channel,
)
from ..scalar import sign, spow, wrap_pi
from ..signals import Setpoint, StateEstimate, Wrench
from .base import FlightControlSystem, span


def switch(x: float, bl: float) -> float:
    """sign(x) if bl <= 0, else the boundary-layer saturation sat(x / bl)."""
    if bl <= 0.0:
        return sign(x)
    y = x / bl
    if y > 1.0:
        return 1.0
    if y < -1.0:
        return -1.0
    return y


# Parameter groups: xy (x and y), z, rp (roll and pitch), yaw. Units: b1 in m^(1-alpha) (position)
# or rad^(1-alpha) (attitude); b2 in s^beta m^(1-beta) or s^beta rad^(1-beta); c in 1/s^2 * (s^beta
# ...), h and a_i^ in m/s^2 or rad/s^2 (acceleration units: the source's laws are written after
# division by g_q); mu in the units that make a_i^' come out in m/s^3 or rad/s^3.
# The ranges: the source's exponents, 1 < beta < 2 and alpha > beta (checked strictly where the
# controller is built); gains and boundary layers non-negative, each bounded far above any set
# (acceleration units: m/s^2 or rad/s^2).
_GROUP_RANGES = dict(b1=span(0.0, 1e3), b2=span(1e-6, 1e2), c=span(0.0, 1e3), alpha=span(1.0, 5.0),
                     beta=span(1.0, 2.0), h=span(0.0, 1e3), mu0=span(0.0, 1e3),
                     mu1=span(0.0, 1e3), mu2=span(0.0, 1e3), a_max=span(0.0, 1e4),
                     sigma_dz=span(0.0, 10.0), bl=span(0.0, 1e2))
# The source's Table 2 values (as reconstructed), for its 0.74 kg vehicle; kept as "source".
_SRC_POS = dict(b1=0.03, b2=0.8, c=1.21, alpha=2.0, beta=5.0 / 3.0, h=1.5,
                mu0=0.5, mu1=0.001, mu2=0.01, a_max=50.0, sigma_dz=0.0, bl=0.0)
_SRC_ATT = dict(b1=8.7406, b2=0.4838, c=11.718, alpha=1.2, beta=1.0885, h=1.5,
                mu0=0.0118, mu1=6.2942e-4, mu2=0.01, a_max=200.0, sigma_dz=0.0, bl=0.0)

# Exponents are the source's. Position uses a boundary layer, because h_z must exceed the +30 %
# mass (0.3 g = 2.9 m/s^2) and sign() with that gain switches the thrust by +-2 h_z m = +-10 N at
# every step; so does attitude: with the source's sign(sigma) the adapted gains chatter the
# torques by +-4 N m and the vehicle is lost in nominal scenario 2 (tested). z as first tuned on
# a model (10)-(11) plant; x, y, roll/pitch and yaw by tools/tune.py on the bench with the
# scenarios as written, with the +30 % mass and +50 % inertia off (the plant of the controller's
# own model) and nominal (--without uncertainty --with-nominal, x, y, z, seeds 21, 22;
# docs/fcs2_fcs3.md); then the yaw boundary layer widened by hand from the search's 0.1 to 0.3,
# which cuts the yaw IADU 3-8x for 6 % more yaw error. The first default, tuned on the perturbed
# plant only, lost the vehicle in 12 of 12 flights with the uncertainty off: its roll/pitch
# torques alternated every sample.
_DEF_XY = dict(b1=0.03, b2=0.750, c=11.2, alpha=2.0, beta=5.0 / 3.0, h=0.619,
               mu0=0.5, mu1=0.05, mu2=0.05, a_max=4.0, sigma_dz=0.05, bl=0.180)
_DEF_Z = dict(b1=0.03, b2=0.75, c=2.6, alpha=2.0, beta=5.0 / 3.0, h=3.0,
              mu0=0.5, mu1=0.05, mu2=0.05, a_max=4.0, sigma_dz=0.05, bl=0.05)
_DEF_RP = dict(b1=42.4, b2=0.647, c=14.2, alpha=1.2, beta=1.0885, h=0.503,
               mu0=2.0, mu1=0.5, mu2=0.5, a_max=25.0, sigma_dz=0.1, bl=0.928)
_DEF_YAW = dict(b1=38.0, b2=0.665, c=1.96, alpha=1.2, beta=1.0885, h=0.514,
                mu0=2.0, mu1=0.5, mu2=0.5, a_max=25.0, sigma_dz=0.1, bl=0.3)
# At FCS4's control effort (IADU below its 25hz set's on every input, in every flight of both
# scenarios, six seeds; docs/fcs2_fcs3.md): the default's x, y and attitude gains; the altitude
# gains that tools/tune.py --match-iadu fcs4 --with-nominal --axes x,y,z found for the first
# `matched` (seeds 21, 22; its x, y and attitude gains limit-cycled on the nominal plant); and
# the yaw boundary layer widened by hand from 0.3 to 0.6, which brings yaw under FCS4's.
_MAT_Z = dict(_DEF_Z, b2=0.494, c=7.17, h=2.18, bl=0.0153)
_MAT_YAW = dict(_DEF_YAW, bl=0.6)


class ANFTSMC(FlightControlSystem):
    name = "fcs2"
    parameter_sets = {
        "default": cascade_params(_GROUP_RANGES, _DEF_XY, _DEF_Z, _DEF_RP, _DEF_YAW),
        "50hz": cascade_params(_GROUP_RANGES, _DEF_XY, _DEF_Z, _DEF_RP, _DEF_YAW),
        "source": cascade_params(_GROUP_RANGES, _SRC_POS, _SRC_POS, _SRC_ATT, _SRC_ATT),
        "matched": cascade_params(_GROUP_RANGES, _DEF_XY, _MAT_Z, _DEF_RP, _MAT_YAW),
    }
    ranges = cascade_ranges(_GROUP_RANGES)
    internals = (
        "sigma_x", "sigma_y", "sigma_z", "sigma_phi", "sigma_theta", "sigma_psi",
        "K_x", "K_y", "K_z", "K_phi", "K_theta", "K_psi",
        "phi_d", "theta_d",
    )

    # Channel indices
    X, Y, Z, PHI, THETA, PSI = 0, 1, 2, 3, 4, 5

    def __init__(self, airframe, dt, param_set=None, overrides=None):
        super().__init__(airframe, dt, param_set, overrides)
        p = self.params
        # Per-channel gains, flattened once into fixed-size lists (firmware: const arrays).
        self.b1 = per_channel(p, "b1")
        self.b2 = per_channel(p, "b2")
        self.c = per_channel(p, "c")
        self.alpha = per_channel(p, "alpha")
        self.beta = per_channel(p, "beta")
        self.h = per_channel(p, "h")
        self.mu0 = per_channel(p, "mu0")
        self.mu1 = per_channel(p, "mu1")
        self.mu2 = per_channel(p, "mu2")
        self.a_max = per_channel(p, "a_max")
        self.sigma_dz = per_channel(p, "sigma_dz")
        self.bl = per_channel(p, "bl")
        for i in range(6):
            if not (1.0 < self.beta[i] < 2.0 and self.alpha[i] > self.beta[i]):
                raise ValueError(f"{self.name}: need 1 < beta < 2 and alpha > beta (channel {i})")
            if self.b2[i] <= 0.0 or self.c[i] < 0.0:
                raise ValueError(f"{self.name}: b2 must be > 0 and c >= 0 (channel {i})")
        cascade_init(self, airframe, dt)
        # State (allocated once)
        self.a0 = [0.0] * 6
        self.a1 = [0.0] * 6
        self.a2 = [0.0] * 6
        self.sigma = [0.0] * 6
        self.K = [0.0] * 6
        self.reset()

    def reset(self) -> None:
        for i in range(6):
            self.a0[i] = 0.0
            self.a1[i] = 0.0
            self.a2[i] = 0.0
            self.sigma[i] = 0.0
            self.K[i] = self.h[i]
        self.angle_ref.reset()
        self.phi_d = 0.0
        self.theta_d = 0.0

    # One channel of the ANFTSMC: returns u_eq + u_sw (acceleration units) and steps the gains.
    def channel(self, i: int, e: float, ed: float, qdd_d: float, f: float) -> float:
        b1 = self.b1[i]
        b2 = self.b2[i]
        al = self.alpha[i]
        be = self.beta[i]
        ae = abs(e)
        aed = abs(ed)
        s = e + b1 * spow(e, al) + b2 * spow(ed, be)                                   # L(26)/(56)
        self.sigma[i] = s
        k = self.a0[i] + self.a1[i] * ae + self.a2[i] * aed + self.h[i]              # L(29)
        self.K[i] = k
        u_eq = (qdd_d - f - (1.0 / (be * b2)) * spow(ed, 2.0 - be)
                * (1.0 + al * b1 * math.pow(ae, al - 1.0)))                          # L(28)
        u_sw = -self.c[i] * s - k * switch(s, self.bl[i])                            # L(29)
        # Adaptive laws, explicit Euler (L(44)-(46), L(60)-(62)), dead zone and bound.
        abs_s = abs(s)
        if abs_s > self.sigma_dz[i]:
            edb1 = math.pow(aed, be - 1.0)
            dt = self.dt
            amax = self.a_max[i]
            a = self.a0[i] + dt * self.mu0[i] * abs_s * edb1
            self.a0[i] = amax if a > amax else a
            a = self.a1[i] + dt * self.mu1[i] * abs_s * ae * edb1
            self.a1[i] = amax if a > amax else a
            a = self.a2[i] + dt * self.mu2[i] * abs_s * aed * edb1
            self.a2[i] = amax if a > amax else a
        return u_eq + u_sw

    def attitude(self, est: StateEstimate, phi_d: float, theta_d: float, psi_d: float,
                 phi_rd: float, theta_rd: float, psi_rd: float,
                 phi_ad: float, theta_ad: float, psi_ad: float, out: Wrench) -> Wrench:
        """Attitude loop on model (20)-(21): fills out.u_phi, u_theta, u_psi (N m)."""
        jxx, jyy, jzz = self.jxx, self.jyy, self.jzz
        pd, td, sd = est.phi_dot, est.theta_dot, est.psi_dot
        f_phi = (jyy - jzz) / jxx * td * sd                                           # (21)
        f_theta = (jzz - jxx) / jyy * pd * sd
        f_psi = (jxx - jyy) / jzz * pd * td
        v = self.channel(self.PHI, est.phi - phi_d, pd - phi_rd, phi_ad, f_phi)
        out.u_phi = jxx * v                                                           # g^-1 = J
        v = self.channel(self.THETA, est.theta - theta_d, td - theta_rd, theta_ad, f_theta)
        out.u_theta = jyy * v
        v = self.channel(self.PSI, wrap_pi(est.psi - psi_d), sd - psi_rd, psi_ad, f_psi)
        out.u_psi = jzz * v
        return out

    def update(self, est: StateEstimate, sp: Setpoint, out: Wrench) -> Wrench:
        # Position loop: virtual accelerations (NED), model (11) with f = 0 (drag unknown); errors
        # measured - reference.
        return cascade_update(self, est, sp, out, 1.0)

    def internal_values(self, out: list) -> None:
        for i in range(6):
            out[i] = self.sigma[i]
            out[6 + i] = self.K[i]
        out[12] = self.phi_d
        out[13] = self.theta_d
