"""The true signals FCS4's observers and differentiators estimate, from a run's rows: what the
report draws under each estimate. The rows log the plant's true state (positions, velocities and
accelerations with z altitude up, Euler angles, body rates) and the wrench the rotors produced;
the observers estimate against the controller's nominal model (run.json's
``vehicle.firmware_airframe``):

* the FXESO (48): Gamma_2 the velocity, NED; Gamma_3 the lumped disturbance d of P'' = F_p + d,
  with F_p of (47) on the nominal mass: d = P'' - F_p (m/s^2, NED);
* the FTO (22): Gamma_1 = g_eta d_eta of (20), eta'' = f_eta + g_eta (u + d_eta) with (21)'s
  f_eta, g_eta on the nominal inertia: g_eta d_eta = eta'' - f_eta - g_eta u (rad/s^2).

Each acceleration is the mean over the control period that ends at the row, the backward
difference of the logged rates (the plant holds the wrench over the period): what an estimate
at t_k can know. The first row has none (NaN).

The differentiators estimate signals the controller itself makes, logged beside their outputs
(firmware_stub/fcs/fcs4.py's internals), so their truth comes from those fcs_ columns, not from
the plant's state, and needs no airframe:

* the REDBTD (19): z0 -> kappa_d, the (80) angle it is fed (``td_phi_in``, ``td_theta_in``,
  rad); z1, z2 -> its first and second derivatives;
* the SMBF (68): z0 -> phi_1 = s2^d of (67) it is fed (``smbf_x_in`` ..., m/s); z1 -> phi_1'.

z0's truth is the logged input itself. A derivative's truth is the backward difference of the
logged input over the logged t (``backward_difference``): the derivative of the sampled input,
what a filter at t_k given the samples up to t_k can know. It is the derivative at t_k to O(dt):
the first lags it by (dt/2) x'' and the second by dt x''' on a uniform grid. A REDBTD or SMBF
that has converged agrees with it to that order, and noise in the input, which the filter
smooths, is in it as the differences make it (over dt, over dt^2). The truths are drawn at the
row's t, where the implicit forms (td_disc = smbf_disc = 1, every set) put their estimate; the
explicit forms log the state after the step from t_k, an estimate at t_k+1 one period ahead.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

# The observers' estimates -> their true signals from the plant's state (signals()).
PLANT = {**{f"vhat_{a}": f"true_v_{a}_ned" for a in "xyz"},
         **{f"dhat_{a}": f"true_d_{a}_ned" for a in "xyz"},
         **{f"dhat_{a}": f"true_gd_{a}" for a in ("phi", "theta", "psi")}}
NEEDS = ("t", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r", "u_z", "u_phi",
         "u_theta", "u_psi")
# The differentiators' estimates -> (the logged input of their filter, the derivative's order).
FILTERS = {**{f"td_{a}_d{k}": (f"fcs_td_{a}_in", k) for a in ("phi", "theta") for k in range(3)},
           **{f"smbf_{a}_z{k}": (f"fcs_smbf_{a}_in", k) for a in "xyz" for k in range(2)}}
# The derivatives' true columns -> (the input column, the order).
DERIVED = {f"true_{name}": how for name, how in FILTERS.items() if how[1]}
# Each estimate, by its logged name without the fcs_ prefix, -> the column of its true signal
# (z0's is its filter's input column itself).
TRUTH = PLANT | {name: col if k == 0 else f"true_{name}" for name, (col, k) in FILTERS.items()}


def euler_rates(phi, theta, p, q, r) -> tuple:
    """(phi', theta', psi') from body rates FRD: the inverse of ZYX kinematics
    p = phi' - s_theta psi', q = c_phi theta' + s_phi c_theta psi',
    r = -s_phi theta' + c_phi c_theta psi'."""
    cph, sph = np.cos(phi), np.sin(phi)
    dpsi = (sph * q + cph * r) / np.cos(theta)
    return p + np.sin(theta) * dpsi, cph * q - sph * r, dpsi


def _backward(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    out = np.full(x.shape, np.nan)
    out[1:] = np.diff(x) / np.diff(t)
    return out


def backward_difference(x, t, order: int) -> np.ndarray:
    """The ``order``-th (1 or 2) backward difference of the samples x at the times t: the
    ``order``-th derivative of the polynomial through the samples t_k-order .. t_k, from those
    samples alone; NaN on the first ``order`` rows.

    order 1: (x_k - x_k-1) / (t_k - t_k-1) = x'(t_k) - (h/2) x''(t_k) + O(h^2);
    order 2: twice the divided difference x[t_k-2, t_k-1, t_k], on a uniform grid
    (x_k - 2 x_k-1 + x_k-2) / h^2 = x''(t_k) - h x'''(t_k) + O(h^2)."""
    x, t = np.asarray(x, float), np.asarray(t, float)
    if order == 1:
        return _backward(x, t)
    if order != 2:
        raise ValueError("backward_difference: order must be 1 or 2")
    out = np.full(x.shape, np.nan)
    out[2:] = 2.0 * np.diff(_backward(x, t)[1:]) / (t[2:] - t[:-2])
    return out


def _shifted(x: np.ndarray) -> np.ndarray:
    """x of the row before (the interval that ends at the row began there)."""
    out = np.full(x.shape, np.nan)
    out[1:] = x[:-1]
    return out


def signals(cols: Mapping, airframe: Mapping) -> dict[str, np.ndarray]:
    """The true signals of PLANT's columns from a run's columns and its nominal airframe
    (mass, jxx, jyy, jzz, g)."""
    c = {k: np.asarray(cols[k], float) for k in NEEDS}
    t = c["t"]
    m, g = airframe["mass"], airframe["g"]
    jxx, jyy, jzz = airframe["jxx"], airframe["jyy"], airframe["jzz"]
    v = {"x": c["vx"], "y": c["vy"], "z": -c["vz"]}  # NED
    phi, th, psi = (_shifted(c[k]) for k in ("phi", "theta", "psi"))
    uz = _shifted(c["u_z"]) / m
    cph, sph, cth, sth, cps, sps = (np.cos(phi), np.sin(phi), np.cos(th), np.sin(th),
                                    np.cos(psi), np.sin(psi))
    # (47): F_p = -(u_z/m) R(eta) e3 + g e3, over the period that ends at the row
    fp = {"x": -uz * (cph * sth * cps + sph * sps), "y": -uz * (cph * sth * sps - sph * cps),
          "z": -uz * cph * cth + g}
    out = {f"true_v_{a}_ned": v[a] for a in "xyz"}
    out |= {f"true_d_{a}_ned": _backward(v[a], t) - fp[a] for a in "xyz"}
    rates = euler_rates(c["phi"], c["theta"], c["p"], c["q"], c["r"])
    dphi, dth, dpsi = (_shifted(x) for x in rates)
    # (21) with the nominal inertia, at the start of the period
    f = {"phi": (jyy - jzz) / jxx * dth * dpsi, "theta": (jzz - jxx) / jyy * dphi * dpsi,
         "psi": (jxx - jyy) / jzz * dphi * dth}
    gu = {"phi": _shifted(c["u_phi"]) / jxx, "theta": _shifted(c["u_theta"]) / jyy,
          "psi": _shifted(c["u_psi"]) / jzz}
    for a, rate in zip(("phi", "theta", "psi"), rates):
        out[f"true_gd_{a}"] = _backward(rate, t) - f[a] - gu[a]
    return out


class WithTruth(Mapping):
    """A run's columns with TRUTH's true signals over them, each computed when first asked for
    (a figure's worker reads the columns it draws and no other): the observers' from the plant's
    state and the nominal airframe (none without one), the differentiators' from their filter's
    input column."""

    def __init__(self, cols: Mapping, airframe: Mapping | None) -> None:
        self.cols = cols
        self.airframe = dict(airframe) if airframe else None
        self._plant, self._derived = None, {}

    def _has_plant(self) -> bool:
        return self.airframe is not None and all(k in self.cols for k in NEEDS)

    def _has_input(self, key: str) -> bool:
        return DERIVED[key][0] in self.cols and "t" in self.cols

    def __getitem__(self, key: str):
        if key in DERIVED and self._has_input(key):
            if key not in self._derived:
                col, order = DERIVED[key]
                self._derived[key] = backward_difference(self.cols[col], self.cols["t"], order)
            return self._derived[key]
        if key in PLANT.values() and self._has_plant():
            if self._plant is None:
                self._plant = signals(self.cols, self.airframe)
            return self._plant[key]
        return self.cols[key]

    def __iter__(self):
        yield from self.cols
        if self._has_plant():
            yield from dict.fromkeys(PLANT.values())
        yield from (k for k in DERIVED if self._has_input(k))

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def __contains__(self, key: object) -> bool:
        if key in DERIVED:
            return self._has_input(key)
        if key in PLANT.values():
            return self._has_plant()
        return key in self.cols
