"""The airframe an autopilot is configured with, read from the one source both sides share: the
vehicle file.

A vehicle file (TOML, docs/scenarios.md) describes the vehicle the host simulates; its [table1]
and [rotor] tables also hold the nominal airframe the autopilot flies with (``FIELDS``: the
paper's Table 1 and the rotor constants), as PX4's airframe parameters would. The vehicles
shipped with the bench are in ``mavhil/vehicles/`` (NAME.toml), named by scenarios
(``vehicle = "paper-quad"``) and by ``pil-fw --airframe paper-quad``. An airframe file holds only
an [airframe] table of ``FIELDS``: the bench writes one into every run folder (firmware.toml) for
the autopilot it starts, in Python or C. A key that the table read does not hold (``KNOWN``) is
refused, as pil-run refuses it in a vehicle file, and so is a field that is not a positive finite
number (an integer or a float; not a string or a boolean) in float32's range, the numbers pil-fw
in C flies and MAVLink's parameters carry. Every refusal names the file. pil-fw in C reads these
files with the same verdicts and words (firmware/endpoint/fw_toml.c, tomllib's parser in C).
"""

from __future__ import annotations

import math
import struct
import tomllib
from datetime import date, datetime, time
from importlib import resources
from pathlib import Path

# airframe key -> the vehicle file's table that holds it under the same name
FIELDS = {"mass": "table1", "arm": "table1", "jxx": "table1", "jyy": "table1", "jzz": "table1",
          "g": "table1", "ct": "rotor", "cd": "rotor", "omega_max": "rotor"}
# The keys of those tables that the host reads and the autopilot does not: known, so not refused
# as typos. An unknown key is refused (KNOWN) because an autopilot that skips a misspelt field
# flies another vehicle than the one its user wrote down.
HOST_ONLY = {"inertia": "rotor", "time_constant": "rotor"}
# the tables pil-fw reads -> every key it knows in each; the C reads these too (fw_contract.h)
KNOWN = {"airframe": tuple(FIELDS)} | {
    table: tuple(k for k, t in (FIELDS | HOST_ONLY).items() if t == table)
    for table in dict.fromkeys(FIELDS.values())}
DEFAULT = "paper-quad"


class AirframeError(ValueError):
    """An airframe that cannot be read; the message names the file and what is wrong."""


def _folder() -> Path:
    return Path(str(resources.files("mavhil") / "vehicles"))


def names() -> list[str]:
    """The vehicles shipped with the bench."""
    return sorted(p.stem for p in _folder().glob("*.toml"))


def vehicle_file(name: str) -> Path | None:
    """The shipped vehicle file called ``name``, None if there is none."""
    path = _folder() / f"{name}.toml"
    return path if name in names() else None


def from_vehicle(vehicle: dict) -> dict:
    """The airframe of a vehicle file's tables: {field: value} of ``FIELDS``."""
    return {k: vehicle[table][k] for k, table in FIELDS.items()}


def airframe_text(airframe: dict) -> str:
    """An airframe file: the [airframe] table of {field: value}, each value its repr, which
    ``load`` reads back to the same floats (the file the bench writes for the autopilot it
    starts, and what pil-fw --check-config prints)."""
    return "[airframe]\n" + "".join(f"{k} = {v!r}\n" for k, v in airframe.items())


def _refuse_unknown(path: Path, table: str, keys) -> None:
    for key in keys:
        if key not in KNOWN[table]:
            raise AirframeError(f"{path}: {table}.{key}: unknown key (known here: "
                                f"{', '.join(KNOWN[table])})")


# what a value that is not a number is called in a refusal (tomllib's types; datetime is a date)
_NOT_NUMBERS = ((bool, "a boolean"), (str, "a string"), (datetime, "a date-time"),
                (date, "a date"), (time, "a time"), (list, "an array"), (dict, "a table"))


def _number(path: Path, where: str, value) -> float:
    """A field's value as the autopilot flies it: a positive finite number that float32 holds."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        what = next(word for kind, word in _NOT_NUMBERS if isinstance(value, kind))
        raise AirframeError(f"{path}: {where} must be a positive finite number, got {what}")
    try:
        number = float(value)
    except OverflowError:
        raise AirframeError(f"{path}: {where} must be a positive finite number, got an integer "
                            f"too large for a float") from None
    if not (math.isfinite(number) and number > 0.0):
        raise AirframeError(f"{path}: {where} must be a positive finite number, got {value!r}")
    try:
        single = struct.unpack("f", struct.pack("f", number))[0]
    except OverflowError:
        single = math.inf
    if not (math.isfinite(single) and single > 0.0):
        raise AirframeError(f"{path}: {where} must be within float32's range (pil-fw's "
                            f"numbers), got {value!r}")
    return number


def load(name_or_path: str) -> dict:
    """The airframe of a shipped vehicle's name, a vehicle file, or an airframe file:
    {field: float} of ``FIELDS``."""
    path = Path(name_or_path)
    if not path.is_file():
        shipped = vehicle_file(name_or_path)
        if shipped is None:
            raise AirframeError(f"--airframe: no file {name_or_path!r} and no vehicle of that "
                                f"name (shipped: {', '.join(names())})")
        path = shipped
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except OSError as err:
        raise AirframeError(f"{path}: cannot be read: {err.strerror}") from None
    except UnicodeDecodeError as err:
        raise AirframeError(f"{path}: is not valid TOML: not UTF-8 ({err.reason} at byte "
                            f"{err.start})") from None
    except tomllib.TOMLDecodeError as err:
        raise AirframeError(f"{path}: is not valid TOML: {err}") from None
    if isinstance(data.get("airframe"), dict):  # read by [airframe] alone, vehicle tables or not
        holders = dict.fromkeys(FIELDS, "airframe")
    else:
        holders = FIELDS
        tables = list(dict.fromkeys(FIELDS.values()))
        if not all(isinstance(data.get(t), dict) for t in tables):
            raise AirframeError(f"{path}: neither an [airframe] table nor a vehicle's "
                                f"{' and '.join(f'[{t}]' for t in tables)}")
    for table in (t for t in data if t in holders.values()):  # in the file's order, as C reads
        _refuse_unknown(path, table, data[table])
    missing = [f"{t}.{k}" for k, t in holders.items() if k not in data[t]]
    if missing:
        what = "the airframe" if holders is not FIELDS else "the vehicle"
        raise AirframeError(f"{path}: {what} has no {', '.join(missing)}")
    return {k: _number(path, f"{t}.{k}", data[t][k]) for k, t in holders.items()}
