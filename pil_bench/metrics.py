"""Figures of merit computed from a run's step rows: ISE (eq. 86), IADU (eq. 87), chattering,
how a signal reaches a response per frequency band, timing."""

from __future__ import annotations

import math

import numpy as np

# scipy.signal is imported by the functions that filter: a run's figures of merit need none of it.


def ise(t: np.ndarray, e: np.ndarray) -> float:
    """eq. (86): integral of the squared error over the run, trapezoidal rule on the samples
    (numpy's trapezoid: scipy.integrate's arithmetic, without importing scipy.integrate)."""
    return float(np.trapezoid(np.asarray(e, float) ** 2, np.asarray(t, float)))


def iadu(u: np.ndarray) -> float:
    """eq. (87): integral of |du/dt|. For a sampled signal this is its total variation
    sum |u[k+1] - u[k]|, exact for any interpolation that is monotone between samples."""
    u = np.asarray(u, float)
    return float(np.abs(np.diff(u)).sum()) if u.size > 1 else 0.0


# The chattering criterion (chatter): a switching that repeats itself, the period-2 alternation of
# a sign() in discrete time or a limit cycle of a few samples' period, is a set of lines in the
# control's spectrum above fs/20 (its fundamental and harmonics, at k fs / period); a sensor's
# noise passed through a controller's gains is a continuum there. A spectral bin is a line when
# it stands out of the continuum around it by LINE_RATIO (for white and differenced white noise
# of 2500 samples the largest ratio of the 26 bins searched is 1.29 and 1.40 on average, 1.79
# and 2.03 at most over 1000 draws of each) and the lines' amplitude is at least SWITCHING_FLOOR
# of the input's authority: a switch below a thousandth of the range is below what an ESC's
# command resolves (PX4's PWM: 1 us steps over 1000 us), and the floor makes a near-constant
# control's verdict defined.
LINE_RATIO = 2.5
SWITCHING_FLOOR = 1.0e-3
# samples per Welch segment: a multiple of every period from 2 to 6 samples, so that the lines
# of such a cycle (and all their harmonics) fall on bins; a longer period's lines fall between
# bins and are summed over the window's main lobe all the same
CHATTER_SEGMENT = 60
LINE_LOBE = 2  # bins either side of a line's peak that its Hann main lobe spreads it over
CONTINUUM = (3, 6)  # the continuum around a bin: the median of the bins this far from it
CONTINUUM_FROM = 3  # fs/20: below it is the smooth part, which the continuum never reads
LOWEST_LINE = CONTINUUM_FROM + CONTINUUM[0]  # the first bin searched, fs/10, the first with
#                                              continuum either side: periods of up to 10 samples


def _smooth(u: np.ndarray) -> np.ndarray:
    """Each row of ``u`` through the zero-phase low-pass (one filtfilt along the last axis)."""
    from scipy.signal import butter, filtfilt

    b, a = butter(2, 0.1)  # cut-off at 0.1 of the Nyquist frequency: fs/20 (1.25 Hz at 25 Hz)
    return filtfilt(b, a, u, axis=-1)


def _spectrum(x: np.ndarray) -> np.ndarray:
    """Each row's Welch power spectral density, as scipy.signal.welch(x, 1.0, window="hann",
    nperseg=CHATTER_SEGMENT, detrend="linear", scaling="density") gives it (its default half
    overlap, the mean of the segments' periodograms), with every segment of every row detrended
    by one scipy.signal.detrend and transformed by one scipy.signal.periodogram, where welch
    takes them one by one (the same spectrum to rounding: 1e-14 relative)."""
    from numpy.lib.stride_tricks import sliding_window_view
    from scipy.signal import detrend, periodogram

    segments = sliding_window_view(x, CHATTER_SEGMENT, axis=-1)[..., ::CHATTER_SEGMENT // 2, :]
    _, p = periodogram(detrend(segments, axis=-1), 1.0, window="hann", detrend=False,
                       scaling="density", axis=-1)
    return p.mean(axis=-2)


def _lines(p: np.ndarray) -> tuple[float, float]:
    """Of a one-sided Welch power spectral density ``p`` (bins of 1/CHATTER_SEGMENT of the
    sampling rate, the last the Nyquist one): the power in its lines from bin LOWEST_LINE up,
    each line the excess over its continuum summed over its main lobe, and the largest ratio of
    a bin to its continuum. The continuum is the larger of the medians either side (CONTINUUM
    bins away, none below CONTINUUM_FROM): a line stands out of both, a slope out of neither.
    The Nyquist bin has one side; a one-sided density doubles every bin but that one, so that
    it integrates to the power at every frequency: the continuum there is half its neighbours'."""
    df = 1.0 / CHATTER_SEGMENT
    near, far = CONTINUUM
    last = p.size - 1
    halved = np.ones(p.size)
    halved[last] = 0.5

    def side(lo: int, hi: int) -> float:
        lo, hi = max(lo, CONTINUUM_FROM), min(hi, last)
        return float(np.median(p[lo:hi + 1])) if hi >= lo else 0.0

    power, top = 0.0, 0.0
    for k in range(LOWEST_LINE, p.size):
        c = halved[k] * max(side(k - far, k - near), side(k + near, k + far))
        ratio = p[k] / c if c > 0 else (math.inf if p[k] > 0 else 0.0)
        top = max(top, ratio)
        lobe = slice(max(CONTINUUM_FROM, k - LINE_LOBE), k + LINE_LOBE + 1)
        if ratio >= LINE_RATIO and p[k] == p[lobe].max():  # a line's peak, counted once
            level = c / halved[k] * halved[lobe]  # the continuum across the lobe
            power += float(np.sum(np.maximum(p[lobe] - level, 0.0))) * df
    return power, top


def chatter(u: np.ndarray, authority: float) -> dict:
    """The control ``u``'s activity above fs/20 in two parts, each as a fraction of the input's
    ``authority`` (what the rotors can produce, in u's unit):

    * ``switching``: the RMS amplitude of what repeats itself at a period of 2 to 10 samples,
      the lines of u's Welch power spectrum (Hann segments of CHATTER_SEGMENT samples, linear
      trend removed) above fs/10, each less the continuum around it (_lines): a period-2
      alternation +-a has a switching part of a, any limit cycle of a few samples its RMS;
    * ``broadband``: the RMS of the rest of what a 2nd-order Butterworth low-pass at fs/20
      (zero phase) removes: sensor noise through the gains, or any fast response;

    ``line_ratio``: the largest bin's power over its continuum's above fs/10 (about 1 for noise
    of any smooth spectrum, large for a line); ``chattering``: a line of LINE_RATIO or more, the
    lines at least SWITCHING_FLOOR of the authority. A constant u has both parts 0, a line
    ratio of 0, and is not chattering.
    NaN parts (and not chattering) for a signal too short to have two segments."""
    return chatters(np.asarray(u, float)[np.newaxis], (authority,))[0]


def chatters(us: np.ndarray, authorities) -> list[dict]:
    """chatter() of each row of ``us`` (signals of one length, e.g. a run's four inputs) with
    its own authority: the rows' Welch spectra at once (_spectrum) and their low-passes in one
    filtfilt, along the last axis."""
    us = np.asarray(us, float)
    out: list = [None] * len(us)
    live = []
    for i, u in enumerate(us):
        if u.size < 2 * CHATTER_SEGMENT or not np.isfinite(u).all():
            out[i] = {"switching": math.nan, "broadband": math.nan, "line_ratio": math.nan,
                      "chattering": False}
        elif not np.ptp(u) > 0.0:  # constant: nothing moves, nothing switches
            out[i] = {"switching": 0.0, "broadband": 0.0, "line_ratio": 0.0,
                      "chattering": False}
        else:
            live.append(i)
    if not live:
        return out
    x = us[live]
    p = _spectrum(x)
    above = np.mean(np.square(x - _smooth(x)), axis=-1)
    for j, i in enumerate(live):
        power, ratio = _lines(p[j])
        switching = math.sqrt(power)
        broadband = math.sqrt(max(0.0, float(above[j]) - power))
        switching, broadband = switching / authorities[i], broadband / authorities[i]
        out[i] = {"switching": switching, "broadband": broadband, "line_ratio": ratio,
                  "chattering": bool(ratio >= LINE_RATIO and switching >= SWITCHING_FLOOR)}
    return out


def percentiles(x: np.ndarray, qs=(50, 99)) -> dict[str, float]:
    """np.percentile (its default, linear method) of the finite values, and their maximum: of
    a signal held whole (percentiles_chunks gives the same of one that is not)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if not x.size:
        return {f"p{q}": float("nan") for q in qs} | {"max": float("nan")}
    return {f"p{q}": float(np.percentile(x, q)) for q in qs} | {"max": float(x.max())}


def percentiles_chunks(chunks, qs=(50, 99)) -> dict[str, float]:
    """percentiles() of a signal that ``chunks()`` gives afresh in consecutive chunks at each
    call, never held whole: the two order statistics each percentile interpolates are selected
    exactly (_order_statistic), then numpy interpolates them at the linear method's index
    (n - 1) q / 100, so the result is np.percentile's of the whole array."""
    n, top = 0, -math.inf
    for c in chunks():
        c = np.asarray(c, float)
        c = c[np.isfinite(c)]
        n += c.size
        top = max(top, float(c.max())) if c.size else top
    if n == 0:
        return {f"p{q}": float("nan") for q in qs} | {"max": float("nan")}
    out = {}
    for q in qs:
        index = (n - 1) * (q / 100)
        lo = math.floor(index)
        a, b = _order_statistic(chunks, lo), _order_statistic(chunks, min(lo + 1, n - 1))
        out[f"p{q}"] = float(np.quantile([a, b], index - lo))  # at 1 * gamma: numpy's lerp
    out["max"] = top
    return out


_SIGN = np.uint64(1 << 63)


def _order_statistic(chunks, k: int) -> float:
    """The k-th smallest (from 0) finite value of the chunks: a radix selection on the float64
    bit patterns mapped to unsigned keys in the order of the values, 16 bits per pass."""
    prefix, rank = 0, k
    for shift in (48, 32, 16, 0):
        counts = np.zeros(1 << 16, np.int64)
        for c in chunks():
            c = np.asarray(c, float)
            bits = c[np.isfinite(c)].view(np.uint64)
            keys = np.where(bits & _SIGN, ~bits, bits | _SIGN)
            if shift < 48:
                keys = keys[(keys >> np.uint64(shift + 16)) == np.uint64(prefix)]
            digits = ((keys >> np.uint64(shift)) & np.uint64(0xFFFF)).astype(np.intp)
            counts += np.bincount(digits, minlength=1 << 16)
        below = np.cumsum(counts)
        digit = int(np.searchsorted(below, rank, side="right"))
        rank -= int(below[digit - 1]) if digit else 0
        prefix = (prefix << 16) | digit
    key = np.array([prefix], np.uint64)
    return float(np.where(key & _SIGN, key & ~_SIGN, ~key).view(np.float64)[0])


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
    from scipy.signal import csd, welch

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


AXES = ("x", "y", "z")
# The columns run_metrics reads.
COLUMNS = (("t",) + AXES + tuple(f"ref_{a}" for a in AXES) + WRENCH
           + tuple(f"cmd_{u}" for u in WRENCH))


def run_metrics(cols: dict[str, np.ndarray]) -> dict:
    """ISE per axis (m^2 s, altitude-up z as in the paper: the sign does not change e^2) and IADU
    per input, on the controller's commanded wrench when it reports one, else the applied one."""
    return run_metrics_chunks([cols])


def run_metrics_chunks(chunks) -> dict:
    """run_metrics of the rows given as consecutive chunks (dicts of column arrays), never all
    held. Each chunk's sums start at the previous chunk's last row, so the trapezoids and the
    differences that cross a chunk edge are counted once; one chunk gives run_metrics' numbers
    exactly, several its sums in another order."""
    ise_sum = dict.fromkeys(AXES, 0.0)
    tv = {f"{kind}{u}": 0.0 for kind in ("", "cmd_") for u in WRENCH}
    first_t = last = None
    finite, nonzero, has_cmd = True, False, True
    for cols in chunks:
        t = np.asarray(cols["t"], float)
        if t.size == 0:
            continue
        has_cmd = has_cmd and "cmd_u_z" in cols
        signals = {"t": t} | {f"e_{a}": np.asarray(cols[a], float) - cols[f"ref_{a}"]
                              for a in AXES}
        signals |= {name: np.asarray(cols[name], float) for name in tv if name in cols}
        if has_cmd:
            c = signals["cmd_u_z"]
            finite = finite and bool(np.isfinite(c).all())
            nonzero = nonzero or bool(np.any(c != 0.0))
        if last is None:
            first_t = float(t[0])
        else:  # join the previous chunk
            signals = {k: np.concatenate(([last[k]], v)) for k, v in signals.items()}
        for a in AXES:
            ise_sum[a] += ise(signals["t"], signals[f"e_{a}"])
        for name in tv:
            if name in signals:
                tv[name] += iadu(signals[name])
        last = {k: v[-1] for k, v in signals.items()}
    if last is None:
        return {}
    chosen = "commanded" if has_cmd and finite and nonzero else "applied"
    out = {"ise": ise_sum, "iadu_signal": chosen}
    duration = float(last["t"]) - first_t
    prefix = "cmd_" if chosen == "commanded" else ""
    out["iadu"] = {u: tv[prefix + u] for u in WRENCH}
    out["iadu_per_s"] = {u: (v / duration if duration > 0 else float("nan"))
                         for u, v in out["iadu"].items()}
    return out
