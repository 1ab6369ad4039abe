"""The true signals FCS4's observers estimate, from a run's rows: what the report draws under each
estimate. The rows log the plant's true state (positions, velocities and accelerations with z
altitude up, Euler angles, body rates) and the wrench the rotors produced; the observers
estimate against the controller's nominal model (run.json's ``vehicle.firmware_airframe``):

* the FXESO (48): Gamma_2 the velocity, NED; Gamma_3 the lumped disturbance d of P'' = F_p + d,
  with F_p of (47) on the nominal mass: d = P'' - F_p (m/s^2, NED);
* the FTO (22): Gamma_1 = g_eta d_eta of (20), eta'' = f_eta + g_eta (u + d_eta) with (21)'s
  f_eta, g_eta on the nominal inertia: g_eta d_eta = eta'' - f_eta - g_eta u (rad/s^2).

Each acceleration is the mean over the control period that ends at the row, the backward
difference of the logged rates (the plant holds the wrench over the period): what an estimate
at t_k can know. The first row has none (NaN).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

# Each estimate, by its logged name without the fcs_ prefix, -> the column of its true signal.
TRUTH = {**{f"vhat_{a}": f"true_v_{a}_ned" for a in "xyz"},
         **{f"dhat_{a}": f"true_d_{a}_ned" for a in "xyz"},
         **{f"dhat_{a}": f"true_gd_{a}" for a in ("phi", "theta", "psi")}}
NEEDS = ("t", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r", "u_z", "u_phi",
         "u_theta", "u_psi")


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


def _shifted(x: np.ndarray) -> np.ndarray:
    """x of the row before (the interval that ends at the row began there)."""
    out = np.full(x.shape, np.nan)
    out[1:] = x[:-1]
    return out


def signals(cols: Mapping, airframe: Mapping) -> dict[str, np.ndarray]:
    """The true signals of TRUTH's columns from a run's columns and its nominal airframe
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
    """A run's columns with TRUTH's true signals over them, computed when first asked for (a
    figure's worker reads the columns it draws and no other)."""

    def __init__(self, cols: Mapping, airframe: Mapping) -> None:
        self.cols, self.airframe, self._truth = cols, dict(airframe), None

    def _true(self) -> dict:
        if self._truth is None:
            self._truth = signals(self.cols, self.airframe)
        return self._truth

    def __getitem__(self, key: str):
        if key.startswith("true_") and key in TRUTH.values():
            return self._true()[key]
        return self.cols[key]

    def __iter__(self):
        yield from self.cols
        if all(k in self.cols for k in NEEDS):
            yield from TRUTH.values()

    def __len__(self) -> int:
        return sum(1 for _ in self)

    def __contains__(self, key: object) -> bool:
        if key in TRUTH.values():
            return all(k in self.cols for k in NEEDS)
        return key in self.cols
