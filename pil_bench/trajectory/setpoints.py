"""Time-stamped positions (and yaw) read from a CSV file, joined by a quintic spline."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from ..schema import ALTITUDE_M, HORIZONTAL_M, TIME_S, Field, check_field
from .base import ENDS, QUINTIC, SplineReference, min_points, up_to_ned

# The CSV's columns, each a number with its unit and range; all but YAW_COLUMN are required.
# The header names them, in any order.
CSV_COLUMNS = {
    "t": Field("float", minimum=0.0, maximum=TIME_S, unit="s",
               doc="Time the row is passed: from 0 on, increasing row by row."),
    "x": Field("float", minimum=-HORIZONTAL_M, maximum=HORIZONTAL_M, unit="m", doc="North."),
    "y": Field("float", minimum=-HORIZONTAL_M, maximum=HORIZONTAL_M, unit="m", doc="East."),
    "z": Field("float", minimum=0.0, maximum=ALTITUDE_M, unit="m",
               doc="Altitude, up (as everywhere in scenario files)."),
    "yaw_deg": Field("float", minimum=-36000.0, maximum=36000.0, unit="deg", doc=(
        "Heading, clockwise from north, through as many turns as the range holds (a turn "
        "through ±180 is unwrapped before the spline); without the column the yaw is 0.")),
}
YAW_COLUMN = "yaw_deg"
COLUMNS = tuple(c for c in CSV_COLUMNS if c != YAW_COLUMN)


class SetpointsTrajectory(SplineReference):
    """The CSV's rows are passed at their times, and between them the reference is the quintic
    spline of `waypoints` (scipy make_interp_spline, k = 5, with `ends`): a piecewise-linear
    reading would have no acceleration to send and a cubic one an acceleration FCS4's
    differentiators see kinks in. The yaw column, when there is one, is unwrapped and splined
    alike, and the yaw rate is the spline's derivative; without it the yaw is 0 (north). Before
    the first time and after the last the reference holds the end row."""

    schema = {
        "file": Field("str", unit="path", doc=(
            "The CSV: a header `t,x,y,z` (and optionally `yaw_deg`), then one row per "
            "setpoint. A relative path is read from the scenario file's folder.")),
        "ends": ENDS,
    }
    paths = ("file",)  # keys the loader makes absolute from the scenario file's folder

    def __init__(self, file: str, ends: str = "rest") -> None:
        self.file = Path(file)
        times, points, yaw_deg = read_setpoints(self.file, min_points(QUINTIC, ends), ends)
        yaw = 0.0 if yaw_deg is None else np.radians(np.unwrap(yaw_deg, period=360.0))
        super().__init__(times, up_to_ned(points), QUINTIC, ends, yaw)


def read_setpoints(path: Path, need: int, ends: str):
    """Times (N,), positions (N, 3) z up, and yaw (N,) deg or None. A refusal names the file,
    the line and the column."""

    def refuse(where: str, why: str):
        return ConfigError("trajectory.file", f"{path}{where}: {why}")

    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            lines = list(enumerate(csv.reader(fh), start=1))
    except OSError as err:
        raise refuse("", f"cannot be read: {err.strerror}") from None
    except (UnicodeDecodeError, csv.Error) as err:
        raise refuse("", f"is not a CSV text file ({err})") from None
    lines = [(n, [cell.strip() for cell in row]) for n, row in lines if any(c.strip() for c in row)]
    if not lines:
        raise refuse("", "is empty; it needs a header t,x,y,z (and optionally yaw_deg)")
    n_head, header = lines[0]
    for name in header:
        if name not in CSV_COLUMNS:
            raise refuse(f", line {n_head}", f"unknown column {name!r} (the columns are "
                                             f"t, x, y, z and optionally {YAW_COLUMN})")
        if header.count(name) > 1:
            raise refuse(f", line {n_head}", f"column {name!r} given twice")
    for name in COLUMNS:
        if name not in header:
            raise refuse(f", line {n_head}", f"no column {name!r} (the header names t, x, y, "
                                             f"z and optionally {YAW_COLUMN})")
    values = np.empty((len(lines) - 1, len(header)))
    for row_i, (n, row) in enumerate(lines[1:]):
        if len(row) != len(header):
            raise refuse(f", line {n}", f"{len(row)} fields, the header has {len(header)}")
        for col, (name, cell) in enumerate(zip(header, row)):
            try:
                v = float(cell)
            except ValueError:
                raise refuse(f", line {n}, column {name}", f"{cell!r} is not a number") from None
            if not math.isfinite(v):
                raise refuse(f", line {n}, column {name}", f"{cell!r} is not finite")
            try:
                values[row_i, col] = check_field(name, v, CSV_COLUMNS[name])
            except ConfigError as err:
                raise refuse(f", line {n}, column {name}", err.reason) from None
    if len(values) < need:
        raise refuse("", f"has {len(values)} setpoints; ends = {ends!r} needs at least {need}")
    t = values[:, header.index("t")]
    for i in range(len(t)):
        n = lines[i + 1][0]
        if i > 0 and t[i] <= t[i - 1]:
            raise refuse(f", line {n}, column t", f"{t[i]:g} s is not after the row before's "
                                                  f"{t[i - 1]:g} s (times must increase)")
    points = values[:, [header.index(c) for c in ("x", "y", "z")]]
    yaw = values[:, header.index(YAW_COLUMN)] if YAW_COLUMN in header else None
    return t, points, yaw
