"""Figures from run folders, in the spirit of the paper's Figures 5-23. Each function takes one
or more runs (label, columns) and writes one PNG; runs are overlaid, so the same code draws one
flight or the comparison of four controllers. Columns are only ever looked up by name, and derived
ones laid over a run's (``_with``): given a run's recorder.Steps, a figure reads the columns it
draws and no other."""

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


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _panels(runs: Runs, path: Path, title: str, rows: list, ylabel_unit: str = "",
            reference: dict | None = None) -> Path | None:
    """One panel per entry of ``rows`` = [(column, label)]; ``reference`` maps a column to the
    column drawn dashed beside it (taken from the first run)."""
    present = [(c, lab) for c, lab in rows if any(c in cols for _, cols in runs)]
    if not present:
        return None
    fig, axes = plt.subplots(len(present), 1, figsize=(8, 1.9 * len(present) + 0.6), sharex=True,
                             squeeze=False)
    for ax, (col, lab) in zip(axes[:, 0], present):
        if reference and col in reference:
            first = runs[0][1]
            ref = reference[col]
            if ref in first:
                ax.plot(first["t"], first[ref], "k--", lw=1.0, label="reference")
        for name, cols in runs:
            if col in cols:
                ax.plot(cols["t"], cols[col], lw=0.9, label=name)
        ax.set_ylabel(f"{lab}{ylabel_unit}")
        ax.grid(alpha=0.3)
    axes[0, 0].set_title(title)
    axes[0, 0].legend(loc="upper right", fontsize=7, ncol=4)
    axes[-1, 0].set_xlabel("t, s")
    return _save(fig, path)


def trajectory_3d(runs: Runs, path: Path) -> Path:
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    first = runs[0][1]
    ax.plot(first["ref_x"], first["ref_y"], first["ref_z"], "k--", lw=1.0, label="reference")
    for name, c in runs:
        ax.plot(c["x"], c["y"], c["z"], lw=0.9, label=name)
    ax.set_xlabel("x (north), m")
    ax.set_ylabel("y (east), m")
    ax.set_zlabel("z (altitude), m")
    ax.set_title("3D trajectory (Figures 5, 17)")
    ax.legend(fontsize=7)
    return _save(fig, path)


def xy_plane(runs: Runs, path: Path) -> Path:
    fig, ax = plt.subplots(figsize=(6, 6))
    first = runs[0][1]
    ax.plot(first["ref_y"], first["ref_x"], "k--", lw=1.0, label="reference")
    for name, c in runs:
        ax.plot(c["y"], c["x"], lw=0.9, label=name)
    ax.set_xlabel("y (east), m")
    ax.set_ylabel("x (north), m")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.set_title("x-y plane (Figures 6, 18)")
    ax.legend(fontsize=7)
    return _save(fig, path)


def tracking_errors(runs: Runs, path: Path) -> Path:
    derived = [(n, _with(c, {f"e_{a}": c[a] - c[f"ref_{a}"] for a in "xyz"})) for n, c in runs]
    return _panels(derived, path, "Tracking errors (Figures 7, 19)",
                   [("e_x", "e_x"), ("e_y", "e_y"), ("e_z", "e_z")], ", m")


def positions(runs: Runs, path: Path) -> Path:
    return _panels(runs, path, "Positions (Figures 8, 20)", [("x", "x"), ("y", "y"), ("z", "z")],
                   ", m", reference={"x": "ref_x", "y": "ref_y", "z": "ref_z"})


def attitudes(runs: Runs, path: Path) -> Path:
    deg = [(n, _with(c, {f"{a}_deg": np.degrees(c[a]) for a in ("phi", "theta", "psi")}))
           for n, c in runs]
    return _panels(deg, path, "Attitude (Figures 10, 21)",
                   [("phi_deg", "phi"), ("theta_deg", "theta"), ("psi_deg", "psi")], ", deg")


def controls(runs: Runs, path: Path) -> Path:
    def pick(c):
        return _with(c, {f"w_{u}": wrench(c, u) for u in WRENCH})
    return _panels([(n, pick(c)) for n, c in runs], path,
                   "Control signals (Figures 11, 23)",
                   [("w_u_z", "u_z, N"), ("w_u_phi", "u_phi, N m"), ("w_u_theta", "u_theta, N m"),
                    ("w_u_psi", "u_psi, N m")])


def wind(runs: Runs, path: Path) -> Path:
    speed = [(n, _with(c, {"wind_speed": np.sqrt(c["wind_n"] ** 2 + c["wind_e"] ** 2
                                                 + c["wind_d"] ** 2)})) for n, c in runs[:1]]
    return _panels(speed, path, "Wind velocity (Figure 15)",
                   [("wind_n", "north"), ("wind_e", "east"), ("wind_d", "down"),
                    ("wind_speed", "|v_w|")], ", m/s")


def disturbances(runs: Runs, path: Path) -> Path:
    return _panels(runs[:1], path, "Disturbances applied to the plant (eqs. 82, 83)",
                   [("d_x", "d_x, N"), ("d_y", "d_y, N"), ("d_z", "d_z, N"),
                    ("d_phi", "d_phi, N m"), ("d_theta", "d_theta, N m"),
                    ("d_psi", "d_psi, N m")])


def internals(runs: Runs, path: Path, prefix: str, title: str) -> Path | None:
    """Controller signals whose logged name starts with ``fcs_<prefix>`` (e.g. dhat_, vhat_,
    td_, smbf_), one panel each."""
    names = []
    for _, c in runs:
        for col in c:
            if col.startswith(f"fcs_{prefix}") and col not in names:
                names.append(col)
    if not names:
        return None
    return _panels(runs, path, title, [(n, n[4:]) for n in names])


SINGLE_AND_COMPARE = [
    ("trajectory_3d.png", trajectory_3d),
    ("xy_plane.png", xy_plane),
    ("tracking_errors.png", tracking_errors),
    ("positions.png", positions),
    ("attitudes.png", attitudes),
    ("controls.png", controls),
    ("wind.png", wind),
    ("disturbances.png", disturbances),
]
INTERNALS = [
    ("redbtd.png", "td_", "REDBTD outputs (Figure 9)"),
    ("smbf.png", "smbf_", "SMBF outputs (Figure 12)"),
    ("disturbance_estimates.png", "dhat_",
     "Observer estimates of the disturbances (Figures 13, 16)"),
    ("velocity_estimates.png", "vhat_", "FXESO velocity estimates (Figures 14, 22)"),
]


def figure_jobs(runs: Runs, out: Path) -> list[tuple]:
    """Every figure of these runs as (function, arguments), in the report's order: drawn one by
    one by ``draw``, here or in worker processes."""
    out.mkdir(parents=True, exist_ok=True)
    return ([(fn, (runs, out / name)) for name, fn in SINGLE_AND_COMPARE]
            + [(internals, (runs, out / name, prefix, title))
               for name, prefix, title in INTERNALS])


def draw(job: tuple) -> Path | None:
    fn, args = job
    return fn(*args)
