"""docs/scenarios.md, rendered from the schemas the loader validates with, so that the page says
what the code accepts: ``python -m pil_bench.schema_doc > docs/scenarios.md``.

The prose is ``schema_doc.md`` beside this file; each of its lines ``@@NAME@@`` is replaced by
the tables of that part (``PARTS``). tests/test_docs.py checks the committed page is current.
"""

from __future__ import annotations

import inspect
import json
import sys
from importlib import resources

from .scenario import CONTROLLER_SCHEMA, SCENARIO_SCHEMA, VEHICLE_SCHEMA
from .schema import Field, Table, range_text
from .trajectory import KIND, KINDS
from .trajectory.setpoints import CSV_COLUMNS, YAW_COLUMN
from .wind import FIELDS as WIND_FIELDS

TYPES = {"float": "number", "int": "integer", "bool": "true/false", "str": "string",
         "table": "table", "list": "list"}
HEAD = "| key | type | unit | default | range | meaning |\n|---|---|---|---|---|---|"


def _toml(v) -> str:
    """A default as it would be written in the file."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + "}"
    return str(v)


def _type(f: Field) -> str:
    if f.choices:
        return "one of " + ", ".join(f"`{json.dumps(c)}`" for c in f.choices)
    if f.kind == "vec":
        return f"{f.size} numbers" if f.size else "list of numbers"
    if f.kind == "vec_list":
        return f"list of [{f.size} numbers]"
    return TYPES[f.kind]


def _range(f: Field) -> str:
    text = range_text(f)
    per_element = isinstance(f.minimum, tuple) or isinstance(f.maximum, tuple)
    return f"each {text}" if text and f.kind in ("vec", "vec_list") and not per_element else text


def _default(f: Field) -> str:
    if f.required:
        return "required"
    return "unset" if f.default is None else f"`{_toml(f.default)}`"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _row(key: str, f: Field) -> str:
    return "| " + " | ".join(_cell(c) for c in (
        f"`{key}`", _type(f), f.unit, _default(f), _range(f), f.doc)) + " |"


def _table(fields: dict, prefix: str = "") -> str:
    """The Field rows of one table; its nested tables are left to _sections."""
    rows = [_row(prefix + k, f) for k, f in fields.items() if isinstance(f, Field)]
    return "\n".join([HEAD, *rows])


def _sections(schema: dict, level: str = "###", prefix: str = "") -> list[str]:
    """One section per table of the schema, nested tables by their dotted name."""
    out = []
    for key, spec in schema.items():
        if not isinstance(spec, dict):
            continue
        name = prefix + key
        if isinstance(spec, Table) or any(isinstance(f, Field) for f in spec.values()):
            doc = f"{spec.doc}\n\n" if isinstance(spec, Table) else ""
            out.append(f"{level} [{name}]\n\n{doc}{_table(spec)}")
        out += _sections(spec, level, f"{name}.")
    return out


def scenario_keys() -> str:
    return "\n\n".join([f"### Top level\n\n{_table(SCENARIO_SCHEMA)}", *_sections(SCENARIO_SCHEMA)])


def trajectory_keys() -> str:
    kinds = ", ".join(f"`{k}`" for k in KINDS)
    out = [f"{_table({'kind': KIND}, '')}\n\nThe kinds: {kinds}."]
    for kind, cls in KINDS.items():
        doc = inspect.cleandoc(cls.__doc__ or "")
        out.append(f"### kind = \"{kind}\"\n\n{doc}\n\n{_table(cls.schema)}")
    return "\n\n".join(out)


def wind_keys() -> str:
    return _table(WIND_FIELDS)


def controller_keys() -> str:
    return f"{CONTROLLER_SCHEMA.doc}\n\n{_table(CONTROLLER_SCHEMA)}"


def csv_columns() -> str:
    rows = [f"| `{name}` | {f.unit} | {_range(f)} | "
            f"{'optional' if name == YAW_COLUMN else 'required'} | {_cell(f.doc)} |"
            for name, f in CSV_COLUMNS.items()]
    return "\n".join(["| column | unit | range | | meaning |", "|---|---|---|---|---|", *rows])


def vehicle_keys() -> str:
    return "\n\n".join(_sections(VEHICLE_SCHEMA))


PARTS = {"scenario": scenario_keys, "trajectory": trajectory_keys, "wind": wind_keys,
         "controllers": controller_keys, "csv": csv_columns, "vehicle": vehicle_keys}


def render_template(package: str, template: str, parts: dict) -> str:
    """The prose file ``template`` of ``package`` with each line ``@@NAME@@`` replaced by
    ``parts[NAME]()``."""
    text = resources.files(package).joinpath(template).read_text(encoding="utf-8")
    lines = []
    for line in text.splitlines():
        name = line[2:-2] if line.startswith("@@") and line.endswith("@@") else None
        lines.append(parts[name]() if name else line)
    return "\n".join(lines) + "\n"


def render() -> str:
    return render_template("pil_bench", "schema_doc.md", PARTS)


if __name__ == "__main__":
    sys.stdout.write(render())
