"""§4.2's gains in nominal flight (issue 17, point 1; the notebook 2026-12-17-fcs4-paper-gains).

Each expected value comes from the second implementation in fcs4_paper_oracle.py (written from
the paper) or from the equation a block solves:

* firmware_stub's FCS4 in the paper's explicit readings computes, block by block, what the second
  implementation computes from the same inputs;
* the bench (link, estimator, FCS4, mixer, plant) flies what the second implementation flies on
  its own plant once positions are rounded as HIL_GPS rounds them (1e-7 deg, mm), and not without
  the rounding: the rounding is what separates the bench's nominal flight from an exact one;
* the linearly implicit FXESO step solves its innovation equation at every size of innovation
  (one Newton step in l left those below about 0.1 mm at 25 Hz uncorrected, which lost §4.2's
  gains in nominal flight even with exact positions).
"""

from __future__ import annotations

import math

import fcs4_paper_oracle as oracle
import numpy as np
import pytest

from firmware_stub.fcs.fcs4 import TSMBAADC
from firmware_stub.observers import FXESO, sgmf
from firmware_stub.scalar import fal
from firmware_stub.signals import Setpoint, StateEstimate, Wrench
from pil_bench.bench import RunOptions, run
from pil_bench.recorder import read_steps
from pil_bench.scenario import load_scenario

# The paper's readings of the discrete-time law (ERRATA 13, "The step size"): every block by
# explicit Euler, the commanded u_k-1 into the observers, eta'' by the backward difference of the
# gyro, eta_d the REDBTD's z0, REDBTD L = 10, sigmoid (49) h = 50 with delta = 1/h.
EXPLICIT_READINGS = {"fto_disc": 0.0, "td_disc": 0.0, "smbf_disc": 0.0, "eso_disc": 0.0,
                     "reach_disc": 0.0, "observer_input": 1.0, "eta_ddot_source": 1.0,
                     "td_L": 10.0, "sigmoid_h": 50.0, "sigmoid_delta_h": 1.0,
                     "att_ref_source": 0.0}


def _oracle(dt: float) -> oracle.PaperFCS4:
    """The second implementation in the bench's timing of the explicit blocks: REDBTD and SMBF
    stepped with the newest sample, (33) with the u_r of (32)'s step just taken."""
    return oracle.PaperFCS4(dt, ur_in_u="after", lead=True)


def test_explicit_readings_compute_what_the_second_implementation_computes():
    """A 100 s nominal flight of the second implementation at 50 Hz, its inputs replayed into
    firmware_stub's TSMBAADC: the wrench and every logged internal agree at every step
    (observers, REDBTD, SMBF, surfaces, (80))."""
    dt = 1.0 / 50.0
    inputs = []
    flown = _oracle(dt)

    def recording(*a):
        inputs.append(a)
        return flown.update(*a)

    oracle.fly(recording, 50.0, 100.0, quantise=True)
    assert len(inputs) == 5000
    ref = _oracle(dt)
    fcs = TSMBAADC(oracle.firmware_controller(dt).fcs.airframe, dt, "paper", EXPLICIT_READINGS)
    names = fcs.internals
    est, sp, w = StateEstimate(), Setpoint(), Wrench()
    iv = [0.0] * len(names)
    worst = {}
    for pos, eta, rate, rp, rv, ra, psi_d in inputs:
        u = ref.update(pos, eta, rate, rp, rv, ra, psi_d)
        est.x, est.y, est.z = pos
        est.phi, est.theta, est.psi = eta
        est.phi_dot, est.theta_dot, est.psi_dot = rate
        sp.x, sp.y, sp.z = rp
        sp.vx, sp.vy, sp.vz = rv
        sp.ax, sp.ay, sp.az = ra
        sp.yaw = psi_d
        fcs.update(est, sp, w)
        fcs.allocated([w.u_z, w.u_phi, w.u_theta, w.u_psi])
        fcs.internal_values(iv)
        log = ref.log
        pairs = {"u": (u, (w.u_z, w.u_phi, w.u_theta, w.u_psi)),
                 "phi_d, theta_d (80)": ((log["phi_d"], log["theta_d"]),
                                         (fcs.phi_d_raw, fcs.theta_d_raw))}
        for i, a in enumerate("xyz"):
            pairs[f"FXESO {a}"] = ((log["vhat"][i], log["dhat_p"][i]),
                                   (iv[names.index("vhat_" + a)], iv[names.index("dhat_" + a)]))
            pairs[f"SMBF, s1 {a}"] = ((log["dphi1"][i], log["s1"][i]),
                                      (iv[names.index(f"smbf_{a}_z1")], iv[names.index("s1_" + a)]))
        for i, a in enumerate(("phi", "theta", "psi")):
            pairs[f"FTO, s {a}"] = ((log["dhat_eta"][i], log["s_eta"][i]),
                                    (iv[names.index("dhat_" + a)], iv[names.index("s_" + a)]))
        for a in ("phi", "theta"):
            pairs[f"REDBTD {a}"] = (log["td_" + a],
                                    tuple(iv[names.index(f"td_{a}_d{m}")] for m in range(3)))
        for key, (x, y) in pairs.items():
            d = max(abs(p - q) / max(1.0, abs(q)) for p, q in zip(x, y))
            worst[key] = max(worst.get(key, 0.0), d)
    assert all(d < 1e-7 for d in worst.values()), worst


def test_the_bench_flies_the_second_implementation_with_hil_gps_rounding(tmp_path):
    """Nominal scenario 2 at 50 Hz in the explicit readings: the bench's true positions stay
    within 0.1 mm of the second implementation's on its own plant with positions rounded as
    HIL_GPS rounds them, for 6 s (then the loop's sensitivity to rounding amplifies the last
    float32 digits); with exact positions the two part by centimetres within those 6 s."""
    rate, duration = 50.0, 6.0
    r = run(load_scenario("scenario2").nominal(),
            RunOptions(controller="fcs4", param_set="paper", rate=rate, duration=duration,
                       params=EXPLICIT_READINGS, out=tmp_path, internals=False))
    assert r.status == "completed", r.reason
    s = read_steps(r.run_dir)
    bench = np.stack([s["x"], s["y"], -s["z"]], axis=1)  # logged z is altitude up
    parted = {}
    for rounded in (True, False):
        _, pos, _, status = oracle.fly(_oracle(1.0 / rate).update, rate, duration,
                                       quantise=rounded)
        assert status == "completed"
        parted[rounded] = float(np.max(np.abs(pos - bench)))
    assert parted[True] < 1e-4 and parted[False] > 1e-2, parted


def _implicit_error(o: FXESO, r: float) -> float:
    """One linearly implicit step from rest with the predicted innovation r, against the same
    step with l solved here by bisection (C_i written here from (48)-(49)): the largest relative
    error of Gamma_1, Gamma_2, Gamma_3 after it."""
    dt, d = o.dt, o.fal_delta

    def c(x: float) -> tuple[float, float, float]:
        return (o.r1 * fal(x, o.a1, d) + o.rb1 * x ** o.b1,
                o.r2 * fal(x, o.a2, d) + o.rb2 * x ** o.b2,
                o.r3 * fal(x, o.a3, d) + o.rb3 * x ** o.b3 + o.lp * sgmf(x, o.h, o.delta))

    lo, hi = 0.0, r  # l + dt C1 + dt^2 C2 + dt^3 C3 = r, increasing in l
    for _ in range(2000):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        c1, c2, c3 = c(mid)
        if mid + dt * c1 + dt * dt * c2 + dt ** 3 * c3 > r:
            hi = mid
        else:
            lo = mid
    c1, c2, c3 = c(hi)
    g3 = dt * c3
    g2 = dt * (g3 + c2)
    g1 = dt * (g2 + c1)
    o.reset()
    o.step(0.0, 0.0)
    o.step(r, 0.0)  # Gamma = 0 and F = 0: the prediction is 0, the innovation r
    return max(abs(o.g1 - g1) / g1, abs(o.g2 - g2) / g2, abs(o.g3 - g3) / g3)


@pytest.mark.parametrize("dt", [0.04, 0.02])
@pytest.mark.parametrize("fal_delta", [0.0, 0.02])
@pytest.mark.parametrize("delta_h", [1.0, 6.0])
def test_linearly_implicit_fxeso_solves_its_innovation_equation(dt, fal_delta, delta_h):
    """The step is the linearly implicit Euler step, l + dt C1(l) + dt^2 C2(l) + dt^3 C3(l) = r
    solved, for innovations from 1 nm to 1 m, with the printed powers and with fal's zone,
    either (49) (one Newton step in l left Gamma unchanged below about 0.1 mm at 25 Hz)."""
    for rho, rhobar, h in (((5.0, 5.0, 5.0), 5.0, 20.0), ((5.7, 11.0, 4.7), 12.0, 50.0)):
        o = FXESO(dt, rho, rhobar, 0.74, 1.2, 5.0, h, delta=delta_h / h, current=2,
                  fal_delta=fal_delta)
        bad = {r: err for r in (m * 10.0 ** e for e in range(-9, 1) for m in (1.0, 3.0))
               if r <= 1.0 and (err := _implicit_error(o, r)) > 1e-7}
        assert not bad, bad


def test_papers_gains_fly_nominal_scenario2_at_25hz_as_at_50hz_with_exact_positions():
    """With exact positions the step is not what loses §4.2's gains: firmware_stub's FCS4
    (`paper`, its default discretisations) flies nominal scenario 2 at 25 Hz with x and y ISE
    within twice its own at 50 Hz (a finer step of the same law)."""
    ise = {}
    for rate in (25.0, 50.0):
        t, pos, refs, status = oracle.fly(oracle.firmware_controller(1.0 / rate), rate, 100.0)
        assert status == "completed", (rate, status)
        ise[rate] = oracle.ise(t, pos, refs)
    assert all(ise[25.0][i] < 2.0 * ise[50.0][i] for i in (0, 1)), ise
    assert math.isfinite(ise[25.0][2])
