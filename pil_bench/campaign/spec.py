"""A campaign file (TOML, data only), checked whole before any flight: every refusal is one line
naming the file, the key and what is wrong (the scenario's rules, pil_bench.schema).

A dispersion is a dotted scenario key (as ``--set`` takes it; ``KEY[i]`` for one element of a
vector) drawn per sample from a distribution whose whole support must lie in the key's own
range, so that no draw can be refused once flights have started.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError
from ..link.faults import FAULT_FIELDS
from ..recorder import name_problem
from ..scenario import SCENARIO_SCHEMA
from ..schema import Field, Table, validate
from ..wind import FIELDS as WIND_FIELDS

DISTRIBUTIONS = {
    "uniform": "every value in [low, high] alike",
    "loguniform": "log-uniform on [low, high], low > 0 (a gain over decades)",
    "normal": "N(mean, sigma²) truncated to [low, high]",
    "choice": "one of `values`, each alike",
}
METRICS = ("ise_x", "ise_y", "ise_z", "iadu_u_z", "iadu_u_phi", "iadu_u_theta", "iadu_u_psi")

SCHEMA = {
    "name": Field("str", check=name_problem, doc=(
        "Names the campaign's folder `<--out>/campaign-<name>/` (its table, report, kept runs).")),
    "description": Field("str", default="(no description)", doc="One line of prose."),
    "seed": Field("int", minimum=0, maximum=2**63 - 1, doc=(
        "Seed of the whole campaign: sample i's draws and its flights' seed come from streams "
        "keyed by (seed, scenario, i), so the same file flies the same flights and table "
        "whatever the number of workers or the order they finish in.")),
    "samples": Field("int", minimum=1, maximum=1_000_000, doc=(
        "Samples per scenario: each is one set of draws and one run seed, flown by every "
        "controller entry (so flights of one sample are paired).")),
    "scenarios": Field("list", doc="Scenario names or paths, as pil-run takes them."),
    "duration": Field("float", default=None, positive=True, maximum=86400.0, unit="s",
                      doc="Flight time; unset: each scenario's."),
    "rate": Field("float", default=None, minimum=1.0, maximum=2000.0, unit="Hz",
                  doc="Control rate; unset: each scenario's."),
    "link": Field("str", default="auto", choices=("auto", "direct", "inproc"), doc=(
        "`direct`: the autopilot in the worker handed the messages' values (the fast flights; "
        "bit for bit inproc's numbers); `inproc`: every value as MAVLink bytes; `auto`: direct "
        "unless link faults are on or dispersed, which need bytes.")),
    "set": Field("table", default={}, doc=(
        "Scenario values fixed for every flight, `\"KEY\" = value` as `--set` takes them "
        "(e.g. `\"uncertainty.enabled\" = true` before dispersing `uncertainty.mass_scale`).")),
    "controllers": Field("list", doc=(
        "`[[controllers]]`: who flies every sample; the keys under [[controllers]].")),
    "dispersions": Field("table", default={}, doc=(
        "`[dispersions.\"KEY\"]`: a scenario key drawn per sample; the keys under "
        "[dispersions.KEY].")),
    "study": Field("str", default="", doc=(
        "A study whose claims the report counts over the campaign, sample by sample "
        "(`tsmbaadc`: the paper's; its module `pil_bench.studies.<study>.campaign` judges "
        "them); empty: none.")),
    "search": Field("table", default={}, doc=(
        "The gain search of `pil-campaign --search`; the keys under [search].")),
}

CONTROLLER = Table(
    "One entry of `[[controllers]]`: a controller and its parameters, flown on every sample.",
    name=Field("str", doc="fcs1 ... fcs4."),
    param_set=Field("str", default="", doc=(
        "A parameter set of the controller, or a parameter-set file (`*.toml`, as "
        "`pil-campaign --search` writes one, read beside the campaign file); empty: the "
        "scenario's choice, else the controller's default.")),
    params=Field("table", default={}, doc="Parameters over the set, `NAME = value`."),
    label=Field("str", default="", check=lambda v: name_problem(v) if v else None, doc=(
        "Names the entry in the table and the report (default: the controller, with its set "
        "when it is given); two entries need two labels.")),
)

DISPERSION = Table(
    "How one scenario key is drawn per sample. The distribution's whole support must lie in "
    "the key's range (docs/scenarios.md).",
    distribution=Field("str", choices=tuple(DISTRIBUTIONS), doc="; ".join(
        f"`{k}`: {v}" for k, v in DISTRIBUTIONS.items()) + "."),
    low=Field("float", default=None, doc="Lower end (uniform, loguniform, normal)."),
    high=Field("float", default=None, doc="Upper end (uniform, loguniform, normal)."),
    mean=Field("float", default=None, doc="Mean (normal)."),
    sigma=Field("float", default=None, positive=True, doc="Standard deviation (normal)."),
    values=Field("vec", default=None, doc="The values (choice)."),
)

SEARCH = Table(
    "`pil-campaign --search`: an Optuna search (TPE, seeded by the campaign's seed) over gains "
    "of one controller entry, each trial flown on every sample of the campaign.",
    controller=Field("str", doc="The label of the `[[controllers]]` entry searched."),
    trials=Field("int", default=30, minimum=1, maximum=100_000, doc="Trials of the search."),
    held_back=Field("int", default=10, minimum=1, maximum=1_000_000, doc=(
        "Samples after the campaign's (indices samples ... samples + held_back - 1, never "
        "searched on) on which the best set and the entry as given are flown to measure how "
        "the best set holds.")),
    objective=Field("list", default=["ise_x", "ise_y"], doc=(
        "Columns of the table summed per flight, the mean over flights minimised: of "
        + ", ".join(f"`{m}`" for m in METRICS) + ".")),
    lost_cost=Field("float", default=1000.0, positive=True, doc=(
        "What a flight that does not complete costs in the objective.")),
    set_name=Field("str", default="searched", check=name_problem, doc=(
        "The best set is written as `<set_name>.toml` in the campaign's folder.")),
    gains=Field("table", default={}, doc=(
        "`[search.gains.NAME]` with `low`, `high` and `log` (true: searched on a log scale).")),
)

GAIN = Table(
    "One gain of the search.",
    low=Field("float", doc="Lowest value tried."),
    high=Field("float", doc="Highest value tried."),
    log=Field("bool", default=False, doc="Searched on a log scale (low > 0)."),
)

_INDEX = re.compile(r"^(?P<key>[^\[\]]+?)(\[(?P<i>\d+)\])?$")


@dataclass(frozen=True)
class Dispersion:
    key: str  # dotted scenario key, without the index
    index: int | None  # element of a vector key
    distribution: str
    low: float | None
    high: float | None
    mean: float | None
    sigma: float | None
    values: tuple | None

    @property
    def name(self) -> str:
        """Its column in the table."""
        return self.key + (f"[{self.index}]" if self.index is not None else "")


@dataclass(frozen=True)
class Entry:
    controller: str
    param_set: str | None
    params: dict
    label: str
    file: str | None = None  # the parameter-set file the set came from


@dataclass(frozen=True)
class Campaign:
    path: Path
    data: dict  # validated, defaults filled
    scenarios: tuple  # pil_bench.scenario.Scenario, with [set] applied
    entries: tuple  # Entry
    dispersions: tuple  # Dispersion
    link: str  # direct or inproc

    @property
    def name(self) -> str:
        return self.data["name"]


def read(path: Path) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError("file", f"is not valid TOML: {err}", str(path)) from None
    except OSError as err:
        raise ConfigError("file", f"cannot be read: {err.strerror}", str(path)) from None


def load(path: Path | str) -> Campaign:
    """Read and check a campaign file, its scenarios and controllers; ConfigError names the
    file, the key and the reason."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError("campaign", f"no campaign file {str(path)!r}")
    try:
        return _load(path, read(path))
    except ConfigError as err:
        raise (err if err.file else err.in_file(str(path))) from None


def _load(path: Path, raw: dict) -> Campaign:
    from ..link import loopback
    from ..scenario import load_scenario

    data = validate(raw, SCHEMA)
    fixed = {str(k): v for k, v in data["set"].items()}
    scenarios = []
    for i, name in enumerate(data["scenarios"]):
        if not isinstance(name, str) or not name:
            raise ConfigError(f"scenarios[{i}]", f"must be a scenario name or path, got {name!r}")
        local = path.parent / name
        sc = load_scenario(str(local) if local.is_file() else name, fixed)
        scenarios.append(sc)
    names = [s.name for s in scenarios]
    if len(set(names)) < len(names):
        raise ConfigError("scenarios", f"names a scenario twice ({', '.join(names)})")
    entries = [_entry(i, e, path, loopback) for i, e in enumerate(data["controllers"])]
    labels = [e.label for e in entries]
    twice = sorted({lb for lb in labels if labels.count(lb) > 1})
    if twice:
        raise ConfigError("controllers", f"two entries are labelled {twice[0]!r}: give each a "
                                         f"label of its own")
    dispersions = [_dispersion(k, v, scenarios) for k, v in data["dispersions"].items()]
    faulty = any(d.key.startswith("faults.") for d in dispersions) or any(
        any(v for v in s.data["faults"].values()) for s in scenarios)
    link = data["link"]
    if link == "direct" and faulty:
        raise ConfigError("link", "direct carries no bytes: link faults (on in a scenario or "
                                  "dispersed) need link = \"inproc\" or \"auto\"")
    if link == "auto":
        link = "inproc" if faulty else "direct"
    if data["search"]:
        _check_search(data["search"], entries)
    if data["study"]:
        import importlib.util

        if not data["study"].isidentifier() or importlib.util.find_spec(
                f"pil_bench.studies.{data['study']}.campaign") is None:
            raise ConfigError("study", f"no study {data['study']!r} with claims for a campaign "
                                       f"(pil_bench/studies/<study>/campaign.py)")
    return Campaign(path, data, tuple(scenarios), tuple(entries), tuple(dispersions), link)


def _entry(i: int, raw, path: Path, loopback) -> Entry:
    where = f"controllers[{i}]."
    e = validate(raw, CONTROLLER, where)
    name = e["name"]
    if name not in loopback.controllers():
        raise ConfigError(where + "name", f"unknown controller {name!r}; known: "
                                          f"{', '.join(loopback.controllers())}")
    pset, params, file = e["param_set"] or None, dict(e["params"]), None
    if pset and pset.endswith(".toml"):
        file = str((path.parent / pset).resolve())
        try:
            got = loopback.param_set_file(file)
        except ConfigError as err:
            raise ConfigError(where + "param_set", err.reason) from None
        if got["controller"] != name:
            raise ConfigError(where + "param_set", f"{pset} is a set of {got['controller']}, "
                                                   f"not of {name}")
        pset, params = got["base"], got["params"] | params
    try:
        loopback.check(name, pset, params)
    except ConfigError as err:
        raise ConfigError(where + ("params" if "parameter " in err.reason else "param_set"),
                          err.reason) from None
    label = e["label"] or (name + (f"-{Path(file).stem if file else pset}" if pset else ""))
    return Entry(name, pset, params, label, file)


def _field(key: str, scenarios) -> Field:
    """The schema's Field of a dotted scenario key (ConfigError if it names no number)."""
    parts = key.split(".")
    if parts[0] == "wind" and len(parts) == 2 and parts[1] in WIND_FIELDS:
        return WIND_FIELDS[parts[1]]
    if parts[0] == "controllers" and len(parts) == 4 and parts[2] == "params":
        from ..link import loopback

        if parts[1] not in loopback.controllers():
            raise ConfigError("key", f"no controller {parts[1]!r}")
        return Field("float", doc="a controller parameter")
    if parts[0] == "faults" and len(parts) == 2 and parts[1] in FAULT_FIELDS:
        lo, hi, _ = FAULT_FIELDS[parts[1]]
        return Field("float", minimum=lo, maximum=hi)
    node = SCENARIO_SCHEMA
    for part in parts:
        node = node.get(part) if isinstance(node, dict) else None
        if node is None:
            break
    if not isinstance(node, Field) or node.kind not in ("float", "int", "vec"):
        raise ConfigError("key", "is not a number of a scenario (docs/scenarios.md); a "
                                 "dispersion draws a number, e.g. \"wind.w20\", "
                                 "\"uncertainty.mass_scale\", \"sensors.gyro.bias[0]\"")
    return node


def _dispersion(key: str, raw, scenarios) -> Dispersion:
    where = f"dispersions.{key}"
    m = _INDEX.match(key)
    if not m:
        raise ConfigError(where, "expected a dotted scenario key, KEY or KEY[i]")
    try:
        f = _field(m["key"], scenarios)
    except ConfigError as err:
        raise ConfigError(where, err.reason) from None
    index = int(m["i"]) if m["i"] is not None else None
    if (f.kind == "vec") != (index is not None) or (index is not None and index >= (f.size or 0)):
        raise ConfigError(where, f"{m['key']} is a vector of {f.size}: draw one element, "
                                 f"{m['key']}[0] ... [{(f.size or 1) - 1}]"
                          if f.kind == "vec" else f"{m['key']} is a number, not a vector")
    d = validate(raw, DISPERSION, where + ".")
    kind = d["distribution"]
    need = {"uniform": ("low", "high"), "loguniform": ("low", "high"),
            "normal": ("mean", "sigma", "low", "high"), "choice": ("values",)}[kind]
    for k in DISPERSION:
        if k != "distribution" and (d[k] is None) == (k in need):
            raise ConfigError(f"{where}.{k}", f"is {'required' if k in need else 'not read'} "
                                              f"with distribution = {kind!r}")
    ends = list(d["values"]) if kind == "choice" else [d["low"], d["high"]]
    if kind != "choice" and not d["low"] < d["high"]:
        raise ConfigError(f"{where}.high", f"must be above low ({d['low']:g}), got {d['high']:g}")
    if kind == "loguniform" and d["low"] <= 0:
        raise ConfigError(f"{where}.low", f"must be positive for loguniform, got {d['low']:g}")
    for end, v in zip(("low", "high") if kind != "choice" else ["values"] * len(ends), ends):
        reason = _outside(f, v)
        if reason:
            raise ConfigError(f"{where}.{end}", f"{v:g} is outside {m['key']}'s range ({reason})")
        if f.kind == "int" and v != int(v):
            raise ConfigError(f"{where}.{end}", f"{m['key']} is an integer, got {v:g}")
    table = ".".join(m["key"].split(".")[:-1])
    for sc in scenarios:  # a source switched off would fly its draws unused
        node = sc.data
        for part in table.split(".") if table else []:
            node = node.get(part, {}) if isinstance(node, dict) else {}
        if isinstance(node, dict) and node.get("enabled") is False:
            raise ConfigError(where, f"{sc.name} has [{table}] off, so the draws would not be "
                                     f"flown: set \"{table}.enabled\" = true under [set]")
    return Dispersion(m["key"], index, kind, d["low"], d["high"], d["mean"], d["sigma"],
                      tuple(d["values"]) if d["values"] is not None else None)


def _outside(f: Field, v: float) -> str | None:
    if not math.isfinite(v):
        return "a finite number"
    if f.positive and v <= 0:
        return "> 0"
    if f.minimum is not None and v < f.minimum:
        return f"at least {f.minimum:g}"
    if f.maximum is not None and v > f.maximum:
        return f"at most {f.maximum:g}"
    return None


def _check_search(raw: dict, entries) -> None:
    s = validate(raw, SEARCH, "search.")
    labels = {e.label: e for e in entries}
    if s["controller"] not in labels:
        raise ConfigError("search.controller", f"no [[controllers]] entry labelled "
                                               f"{s['controller']!r}; labels: "
                                               f"{', '.join(labels)}")
    bad = [m for m in s["objective"] if m not in METRICS]
    if bad:
        raise ConfigError("search.objective", f"unknown {bad[0]!r}; known: {', '.join(METRICS)}")
    if not s["gains"]:
        raise ConfigError("search.gains", "names no gain: [search.gains.NAME] low, high")
    from ..link import loopback

    entry = labels[s["controller"]]
    known = loopback.parameter_sets(entry.controller)[
        entry.param_set or loopback.default_set(entry.controller)]
    for name, g in s["gains"].items():
        where = f"search.gains.{name}"
        if name not in known:
            raise ConfigError(where, f"{entry.controller} has no parameter {name!r}")
        g = validate(g, GAIN, where + ".")
        if not g["low"] < g["high"]:
            raise ConfigError(where + ".high", f"must be above low ({g['low']:g})")
        if g["log"] and g["low"] <= 0:
            raise ConfigError(where + ".low", "must be positive on a log scale")


def search(c: Campaign) -> dict:
    """The [search] table checked, defaults filled."""
    s = validate(c.data["search"], SEARCH, "search.")
    s["gains"] = {k: validate(v, GAIN, f"search.gains.{k}.") for k, v in s["gains"].items()}
    return s

