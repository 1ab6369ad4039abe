"""FCS 3 of the paper's Table 2: integral backstepping sliding mode control (IBSMC), the paper's
ref. [29], for the position and the attitude loops, with the discontinuous sign() switching term
the paper blames for chattering.

Source of the law (docs/fcs2_fcs3.md gives the derivation and the reading):
  Z. Jia, J. Yu, Y. Mei, Y. Chen, Y. Shen, X. Ai, "Integral backstepping sliding mode control for
  quadrotor helicopter under external uncertain disturbances", Aerospace Science and Technology 68
  (2017) 299-307, which puts a sliding-mode reaching law on the integral backstepping design of
  S. Bouabdallah, R. Siegwart, "Full control of a quadrotor", IROS 2007 (eqs. B(24)-(29) there).
  Jia's paper itself was not available here; the form below is the standard IBSMC built on
  Bouabdallah's integral backstepping, and "J(n)" marks the step of that construction, not a
  verified equation number of Jia et al.

Per channel q (x, y, z, phi, theta, psi) with model q'' = f_q + g_q u_q + d_q:

  e1    = q_d - q,    chi' = e1 (integral of the tracking error)          J(1)  / B(24), B(26)
  alpha = q_d' + c1 e1 + lam chi          (virtual velocity)               J(2)  / B(25)
  e2    = alpha - q' = e1' + c1 e1 + lam chi  = s  (the sliding variable)  J(3)  / B(27)
  s'    = -e1 - k1 sign(s) - k2 s         (constant-plus-proportional reaching law)   J(4)
  u     = g^-1 [ (1 - c1^2 + lam) e1 + c1 e2 - c1 lam chi + q_d'' - f + k1 sign(s) + k2 s ]  J(5)

With V = e1^2/2 + lam chi^2/2 + s^2/2, V' = -c1 e1^2 - k2 s^2 - k1 |s| - s d <= 0 when k1 > |d|
(d in acceleration units). Bouabdallah's integral backstepping is the case k1 = 0, k2 = c2.

Position loop -> desired acceleration (NED) -> thrust and desired roll/pitch by the paper's eq. (80)
(``firmware_stub.attitude_reference``, shared with FCS 2). Desired-angle rates and accelerations
come from a second-order linear tracking filter. The integral states are held in
[-chi_max, chi_max] (an anti-windup bound, not in the source).

Firmware form: fixed state allocated in __init__; update() allocates nothing; explicit Euler at dt.
"""

from __future__ import annotations

from ..attitude_reference import (
    cascade_init,
    cascade_params,
    cascade_ranges,
    cascade_update,
    per_channel,
)
from ..scalar import sign, wrap_pi
from ..signals import Setpoint, StateEstimate, Wrench
from .base import FlightControlSystem, span

# The ranges: c1 > 0 (checked strictly where the controller is built), the other gains and the
# integral bound non-negative, each far above any set.
_GROUP_RANGES = dict(c1=span(1e-6, 1e3), lam=span(0.0, 1e3), k1=span(0.0, 1e3),
                     k2=span(0.0, 1e3), chi_max=span(0.0, 1e3))
# Units: c1 1/s, lam 1/s^2, k2 1/s, k1 m/s^2 (position) or rad/s^2 (attitude), chi_max m s or rad s.
# Tuned on a model (10)-(11) plant with the scenario's uncertainties (docs/fcs2_fcs3.md, "Tuning").
# Equivalent PID gains (e2 = e1' + c1 e1 + lam chi): P = 1 + lam + c1 k2, D = c1 + k2, I = lam k2.
_DEF_XY = dict(c1=1.2, lam=1.0, k1=0.5, k2=4.0, chi_max=0.5)
_DEF_Z = dict(c1=2.2, lam=3.0, k1=0.5, k2=1.0, chi_max=2.0)
_DEF_RP = dict(c1=20.0, lam=1.5, k1=5.0, k2=7.0, chi_max=10.0)
_DEF_YAW = dict(c1=20.0, lam=2.0, k1=5.0, k2=1.5, chi_max=10.0)
# k1 sized by the theory (k1 > sup|d|: 0.5 N m / J ~ 22 rad/s^2 on the attitude, 0.3 g on z).
_BND_RP = dict(_DEF_RP, k1=22.0)
_BND_YAW = dict(_DEF_YAW, k1=15.0)
_BND_Z = dict(_DEF_Z, k1=3.0)
# At FCS4's control effort: tools/tune.py from the set matched to FCS4's readings, with
# --match-iadu fcs4 --with-nominal --without uncertainty --axes x,y,z (IADU no higher than FCS4's
# default 25hz set in the same flight, per input; seeds 21, 22; docs/fcs2_fcs3.md, "At FCS4's
# control effort").
_MAT_XY = dict(c1=0.134, lam=0.533, k1=0.0636, k2=9.32, chi_max=0.5)
_MAT_Z = dict(c1=4.81, lam=11.0, k1=0.0838, k2=0.230, chi_max=2.0)
_MAT_RP = dict(c1=40.7, lam=3.62, k1=0.380, k2=29.1, chi_max=10.0)
_MAT_YAW = dict(c1=29.0, lam=2.0, k1=0.550, k2=3.53, chi_max=10.0)


class IBSMC(FlightControlSystem):
    name = "fcs3"
    parameter_sets = {
        "default": cascade_params(_GROUP_RANGES, _DEF_XY, _DEF_Z, _DEF_RP, _DEF_YAW),
        "50hz": cascade_params(_GROUP_RANGES, _DEF_XY, _DEF_Z, _DEF_RP, _DEF_YAW),
        "bound": cascade_params(_GROUP_RANGES, _DEF_XY, _BND_Z, _BND_RP, _BND_YAW),
        "matched": cascade_params(_GROUP_RANGES, _MAT_XY, _MAT_Z, _MAT_RP, _MAT_YAW),
    }
    ranges = cascade_ranges(_GROUP_RANGES)
    internals = ("s_x", "s_y", "s_z", "s_phi", "s_theta", "s_psi",
                 "chi_x", "chi_y", "chi_z", "chi_phi", "chi_theta", "chi_psi",
                 "phi_d", "theta_d")

    X, Y, Z, PHI, THETA, PSI = 0, 1, 2, 3, 4, 5

    def __init__(self, airframe, dt, param_set=None, overrides=None):
        super().__init__(airframe, dt, param_set, overrides)
        p = self.params
        self.c1 = per_channel(p, "c1")
        self.lam = per_channel(p, "lam")
        self.k1 = per_channel(p, "k1")
        self.k2 = per_channel(p, "k2")
        self.chi_max = per_channel(p, "chi_max")
        for i in range(6):
            if self.c1[i] <= 0.0 or self.lam[i] < 0.0 or self.k1[i] < 0.0 or self.k2[i] < 0.0:
                raise ValueError(f"{self.name}: need c1 > 0 and lam, k1, k2 >= 0 (channel {i})")
        cascade_init(self, airframe, dt)
        # State (allocated once)
        self.chi = [0.0] * 6
        self.s = [0.0] * 6
        self.u_sw = [0.0] * 6   # the switching part k1 sign(s) of the last step (accel units)
        self.reset()

    def reset(self) -> None:
        for i in range(6):
            self.chi[i] = 0.0
            self.s[i] = 0.0
            self.u_sw[i] = 0.0
        self.angle_ref.reset()
        self.phi_d = 0.0
        self.theta_d = 0.0

    def channel(self, i: int, e1: float, e1d: float, qdd_d: float, f: float) -> float:
        """One IBSMC channel; e1 = q_d - q, e1d = q_d' - q'. Returns g*u (acceleration units)."""
        c1 = self.c1[i]
        lam = self.lam[i]
        chi = self.chi[i]
        e2 = e1d + c1 * e1 + lam * chi                                               # J(3)
        self.s[i] = e2
        sw = self.k1[i] * sign(e2)                                                    # J(4)
        self.u_sw[i] = sw
        v = ((1.0 - c1 * c1 + lam) * e1 + c1 * e2 - c1 * lam * chi + qdd_d - f
             + sw + self.k2[i] * e2)                                                 # J(5)
        # chi' = e1, explicit Euler, with the anti-windup bound.
        chi += self.dt * e1                                                          # J(1)
        cm = self.chi_max[i]
        if chi > cm:
            chi = cm
        elif chi < -cm:
            chi = -cm
        self.chi[i] = chi
        return v

    def attitude(self, est: StateEstimate, phi_d: float, theta_d: float, psi_d: float,
                 phi_rd: float, theta_rd: float, psi_rd: float,
                 phi_ad: float, theta_ad: float, psi_ad: float, out: Wrench) -> Wrench:
        """Attitude loop on model (20)-(21): fills out.u_phi, u_theta, u_psi (N m)."""
        jxx, jyy, jzz = self.jxx, self.jyy, self.jzz
        pd, td, sd = est.phi_dot, est.theta_dot, est.psi_dot
        f_phi = (jyy - jzz) / jxx * td * sd                                           # (21)
        f_theta = (jzz - jxx) / jyy * pd * sd
        f_psi = (jxx - jyy) / jzz * pd * td
        out.u_phi = jxx * self.channel(self.PHI, phi_d - est.phi, phi_rd - pd, phi_ad, f_phi)
        out.u_theta = jyy * self.channel(self.THETA, theta_d - est.theta, theta_rd - td,
                                         theta_ad, f_theta)
        out.u_psi = jzz * self.channel(self.PSI, wrap_pi(psi_d - est.psi), psi_rd - sd,
                                       psi_ad, f_psi)
        return out

    def update(self, est: StateEstimate, sp: Setpoint, out: Wrench) -> Wrench:
        # Errors reference - measured, as the backstepping steps are written.
        return cascade_update(self, est, sp, out, -1.0)

    def internal_values(self, out: list) -> None:
        for i in range(6):
            out[i] = self.s[i]
            out[6 + i] = self.chi[i]
        out[12] = self.phi_d
        out[13] = self.theta_d
