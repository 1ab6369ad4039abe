"""The paper's claims counted over a campaign (pil-campaign with ``study = "tsmbaadc"``): each
claim of paper.toml judged at every sample from the table's row of each controller, as the
single-flight report judges it (judge.claims' rules on the row's ISE, IADU and chatter index),
and the proposed controller's ISE against its nearest rival's paired sample by sample (the same
draws and seed: judge._paired's one-sided Wilcoxon signed-rank test)."""

from __future__ import annotations

import math

import numpy as np

from . import judge, paper


def claims(rows: list[dict]) -> list[dict]:
    """One scenario's rows judged: per claim its text, the samples where it holds and where it
    does not (samples missing a controller it names are left out), and for a claim of the
    smallest ISE the paired test. A controller flown by several entries is judged by its
    first."""
    first: dict[str, str] = {}
    for r in rows:
        first.setdefault(r["controller"], r["label"])
    by: dict[int, dict] = {}
    for r in rows:
        if r["label"] == first[r["controller"]]:
            by.setdefault(r["sample"], {})[r["controller"]] = r
    out = []
    for key, claim in paper.claims().items():
        held, not_held = set(), set()
        for s, cell in by.items():
            verdict = _judge(claim, cell)
            if verdict is not None:
                (held if verdict else not_held).add(s)
        paired = _paired(claim, by) if claim["kind"] == "smallest" else None
        out.append({"claim": key, "text": claim["text"], "held_at": held,
                    "not_held_at": not_held, "paired": paired})
    return out


def _ok(r: dict) -> bool:
    return r["status"] == "completed"


def _judge(claim: dict, cell: dict) -> bool | None:
    kind = claim["kind"]
    if kind == "smallest":
        me, a = claim["who"], f"ise_{claim['axis']}"
        if me not in cell or len(cell) < 2:
            return None
        return _ok(cell[me]) and all(cell[me][a] < r[a] for c, r in cell.items()
                                     if c != me and _ok(r))
    if kind == "order":
        order, u = claim["order"], claim["input"]
        if not all(c in cell for c in order):
            return None
        iadu_of = {c: {u: cell[c][f"iadu_{u}"]} for c in order}
        return all(_ok(cell[c]) for c in order) and judge.iadu_ordered(iadu_of, u, order)
    who = claim["who"]
    if who not in cell:
        return None
    chatter = [cell[who][k] for k in cell[who] if k.startswith("chatter_")]
    if kind == "free_of_chattering":
        return _ok(cell[who]) and all(x < judge.CHATTER_LIMIT for x in chatter)
    return max(chatter) >= judge.CHATTER_LIMIT  # "chatters"


def _paired(claim: dict, by: dict) -> dict | None:
    """The proposed one against the other controller of smallest median ISE on the claim's
    axis, over the samples where both completed."""
    me, a = claim["who"], f"ise_{claim['axis']}"
    others = {c for cell in by.values() for c in cell if c != me}
    medians = {c: np.median([cell[c][a] for cell in by.values() if c in cell and _ok(cell[c])]
                            or [math.inf]) for c in others}
    if not medians:
        return None
    rival = min(sorted(medians), key=medians.get)
    pairs = [(cell[me][a], cell[rival][a]) for cell in by.values()
             if me in cell and rival in cell and _ok(cell[me]) and _ok(cell[rival])]
    if len(pairs) < 2:
        return None
    p = judge._paired([x for x, _ in pairs], [y for _, y in pairs], rival)
    return {"who": me, "rival": rival, "pairs": p["seeds"], "lower_at": p["fcs4_lower_at"],
            "ratio_median": p["ratio_median"], "lower": p["lower"], "p_value": p["p_value"]}
