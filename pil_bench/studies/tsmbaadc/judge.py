"""The paper's comparison judged from run folders into data, the content of tables.json: per
(scenario, rate) group, each controller's ISE (eq. 86) and IADU (eq. 87) beside the paper's
printed values, the chattering of its control, each of the paper's claims held or not with the
numbers that decide it, the claims counted over seeds, and, where a claim about the proposed
controller is not held, what the flights beside the comparison (sources off, sizes scaled,
a finer step, other readings) measure about why. Numbers and verdicts only: render.py writes
the prose."""

from __future__ import annotations

import json
import math

import numpy as np

from ... import plant
from ...errors import BenchError
from ...metrics import WRENCH, band_gain, chatter, iadu, ise, wrench
from ...runs import RunData, finer, scaling
from . import paper, plan, theory

AXES = ("x", "y", "z")
EXPLAIN_AXES = ("x", "y")  # the axes of the acceptance: the proposed one smallest on x and y
# Sources whose signal the rows log per position axis, so that the report can measure how each
# controller passes it to the vehicle: source -> (unit of the gain, columns).
SOURCE_SIGNALS = {"sensors.position": ("m per m", {"x": "pos_err_x", "y": "pos_err_y"}),
                  "wind": ("m per m/s", {"x": "wind_n", "y": "wind_e"})}
PATH_BANDS = ((0.05, 0.2), (0.2, 0.5), (0.5, 1.0), (1.0, 2.0))  # Hz
WORSE = 3.0  # a flight this many times worse with a source off than as flown says nothing of
#              the gap's cause: it is a failure of its own
BEYOND = 3.0  # our figure and the paper's apart by more than this factor: the report says why


def _order(controllers) -> list[str]:
    """The controllers of a group in the registry's order (its names, sorted)."""
    return sorted(controllers)


def authority(r: RunData) -> dict:
    """What the run's rotors can produce per input (N, N m), from its resolved vehicle."""
    p = plant.PlantParams.from_vehicle(r.info["vehicle"]["resolved"])
    return dict(zip(WRENCH, plant.authority(p)))


def activity(r: RunData) -> tuple[dict, dict]:
    """Per input of one run: IADU (eq. 87), and its chattering in two parts (metrics.chatter:
    the switching, what repeats itself at a period of a few samples, and the broadband rest,
    as fractions of the input's authority, and the verdict)."""
    full = authority(r)
    u = {k: wrench(r.cols, k) for k in WRENCH}
    return {k: iadu(u[k]) for k in WRENCH}, {k: chatter(u[k], full[k]) for k in WRENCH}


def chattering_on(parts: dict) -> list[str]:
    """The inputs whose control chatters, of one run's chatter parts (activity)."""
    return [u for u in WRENCH if parts[u]["chattering"]]


def worst_switching(parts: dict) -> str:
    """The input with the largest switching, of one run's chatter parts."""
    return max(WRENCH, key=lambda u: _or_zero(parts[u]["switching"]))


def _or_zero(v: float) -> float:
    return v if math.isfinite(v) else 0.0


def ise_gap(by: dict) -> list[str]:
    """The controllers that have no more ISE than the proposed one on x or y (all of them if it
    was lost)."""
    me = paper.proposed()
    out = set()
    for a in EXPLAIN_AXES:
        others = [c for c in by if c != me and by[c].completed]
        best = min(others, key=lambda c: by[c].ise.get(a, math.inf), default=None)
        if best is None:
            continue
        if not by[me].completed or by[best].ise.get(a, math.inf) <= by[me].ise.get(a, math.inf):
            out.add(best)
    return sorted(out)


def iadu_ordered(iadu_of: dict, u: str, order: list[str]) -> bool:
    """Whether the IADU of input ``u`` rises along ``order`` (Table 4's claim)."""
    return all(iadu_of[a][u] < iadu_of[b][u] for a, b in zip(order, order[1:]))


def order_claim() -> list[str]:
    """The controllers of the paper's IADU ordering, lowest first."""
    return next(c["order"] for c in paper.claims().values() if c["kind"] == "order")


def split_seeds(runs: list[RunData]) -> dict:
    """{seed: runs} of one (scenario, rate) group, in the order first met (pil-compare flies the
    seed of the report's tables first). Two runs of one controller at one seed is an error: the
    report could only keep one of them."""
    alike: dict = {}
    for r in runs:  # one comparison is one flight: flown as long, with the same --set values
        alike.setdefault(_flown_as(r), []).append(r.dir.name)
    if len(alike) > 1:
        raise BenchError(f"{runs[0].scenario} at {runs[0].rate:g} Hz: runs flown differently ("
                         + "; ".join(f"{how}: {', '.join(names)}" for how, names in alike.items())
                         + "); give the report runs flown alike")
    out: dict = {}
    for r in runs:
        cell = out.setdefault(r.seed, {})
        if r.controller in cell:
            raise BenchError(f"{r.scenario} at {r.rate:g} Hz, seed {r.seed}: two runs of "
                             f"{r.controller} ({cell[r.controller].dir}, {r.dir}); give the "
                             f"report one of them")
        cell[r.controller] = r
    return {seed: list(cell.values()) for seed, cell in out.items()}


def _flown_as(r: RunData) -> str:
    """What makes two runs of a scenario at a rate different flights: the duration asked for,
    the scenario values given on the command line (--set) and the firmware that flew them (a
    comparison of Python against float32 C on a Cortex-M4F would compare the firmware too)."""
    sets = r.info["scenario"].get("overrides") or {}
    return (f"{r.info.get('duration_s', math.nan):g} s"
            + (", --set " + " ".join(f"{k}={v!r}" for k, v in sorted(sets.items()))
               if sets else "")
            + f", firmware {firmware(r)}")


def firmware(r: RunData) -> str:
    """Who flew a run, as run.json's firmware.impl says it (bench.py): python, c-host, c-qemu
    or external; "unknown" in a run.json older than that field."""
    return r.info.get("firmware", {}).get("impl") or "unknown"


def group_key(r: RunData) -> tuple[str, float]:
    """(scenario, rate) of the comparison a run belongs to: a finer-step flight belongs to the
    rate it refines."""
    return r.scenario, round(r.rate / (finer(r.variant) or 1), 6)


def beside(r: RunData) -> dict:
    """What sets a flight beside the scenario as written apart: its variant, and the
    parameters given over its set."""
    return {"variant": r.variant, "controller": r.controller if r.overrides else None,
            "overrides": dict(r.overrides)}


def group(runs: list[RunData], variants: list[RunData] = (), seeds: dict | None = None,
          aside: list[RunData] = ()) -> dict:
    """One comparison judged: ``runs``, a scenario at a rate with one parameter set per
    controller; ``variants`` its flights beside it at the seed of its tables (plan.explain),
    ``seeds`` the same controllers flown at other seeds too ({seed: runs}, this group's seed
    first), ``aside`` its flights beside it at other seeds, left out."""
    by = {r.controller: r for r in runs}
    order = _order(by)
    sc, rate, first = runs[0].scenario, runs[0].rate, runs[0].seed
    printed = paper.printed(sc)
    flown = {c: by[c].completed for c in order}
    # the best of one controller is no best
    best = {a: min((c for c in order if flown[c]), key=lambda c: by[c].ise.get(a, math.inf),
                   default=None) if len(order) > 1 else None for a in AXES}
    iadu_of, chatter_of = {}, {}
    for c in order:
        iadu_of[c], chatter_of[c] = activity(by[c])
    duration = {c: float(by[c].cols["t"][-1] - by[c].cols["t"][0]) for c in order}
    held, evidence = claims(sc, order, by, {c: by[c].status for c in order}, iadu_of,
                            chatter_of)
    over = over_seeds(seeds, held) if seeds and len(seeds) > 1 else {}
    me = paper.proposed()
    explained = explain(runs, list(variants)) if variants and me in by else {}
    # flights beside the comparison that it cannot use: beside what? (FCS4 --nominal beside an
    # FCS2 as written, with no FCS4 as written)
    unused = [flight(v) for v in variants if v.controller not in by or me not in by]
    bounds = {c: theory.settling_bounds(by[c].params) for c in order if c == me}
    sets = {c: by[c].param_set for c in order}
    own = paper.paper_sets()
    return {"scenario": sc, "rate_hz": rate, "claims": held,
            "param_sets": sets,
            # whether each controller the paper gives gains for flies them here
            "paper_sets": {c: sets[c] == own[c] for c in order if c in own},
            "iadu": iadu_of, "chatter": chatter_of,
            "ise": {c: by[c].ise for c in order},
            "with_sources_off": explained, "over_seeds": over, "unused": unused,
            # what the report shows beside them
            "seed": runs[0].seed, "seeds_flown": len(seeds or {}),
            "beside": [json.loads(t) for t in dict.fromkeys(
                json.dumps(beside(r), sort_keys=True) for r in runs if r.extra)],
            "runs": {c: flight(by[c]) for c in order},
            "best_ise": best,
            "iadu_per_s": {c: {u: iadu_of[c][u] / duration[c] if duration[c] > 0 else math.nan
                               for u in WRENCH} for c in order},
            "evidence": evidence,
            "paper": {"ise_table": printed.get("ise_table"), "ise": printed.get("ise", {}),
                      "iadu": printed.get("iadu", {})},
            "beyond_paper": beyond_paper(order, by, printed, iadu_of),
            "settling_bounds": {c: b for c, b in bounds.items() if b},
            "aside": len(aside),
            "folders": [r.dir.name for s in (seeds or {first: runs}).values() for r in s]
                       + [r.dir.name for r in list(variants) + list(aside)]}


def flight(r: RunData) -> dict:
    """How one flight was flown, as its run.json says: what the report states of every flight."""
    link = r.info.get("link", {})
    return {"controller": r.controller, "param_set": r.param_set, "overrides": r.overrides,
            "variant": r.variant, "seed": r.seed, "firmware": firmware(r),
            "link": link.get("transport"), "pace": link.get("pace"), "rate_hz": r.rate,
            "status": r.status, "reason": r.info.get("reason", ""), "folder": r.dir.name}


def split_sets(runs: list[RunData]) -> list[tuple[str | None, list[RunData]]]:
    """One (scenario, rate) bucket's runs as comparisons with one parameter set per controller:
    [(None, runs)] when each controller flew one set; else the sets flown beside the paper's own
    (None) and the paper's own sets (``"paper"``, paper.paper_sets), each with every controller
    that flew one set only. A controller flown with two sets neither of which is the paper's,
    or with three, is an error: the report could not tell the comparisons apart."""
    sets: dict[str, list] = {}
    for r in runs:
        got = sets.setdefault(r.controller, [])
        if r.param_set not in got:
            got.append(r.param_set)
    twice = {c: s for c, s in sets.items() if len(s) > 1}
    if not twice:
        return [(None, runs)]
    own = paper.paper_sets()
    for c, s in twice.items():
        if len(s) > 2 or own.get(c) not in s:
            raise BenchError(f"{runs[0].scenario} at {runs[0].rate:g} Hz: {c} flown with the "
                             f"sets {', '.join(x or '(none reported)' for x in s)}; the report "
                             f"sets one set beside the paper's own "
                             f"({own.get(c, 'none for ' + c)}) at most")
    return [(None, [r for r in runs if r.controller not in twice
                    or r.param_set != own[r.controller]]),
            ("paper", [r for r in runs if r.controller not in twice
                       or r.param_set == own[r.controller]])]


# A flight a claim can be judged on: one that completed, or one its own control lost. One
# interrupted (Ctrl-C), failed (the link, the disk) or crashed says nothing of its controller.
JUDGED_STATUSES = ("completed", "diverged")


def _measured(parts: dict) -> bool:
    """Whether a run's chatter parts were measured (metrics.chatter: NaN when too short)."""
    return all(math.isfinite(parts[u]["switching"]) for u in WRENCH)


def claims(scenario, order, by, status, iadu_of, chatter_of) -> tuple[dict, dict]:
    """Each of the paper's claims this group can judge: held or not, and the numbers; each
    judged outside the scenarios the paper makes it for says so (``extension``). ``status``:
    each controller's run.json status. A claim is judged only on flights of JUDGED_STATUSES:
    the smallest ISE against at least one other controller's, the IADU ordering on completed
    flights of all it names, the chattering on a measured one."""
    held, evidence = {}, {}
    flown = {c: status[c] == "completed" for c in order}
    judged = {c: status[c] in JUDGED_STATUSES for c in order}
    for key, claim in paper.claims().items():
        kind = claim["kind"]
        who = claim.get("who")
        if kind == "smallest" and who in order and judged[who] \
                and any(judged[c] for c in order if c != who):
            me, a = who, claim["axis"]
            vals = {c: by[c].ise.get(a, math.inf) for c in order if judged[c]}
            # a lost run's ISE stops where it stopped: it beats no one
            held[key] = flown[me] and all(vals[me] < v for c, v in vals.items()
                                          if c != me and flown[c])
            rival = min((c for c in vals if flown[c]), key=vals.get, default=me)
            evidence[key] = {"values": vals, "best": rival,
                             "status": None if flown[me] else status[me]}
            if not held[key] and rival != me and flown[me]:
                # what the better one pays for it: its control activity against the proposed's
                evidence[key]["rival_iadu_ratio"] = {
                    u: iadu_of[rival][u] / iadu_of[me][u] for u in WRENCH if iadu_of[me][u] > 0}
        elif kind == "order" and all(c in order and flown[c] for c in claim["order"]):
            u = claim["input"]
            held[key] = iadu_ordered(iadu_of, u, claim["order"])
            evidence[key] = {"values": {c: iadu_of[c][u] for c in claim["order"]}}
        elif kind in ("free_of_chattering", "chatters") and who in order and judged[who] \
                and _measured(chatter_of[who]):
            on = chattering_on(chatter_of[who])
            held[key] = (flown[who] and not on) if kind == "free_of_chattering" else bool(on)
            evidence[key] = {"chattering_on": on, "worst": worst_switching(chatter_of[who])}
        else:
            continue
        evidence[key]["extension"] = paper.extension(claim, scenario)
    return held, evidence


def over_seeds(seeds: dict, judged_first: dict | None = None) -> dict:
    """The claims judged at every seed flown with the same controllers as the first, counted;
    each controller's ISE over those seeds; the proposed one against the best other seed by
    seed. ``judged_first``: the first seed's claims, if the caller has judged them already."""
    first = next(iter(seeds))
    want = sorted(r.controller for r in seeds[first])
    full = {s: runs for s, runs in seeds.items() if sorted(r.controller for r in runs) == want}
    partial = [s for s in seeds if s not in full]
    judged, ise_of, lost = {}, {}, {}
    for s, runs in full.items():
        by = {r.controller: r for r in runs}
        order = _order(by)
        flown = {c: by[c].completed for c in order}
        if s == first and judged_first is not None:
            judged[s] = judged_first
        else:
            act = {c: activity(by[c]) for c in order}
            judged[s] = claims(runs[0].scenario, order, by, {c: by[c].status for c in order},
                               {c: act[c][0] for c in order}, {c: act[c][1] for c in order})[0]
        for c in order:
            ise_of.setdefault(c, {a: [] for a in AXES})
            for a in AXES:
                ise_of[c][a].append(by[c].ise.get(a, math.nan))
            lost.setdefault(c, []).extend([] if flown[c] else [s])
    # a claim counts at the seeds that judge it (a rival interrupted at one judges nothing there)
    judged_at = {key: [s for s in full if key in judged[s]] for key in judged[first]}
    held_at = {key: [s for s in at if judged[s][key]] for key, at in judged_at.items()}
    order = _order(ise_of)
    means = {c: {a: float(np.mean(ise_of[c][a])) for a in AXES} for c in order}
    # a mean over a lost flight is not a mean over flights: it ranks no one
    whole = [c for c in order if not lost[c]]
    best = {a: min(whole, key=lambda c: means[c][a]) if len(whole) > 1 else None
            for a in AXES}
    me = paper.proposed()
    paired = {}
    if me in whole:
        for a in EXPLAIN_AXES:
            rival = min((c for c in whole if c != me), key=lambda c: means[c][a], default=None)
            if rival is not None and len(full) >= 2:
                paired[a] = _paired(ise_of[me][a], ise_of[rival][a], rival)
    return {"seeds": list(full), "held_at": held_at, "judged_at": judged_at,
            "ise": {c: {a: dict(zip(map(str, full), ise_of[c][a])) for a in AXES}
                    for c in order},
            "paired": paired, "not_completed": lost, "left_out": partial,
            "mean": means, "best_mean": best,
            "range": {c: {a: [min(ise_of[c][a]), max(ise_of[c][a])] for a in AXES}
                      for c in order}}


def _paired(mine: list, other: list, name: str) -> dict:
    """The proposed one's ISE against another's at the same seeds: the spread of their ratio,
    at how many seeds it is lower, and the one-sided Wilcoxon signed-rank p-value of the side
    the seeds lean to (exact for these few seeds): how sure the seeds make the verdict."""
    from scipy.stats import wilcoxon

    a, b = np.asarray(mine, float), np.asarray(other, float)
    ratio = a / b
    lower = int(np.sum(a < b))
    side = "less" if lower * 2 >= a.size else "greater"
    p = float(wilcoxon(a, b, alternative=side).pvalue) if np.any(a != b) else 1.0
    return {"rival": name, "ratio_median": float(np.median(ratio)),
            "ratio_min": float(ratio.min()), "ratio_max": float(ratio.max()),
            "fcs4_lower_at": lower, "seeds": int(a.size),
            "lower": "FCS4" if side == "less" else name, "p_value": p}


def _shortened(r: RunData) -> bool:
    """Flown for less than its scenario's duration (pil-run --duration)."""
    written = r.info["scenario"].get("resolved", {}).get("duration")
    flown = r.info.get("duration_s")
    return written is not None and flown is not None and flown < written


def beyond_paper(order, by, printed: dict, iadu_of: dict) -> list[dict]:
    """Our figures more than BEYOND times from the paper's, each with the key of its reason
    (render.BEYOND_REASONS)."""
    me = paper.proposed()
    rows = []
    for c in order:
        for a, pv in zip(AXES, printed.get("ise", {}).get(c, [])):
            ov = by[c].ise.get(a)
            if ov is None or pv is None or pv <= 0 or not math.isfinite(ov):
                continue
            ratio = ov / pv
            if 1 / BEYOND <= ratio <= BEYOND:
                continue
            if not by[c].completed:
                why = "not_completed"
            elif _shortened(by[c]):  # the paper's figure is of the whole flight
                why = "shortened"
            elif a == "z":
                why = printed.get("z_reason", "time_law")
            elif c == me and ratio > BEYOND:
                why = "velocity_free"
            elif c == me:
                why = "unstated_floor"
            elif ratio < 1 / BEYOND:
                why = "unstated_floor_gps"  # and it reads the GPS velocity, which ours is exact
            else:
                why = "unprinted_gains"
            rows.append({"controller": c, "figure": f"ISE {a}", "ours": ov, "paper": pv,
                         "ratio": ratio, "reason": why, "status": by[c].status,
                         "duration_s": by[c].info.get("duration_s")})
        for u, pv in zip(WRENCH, printed.get("iadu", {}).get(c, [])):
            ov = iadu_of.get(c, {}).get(u)
            if ov is None or not pv:
                continue
            ratio = ov / pv
            if 1 / BEYOND <= ratio <= BEYOND:
                continue
            rows.append({"controller": c, "figure": f"IADU {u}", "ours": ov, "paper": pv,
                         "ratio": ratio, "reason": "shortened" if _shortened(by[c])
                         else "iadu_normalisation", "status": by[c].status,
                         "duration_s": by[c].info.get("duration_s")})
    return rows


# ---------------------------------------------------------------- the flights beside it
def explain(runs: list[RunData], variants: list[RunData]) -> dict:
    """Each failed claim about the proposed controller with each source of error off in turn:
    for the ISE, which source the gap comes from (or that it stays with everything off); for
    the IADU ordering and its chatter, whether they are the sensor noise through the gains or
    the laws' own; and the flights with a source scaled, at a finer step, with other readings."""
    me = paper.proposed()
    main = {r.controller: r for r in runs}
    rows_by: dict = {None: main}
    readings = [v for v in variants if v.overrides]
    scaled = [v for v in variants if not v.overrides and scaling(v.variant)]
    fine = [v for v in variants if not v.overrides and finer(v.variant)]
    variants = [v for v in variants if not v.overrides and not scaling(v.variant)
                and not finer(v.variant)]
    for v in variants:
        rows_by.setdefault(v.variant, {})[v.controller] = v
    order = [None] + [k for k in rows_by if k not in (None, "nominal")] \
        + (["nominal"] if "nominal" in rows_by else [])
    flown = [c for c in _order(main) if any(v.controller == c for v in variants)]
    act = {k: {c: activity(rows_by[k][c]) for c in flown if c in rows_by[k]} for k in order}
    data: dict = {"flown_again": flown, "variants": [str(k) for k in order],
                  "not_completed": {str(k): {c: rows_by[k][c].status for c in flown
                                             if c in rows_by[k] and not rows_by[k][c].completed}
                                    for k in order}}
    rivals = [c for c in ise_gap(main) if c in flown]
    if rivals and me in flown:
        data.update(_explain_ise(main, rows_by, order, _order([me] + rivals)))
        data.update(_explain_paths(main, rows_by, _order([me] + rivals)))

    def beaten_by(flights):  # who beat the proposed one on x or y and was flown again
        if not any(v.controller == me for v in flights):
            return []
        return [c for c in ise_gap(main) if any(v.controller == c for v in flights)]

    if beaten_by(scaled):
        data.update(_explain_scaled(main, rows_by, scaled, beaten_by(scaled)))
    if beaten_by(fine):
        data.update(_explain_finer(main, fine, beaten_by(fine)))
    if rivals and readings:
        data.update(_explain_readings(main, readings, rivals))
    ranked = order_claim()
    if all(c in flown for c in ranked):
        iadu_of = {k: {c: a[0] for c, a in act[k].items()} for k in order}
        held = {k: [u for u in WRENCH if len(iadu_of[k]) == len(flown)
                    and iadu_ordered(iadu_of[k], u, ranked)] for k in order}
        if len(held[None]) < len(WRENCH):
            most = max((k for k in order[1:] if k != "nominal"), key=lambda k: len(held[k]),
                       default=None)
            data["iadu"] = {str(k): iadu_of[k] for k in order}
            data["iadu_held_on"] = {str(k): held[k] for k in order}
            data["iadu_most"] = (str(most) if most is not None
                                 and len(held[most]) > len(held[None]) else None)
    chat = {k: act[k][me][1] for k in order if me in act[k]}
    if len(chat) > 1:  # the proposed one flown again: its chattering, both parts, row by row
        on = {k: chattering_on(chat[k]) for k in chat}
        data["fcs4_chatter"] = {str(k): chat[k] for k in chat}
        data["chatter_on"] = {str(k): on[k] for k in chat}
        # the single sources whose removal stops every input that chatters as flown
        data["chatter_stops_with"] = [str(k) for k in chat if k not in (None, "nominal")
                                      and on[None] and not on[k]]
    return data


def _ratios(ise_of: dict, who: list[str]) -> dict:
    """Per axis the proposed one's ISE over the best of the others in ``who``."""
    me = paper.proposed()
    out = {}
    for a in EXPLAIN_AXES:
        best = min((ise_of[c].get(a, math.inf) for c in who if c != me and c in ise_of),
                   default=math.inf)
        mine = ise_of.get(me, {}).get(a, math.inf)
        out[a] = mine / best if best > 0 and math.isfinite(best) else math.nan
    return out


def _explain_ise(main, rows_by, order, who) -> dict:
    """The ISE part of explain: the proposed one against the best of ``who`` on x and y, row by
    row; and per axis it loses on, the verdict: the source whose removal puts it ahead
    (``closes_with``) and what the gap is (``cause``: that source, the gains, or the sources
    together; None without a flight with every source off)."""
    # a flight interrupted, failed or crashed is not in its row: it says nothing of its
    # controller (JUDGED_STATUSES), and its row compares without it
    said = {k: [c for c in who if c in rows_by[k] and rows_by[k][c].status in JUDGED_STATUSES]
            for k in order}
    ise_rows = {k: {c: rows_by[k][c].ise for c in said[k]} for k in order}
    ratio = {k: _ratios(ise_rows[k], who) for k in order}
    # A source switched off should make a flight easier. Where a controller does more than
    # WORSE times worse without one (or is lost), that row says nothing about the gap's cause;
    # it is reported as a finding of its own.
    worse = {k: [c for c in said[k] if (
        not rows_by[k][c].completed
        or any(rows_by[k][c].ise.get(a, math.inf) > WORSE * main[c].ise.get(a, math.inf)
               for a in EXPLAIN_AXES))] for k in order if k is not None}
    verdicts, narrowest, even = {}, {}, {}
    for a in EXPLAIN_AXES:
        r0 = ratio[None][a]
        if not r0 >= 1.0:
            continue
        singles = {k: ratio[k][a] for k in order if k not in (None, "nominal") and not worse[k]
                   and math.isfinite(ratio[k][a])}
        k = min(singles, key=singles.get) if singles else None
        if k is not None:
            narrowest[a] = {"variant": k, "ratio": singles[k]}
        closes = k if k is not None and singles[k] < 1.0 else None
        verdict = verdicts[a] = {"ratio": r0, "closes_with": closes, "cause": None}
        # a ratio that is not finite is a flight missing from the row: not flown, no cause
        if "nominal" in ratio and math.isfinite(ratio["nominal"][a]):
            rn = ratio["nominal"][a]
            if rn >= 1.1 and closes:
                verdict["cause"] = closes
            elif rn >= 1.1:
                verdict["cause"] = "gains"
                me = paper.proposed()
                decay = theory.attitude_decay(theory.settling_bounds(main[me].params))
                if decay is not None:
                    verdict["attitude_decay_s"] = decay
            else:
                verdict["cause"] = "sources"
                even[a] = rn > 0.9  # about even with every source off, not behind
    return {"ise": {str(k): ise_rows[k] for k in order}, "ise_verdict": verdicts, "ise_who": who,
            "ise_ratio": {str(k): ratio[k] for k in order}, "ise_narrowest": narrowest,
            "ise_even_without_sources": even,
            "worse": [{"variant": k, "controller": c, "status": rows_by[k][c].status,
                       "reason": rows_by[k][c].info.get("reason", "")}
                      for k, cs in worse.items() for c in cs]}


def source_path(on: RunData, off: RunData, source: str, axis: str) -> dict | None:
    """How ``source`` reaches ``axis``'s position in one controller's flight: the position error
    it causes (``on`` as flown minus ``off``, the same flight with the source switched off: every
    random stream is drawn whether its source is on or not, so the two differ by that source
    and what it sets off), that error's ISE, and the gain from the source's logged signal to it
    per PATH_BANDS (metrics.band_gain). A gain above 1 in m per m means the loop amplifies a
    sensor's error: a peak of its complementary sensitivity, the mark of a small stability
    margin. None if either flight did not complete, or is too short or too slowly sampled to
    estimate the bands."""
    column = SOURCE_SIGNALS[source][1][axis]
    if not on.completed or not off.completed or column not in on.cols \
            or on.rate / 2 < PATH_BANDS[-1][1]:
        return None
    n = min(on.cols["t"].size, off.cols["t"].size)
    if n < 64:
        return None
    caused = on.cols[axis][:n] - off.cols[axis][:n]
    return {"ise": ise(on.cols["t"][:n], caused),
            "bands": band_gain(on.cols[column][:n], caused, on.rate, PATH_BANDS)}


def _explain_paths(main, rows_by, who) -> dict:
    """For each logged source switched off in turn: how the proposed one and its rivals pass it
    to x and y; per controller the largest gain where the coherence is at least 0.5, or, where
    that is so in fewer than half the cells, that its error is not a linear response."""
    paths, summary = {}, {}
    for source, (unit, _) in SOURCE_SIGNALS.items():
        off = rows_by.get("-" + source)
        if not off:
            continue
        paths[source] = {c: {a: source_path(main[c], off[c], source, a) for a in EXPLAIN_AXES}
                         for c in who if c in main and c in off}
        peaks, apart = {}, {}
        for c, by_axis in paths[source].items():
            cells = [(g, k, a, b) for a, p in by_axis.items() if p is not None
                     for (g, k), b in zip(p["bands"], PATH_BANDS)]
            if not cells:
                continue
            linear = [(g, a, b) for g, k, a, b in cells if k >= 0.5]
            if len(linear) * 2 >= len(cells):
                g, a, b = max(linear)
                peaks[c] = {"gain": g, "axis": a, "band": list(b)}
            else:
                apart[c] = {"coherent": len(linear), "cells": len(cells)}
        summary[source] = {"unit": unit, "peaks": peaks, "apart": apart,
                           "amplifies": unit == "m per m" and bool(peaks)
                           and max(p["gain"] for p in peaks.values()) > 1.0}
    return {"paths": paths, "path_summary": summary} if paths else {"paths": {}}


def _against_best(cell: dict, rivals: list[str]) -> tuple[dict, dict]:
    """One row of flights ({controller: run}; a run that did not complete has no ISE): the ISE
    of the proposed one and the ``rivals``, and per axis its ISE over the best rival's."""
    me = paper.proposed()
    ise_of = {c: cell[c].ise if cell[c].completed else {} for c in _order([me] + rivals)
              if c in cell}
    ratio = {}
    for a in EXPLAIN_AXES:
        best = min((ise_of[c].get(a, math.inf) for c in rivals if c in ise_of), default=math.inf)
        # no rival completed this row: nothing compared (not FCS4 ahead by 0x)
        ratio[a] = (ise_of.get(me, {}).get(a, math.inf) / best
                    if 0 < best < math.inf else math.nan)
    return ise_of, ratio


def _explain_scaled(main, rows_by, scaled, rivals) -> dict:
    """The proposed one against the best of ``rivals`` with the size of a source scaled
    (plan.SCALINGS): as flown (x1), at each factor flown, and off (x0) if that flight is
    there; per axis at which sizes it is the smallest."""
    ratios, cells_of, verdicts = {}, {}, {}
    me = paper.proposed()
    for source in dict.fromkeys(scaling(v.variant)[0] for v in scaled):
        cells = {1.0: main}
        for v in scaled:
            if scaling(v.variant)[0] == source:
                cells.setdefault(scaling(v.variant)[1], {})[v.controller] = v
        if f"-{source}" in rows_by:
            cells[0.0] = rows_by[f"-{source}"]
        ratio, ise_at = {}, {}
        for f in sorted(cells, reverse=True):
            if me in cells[f]:
                ise_at[f"{f:g}"], ratio[f] = _against_best(cells[f], rivals)
        verdicts[source] = {}
        for a in EXPLAIN_AXES:
            compared = [f for f in sorted(ratio) if math.isfinite(ratio[f][a])]
            wins = [f for f in compared if ratio[f][a] < 1.0]
            kind = ("none" if not wins else "every" if len(wins) == len(compared) else
                    "at_and_below" if all(f in wins for f in compared if f <= max(wins))
                    else "only")
            verdicts[source][a] = {"kind": kind, "smallest_at": wins}
        ratios[source] = {f"{f:g}": r for f, r in ratio.items()}
        cells_of[source] = ise_at
    return {"scaled": ratios, "scaled_ise": cells_of, "scaled_verdict": verdicts,
            "scaled_who": rivals}


def _explain_finer(main, fine, rivals) -> dict:
    """The proposed one against the best of ``rivals`` as flown and at a finer step
    (Scenario.finer_step, plan.FINER_STEP times the rate)."""
    k = finer(fine[0].variant)
    cells = {1: main, k: {v.controller: v for v in fine}}
    ratio, ise_at, rates = {}, {}, {}
    for step, cell in cells.items():
        ise_at[str(step)], ratio[step] = _against_best(cell, rivals)
        rates[str(step)] = next(iter(cell.values())).rate
    verdict = {}
    for a in EXPLAIN_AXES:
        r1, rk = ratio[1][a], ratio[k][a]
        if r1 >= 1.0 and math.isfinite(rk):  # rk NaN: no rival completed at the finer step
            verdict[a] = ("step_decides" if rk < 1.0 else "step_part" if rk <= r1 / 1.5
                          else "not_the_step")
    return {"finer_step": {str(step): r for step, r in ratio.items()}, "finer_ise": ise_at,
            "finer_rate": rates, "finer_verdict": verdict, "finer_who": rivals,
            "finer_gap_stays": {a: ratio[k][a] >= 1.0 if math.isfinite(ratio[k][a]) else None
                                for a in EXPLAIN_AXES}}


def _explain_readings(main, readings, rivals) -> dict:
    """The proposed one flown as flown with parameters over its set (plan.READINGS), against the
    best of ``rivals`` on x and y."""
    best = {a: min((main[c].ise.get(a, math.inf), c) for c in rivals) for a in EXPLAIN_AXES}
    data = {}
    for r in readings:
        got = r.ise if r.completed else {}
        data[", ".join(f"{k} = {v:g}" for k, v in r.overrides.items())] = {
            "controller": r.controller, "status": r.status, "ise": got,
            "reading": plan.reading_of(r.overrides),
            "ratio": {a: got.get(a, math.nan) / best[a][0] for a in EXPLAIN_AXES},
            "ahead": [a for a in EXPLAIN_AXES if got.get(a, math.inf) < best[a][0]]}
    return {"readings": data,
            "readings_best": {a: {"controller": c, "ise": v} for a, (v, c) in best.items()}}
