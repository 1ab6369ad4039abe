"""docs/scenarios.md is the page the schema renders now, and the schema says what each key is:
every field has a meaning, every number a unit ("1" when it has none)."""

from pathlib import Path

import pytest

from pil_bench import schema_doc
from pil_bench.scenario import CONTROLLER_SCHEMA, SCENARIO_SCHEMA, VEHICLE_SCHEMA
from pil_bench.schema import Field
from pil_bench.trajectory import KINDS, schema
from pil_bench.wind import FIELDS as WIND_FIELDS

ROOT = Path(__file__).resolve().parents[1]
SCHEMAS = {"scenario": SCENARIO_SCHEMA, "vehicle": VEHICLE_SCHEMA, "controllers": CONTROLLER_SCHEMA,
           "wind": WIND_FIELDS} | {f"trajectory {k}": schema(k) for k in KINDS}


def test_the_committed_page_is_what_the_schema_renders():
    page = (ROOT / "docs" / "scenarios.md").read_text(encoding="utf-8")
    assert page == schema_doc.render(), (
        "docs/scenarios.md is stale: python -m pil_bench.schema_doc > docs/scenarios.md")


def _fields(table: dict, prefix: str = ""):
    for key, spec in table.items():
        if isinstance(spec, Field):
            yield prefix + key, spec
        else:
            yield from _fields(spec, f"{prefix}{key}.")


@pytest.mark.parametrize("name", SCHEMAS)
def test_every_field_has_a_meaning_and_every_number_a_unit(name):
    for key, f in _fields(SCHEMAS[name]):
        assert f.doc, f"{name}: {key} has no doc"
        if f.kind in ("float", "vec", "vec_list"):
            assert f.unit, f"{name}: {key} has no unit"


def test_the_page_names_every_key():
    page = schema_doc.render()
    for name, table in SCHEMAS.items():
        for key, _ in _fields(table):
            assert f"| `{key.rsplit('.', 1)[-1]}` |" in page, (name, key)
