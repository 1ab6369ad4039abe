"""FCS 2 (ANFTSMC) and FCS 3 (IBSMC) against their own equations (docs/fcs2_fcs3.md).

The plants here are written in the test, from the paper's model (10)-(11) and the attitude model
(20), so these tests do not depend on pil_bench.
"""

from __future__ import annotations

import math

import pytest

from firmware_stub.airframe import Airframe
from firmware_stub.attitude_reference import thrust_and_attitude
from firmware_stub.fcs import lookup
from firmware_stub.fcs.fcs2_anftsmc import ANFTSMC
from firmware_stub.fcs.fcs3_ibsmc import IBSMC
from firmware_stub.signals import Setpoint, StateEstimate, Wrench

AF = Airframe(mass=1.72, arm=0.225, jxx=0.0232, jyy=0.0249, jzz=0.0342, g=9.81,
              ct=1.1525e-5, cd=5.7625e-7, omega_max=1100.0)


def test_registry_names_both():
    assert lookup("fcs2") is ANFTSMC
    assert lookup("fcs3") is IBSMC


def attitude_run(fcs, T, h_plant, ref, jscale=1.5, dist=0.5, log=None):
    """Model (20)-(21) with J scaled by `jscale` and the sinusoidal torques of (83), integrated by
    Euler at h_plant (a divisor of the controller's dt); the controller runs at its own dt."""
    est = StateEstimate()
    out = Wrench()
    J = (AF.jxx * jscale, AF.jyy * jscale, AF.jzz * jscale)
    x = [0.2, -0.15, 0.3, 0.0, 0.0, 0.0]  # phi, theta, psi, and their rates
    n_sub = int(round(fcs.dt / h_plant))
    t = 0.0
    for k in range(int(round(T / fcs.dt))):
        est.phi, est.theta, est.psi, est.phi_dot, est.theta_dot, est.psi_dot = x
        r = ref(t)
        fcs.attitude(est, r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], out)
        if log is not None:
            log(k, t, x, out)
        for _ in range(n_sub):
            p, q, s = x[3], x[4], x[5]
            d0 = dist * math.cos(0.4 * t)
            d1 = dist * math.sin(0.5 * t)
            d2 = dist * math.sin(0.7 * t)
            a0 = ((J[1] - J[2]) * q * s + out.u_phi + d0) / J[0]
            a1 = ((J[2] - J[0]) * p * s + out.u_theta + d1) / J[1]
            a2 = ((J[0] - J[1]) * p * q + out.u_psi + d2) / J[2]
            x = [x[0] + h_plant * p, x[1] + h_plant * q, x[2] + h_plant * s,
                 p + h_plant * a0, q + h_plant * a1, s + h_plant * a2]
            t += h_plant
    return x


def sine_ref(t):
    w = 1.0
    a = 0.1
    return (a * math.sin(w * t), -a * math.sin(w * t), 0.0,
            a * w * math.cos(w * t), -a * w * math.cos(w * t), 0.0,
            -a * w * w * math.sin(w * t), a * w * w * math.sin(w * t), 0.0)


@pytest.mark.parametrize("cls", [ANFTSMC, IBSMC])
def test_sliding_variable_reaches_zero_and_stays_in_band(cls):
    """Fine control step (1 kHz) and plant step (0.25 ms): the sliding variables of all three axes
    start far from zero, reach a small band and stay there despite J + 50 % and the 0.5 N m torques
    of (83) -- when the switching gain meets the theory's condition K > sup|d| (IBSMC: the "bound"
    set; ANFTSMC: the fixed part h of its gain raised to the same bound). The default sets use a
    smaller switching gain (docs/fcs2_fcs3.md) and only reach a band."""
    if cls is IBSMC:
        fcs = cls(AF, 0.001, "bound")
    else:
        # the source's sign(sigma) (the default set's 0.2 boundary layer only reaches |sigma| < 0.2)
        fcs = cls(AF, 0.001, overrides={"rp_h": 22.0, "yaw_h": 15.0, "rp_bl": 0.0, "yaw_bl": 0.0})
    sig = []

    def log(k, t, x, out):
        sig.append((t, max(abs(fcs.sigma[i]) if cls is ANFTSMC else abs(fcs.s[i])
                           for i in (3, 4, 5))))

    attitude_run(fcs, 6.0, 0.00025, sine_ref, log=log)
    assert sig[0][1] > 0.2                      # starts off the surface
    late = [v for t, v in sig if t > 2.0]
    band = 0.05
    assert max(late) < band, max(late)


def test_anftsmc_adaptive_gain_grows_while_sigma_large_and_is_bounded():
    fcs = ANFTSMC(AF, 0.001)
    i = fcs.PHI
    k0 = fcs.K[i]
    hist = []

    def log(k, t, x, out):
        hist.append((t, abs(fcs.sigma[i]), fcs.a0[i], fcs.a1[i], fcs.a2[i]))

    attitude_run(fcs, 4.0, 0.00025, sine_ref, log=log)
    # While |sigma| is outside the dead zone the gains do not decrease and a0 strictly grows.
    grew = False
    for (_, s0, a00, _, _), (_, _, a01, _, _) in zip(hist, hist[1:]):
        assert a01 >= a00
        if s0 > fcs.sigma_dz[i] and a01 > a00:
            grew = True
        if s0 <= fcs.sigma_dz[i]:
            assert a01 == a00       # dead zone: no adaptation
    assert grew
    assert hist[-1][2] > 0.0 and fcs.K[i] >= k0
    # Bounded: drive sigma large for a long time (a constant unreachable reference) -> a_i <= a_max.
    fcs2 = ANFTSMC(AF, 0.04, overrides={"rp_a_max": 3.0})
    est = StateEstimate()
    out = Wrench()
    for _ in range(5000):
        est.phi, est.phi_dot = 0.5, 1.0   # frozen state: sigma stays large
        fcs2.attitude(est, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, out)
    assert fcs2.a0[i] == pytest.approx(3.0) and fcs2.a1[i] <= 3.0 and fcs2.a2[i] <= 3.0
    assert math.isfinite(out.u_phi)


def test_ibsmc_has_discontinuous_switching_term():
    """Two states a hair apart on either side of s = 0 give torques that differ by 2 k1 J: the
    sign() term of the reaching law, not a continuous approximation."""
    fcs = IBSMC(AF, 0.04)
    k1 = fcs.k1[fcs.PHI]
    assert k1 > 0.0
    est = StateEstimate()
    out = Wrench()
    u = []
    for ds in (+1e-9, -1e-9):
        fcs.reset()
        # e1 = 0, chi = 0, so s = e1' = phi_d' - phi'
        est.phi, est.phi_dot = 0.0, -ds
        fcs.attitude(est, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, out)
        assert fcs.s[fcs.PHI] == pytest.approx(ds, abs=1e-12)
        assert fcs.u_sw[fcs.PHI] == pytest.approx(k1 * math.copysign(1.0, ds))
        u.append(out.u_phi)
    assert u[0] - u[1] == pytest.approx(2.0 * k1 * AF.jxx, rel=1e-6)
    # In closed loop at 25 Hz the switching part flips sign with s, step after step.
    fcs = IBSMC(AF, 0.04)
    flips = []

    def log(k, t, x, out):
        if t > 2.0:
            flips.append(fcs.u_sw[fcs.PHI])

    attitude_run(fcs, 6.0, 0.001, lambda t: (0.0,) * 9, log=log)
    changes = sum(1 for a, b in zip(flips, flips[1:]) if a * b < 0.0)
    assert changes > 0.1 * len(flips)     # chattering: the sign term switches often
    assert all(abs(v) == pytest.approx(k1) for v in flips if v != 0.0)


def test_thrust_and_attitude_eq80():
    out = [0.0, 0.0, 0.0]
    m, g = AF.mass, AF.g
    thrust_and_attitude(0.0, 0.0, 0.0, 0.3, m, g, math.radians(35.0), 2.0, 100.0, out)
    assert out == pytest.approx([m * g, 0.0, 0.0])
    # A forward (north) acceleration with yaw 0 pitches the nose down (theta < 0, FRD).
    thrust_and_attitude(1.0, 0.0, 0.0, 0.0, m, g, math.radians(35.0), 2.0, 100.0, out)
    assert out[2] == pytest.approx(math.atan(-1.0 / g)) and out[1] == pytest.approx(0.0)
    # East acceleration rolls right (phi > 0); the resultant thrust vector reproduces (ax, ay, az).
    ax, ay, az = 0.7, 1.1, -0.8
    thrust_and_attitude(ax, ay, az, 0.4, m, g, math.radians(35.0), 2.0, 100.0, out)
    uz, ph, th = out
    ps = 0.4
    fx = -(math.cos(ph) * math.sin(th) * math.cos(ps) + math.sin(ph) * math.sin(ps)) * uz / m
    fy = -(math.cos(ph) * math.sin(th) * math.sin(ps) - math.sin(ph) * math.cos(ps)) * uz / m
    fz = -math.cos(ph) * math.cos(th) * uz / m + g
    assert (fx, fy, fz) == pytest.approx((ax, ay, az), abs=1e-9)
    # Guards: a huge sideways demand is tilt-limited; a free-fall demand keeps u_z > 0.
    thrust_and_attitude(100.0, 0.0, 0.0, 0.0, m, g, math.radians(35.0), 2.0, 1e3, out)
    assert abs(out[2]) == pytest.approx(math.radians(35.0))
    thrust_and_attitude(0.0, 0.0, 50.0, 0.0, m, g, math.radians(35.0), 2.0, 1e3, out)
    assert out[0] == pytest.approx(2.0 * m)


def fly(cls, rate, T=25.0, param_set=None):
    """Hover at 3 m, a 2 m step north-east at 8 s, with +30 % mass, +50 % J, the torques of (83)
    from 12 s, a 1 N gust on x and y, and physical drag. Model (10)-(11), NED, Euler at 1 ms."""
    dt = 1.0 / rate
    fcs = cls(AF, dt, param_set)
    m = AF.mass * 1.3
    J = (AF.jxx * 1.5, AF.jyy * 1.5, AF.jzz * 1.5)
    s = [0.0, 0.0, -3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    est, sp, out = StateEstimate(), Setpoint(), Wrench()
    sp.z = -3.0
    h = 0.001
    n_sub = int(round(dt / h))
    errs = []
    t = 0.0
    for _ in range(int(T * rate)):
        if t >= 8.0:
            sp.x, sp.y = 2.0, 2.0
        (est.x, est.y, est.z, est.vx, est.vy, est.vz, est.phi, est.theta, est.psi,
         est.phi_dot, est.theta_dot, est.psi_dot) = s
        fcs.update(est, sp, out)
        uz = min(max(out.u_z, 0.0), 4.0 * AF.rotor_thrust_max)
        for _ in range(n_sub):
            x, y, z, vx, vy, vz, ph, th, ps, p, q, r = s
            on = t >= 12.0
            gust = 1.0 if on else 0.0
            cph, sph, cth, sth = math.cos(ph), math.sin(ph), math.cos(th), math.sin(th)
            cps, sps = math.cos(ps), math.sin(ps)
            ax = (-(cph * sth * cps + sph * sps) * uz - 0.1 * vx + gust) / m
            ay = (-(cph * sth * sps - sph * cps) * uz - 0.1 * vy + gust) / m
            az = (-(cph * cth) * uz - 0.1 * vz) / m + AF.g
            d = (0.5 * math.cos(0.4 * t), 0.5 * math.sin(0.5 * t), 0.5 * math.sin(0.7 * t)) \
                if on else (0.0, 0.0, 0.0)
            pp = ((J[1] - J[2]) * q * r + out.u_phi + d[0]) / J[0]
            qq = ((J[2] - J[0]) * p * r + out.u_theta + d[1]) / J[1]
            rr = ((J[0] - J[1]) * p * q + out.u_psi + d[2]) / J[2]
            s = [x + h * vx, y + h * vy, z + h * vz, vx + h * ax, vy + h * ay, vz + h * az,
                 ph + h * p, th + h * q, ps + h * r, p + h * pp, q + h * qq, r + h * rr]
            t += h
        assert all(math.isfinite(v) for v in s)
        errs.append((t, s[0] - sp.x, s[1] - sp.y, s[2] - sp.z, s[8]))
    return errs


@pytest.mark.parametrize("cls", [ANFTSMC, IBSMC])
@pytest.mark.parametrize("rate", [25.0, 50.0])
def test_hover_and_step(cls, rate):
    errs = fly(cls, rate)
    # Hover before the step: within 0.15 m on every axis (ANFTSMC has no integral: the +30 % mass
    # is held by its switching gain inside a 0.05 m boundary layer).
    hover = [e for e in errs if 4.0 < e[0] < 8.0]
    assert max(max(abs(e[1]), abs(e[2]), abs(e[3])) for e in hover) < 0.15
    # The 2 m step is reached: within 0.25 m 5 s after it, also under the torques and gust.
    late = [e for e in errs if e[0] > 13.0]
    assert max(max(abs(e[1]), abs(e[2]), abs(e[3])) for e in late) < 0.25


def test_update_allocates_no_new_state():
    """update() only rewrites the state lists made in __init__ (firmware: static arrays)."""
    for cls in (ANFTSMC, IBSMC):
        fcs = cls(AF, 0.04)
        ids = {k: id(v) for k, v in vars(fcs).items() if isinstance(v, list)}
        est, sp, out = StateEstimate(), Setpoint(), Wrench()
        sp.z = -1.0
        for _ in range(10):
            assert fcs.update(est, sp, out) is out
        assert {k: id(v) for k, v in vars(fcs).items() if isinstance(v, list)} == ids
        vals = [0.0] * len(cls.internals)
        fcs.internal_values(vals)
        assert all(math.isfinite(v) for v in vals)


@pytest.mark.parametrize("controller,pset,bound", [
    ("fcs1", None, 0.2), ("fcs2", None, 0.2), ("fcs3", None, 0.2), ("fcs4", None, 0.2),
    ("fcs2", "matched", 0.2), ("fcs3", "matched", 0.2), ("fcs4", "matched", 0.2)])
def test_every_default_set_flies_both_nominal_scenarios(tmp_path, controller, pset, bound):
    """A set tuned only on the disturbed flights can be lost without them (FCS2 with the source's
    sign() in its attitude loop was, in nominal scenario 2): each default set, and the matched
    ones, flies both scenarios with every disturbance, uncertainty and sensor error off, within
    ``bound`` m^2 s."""
    from pil_bench.bench import RunOptions, run
    from pil_bench.scenario import load_scenario

    for name in ("scenario1", "scenario2"):
        r = run(load_scenario(name).nominal(), RunOptions(controller=controller, param_set=pset,
                                                          out=tmp_path, internals=False))
        assert r.status == "completed", (name, r.reason)
        assert r.metrics["ise"]["x"] < bound and r.metrics["ise"]["y"] < bound, (name, r.metrics)
