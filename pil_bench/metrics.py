"""Figures of merit computed from a run's step rows: ISE (eq. 86), IADU (eq. 87), chattering,
how a signal reaches a response per frequency band, timing."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import trapezoid
from scipy.signal import butter, csd, filtfilt, welch


def ise(t: np.ndarray, e: np.ndarray) -> float:
    """eq. (86): integral of the squared error over the run, trapezoidal rule on the samples."""
    return float(trapezoid(np.asarray(e, float) ** 2, np.asarray(t, float)))


def iadu(u: np.ndarray) -> float:
    """eq. (87): integral of |du/dt|. For a sampled signal this is its total variation
    sum |u[k+1] - u[k]|, exact for any interpolation that is monotone between samples."""
    u = np.asarray(u, float)
    return float(np.abs(np.diff(u)).sum()) if u.size > 1 else 0.0


def _smooth(u: np.ndarray) -> np.ndarray:
    b, a = butter(2, 0.1)  # cut-off at a tenth of the sampling rate (0.1 of Nyquist = fs/20)
    return filtfilt(b, a, u)


def chatter_index(u: np.ndarray) -> float:
    """Total variation of ``u`` over that of the same signal low-passed at a tenth of the
    sampling rate (2nd-order Butterworth, zero phase): about 1 for a smooth control, large for
    one that reverses from sample to sample."""
    u = np.asarray(u, float)
    if u.size < 30:
        return float("nan")
    tv_s = iadu(_smooth(u))
    return float(iadu(u) / tv_s) if tv_s > 0 else float("inf")


def chatter_amplitude(u: np.ndarray) -> float:
    """RMS of what the low-pass of chatter_index removes: how large the reversals are, in the
    control's own unit (the index alone says how many, and is huge for a near-constant u)."""
    u = np.asarray(u, float)
    if u.size < 30:
        return float("nan")
    return float(np.sqrt(np.mean(np.square(u - _smooth(u)))))


def percentiles(x: np.ndarray, qs=(50, 99)) -> dict[str, float]:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {f"p{q}": float("nan") for q in qs} | {"max": float("nan")}
    out = {f"p{q}": float(np.percentile(x, q)) for q in qs}
    out["max"] = float(x.max())
    return out


def band_gain(u: np.ndarray, y: np.ndarray, fs: float, bands, nperseg: int = 256) -> list:
    """How a signal ``u`` reaches a response ``y``, per frequency band (Hz): the magnitude of
    Welch's H1 estimate of the frequency response, |P_uy| / P_uu, averaged over the band's bins,
    and the coherence |P_uy|^2 / (P_uu P_yy) there (1 when y is u through a linear system; lower
    when other inputs or nonlinearity move y too). H1 is unbiased by output noise that is not
    correlated with u. Returns one (gain, coherence) per band; (nan, nan) for a band with no bin."""
    u, y = np.asarray(u, float), np.asarray(y, float)
    if u.shape != y.shape or u.ndim != 1:
        raise ValueError(f"band_gain needs two 1-D signals of one length, got {u.shape} and "
                         f"{y.shape}")
    if u.size < 64:
        raise ValueError(f"band_gain needs at least 64 samples, got {u.size}")
    if any(not 0.0 <= lo < hi <= fs / 2 for lo, hi in bands):
        raise ValueError(f"bands must lie in [0, fs/2] = [0, {fs / 2:g}] Hz: {list(bands)}")
    n = min(nperseg, u.size // 4)
    f, puu = welch(u, fs, nperseg=n)
    _, pyy = welch(y, fs, nperseg=n)
    _, puy = csd(u, y, fs, nperseg=n)
    with np.errstate(divide="ignore", invalid="ignore"):  # a silent u or y: nan, not a warning
        h = np.abs(puy) / puu
        coh = np.abs(puy) ** 2 / (puu * pyy)
    out = []
    for lo, hi in bands:
        sel = (f >= lo) & (f < hi)
        out.append((float(np.mean(h[sel])), float(np.mean(coh[sel]))) if sel.any()
                   else (math.nan, math.nan))
    return out


WRENCH = ("u_z", "u_phi", "u_theta", "u_psi")


def commanded(cols: dict[str, np.ndarray]) -> bool:
    """Whether the rows carry the wrench the controller commanded (HIL_ACTUATOR_CONTROLS
    controls[4..7]): finite and not all zero, since an autopilot that does not send it leaves 0."""
    c = cols.get("cmd_u_z")
    return c is not None and c.size > 0 and bool(np.isfinite(c).all()) and bool(np.any(c != 0.0))


def wrench(cols: dict[str, np.ndarray], u: str) -> np.ndarray:
    """Input ``u`` as the controller commanded it when the rows carry that, else as applied."""
    return cols[f"cmd_{u}" if commanded(cols) else u]


def run_metrics(cols: dict[str, np.ndarray]) -> dict:
    """ISE per axis (m^2 s, altitude-up z as in the paper: the sign does not change e^2) and IADU
    per input, on the controller's commanded wrench when it reports one, else the applied one."""
    t = cols["t"]
    out = {"ise": {a: ise(t, cols[a] - cols[f"ref_{a}"]) for a in ("x", "y", "z")}}
    out["iadu_signal"] = "commanded" if commanded(cols) else "applied"
    duration = float(t[-1] - t[0]) if t.size > 1 else 0.0
    out["iadu"] = {u: iadu(wrench(cols, u)) for u in WRENCH}
    out["iadu_per_s"] = {u: (v / duration if duration > 0 else float("nan"))
                         for u, v in out["iadu"].items()}
    return out
