"""The paper's claims counted over a campaign (pil-campaign with ``study = "tsmbaadc"``): each
claim of paper.toml judged at every sample from the table's row of each controller by the
single-flight report's own rules (judge.claims, on the row's ISE, IADU and chatter parts read
back through campaign.fly.measures), and the proposed controller's ISE against its nearest
rival's paired sample by sample (the same draws and seed: judge._paired's one-sided Wilcoxon
signed-rank test)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from ...campaign.fly import measures
from . import judge, paper


def claims(rows: list[dict]) -> list[dict]:
    """One scenario's rows judged: per claim its text, the samples where it holds and where it
    does not (samples missing a controller it names are left out, and a claim of the smallest
    ISE where its controller has no rival), and for a claim of the smallest ISE the paired
    test. A controller flown by several entries is judged by its first."""
    first: dict[str, str] = {}
    for r in rows:
        first.setdefault(r["controller"], r["label"])
    by: dict[int, dict] = {}
    for r in rows:
        if r["label"] == first[r["controller"]]:
            by.setdefault(r["sample"], {})[r["controller"]] = r
    # each row's metrics read back once, for the verdicts and the paired tests alike
    m = {s: {c: measures(r) for c, r in cell.items()} for s, cell in by.items()}
    verdicts = {s: _judge(cell, m[s]) for s, cell in by.items()}
    out = []
    for key, claim in paper.claims().items():
        held = {s for s, v in verdicts.items() if v.get(key) is True}
        not_held = {s for s, v in verdicts.items() if v.get(key) is False}
        paired = _paired(claim, by, m) if claim["kind"] == "smallest" else None
        out.append({"claim": key, "text": claim["text"], "held_at": held,
                    "not_held_at": not_held, "paired": paired})
    return out


def _ok(r: dict) -> bool:
    return r["status"] == "completed"


def _judge(cell: dict, m: dict) -> dict:
    """{claim key: held} of one sample's rows (``m``: their measures), the claims it can
    judge."""
    order = judge._order(cell)
    by = {c: SimpleNamespace(ise=m[c]["ise"]) for c in order}
    held, _ = judge.claims(cell[order[0]]["scenario"], order, by,
                           {c: cell[c]["status"] for c in order},
                           {c: m[c]["iadu"] for c in order}, {c: m[c]["chatter"] for c in order})
    return held


def _paired(claim: dict, by: dict, m: dict) -> dict | None:
    """The proposed one against the other controller of smallest median ISE on the claim's
    axis, over the samples where both completed (``m``: each row's measures, as ``by``)."""
    me, axis = claim["who"], claim["axis"]
    others = {c for cell in by.values() for c in cell if c != me}
    medians = {c: np.median([m[s][c]["ise"][axis] for s, cell in by.items()
                             if c in cell and _ok(cell[c])] or [math.inf]) for c in others}
    if not medians:
        return None
    rival = min(sorted(medians), key=medians.get)
    pairs = [(m[s][me]["ise"][axis], m[s][rival]["ise"][axis]) for s, cell in by.items()
             if me in cell and rival in cell and _ok(cell[me]) and _ok(cell[rival])]
    if len(pairs) < 2:
        return None
    p = judge._paired([x for x, _ in pairs], [y for _, y in pairs], rival)
    return {"who": me, "rival": rival, "pairs": p["seeds"], "lower_at": p["fcs4_lower_at"],
            "ratio_median": p["ratio_median"], "lower": p["lower"], "p_value": p["p_value"]}
