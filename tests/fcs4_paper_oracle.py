"""A second implementation of FCS4 (the paper's TSMBAADC) and of its plant, written from the paper
(tsmbaadc-quadrotor-pil.txt §3, §4.2, eqs. 10-14, 19-80, with ERRATA 1-11), not from
firmware_stub/fcs/fcs4.py: the expected value of the tests of docs/notebooks/2026-12-17-fcs4-
paper-gains.md. Plain code, no firmware constraints.

It implements one reading only, the plainest: every block by explicit Euler with its state at t_k
computed from the samples up to t_k-1 (REDBTD, SMBF, FTO, FXESO, reaching law, integrals), the
observers fed the commanded input of the interval that ends at t_k, eta'' by the backward
difference of the measured Euler rates, eta_d in (26) the REDBTD's z0, F_p (47) with the measured
attitude (ERRATA 7), (80) with the bench's guards optional (tilt 35 deg, g - F_z^d in [0.2, 2.5] g).

``fly`` closes the loop on the nominal model (10)-(11) (no drag, friction, gyroscopic term;
wrench applied as commanded, or through a clipped quad-X allocation), explicit Euler, optionally
with a ground at z = 0 and with the positions rounded as HIL_GPS's 1e-7 deg lat/lon and mm
altitude round them (``quantise``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

# §4.2 as printed (ERRATA 3's exponents from alpha_bar; the constants the paper leaves open are
# arguments of PaperFCS4).
K1_ETA = (10.0, 10.0, 15.0)
K2_ETA = (10.0, 10.0, 15.0)
LAMBDA_ETA, MU_ETA, ALPHA_BAR, XI, EPS = 3.5, 12.0, 0.85, 1.5, 0.001
RHO_ETA, L_ETA = (20.0, 15.0, 2.0), 3.0
XI1, XI2, LAM1, LAM2, ALPHA = 0.5, 1.2, 0.012, 0.01, 0.8
K1_P = (0.25, 0.6, 0.71)
K2_P = (0.15, 0.12, 0.2)
THETA0, THETA1, THETA2, L_SMBF = 1.2, 1.6, 2.5, 1.5
A_BAR, B_BAR = 0.74, 1.2
RHO_P = (5.0, 10.0, 10.0)
RHOBAR_P = (5.0, 10.0, 12.0)
L_P = 5.0

# Table 1
MASS, JXX, JYY, JZZ, G = 1.72, 0.0232, 0.0249, 0.0342, 9.81


def sp(x: float, a: float) -> float:
    """[x]^a = |x|^a sign(x) (the paper's nomenclature)."""
    return math.copysign(abs(x) ** a, x) if x != 0.0 else 0.0


def sgn(x: float) -> float:
    return (x > 0.0) - (x < 0.0)


def remark13(ab: float) -> tuple[float, float, float, float]:
    """Remark 13, n = 2 (ERRATA 3): (alpha_1 on e, alpha_2 on e, alpha_1 on e', alpha_2 on e')."""
    # j = n - k: on e (j = 1) k = 1, on e' (j = 2) k = 0
    return ab / (1.0 * (1.0 - ab) + 1.0), (2.0 - ab) / (1.0 * (ab - 1.0) + 1.0), ab, 2.0 - ab


@dataclass
class Levant2:
    """(19): z0' = k0 [u - z0]^(2/3) + z1, z1' = k1 [u - z0]^(1/3) + z2, z2' = k2 sign(u - z0)."""
    L: float
    z: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    started: bool = False

    def step(self, u_prev: float, dt: float) -> None:
        """Explicit Euler t_k-1 -> t_k with the sample u_k-1."""
        k0, k1, k2 = 2.0 * self.L ** (1 / 3), 2.12 * self.L ** (2 / 3), 1.1 * self.L
        z0, z1, z2 = self.z
        err = u_prev - z0
        self.z = [z0 + dt * (k0 * sp(err, 2 / 3) + z1), z1 + dt * (k1 * sp(err, 1 / 3) + z2),
                  z2 + dt * k2 * sgn(err)]


@dataclass
class Smbf:
    """(68): z-1' = -T2 L^(1/3) [z-1]^(2/3) + z0 - phi, z0' = -T1 L^(2/3) [z-1]^(1/3) + z1,
    z1' = -T0 L sign(z-1) (ERRATA 10)."""
    z: list = field(default_factory=lambda: [0.0, 0.0, 0.0])  # z-1, z0, z1

    def step(self, phi_prev: float, dt: float) -> None:
        zm, z0, z1 = self.z
        self.z = [zm + dt * (-THETA2 * L_SMBF ** (1 / 3) * sp(zm, 2 / 3) + z0 - phi_prev),
                  z0 + dt * (-THETA1 * L_SMBF ** (2 / 3) * sp(zm, 1 / 3) + z1),
                  z1 + dt * (-THETA0 * L_SMBF * sgn(zm))]


@dataclass
class Fto:
    """(22) with ERRATA 4: Lambda_0 = -rho1 l^(1/3) [G0 - eta']^(2/3) + G1, G0' = Lambda_0 + f +
    g u, Lambda_1 = -rho2 l^(1/2) [G1 - Lambda_0]^(1/2) + G2, G1' = Lambda_1,
    G2' = -rho3 l sign(G2 - Lambda_1); G1 estimates g_eta d_eta."""
    g: list = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def step(self, rate_prev: float, model_prev: float, dt: float) -> None:
        g0, g1, g2 = self.g
        lam0 = -RHO_ETA[0] * L_ETA ** (1 / 3) * sp(g0 - rate_prev, 2 / 3) + g1
        lam1 = -RHO_ETA[1] * L_ETA ** 0.5 * sp(g1 - lam0, 0.5) + g2
        self.g = [g0 + dt * (lam0 + model_prev), g1 + dt * lam1,
                  g2 + dt * (-RHO_ETA[2] * L_ETA * sgn(g2 - lam1))]


def sgmf(x: float, h: float) -> float:
    """(49), delta = 1/h."""
    if abs(x) > 1.0 / h:
        return sgn(x)
    return 2.0 / (1.0 + math.exp(-h * x)) - 1.0


@dataclass
class Fxeso:
    """(48)-(49) with ERRATA 6: l1 = P - G1, G1' = G2 + rho1 [l1]^a1 + rhobar1 [l1]^b1,
    G2' = G3 + F_p + rho2 [l1]^a2 + rhobar2 [l1]^b2, G3' = rho3 [l1]^a3 + rhobar3 [l1]^b3
    + l_p sgmf(l1); a_i = i a_bar - (i - 1), b_i = i b_bar - (i - 1)."""
    rho: float
    rhobar: float
    h: float
    g: list = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def step(self, pos_prev: float, fp_prev: float, dt: float) -> None:
        a = [i * A_BAR - (i - 1) for i in (1, 2, 3)]
        b = [i * B_BAR - (i - 1) for i in (1, 2, 3)]
        g1, g2, g3 = self.g
        l1 = pos_prev - g1
        c = [self.rho * sp(l1, a[i]) + self.rhobar * sp(l1, b[i]) for i in range(3)]
        c[2] += L_P * sgmf(l1, self.h)
        self.g = [g1 + dt * (g2 + c[0]), g2 + dt * (g3 + fp_prev + c[1]), g3 + dt * c[2]]


class PaperFCS4:
    """One control period per ``update``; inputs and outputs as plain tuples (NED, SI)."""

    def __init__(self, dt: float, td_L: float = 10.0, sigmoid_h: float = 50.0,
                 guards: bool = True, ur_in_u: str = "before", lead: bool = False) -> None:
        self.dt = dt
        self.guards = guards
        self.ur_in_u = ur_in_u  # the u_r of (33): "before" or "after" the step of (32)
        # REDBTD and SMBF stepped with the newest sample (their output at t_k is the Euler step
        # that sample drives) instead of the one before (their state at t_k)
        self.lead = lead
        self.a11, self.a21, self.a12, self.a22 = remark13(ALPHA_BAR)
        self.td = [Levant2(td_L), Levant2(td_L)]
        self.fto = [Fto() for _ in range(3)]
        self.eso = [Fxeso(RHO_P[i], RHOBAR_P[i], sigmoid_h) for i in range(3)]
        self.smbf = [Smbf() for _ in range(3)]
        self.integ = [[0.0, 0.0, 0.0] for _ in range(3)]  # per axis: int [e]^a, w1, w2 (54, 64, 72)
        self.ur = [0.0, 0.0, 0.0]
        self.k = 0
        self.prev: dict = {}
        self.log: dict = {}

    def update(self, pos, eta, rate, ref_pos, ref_vel, ref_acc, psi_d: float):
        dt, k, prev = self.dt, self.k, self.prev
        gains = (1.0 / JXX, 1.0 / JYY, 1.0 / JZZ)  # g_eta (21)
        # ---- position loop, §3.2
        fd = [0.0, 0.0, 0.0]
        for i in range(3):
            eso, smbf, it = self.eso[i], self.smbf[i], self.integ[i]
            if k == 0:
                eso.g = [pos[i], 0.0, 0.0]
            else:
                eso.step(prev["pos"][i], prev["fp"][i], dt)  # (48), explicit Euler
            k1, k2 = K1_P[i], K2_P[i]
            e = pos[i] - ref_pos[i]  # (53)
            ev = eso.g[1] - ref_vel[i]  # e' with the FXESO's velocity (velocity-free)
            s1 = k1 * e + k2 * it[0]  # (54)
            s2 = k1 * ev + k2 * sp(e, ALPHA)  # (61)
            phi1 = -XI1 * s1 - LAM1 * it[1]  # (67)
            if k == 0:
                smbf.z = [0.0, phi1, 0.0]
            else:
                smbf.step(phi1 if self.lead else prev["phi1"][i], dt)  # (68)
            dphi1 = smbf.z[2]
            e1 = s2 - phi1  # (69)
            fd[i] = (-(eso.g[2] - ref_acc[i])
                     + (1.0 / k1) * (ALPHA * k2 * k2 / k1 * sp(e, 2 * ALPHA - 1) + dphi1
                                     - XI2 * e1 - s1 - LAM2 * it[2]))  # (77), ERRATA 8-9
            prev.setdefault("phi1", [0.0] * 3)[i] = phi1
            it[0] += dt * sp(e, ALPHA)
            it[1] += dt * s1
            it[2] += dt * e1
            self.log.setdefault("s1", [0.0] * 3)[i] = s1
        # ---- (80)
        fx, fy, fz = fd
        w = G - fz
        if self.guards:
            w = min(max(w, 0.2 * G), 2.5 * G)
            h, hmax = math.hypot(fx, fy), w * math.tan(math.radians(35.0))
            if h > hmax:
                fx, fy = fx * hmax / h, fy * hmax / h
        u_z = MASS * math.sqrt(fx * fx + fy * fy + w * w)
        phi_d = math.asin(max(-1.0, min(1.0, -(MASS / u_z) * (fx * math.sin(psi_d)
                                                             - fy * math.cos(psi_d)))))
        theta_d = math.atan((fx * math.cos(psi_d) + fy * math.sin(psi_d)) / (-w))
        # ---- REDBTD (19) on phi_d, theta_d
        for j, kd in enumerate((phi_d, theta_d)):
            if k == 0:
                self.td[j].z = [kd, 0.0, 0.0]
            else:
                self.td[j].step(kd if self.lead else prev["kd"][j], dt)
        prev["kd"] = (phi_d, theta_d)
        ref = [(self.td[0].z[0], self.td[0].z[1], self.td[0].z[2]),
               (self.td[1].z[0], self.td[1].z[1], self.td[1].z[2]), (psi_d, 0.0, 0.0)]
        # ---- attitude loop, §3.1
        pd, td, yd = rate
        f = ((JYY - JZZ) / JXX * td * yd, (JZZ - JXX) / JYY * pd * yd,
             (JXX - JYY) / JZZ * pd * td)  # (21)
        u = [0.0, 0.0, 0.0]
        for i in range(3):
            fto = self.fto[i]
            if k == 0:
                fto.g = [rate[i], 0.0, 0.0]
            else:
                fto.step(prev["rate"][i], prev["model"][i], dt)  # (22), explicit Euler
            dhat = fto.g[1]  # ERRATA 4
            e1 = eta[i] - ref[i][0]  # (26)
            if i == 2:
                e1 = (e1 + math.pi) % (2 * math.pi) - math.pi
            e2 = rate[i] - ref[i][1]
            sig = (K1_ETA[i] * (sp(e1, self.a11) + e1 + sp(e1, self.a21))
                   + K2_ETA[i] * (sp(e2, self.a12) + e2 + sp(e2, self.a22)))
            # (28) with ERRATA 1, eta'' by the backward difference (ERRATA 13); before two rate
            # samples there is none: the loop is taken as on its surface
            s = 0.0 if k == 0 else (rate[i] - prev["rate"][i]) / dt - ref[i][2] + sig
            ur_next = self.ur[i] + dt * (-LAMBDA_ETA * sp(s, XI) - MU_ETA * sp(s, EPS))  # (32)
            ur = self.ur[i] if self.ur_in_u == "before" else ur_next
            u[i] = (1.0 / gains[i]) * (-f[i] - sig - dhat + ref[i][2] + ur)  # (33), ERRATA 2
            self.ur[i] = ur_next
            self.log.setdefault("s_eta", [0.0] * 3)[i] = s
            self.log.setdefault("dhat_eta", [0.0] * 3)[i] = dhat
        # inputs of the interval [t_k, t_k+1], for the observers' next step (commanded u_k)
        cph, sph, cth, sth = math.cos(eta[0]), math.sin(eta[0]), math.cos(eta[1]), math.sin(eta[1])
        cps, sps = math.cos(eta[2]), math.sin(eta[2])
        prev["fp"] = (-u_z / MASS * (cph * sth * cps + sph * sps),
                      -u_z / MASS * (cph * sth * sps - sph * cps),
                      -u_z / MASS * cph * cth + G)  # (47), measured attitude (ERRATA 7)
        prev["model"] = tuple(f[i] + gains[i] * u[i] for i in range(3))
        prev["rate"] = tuple(rate)
        prev["pos"] = tuple(pos)
        self.log.update(phi_d=phi_d, theta_d=theta_d, fd=tuple(fd),
                        vhat=tuple(e.g[1] for e in self.eso),
                        dhat_p=tuple(e.g[2] for e in self.eso),
                        td_phi=tuple(self.td[0].z), td_theta=tuple(self.td[1].z),
                        dphi1=tuple(s.z[2] for s in self.smbf))
        self.k += 1
        return u_z, u[0], u[1], u[2]


# ---------------------------------------------------------------- plant and loop
CT, OMEGA_MAX, ARM, CD = 1.1525e-5, 1100.0, 0.225, 5.7625e-7  # mavhil/vehicles/paper-quad


def clipped(u):
    """The wrench a quad-X with rotor speeds in [0, OMEGA_MAX] gives for the command u: (14)
    inverted, each Omega^2 clipped (yaw first to go is not modelled: a plain clip), each rotor
    commanded as a float32 fraction of OMEGA_MAX, as HIL_ACTUATOR_CONTROLS carries it."""
    uz, up, ut, us = u
    a, r, p, y = uz / (4 * CT), up / (4 * ARM * CT), ut / (4 * ARM * CT), us / (4 * CD)
    rs, ps, ys = (-1, 1, 1, -1), (1, -1, 1, -1), (1, 1, -1, -1)
    w2 = [min(max(a + rs[i] * r + ps[i] * p + ys[i] * y, 0.0), OMEGA_MAX ** 2) for i in range(4)]
    w2 = [(float(np.float32(math.sqrt(v) / OMEGA_MAX)) * OMEGA_MAX) ** 2 for v in w2]
    return (CT * sum(w2), ARM * CT * sum(rs[i] * w2[i] for i in range(4)),
            ARM * CT * sum(ps[i] * w2[i] for i in range(4)),
            CD * sum(ys[i] * w2[i] for i in range(4)))


def plant_step(s, u, dt: float, ground: bool):
    """(10)-(11) nominal (no drag, friction, gyroscopic moment), explicit Euler, u held."""
    x, y, z, vx, vy, vz, ph, th, ps, dph, dth, dps = s
    uz, up, ut, us = u
    ax = -(math.cos(ph) * math.sin(th) * math.cos(ps) + math.sin(ph) * math.sin(ps)) * uz / MASS
    ay = -(math.cos(ph) * math.sin(th) * math.sin(ps) - math.sin(ph) * math.cos(ps)) * uz / MASS
    az = -math.cos(ph) * math.cos(th) * uz / MASS + G
    dd = (((JYY - JZZ) * dth * dps + up) / JXX, ((JZZ - JXX) * dph * dps + ut) / JYY,
          ((JXX - JYY) * dph * dth + us) / JZZ)
    d = [vx, vy, vz, ax, ay, az, dph, dth, dps, *dd]
    if ground and z >= 0.0 and az >= 0.0 and vz >= 0.0:
        d = [0.0] * 12
    out = [a + dt * b for a, b in zip(s, d)]
    if ground and out[2] > 0.0:
        out[2], out[5] = 0.0, min(out[5], 0.0)
    return out


QN = 6378137.0 * math.radians(1e-7)  # m per 1e-7 deg of latitude (HIL_GPS), WGS-84 equatorial
QE = QN * math.cos(math.radians(47.397742))  # m per 1e-7 deg of longitude at the bench's home


def figure_eight(t: float):
    """(88) in NED: P_d, its velocity and acceleration."""
    w = 0.2
    return ((2 * math.sin(w * t), math.sin(2 * w * t), -3.0),
            (2 * w * math.cos(w * t), 2 * w * math.cos(2 * w * t), 0.0),
            (-2 * w * w * math.sin(w * t), -4 * w * w * math.sin(2 * w * t), 0.0))


def fly(controller, rate: float, duration: float, quantise: bool = False, ground: bool = True,
        saturate: bool = True, reference=figure_eight, position_sigma: float = 0.0,
        seed: int = 0):
    """Nominal flight from rest on the ground at the origin; ``controller(pos, eta, rate, ref_pos,
    ref_vel, ref_acc, psi_d)`` -> wrench, fed the true state (positions rounded as HIL_GPS rounds
    them with ``quantise``, plus white noise of ``position_sigma`` m per axis). Ends as the
    bench's vehicle limits end a run (farther than 50 m from the reference, a touchdown faster
    than 3 m/s). Returns (t, true position (N, 3), reference (N, 3), status)."""
    dt = 1.0 / rate
    n = int(round(duration * rate))
    s = [0.0] * 12
    t = np.arange(n) * dt
    pos, refs = np.full((n, 3), np.nan), np.full((n, 3), np.nan)
    noise = np.random.default_rng(seed).normal(0.0, position_sigma, (n, 3))
    status = "completed"
    for k in range(n):
        rp, rv, ra = reference(t[k])
        pos[k], refs[k] = s[0:3], rp
        meas = [s[i] + float(noise[k, i]) for i in range(3)]
        if quantise:
            meas = [round(meas[0] / QN) * QN, round(meas[1] / QE) * QE, round(meas[2] * 1e3) * 1e-3]
        u = controller(meas, s[6:9], s[9:12], rp, rv, ra, 0.0)
        airborne, sink = s[2] < 0.0, s[5]
        s = plant_step(s, clipped(u) if saturate else u, dt, ground)
        if not all(math.isfinite(v) for v in s) or math.dist(s[0:3], rp) > 50.0:
            status = f"lost at t = {t[k]:.2f} s"
            break
        if ground and s[2] == 0.0 and airborne and sink > 3.0:
            status = f"touchdown at {sink:.1f} m/s at t = {t[k] + dt:.2f} s"
            break
    return t, pos, refs, status


def ise(t, pos, refs):
    """(86) per axis, trapezoid over the samples flown."""
    ok = np.isfinite(pos[:, 0])
    return [float(np.trapezoid((pos[ok, i] - refs[ok, i]) ** 2, t[ok])) for i in range(3)]


# ---------------------------------------------------------------- glue for the bench's FCS4
def load(est, sp, pos, eta, rate, ref_pos, ref_vel, ref_acc, psi_d) -> None:
    """One sample of the oracle's inputs into firmware_stub's StateEstimate and Setpoint."""
    est.x, est.y, est.z = pos
    est.phi, est.theta, est.psi = eta
    est.phi_dot, est.theta_dot, est.psi_dot = rate
    sp.x, sp.y, sp.z = ref_pos
    sp.vx, sp.vy, sp.vz = ref_vel
    sp.ax, sp.ay, sp.az = ref_acc
    sp.yaw = psi_d


def firmware_controller(dt: float, param_set: str = "paper", params=None):
    """firmware_stub's TSMBAADC as a ``fly`` controller (not part of the second implementation:
    what it is compared with). Told the wrench the plant makes (``clipped``) as achieved."""
    from firmware_stub.airframe import Airframe
    from firmware_stub.fcs.fcs4 import TSMBAADC
    from firmware_stub.signals import Setpoint, StateEstimate, Wrench

    af = Airframe(mass=MASS, arm=ARM, jxx=JXX, jyy=JYY, jzz=JZZ, g=G, ct=CT, cd=CD,
                  omega_max=OMEGA_MAX)
    fcs = TSMBAADC(af, dt, param_set, params or {})
    est, sp, w = StateEstimate(), Setpoint(), Wrench()

    def update(pos, eta, rate, ref_pos, ref_vel, ref_acc, psi_d):
        load(est, sp, pos, eta, rate, ref_pos, ref_vel, ref_acc, psi_d)
        fcs.update(est, sp, w)
        u = (w.u_z, w.u_phi, w.u_theta, w.u_psi)
        fcs.allocated(list(clipped(u)))
        return u

    update.fcs = fcs
    return update


def bench_reference(scenario: str):
    """A scenario's reference as the bench samples it (pil_bench.trajectory), for ``fly``."""
    from pil_bench.scenario import load_scenario
    from pil_bench.trajectory import from_config

    traj = from_config(load_scenario(scenario).data["trajectory"])

    def reference(t: float):
        r = traj.sample(np.array([t]))
        return tuple(r.pos[0]), tuple(r.vel[0]), tuple(r.acc[0])

    return reference


def main(argv=None) -> None:
    """python tests/fcs4_paper_oracle.py [--scenario S] [--rate HZ] [--duration S] [--exact]
    [--position-sigma M] [--seed N] [--fcs4 SET [--param NAME=VALUE ...]] [--lead] [--ur-after]:
    a nominal flight on this file's plant, by default of this second implementation, with
    --fcs4 of firmware_stub's FCS4; prints its end and ISE x / y / z."""
    import argparse

    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("--scenario", default="scenario2")
    ap.add_argument("--rate", type=float, default=50.0)
    ap.add_argument("--duration", type=float, default=100.0)
    ap.add_argument("--exact", action="store_true", help="positions not rounded as HIL_GPS")
    ap.add_argument("--position-sigma", type=float, default=0.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--fcs4", metavar="SET", help="fly firmware_stub's FCS4 with this set")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--lead", action="store_true", help="REDBTD, SMBF stepped with the newest "
                    "sample (the bench's explicit form)")
    ap.add_argument("--ur-after", action="store_true", help="(33) with u_r after (32)'s step")
    a = ap.parse_args(argv)
    dt = 1.0 / a.rate
    if a.fcs4:
        params = {k: float(v) for k, v in (p.split("=", 1) for p in a.param)}
        ctrl = firmware_controller(dt, a.fcs4, params)
    else:
        ctrl = PaperFCS4(dt, ur_in_u="after" if a.ur_after else "before", lead=a.lead).update
    ref = figure_eight if a.scenario == "scenario2" else bench_reference(a.scenario)
    t, pos, refs, status = fly(ctrl, a.rate, a.duration, quantise=not a.exact, reference=ref,
                               position_sigma=a.position_sigma, seed=a.seed)
    print(status, "ISE x / y / z: " + " / ".join(f"{v:.4g}" for v in ise(t, pos, refs)))


if __name__ == "__main__":
    main()
