"""FCS4 block by block against its mathematics (docs/fcs4.md).

Each block is run on a signal or a model simulated here, finely, and compared with the quantity
it is meant to restore; the closed attitude loop is checked against Lemma 4's reaching time; the
whole FCS is fed random bounded inputs for many updates (hypothesis) and must stay finite.
"""

from __future__ import annotations

import math
import random
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_stub.airframe import Airframe
from firmware_stub.differentiators import REDBTD, SMBF
from firmware_stub.fcs import lookup
from firmware_stub.fcs.fcs4 import (
    _25HZ,
    _PAPER,
    TSMBAADC,
    BSITSMCAxis,
    CNTSMCAttitude,
    _rho,
    reaching_flow,
)
from firmware_stub.observers import FTO, FXESO
from firmware_stub.scalar import fal, fal_slope, spow, wrap_pi
from firmware_stub.signals import Setpoint, StateEstimate, Wrench
from pil_bench.studies.tsmbaadc.theory import fxeso_linear_poles, settling_bounds

# Table 1 with rotor constants of the order of mavhil/vehicles/paper-quad.toml.
AIRFRAME = Airframe(mass=1.72, arm=0.225, jxx=0.0232, jyy=0.0249, jzz=0.0342, g=9.81,
                    ct=1.1525e-5, cd=5.7625e-7, omega_max=1100.0)


# ---------------------------------------------------------------- differentiators
def test_redbtd_tracks_sine_and_its_two_derivatives():
    """(19): kappa = A sin(w t) with |kappa'''| = A w^3 <= L; after a finite transient z0, z1, z2
    stay on kappa, kappa', kappa'' (errors of the order of Levant's L tau^3, L tau^2, L tau)."""
    dt, a, w, L = 1e-3, 0.3, 2.0, 5.0
    td = REDBTD(dt, L)
    td.update(0.5)  # start far from the signal: 0.5 rad of initial error
    worst = [0.0, 0.0, 0.0]
    settle = None
    for k in range(1, 8000):
        t = k * dt
        td.update(a * math.sin(w * t))
        # z_ after the step of sample k estimates the signal at t_k+1.
        tn = t + dt
        err = (abs(td.z0 - a * math.sin(w * tn)), abs(td.z1 - a * w * math.cos(w * tn)),
               abs(td.z2 + a * w * w * math.sin(w * tn)))
        if settle is None and err[0] < 1e-3 and err[1] < 1e-2 and err[2] < 0.1:
            settle = t
        if t > 3.0:
            worst = [max(u, v) for u, v in zip(worst, err)]
    assert settle is not None and settle < 3.0
    assert worst[0] < 1e-4 and worst[1] < 2e-3 and worst[2] < 0.05, worst


def test_redbtd_gains_are_levants():
    td = REDBTD(0.04, 8.0)
    assert td.k0 == pytest.approx(2.0 * 2.0) and td.k1 == pytest.approx(2.12 * 4.0)
    assert td.k2 == pytest.approx(8.8)


def test_smbf_restores_derivative_with_paper_gains():
    """(68) with §4.2's Theta and L = 1.5: phi = 0.6 sin(1.5 t), |phi''| = 1.35 < Theta0 L = 1.8;
    z0 -> phi and z1 -> phi' after a finite transient."""
    dt = 1e-3
    f = SMBF(dt, 1.5, 1.2, 1.6, 2.5)
    f.update(0.0)
    settle, worst = None, [0.0, 0.0]
    for k in range(1, 15000):
        t = k * dt
        f.update(0.6 * math.sin(1.5 * t) + 0.2)  # +0.2: an offset the filter must take up
        tn = t + dt
        err = (abs(f.z0 - 0.6 * math.sin(1.5 * tn) - 0.2), abs(f.z1 - 0.9 * math.cos(1.5 * tn)))
        if settle is None and err[0] < 2e-3 and err[1] < 2e-2:
            settle = t
        if t > 8.0:
            worst = [max(u, v) for u, v in zip(worst, err)]
    assert settle is not None and settle < 8.0
    assert worst[0] < 2e-3 and worst[1] < 2e-2, worst


def test_smbf_fails_when_lipschitz_bound_is_violated():
    """The same filter cannot follow a signal whose second derivative exceeds Theta0 L: this
    is what makes the previous test able to fail."""
    dt = 1e-3
    f = SMBF(dt, 1.5, 1.2, 1.6, 2.5)
    f.update(0.0)
    worst = 0.0
    for k in range(1, 10000):
        t = k * dt
        f.update(0.6 * math.sin(4.0 * t))  # |phi''| = 9.6 >> 1.8
        if t > 5.0:
            worst = max(worst, abs(f.z1 - 2.4 * math.cos(4.0 * (t + dt))))
    assert worst > 0.5


# ---------------------------------------------------------------- FTO on model (20)
def _simulate_fto(d_fn, t_end=4.0, dt=1e-3, sub=10):
    """One axis of (20): eta'' = f + g (u + d), f = 0 (single axis), g = 1/J; u known."""
    j = AIRFRAME.jxx
    g = 1.0 / j
    obs = FTO(dt, 20.0, 15.0, 2.0, 3.0)
    eta, rate = 0.0, 0.3
    out = []
    h = dt / sub
    for k in range(int(t_end / dt)):
        t = k * dt
        u = 0.05 * math.sin(3.0 * t)
        dh = obs.correct(rate)
        out.append((t, dh, g * d_fn(t)))
        obs.advance(g * u)
        for i in range(sub):
            ts = t + i * h
            acc = g * (u + d_fn(ts))
            eta += h * rate
            rate += h * acc
    return out


def test_fto_recovers_known_disturbance_in_acceleration_units():
    """(22) with §4.2's gains: Gamma_1 -> g_eta d_eta (ERRATA 4), for a smooth d with
    |d(g d)/dt| within the bound."""
    def d_fn(t):  # N m: g d = 0.86 + 1.29 sin(0.7 t) rad/s^2
        return 0.02 + 0.03 * math.sin(0.7 * t)

    out = _simulate_fto(d_fn)
    late = [abs(dh - gd) for t, dh, gd in out if t > 1.5]
    assert max(late) < 0.05, max(late)  # 0.05 rad/s^2 of a 2 rad/s^2 signal
    # and not trivially: at t = 0 the estimate is 0 while g d = 0.86
    assert abs(out[0][1] - out[0][2]) > 0.5


def test_fto_estimate_is_gamma1_not_gamma2():
    """The print says Gamma_2 estimates d; by (23) Gamma_2 estimates its derivative."""
    j = AIRFRAME.jxx
    def d_fn(t):  # constant: g d = 1.29, d(g d)/dt = 0
        return 0.03

    dt = 1e-3
    obs = FTO(dt, 20.0, 15.0, 2.0, 3.0)
    rate = 0.0
    g1s, g2s = [], []
    for k in range(3000):
        obs.correct(rate)
        obs.advance(0.0)
        for _ in range(10):
            rate += dt / 10 * d_fn(k * dt) / j
        if k >= 2000:
            g1s.append(obs.g1)
            g2s.append(obs.g2)
    assert sum(g1s) / len(g1s) == pytest.approx(0.03 / j, abs=0.02)
    # Gamma_2 -> d(g d)/dt = 0 up to its discrete chatter, far from g d = 1.29
    assert abs(sum(g2s) / len(g2s)) < 0.5 * abs(sum(g1s) / len(g1s))


# ---------------------------------------------------------------- FXESO on a double integrator
@pytest.mark.parametrize("axis", ["x", "z"])
def test_fxeso_recovers_velocity_and_disturbance_within_T2(axis):
    """(48)-(49) on P'' = F + d with F known: v^ -> v and d^ -> d no later than the fixed time
    T2 of (52) that the study's theory gives, from an initial velocity the observer ignores."""
    p = _PAPER
    t2 = settling_bounds(p)["fxeso_T2_" + axis]
    dt, sub = 0.005, 5
    obs = FXESO(dt, _rho(p, axis), p["rhobar_" + axis], p["a_bar"], p["b_bar"], p["l_p"],
                p["sigmoid_h"])
    pos, vel = 0.0, 1.5  # unknown initial velocity
    def d_fn(t):
        return 1.0 + 0.5 * math.sin(0.7 * t)

    h = dt / sub
    first_ok = None
    worst_after = [0.0, 0.0]
    for k in range(int((t2 + 5.0) / dt)):
        t = k * dt
        obs.correct(pos)
        ev, ed = abs(obs.g2 - vel), abs(obs.g3 - d_fn(t))
        if first_ok is None and ev < 0.02 and ed < 0.1:
            first_ok = t
        if t >= t2:
            worst_after = [max(worst_after[0], ev), max(worst_after[1], ed)]
        f_in = -1.0 + math.sin(0.5 * t)  # keeps the integrator near home (v bounded)
        obs.advance(f_in)
        for i in range(sub):
            ts = t + i * h
            pos += h * vel
            vel += h * (f_in + d_fn(ts))
    assert first_ok is not None and first_ok <= t2
    assert worst_after[0] < 0.02 and worst_after[1] < 0.1, worst_after


# ---------------------------------------------------------------- closed attitude loop on (20)
def _true_surface(loop, e1, e2, i, acc, acc_d):
    k1, k2 = loop.k1[i], loop.k2[i]
    return acc - acc_d + (k1 * (spow(e1, loop.a11) + e1 + spow(e1, loop.a21))
                          + k2 * (spow(e2, loop.a12) + e2 + spow(e2, loop.a22)))


def _attitude_on_rigid_body(loop, ang, rate, duration, dt, sub, observe):
    """Fly CNTSMCAttitude ``loop`` (zero reference) on the rotational dynamics (20) with the
    nominal inertia, integrated with ``sub`` Euler substeps per control period ``dt``, from
    ``ang``, ``rate`` (changed in place); ``observe(t, ang, rate, u)`` after each update."""
    jx, jy, jz = AIRFRAME.jxx, AIRFRAME.jyy, AIRFRAME.jzz
    est = StateEstimate()
    m_in = [0.0, 0.0, 0.0]  # f + g u over the interval just ended (the FTO's input)
    h = dt / sub
    for k in range(int(duration / dt)):
        est.phi, est.theta, est.psi = ang
        est.phi_dot, est.theta_dot, est.psi_dot = rate
        loop.update(est, m_in)
        u = loop.u
        for i in range(3):
            m_in[i] = loop.f[i] + loop.gain[i] * u[i]
        observe(k * dt, ang, rate, u)
        for _ in range(sub):
            acc = [((jy - jz) * rate[1] * rate[2] + u[0]) / jx,
                   ((jz - jx) * rate[0] * rate[2] + u[1]) / jy,
                   ((jx - jy) * rate[0] * rate[1] + u[2]) / jz]
            for i in range(3):
                ang[i] += h * rate[i]
                rate[i] += h * acc[i]


@pytest.mark.parametrize("pset", ["paper", "25hz"])
@pytest.mark.parametrize("s0", [2.0, 20.0, 150.0])
def test_attitude_loop_reaches_surface_within_lemma4_bound(pset, s0):
    """FCS4's attitude part on (20), finely: the sliding variable s_eta of (28), computed here
    from the true eta'', reaches 0 no later than T* of (5) (Lemma 4) from any initial s (a
    fixed-time bound: the same T* for s0 = 2 and s0 = 150), and stays there."""
    params = dict(_PAPER if pset == "paper" else _25HZ)
    dt = 1e-3
    loop = CNTSMCAttitude(AIRFRAME, dt, params)
    t_star = settling_bounds(params)["attitude_reaching_T_star"]
    jx, jy, jz = AIRFRAME.jxx, AIRFRAME.jyy, AIRFRAME.jzz
    ang = [0.1, -0.05, 0.2]
    rate = [0.0, 0.0, 0.0]
    loop.update(StateEstimate(), [0.0, 0.0, 0.0])  # arm the observers
    for i in range(3):
        loop.ur[i] = s0 if i != 1 else -s0  # initial condition of the reaching-law integrator
    reached = [None, None, None]
    worst_after = [0.0]

    def observe(t, ang, rate, u):
        acc = [((jy - jz) * rate[1] * rate[2] + u[0]) / jx,
               ((jz - jx) * rate[0] * rate[2] + u[1]) / jy,
               ((jx - jy) * rate[0] * rate[1] + u[2]) / jz]
        for i in range(3):
            s = _true_surface(loop, ang[i], rate[i], i, acc[i], 0.0)
            if reached[i] is None and abs(s) < 0.05:
                reached[i] = t
            if reached[i] is not None:
                worst_after[0] = max(worst_after[0], abs(s))

    _attitude_on_rigid_body(loop, ang, rate, 2.0 * t_star, dt, 4, observe)
    assert all(r is not None and r <= t_star for r in reached), (reached, t_star)
    assert worst_after[0] < 0.1, worst_after
    assert max(abs(a) for a in ang) < 0.05  # and the sliding motion (44) takes e towards 0


@pytest.mark.parametrize("pset, lo, hi", [("paper", 0.8, 1.4), ("25hz", 0.0, 0.25)])
def test_sliding_motion_of_28_decays_at_its_slow_root(pset, lo, hi):
    """On s_eta = 0, (28) is e'' + k2 g2(e') + k1 g1(e) = 0; at a 1-2 cm-rad error the slopes of
    g1, g2 are about 3.7 and 3.1, so §4.2's k1 = k2 = 10 leave a root near -1.3 rad/s: the
    error takes ln 4 / 1.3 = 1.07 s to fall from 0.02 to 0.005 rad. The 25hz set's k1 = 53,
    k2 = 6.7 (about s^2 + 21 s + 198) takes ~0.15 s (docs/notebooks/2026-12-13-fcs4-issue5.md,
    "The attitude surface's slow root")."""
    loop = CNTSMCAttitude(AIRFRAME, 1e-3, TSMBAADC.parameter_sets[pset])
    crossed = []

    def observe(t, ang, rate, u):
        if not crossed and abs(ang[0]) < 0.005:
            crossed.append(t)

    _attitude_on_rigid_body(loop, [0.02, 0.02, 0.0], [0.0, 0.0, 0.0], 3.0, 1e-3, 4, observe)
    assert crossed and lo <= crossed[0] <= hi, crossed
    # the study's settling bound is that sliding motion alone, integrated from the same error
    bound = settling_bounds(TSMBAADC.parameter_sets[pset])["attitude_sliding_decay_phi"]
    assert bound == pytest.approx(crossed[0], rel=0.1)


def test_reaching_flow_is_the_solution_of_37():
    """The 25hz discretisation: reaching_flow(s, dt) follows the solution of (37) over dt
    (integrated here finely; Strang splitting, 1 %) and never crosses zero, even where Euler
    does (|s| >> 23)."""
    lam, xi, mu, eps = 3.5, 1.5, 12.0, 0.001
    for s0 in (0.3, 5.0, 80.0, -400.0):
        s = s0
        n = 40000
        h = 0.04 / n
        for _ in range(n):
            s += h * (-lam * spow(s, xi) - mu * spow(s, eps))
            if s * s0 <= 0.0:
                s = 0.0
                break
        exact = reaching_flow(s0, lam, xi, mu, eps, 0.04)
        assert exact == pytest.approx(s, rel=1e-2, abs=2e-3)
        assert exact * s0 >= 0.0 and abs(exact) < abs(s0)
    # Euler crosses zero once 0.04 (lam s^1.5 + mu) > s, and grows |s| (diverges) once
    # s > (2 / (dt lam xi))^2 = 90: mechanism (a) of ERRATA's last section.
    euler80 = 80.0 + 0.04 * (-lam * 80.0 ** 1.5 - mu)
    euler400 = 400.0 + 0.04 * (-lam * 400.0 ** 1.5 - mu)
    assert euler80 < 0.0 and euler400 < -400.0


# ---------------------------------------------------------------- exponents and bounds
def test_remark13_exponents_match_errata3():
    loop = CNTSMCAttitude(AIRFRAME, 0.04, _PAPER)
    assert loop.a11 == pytest.approx(0.7391, abs=1e-4)
    assert loop.a21 == pytest.approx(1.3529, abs=1e-4)
    assert loop.a12 == pytest.approx(0.85) and loop.a22 == pytest.approx(1.15)


# ---------------------------------------------------------------- the whole FCS
def test_registry_and_interface():
    cls = lookup("fcs4")
    assert cls is TSMBAADC and cls.default_set == "25hz"
    assert set(cls.parameter_sets) == {"paper", "readings", "25hz", "matched"}
    assert len(cls.internals) == len(set(cls.internals)) == 32


def test_velocity_free_position_loop():
    """FCS4 never reads est.vx, vy, vz: garbage there changes nothing."""
    def fly(garbage):
        fcs = TSMBAADC(AIRFRAME, 0.04)
        est, sp, w = StateEstimate(), Setpoint(), Wrench()
        sp.z = -1.0
        outs = []
        for k in range(100):
            est.z = -0.01 * k
            if garbage:
                est.vx, est.vy, est.vz = 1e3 * math.sin(k), -7.0, float(k)
            fcs.update(est, sp, w)
            outs.append((w.u_z, w.u_phi, w.u_theta, w.u_psi))
        return outs
    assert fly(False) == fly(True)


def test_velocity_source_gps_puts_the_measured_velocity_in_61():
    """velocity_source = 1 (not the paper): (61)'s s2 is built on the GPS velocity instead of
    the FXESO's Gamma_2; any other value is refused by name."""
    fcs = TSMBAADC(AIRFRAME, 0.04, overrides={"velocity_source": 1.0})
    est, sp, w = StateEstimate(), Setpoint(), Wrench()
    sp.z, sp.vx = -1.0, 0.1
    for k in range(50):
        est.z, est.x, est.vx = -0.01 * k, 0.005 * k, 0.3 + 0.01 * k
        fcs.update(est, sp, w)
        axis = fcs.pos[0]
        e = est.x - sp.x
        assert axis.s2 == pytest.approx(axis.k1 * (est.vx - sp.vx)
                                        + axis.k2 * fal(e, axis.alpha, axis.tsm_delta))
    assert abs(fcs.eso[0].g2 - est.vx) > 0.1  # the observer still runs, on position only
    with pytest.raises(ValueError, match="velocity_source"):
        TSMBAADC(AIRFRAME, 0.04, overrides={"velocity_source": 2.0})


class _Fed:
    """A differentiator that records every sample it is given, then steps the real one."""

    def __init__(self, block) -> None:
        self.block, self.fed = block, []

    def update(self, signal: float) -> float:
        self.fed.append(signal)
        return self.block.update(signal)

    def __getattr__(self, name: str):
        return getattr(self.block, name)


@pytest.mark.parametrize("pset", ["paper", "25hz"])
def test_the_logged_filter_inputs_are_what_the_filters_were_fed(pset):
    """td_phi_in, td_theta_in log the (80) angle each REDBTD (19) was given at the step and
    smbf_*_in the phi_1 = s2^d of (67) each SMBF (68) was given, read from the blocks' own calls.
    On a smooth flight (the vehicle on a slow circle at constant height, 0.1 m off a setpoint
    that oscillates round it) both implicit filters are on their sliding set after 20 s, where
    z0 = kappa_d + l with l = 0 (REDBTD) and z0 + dt z1 = phi_1 with z_-1 = 0 (SMBF): z0 is the
    logged input, to rounding."""
    dt = 0.04
    fcs = TSMBAADC(AIRFRAME, dt, pset)
    fcs.td_phi, fcs.td_theta = _Fed(fcs.td_phi), _Fed(fcs.td_theta)
    for axis in fcs.pos:
        axis.smbf = _Fed(axis.smbf)
    fed = {"td_phi_in": fcs.td_phi, "td_theta_in": fcs.td_theta,
           **{f"smbf_{a}_in": fcs.pos[i].smbf for i, a in enumerate("xyz")}}
    est, sp, w = StateEstimate(), Setpoint(), Wrench()
    iv = [0.0] * len(fcs.internals)
    for k in range(750):
        t = k * dt
        est.x, est.y, est.z = math.sin(0.3 * t), math.cos(0.3 * t) - 1.0, -1.0
        sp.x, sp.y, sp.z = est.x + 0.1 * math.sin(0.2 * t), est.y + 0.1 * math.cos(0.25 * t), -1.0
        est.t = sp.t = t
        fcs.update(est, sp, w)
        fcs.internal_values(iv)
        v = dict(zip(fcs.internals, iv))
        for name, block in fed.items():
            assert len(block.fed) == k + 1 and v[name] == block.fed[-1], (name, k)
        if t >= 20.0:
            for a in ("phi", "theta"):
                assert abs(v[f"td_{a}_d0"] - v[f"td_{a}_in"]) <= 1e-12, (a, t)
            for a in "xyz":
                assert abs(v[f"smbf_{a}_z0"] - v[f"smbf_{a}_in"]) <= 1e-12, (a, t)
    assert np.ptp(fcs.td_phi.fed[500:]) > 1e-3 and np.ptp(fcs.td_theta.fed[500:]) > 1e-3
    assert min(np.ptp(fcs.pos[i].smbf.fed[500:]) for i in range(2)) > 1e-3  # x, y move


def test_update_does_not_grow_memory():
    fcs = TSMBAADC(AIRFRAME, 0.04)
    est, sp, w = StateEstimate(), Setpoint(), Wrench()
    iv = [0.0] * len(fcs.internals)
    for _ in range(200):
        fcs.update(est, sp, w)
        fcs.internal_values(iv)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for k in range(2000):
        est.x = 0.01 * math.sin(0.01 * k)
        fcs.update(est, sp, w)
        fcs.internal_values(iv)
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    growth = sum(s.size_diff for s in after.compare_to(before, "filename")
                 if "fcs4" in str(s.traceback) or "observers" in str(s.traceback)
                 or "differentiators" in str(s.traceback))
    assert growth < 1024, growth


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), walk=st.booleans(),
       pset=st.sampled_from(["paper", "25hz"]), dt=st.sampled_from([0.04, 0.02]),
       scale=st.floats(0.05, 1.0))
def test_no_nan_or_inf_over_the_flight_envelope(seed, walk, pset, dt, scale):
    """Random bounded estimates and setpoints (i.i.d. jumps or random walks) for 300 updates:
    every output and internal stays finite, thrust positive, torques within the limits."""
    rnd = random.Random(seed)
    fcs = TSMBAADC(AIRFRAME, dt, pset)
    est, sp, w = StateEstimate(), Setpoint(), Wrench()
    iv = [0.0] * len(fcs.internals)
    bounds = {"x": 100.0, "y": 100.0, "z": 100.0, "phi": 1.4, "theta": 1.4, "psi": math.pi,
              "phi_dot": 10.0, "theta_dot": 10.0, "psi_dot": 10.0, "vx": 20.0, "vy": 20.0,
              "vz": 20.0, "p": 10.0, "q": 10.0, "r": 10.0}
    spb = {"x": 100.0, "y": 100.0, "z": 100.0, "vx": 10.0, "vy": 10.0, "vz": 5.0, "ax": 10.0,
           "ay": 10.0, "az": 10.0, "yaw": math.pi, "yaw_rate": 2.0}
    for k in range(300):
        for name, b in bounds.items():
            b *= scale
            if walk:
                v = getattr(est, name) + 0.05 * b * rnd.uniform(-1.0, 1.0)
                v = max(-b, min(b, v))
            else:
                v = rnd.uniform(-b, b)
            setattr(est, name, v)
        for name, b in spb.items():
            setattr(sp, name, rnd.uniform(-b, b) * scale if not walk or k == 0
                    else max(-b, min(b, getattr(sp, name) + 0.02 * b * rnd.uniform(-1, 1))))
        est.t = sp.t = k * dt
        fcs.update(est, sp, w)
        fcs.internal_values(iv)
        vals = (w.u_z, w.u_phi, w.u_theta, w.u_psi, *iv)
        assert all(math.isfinite(v) for v in vals), (k, vals)
        assert w.u_z > 0.0
        lim = fcs.att.tau_max
        assert abs(w.u_phi) <= lim[0] + 1e-12 and abs(w.u_theta) <= lim[1] + 1e-12
        assert abs(w.u_psi) <= lim[2] + 1e-12


def test_wrap_pi():
    assert wrap_pi(3.0 * math.pi) == pytest.approx(math.pi)
    assert wrap_pi(-3.5) == pytest.approx(2.0 * math.pi - 3.5)


@pytest.mark.parametrize("pset", ["paper", "25hz"])
def test_bsitsmc_with_fxeso_tracks_on_a_double_integrator(pset):
    """(53)-(77) closed through the FXESO (position only) on P'' = F^d + d, at the control
    period: tracks x_d = 2 sin(0.2 t) through a 1 m/s^2 disturbance step (ISE and final error
    small). A sign error in (77) or in the SMBF makes this diverge."""
    from firmware_stub.fcs.fcs4 import BSITSMCAxis
    p = TSMBAADC.parameter_sets[pset]
    dt, sub = 0.04, 8
    obs = FXESO(dt, _rho(p, "x"), p["rhobar_x"], p["a_bar"], p["b_bar"], p["l_p"], p["sigmoid_h"])
    ctl = BSITSMCAxis(dt, p["k1_x"], p["k2_x"], p)
    x, v, h = 0.3, 0.0, dt / sub
    late = []
    for k in range(int(60.0 / dt)):
        t = k * dt
        xd, vd, ad = 2.0 * math.sin(0.2 * t), 0.4 * math.cos(0.2 * t), -0.08 * math.sin(0.2 * t)
        obs.correct(x)
        f = ctl.update(x - xd, obs.g2 - vd, ad, obs.g3)
        obs.advance(f)
        d = 1.0 if t > 20.0 else 0.0
        for _ in range(sub):
            x += h * v
            v += h * (f + d)
        if t > 40.0:
            late.append(abs(x - xd))
    assert max(late) < 0.1, max(late)


# ---------------------------------------------------------------- implicit discretisations
def test_solve_levant2_solves_the_set_valued_equation():
    """x + a [x]^(2/3) + b [x]^(1/3) + c nu = r, nu in Sign(x): returns y = [x]^(1/3)."""
    from firmware_stub.differentiators import solve_levant2
    rnd = random.Random(3)
    for _ in range(2000):
        a, b, c = rnd.uniform(0, 3), rnd.uniform(0, 1), rnd.uniform(0, 0.1)
        r = rnd.choice([-1, 1]) * 10 ** rnd.uniform(-8, 1)
        y = solve_levant2(r, a, b, c)
        x = y * y * y
        if abs(r) <= c:
            assert x == 0.0
        else:
            lhs = x + a * spow(x, 2 / 3) + b * spow(x, 1 / 3) + c * math.copysign(1.0, x)
            assert lhs == pytest.approx(r, rel=1e-8, abs=1e-14)
            assert math.copysign(1.0, x) == math.copysign(1.0, r)


def test_implicit_redbtd_tracks_without_chatter_at_25hz():
    """Implicit Euler of (19) at 0.04 s: z0, z1, z2 of a sine much closer than explicit Euler,
    and z2 free of the period-2 alternation of the explicit sign term."""
    dt, w, a = 0.04, 1.0, 0.2
    worst = {}
    for imp in (False, True):
        td = REDBTD(dt, 12.0, implicit=imp)
        td.update(0.0)
        e = [0.0, 0.0, 0.0]
        alt = 0.0
        prev = None
        for k in range(1, 1000):
            t = k * dt
            td.update(a * math.sin(w * t))
            if t > 10.0:
                e[0] = max(e[0], abs(td.z0 - a * math.sin(w * t)))
                e[1] = max(e[1], abs(td.z1 - a * w * math.cos(w * t)))
                e[2] = max(e[2], abs(td.z2 + a * w * w * math.sin(w * t)))
                if prev is not None:
                    alt = max(alt, abs(td.z2 - prev))
                prev = td.z2
        worst[imp] = (e, alt)
    (e_imp, alt_imp), (e_exp, alt_exp) = worst[True], worst[False]
    assert e_imp[0] < 1e-9 and e_imp[1] < 0.01 and e_imp[2] < 0.02
    assert e_exp[2] > 20 * e_imp[2]
    assert alt_imp < 0.02 < alt_exp  # increments of z2: smooth vs. chattering


def test_implicit_fto_has_no_period2_chatter_at_25hz():
    """(22) on (20) at 0.04 s with a constant disturbance: the explicit Euler FTO limit-cycles
    (Gamma_1 alternates by ~2.5 rad/s^2), the implicit one converges to g d exactly."""
    dt, j = 0.04, AIRFRAME.jxx
    g, d = 1.0 / j, 0.2  # N m
    for imp, ok in ((True, True), (False, False)):
        obs = FTO(dt, 20.0, 15.0, 2.0, 3.0, implicit=imp)
        rate, m_prev, hist = 0.1, 0.0, []
        for _ in range(250):
            dh = obs.step(rate, m_prev)
            u = -0.5 * rate * j - dh * j  # a damping law with the estimate subtracted
            m_prev = g * u
            rate += dt * (g * (u + d))  # Euler plant, as the bench's
            hist.append(dh)
        tail = hist[-50:]
        swing = max(abs(tail[i + 1] - tail[i]) for i in range(len(tail) - 1))
        if ok:
            assert swing < 1e-6 and tail[-1] == pytest.approx(g * d, rel=1e-4)
        else:
            assert swing > 0.5


@pytest.mark.parametrize("disc", [1, 2])
def test_fxeso_discretisations_converge_on_the_euler_double_integrator(disc):
    """(48) in predictor-corrector (1) and linearly implicit (2) form at 0.04 s on a noise-free
    double integrator (Euler, as the bench's plant) with a slowly varying disturbance: v^ and d^
    converge to the truth (for the implicit form v^ is, as backward Euler makes it, the mean
    velocity over the last interval (x_k - x_k-1)/dt = v_k-1 of the Euler plant)."""
    p = _PAPER
    dt = 0.04
    obs = FXESO(dt, _rho(p, "x"), p["rhobar_x"], p["a_bar"], p["b_bar"], p["l_p"], p["sigmoid_h"],
                delta=p["sigmoid_delta_h"] / p["sigmoid_h"], current=disc)
    x, v, f_prev, v_prev = 0.0, 0.0, 0.0, 0.0
    obs.step(x, 0.0)
    worst_v = worst_d = 0.0
    for k in range(1, 1500):
        t = k * dt
        d = 0.5 * math.sin(0.3 * t)
        v_prev = v
        x, v = x + dt * v, v + dt * (f_prev + d)
        obs.step(x, f_prev)
        f_prev = 0.3 * math.sin(0.5 * t)
        if t > 20.0:
            v_ref = v_prev if disc == 2 else v
            worst_v = max(worst_v, abs(obs.g2 - v_ref))
            worst_d = max(worst_d, abs(obs.g3 - d))
    assert worst_v < 0.01 and worst_d < 0.06, (worst_v, worst_d)  # lag of a varying d


@given(st.floats(-5.0, 5.0), st.floats(0.2, 0.95), st.floats(0.001, 0.5))
def test_fal_is_the_signed_power_outside_its_linear_zone(x, a, delta):
    """Han's fal: [x]^a for |x| > delta, the chord through 0 and (delta, delta^a) inside, so it
    is continuous, odd, and its slope at 0 is delta^(a-1) instead of infinite; delta = 0 is
    [x]^a."""
    assert fal(x, a, 0.0) == spow(x, a)
    if abs(x) > delta:
        assert fal(x, a, delta) == spow(x, a)
    else:
        assert fal(x, a, delta) == pytest.approx(x * delta ** (a - 1.0), rel=1e-12, abs=1e-300)
    assert fal(-x, a, delta) == -fal(x, a, delta)
    assert fal(delta * (1 + 1e-12), a, delta) == pytest.approx(fal(delta, a, delta), rel=1e-9)
    h = 1e-7 * max(abs(x), delta)  # fal_slope is fal's derivative, off the zone's edge
    if abs(abs(x) - delta) > 2 * h:
        fd = (fal(x + h, a, delta) - fal(x - h, a, delta)) / (2 * h)
        assert fal_slope(x, a, delta) == pytest.approx(fd, rel=1e-5)


def _fxeso_on_noisy_double_integrator(fal_delta: float, sigma: float, seed: int = 3):
    """The FXESO (implicit form, 25 Hz) on an Euler double integrator with a slowly varying
    disturbance, its position read with white noise of std sigma; returns the RMS errors of v^
    (against the mean velocity of the last interval, see the test above) and d^ after 20 s."""
    p = _PAPER
    dt = 0.04
    obs = FXESO(dt, _rho(p, "y"), p["rhobar_y"], p["a_bar"], p["b_bar"], p["l_p"], p["sigmoid_h"],
                delta=p["sigmoid_delta_h"] / p["sigmoid_h"], current=2, fal_delta=fal_delta)
    rng = np.random.default_rng(seed)
    x, v, f_prev = 0.0, 0.0, 0.0
    obs.step(x, 0.0)
    ev, ed = [], []
    for k in range(1, 3000):
        t = k * dt
        d = 0.5 * math.sin(0.3 * t)
        v_prev = v
        x, v = x + dt * v, v + dt * (f_prev + d)
        obs.step(x + sigma * rng.standard_normal(), f_prev)
        f_prev = 0.3 * math.sin(0.5 * t)
        if t > 20.0:
            ev.append(obs.g2 - v_prev)
            ed.append(obs.g3 - d)
    return float(np.sqrt(np.mean(np.square(ev)))), float(np.sqrt(np.mean(np.square(ed))))


@pytest.mark.parametrize("rho", [(5.0, 5.0, 5.0), (8.0, 20.0, 4.0)])
def test_fxeso_inside_the_fal_zone_is_the_linear_eso_of_its_poles(rho):
    """Inside fal's linear zone (48) is a linear ESO: the response of d^ to a small disturbance
    step (errors of micrometres, so |l1| << fal_delta and h |l1| << 1) is the step response of
    L3 / (s^3 + L1 s^2 + L2 s + L3) with the polynomial whose roots fxeso_linear_poles gives,
    lightly damped pair included (zeta 0.29 for the paper's equal rho_i)."""
    from scipy import signal

    p = _PAPER
    delta = 0.02
    poles = fxeso_linear_poles(rho, p["a_bar"], delta, p["l_p"], p["sigmoid_h"])
    den = np.real(np.poly(poles))
    dt, d = 2e-4, 1e-3
    obs = FXESO(dt, rho, p["rhobar_x"], p["a_bar"], p["b_bar"], p["l_p"], p["sigmoid_h"],
                delta=p["sigmoid_delta_h"] / p["sigmoid_h"], fal_delta=delta)
    t = np.arange(int(4.0 / dt)) * dt
    dhat = np.empty_like(t)
    for k, tk in enumerate(t):
        obs.step(0.5 * d * tk * tk, 0.0)  # P'' = d from rest, F = 0
        dhat[k] = obs.g3
    _, lin = signal.step(signal.lti([den[3]], den), T=t)
    assert np.max(np.abs(dhat - d * lin)) < 0.03 * d
    zeta = min(-z.real / abs(z) for z in poles)
    if rho == (5.0, 5.0, 5.0):  # the overshoot of d^ is the pair's: 36 %
        assert zeta == pytest.approx(0.29, abs=0.01) and np.max(dhat) > 1.3 * d


def test_fxeso_fal_zone_cuts_noise_and_keeps_the_disturbance_estimate():
    """The printed powers a_i < 1 have an infinite slope at l1 = 0, so 2 cm of position noise is
    amplified most where the innovation is smallest; fal with delta = the noise's std caps it.
    Noise-free, the estimate still converges (to within the lag of a varying d, a little more
    for v^ as the gain near 0 is now finite: 0.012 against 0.006 m/s); with the noise, the d^
    and v^ errors fall by at least a quarter (measured, with its command:
    docs/notebooks/2026-12-17-fcs4-refly.md)."""
    ev0, ed0 = _fxeso_on_noisy_double_integrator(0.02, 0.0)
    assert ev0 < 0.015 and ed0 < 0.06, (ev0, ed0)
    ev_print, ed_print = _fxeso_on_noisy_double_integrator(0.0, 0.02)
    ev_fal, ed_fal = _fxeso_on_noisy_double_integrator(0.02, 0.02)
    assert ed_fal < 0.75 * ed_print, (ed_fal, ed_print)
    assert ev_fal < 0.75 * ev_print, (ev_fal, ev_print)


def _bsitsmc_settles(exact: bool, axis: str, e0=0.05, t_end=120.0, dt=0.001) -> float:
    """BSITSMC alone on the double integrator P'' = F^d with exact velocity and no disturbance,
    from an error of e0: the largest |e| over the last 20 s."""
    p = dict(_PAPER)
    p["dphi1_source"] = 1.0
    if exact:
        p["s2dot_exact"], p["tsm_fal_delta"] = 1.0, 0.02
    law = BSITSMCAxis(dt, p["k1_" + axis], p["k2_" + axis], p)
    x, v, tail = e0, 0.0, 0.0
    for k in range(int(t_end / dt)):
        a = law.update(x, v, 0.0, 0.0)
        x, v = x + dt * v, v + dt * a
        if k * dt > t_end - 20.0:
            tail = max(tail, abs(x))
    return tail


def test_printed_s2dot_leaves_a_limit_cycle_that_the_exact_one_removes():
    """(77) uses (62)'s s2' evaluated on the sliding motion (57) (ERRATA 8). Off (57) that leaves
    e1' = -xi2 e1 - s1 + alpha (k2/k1) |e|^(alpha-1) s2: positive feedback whose gain grows
    without bound as e -> 0, so for x (k2/k1 = 0.6) it cancels xi2 = 1.2 below |e| ~ 1 cm and
    the error never settles. With s2' exact ([e]^alpha through fal, slope bounded) it does."""
    assert _bsitsmc_settles(False, "x") > 1e-3
    assert _bsitsmc_settles(True, "x") < 1e-4
    assert _bsitsmc_settles(True, "y") < 1e-4


def test_exact_s2dot_needs_a_fal_zone():
    p = dict(_PAPER)
    p["s2dot_exact"] = 1.0
    with pytest.raises(ValueError, match="tsm_fal_delta"):
        BSITSMCAxis(0.04, 0.25, 0.15, p)
