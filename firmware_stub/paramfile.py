"""A parameter-set file: a named set of one controller's parameters, as ``pil-campaign --search``
writes one, flown with ``pil-run --param-set FILE.toml`` or ``pil-fw --param-set FILE.toml``.

    controller = "fcs4"        # whose parameters
    name = "searched"          # the set's name, for people (the autopilot reports its base)
    base = "25hz"              # the registered set the values are given over
    [params]                   # NAME = value over the base, named as the controller names them
    xi1 = 2.5
"""

from __future__ import annotations

import tomllib

KEYS = {"controller", "name", "base", "params", "description"}


def is_file_name(param_set: str | None) -> bool:
    """Whether a --param-set value names a parameter-set file rather than a registered set."""
    return bool(param_set) and param_set.endswith(".toml")


def read(path: str) -> dict:
    """{"controller", "name", "base", "params"} of a parameter-set file; ValueError says what
    is wrong, naming the file and the key."""
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise ValueError(f"{path}: cannot read the parameter-set file: {err}") from None
    unknown = sorted(set(data) - KEYS)
    if unknown:
        raise ValueError(f"{path}: {unknown[0]}: unknown key (known: {', '.join(sorted(KEYS))})")
    for key in ("controller", "name", "base"):
        if not isinstance(data.get(key), str) or not data[key]:
            raise ValueError(f"{path}: {key}: must be a non-empty string")
    params = data.get("params", {})
    if not isinstance(params, dict):
        raise ValueError(f"{path}: params: must be a table")
    for k, v in params.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"{path}: params.{k}: must be a number, got {v!r}")
    return {"controller": data["controller"], "name": data["name"], "base": data["base"],
            "params": {k: float(v) for k, v in params.items()}}


def write(path: str, controller: str, name: str, base: str, params: dict,
          description: str = "") -> None:
    """A parameter-set file that ``read`` reads back to the same values (repr: the float64)."""
    lines = [f"# {description}" if description else "# a parameter-set file",
             f'controller = "{controller}"', f'name = "{name}"', f'base = "{base}"', "",
             "[params]"] + [f"{k} = {float(v)!r}" for k, v in params.items()]
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines) + "\n")
