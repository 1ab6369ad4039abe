"""The airframe an autopilot is configured with, read from the one source both sides share: the
vehicle file.

A vehicle file (TOML, docs/scenarios.md) describes the vehicle the host simulates; its [table1]
and [rotor] tables also hold the nominal airframe the autopilot flies with (``FIELDS``: the
paper's Table 1 and the rotor constants), as PX4's airframe parameters would. The vehicles
shipped with the bench are in ``mavhil/vehicles/`` (NAME.toml), named by scenarios
(``vehicle = "paper-quad"``) and by ``pil-fw --airframe paper-quad``. An airframe file holds only
an [airframe] table of ``FIELDS``: the bench writes one into every run folder (firmware.toml) for
the autopilot it starts, in Python or C. A key that the table read does not hold (``KNOWN``) is
refused, as pil-run refuses it in a vehicle file.
"""

from __future__ import annotations

import tomllib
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


def _refuse_unknown(path: Path, table: str, keys) -> None:
    for key in keys:
        if key not in KNOWN[table]:
            raise AirframeError(f"{path}: {table}.{key}: unknown key (known here: "
                                f"{', '.join(KNOWN[table])})")


def load(name_or_path: str) -> dict:
    """The airframe of a shipped vehicle's name, a vehicle file, or an airframe file."""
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
    except tomllib.TOMLDecodeError as err:
        raise AirframeError(f"{path}: is not valid TOML: {err}") from None
    if isinstance(data.get("airframe"), dict):
        _refuse_unknown(path, "airframe", data["airframe"])
        return data["airframe"]
    tables = list(dict.fromkeys(FIELDS.values()))
    if all(isinstance(data.get(t), dict) for t in tables):
        for table in (t for t in data if t in tables):  # in the file's order, as the C reads it
            _refuse_unknown(path, table, data[table])
        missing = [f"{t}.{k}" for k, t in FIELDS.items() if k not in data[t]]
        if missing:
            raise AirframeError(f"{path}: the vehicle has no {', '.join(missing)}")
        return from_vehicle(data)
    raise AirframeError(f"{path}: neither an [airframe] table nor a vehicle's "
                        f"{' and '.join(f'[{t}]' for t in tables)}")
