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
from .link import loopback
from .link.faults import FAULT_FIELDS
from .recorder import NAME_MAX_BYTES, name_problem
from .schema import HORIZONTAL_M, POSITION_UP, TIME_S, Field, Table, check_field, validate

VEC3 = dict(kind="vec", size=3)
OFF = "Switches the source on; off, its other keys are still checked but not used."

SCENARIO_SCHEMA = {
    "name": Field("str", check=name_problem, doc=(
        "Names the flight: the run folder `runs/<time>-<name>-<controller>-<link>/`, run.json's "
        "`scenario.name`, and the scenario's rows and titles in pil-compare's report. Letters, "
        f"digits, `-`, `_` and `.` only, at most {NAME_MAX_BYTES} bytes.")),
    "description": Field("str", default="(no description)",
                         doc="One line of prose about the flight, kept in run.json."),
    "duration": Field("float", positive=True, maximum=86400.0, unit="s", doc=(
        "Flight time: the run has round(duration × rate) steps. `--duration` overrides it.")),
    "rate": Field("float", minimum=1.0, maximum=2000.0, unit="Hz", doc=(
        "Control rate: one exchange with the autopilot and one plant step per 1/rate. The "
        "sensor noise sigmas are per sample, so they mean a different noise density at "
        "another rate. `--rate` overrides it.")),
    "seed": Field("int", minimum=0, maximum=2**63 - 1, doc=(
        "Seed of every random source (wind gusts, each sensor's error, link faults), each drawn "
        "from its own stream keyed by the source's name: the same seed flies the same flight on "
        "every link. `--seed` overrides it; `pil-compare --seeds scenario,11,12` names it "
        "`scenario`.")),
    "vehicle": Field("str", doc=(
        "The vehicle file: a path, or NAME for `vehicles/NAME.toml` or `NAME.toml` beside the "
        "scenario, or a vehicle installed with the bench (`paper-quad`).")),
    "controller": Field("str", default="fcs1", doc=(
        "The flight control system flown unless `--controller` says another: fcs1 (PX4 "
        "cascade), fcs2 (ANFTSMC), fcs3 (IBSMC) or fcs4 (the paper's TSMBAADC).")),
    "initial": Table(
        "Where the vehicle is at t = 0, at rest. On the ground (z = 0) it must be level enough "
        "for its vehicle's `limits.crash_tilt_deg`.",
        position=Field(**VEC3, default=[0.0, 0.0, 0.0], **POSITION_UP, unit="m",
                       doc="[x, y, z up]; z = 0 is on the ground."),
        attitude_deg=Field(**VEC3, default=[0.0, 0.0, 0.0], minimum=-180.0, maximum=180.0,
                           unit="deg", doc="[roll, pitch, yaw], ZYX Euler angles."),
    ),
    "trajectory": Field("table", doc="The reference flown; its keys depend on `kind`."),
    "plant": Table(
        "How the host integrates the vehicle's model (eqs. 10-14) over a control period.",
        integrator=Field("str", default="euler", choices=("euler", "rk4"), doc=(
            "`euler`: explicit Euler, the paper's fixed step; `rk4`: classical Runge-Kutta.")),
        substeps=Field("int", default=1, minimum=1, maximum=1000,
                       doc="Integration steps per control period; the controls are held."),
    ),
    "uncertainty": Table(
        "Parameter uncertainty (section 4.2 iii): the plant's mass and inertia differ from the "
        "vehicle file's, which the autopilot is configured with.",
        enabled=Field("bool", default=False, doc=OFF),
        mass_scale=Field("float", default=1.0, positive=True, maximum=10.0, unit="1",
                         doc="True mass = the vehicle's mass × this."),
        inertia_scale=Field("float", default=1.0, positive=True, maximum=10.0, unit="1",
                            doc="True J_xx, J_yy, J_zz = the vehicle's × this."),
        **{f"{j}_scale": Field("float", default=1.0, positive=True, maximum=10.0, unit="1",
                               doc=f"True {name} × this too (one inertia alone, as a "
                                   f"campaign disperses it).")
           for j, name in (("jxx", "J_xx"), ("jyy", "J_yy"), ("jzz", "J_zz"))},
        ct_scale=Field("float", default=1.0, positive=True, maximum=10.0, unit="1",
                       doc="True rotor thrust coefficient c_t = the vehicle's × this."),
        cd_scale=Field("float", default=1.0, positive=True, maximum=10.0, unit="1",
                       doc="True rotor drag-torque coefficient c_d = the vehicle's × this."),
    ),
    "unmodelled": Table(
        "The unmodelled dynamics of Assumption 8.",
        enabled=Field("bool", default=False, doc=(
            "Puts the vehicle file's friction and gyroscopic moments (15), drag (16) and "
            "rotor inertia into the plant; off, they are zero.")),
    ),
    "wind": Field("table", default={"enabled": False},
                  doc="Dryden wind; its keys are listed under [wind]. Off when absent."),
    "aero_disturbance": Table(
        "The aerodynamic force of eq. (82) from the wind relative to the vehicle.",
        enabled=Field("bool", default=False, doc=OFF),
        k_d=Field(**VEC3, default=[0.0, 0.0, 0.0], minimum=0.0, maximum=100.0, unit="N s²/m²",
                  doc="k_d per NED axis: d = -k_d (v - v_w)|v - v_w|."),
    ),
    "attitude_disturbance": Table(
        "The torques of eq. (83): A_i sin(ω_i t + φ_i) about each body axis from t_on on.",
        enabled=Field("bool", default=False, doc=OFF),
        t_on=Field("float", default=0.0, minimum=0.0, maximum=TIME_S, unit="s",
                   doc="Switch-on time."),
        amplitude=Field(**VEC3, default=[0.0, 0.0, 0.0], minimum=-1e3, maximum=1e3, unit="N m",
                        doc="A about roll, pitch, yaw."),
        omega=Field(**VEC3, default=[0.0, 0.0, 0.0], minimum=0.0, maximum=1e4, unit="rad/s",
                    doc="ω per axis."),
        phase=Field(**VEC3, default=[0.0, 0.0, 0.0], minimum=-math.tau, maximum=math.tau,
                    unit="rad", doc="φ per axis (π/2 makes a sine a cosine)."),
    ),
    "sensors": {
        "gyro": Table(
            "The gyro's error, eq. (84): measured = true + bias + N(0, sigma²) per sample.",
            enabled=Field("bool", default=False, doc=OFF),
            bias=Field(**VEC3, default=[0.0, 0.0, 0.0], minimum=-10.0, maximum=10.0,
                       unit="rad/s", doc="Bias per body axis."),
            sigma=Field("float", default=0.0, minimum=0.0, maximum=10.0, unit="rad/s",
                        doc="Standard deviation of the white noise, per sample."),
        ),
        # eq. (85), P = P_true + rand(.) P_e: "normal" reads rand(.) as (84)'s text reads it,
        # zero mean and unit std (sigma per axis); "uniform" as printed, MATLAB's rand on (0, 1)
        # (p_e per axis: an error between 0 and P_e, mean P_e/2).
        "position": Table(
            "The GPS/barometer position error, eq. (85): measured = true + error per sample.",
            enabled=Field("bool", default=False, doc=OFF),
            distribution=Field("str", default="normal", choices=("normal", "uniform"), doc=(
                "`normal`: error ~ N(0, sigma²); `uniform`: (85) as printed, an error between "
                "0 and p_e (mean p_e/2). Each reads only its own size; the other must be 0.")),
            sigma=Field(**VEC3, default=[0.0, 0.0, 0.0], minimum=0.0, maximum=100.0, unit="m",
                        doc="Standard deviation per axis [x, y, z], with `normal`."),
            p_e=Field(**VEC3, default=[0.0, 0.0, 0.0], minimum=0.0, maximum=100.0, unit="m",
                      doc="P_e per axis [x, y, z], with `uniform`."),
        ),
        # Not in the paper (its eq. 85 errs the position only): the GPS velocity's error, for
        # the controllers that read it (FCS1-3; FCS4 is velocity-free).
        "velocity": Table(
            "The GPS velocity's error (not in the paper): measured = true + N(0, sigma²); read "
            "by FCS1-3, not by FCS4, which is velocity-free.",
            enabled=Field("bool", default=False, doc=OFF),
            sigma=Field(**VEC3, default=[0.0, 0.0, 0.0], minimum=0.0, maximum=50.0, unit="m/s",
                        doc="Standard deviation per NED axis, per sample."),
        ),
    },
    # Per-controller choices: [controllers.fcs4] param_set = "25hz", [controllers.fcs4.params] ...
    "controllers": Field("table", default={}, doc=(
        "Per controller, `[controllers.NAME]` with the keys under [controllers.NAME].")),
    # Link faults (pil_bench.link.faults), all off by default; the CLI's --loss etc. override.
    "faults": Table(
        "Link faults, each direction on its own; the command line's `--loss` etc. override.",
        **{name: Field("float", default=0.0, minimum=lo, maximum=hi,
                       unit="ms" if name.endswith("_ms") else "1", doc=what[:1].upper() + what[1:]
                       + ".") for name, (lo, hi, what) in FAULT_FIELDS.items()}),
}

CONTROLLER_SCHEMA = Table(
    "The choices for one controller NAME (fcs1 ... fcs4), used when it is the one flown.",
    param_set=Field("str", default="", doc=(
        "One of the controller's parameter sets (docs/fcs1.md, docs/fcs2_fcs3.md, "
        "docs/fcs4.md); empty: its default set. `--param-set` overrides it.")),
    params=Field("table", default={}, doc=(
        "Parameters over the set, `NAME = value`, named as the controller names them; an "
        "unknown one is refused. `--param NAME=VALUE` overrides them.")),
)

VEHICLE_SCHEMA = {
    "table1": Table(
        "The quadrotor's Table 1 of the paper: the nominal values the autopilot is also "
        "configured with.",
        mass=Field("float", positive=True, maximum=1000.0, unit="kg", doc="Mass m."),
        arm=Field("float", positive=True, maximum=10.0, unit="m",
                  doc="Moment arm l of eq. (13): centre to each rotor."),
        jxx=Field("float", positive=True, maximum=1e4, unit="kg m²", doc="Inertia J_xx."),
        jyy=Field("float", positive=True, maximum=1e4, unit="kg m²", doc="Inertia J_yy."),
        jzz=Field("float", positive=True, maximum=1e4, unit="kg m²", doc="Inertia J_zz."),
        g=Field("float", positive=True, maximum=30.0, unit="m/s²", doc="Gravity."),
    ),
    "rotor": Table(
        "The four rotors (PX4 quad-X): thrust c_t ω² and drag torque c_d ω² each (eqs. 12-13).",
        omega_max=Field("float", positive=True, maximum=1e5, unit="rad/s",
                        doc="Rotor speed at full command (1); a command c asks c × omega_max."),
        ct=Field("float", positive=True, maximum=1.0, unit="N s²/rad²",
                 doc="Thrust coefficient c_t."),
        cd=Field("float", positive=True, maximum=1.0, unit="N m s²/rad²",
                 doc="Drag-torque coefficient c_d."),
        inertia=Field("float", minimum=0.0, maximum=1.0, unit="kg m²", doc=(
            "Rotor inertia J_r of the gyroscopic term of eq. (10); in the plant only with "
            "`[unmodelled] enabled`.")),
        time_constant=Field("float", default=0.0, minimum=0.0, maximum=10.0, unit="s", doc=(
            "First-order lag of each rotor's speed; 0: the speed follows the command at once "
            "(the paper's model).")),
    ),
    "friction": Table(
        "Aerodynamic friction moments of eq. (10), -c ω|ω| about each axis; in the plant only "
        "with `[unmodelled] enabled`.",
        c_phi=Field("float", minimum=0.0, maximum=100.0, unit="N m s²/rad²", doc="About roll."),
        c_theta=Field("float", minimum=0.0, maximum=100.0, unit="N m s²/rad²",
                      doc="About pitch."),
        c_psi=Field("float", minimum=0.0, maximum=100.0, unit="N m s²/rad²", doc="About yaw."),
    ),
    "drag": Table(
        "Translational drag K_a of eqs. (11) and (16), -k v per NED axis; in the plant only with "
        "`[unmodelled] enabled`.",
        k_x=Field("float", minimum=0.0, maximum=1e3, unit="N s/m", doc="Along north."),
        k_y=Field("float", minimum=0.0, maximum=1e3, unit="N s/m", doc="Along east."),
        k_z=Field("float", minimum=0.0, maximum=1e3, unit="N s/m", doc="Along down."),
    ),
    "limits": Table(
        "When a flight ends \"diverged\" instead of flying on.",
        crash_speed=Field("float", default=3.0, positive=True, maximum=100.0, unit="m/s",
                          doc="A touchdown faster than this breaks the vehicle."),
        crash_tilt_deg=Field("float", default=30.0, positive=True, maximum=90.0, unit="deg",
                             doc="Resting on the ground tilted past this, a propeller strikes."),
        lost_distance=Field("float", default=50.0, positive=True, maximum=2 * HORIZONTAL_M,
                            unit="m",
                            doc="Farther than this from its reference the vehicle is lost."),
    ),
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
            return _toml(fh.read())
    except ConfigError as err:
        raise err.in_file(str(path)) from None
    except OSError as err:
        raise ConfigError("file", f"cannot be read: {err.strerror}", str(path)) from None


def _toml(raw: bytes, key: str = "file") -> dict:
    """TOML text parsed by tomllib; what it cannot read is a ConfigError, never a traceback."""
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as err:
        raise ConfigError(key, f"is not UTF-8 text (byte {raw[err.start]:#04x} at offset "
                               f"{err.start})") from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(key, f"is not valid TOML: {err}") from None
    except RecursionError:
        raise ConfigError(key, "is nested too deeply to be read (arrays or tables within "
                               "each other thousands deep)") from None


def _find_vehicle(name: str, scenario_path: Path) -> Path:
    here = scenario_path.parent
    candidates = (Path(name), here / "vehicles" / f"{name}.toml", here / f"{name}.toml")
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    from mavhil.airframes import names, vehicle_file

    shipped = vehicle_file(name)
    if shipped is not None:
        return shipped
    looked = ", ".join(str(c) for c in candidates)
    raise ConfigError("vehicle", f"no vehicle file {name!r}: not {looked}, nor a vehicle "
                      f"installed with the bench ({', '.join(names())})", str(scenario_path))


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
            raise ConfigError("--set", f"{key}: {text[:60]!r} is not a TOML value (a number, "
                                       f"true or false, a [list] or a \"quoted string\")") from None
        except RecursionError:
            raise ConfigError("--set", f"{key}: the value is nested too deeply to be "
                                       f"read") from None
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
        from . import trajectory  # numpy and scipy: only when a scenario is read

        data["trajectory"] = trajectory.check(data["trajectory"], path.parent)
        for cname, ctable in data["controllers"].items():
            choice = validate(ctable, CONTROLLER_SCHEMA, f"controllers.{cname}.")
            loopback.check(cname, choice["param_set"] or None, choice["params"],
                           f"controllers.{cname}.params.")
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
    """A control rate within the scenario's ``rate`` range, or ConfigError under ``key``."""
    return check_field(key, rate, SCENARIO_SCHEMA["rate"])
