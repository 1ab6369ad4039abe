"""docs/campaigns.md, rendered from the campaign schema the loader validates with (spec.py) and
the prose of doc.md beside this file: ``python -m pil_bench.campaign.doc > docs/campaigns.md``.
tests/test_campaign.py checks the committed page is current."""

from __future__ import annotations

import sys
from importlib import resources

from ..schema_doc import _table
from . import spec

PARTS = {"top": lambda: _table(spec.SCHEMA),
         "controllers": lambda: f"{spec.CONTROLLER.doc}\n\n{_table(spec.CONTROLLER)}",
         "dispersions": lambda: f"{spec.DISPERSION.doc}\n\n{_table(spec.DISPERSION)}",
         "search": lambda: (f"{spec.SEARCH.doc}\n\n{_table(spec.SEARCH)}\n\n"
                            f"#### [search.gains.NAME]\n\n{spec.GAIN.doc}\n\n"
                            f"{_table(spec.GAIN)}")}


def render() -> str:
    template = resources.files("pil_bench.campaign").joinpath("doc.md").read_text(
        encoding="utf-8")
    lines = []
    for line in template.splitlines():
        name = line[2:-2] if line.startswith("@@") and line.endswith("@@") else None
        lines.append(PARTS[name]() if name else line)
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.stdout.write(render())
