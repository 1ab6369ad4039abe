"""The loopback autopilot (firmware_stub) as the rest of the bench may know it: the names of its
controllers, their parameter sets and logged signals, checked before a flight so that a typo is
refused with a clear message, not after the autopilot has started. What a run flew is what the
autopilot reports (mavhil.params), never read from here."""

from __future__ import annotations

from ..errors import ConfigError


def controllers() -> list[str]:
    """The loopback autopilot's flight control systems, in its registry's (sorted) order."""
    from firmware_stub.fcs import names

    return names()


def _fcs(controller: str):
    from firmware_stub.fcs import lookup

    try:
        return lookup(controller)
    except ValueError as err:
        raise ConfigError("controller", str(err)) from None


def parameter_sets(controller: str) -> dict[str, dict[str, float]]:
    """{set name: {parameter: value}} of one controller."""
    return _fcs(controller).parameter_sets


def default_set(controller: str) -> str:
    return _fcs(controller).default_set


def internals(controller: str) -> tuple[str, ...]:
    """The internal signals the controller sends in DEBUG_FLOAT_ARRAY, in order."""
    return _fcs(controller).internals


def check(controller: str, param_set: str | None, params: dict, key_prefix: str = "--param ",
          file: str | None = None) -> None:
    """Refuse an unknown controller, parameter set or parameter by name, and a value out of its
    parameter's range (ConfigError, the key ``key_prefix`` + name, in ``file``), as the loopback
    autopilot itself would at start."""
    fcs = _fcs(controller)
    sets = fcs.parameter_sets
    chosen = param_set or fcs.default_set
    check_set(controller, chosen, "controller", file)
    unknown = sorted(k for k in params if k not in sets[chosen])
    if unknown:
        raise ConfigError("controller", f"{controller}: unknown parameter {unknown[0]!r}; "
                          f"known: {', '.join(sorted(sets[chosen]))}", file)
    for name, value in params.items():
        problem = fcs.param_problem(name, value)
        if problem:
            raise ConfigError(f"{key_prefix}{name}", f"{controller}'s parameter {problem}", file)


def check_set(controller: str, param_set: str, key: str, file: str | None = None) -> None:
    """Refuse a parameter set the controller does not have (ConfigError ``key``, in ``file``):
    the key names where the set was asked for, the scenario's table or ``--param-set``."""
    sets = _fcs(controller).parameter_sets
    if param_set not in sets:
        # CONTROLLER=SET is pil-compare's form, for one of its four; a flight of one names its
        # controller apart
        named, eq, name = param_set.partition("=")
        hint = (f" (one controller's set is named alone: --controller {named} --param-set "
                f"{name})" if eq and named and name else "")
        raise ConfigError(key, f"{controller}: unknown parameter set {param_set!r}; "
                          f"known: {', '.join(sorted(sets))}{hint}", file)


def param_set_file(path: str) -> dict:
    """A parameter-set file (firmware_stub.paramfile): {"controller", "name", "base",
    "params"}, checked against the controller's registry (ConfigError)."""
    from firmware_stub.paramfile import read

    try:
        got = read(path)
    except ValueError as err:
        raise ConfigError("--param-set", str(err)) from None
    check(got["controller"], got["base"], got["params"])
    return got


def write_param_set_file(path, controller: str, name: str, base: str, params: dict,
                         description: str = "") -> None:
    from firmware_stub.paramfile import write

    write(str(path), controller, name, base, params, description)


def is_param_set_file(param_set: str | None) -> bool:
    from firmware_stub.paramfile import is_file_name

    return is_file_name(param_set)


def version() -> str:
    import firmware_stub

    return firmware_stub.__version__


def compiled() -> list[str]:
    """firmware_stub's kernels this process runs compiled (firmware_stub.compiled)."""
    import firmware_stub

    return firmware_stub.compiled()
