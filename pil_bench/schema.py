"""Validation of TOML data against a declared schema: every refusal names the key and the reason.

A schema is a dict from key to either a nested schema (a TOML table, a ``Table`` when it carries
its description) or a ``Field``. Unknown keys are refused (they are almost always typos), missing
keys take the field's default or are refused when the field has none. Values come back converted
(ints to floats where a float is asked). Each field's unit and meaning are declared with it, so
docs/scenarios.md is generated from the schema (``python -m pil_bench.schema_doc``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .errors import ConfigError

_MISSING = object()


@dataclass(frozen=True)
class Field:
    kind: str  # "float", "int", "bool", "str", "vec", "vec_list", "list", "table"
    default: Any = _MISSING
    minimum: float | None = None  # inclusive
    maximum: float | None = None  # inclusive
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


def _number(key: str, value: Any, f: Field) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(key, f"must be a number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(key, f"must be finite, got {value!r}")
    if f.positive and v <= 0.0:
        raise ConfigError(key, f"must be positive, got {value!r}")
    if f.minimum is not None and v < f.minimum:
        raise ConfigError(key, f"must be at least {f.minimum:g}, got {value!r}")
    if f.maximum is not None and v > f.maximum:
        raise ConfigError(key, f"must be at most {f.maximum:g}, got {value!r}")
    return v


def _vector(key: str, value: Any, f: Field) -> list[float]:
    if not isinstance(value, list):
        raise ConfigError(key, f"must be a list of numbers, got {type(value).__name__} {value!r}")
    if f.size is not None and len(value) != f.size:
        raise ConfigError(key, f"must have {f.size} elements, got {len(value)}")
    return [_number(f"{key}[{i}]", v, f) for i, v in enumerate(value)]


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
