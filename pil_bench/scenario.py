"""Scenario and vehicle files: found by name or path, parsed with tomllib, validated whole before
anything runs. A refusal names the file, the key and what is wrong."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from .errors import ConfigError
from .link.faults import FAULT_FIELDS
from .schema import Field, validate


def _increasing_waypoint_count(v):
    return None if len(v) >= 2 else "needs at least two waypoints"


VEC3 = dict(kind="vec", size=3)

SCENARIO_SCHEMA = {
    "name": Field("str"),
    "description": Field("str", default="(no description)"),
    "duration": Field("float", positive=True, maximum=86400.0),
    "rate": Field("float", minimum=1.0, maximum=2000.0),
    "seed": Field("int", minimum=0, maximum=2**63 - 1),
    "vehicle": Field("str"),
    "controller": Field("str", default="fcs1"),
    "initial": {
        "position": Field(**VEC3, default=[0.0, 0.0, 0.0]),
        "attitude_deg": Field(**VEC3, default=[0.0, 0.0, 0.0], minimum=-180.0, maximum=180.0),
    },
    "trajectory": Field("table"),
    "plant": {
        "integrator": Field("str", default="euler", choices=("euler", "rk4")),
        "substeps": Field("int", default=1, minimum=1, maximum=1000),
    },
    "uncertainty": {
        "enabled": Field("bool", default=False),
        "mass_scale": Field("float", default=1.0, positive=True, maximum=10.0),
        "inertia_scale": Field("float", default=1.0, positive=True, maximum=10.0),
    },
    "unmodelled": {"enabled": Field("bool", default=False)},
    "wind": Field("table", default={"enabled": False}),
    "aero_disturbance": {
        "enabled": Field("bool", default=False),
        "k_d": Field(**VEC3, default=[0.0, 0.0, 0.0], minimum=0.0),
    },
    "attitude_disturbance": {
        "enabled": Field("bool", default=False),
        "t_on": Field("float", default=0.0, minimum=0.0),
        "amplitude": Field(**VEC3, default=[0.0, 0.0, 0.0]),
        "omega": Field(**VEC3, default=[0.0, 0.0, 0.0]),
        "phase": Field(**VEC3, default=[0.0, 0.0, 0.0]),
    },
    "sensors": {
        "gyro": {
            "enabled": Field("bool", default=False),
            "bias": Field(**VEC3, default=[0.0, 0.0, 0.0]),
            "sigma": Field("float", default=0.0, minimum=0.0),
        },
        # eq. (85), P = P_true + rand(.) P_e: "normal" reads rand(.) as (84)'s text reads it,
        # zero mean and unit std (sigma per axis); "uniform" as printed, MATLAB's rand on (0, 1)
        # (p_e per axis: an error between 0 and P_e, mean P_e/2).
        "position": {
            "enabled": Field("bool", default=False),
            "distribution": Field("str", default="normal", choices=("normal", "uniform")),
            "sigma": Field(**VEC3, default=[0.0, 0.0, 0.0], minimum=0.0),
            "p_e": Field(**VEC3, default=[0.0, 0.0, 0.0], minimum=0.0),
        },
        # Not in the paper (its eq. 85 errs the position only): the GPS velocity's error, for
        # the controllers that read it (FCS1-3; FCS4 is velocity-free).
        "velocity": {
            "enabled": Field("bool", default=False),
            "sigma": Field(**VEC3, default=[0.0, 0.0, 0.0], minimum=0.0),
        },
    },
    # Per-controller choices: [controllers.fcs4] param_set = "25hz", [controllers.fcs4.params] ...
    "controllers": Field("table", default={}),
    # Link faults (pil_bench.link.faults), all off by default; the CLI's --loss etc. override.
    "faults": {name: Field("float", default=0.0, minimum=lo, maximum=hi)
               for name, (lo, hi, _) in FAULT_FIELDS.items()},
}

TRAJECTORY_SCHEMAS = {
    "bspline": {
        "kind": Field("str"),
        "waypoints": Field("vec_list", size=3, check=_increasing_waypoint_count),
        "cruise_speed": Field("float", positive=True, maximum=50.0),
        "min_leg": Field("float", positive=True),
        "hold": Field("float", minimum=0.0),
        "degree": Field("int", default=5, minimum=3, maximum=7,
                        check=lambda v: None if v % 2 == 1 else "must be odd (3, 5 or 7)"),
        "yaw_deg": Field("float", default=0.0, minimum=-180.0, maximum=180.0),
    },
    "figure_eight": {
        "kind": Field("str"),
        "a": Field("float", minimum=0.0),
        "b": Field("float", minimum=0.0),
        "omega": Field("float", minimum=0.0, maximum=100.0),
        "altitude": Field("float", minimum=0.0),
        "yaw_deg": Field("float", default=0.0, minimum=-180.0, maximum=180.0),
    },
}

CONTROLLER_SCHEMA = {
    "param_set": Field("str", default=""),
    "params": Field("table", default={}),
}

VEHICLE_SCHEMA = {
    "table1": {
        "mass": Field("float", positive=True, maximum=1000.0),
        "arm": Field("float", positive=True, maximum=10.0),
        "jxx": Field("float", positive=True),
        "jyy": Field("float", positive=True),
        "jzz": Field("float", positive=True),
        "g": Field("float", positive=True, maximum=30.0),
    },
    "rotor": {
        "omega_max": Field("float", positive=True),
        "ct": Field("float", positive=True),
        "cd": Field("float", positive=True),
        "inertia": Field("float", minimum=0.0),
        "time_constant": Field("float", default=0.0, minimum=0.0, maximum=10.0),
    },
    "friction": {
        "c_phi": Field("float", minimum=0.0),
        "c_theta": Field("float", minimum=0.0),
        "c_psi": Field("float", minimum=0.0),
    },
    "drag": {
        "k_x": Field("float", minimum=0.0),
        "k_y": Field("float", minimum=0.0),
        "k_z": Field("float", minimum=0.0),
    },
    "limits": {
        "crash_speed": Field("float", default=3.0, positive=True),
        "crash_tilt_deg": Field("float", default=30.0, positive=True, maximum=90.0),
        "lost_distance": Field("float", default=50.0, positive=True),
    },
}


# The sources of error a scenario can switch on, by their TOML table, with what each is.
SOURCES = {
    "wind": "Dryden wind (82)",
    "aero_disturbance": "aerodynamic force d_P",
    "attitude_disturbance": "attitude torques (83)",
    "uncertainty": "+30 % mass, +50 % inertia",
    "unmodelled": "unmodelled dynamics (15)-(16)",
    "sensors.gyro": "gyro error (84)",
    "sensors.position": "position error (85)",
    "sensors.velocity": "GPS velocity error",
}


@dataclass(frozen=True)
class Scenario:
    name: str
    path: Path
    data: dict  # validated scenario, defaults filled in
    vehicle_path: Path
    vehicle: dict  # validated vehicle file
    variant: str | None = None  # which SOURCES were switched off (without()), None as written
    overrides: dict | None = None  # the --set KEY=VALUE applied over the file, if any

    @property
    def rate(self) -> float:
        return self.data["rate"]

    @property
    def dt(self) -> float:
        return 1.0 / self.data["rate"]

    @property
    def steps(self) -> int:
        return int(round(self.data["duration"] * self.data["rate"]))

    def controller_choice(self, name: str) -> tuple[str | None, dict]:
        """The parameter set and overrides the scenario asks for controller ``name``."""
        raw = self.data["controllers"].get(name, {})
        try:
            c = validate(raw, CONTROLLER_SCHEMA, f"controllers.{name}.")
        except ConfigError as err:
            raise err.in_file(str(self.path)) from None
        return (c["param_set"] or None), c["params"]

    def sources_on(self) -> list[str]:
        """The disturbance, uncertainty and sensor-error sources (SOURCES) this scenario has on."""
        return [k for k in SOURCES if self._table(self.data, k)["enabled"]]

    def without(self, *sources: str) -> Scenario:
        """The same flight with the named SOURCES switched off; run.json records which as the
        scenario's ``variant`` ("nominal" when none is left)."""
        import copy

        unknown = [k for k in sources if k not in SOURCES]
        if unknown:
            raise ConfigError("source", f"unknown {', '.join(unknown)}; known: "
                              f"{', '.join(SOURCES)}")
        on = self.sources_on()
        data = copy.deepcopy(self.data)
        for k in sources:
            self._table(data, k)["enabled"] = False
        off = [f"-{k}" for k in on if k in sources]
        if len(off) == len(on):
            variant = "nominal" if on or self.variant else None
        else:
            variant = " ".join(([self.variant] if self.variant else []) + off) or None
        return dataclasses.replace(self, data=data, variant=variant)

    def scaled(self, source: str, keys: tuple[str, ...], factor: float) -> Scenario:
        """The same flight with the sizes ``keys`` of a source (e.g. sensors.position's sigma and
        p_e) times ``factor``; run.json records it as the variant ``SOURCE*FACTOR``."""
        if source not in SOURCES:
            raise ConfigError("source", f"unknown {source}; known: {', '.join(SOURCES)}")
        return self._times([(source, k) for k in keys], factor, f"{source}*{factor:g}")

    def finer_step(self, k: int) -> Scenario:
        """The same flight, to be flown at k times the rate it is compared at: run.json records
        the variant ``step/K``, so that a report sets it beside the flights it refines. The
        white sensor noise is drawn per sample, so its std (the gyro's, the position's and the
        GPS velocity's sigma) is scaled by sqrt(k): its density, and so what it does to a
        continuous-time loop, stays as flown and only the step changes. Biases stay, and so
        does (85)'s p_e as printed, whose mean is a bias."""
        noise = [(source, "sigma") for source in ("sensors.gyro", "sensors.position",
                                                   "sensors.velocity")]
        return self._times(noise, math.sqrt(k), f"step/{k}")

    def _times(self, sizes: list[tuple[str, str]], factor: float, variant: str) -> Scenario:
        """A copy with each (source, key) value, a number or a vector, times ``factor``."""
        import copy

        data = copy.deepcopy(self.data)
        for source, key in sizes:
            table = self._table(data, source)
            value = table[key]
            table[key] = ([factor * v for v in value] if isinstance(value, list)
                          else factor * value)
        return dataclasses.replace(self, data=data, variant=variant)

    def nominal(self) -> Scenario:
        """The same flight with every disturbance, uncertainty and sensor error switched off."""
        return self.without(*SOURCES)

    @staticmethod
    def _table(data: dict, source: str) -> dict:
        for part in source.split("."):
            data = data[part]
        return data


def _scenario_root() -> Path:
    """The installed scenarios (package data), or ``scenarios/`` of a source checkout."""
    try:
        return Path(str(resources.files("pil_bench.scenarios")))
    except ModuleNotFoundError:  # imported from a source tree, where scenarios/ is top level
        return Path(__file__).resolve().parents[1] / "scenarios"


def _packaged(relative: str) -> Path | None:
    path = _scenario_root() / relative
    return path if path.is_file() else None


def find_scenario(name_or_path: str) -> Path:
    """A path if it exists; else ``scenarios/NAME.toml`` here, then the installed copy."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    stem = name_or_path[:-5] if name_or_path.endswith(".toml") else name_or_path
    local = Path("scenarios") / f"{stem}.toml"
    if local.is_file():
        return local
    packaged = _packaged(f"{stem}.toml")
    if packaged is not None:
        return packaged
    raise ConfigError("scenario", f"no scenario file {name_or_path!r} (looked for it as a path, "
                      f"in ./scenarios/ and among the installed scenarios: "
                      f"{', '.join(list_scenarios())})")


def list_scenarios() -> list[str]:
    return sorted(p.stem for p in _scenario_root().glob("*.toml"))


def _read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError("file", f"is not valid TOML: {err}", str(path)) from None
    except OSError as err:
        raise ConfigError("file", f"cannot be read: {err.strerror}", str(path)) from None


def _find_vehicle(name: str, scenario_path: Path) -> Path:
    for candidate in (Path(name), scenario_path.parent / "vehicles" / f"{name}.toml"):
        if candidate.is_file():
            return candidate
    packaged = _packaged(f"vehicles/{name}.toml")
    if packaged is not None:
        return packaged
    raise ConfigError("vehicle", f"no vehicle file {name!r} beside the scenario or installed",
                      str(scenario_path))


def parse_overrides(items: list[str]) -> dict[str, object]:
    """``--set KEY=VALUE`` items: KEY a dotted scenario key (e.g. ``sensors.velocity.sigma``),
    VALUE in TOML syntax (``true``, ``0.05``, ``[0.05, 0.05, 0.05]``, ``"text"``)."""
    out: dict[str, object] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key or any(not part for part in key.split(".")):
            raise ConfigError("--set", f"expected KEY=VALUE with a dotted scenario key, "
                                       f"got {item!r}")
        try:
            out[key] = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            raise ConfigError("--set", f"{key}: {text!r} is not a TOML value (strings need "
                                       f"quotes)") from None
    return out


def load_scenario(name_or_path: str, overrides: dict[str, object] | None = None) -> Scenario:
    """Read, override (``parse_overrides``) and validate a scenario and its vehicle."""
    path = find_scenario(name_or_path)
    raw = _read_toml(path)
    where = f"{path} with --set" if overrides else str(path)
    for key, value in (overrides or {}).items():
        table = raw
        *parents, last = key.split(".")
        for part in parents:
            table = table.setdefault(part, {})
            if not isinstance(table, dict):
                raise ConfigError(key, f"{part} is not a table", where)
        table[last] = value
    try:
        data = validate(raw, SCENARIO_SCHEMA)
        traj = data["trajectory"]
        kind = traj.get("kind")
        if kind not in TRAJECTORY_SCHEMAS:
            raise ConfigError("trajectory.kind",
                              f"must be one of {', '.join(TRAJECTORY_SCHEMAS)}; got {kind!r}")
        data["trajectory"] = validate(traj, TRAJECTORY_SCHEMAS[kind], "trajectory.")
        for cname, ctable in data["controllers"].items():
            validate(ctable, CONTROLLER_SCHEMA, f"controllers.{cname}.")
        _check_wind(data)
        _check_position_error(data["sensors"]["position"])
    except ConfigError as err:
        raise err.in_file(where) from None
    vpath = _find_vehicle(data["vehicle"], path)
    try:
        vehicle = validate(_read_toml(vpath), VEHICLE_SCHEMA)
    except ConfigError as err:
        raise err.in_file(str(vpath)) from None
    return Scenario(data["name"], path, data, vpath, vehicle, overrides=overrides or None)


def _check_wind(data: dict) -> None:
    import numpy as np

    from .wind import DrydenWind  # the wind model owns its keys

    DrydenWind.from_config(data["wind"], 1.0 / data["rate"], np.random.default_rng(0))


def _check_position_error(pos: dict) -> None:
    """Each distribution reads its own magnitude: the other's must not be set and be ignored."""
    unused = "p_e" if pos["distribution"] == "normal" else "sigma"
    if any(pos[unused]):
        used = "sigma" if unused == "p_e" else "p_e"
        raise ConfigError(f"sensors.position.{unused}",
                          f"is not read with distribution = {pos['distribution']!r} (which "
                          f"reads {used}); set it to [0, 0, 0] or change the distribution")


def check_rate(rate: float, key: str = "--rate") -> float:
    if not (math.isfinite(rate) and 1.0 <= rate <= 2000.0):
        raise ConfigError(key, f"must be between 1 and 2000 Hz, got {rate!r}")
    return rate
