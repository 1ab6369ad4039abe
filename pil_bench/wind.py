"""Mean wind plus Dryden gusts, MIL-F-8785C low-altitude form (docs/disturbances.md, "## Wind").

The gusts are the outputs of the standard's shaping filters driven by continuous white noise. Each
filter is sampled exactly: the discrete state transition is the matrix exponential and the
discrete process-noise covariance its integral, both in closed form for the standard's first- and
second-order filters, so the sampled gusts are samples of the continuous process and their
variance and spectrum do not depend on the step size.

Units: the standard's altitude formulas are in feet; everything in and out of this module is SI.
Frames: gusts u (along the horizontal direction the mean wind blows to), v (90 deg to the right of
u, seen from above), w (down) are computed in the mean-wind frame and returned in NED.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .errors import ConfigError
from .schema import TIME_S, Field, check_field

FT = 0.3048  # m per ft; the standard's scale lengths and altitudes are in feet.

# MIL-F-8785C's low-altitude turbulence model holds up to 1000 ft. Its forms make L_w = h and
# so the w filter's bandwidth unbounded as h -> 0: below 10 ft the turbulence is that of 10 ft.
H_TURB_MIN_FT = 10.0
H_TURB_MAX_FT = 1000.0
# MIL-F-8785C's logarithmic wind-shear profile is stated for 3 ft < h < 1000 ft.
H_SHEAR_MIN_FT = 3.0
H_SHEAR_MAX_FT = 1000.0
Z0_FT = 0.15  # MIL-F-8785C surface roughness for Category C (terminal) flight phases
H20_FT = 20.0  # reference height of W20 and of the mean wind speed.

# The filters change with altitude: they are sampled at construction for altitude bands 2 % wide
# (234 from 10 to 1000 ft, in one batch: a few tens of ms), so a step only looks one up. The time
# constants L/V in a band are within 1 % of the band's, a 1 % shift of the spectrum's corner, far
# inside the spread of measured scale lengths. sigma and the mean wind are not quantised.
ALT_BAND = math.log(1.02)

NOISE_PER_CALL = 5  # u: 1, v: 2, w: 2 (a sampled second-order filter needs a 2-D noise)
NOISE_BLOCK_CALLS = 1024

SQRT3 = math.sqrt(3.0)

# The Dryden shaping filters of MIL-F-8785C (not MIL-HDBK-1797's L_w = h/2 variant), written for
# white noise of unit intensity (the standard's sqrt(1/pi) factors belong to a noise of
# intensity pi), with T = L/V:
#   H_u(s) = sigma_u * sqrt(2 L_u/V) / (1 + (L_u/V) s)
#   H_v(s) = sigma_v * sqrt(L_v/V) * (1 + sqrt(3) (L_v/V) s) / (1 + (L_v/V) s)^2, H_w alike,
# i.e. sigma * sqrt(T) * H0(sT) with H0 fixed: 1 unit of variance when sigma = 1.
# In a state-space form x' = (A0/T) x + (B0/sqrt(T)) n the stationary state covariance solves
# A0 P + P A0^T + B0 B0^T = 0 whatever T is, so switching T with altitude leaves the state in its
# stationary distribution; sigma multiplies the output. These matrices define the filters; the
# code samples them in closed form (_sampled_u, _sampled_vw), which tests/test_wind.py checks
# against Van Loan's method on them.
A0_U = np.array([[-1.0]])
B0_U = np.array([[math.sqrt(2.0)]])
# Controllable canonical form of (1 + sqrt(3) s) / (s + 1)^2; output y = x1 + sqrt(3) x2.
A0_VW = np.array([[0.0, 1.0], [-1.0, -2.0]])
B0_VW = np.array([[0.0], [1.0]])

# The keys of the scenario's [wind] table (docs/scenarios.md is generated from them). The required
# ones are required only when the wind is on; every value given is checked, on or off.
FIELDS = {
    "enabled": Field("bool", default=True, doc=(
        "false: no wind (the other keys are still checked). A scenario without a [wind] table "
        "has none.")),
    "w20": Field("float", minimum=0.0, maximum=100.0, unit="m/s", doc=(
        "W20, the wind speed at 20 ft (6.1 m) that sets the turbulence intensities: "
        "sigma_w = 0.1 W20.")),
    "mean_speed": Field("float", minimum=0.0, maximum=100.0, unit="m/s",
                        doc="Mean wind at 20 ft (6.1 m), with the standard's logarithmic profile."),
    "mean_from_deg": Field("float", minimum=0.0, maximum=360.0, unit="deg", doc=(
        "Direction the mean wind blows from, clockwise from north (270: a west wind).")),
    "t_on": Field("float", minimum=0.0, maximum=TIME_S, unit="s",
                  doc="Switch-on time; before it the wind is exactly zero."),
    "ramp": Field("float", default=0.0, minimum=0.0, maximum=TIME_S, unit="s",
                  doc="0: a step at t_on; else a linear ramp over this time."),
    "v_min": Field("float", default=1.0, positive=True, maximum=100.0, unit="m/s",
                   doc="Floor on the speed that carries the frozen turbulence past the vehicle."),
    "gusts": Field("bool", default=True, doc="false: the mean wind only."),
}
REQUIRED = tuple(key for key, f in FIELDS.items() if f.required)


def _checked(key: str, value):
    return check_field(f"wind.{key}", value, FIELDS[key])


def _turbulence_h_ft(altitude_m: float) -> float:
    return min(max(altitude_m / FT, H_TURB_MIN_FT), H_TURB_MAX_FT)


def _sigma_u_over_sigma_w(h_ft: float) -> float:
    # sigma_u/sigma_w = sigma_v/sigma_w = 1/(0.177 + 0.000823 h)^0.4, h in ft (MIL-F-8785C).
    return (0.177 + 0.000823 * h_ft) ** -0.4


def _gamma_p3(x: np.ndarray) -> np.ndarray:
    """P(3, x) = 1 - e^-x (1 + x + x^2/2), the regularized lower incomplete gamma function, for
    x >= 0. Below x = 4 the subtraction would cancel (P ~ x^3/6 for small x), so there it is its
    series e^-x x^3/3! sum_m x^m 3!/(3+m)!: 40 terms leave less than 1e-28 of it."""
    p = np.empty_like(x)
    small = x < 4.0
    xs, xl = x[small], x[~small]
    term = tail = np.ones_like(xs)
    for m in range(1, 41):
        term = term * xs / (3 + m)
        tail = tail + term
    p[small] = np.exp(-xs) * xs**3 / 6.0 * tail
    p[~small] = 1.0 - np.exp(-xl) * (1.0 + xl + xl * xl / 2.0)
    return p


def _sampled_u(r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact sampling of x' = -x/T + sqrt(2/T) n (A0_U, B0_U) over dt = r T, for each r of a
    batch: Phi = e^-r and chol(Qd) = sqrt(1 - e^-2r) (docs/disturbances.md)."""
    return np.exp(-r), np.sqrt(-np.expm1(-2.0 * r))


def _sampled_vw(r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact sampling of x' = (A0_VW/T) x + (B0_VW/sqrt T) n over dt = r T, for each r of a
    batch: Phi[k] and the lower Cholesky factor of Qd[k], in closed form (docs/disturbances.md).

    A0_VW = -I + N with N^2 = 0 (the double pole at -1), so e^{A0 s} = e^-s (I + N s) and
    e^{A0 s} B0 = e^-s (s, 1 - s). Qd = int_0^r e^-2s (s, 1 - s)(s, 1 - s)^T ds, each entry a
    sum of I_k = int_0^r s^k e^-2s ds = k!/2^(k+1) P(k+1, 2r), written with
    P(k, x) - P(k+1, x) = e^-x x^k/k! so that no entry is a difference of near-equal terms."""
    e, x = np.exp(-r), 2.0 * r
    phi = np.empty((r.size, 2, 2))
    phi[:, 0, 0] = e * (1.0 + r)
    phi[:, 0, 1] = e * r
    phi[:, 1, 0] = -e * r
    phi[:, 1, 1] = e * (1.0 - r)
    i2 = _gamma_p3(x) / 4.0
    qd = np.empty((r.size, 2, 2))
    qd[:, 0, 0] = i2                                 # I2
    qd[:, 0, 1] = qd[:, 1, 0] = e * e * r * r / 2.0  # I1 - I2
    qd[:, 1, 1] = e * e * r + i2                     # I0 - 2 I1 + I2
    return phi, np.linalg.cholesky(qd)


class DrydenWind:
    """Wind velocity in NED at each control step; owns its random stream."""

    def __init__(self, *, w20: float, mean_speed: float, mean_from_deg: float, t_on: float,
                 dt: float, rng: np.random.Generator, v_min: float = FIELDS["v_min"].default,
                 ramp: float = FIELDS["ramp"].default,
                 gusts: bool = FIELDS["gusts"].default) -> None:
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not 0.0 < dt < math.inf:
            raise ValueError(f"dt must be a positive finite step in s, got {dt!r}")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self.w20 = _checked("w20", w20)
        self.mean_speed = _checked("mean_speed", mean_speed)
        self.mean_from_deg = _checked("mean_from_deg", mean_from_deg)
        self.t_on = _checked("t_on", t_on)
        self.v_min = _checked("v_min", v_min)
        self.ramp = _checked("ramp", ramp)
        self.gusts = _checked("gusts", gusts)
        self.dt = float(dt)
        self._rng = rng
        self._sigma_w = 0.1 * self.w20  # sigma_w = 0.1 W20, low altitude (MIL-F-8785C)

        # The wind blows towards mean_from_deg + 180; u points that way, v to its right (NED).
        to_rad = math.radians(self.mean_from_deg + 180.0)
        self._cos_to = math.cos(to_rad)
        self._sin_to = math.sin(to_rad)
        # W(h) = W20 ln(h/z0) / ln(20/z0), h in ft (MIL-F-8785C wind shear).
        self._shear_gain = self.mean_speed / math.log(H20_FT / Z0_FT)

        self._noise: list[float] = []
        self._next = 0
        if self.gusts:
            self._filters = self._filter_table()
            # Start in the stationary distribution, so the gusts have their variance from t = 0:
            # P0 = 1 for u, and P0 = I/4 for v and w (A0_VW P0 + P0 A0_VW^T + B0 B0^T = 0 has
            # b = 0, a = c, 1 - 4c = 0 for P0 = [[a, b], [b, c]]), so chol(P0) = I/2.
            x0 = rng.standard_normal(NOISE_PER_CALL)
            self._xu = float(x0[0])
            self._xv1, self._xv2 = (0.5 * float(c) for c in x0[1:3])
            self._xw1, self._xw2 = (0.5 * float(c) for c in x0[3:5])

    @classmethod
    def from_config(cls, cfg: dict, dt: float, rng) -> DrydenWind | None:
        """Build from the scenario's [wind] table; None when ``enabled = false``."""
        if not isinstance(cfg, dict):
            raise ConfigError("wind", f"must be a table, got {type(cfg).__name__}")
        for key, value in cfg.items():
            if key not in FIELDS:
                raise ConfigError(f"wind.{key}", f"unknown key; known keys: {', '.join(FIELDS)}")
            # Checked even in a disabled table, so a bad value does not wait to bite.
            _checked(key, value)
        if not cfg.get("enabled", True):
            return None
        for key in REQUIRED:
            if key not in cfg:
                raise ConfigError(f"wind.{key}", "missing")
        kwargs = {k: v for k, v in cfg.items() if k != "enabled"}
        return cls(**kwargs, dt=dt, rng=rng)

    def sigmas(self, altitude_m: float) -> tuple[float, float, float]:
        """sigma_u, sigma_v, sigma_w in m/s at this altitude (MIL-F-8785C, low altitude)."""
        sigma_u = self._sigma_w * _sigma_u_over_sigma_w(_turbulence_h_ft(altitude_m))
        return sigma_u, sigma_u, self._sigma_w

    def mean_wind(self, altitude_m: float) -> float:
        """Mean wind speed in m/s at this altitude, once switched on."""
        return _mean_wind(self._shear_gain, altitude_m)

    def _filter_table(self) -> list[tuple[float, ...]]:
        """Sampled filters of every altitude band (``filter_table``)."""
        return filter_table(self.dt, self.mean_speed, self.v_min)

    def sample(self, t: float, altitude_m: float) -> tuple[float, float, float]:
        """Wind velocity (north, east, down) in m/s; call once per control step, in order.

        The filters advance one step and draw NOISE_PER_CALL normals on every call, before t_on
        too, so t_on changes nothing but the gate and the later gusts stay the same."""
        if t < self.t_on:
            gate = 0.0
        elif self.ramp > 0.0:
            gate = min((t - self.t_on) / self.ramp, 1.0)
        else:
            gate = 1.0

        speed = self.mean_wind(altitude_m)
        if self.gusts:
            h = _turbulence_h_ft(altitude_m)
            band = round(math.log(h / H_TURB_MIN_FT) / ALT_BAND)
            c = self._filters[band]
            i = self._next
            if i == len(self._noise):
                self._noise = self._rng.standard_normal(NOISE_PER_CALL * NOISE_BLOCK_CALLS).tolist()
                i = 0
            n = self._noise
            self._next = i + NOISE_PER_CALL
            # x[k+1] = Phi x[k] + chol(Qd) n[k]: the exact sampling of each shaping filter.
            xu = c[0] * self._xu + c[1] * n[i]
            xv1, xv2 = self._xv1, self._xv2
            xv1, xv2 = (c[2] * xv1 + c[3] * xv2 + c[6] * n[i + 1],
                        c[4] * xv1 + c[5] * xv2 + c[7] * n[i + 1] + c[8] * n[i + 2])
            xw1, xw2 = self._xw1, self._xw2
            xw1, xw2 = (c[9] * xw1 + c[10] * xw2 + c[13] * n[i + 3],
                        c[11] * xw1 + c[12] * xw2 + c[14] * n[i + 3] + c[15] * n[i + 4])
            self._xu, self._xv1, self._xv2, self._xw1, self._xw2 = xu, xv1, xv2, xw1, xw2
            sigma_w = self._sigma_w
            sigma_u = sigma_w * _sigma_u_over_sigma_w(h)
            u = speed + sigma_u * xu
            v = sigma_u * (xv1 + SQRT3 * xv2)
            w = sigma_w * (xw1 + SQRT3 * xw2)
        else:
            u, v, w = speed, 0.0, 0.0
        if gate == 0.0:
            return 0.0, 0.0, 0.0
        # Mean-wind frame (u downwind, v to its right, w down) to NED.
        return (gate * (u * self._cos_to - v * self._sin_to),
                gate * (u * self._sin_to + v * self._cos_to),
                gate * w)


def _mean_wind(shear_gain: float, altitude_m: float) -> float:
    h = min(max(altitude_m / FT, H_SHEAR_MIN_FT), H_SHEAR_MAX_FT)
    return shear_gain * math.log(h / Z0_FT)


@functools.lru_cache(maxsize=64)
def filter_table(dt: float, mean_speed: float, v_min: float) -> list[tuple[float, ...]]:
    """Sampled filters of every altitude band, each from the band's own altitude, so the
    gusts never depend on which altitude of a band the flight reached first. They depend on
    the step, the mean wind and V_min alone: computed once per process for each (the
    flights of a campaign share them)."""
    shear_gain = mean_speed / math.log(H20_FT / Z0_FT)  # DrydenWind's
    bands = np.arange(math.ceil(math.log(H_TURB_MAX_FT / H_TURB_MIN_FT) / ALT_BAND) + 1)
    h_ft = np.minimum(H_TURB_MIN_FT * np.exp(bands * ALT_BAND), H_TURB_MAX_FT)
    # L_w = h; L_u = L_v = h / (0.177 + 0.000823 h)^1.2, in ft (MIL-F-8785C, low altitude).
    L_w = h_ft * FT
    L_u = L_v = h_ft / (0.177 + 0.000823 * h_ft) ** 1.2 * FT
    # Frozen turbulence carried past a hovering vehicle by the mean wind (docs: V_min).
    V = np.maximum([_mean_wind(shear_gain, h * FT) for h in h_ft], v_min)
    phi_u, lq_u = _sampled_u(dt * V / L_u)
    phi_v, lq_v = _sampled_vw(dt * V / L_v)
    phi_w, lq_w = _sampled_vw(dt * V / L_w)
    columns = np.stack([
        phi_u, lq_u,
        phi_v[:, 0, 0], phi_v[:, 0, 1], phi_v[:, 1, 0], phi_v[:, 1, 1],
        lq_v[:, 0, 0], lq_v[:, 1, 0], lq_v[:, 1, 1],
        phi_w[:, 0, 0], phi_w[:, 0, 1], phi_w[:, 1, 0], phi_w[:, 1, 1],
        lq_w[:, 0, 0], lq_w[:, 1, 0], lq_w[:, 1, 1]], axis=1)
    return [tuple(row) for row in columns.tolist()]
