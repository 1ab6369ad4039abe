"""The paper's printed values, names and claims (paper.toml), read once."""

from __future__ import annotations

import tomllib
from functools import cache
from pathlib import Path

from ...metrics import WRENCH

AXES = ("x", "y", "z")


@cache
def data() -> dict:
    return tomllib.loads((Path(__file__).parent / "paper.toml").read_text(encoding="utf-8"))


def proposed() -> str:
    """The controller the paper proposes (Table 2's FCS 4)."""
    return data()["proposed"]


def rate() -> float:
    """The paper's control rate, Hz (its fixed step, section 4.2)."""
    return float(data()["rate_hz"])


def paper_sets() -> dict[str, str]:
    """{controller: parameter set} of the controllers whose gains are the paper's own."""
    return dict(data()["paper_sets"])


def extension(claim: dict, scenario: str) -> str | None:
    """Why ``claim`` judged in ``scenario`` is the bench's extension, not the paper's claim;
    None where the paper makes it."""
    scope = claim.get("scenarios")
    return None if scope is None or scenario in scope else claim["extension"]


def label(controller: str) -> str:
    return data()["labels"].get(controller, controller)


def printed(scenario: str) -> dict:
    """What the paper prints for ``scenario``: {"ise_table", "ise": {controller: [x, y, z]},
    "iadu": {controller: [u_z, u_phi, u_theta, u_psi]}, "z_reason"}; {} for a scenario it does
    not fly."""
    return data()["scenarios"].get(scenario, {})


@cache
def claims() -> dict[str, dict]:
    """Each claim the report judges, by its key in tables.json: its kind, whom it names, its
    axis or input, and its text as the paper makes it."""
    out = {}
    for c in data()["claims"]:
        if c["kind"] == "smallest":
            out |= {f"{c['name']}_{a}": c | {"axis": a, "text": c["text"].format(axis=a)}
                    for a in AXES}
        elif c["kind"] == "order":
            out |= {f"{c['name']}_{u}": c | {"input": u, "text": c["text"].format(input=u)}
                    for u in WRENCH}
        else:
            out[c["name"]] = c
    return out


def unstated(source: str) -> str | None:
    """What the paper leaves open about a source of error, None if it states its size."""
    return data()["unstated"].get(source)
