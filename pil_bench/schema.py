"""Validation of TOML data against a declared schema: every refusal names the key and the reason.

A schema is a dict from key to either a nested schema (a TOML table, a ``Table`` when it carries
its description) or a ``Field``. Unknown keys are refused (they are almost always typos), missing
keys take the field's default or are refused when the field has none. Values come back converted
(ints to floats where a float is asked). Each field's unit and meaning are declared with it, so
docs/scenarios.md is generated from the schema (``python -m pil_bench.schema_doc``).

Every number has a physical range (tests/test_ranges.py checks that each numeric field declares
both ends): a value out of it, NaN or infinite is refused before anything flies, naming the
key and the range. A vector's range may differ per element (a position's altitude is never
below the ground).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .errors import ConfigError

_MISSING = object()

# Ranges several schemas share. Positions stay within HORIZONTAL_M of the origin and ALTITUDE_M
# above the ground (the plant's state is bounded at 10 km: a vehicle farther out has diverged);
# a time within a flight is within a day, the longest duration.
HORIZONTAL_M = 5000.0
ALTITUDE_M = 5000.0
TIME_S = 86400.0
POSITION_UP = dict(minimum=(-HORIZONTAL_M, -HORIZONTAL_M, 0.0),
                   maximum=(HORIZONTAL_M, HORIZONTAL_M, ALTITUDE_M))


@dataclass(frozen=True)
class Field:
    kind: str  # "float", "int", "bool", "str", "vec", "vec_list", "list", "table"
    default: Any = _MISSING
    minimum: float | tuple[float, ...] | None = None  # inclusive; a vector's: per element
    maximum: float | tuple[float, ...] | None = None  # inclusive
    positive: bool = False  # strictly > 0
    size: int | None = None  # vector length
    choices: tuple[str, ...] | None = None
    check: Callable[[Any], str | None] | None = None  # returns a reason to refuse, or None
    unit: str = ""  # SI unit of the value (of each element of a vector); "1" if dimensionless
    doc: str = ""  # what the value means and what reads it, one or two sentences of the page

    @property
    def required(self) -> bool:
        return self.default is _MISSING


class Table(dict):
    """A nested schema (a TOML table) with the sentence that says what the table is for."""

    def __init__(self, doc: str, **fields: Any) -> None:
        super().__init__(fields)
        self.doc = doc


def _end(bound, i: int | None):
    return bound[i] if isinstance(bound, tuple) and i is not None else bound


def _g(v, integer: bool = False) -> str:
    if isinstance(v, tuple):
        return "[" + ", ".join(_g(x, integer) for x in v) + "]"
    return str(int(v)) if integer else f"{v:g}"


def range_text(f: Field, i: int | None = None) -> str:
    """A field's range in words ("0 to 100", "> 0 and ≤ 10", "≥ 0"), of element ``i`` of a
    vector whose range differs per element; "" for a field without one."""
    lo, hi, integer = _end(f.minimum, i), _end(f.maximum, i), f.kind == "int"
    parts = ["> 0"] if f.positive else []
    if lo is not None and hi is not None:
        parts.append(f"{_g(lo, integer)} to {_g(hi, integer)}")
    elif lo is not None:
        parts.append(f"≥ {_g(lo, integer)}")
    elif hi is not None:
        parts.append(f"≤ {_g(hi, integer)}")
    return " and ".join(parts)


def _number(key: str, value: Any, f: Field, i: int | None = None) -> float:
    """``value`` as a float within ``f``'s range (element ``i``'s, for a vector)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(key, f"must be a number, got {type(value).__name__} {value!r}")
    unit = f" {f.unit}" if f.unit not in ("", "1") else ""
    try:
        v = float(value)
    except OverflowError:  # an integer past float's range
        v = math.inf
    lo, hi = _end(f.minimum, i), _end(f.maximum, i)
    if not math.isfinite(v):
        why = "must be finite"
    elif f.positive and v <= 0.0:
        why = "must be positive"
    elif lo is not None and v < lo:
        why = f"must be at least {lo:g}"
    elif hi is not None and v > hi:
        why = f"must be at most {hi:g}"
    else:
        return v
    text = f"{value:g}" if isinstance(value, float) or math.isfinite(v) else "an integer too large"
    span = range_text(f, i)
    raise ConfigError(key, f"{why}, got {text}" + (f" (range {span}{unit})" if span else ""))


def _vector(key: str, value: Any, f: Field) -> list[float]:
    if not isinstance(value, list):
        raise ConfigError(key, f"must be a list of numbers, got {type(value).__name__} {value!r}")
    if f.size is not None and len(value) != f.size:
        raise ConfigError(key, f"must have {f.size} elements, got {len(value)}")
    return [_number(f"{key}[{i}]", v, f, i) for i, v in enumerate(value)]


def check_field(key: str, value: Any, f: Field) -> Any:
    if f.kind == "float":
        out = _number(key, value, f)
    elif f.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(key, f"must be an integer, got {type(value).__name__} {value!r}")
        out = int(_number(key, value, f))
    elif f.kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(key, f"must be true or false, got {value!r}")
        out = value
    elif f.kind == "str":
        if not isinstance(value, str) or not value:
            raise ConfigError(key, f"must be a non-empty string, got {value!r}")
        if f.choices is not None and value not in f.choices:
            raise ConfigError(key, f"must be one of {', '.join(f.choices)}; got {value!r}")
        out = value
    elif f.kind == "vec":
        out = _vector(key, value, f)
    elif f.kind == "vec_list":
        if not isinstance(value, list) or not value:
            raise ConfigError(key, "must be a non-empty list of vectors")
        out = [_vector(f"{key}[{i}]", v, f) for i, v in enumerate(value)]
    elif f.kind == "list":  # of tables or strings, each checked by the caller
        if not isinstance(value, list) or not value:
            raise ConfigError(key, f"must be a non-empty list, got {value!r}")
        out = value
    elif f.kind == "table":
        if not isinstance(value, dict):
            raise ConfigError(key, f"must be a table, got {type(value).__name__}")
        out = value
    else:  # pragma: no cover - a schema bug, not user input
        raise AssertionError(f"unknown field kind {f.kind}")
    if f.check is not None:
        reason = f.check(out)
        if reason:
            raise ConfigError(key, reason)
    return out


def validate(data: Any, schema: dict, prefix: str = "") -> dict:
    """Return a new dict holding ``data`` checked against ``schema`` with defaults filled in."""
    where = prefix.rstrip(".") or "file"
    if not isinstance(data, dict):
        raise ConfigError(where, f"must be a table, got {type(data).__name__}")
    for key in data:
        if key not in schema:
            raise ConfigError(f"{prefix}{key}", f"unknown key (known here: {', '.join(schema)})")
    out: dict = {}
    for key, spec in schema.items():
        full = f"{prefix}{key}"
        if isinstance(spec, dict):
            out[key] = validate(data.get(key, {}), spec, f"{full}.")
            continue
        if key in data:
            out[key] = check_field(full, data[key], spec)
        elif spec.required:
            raise ConfigError(full, "is required but missing")
        else:
            out[key] = spec.default
    return out
