"""What the paper's theory gives for the gains a run's autopilot reports it flies (run.json's
``controller.reported.params``): the settling bounds of its proofs and the figures of their
linearisations, computed here on the host, never by the autopilot. Each function takes FCS4's
parameters by the names of its parameter sets (firmware_stub/fcs/fcs4.py)."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from scipy.linalg import solve_continuous_lyapunov

ATT_NAMES = ("phi", "theta", "psi")
POS_NAMES = ("x", "y", "z")
DECAY_FROM, DECAY_TO = 0.02, 0.005  # rad: the attitude error the decay bound starts and ends at
# What settling_bounds reads: every gain of (22), (28), (32), (48), (54)-(60).
NEEDS = (("lambda_eta", "mu_eta", "xi", "eps", "alpha_bar", "a_bar", "b_bar", "eso_fal_delta",
          "l_p", "sigmoid_h", "alpha")
         + tuple(f"{k}_{a}" for a in ATT_NAMES for k in ("k1", "k2"))
         + tuple(f"{k}_{a}" for a in POS_NAMES
                 for k in ("rho1", "rho2", "rho3", "rhobar", "k1", "k2")))


def _spow(x: float, a: float) -> float:
    return math.copysign(math.pow(abs(x), a), x) if x else 0.0


def remark13_exponents(alpha_bar: float) -> tuple[float, float, float, float]:
    """(a_11, a_21, a_12, a_22) of (28): Remark 13 with n = 2 (ERRATA 3), k = n - j,
    alpha_{1,n-k} = ab/(k(1-ab)+1), alpha_{2,n-k} = (2-ab)/(k(ab-1)+1)."""
    if not (0.0 < alpha_bar < 1.0):
        raise ValueError("alpha_bar must lie in (0, 1)")
    ab = alpha_bar
    return (ab / ((1.0 - ab) + 1.0), (2.0 - ab) / ((ab - 1.0) + 1.0), ab, 2.0 - ab)


def sliding_decay_time(k1: float, k2: float, alphas: tuple[float, float, float, float],
                       e0: float = DECAY_FROM, e_end: float = DECAY_TO, h: float = 1e-3,
                       t_max: float = 20.0) -> float:
    """Seconds the sliding motion of (28) (s_eta = 0: e'' = -k2 g2(e') - k1 g1(e), g_j(x) =
    [x]^a_1j + x + [x]^a_2j, ``alphas`` = (a_11, a_21, a_12, a_22)) takes from e = ``e0`` at
    rest to |e| <= ``e_end``: how fast an attitude error left by the reference's lag or the
    observer decays once the loop is on its surface. RK4 at step ``h``; ``t_max`` if it never
    gets there."""
    a11, a21, a12, a22 = alphas

    def acc(e: float, v: float) -> float:
        return (-k2 * (_spow(v, a12) + v + _spow(v, a22))
                - k1 * (_spow(e, a11) + e + _spow(e, a21)))

    e, v, t = e0, 0.0, 0.0
    while abs(e) > e_end and t < t_max:
        k1e, k1v = v, acc(e, v)
        k2e, k2v = v + 0.5 * h * k1v, acc(e + 0.5 * h * k1e, v + 0.5 * h * k1v)
        k3e, k3v = v + 0.5 * h * k2v, acc(e + 0.5 * h * k2e, v + 0.5 * h * k2v)
        k4e, k4v = v + h * k3v, acc(e + h * k3e, v + h * k3v)
        e += h * (k1e + 2.0 * k2e + 2.0 * k3e + k4e) / 6.0
        v += h * (k1v + 2.0 * k2v + 2.0 * k3v + k4v) / 6.0
        t += h
    return min(t, t_max)


def fxeso_settling_bound(rho: tuple[float, float, float], rhobar: float, a_bar: float,
                         b_bar: float) -> float:
    """Eq. (52): T2 <= lmax(P1)^Lambda / (Xi1 Lambda) + 1 / (Xi2 sigma wbar^sigma), with
    Xi_i = lmin(Q_i)/lmax(P_i), Lambda = 1 - a_bar, sigma = b_bar - 1, wbar = lmin(P2), and
    P_i A_i + A_i^T P_i = -Q_i (the print's "P1 A1 + A1^T = Q1" lost a P and a sign), Q_i = I."""

    def pq(r: tuple[float, float, float]) -> tuple[float, float, float]:
        a = np.array([[-r[0], 1.0, 0.0], [-r[1], 0.0, 1.0], [-r[2], 0.0, 0.0]])  # (7)
        q = np.eye(3)
        p = solve_continuous_lyapunov(a.T, -q)  # A^T P + P A = -Q
        ev = np.linalg.eigvalsh(0.5 * (p + p.T))
        return float(ev.min()), float(ev.max()), float(np.linalg.eigvalsh(q).min())

    p1min, p1max, q1min = pq(rho)
    p2min, p2max, q2min = pq((rhobar, rhobar, rhobar))
    lam = 1.0 - a_bar
    sig = b_bar - 1.0
    xi1 = q1min / p1max
    xi2 = q2min / p2max
    wbar = p2min
    return math.pow(p1max, lam) / (xi1 * lam) + 1.0 / (xi2 * sig * math.pow(wbar, sig))


def fxeso_linear_poles(rho: tuple[float, float, float], a_bar: float, fal_delta: float,
                       l_p: float, h: float) -> list[complex]:
    """Poles of the FXESO's estimation error inside fal's linear zone (|l1| <= fal_delta and
    h |l1| small): there (48) is a linear ESO with gains L_i = rho_i fal_delta^(a_i - 1), fal's
    slope, plus l_p h / 2 on the third, the sigmoid's slope at 0; the b_i > 1 terms have zero
    slope at 0. The error e = P - Gamma_1 then obeys e^(3) + L1 e^(2) + L2 e' + L3 e = d', d the
    lumped disturbance.
    The printed powers (fal_delta = 0) have infinite slope at 0, hence no linear zone."""
    if not fal_delta > 0.0:
        raise ValueError("the printed powers have infinite slope at 0: give fal_delta > 0")
    a = (a_bar, 2.0 * a_bar - 1.0, 3.0 * a_bar - 2.0)
    gains = [r * math.pow(fal_delta, ai - 1.0) for r, ai in zip(rho, a)]
    gains[2] += 0.5 * l_p * h
    return [complex(z) for z in np.roots([1.0, *gains])]


def _rho(p: Mapping[str, float], axis: str) -> tuple[float, float, float]:
    """(48)'s rho_1..3 of one position axis."""
    return (p["rho1_" + axis], p["rho2_" + axis], p["rho3_" + axis])


def settling_bounds(p: Mapping[str, float]) -> dict[str, float]:
    """The bounds of the paper's proofs for FCS4's gains ``p``, and the linearised FXESO's
    least damped pole where fal gives it a linear zone; {} if ``p`` lacks a gain they need (a
    run of another controller, or an autopilot that reported none)."""
    if any(k not in p for k in NEEDS):
        return {}
    lam, mu, xi, eps = p["lambda_eta"], p["mu_eta"], p["xi"], p["eps"]
    out: dict[str, float] = {}
    # (40) + Lemma 4 (5) as the paper applies it: alpha = (xi+1)/2, gamma = (eps+1)/2.
    out["attitude_reaching_T_star"] = (1.0 / (lam * ((xi + 1.0) / 2.0 - 1.0))
                                       + 1.0 / (mu * (1.0 - (eps + 1.0) / 2.0)))
    # Integrating (37) directly (from |s| <= 1 by mu, above 1 by lambda), a tighter bound.
    out["attitude_reaching_T_direct"] = 1.0 / (lam * (xi - 1.0)) + 1.0 / (mu * (1.0 - eps))
    for a in POS_NAMES:
        out["fxeso_T2_" + a] = fxeso_settling_bound(_rho(p, a), p["rhobar_" + a], p["a_bar"],
                                                    p["b_bar"])
        if p["eso_fal_delta"] > 0.0:  # the least damped pole of the linear zone
            z = min(fxeso_linear_poles(_rho(p, a), p["a_bar"], p["eso_fal_delta"], p["l_p"],
                                       p["sigmoid_h"]), key=lambda z: -z.real / abs(z))
            out["fxeso_linear_zeta_" + a] = -z.real / abs(z)
            out["fxeso_linear_wn_" + a] = abs(z)
    alphas = remark13_exponents(p["alpha_bar"])
    for a in ATT_NAMES:
        out["attitude_sliding_decay_" + a] = sliding_decay_time(p["k1_" + a], p["k2_" + a],
                                                                alphas)
    # (60) with the exponent of (58) corrected to theta = (alpha+1)/2 (docs/fcs4.md), for an
    # initial error of 1 m on the sliding motion (57): T3 = |e0|^(1-alpha)/((k2/k1)(1-alpha)).
    al = p["alpha"]
    for a in POS_NAMES:
        k1, k2 = p["k1_" + a], p["k2_" + a]
        th = (al + 1.0) / 2.0
        vs = 2.0 ** th * k2 / k1
        v0 = 0.5
        out["position_T3_" + a + "_e0_1m"] = v0 ** (1.0 - th) / (vs * (1.0 - th))
    return out


def attitude_decay(bounds: Mapping[str, float]) -> float | None:
    """The slower of roll's and pitch's sliding-motion decay of (28) among ``bounds``
    (settling_bounds), s; None if they are not there."""
    got = [bounds[k] for k in ("attitude_sliding_decay_phi", "attitude_sliding_decay_theta")
           if k in bounds]
    return max(got) if got else None
