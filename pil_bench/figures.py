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


def trajectory_3d(runs: Runs, path: Path, title: str) -> Path:
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    first = runs[0][1]
    ax.plot(first["ref_x"], first["ref_y"], first["ref_z"], "k--", lw=1.0, label="reference")
    for name, c in runs:
        ax.plot(c["x"], c["y"], c["z"], lw=0.9, label=name)
    ax.set_xlabel("x (north), m")
    ax.set_ylabel("y (east), m")
    ax.set_zlabel("z (altitude), m")
    ax.set_title(title)
    ax.legend(fontsize=7)
    return _save(fig, path)


def xy_plane(runs: Runs, path: Path, title: str) -> Path:
    fig, ax = plt.subplots(figsize=(6, 6))
    first = runs[0][1]
    ax.plot(first["ref_y"], first["ref_x"], "k--", lw=1.0, label="reference")
    for name, c in runs:
        ax.plot(c["y"], c["x"], lw=0.9, label=name)
    ax.set_xlabel("y (east), m")
    ax.set_ylabel("x (north), m")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.set_title(title)
    ax.legend(fontsize=7)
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


def internals(runs: Runs, path: Path, title: str, prefix: str) -> Path | None:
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


def draw(job: tuple) -> Path | None:
    fn, args = job
    return fn(*args)
