"""docs/campaigns.md, rendered from the campaign schema the loader validates with (spec.py) and
the prose of doc.md beside this file: ``python -m pil_bench.campaign.doc > docs/campaigns.md``.
tests/test_campaign.py checks the committed page is current."""

from __future__ import annotations

import sys

from ..schema_doc import _table, render_template
from . import spec

PARTS = {"top": lambda: _table(spec.SCHEMA),
         "controllers": lambda: f"{spec.CONTROLLER.doc}\n\n{_table(spec.CONTROLLER)}",
         "dispersions": lambda: f"{spec.DISPERSION.doc}\n\n{_table(spec.DISPERSION)}",
         "search": lambda: (f"{spec.SEARCH.doc}\n\n{_table(spec.SEARCH)}\n\n"
                            f"#### [search.gains.NAME]\n\n{spec.GAIN.doc}\n\n"
                            f"{_table(spec.GAIN)}")}


def render() -> str:
    return render_template("pil_bench.campaign", "doc.md", PARTS)


if __name__ == "__main__":
    sys.stdout.write(render())
