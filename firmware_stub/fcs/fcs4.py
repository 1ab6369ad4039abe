"""FCS4: the paper's TSMBAADC flight control system (Table 2), written as firmware.

Attitude (§3.1): REDBTD (19) supplies phi_d, theta_d and their first two derivatives; the FTO (22)
estimates the lumped disturbance; the CNTSMC surface (28) and law (33) with the reaching law (32)
integrated so the torque is continuous. Position (§3.2): one FXESO (48)-(49) per axis estimates
velocity and disturbance from position only (velocity-free: est.vx.. are never read); the
BSITSMC law (53)-(77) with the SMBF (68) restoring the virtual control's derivative; thrust and
desired roll/pitch by (80). Equation forms, errata and discretisation: docs/fcs4.md.

Frames: NED world, FRD body, Euler ZYX. The model is the paper's (10)-(11) in NED as printed
(z'' = -u_z c(phi) c(theta) / m + g), so every equation is used with the signs it is printed with.

Written as firmware: all state is allocated in __init__, update() allocates no containers, scalar
float arithmetic with ``math``, one step of each block per control period dt: implicit Euler
(set-valued sign) for FTO, REDBTD, SMBF, linearly implicit Euler for the FXESO, the sampled flow
of (37) for the reaching law, explicit Euler for the rest; each selectable (docs/fcs4.md,
"Discretisation of each block").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import ClassVar

from ..airframe import Airframe
from ..differentiators import REDBTD, SMBF
from ..observers import FTO, FXESO
from ..scalar import clamp, fal, fal_slope, sign, spow, wrap_pi
from ..signals import Setpoint, StateEstimate, Wrench
from .base import FlightControlSystem, Range, span, switch

# §4.2, exactly as printed (with the errata's readings), plus the constants the paper leaves open.
_PAPER: dict[str, float] = {
    # CNTSMC (28)-(33), §4.2
    "k1_phi": 10.0, "k2_phi": 10.0, "k1_theta": 10.0, "k2_theta": 10.0,
    "k1_psi": 15.0, "k2_psi": 15.0,
    "lambda_eta": 3.5, "mu_eta": 12.0,  # reaching law (32)
    "alpha_bar": 0.85,  # Remark 13 -> exponents on e: 0.739/1.353, on e': 0.85/1.15 (ERRATA 3)
    "xi": 1.5, "eps": 0.001,  # reaching-law exponents of (32)
    # FTO (22), §4.2
    "rho1_eta": 20.0, "rho2_eta": 15.0, "rho3_eta": 2.0, "l_eta": 3.0,
    # BSITSMC (53)-(77), §4.2 (xi_{i,1}, xi_{i,2}, lambda_{i,1}, lambda_{i,2} common to x, y, z)
    "xi1": 0.5, "xi2": 1.2, "lam1": 0.012, "lam2": 0.01, "alpha": 0.8,
    "k1_x": 0.25, "k2_x": 0.15, "k1_y": 0.6, "k2_y": 0.12, "k1_z": 0.71, "k2_z": 0.2,
    # SMBF (68), §4.2 ("r = 3" is used nowhere, ERRATA 10)
    "smbf_theta0": 1.2, "smbf_theta1": 1.6, "smbf_theta2": 2.5, "smbf_L": 1.5,
    # FXESO (48), §4.2: a_bar = 1 - eps1 = 0.74, b_bar = 1 + eps2 = 1.2
    "a_bar": 0.74, "b_bar": 1.2,
    # (48)'s rho_i per order i = 1..3; §4.2 gives one value per axis for all three.
    "rho1_x": 5.0, "rho2_x": 5.0, "rho3_x": 5.0, "rhobar_x": 5.0,
    "rho1_y": 10.0, "rho2_y": 10.0, "rho3_y": 10.0, "rhobar_y": 10.0,
    "rho1_z": 10.0, "rho2_z": 10.0, "rho3_z": 10.0, "rhobar_z": 12.0, "l_p": 5.0,
    # --- constants the paper leaves open (chosen; reasons in docs/fcs4.md) ---
    "td_L": 2.5,  # REDBTD Lipschitz constant L (rad/s^3), ERRATA 5
    "sigmoid_h": 20.0,  # h of (49)
    "sigmoid_delta_h": 6.0,  # delta of (49) times h: 6 = continuous to 0.5 %, 1 = jump 0.46 -> 1
    "eta_ddot_source": 0.0,  # ERRATA 13: 0 = FTO model (Gamma_0'), 1 = backward difference
    "reach_disc": 1.0,  # (32): 0 = forward Euler, 1 = exact sampled flow of (37)
    "dphi1_source": 0.0,  # phi_1' in (77): 0 = SMBF z1 (68), 1 = closed form -xi1 s2 - lam1 s1
    "tilt_max_deg": 35.0,  # tilt limit applied before (80)
    "thrust_min_g": 0.2,  # lower bound of the vertical specific force g - F_z^d, in g
    "thrust_max_g": 2.5,  # upper bound of g - F_z^d, in g
    "ur_max": 200.0,  # |u_r| limit (rad/s^2): integrator guard
    "int_max": 100.0,  # |integral| limit of (54), (64), (72): integrator guard
    # --- discretisation choices (docs/fcs4.md, "Discretisation") ---
    "observer_input": 2.0,  # input FTO/FXESO integrate over [t_k-1, t_k]: 0 = previous (u_k-2,
    #                         one sample late), 1 = commanded u_k-1, 2 = achieved u_k-1 (mixer)
    "torque_limit": 0.0,  # 1 = clamp torques to a conservative rotor headroom, 0 = mixer only
    "takeoff_height": 0.0,  # m: until the vehicle first climbs this far above its first sample,
    #                         the FTO is told the torques move nothing (the ground holds it);
    #                         0 = the FTO integrates them from t = 0 (docs/fcs4.md, "One
    #                         control period")
    "fto_disc": 1.0,  # FTO (22): 0 = explicit Euler, 1 = implicit Euler (set-valued sign)
    "td_disc": 1.0,  # REDBTD (19): 0 = explicit Euler, 1 = implicit Euler
    "smbf_disc": 1.0,  # SMBF (68): 0 = explicit Euler, 1 = implicit Euler
    "eso_disc": 2.0,  # FXESO (48): 0 = explicit Euler, 1 = predictor-corrector (current) form,
    #                   2 = linearly implicit Euler (corrections at t_k)
    "att_ref_source": 1.0,  # eta_d in e1 of (26): 0 = REDBTD z0, 1 = the (80) angle itself
    "fp_attitude": 0.0,  # angles in F_p (47): 0 = measured, 1 = desired (80) (ERRATA 7)
    # velocity in (61): 0 = the FXESO's Gamma_2 (48), the paper's velocity-free FCS4; 1 = the GPS
    # velocity FCS1-3 read (not the paper: measures what the observer's estimate costs)
    "velocity_source": 0.0,
    "s2dot_exact": 0.0,  # s2' in (77): 0 = (62) on the sliding motion (57) as printed,
    #                      1 = the exact derivative, [e]^alpha regularised by fal (docs/fcs4.md,
    #                      "BSITSMC")
    "tsm_fal_delta": 0.0,  # m: fal's linear zone for [e]^alpha in (54), (61) (0 = as printed)
    "eso_fal_delta": 0.0,  # m: FXESO powers a_i < 1 through Han's fal, linear within this
    #                        (0 = the printed [l]^a_i, infinite slope at 0; docs/fcs4.md, FXESO)
}

# §4.2's gains with three readings of the discrete-time law that differ from the paper set, each
# measured alone in docs/notebooks/2026-12-13-fcs4-measured.md (the default set of issue 4).
_READINGS: dict[str, float] = dict(_PAPER)
_READINGS.update({
    "dphi1_source": 1.0,  # (b): phi_1' = d/dt of (67) = -xi1 s2 - lam1 s1, exact; SMBF logged
    "s2dot_exact": 1.0,  # s2' of (62) exact, not its value on (57): no residual near e = 0
    "tsm_fal_delta": 0.02,  # m: fal zone of [e]^alpha, so that its derivative stays bounded
    "eso_fal_delta": 0.02,  # m: FXESO powers capped at the position noise's std (eq. 85)
})

# 25 Hz (docs/fcs4.md, "The four parameter sets"; docs/notebooks/2026-12-13-fcs4-issue5.md): the
# readings above, and the gains §4.2 leaves too slow on this bench, found by a random search at no
# more control activity (IADU, every input) than FCS2's first default (docs/fcs2_fcs3.md).
_25HZ: dict[str, float] = dict(_READINGS)
_25HZ.update({
    # (28): k1 on e sets the slow root of the sliding motion ~ s^2 + k2' s + k1' (primes: with
    # the fractional powers' slopes); §4.2's 10/10 leave it near -1.3 rad/s, inside the position
    # loop's band. Below ~45 the nominal flights limit-cycle at ~0.9 Hz (x).
    "k1_phi": 53.0, "k2_phi": 6.7, "k1_theta": 53.0, "k2_theta": 6.7,
    # (67), (72): xi_{i,1}, xi_{i,2} (common to x, y, z as in §4.2); (54), (61): k_{x,2}.
    "xi1": 1.1, "xi2": 3.1, "k2_x": 0.175,
    # (48): rho_1..3 that make the FXESO's error poles inside fal's 2 cm zone well damped:
    # -5.8 +- 1.5j, -4.2 (x) and -5.6 +- 1.0j, -8.7 rad/s (y); §4.2's equal rho_i leave a pair
    # with zeta 0.29 (x) and 0.41 (y) (fxeso_linear_poles; each axis's zeta is in run.json).
    "rho1_x": 5.7, "rho2_x": 11.0, "rho3_x": 4.7,
    "rho1_y": 7.2, "rho2_y": 17.0, "rho3_y": 11.0,
    "takeoff_height": 0.15,  # m: FTO blind to the torques until lift-off; 7 sigma of the altitude
    #                          error (2 cm on a sample and on the first one): no false lift-off
})

# At FCS2's control effort: the study's tune (python -m pil_bench.studies.tsmbaadc.tune) from 25hz
# over the gains it changed, with
# --match-iadu fcs2 --with-nominal --without uncertainty (IADU no higher than FCS2's default in the
# same flight, per input; seeds 21, 22; docs/notebooks/2026-12-13-fcs4-issue5.md). Roll and pitch
# come out apart.
_MATCHED: dict[str, float] = dict(_25HZ)
_MATCHED.update({
    "k1_phi": 33.4, "k2_phi": 4.56, "k1_theta": 45.6, "k2_theta": 5.49,
    "xi1": 0.745, "xi2": 2.17, "k2_x": 0.117,
    "rho1_x": 9.45, "rho2_x": 11.6, "rho3_x": 7.49,
    "rho1_y": 7.24, "rho2_y": 12.4, "rho3_y": 12.3,
})

ATT_NAMES = ("phi", "theta", "psi")
POS_NAMES = ("x", "y", "z")


def _rho(p: Mapping[str, float], axis: str) -> tuple[float, float, float]:
    """(48)'s rho_1..3 of one position axis."""
    return (p["rho1_" + axis], p["rho2_" + axis], p["rho3_" + axis])


def _flow_lam(a: float, lam: float, xi: float, h: float) -> float:
    """|s| after h along s' = -lam [s]^xi alone: |s|^(1-xi) grows by (xi-1) lam h."""
    if a == 0.0:
        return 0.0
    return math.pow(math.pow(a, 1.0 - xi) + (xi - 1.0) * lam * h, -1.0 / (xi - 1.0))


def _flow_mu(a: float, mu: float, eps: float, h: float) -> float:
    """|s| after h along s' = -mu [s]^eps alone: |s|^(1-eps) falls by (1-eps) mu h, floor 0."""
    r = math.pow(a, 1.0 - eps) - (1.0 - eps) * mu * h if a > 0.0 else 0.0
    if r <= 0.0:
        return 0.0
    return math.pow(r, 1.0 / (1.0 - eps))


def reaching_flow(s: float, lam: float, xi: float, mu: float, eps: float, dt: float) -> float:
    """s after dt along (37), s' = -lam [s]^xi - mu [s]^eps, by Strang splitting of the exact
    flows of its two terms (mu for dt/2, lam for dt, mu for dt/2): second-order accurate, and for
    any dt it never changes the sign of s nor grows |s| (each exact flow is such a contraction).
    """
    a = abs(s)
    a = _flow_mu(a, mu, eps, 0.5 * dt)
    a = _flow_lam(a, lam, xi, dt)
    a = _flow_mu(a, mu, eps, 0.5 * dt)
    return sign(s) * a


def _surface_exponents(ab: float) -> tuple[float, float, float, float]:
    """(a_11, a_21, a_12, a_22) of (28) from alpha_bar: Remark 13 with n = 2 (ERRATA 3), k = n - j,
    alpha_{1,n-k} = ab/(k(1-ab)+1), alpha_{2,n-k} = (2-ab)/(k(ab-1)+1). With ab = 0.85: on e
    (j = 1, k = 1) 0.739 and 1.353, on e' (j = 2, k = 0) 0.85 and 1.15."""
    if not (0.0 < ab < 1.0):
        raise ValueError("alpha_bar must lie in (0, 1)")
    return (ab / ((1.0 - ab) + 1.0), (2.0 - ab) / ((ab - 1.0) + 1.0), ab, 2.0 - ab)


class CNTSMCAttitude:
    """§3.1.2-3.1.3 for the three attitude axes: FTO (22), surface (28), law (33), reaching law
    (32). The caller fills ``ref`` = [eta_d(3), eta_d'(3), eta_d''(3)] (rad, rad/s, rad/s^2) and
    the torque limits ``tau_max``, then calls update(est); torques are in ``u``."""

    def __init__(self, airframe: Airframe, dt: float, p: Mapping[str, float]) -> None:
        self.dt = dt
        self.jxx = airframe.jxx
        self.jyy = airframe.jyy
        self.jzz = airframe.jzz
        self.inv_g = [airframe.jxx, airframe.jyy, airframe.jzz]  # g_eta^-1, (21)
        self.gain = [1.0 / airframe.jxx, 1.0 / airframe.jyy, 1.0 / airframe.jzz]  # g_eta, (21)
        self.k1 = [p["k1_phi"], p["k1_theta"], p["k1_psi"]]
        self.k2 = [p["k2_phi"], p["k2_theta"], p["k2_psi"]]
        self.a11, self.a21, self.a12, self.a22 = _surface_exponents(p["alpha_bar"])
        self.lam = p["lambda_eta"]
        self.mu = p["mu_eta"]
        self.xi = p["xi"]
        self.eps = p["eps"]
        if not (self.xi > 1.0 and 0.0 < self.eps < 1.0):
            raise ValueError("reaching law needs xi > 1 and 0 < eps < 1 (Lemma 4)")
        self.ddot_source = int(p["eta_ddot_source"])
        self.reach_disc = int(p["reach_disc"])
        self.ur_max = p["ur_max"]
        imp = p["fto_disc"] == 1.0
        self.fto = tuple(FTO(dt, p["rho1_eta"], p["rho2_eta"], p["rho3_eta"], p["l_eta"],
                             implicit=imp) for _ in range(3))
        self.ref = [0.0] * 9
        self.tau_max = [1.0e9, 1.0e9, 1.0e9]
        self.u = [0.0, 0.0, 0.0]
        self.ur = [0.0, 0.0, 0.0]
        self.s = [0.0, 0.0, 0.0]
        self.dhat = [0.0, 0.0, 0.0]
        self.rate_prev = [0.0, 0.0, 0.0]
        self.f = [0.0, 0.0, 0.0]  # f_eta (21) at t_k, for the model input f + g u
        self.started = False

    def reset(self) -> None:
        for f in self.fto:
            f.reset()
        for i in range(3):
            self.u[i] = 0.0
            self.ur[i] = 0.0
            self.s[i] = 0.0
            self.dhat[i] = 0.0
            self.rate_prev[i] = 0.0
            self.f[i] = 0.0
        self.started = False

    def update(self, est: StateEstimate, model_in: list[float]) -> None:
        """``model_in``: f_eta + g_eta u over the interval that ends now, one per axis (the input
        the FTO integrates, chosen by the caller)."""
        dt = self.dt
        pd = est.phi_dot
        td = est.theta_dot
        sd = est.psi_dot
        # (21): f_eta with the nominal inertia.
        f0 = (self.jyy - self.jzz) / self.jxx * td * sd
        f1 = (self.jzz - self.jxx) / self.jyy * pd * sd
        f2 = (self.jxx - self.jyy) / self.jzz * pd * td
        self.f[0] = f0
        self.f[1] = f1
        self.f[2] = f2
        ref = self.ref
        # the surface's exponents (28) and the reaching law's constants (32), as locals
        a11, a21, a12, a22 = self.a11, self.a21, self.a12, self.a22
        lam, xi, mu, eps = self.lam, self.xi, self.mu, self.eps
        ddot_source = self.ddot_source
        for i in range(3):
            if i == 0:
                ang, rate, f = est.phi, pd, f0
            elif i == 1:
                ang, rate, f = est.theta, td, f1
            else:
                ang, rate, f = est.psi, sd, f2
            # (22): the step to t_k with the input of the interval just ended, innovation with
            # the newest rate; d^ = Gamma_1(t_k) (ERRATA 4).
            fto = self.fto[i]
            dh = fto.step(rate, model_in[i])
            self.dhat[i] = dh
            # (26): errors (yaw wrapped).
            e1 = ang - ref[i]
            if i == 2:
                e1 = wrap_pi(e1)
            e2 = rate - ref[3 + i]
            # (28) sum term: k1([e1]^a11 + e1 + [e1]^a21) + k2([e2]^a12 + e2 + [e2]^a22).
            sig = (self.k1[i] * (spow(e1, a11) + e1 + spow(e1, a21))
                   + self.k2[i] * (spow(e2, a12) + e2 + spow(e2, a22)))
            ur = self.ur[i]
            # (28) with ERRATA 1: s = e'' + sum = eta'' - eta_d'' + sum. eta'' is not measured
            # (ERRATA 13):
            if ddot_source == 1:
                # backward difference of the rate: the mean eta'' over the last interval.
                eta_dd = (rate - self.rate_prev[i]) / dt if self.started else ref[6 + i] - sig
                s = eta_dd - ref[6 + i] + sig
            else:
                # the FTO's model, eta'' = Gamma_0' = Lambda_0 + f + g u_k (22), with u_k of (33)
                # substituted: s = u_r + (Lambda_0 - Gamma_1), i.e. (35) with the FTO's own
                # estimate -rho1 l^(1/3) [Gamma_0 - eta']^(2/3) of g d - d^. (Formed with the
                # unclamped u_k: a torque limit then does not wind u_r up.)
                s = ur + (fto.lam0 - dh)
            self.rate_prev[i] = rate
            self.s[i] = s
            # (32): u_r' = -lambda [s]^xi - mu [s]^eps.
            if self.reach_disc == 1:
                # Sampled flow of (37) (Strang splitting of its two exact flows): the increment
                # that takes s where (37) takes it in dt, never through zero, whatever |s| and dt
                # (docs/fcs4.md, "The 25hz set").
                ur_next = ur + reaching_flow(s, lam, xi, mu, eps, dt) - s
            else:
                # Forward Euler of (32): u_r,k+1 = u_r,k + dt (-lambda [s_k]^xi - mu [s_k]^eps).
                ur_next = ur + dt * (-lam * spow(s, xi) - mu * spow(s, eps))
            # The u_r in u_k is the one s_k was formed with (u_r,k for the FTO reading); the
            # backward difference sees u_k only at k+1, so it gets u_r,k+1 (no extra sample of lag).
            ur_used = ur if ddot_source != 1 else ur_next
            self.ur[i] = clamp(ur_next, -self.ur_max, self.ur_max)
            # (33) with ERRATA 2: u = g^-1 [-f - sum - d^ + eta_d'' + u_r].
            u = self.inv_g[i] * (-f - sig - dh + ref[6 + i] + ur_used)
            lim = self.tau_max[i]
            u = clamp(u, -lim, lim)
            self.u[i] = u
        self.started = True


class BSITSMCAxis:
    """§3.2.2 for one position axis: (54), (61), (64), (67)-(69), (72), (77) with ERRATA 8-9."""

    def __init__(self, dt: float, k1: float, k2: float, p: Mapping[str, float]) -> None:
        if not (k1 > 0.0 and k2 > 0.0 and p["alpha"] > 0.5):
            raise ValueError("BSITSMC needs k1, k2 > 0 and alpha > 1/2 (Remark 17)")
        self.dt = dt
        self.k1 = k1
        self.k2 = k2
        self.alpha = p["alpha"]
        self.xi1 = p["xi1"]
        self.xi2 = p["xi2"]
        self.lam1 = p["lam1"]
        self.lam2 = p["lam2"]
        self.int_max = p["int_max"]
        self.dphi1_source = int(p["dphi1_source"])
        self.s2dot_exact = p["s2dot_exact"] == 1.0
        self.tsm_delta = p["tsm_fal_delta"]
        if self.s2dot_exact and not self.tsm_delta > 0.0:
            raise ValueError("s2dot_exact = 1 needs tsm_fal_delta > 0 (fal' is unbounded at 0)")
        self.smbf = SMBF(dt, p["smbf_L"], p["smbf_theta0"], p["smbf_theta1"], p["smbf_theta2"],
                         implicit=p["smbf_disc"] == 1.0)
        self.ie = 0.0  # integral of [e]^alpha, (54)
        self.w1 = 0.0  # (64)
        self.w2 = 0.0  # (72)
        self.s1 = 0.0
        self.s2 = 0.0
        self.phi1 = 0.0
        self.e1 = 0.0

    def reset(self) -> None:
        self.smbf.reset()
        self.ie = self.w1 = self.w2 = 0.0
        self.s1 = self.s2 = self.phi1 = self.e1 = 0.0

    def update(self, e: float, ev: float, acc_d: float, dhat: float) -> float:
        """e = P - P_d (53), ev = v^ - v_d (FXESO velocity), acc_d = P_d'', dhat = FXESO Gamma_3.
        Returns F^d (m/s^2, NED, including g on z), eq. (77)."""
        k1 = self.k1
        k2 = self.k2
        al = self.alpha
        dz = self.tsm_delta
        ea = fal(e, al, dz)  # [e]^alpha of (54), (61); fal's linear zone only if tsm_delta > 0
        s1 = k1 * e + k2 * self.ie  # (54)
        s2 = k1 * ev + k2 * ea  # (61): s2 = s1' with the FXESO's velocity
        phi1 = -self.xi1 * s1 - self.lam1 * self.w1  # (67): virtual control phi_1 = s2^d
        dphi1 = self.smbf.update(phi1)  # (68): z1 -> phi_1'
        if self.dphi1_source == 1:
            # d/dt of (67) with (64) and (61): phi_1' = -xi1 s1' - lam1 w1' = -xi1 s2 - lam1 s1.
            dphi1 = -self.xi1 * s2 - self.lam1 * s1
        e1 = s2 - phi1  # (69)
        if self.s2dot_exact:
            # s2' = k1 e'' + k2 (d/de fal) e' exactly (docs/fcs4.md, "The printed s2' and its
            # residual"): the (62) term is -k2 fal'(e) v~ instead of its value on (57).
            tsm = -k2 * fal_slope(e, al, dz) * ev
        else:
            tsm = (al * k2 * k2 / k1) * spow(e, 2.0 * al - 1.0)  # (62)-(63) as printed, ERRATA 8
        # (77) with ERRATA 8-9: F^d = -(d^ - P_d'') + (1/k1)(tsm + phi1' - xi2 e1 - s1 - lam2 w2),
        # tsm the (62) term above (printed: (al k2^2/k1)[e]^(2al-1)).
        fd = -(dhat - acc_d) + (1.0 / k1) * (tsm + dphi1 - self.xi2 * e1 - s1
                                               - self.lam2 * self.w2)
        self.s1 = s1
        self.s2 = s2
        self.phi1 = phi1
        self.e1 = e1
        m = self.int_max
        dt = self.dt
        self.ie = clamp(self.ie + dt * ea, -m, m)  # (54) integral, Euler
        self.w1 = clamp(self.w1 + dt * s1, -m, m)  # (64)
        self.w2 = clamp(self.w2 + dt * e1, -m, m)  # (72)
        return fd


# The range of each parameter: the paper's conditions where it states them (Remark 13's
# 0 < alpha_bar < 1, Lemma 4's xi > 1 and 0 < eps < 1, Remark 17's alpha > 1/2, (48)'s
# 0 < a_bar < 1 < b_bar < 2; strict ends checked where the blocks are built), gains and
# observer constants non-negative and far above any set, the discretisation and source choices
# as whole numbers.
_RANGES: dict[str, Range] = {
    **{f"k{i}_{a}": span(0.0, 1e3) for i in (1, 2) for a in ("phi", "theta", "psi")},
    "lambda_eta": span(0.0, 1e3), "mu_eta": span(0.0, 1e3), "alpha_bar": span(0.0, 1.0),
    "xi": span(1.0, 10.0), "eps": span(0.0, 1.0),
    "rho1_eta": span(0.0, 1e4), "rho2_eta": span(0.0, 1e4), "rho3_eta": span(0.0, 1e4),
    "l_eta": span(0.0, 1e3),
    "xi1": span(0.0, 1e2), "xi2": span(0.0, 1e2), "lam1": span(0.0, 1e2), "lam2": span(0.0, 1e2),
    "alpha": span(0.5, 2.0),
    **{f"k{i}_{a}": span(0.0, 1e2) for i in (1, 2) for a in "xyz"},
    "smbf_theta0": span(0.0, 1e2), "smbf_theta1": span(0.0, 1e2), "smbf_theta2": span(0.0, 1e2),
    "smbf_L": span(0.0, 1e3), "a_bar": span(0.0, 1.0), "b_bar": span(1.0, 2.0),
    **{f"{r}_{a}": span(0.0, 1e4) for r in ("rho1", "rho2", "rho3", "rhobar") for a in "xyz"},
    "l_p": span(0.0, 1e3), "td_L": span(0.0, 1e4), "sigmoid_h": span(0.0, 1e4),
    "sigmoid_delta_h": span(0.0, 1e2),
    "tilt_max_deg": span(0.0, 89.0), "thrust_min_g": span(0.0, 1.0),
    "thrust_max_g": span(1.0, 10.0), "ur_max": span(0.0, 1e4), "int_max": span(0.0, 1e6),
    "takeoff_height": span(0.0, 100.0), "tsm_fal_delta": span(0.0, 10.0),
    "eso_fal_delta": span(0.0, 10.0),
    **{name: switch(1) for name in ("eta_ddot_source", "reach_disc", "dphi1_source",
                                    "torque_limit", "fto_disc", "td_disc", "smbf_disc",
                                    "att_ref_source", "fp_attitude", "velocity_source",
                                    "s2dot_exact")},
    "observer_input": switch(2), "eso_disc": switch(2),
}


class TSMBAADC(FlightControlSystem):
    name: ClassVar[str] = "fcs4"
    parameter_sets: ClassVar[dict[str, dict[str, float]]] = {"paper": _PAPER,
                                                             "readings": _READINGS,
                                                             "25hz": _25HZ,
                                                             "matched": _MATCHED}
    default_set: ClassVar[str] = "25hz"
    ranges: ClassVar[dict[str, Range]] = _RANGES
    internals: ClassVar[tuple[str, ...]] = (
        "dhat_phi", "dhat_theta", "dhat_psi",  # FTO Gamma_1 = g_eta d_eta, rad/s^2 (Fig. 16)
        "dhat_x", "dhat_y", "dhat_z",  # FXESO Gamma_3, m/s^2 NED (Fig. 13)
        "vhat_x", "vhat_y", "vhat_z",  # FXESO Gamma_2, m/s NED (Fig. 14)
        "td_phi_d0", "td_phi_d1", "td_phi_d2",  # REDBTD (Fig. 9)
        "td_theta_d0", "td_theta_d1", "td_theta_d2",
        "smbf_x_z0", "smbf_x_z1", "smbf_y_z0", "smbf_y_z1",  # SMBF (Fig. 12)
        "smbf_z_z0", "smbf_z_z1",
        "s_phi", "s_theta", "s_psi",  # CNTSMC surface (28)
        "s1_x", "s1_y", "s1_z",  # ITSM surface (54)
        "td_phi_in", "td_theta_in",  # the REDBTD's input kappa_d: phi_d, theta_d of (80), rad
        "smbf_x_in", "smbf_y_in", "smbf_z_in",  # the SMBF's input phi_1 = s2^d of (67), m/s
    )

    def __init__(self, airframe: Airframe, dt: float, param_set: str | None = None,
                 overrides: Mapping[str, float] | None = None) -> None:
        super().__init__(airframe, dt, param_set, overrides)
        p = self.params
        self.mass = airframe.mass
        self.g = airframe.g
        self.ct = airframe.ct
        self.l_ct = airframe.arm * airframe.ct
        self.cd = airframe.cd
        self.w2_max = airframe.omega_max * airframe.omega_max
        self.tan_tilt = math.tan(math.radians(p["tilt_max_deg"]))
        self.az_min = p["thrust_min_g"] * airframe.g
        self.az_max = p["thrust_max_g"] * airframe.g
        self.att = CNTSMCAttitude(airframe, dt, p)
        self.td_phi = REDBTD(dt, p["td_L"], implicit=p["td_disc"] == 1.0)
        self.td_theta = REDBTD(dt, p["td_L"], implicit=p["td_disc"] == 1.0)
        self.observer_input = int(p["observer_input"])
        if self.observer_input not in (0, 1, 2):
            raise ValueError("observer_input must be 0 (previous), 1 (commanded), 2 (achieved)")
        self.torque_limit = p["torque_limit"] == 1.0
        self.att_ref_source = int(p["att_ref_source"])
        self.fp_attitude = int(p["fp_attitude"])
        self.velocity_source = int(p["velocity_source"])
        if self.velocity_source not in (0, 1):
            raise ValueError("velocity_source must be 0 (FXESO Gamma_2) or 1 (GPS velocity)")
        # Model inputs of the observers over the interval now running ([t_k, t_k+1]) and the one
        # before: f_eta + g_eta u (FTO, rad/s^2) and F_p (47) (FXESO, m/s^2).
        self.m_att = [0.0, 0.0, 0.0]
        self.m_att_prev = [0.0, 0.0, 0.0]
        self.f_prev = [0.0, 0.0, 0.0]
        self.cmd = [0.0, 0.0, 0.0, 0.0]  # the wrench commanded at t_k
        self.trig = [1.0, 0.0, 1.0, 0.0, 1.0, 0.0]  # cos/sin of the measured phi, theta, psi
        self.pending = False  # update() ran, allocated() not yet
        self.takeoff_height = p["takeoff_height"]
        self.landed = self.takeoff_height > 0.0
        self.z_ground = math.nan  # NED z of the first sample (set by the first update)
        self.no_torque = [0.0, 0.0, 0.0]  # the FTO's model input on the ground: eta'' = 0
        self.eso = tuple(FXESO(dt, _rho(p, a), p["rhobar_" + a], p["a_bar"], p["b_bar"],
                               p["l_p"], p["sigmoid_h"],
                               delta=p["sigmoid_delta_h"] / p["sigmoid_h"],
                               current=int(p["eso_disc"]), fal_delta=p["eso_fal_delta"])
                         for a in POS_NAMES)
        self.pos = tuple(BSITSMCAxis(dt, p["k1_" + a], p["k2_" + a], p) for a in POS_NAMES)
        self.fd = [0.0, 0.0, 0.0]
        self.f_model = [0.0, 0.0, 0.0]  # F_p (47) over the interval now starting, for (48)
        self.u_z = 0.0
        self.phi_d_raw = 0.0
        self.theta_d_raw = 0.0

    # ------------------------------------------------------------------ firmware path
    def reset(self) -> None:
        self.att.reset()
        self.td_phi.reset()
        self.td_theta.reset()
        for o in self.eso:
            o.reset()
        for c in self.pos:
            c.reset()
        for i in range(3):
            self.fd[i] = 0.0
            self.f_model[i] = 0.0
            self.f_prev[i] = 0.0
            self.m_att[i] = 0.0
            self.m_att_prev[i] = 0.0
        self.pending = False
        self.landed = self.takeoff_height > 0.0
        self.z_ground = math.nan
        self.u_z = 0.0
        self.phi_d_raw = 0.0
        self.theta_d_raw = 0.0

    def _set_inputs(self, u_z: float, u_phi: float, u_theta: float, u_psi: float) -> None:
        """The wrench held over [t_k, t_k+1] -> the observers' model inputs for that interval:
        f_eta + g_eta u (22) and F_p (47) with the attitude measured at t_k (ERRATA 7)."""
        att = self.att
        for i in range(3):
            self.m_att_prev[i] = self.m_att[i]
            self.f_prev[i] = self.f_model[i]
        self.m_att[0] = att.f[0] + att.gain[0] * u_phi
        self.m_att[1] = att.f[1] + att.gain[1] * u_theta
        self.m_att[2] = att.f[2] + att.gain[2] * u_psi
        cph, sph, cth, sth, cps, sps = self.trig
        um = u_z / self.mass
        self.f_model[0] = -um * (cph * sth * cps + sph * sps)
        self.f_model[1] = -um * (cph * sth * sps - sph * cps)
        self.f_model[2] = -um * cph * cth + self.g
        self.pending = False

    def allocated(self, achieved: list[float]) -> None:
        """After the mixer: the wrench the rotors produce over [t_k, t_k+1] (saturation
        included). With observer_input = 2 the observers integrate their models with it."""
        if self.observer_input == 2:
            self._set_inputs(achieved[0], achieved[1], achieved[2], achieved[3])
        else:
            c = self.cmd
            self._set_inputs(c[0], c[1], c[2], c[3])

    def update(self, est: StateEstimate, sp: Setpoint, out: Wrench) -> Wrench:
        g = self.g
        m = self.mass
        if self.pending:  # no allocated() since the last update: the commanded wrench was held
            c = self.cmd
            self._set_inputs(c[0], c[1], c[2], c[3])
        if self.observer_input == 0:  # one sample late: u_k-2 over [t_k-1, t_k]
            m_att = self.m_att_prev
            f_in = self.f_prev
        else:
            m_att = self.m_att
            f_in = self.f_model
        # ---- position loop, §3.2: FXESO (48) per axis on position only, then (77).
        for i in range(3):
            if i == 0:
                pos, vel, ref, vref, aref = est.x, est.vx, sp.x, sp.vx, sp.ax
            elif i == 1:
                pos, vel, ref, vref, aref = est.y, est.vy, sp.y, sp.vy, sp.ay
            else:
                pos, vel, ref, vref, aref = est.z, est.vz, sp.z, sp.vz, sp.az
            eso = self.eso[i]
            eso.step(pos, f_in[i])  # (48): step to t_k with F_p of the interval, innovation at t_k
            if self.velocity_source == 0:
                vel = eso.g2  # the paper's velocity-free law: Gamma_2 of (48)
            self.fd[i] = self.pos[i].update(pos - ref, vel - vref, aref, eso.g3)  # (53)-(77)
        fx = self.fd[0]
        fy = self.fd[1]
        # ---- (80) with guards: vertical specific force g - F_z^d kept in [az_min, az_max]
        # (u_z > 0, the arcsin argument in [-1, 1]); horizontal part limited to the tilt limit.
        az = clamp(g - self.fd[2], self.az_min, self.az_max)
        ah = math.sqrt(fx * fx + fy * fy)
        ah_max = az * self.tan_tilt
        if ah > ah_max:
            k = ah_max / ah
            fx *= k
            fy *= k
        u_z = m * math.sqrt(fx * fx + fy * fy + az * az)  # (80), F_z^d - g = -az
        psi_d = sp.yaw
        cps = math.cos(psi_d)
        sps = math.sin(psi_d)
        phi_d = math.asin(clamp(-(m / u_z) * (fx * sps - fy * cps), -1.0, 1.0))  # (80)
        theta_d = math.atan2(-(fx * cps + fy * sps), az)  # (80): arctan(./(F_z^d - g))
        self.u_z = u_z
        self.phi_d_raw = phi_d
        self.theta_d_raw = theta_d
        # ---- attitude references, §3.1.1: REDBTD (19) on phi_d, theta_d; yaw from the setpoint.
        td_p = self.td_phi
        td_t = self.td_theta
        td_p.update(phi_d)
        td_t.update(theta_d)
        att = self.att
        ref = att.ref
        if self.att_ref_source == 1:
            ref[0] = phi_d
            ref[1] = theta_d
        else:
            ref[0] = td_p.z0
            ref[1] = td_t.z0
        ref[2] = psi_d
        ref[3] = td_p.z1
        ref[4] = td_t.z1
        ref[5] = sp.yaw_rate
        ref[6] = td_p.z2
        ref[7] = td_t.z2
        ref[8] = 0.0
        # ---- torque limits the mixer can honour at this thrust (quad-X, PX4 priorities):
        # per-rotor Omega^2 headroom h = min(a, Omega_max^2 - a), a = u_z/(4 c_t); roll and pitch
        # share h, yaw gets what is left. The FTO is then fed torques the rotors really make.
        a = u_z / (4.0 * self.ct)
        head = a
        if self.w2_max - a < head:
            head = self.w2_max - a
        if head < 0.0:
            head = 0.0
        if self.torque_limit:
            rp = 4.0 * self.l_ct * head * 0.5
            att.tau_max[0] = rp
            att.tau_max[1] = rp
            att.tau_max[2] = 4.0 * self.cd * head * 0.5
        # ---- attitude loop, §3.1.2-3.1.3 (FTO stepped with the attitude input of the interval).
        # Resting on the ground the torques turn nothing; an FTO fed g u there reads the ground's
        # reaction as a disturbance and winds d^ up until lift-off tips the vehicle over.
        if self.landed:
            if math.isnan(self.z_ground):  # the first sample: where the vehicle stands
                self.z_ground = est.z
            if self.z_ground - est.z > self.takeoff_height:
                self.landed = False
            else:
                m_att = self.no_torque
        att.update(est, m_att)
        # ---- for (47) over [t_k, t_k+1]: the measured attitude at t_k (ERRATA 7).
        tr = self.trig
        if self.fp_attitude == 1:  # (47) as printed: the desired angles of (80) (ERRATA 7)
            tr[0] = math.cos(phi_d)
            tr[1] = math.sin(phi_d)
            tr[2] = math.cos(theta_d)
            tr[3] = math.sin(theta_d)
            tr[4] = cps
            tr[5] = sps
        else:
            tr[0] = math.cos(est.phi)
            tr[1] = math.sin(est.phi)
            tr[2] = math.cos(est.theta)
            tr[3] = math.sin(est.theta)
            tr[4] = math.cos(est.psi)
            tr[5] = math.sin(est.psi)
        c = self.cmd
        c[0] = u_z
        c[1] = att.u[0]
        c[2] = att.u[1]
        c[3] = att.u[2]
        self.pending = True
        out.u_z = u_z
        out.u_phi = att.u[0]
        out.u_theta = att.u[1]
        out.u_psi = att.u[2]
        return out

    def internal_values(self, out: list[float]) -> None:
        att = self.att
        out[0] = att.dhat[0]
        out[1] = att.dhat[1]
        out[2] = att.dhat[2]
        for i in range(3):
            out[3 + i] = self.eso[i].g3
            out[6 + i] = self.eso[i].g2
        out[9] = self.td_phi.z0
        out[10] = self.td_phi.z1
        out[11] = self.td_phi.z2
        out[12] = self.td_theta.z0
        out[13] = self.td_theta.z1
        out[14] = self.td_theta.z2
        for i in range(3):
            out[15 + 2 * i] = self.pos[i].smbf.z0
            out[16 + 2 * i] = self.pos[i].smbf.z1
        out[21] = att.s[0]
        out[22] = att.s[1]
        out[23] = att.s[2]
        for i in range(3):
            out[24 + i] = self.pos[i].s1
        out[27] = self.phi_d_raw
        out[28] = self.theta_d_raw
        for i in range(3):
            out[29 + i] = self.pos[i].phi1
