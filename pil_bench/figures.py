"""Figures from run folders. Each function takes one or more runs (label, columns), the path
and the title, and writes one PNG; runs are overlaid, so the same code draws one flight or the
comparison of every controller flown. Which figures a report draws, and their titles, are the
report's (a study's). Columns are only ever looked up by name, and derived ones laid over a run's
(``_with``): given a run's recorder.Steps, a figure reads the columns it draws and no other."""

from __future__ import annotations

from collections import ChainMap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .metrics import WRENCH, wrench  # noqa: E402

Runs = list  # of (label, mapping of column name to array)


def _with(cols, derived: dict) -> ChainMap:
    """A run's columns with ``derived`` ones over them, without reading the others."""
    return ChainMap(derived, cols)


def _legend_above(ax) -> None:
    """The panel's legend in one row above it, outside the data: no trace is hidden by it."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 1.0),
                  ncol=len(handles), fontsize=7, frameon=False, borderaxespad=0.1)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _panels(runs: Runs, path: Path, title: str, rows: list, ylabel_unit: str = "",
            reference: dict | None = None, truth: dict | None = None) -> Path | None:
    """One row of panels per entry of ``rows`` = [(column, label)], one column per run, the
    panels of a row on one scale: no run's trace hides another's. ``reference`` maps a column
    to the column drawn dashed over it, ``truth`` to the true signal drawn under it (grey),
    each from the same run's columns; their legend above the panels, off the data."""
    present = [(c, lab) for c, lab in rows if any(c in cols for _, cols in runs)]
    if not present:
        return None
    n = len(runs)
    fig, axes = plt.subplots(len(present), n, figsize=(8 if n == 1 else 3.3 * n + 1.0,
                                                       1.9 * len(present) + 0.8),
                             sharex=True, sharey="row", squeeze=False)
    for j, (name, cols) in enumerate(runs):
        for i, (col, _) in enumerate(present):
            ax = axes[i, j]
            if col not in cols:
                ax.text(0.5, 0.5, "not logged", ha="center", va="center",
                        transform=ax.transAxes, fontsize=8, color="0.4")
                continue
            # the reference dashed over the flown trace (a close tracker would hide it), the
            # true signal wide and grey under the estimate (seen wherever the two part)
            for under, style in ((reference, dict(color="k", ls="--", lw=0.9, zorder=3,
                                                  label="reference")),
                                 (truth, dict(color="0.55", lw=1.8, label="true"))):
                if under and col in under and under[col] in cols:
                    ax.plot(cols["t"], cols[under[col]], **style)
            ax.plot(cols["t"], cols[col], lw=0.8, color=f"C{j}", label=name)
            ax.grid(alpha=0.3)
        for i, (_, lab) in enumerate(present):
            axes[i, 0].set_ylabel(f"{lab}{ylabel_unit}")
        axes[-1, j].set_xlabel("t, s")
        legend = bool(reference or truth) and bool(axes[0, j].get_legend_handles_labels()[0])
        axes[0, j].set_title(name, fontsize=9, pad=16 if legend else 6)
        if legend:
            _legend_above(axes[0, j])
    fig.suptitle(title)
    return _save(fig, path)


def _span(runs: Runs, axis: str) -> tuple[float, float]:
    """The range of ``axis`` flown and referenced over every run (finite samples): one scale
    for every panel."""
    values = np.concatenate([np.asarray(c[k], float) for _, c in runs
                             for k in (axis, f"ref_{axis}")])
    values = values[np.isfinite(values)]
    lo, hi = (float(values.min()), float(values.max())) if values.size else (0.0, 1.0)
    pad = 0.05 * (hi - lo) or 0.5
    return lo - pad, hi + pad


def trajectory_3d(runs: Runs, path: Path, title: str) -> Path:
    fig = plt.figure(figsize=(4.6 * len(runs) + 0.8, 4.8))
    spans = {a: _span(runs, a) for a in "xyz"}
    for j, (name, c) in enumerate(runs):
        ax = fig.add_subplot(1, len(runs), j + 1, projection="3d")
        ax.plot(c["ref_x"], c["ref_y"], c["ref_z"], "k--", lw=0.9, label="reference")
        ax.plot(c["x"], c["y"], c["z"], lw=0.9, color=f"C{j}", label=name)
        ax.set(xlim=spans["x"], ylim=spans["y"], zlim=spans["z"])
        ax.set_xlabel("x (north), m")
        ax.set_ylabel("y (east), m")
        ax.set_zlabel("z (altitude), m")
        ax.set_title(name, fontsize=9)
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(title)
    return _save(fig, path)


def xy_plane(runs: Runs, path: Path, title: str) -> Path:
    fig, axes = plt.subplots(1, len(runs), figsize=(4.0 * len(runs) + 0.5, 4.6), sharex=True,
                             sharey=True, squeeze=False, subplot_kw={"aspect": "equal"})
    for j, (name, c) in enumerate(runs):
        ax = axes[0, j]
        ax.plot(c["ref_y"], c["ref_x"], "k--", lw=0.9, zorder=3, label="reference")
        ax.plot(c["y"], c["x"], lw=0.9, color=f"C{j}", label=name)
        ax.set_xlabel("y (east), m")
        ax.grid(alpha=0.3)
        ax.set_title(name, fontsize=9, pad=16)
        _legend_above(ax)
    axes[0, 0].set_ylabel("x (north), m")
    fig.suptitle(title)
    return _save(fig, path)


def tracking_errors(runs: Runs, path: Path, title: str) -> Path:
    derived = [(n, _with(c, {f"e_{a}": c[a] - c[f"ref_{a}"] for a in "xyz"})) for n, c in runs]
    return _panels(derived, path, title, [("e_x", "e_x"), ("e_y", "e_y"), ("e_z", "e_z")],
                   ", m")


def positions(runs: Runs, path: Path, title: str) -> Path:
    return _panels(runs, path, title, [("x", "x"), ("y", "y"), ("z", "z")], ", m",
                   reference={"x": "ref_x", "y": "ref_y", "z": "ref_z"})


def attitudes(runs: Runs, path: Path, title: str) -> Path:
    deg = [(n, _with(c, {f"{a}_deg": np.degrees(c[a]) for a in ("phi", "theta", "psi")}))
           for n, c in runs]
    return _panels(deg, path, title,
                   [("phi_deg", "phi"), ("theta_deg", "theta"), ("psi_deg", "psi")], ", deg")


def controls(runs: Runs, path: Path, title: str) -> Path:
    def pick(c):
        return _with(c, {f"w_{u}": wrench(c, u) for u in WRENCH})
    return _panels([(n, pick(c)) for n, c in runs], path, title,
                   [("w_u_z", "u_z, N"), ("w_u_phi", "u_phi, N m"), ("w_u_theta", "u_theta, N m"),
                    ("w_u_psi", "u_psi, N m")])


def motors(runs: Runs, path: Path, title: str) -> Path:
    """The four motor commands (PX4 quad-X order), 0..1."""
    return _panels(runs, path, title, [("m0", "m0 front right"), ("m1", "m1 back left"),
                                       ("m2", "m2 front left"), ("m3", "m3 back right")],
                   ", 0..1")


def link_timing(runs: Runs, path: Path, title: str) -> Path:
    """The link step by step: round-trip time, how late each step was sent (realtime), and the
    deadline misses and lockstep re-sends counted up to each step."""
    def counted(c):
        return _with(c, {"misses_so_far": np.cumsum(c["missed"]),
                         "retries_so_far": np.cumsum(c["retries"])})
    return _panels([(n, counted(c)) for n, c in runs], path, title,
                   [("rtt_ms", "round trip, ms"), ("late_ms", "sent late, ms"),
                    ("misses_so_far", "misses so far, count"),
                    ("retries_so_far", "re-sent so far, count")])


def wind(runs: Runs, path: Path, title: str) -> Path:
    speed = [(n, _with(c, {"wind_speed": np.sqrt(c["wind_n"] ** 2 + c["wind_e"] ** 2
                                                  + c["wind_d"] ** 2)})) for n, c in runs[:1]]
    return _panels(speed, path, title,
                   [("wind_n", "north"), ("wind_e", "east"), ("wind_d", "down"),
                    ("wind_speed", "|v_w|")], ", m/s")


def disturbances(runs: Runs, path: Path, title: str) -> Path:
    return _panels(runs[:1], path, title,
                   [("d_x", "d_x, N"), ("d_y", "d_y, N"), ("d_z", "d_z, N"),
                    ("d_phi", "d_phi, N m"), ("d_theta", "d_theta, N m"),
                    ("d_psi", "d_psi, N m")])


def internals(runs: Runs, path: Path, title: str, prefix: str, units: dict | None = None,
              truth: dict | None = None) -> Path | None:
    """Controller signals whose logged name starts with ``fcs_<prefix>`` (e.g. dhat_, vhat_,
    td_, smbf_), one panel each; ``units`` {signal name: unit} labels them, ``truth`` {signal
    name: column} names the true signal each estimates, drawn under it where the runs have it
    (a logged signal that is another's true signal, a filter's input, has no panel of its own).
    Only the runs that log them are drawn."""
    units, truth = units or {}, truth or {}
    names = []
    for _, c in runs:
        for col in c:
            if (col.startswith(f"fcs_{prefix}") and col not in names
                    and col not in truth.values()):
                names.append(col)
    if not names:
        return None
    runs = [(name, c) for name, c in runs if any(n in c for n in names)]  # those that log them
    return _panels(runs, path, title,
                   [(n, n[4:] + (f", {units[n[4:]]}" if n[4:] in units else "")) for n in names],
                   truth={n: truth[n[4:]] for n in names if n[4:] in truth})


def draw(job: tuple) -> Path | None:
    fn, args = job
    return fn(*args)
