"""Dryden wind: statistics against MIL-F-8785C, rate independence, determinism, configuration.

The statistical tests use one fixed seed and records long enough for their tolerances to mean
something. At h = 3 m and W20 = mean speed = 15 m/s the mean wind is V = 12.8 m/s, so the
correlation times are T_u = T_v = L_u/V = 1.80 s and T_w = L_w/V = 0.24 s. The relative standard
deviation of a variance estimate over a record of length D is sqrt(2 * integral(rho^2) / D), with
integral(rho^2) = T for u and 0.625 T for v, w: over D = 13000 s that is 1.7 % (u), 1.3 % (v) and
0.5 % (w), so 5 % is three standard deviations or more on every axis.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from pil_bench import wind as wind_module
from pil_bench.errors import ConfigError
from pil_bench.wind import DrydenWind

FT = 0.3048
H = 3.0  # m, scenario 2's altitude; below 10 ft, so the turbulence is that of 10 ft
W20 = 15.0
FROM_DEG = 225.0
DURATION = 13000.0
SEED = 20240615
TOL_VAR = 0.05

# The standard's low-altitude parameters at this altitude, computed here from MIL-F-8785C, not
# taken from the module.
H_FT = max(H / FT, 10.0)
L_W = H_FT * FT
L_U = H_FT / (0.177 + 0.000823 * H_FT) ** 1.2 * FT
SIGMA_W = 0.1 * W20
SIGMA_U = SIGMA_W / (0.177 + 0.000823 * H_FT) ** 0.4
SIGMAS = np.array([SIGMA_U, SIGMA_U, SIGMA_W])
MEAN = W20 * math.log((H / FT) / 0.15) / math.log(20.0 / 0.15)
V = MEAN


def make(fs: float, seed: int = SEED, **kw) -> DrydenWind:
    args = dict(w20=W20, mean_speed=W20, mean_from_deg=FROM_DEG, t_on=0.0, dt=1.0 / fs,
                rng=np.random.default_rng(seed))
    args.update(kw)
    return DrydenWind(**args)


def to_wind_frame(ned: np.ndarray) -> np.ndarray:
    """NED rows to gusts u (downwind, mean removed), v (to its right), w (down)."""
    to = math.radians(FROM_DEG + 180.0)
    north, east, down = ned.T
    u = north * math.cos(to) + east * math.sin(to) - MEAN
    v = -north * math.sin(to) + east * math.cos(to)
    return np.stack([u, v, down])


# The tests that read the records share one worker under -n (--dist loadgroup), so that the
# records (3.6 million samples, about half a minute) are made once, not once per worker.
RECORDS = pytest.mark.xdist_group("wind_records")


@pytest.fixture(scope="module")
def records() -> dict[int, np.ndarray]:
    out = {}
    for fs in (25, 250):
        wind = make(fs)
        dt = 1.0 / fs
        sample = wind.sample
        out[fs] = to_wind_frame(np.array([sample(k * dt, H) for k in range(int(DURATION * fs))]))
    return out


def variance_ratios(gusts: np.ndarray) -> np.ndarray:
    """Mean square about the known zero mean, over sigma^2, per axis."""
    return np.mean(gusts**2, axis=1) / SIGMAS**2


def variances_match(gusts: np.ndarray) -> bool:
    return bool(np.all(np.abs(variance_ratios(gusts) - 1.0) <= TOL_VAR))


def test_sigmas_are_the_low_altitude_form():
    wind = make(25)
    assert wind.sigmas(H) == pytest.approx((SIGMA_U, SIGMA_U, SIGMA_W), rel=1e-12)
    assert wind.sigmas(0.0) == wind.sigmas(10.0 * FT)  # below 10 ft: 10 ft
    assert wind.sigmas(1e4) == wind.sigmas(1000.0 * FT)  # above 1000 ft: 1000 ft
    h = 100.0 / FT
    assert wind.sigmas(100.0)[0] == pytest.approx(1.5 / (0.177 + 0.000823 * h) ** 0.4, rel=1e-12)


@RECORDS
@pytest.mark.slow
@pytest.mark.parametrize("fs", [25, 250])
def test_variance_per_axis_is_sigma_squared(records, fs):
    """Each gust axis's mean square over 13000 s is MIL-F-8785C's sigma^2 within 5 % (three
    standard deviations of the estimate or more, module docstring) at 25 and 250 Hz."""
    ratios = variance_ratios(records[fs])
    assert np.all(np.abs(ratios - 1.0) <= TOL_VAR), ratios


def naive_gusts(fs: float, duration: float, rng: np.random.Generator) -> np.ndarray:
    """The same filters, ZOH-discretised and fed unit-variance noise: the usual mistake."""
    t_u, t_w = L_U / V, L_W / V
    filters = [
        ([SIGMA_U * math.sqrt(2.0 * t_u)], [t_u, 1.0]),
        ([SIGMA_U * math.sqrt(t_u) * math.sqrt(3.0) * t_u, SIGMA_U * math.sqrt(t_u)],
         [t_u**2, 2.0 * t_u, 1.0]),
        ([SIGMA_W * math.sqrt(t_w) * math.sqrt(3.0) * t_w, SIGMA_W * math.sqrt(t_w)],
         [t_w**2, 2.0 * t_w, 1.0]),
    ]
    n = int(duration * fs)
    out = []
    for num, den in filters:
        b, a, _ = scipy.signal.cont2discrete((num, den), 1.0 / fs, method="zoh")
        out.append(scipy.signal.lfilter(b.ravel(), a, rng.standard_normal(n)))
    return np.array(out)


@RECORDS
@pytest.mark.slow
def test_variance_does_not_depend_on_rate_but_a_naive_filter_does(records):
    """The discretisation keeps the variance at any rate (25 Hz and 250 Hz agree within 10 %),
    where the usual ZOH filter fed unit-variance noise scales it with the step (x10 here)."""
    # The model: the same check holds at both rates, on every axis.
    assert variances_match(records[25]) and variances_match(records[250])
    assert np.all(np.abs(variance_ratios(records[25]) / variance_ratios(records[250]) - 1.0)
                  <= 2 * TOL_VAR)
    # The naive version fails that check, and its variance scales with the step (x10 here).
    rng = np.random.default_rng(SEED)
    naive_25, naive_250 = naive_gusts(25, 2000.0, rng), naive_gusts(250, 2000.0, rng)
    assert not (variances_match(naive_25) and variances_match(naive_250))
    rate_ratio = variance_ratios(naive_25) / variance_ratios(naive_250)
    assert np.all(rate_ratio > 5.0), rate_ratio


def dryden_psd_one_sided_hz(f: np.ndarray) -> np.ndarray:
    """MIL-F-8785C's Phi(Omega), Omega = 2 pi f / V, as a one-sided PSD in (m/s)^2/Hz."""
    to_hz = 2.0 * math.pi / V  # Phi(Omega) dOmega = G(f) df
    om = 2.0 * math.pi * f / V
    phi_u = SIGMA_U**2 * (2.0 * L_U / math.pi) / (1.0 + (L_U * om) ** 2)
    phi_v = (SIGMA_U**2 * (L_U / math.pi) * (1.0 + 3.0 * (L_U * om) ** 2)
             / (1.0 + (L_U * om) ** 2) ** 2)
    phi_w = (SIGMA_W**2 * (L_W / math.pi) * (1.0 + 3.0 * (L_W * om) ** 2)
             / (1.0 + (L_W * om) ** 2) ** 2)
    return np.array([phi_u, phi_v, phi_w]) * to_hz


# Quarter-decade bands from 0.05 Hz (below the u and v corner at V/(2 pi L_u) = 0.09 Hz) to 2 Hz,
# where aliasing at 25 Hz adds at most 2.5 % to the continuous PSD (the sampled process has the
# aliased spectrum). With 100 s Welch segments each band holds >= 4 frequency bins of about 6.5 %
# scatter each: 15 % is about four standard deviations of a band's log-average; the average over
# all bands is held to 5 %.
PSD_BANDS = np.logspace(math.log10(0.05), math.log10(2.0), 7)
TOL_PSD_BAND = 0.15
TOL_PSD_MEAN = 0.05


@RECORDS
@pytest.mark.slow
@pytest.mark.parametrize("fs", [25, 250])
def test_spectrum_is_the_dryden_psd(records, fs):
    """Welch's estimate of each axis's spectrum follows the Dryden PSD band by band (and on
    average over the bands) at 25 and 250 Hz."""
    f, psd = scipy.signal.welch(records[fs], fs=fs, nperseg=int(100 * fs))
    log_ratio = np.log10(psd[:, 1:] / dryden_psd_one_sided_hz(f[1:]))
    f = f[1:]
    bands = np.array([log_ratio[:, (f >= lo) & (f < hi)].mean(axis=1)
                      for lo, hi in zip(PSD_BANDS[:-1], PSD_BANDS[1:])]).T
    assert np.all(np.abs(10.0**bands - 1.0) <= TOL_PSD_BAND), 10.0**bands
    assert np.all(np.abs(10.0 ** bands.mean(axis=1) - 1.0) <= TOL_PSD_MEAN), bands.mean(axis=1)


def van_loan(a0: np.ndarray, b0: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """Phi and Qd of x' = a0 x + b0 n over r, from scipy's matrix exponential (Van Loan 1978):
    expm([[-A, B B^T], [0, A^T]] r) = [[., Phi^-1 Qd], [0, Phi^T]]."""
    n = a0.shape[0]
    m = np.zeros((2 * n, 2 * n))
    m[:n, :n], m[:n, n:], m[n:, n:] = -a0 * r, b0 @ b0.T * r, a0.T * r
    f = scipy.linalg.expm(m)
    phi = f[n:, n:].T
    return phi, phi @ f[:n, n:]


# Van Loan's block e^{-A r} grows as e^r and cancels Qd away for large r: up to r = 1 it holds
# Qd to ~1e-15; beyond, Qd = P0 - Phi P0 Phi^T (P0 stationary) has nothing left to cancel.
@pytest.mark.parametrize("r", np.logspace(-6, 0, 13).tolist())
def test_sampled_filters_are_van_loans(r):
    phi_u, lq_u = wind_module._sampled_u(np.array([r]))
    want_phi, want_qd = van_loan(wind_module.A0_U, wind_module.B0_U, r)
    assert phi_u[0] == pytest.approx(want_phi[0, 0], rel=1e-14)
    assert lq_u[0] ** 2 == pytest.approx(want_qd[0, 0], rel=1e-12)
    phi, lq = wind_module._sampled_vw(np.array([r]))
    want_phi, want_qd = van_loan(wind_module.A0_VW, wind_module.B0_VW, r)
    np.testing.assert_allclose(phi[0], want_phi, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(lq[0] @ lq[0].T, want_qd, rtol=1e-13, atol=0)


@pytest.mark.parametrize("r", [1.0, 3.0, 10.0, 30.0])
def test_sampled_filters_keep_the_stationary_covariance(r):
    p0 = scipy.linalg.solve_continuous_lyapunov(wind_module.A0_VW,
                                                -wind_module.B0_VW @ wind_module.B0_VW.T)
    phi, lq = wind_module._sampled_vw(np.array([r]))
    np.testing.assert_allclose(lq[0] @ lq[0].T, p0 - phi[0] @ p0 @ phi[0].T, rtol=1e-12,
                               atol=1e-16)
    _, lq_u = wind_module._sampled_u(np.array([r]))
    assert lq_u[0] ** 2 == pytest.approx(1.0 - math.exp(-2.0 * r), rel=1e-14)


@pytest.mark.parametrize("dt", [1e-4, 0.04, 10.0])
@pytest.mark.parametrize("mean_speed, v_min", [(0.0, 1e-6), (6.0, 1.0), (100.0, 100.0)])
def test_filter_table_holds_at_the_ends_of_the_keys_ranges(dt, mean_speed, v_min):
    """Every band sampled, dt/T from 3e-13 to 330: finite, a stable Phi (|Phi| < 1) and a
    noise gain whose variance is between 0 and the stationary one (1 for u, 1/4 per state)."""
    table = np.array(wind_module.filter_table(dt, mean_speed, v_min))
    assert np.all(np.isfinite(table))
    phi_u, lq_u, lq_v11 = table[:, 0], table[:, 1], table[:, 6]
    assert np.all((0.0 <= phi_u) & (phi_u < 1.0)) and np.all((0.0 < lq_u) & (lq_u <= 1.0))
    assert np.all((0.0 < lq_v11) & (lq_v11 <= 0.5))


def fly(wind: DrydenWind, n: int, fs: float = 25.0) -> list[tuple[float, float, float]]:
    return [wind.sample(k / fs, 1.0 + 0.01 * k) for k in range(n)]  # climbing through bands


def test_same_seed_same_wind_bit_for_bit():
    a, b = fly(make(25, seed=7, t_on=15.0), 3000), fly(make(25, seed=7, t_on=15.0), 3000)
    assert a == b


def test_other_seed_other_gusts():
    a, b = np.array(fly(make(25, seed=7), 500)), np.array(fly(make(25, seed=8), 500))
    assert np.all(np.abs(a - b).max(axis=0) > 0.5)


def test_zero_before_t_on_and_a_step_at_t_on():
    out = np.array(fly(make(25, t_on=15.0), 1000))
    before, after = out[:375], out[375:]  # t = k / 25
    assert not before.any()
    assert np.linalg.norm(after[0]) > 0.5 * MEAN


def test_t_on_does_not_shift_later_draws():
    early, late = fly(make(25, t_on=5.0), 1000), fly(make(25, t_on=15.0), 1000)
    assert early[375:] == late[375:]


def test_ramp_scales_mean_and_gusts():
    step = np.array(fly(make(25, t_on=15.0), 1000))
    ramped = np.array(fly(make(25, t_on=15.0, ramp=2.0), 1000))
    assert ramped[400] == pytest.approx(0.5 * step[400], rel=1e-12)  # t = 16 s, half way
    assert np.array_equal(ramped[450:], step[450:])  # t >= 17 s


def test_mean_wind_profile_and_direction():
    wind = make(25, mean_from_deg=270.0, gusts=False)  # from the west: blows towards east
    north, east, down = wind.sample(1.0, 20.0 * FT)
    assert (north, east, down) == pytest.approx((0.0, W20, 0.0), abs=1e-12)
    north, east, _ = make(25, mean_from_deg=0.0, gusts=False).sample(1.0, 20.0 * FT)
    assert (north, east) == pytest.approx((-W20, 0.0), abs=1e-12)
    assert wind.mean_wind(100.0) == pytest.approx(
        W20 * math.log(100.0 / FT / 0.15) / math.log(20.0 / 0.15), rel=1e-12)


GOOD = {"w20": 9.0, "mean_speed": 9.0, "mean_from_deg": 225.0, "t_on": 15.0}


def test_from_config_builds_or_disables():
    rng = np.random.default_rng(1)
    wind = DrydenWind.from_config({**GOOD, "ramp": 1, "v_min": 0.5, "gusts": True}, 0.04, rng)
    assert isinstance(wind, DrydenWind) and wind.ramp == 1.0 and wind.v_min == 0.5
    assert DrydenWind.from_config({"enabled": False}, 0.04, rng) is None


@pytest.mark.parametrize("table, key", [
    ({**GOOD, "w_20": 9.0}, "wind.w_20"),
    ({**GOOD, "w20": float("nan")}, "wind.w20"),
    ({**GOOD, "mean_speed": -1.0}, "wind.mean_speed"),
    ({**GOOD, "t_on": float("inf")}, "wind.t_on"),
    ({**GOOD, "mean_from_deg": -10.0}, "wind.mean_from_deg"),
    ({**GOOD, "mean_from_deg": 400.0}, "wind.mean_from_deg"),
    ({**GOOD, "ramp": "2"}, "wind.ramp"),
    ({**GOOD, "w20": True}, "wind.w20"),
    ({**GOOD, "v_min": 0.0}, "wind.v_min"),
    ({**GOOD, "gusts": 1}, "wind.gusts"),
    ({**GOOD, "enabled": "no"}, "wind.enabled"),
    ({"enabled": False, "t_on": -1.0}, "wind.t_on"),
    ({k: v for k, v in GOOD.items() if k != "w20"}, "wind.w20"),
])
def test_from_config_refuses(table, key):
    with pytest.raises(ConfigError) as err:
        DrydenWind.from_config(table, 0.04, np.random.default_rng(1))
    assert err.value.key == key
