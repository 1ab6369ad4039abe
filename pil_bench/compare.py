"""The paper's comparison, from run folders: ISE in the layout of Tables 3 and 5, IADU in the
layout of Table 4, with the printed values beside ours; figures; and the paper's claims, each
marked held or not held with the numbers. Runs are grouped by (scenario, rate): each group is one
comparison (e.g. scenario 1 at 25 Hz, scenario 1 at 50 Hz). Within a group, runs at more than one
seed: the first seed met makes the tables, figures and 'why', and each claim is also counted over
every seed."""

from __future__ import annotations

import json
import math
import string
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.signal import butter, filtfilt

from . import figures, plant
from .errors import BenchError
from .metrics import COLUMNS as METRIC_COLUMNS
from .metrics import WRENCH, band_gain, iadu, ise, run_metrics_chunks, wrench
from .recorder import Steps, iter_steps, write_json
from .scenario import SOURCES, load_scenario

LABELS = {"fcs1": "FCS 1 (Pixhawk)", "fcs2": "FCS 2 [53] ANFTSMC", "fcs3": "FCS 3 [29] IBSMC",
          "fcs4": "FCS 4 (proposed)"}
AXES = ("x", "y", "z")
EXPLAIN_AXES = ("x", "y")  # the axes of the acceptance: FCS4 smallest on x and y
# A control is called chattering when its total variation is more than twice that of the same
# signal low-passed at a tenth of the sampling rate: a smooth signal scores about 1.
CHATTER_LIMIT = 2.0
# Sources whose signal the rows log per position axis, so that the report can measure how each
# controller passes it to the vehicle (_explain_paths): source -> (unit of the gain, columns).
SOURCE_SIGNALS = {"sensors.position": ("m per m", {"x": "pos_err_x", "y": "pos_err_y"}),
                  "wind": ("m per m/s", {"x": "wind_n", "y": "wind_e"})}
PATH_BANDS = ((0.05, 0.2), (0.2, 0.5), (0.5, 1.0), (1.0, 2.0))  # Hz
# The sources whose size the paper leaves open (section 4.2), and what it does not state: where
# one of them decides a claim, the claim turns on a constant the paper does not give.
UNSTATED = {"sensors.position": "P_e of (85)", "sensors.gyro": "σ_p and β_ζ of (84)",
            "wind": "the Dryden intensity and the mean wind", "aero_disturbance": "k_d,P of (82)"}
# Where FCS4 loses on x or y, pil-compare also flies it and its rival with the size of these
# sources scaled (source -> the scenario keys scaled, whichever its distribution reads; the
# factors): whether the claim turns on a constant the paper does not state is measured, not said.
SCALINGS = {"sensors.position": (("sigma", "p_e"), (0.5, 0.25))}
# ... and flies FCS4 and its rival as flown at this many times the rate: whether the gap is the
# step (ERRATA's question) or the gains.
FINER_STEP = 4
# The paper's claims that the report judges (key in tables.json -> the claim as the paper makes it).
CLAIMS = {**{f"smallest_ise_{a}": f"FCS4 has the smallest ISE on {a} (Tables 3, 5)" for a in AXES},
          **{f"iadu_order_{u}": f"IADU of {u}: FCS4 < FCS2 < FCS3 (Table 4)" for u in WRENCH},
          "chattering_free": "FCS4's control is free of chattering (Figures 11, 23)",
          "fcs3_chatters": "FCS3 (IBSMC) chatters (section 4.2.1)"}
# Readings the paper does not make, flown as flown wherever FCS4 is not the smallest on x or y:
# parameters over FCS4's set, and what the flight measures.
FCS4_READINGS = (
    ({"velocity_source": 1.0},
     "FCS4's law with the GPS velocity that FCS1–3 read, in (61), in place of its velocity-free "
     "observer's estimate (the FXESO still estimates the disturbance): what giving up the "
     "velocity costs on this bench (docs/fcs4.md §9.1b)."),
)


@dataclass
class RunData:
    dir: Path
    info: dict
    cols: dict  # column name -> array; from a folder, a Steps that reads each when first used

    @property
    def controller(self) -> str:
        return self.info["controller"]["name"]

    @property
    def rate(self) -> float:
        return float(self.info["rate_hz"])

    @property
    def scenario(self) -> str:
        return self.info["scenario"]["name"]

    @property
    def seed(self) -> int | None:
        return self.info.get("seed")

    @property
    def variant(self) -> str | None:
        """Which sources were switched off (Scenario.without), None for the scenario as written."""
        return self.info["scenario"].get("variant")

    @property
    def overrides(self) -> dict:
        """Parameters given over the controller's set (--param); {} for the set as it is."""
        return self.info["controller"].get("overrides") or {}

    @property
    def extra(self) -> bool:
        """A flight beside the comparison (a source off, or parameters over the set), not one of
        its four runs."""
        return self.variant is not None or bool(self.overrides)

    @property
    def label(self) -> str:
        return f"{self.controller} ({self.info['controller']['param_set']})"


def load_run(run_dir: Path) -> RunData:
    """A stored run. One whose process was killed outright (run.json never finished, status
    still "running") gets its metrics from the steps on disk, as the bench would have given
    them, and a reason that says so; run.json itself is left as it is."""
    run_dir = Path(run_dir)
    info = json.loads((run_dir / "run.json").read_text())
    steps = Steps(run_dir)
    if info.get("status") == "running" and "metrics" not in info:
        rows = len(steps["t"]) if "t" in steps else 0
        info = info | {"metrics": run_metrics_chunks(iter_steps(run_dir, METRIC_COLUMNS))
                       if rows else {},
                       "reason": f"run.json never finished (its process was killed, or it is "
                                 f"still flying): {rows} of {info.get('steps', '?')} steps on "
                                 f"disk"}
    return RunData(run_dir, info, steps)


def _smooth(u: np.ndarray) -> np.ndarray:
    b, a = butter(2, 0.1)  # cut-off at a tenth of the sampling rate (0.1 of Nyquist = fs/20)
    return filtfilt(b, a, u)


def chatter_index(u: np.ndarray) -> float:
    u = np.asarray(u, float)
    if u.size < 30:
        return float("nan")
    tv_s = iadu(_smooth(u))
    return float(iadu(u) / tv_s) if tv_s > 0 else float("inf")


def chatter_amplitude(u: np.ndarray) -> float:
    """RMS of what the low-pass of chatter_index removes: how large the reversals are, in the
    control's own unit (the index alone says how many, and is huge for a near-constant u)."""
    u = np.asarray(u, float)
    if u.size < 30:
        return float("nan")
    return float(np.sqrt(np.mean(np.square(u - _smooth(u)))))


def authority(r: RunData) -> dict:
    """What the run's rotors can produce per input (N, N m), from its resolved vehicle."""
    p = plant.PlantParams.from_vehicle(r.info["vehicle"]["resolved"])
    return dict(zip(WRENCH, plant.authority(p)))


def _ise(r: RunData) -> dict:
    return r.info.get("metrics", {}).get("ise", {})


def _fmt(v, digits=3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:.{digits}g}"


def markdown_table(header: list, rows: list) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _group_report(runs: list[RunData], paper: dict, variants: list[RunData] = (),
                  seeds: dict | None = None) -> tuple[str, dict]:
    """Markdown for one (scenario, rate) group, and its tables as data; ``variants`` are the
    group's flights with sources switched off (explain_plan); ``seeds`` the same four flown at
    other seeds too ({seed: runs}, this group's seed first), whose claims are counted."""
    by = {r.controller: r for r in runs}
    order = [c for c in ("fcs1", "fcs2", "fcs3", "fcs4") if c in by]
    sc, rate = runs[0].scenario, runs[0].rate
    beside = sorted({_extra_label(r) for r in runs if r.extra})
    out = [f"## {sc} at {rate:g} Hz" + (f", {'; '.join(beside)}" if beside else ""), ""]
    out.append(markdown_table(["run", "parameter set", "status", "why it stopped"],
                      [[LABELS.get(c, c), by[c].info["controller"]["param_set"],
                        by[c].info["status"], by[c].info.get("reason", "")] for c in order]))
    out.append("")
    flown = {c: by[c].info["status"] == "completed" for c in order}
    # ISE, layout of Tables 3 and 5
    p_ise = paper.get("ise", {})
    best = {a: min((c for c in order if flown[c]), key=lambda c: _ise(by[c]).get(a, math.inf),
                   default=None) for a in AXES}
    rows = []
    for c in order:
        ours = [_ise(by[c]).get(a) for a in AXES]
        cells = [(f"**{_fmt(v)}**" if best[a] == c else _fmt(v)) for a, v in zip(AXES, ours)]
        pv = p_ise.get(c, [None] * 3)
        rows.append([LABELS.get(c, c)] + cells + [_fmt(v) for v in pv])
    out += [f"### ISE, m² s (eq. 86; layout of Table {'3' if sc == 'scenario1' else '5'})", "",
            markdown_table(["control strategy", "x", "y", "z", "paper x", "paper y", "paper z"],
                           rows),
            "", "Best of ours in bold. A run that did not complete is integrated up to where it "
            "stopped.", ""]
    # IADU, layout of Table 4
    p_iadu = paper.get("iadu", {})
    iadu_ours, chatter, amplitude = {}, {}, {}
    for c in order:
        iadu_ours[c], chatter[c], amplitude[c] = activity(by[c])
    duration = {c: float(by[c].cols["t"][-1] - by[c].cols["t"][0]) for c in order}
    rows = []
    for c in [c for c in ("fcs3", "fcs2", "fcs4", "fcs1") if c in by]:
        pv = p_iadu.get(c, [None] * 4)
        rows.append([LABELS.get(c, c)] + [_fmt(iadu_ours[c][u]) for u in WRENCH]
                    + [_fmt(iadu_ours[c][u] / duration[c]) for u in WRENCH]
                    + [_fmt(v) for v in pv])
    out += ["### IADU (eq. 87; layout of Table 4)", "",
            markdown_table(["control strategy"] + list(WRENCH) + [f"{u} /s" for u in WRENCH]
                           + [f"paper {u}" for u in WRENCH], rows),
            "", "Ours is eq. (87) taken literally on the commanded wrench (N and N m): the total "
            "variation Σ|Δu| over the flight; '/s' divides it by the flight's duration. The "
            "paper's values are far smaller than any raw total variation of a thrust of ~20 N "
            "flying these trajectories, so they must be normalised in a way the paper does not "
            "state; compare orderings, not magnitudes.", ""]
    rows = [[LABELS.get(c, c)] + [f"{_fmt(chatter[c][u])} ({_fmt(amplitude[c][u], 2)} %)"
                                  for u in WRENCH] for c in order]
    out += ["### Chattering index (amplitude, % of what the rotors can produce)", "",
            markdown_table(["control strategy"] + list(WRENCH), rows), "",
            f"Index: total variation of the control over that of the same signal low-passed at a "
            f"tenth of the sampling rate (2nd-order Butterworth, zero phase): about 1 for a "
            f"smooth control; above {CHATTER_LIMIT:g} we call it chattering. It counts every "
            f"sample-to-sample reversal, however small, and whatever its cause: the gyro and "
            f"position noise of eqs. (84)-(85) passed through a controller's gains raise it as "
            f"the sign terms of a sliding mode do; fly with `--nominal` to see the sign terms "
            f"alone. In brackets, how large the reversals are: the RMS of what the low-pass "
            f"removes, in per cent of the input's authority (eqs. 12-13 at the rotor limits).",
            ""]
    claims, data = _claims(order, by, flown, iadu_ours, chatter, amplitude)
    at = f" (seed {runs[0].seed})" if seeds and len(seeds) > 1 else ""
    out += [f"### The paper's claims on this bench{at}", "",
            markdown_table(["claim", "verdict", "numbers"], claims), ""]
    over_seeds = {}
    if seeds and len(seeds) > 1:
        text, over_seeds = _over_seeds(seeds, data)
        out += text
    explained = {}
    if variants and "fcs4" in by:
        text, explained = _explain(runs, list(variants))
        out += text
    out += _factor_notes(order, by, p_ise, p_iadu, iadu_ours, sc)
    return "\n".join(out), {"scenario": sc, "rate_hz": rate, "claims": data,
                            "param_sets": {c: by[c].info["controller"]["param_set"]
                                           for c in order},
                            "iadu": iadu_ours, "chatter": chatter,
                            "chatter_amplitude_pct": amplitude,
                            "ise": {c: _ise(by[c]) for c in order},
                            "with_sources_off": explained, "over_seeds": over_seeds}


def _claims(order, by, flown, iadu_ours, chatter, amplitude):
    rows, data = [], {}
    if "fcs4" in order:
        for a in AXES:
            vals = {c: _ise(by[c]).get(a, math.inf) for c in order}
            # a lost run's ISE stops where it stopped: it beats no one
            held = flown["fcs4"] and all(vals["fcs4"] < v for c, v in vals.items()
                                         if c != "fcs4" and flown[c])
            nums = ", ".join(f"{c} {_fmt(v)}" for c, v in vals.items())
            why = "" if flown["fcs4"] else f" (fcs4 {by['fcs4'].info['status']})"
            best = min((c for c in vals if flown[c]), key=vals.get, default="fcs4")
            if not held and best != "fcs4" and flown["fcs4"]:
                # what the better one pays for it: its control activity against FCS4's
                ratio = {u: iadu_ours[best][u] / iadu_ours["fcs4"][u]
                         for u in WRENCH if iadu_ours["fcs4"][u] > 0}
                nums += f"; {best}'s IADU is " + ", ".join(
                    f"{_fmt(r, 2)}× on {u}" for u, r in ratio.items()) + " FCS4's"
            data[key := f"smallest_ise_{a}"] = held
            rows.append([CLAIMS[key], "held" if held else "not held" + why, nums])
    if all(c in order for c in ("fcs2", "fcs3", "fcs4")):
        for u in WRENCH:
            v = {c: iadu_ours[c][u] for c in ("fcs4", "fcs2", "fcs3")}
            held = all(flown[c] for c in v) and v["fcs4"] < v["fcs2"] < v["fcs3"]
            data[key := f"iadu_order_{u}"] = held
            rows.append([CLAIMS[key], "held" if held else "not held",
                         ", ".join(f"{c} {_fmt(x)}" for c, x in v.items())])
    if "fcs4" in order:
        ch = chatter["fcs4"]
        held = flown["fcs4"] and all(x < CHATTER_LIMIT for x in ch.values())
        worst = max(ch, key=lambda u: ch[u])
        rows.append([CLAIMS["chattering_free"], "held" if held else f"not held (worst: {worst})",
                     ", ".join(f"{u} {_fmt(x)} ({_fmt(amplitude['fcs4'][u], 2)} %)"
                               for u, x in ch.items())])
        data["chattering_free"] = held
    if "fcs3" in order:
        ch = chatter["fcs3"]
        held = max(ch.values()) >= CHATTER_LIMIT
        rows.append([CLAIMS["fcs3_chatters"], "held" if held else "not held",
                     ", ".join(f"{u} {_fmt(x)} ({_fmt(amplitude['fcs3'][u], 2)} %)"
                               for u, x in ch.items())])
        data["fcs3_chatters"] = held
    return rows, data


def _split_seeds(runs: list[RunData]) -> dict:
    """{seed: runs} of one (scenario, rate) group, in the order first met (pil-compare flies the
    seed of the report's tables first). Two runs of one controller at one seed is an error: the
    report could only keep one of them."""
    out: dict = {}
    for r in runs:
        cell = out.setdefault(r.seed, {})
        if r.controller in cell:
            raise BenchError(f"{r.scenario} at {r.rate:g} Hz, seed {r.seed}: two runs of "
                             f"{r.controller} ({cell[r.controller].dir}, {r.dir}); give the "
                             f"report one of them")
        cell[r.controller] = r
    return {seed: list(cell.values()) for seed, cell in out.items()}


def _over_seeds(seeds: dict, judged_first: dict | None = None) -> tuple[list[str], dict]:
    """The claims judged at every seed flown with the same controllers as the first, counted;
    and each controller's ISE over those seeds. ``judged_first``: the first seed's claims, if
    the caller has judged them already (_claims' data)."""
    first = next(iter(seeds))
    want = sorted(r.controller for r in seeds[first])
    full = {s: runs for s, runs in seeds.items() if sorted(r.controller for r in runs) == want}
    partial = [s for s in seeds if s not in full]
    judged, ise_of, lost = {}, {}, {}
    for s, runs in full.items():
        by = {r.controller: r for r in runs}
        order = [c for c in ("fcs1", "fcs2", "fcs3", "fcs4") if c in by]
        flown = {c: by[c].info["status"] == "completed" for c in order}
        if s == first and judged_first is not None:
            judged[s] = judged_first
        else:
            act = {c: activity(by[c]) for c in order}
            judged[s] = _claims(order, by, flown, *({c: act[c][i] for c in order}
                                                    for i in range(3)))[1]
        for c in order:
            ise_of.setdefault(c, {a: [] for a in AXES})
            for a in AXES:
                ise_of[c][a].append(_ise(by[c]).get(a, math.nan))
            lost.setdefault(c, []).extend([] if flown[c] else [s])
    n = len(full)
    names = ", ".join(str(s) for s in full)
    out = [f"### The claims over {n} seeds ({names})", "",
           f"The same controllers, sets, link and rate flown at each seed; the tables above are "
           f"seed {first}'s. A claim counts as held at a seed when it holds there as in the table "
           f"above.", ""]
    rows = []
    held_at = {}
    for key in judged[first]:
        held_at[key] = [s for s in full if judged[s][key]]
        missed = [str(s) for s in full if s not in held_at[key]]
        rows.append([CLAIMS[key], f"{len(held_at[key])} of {n}", ", ".join(missed) or "—"])
    out += [markdown_table(["claim", "held at", "not held at seeds"], rows), ""]
    order = [c for c in ("fcs1", "fcs2", "fcs3", "fcs4") if c in ise_of]
    means = {c: {a: float(np.mean(ise_of[c][a])) for a in AXES} for c in order}
    # a mean over a lost flight is not a mean over flights: it ranks no one
    whole = [c for c in order if not lost[c]]
    best = {a: min(whole, key=lambda c: means[c][a], default=None) for a in AXES}
    rows = []
    for c in order:
        cells = []
        for a in AXES:
            v = ise_of[c][a]
            cell = f"{_fmt(means[c][a])} ({_fmt(min(v))}–{_fmt(max(v))})"
            cells.append(f"**{cell}**" if best[a] == c else cell)
        rows.append([LABELS.get(c, c)] + cells + [", ".join(map(str, lost[c])) or "—"])
    out += [f"ISE over the {n} seeds, m² s: mean (least–most); in bold the lowest mean of "
            f"those that completed every flight.", "",
            markdown_table(["control strategy", "x", "y", "z", "not completed at seeds"], rows),
            ""]
    paired = {}
    if "fcs4" in whole:
        won = [a for a in AXES if best[a] == "fcs4"]
        text = ("- On the means FCS4 has the smallest ISE on " + (", ".join(won) or "no axis"))
        others = [f"{a} ({best[a]} {_fmt(means[best[a]][a])} against FCS4's "
                  f"{_fmt(means['fcs4'][a])})" for a in AXES if best[a] != "fcs4"]
        out += [text + (f"; not on {', '.join(others)}." if others else "."), ""]
        for a in EXPLAIN_AXES:
            rival = min((c for c in whole if c != "fcs4"), key=lambda c: means[c][a], default=None)
            if rival is not None and n >= 2:
                paired[a] = _paired(ise_of["fcs4"][a], ise_of[rival][a], rival)
                out += [f"- {a}, seed by seed against {rival}, the lowest mean of the others: "
                        + paired[a]["text"], ""]
    if partial:
        out += [f"- Seeds without every controller of seed {first}'s comparison, left out: "
                f"{', '.join(map(str, partial))}.", ""]
    return out, {"seeds": list(full), "held_at": held_at,
                 "ise": {c: {a: dict(zip(map(str, full), ise_of[c][a])) for a in AXES}
                         for c in order},
                 "paired": {a: {k: v for k, v in d.items() if k != "text"}
                            for a, d in paired.items()},
                 "not_completed": lost, "left_out": partial}


def _paired(fcs4: list, other: list, name: str) -> dict:
    """FCS4's ISE against another's at the same seeds: the spread of their ratio, at how many
    seeds FCS4 is lower, and the one-sided Wilcoxon signed-rank p-value of the side the seeds
    lean to (exact for these few seeds): how sure the seeds make the verdict."""
    from scipy.stats import wilcoxon

    a, b = np.asarray(fcs4, float), np.asarray(other, float)
    ratio = a / b
    lower = int(np.sum(a < b))
    side = "less" if lower * 2 >= a.size else "greater"
    p = float(wilcoxon(a, b, alternative=side).pvalue) if np.any(a != b) else 1.0
    who = "FCS4" if side == "less" else name
    return {"rival": name, "ratio_median": float(np.median(ratio)),
            "ratio_min": float(ratio.min()), "ratio_max": float(ratio.max()),
            "fcs4_lower_at": lower, "seeds": int(a.size), "lower": who, "p_value": p,
            "text": (f"FCS4 / {name} {_fmt(ratio.min(), 2)}–{_fmt(ratio.max(), 2)} (median "
                     f"{_fmt(float(np.median(ratio)), 2)}), FCS4 lower at {lower} of {a.size}; "
                     f"one-sided Wilcoxon signed-rank p = {_fmt(p, 2)} that {who} is lower.")}


def activity(r: RunData) -> tuple[dict, dict, dict]:
    """Per input of one run: IADU (eq. 87), chatter index, chatter amplitude (% of authority)."""
    full = authority(r)
    u = {k: wrench(r.cols, k) for k in WRENCH}
    return ({k: iadu(u[k]) for k in WRENCH}, {k: chatter_index(u[k]) for k in WRENCH},
            {k: 100.0 * chatter_amplitude(u[k]) / full[k] for k in WRENCH})


def _iadu_ordered(iadu_of: dict, u: str) -> bool:
    return iadu_of["fcs4"][u] < iadu_of["fcs2"][u] < iadu_of["fcs3"][u]


def _ise_gap(by: dict) -> list[str]:
    """The controllers that have no more ISE than FCS4 on x or y (all of them if FCS4 was lost)."""
    out = set()
    for a in EXPLAIN_AXES:
        others = [c for c in by if c != "fcs4" and by[c].info["status"] == "completed"]
        best = min(others, key=lambda c: _ise(by[c]).get(a, math.inf), default=None)
        if best is None:
            continue
        if (by["fcs4"].info["status"] != "completed"
                or _ise(by[best]).get(a, math.inf) <= _ise(by["fcs4"]).get(a, math.inf)):
            out.add(best)
    return sorted(out)


def explain_plan(runs: list[RunData]) -> list[str]:
    """Who to fly again with each source of error switched off, so that the report can show why
    a claim about FCS4 is not held in this group: FCS4, whoever beat it on x or y, and FCS2 and
    FCS3 if the IADU ordering of Table 4 fails; [] if every claim about FCS4 holds."""
    by = {r.controller: r for r in runs if not r.extra}
    if "fcs4" not in by:
        return []
    plan = set(_ise_gap(by))
    fcs4 = activity(by["fcs4"])
    if "fcs2" in by and "fcs3" in by:
        iadu_of = {"fcs4": fcs4[0], "fcs2": activity(by["fcs2"])[0],
                   "fcs3": activity(by["fcs3"])[0]}
        if not all(_iadu_ordered(iadu_of, u) for u in WRENCH):
            plan |= {"fcs2", "fcs3"}
    chatters = any(not x < CHATTER_LIMIT for x in fcs4[1].values())
    return ["fcs4"] + sorted(plan) if plan or chatters else []


def explain_rivals(runs: list[RunData]) -> list[str]:
    """FCS4 and whoever beat it on x or y, [] if no one did: who flies the readings, the scaled
    sizes and the finer step beside the sources-off flights."""
    by = {r.controller: r for r in runs if not r.extra}
    rivals = _ise_gap(by) if "fcs4" in by else []
    return ["fcs4"] + rivals if rivals else []


def explain_readings(runs: list[RunData]) -> list[dict]:
    """The FCS4 parameters to fly once more, as flown, beside the sources-off flights:
    FCS4_READINGS if FCS4 is not the smallest on x or y, else none."""
    return [params for params, _ in FCS4_READINGS] if explain_rivals(runs) else []


def _extra_label(r: RunData) -> str:
    """What sets a flight beside the scenario as written apart: sources off or scaled,
    parameters."""
    parts = ([_variant_label(r.variant) + ("" if _scaling(r.variant) or _finer(r.variant)
                                           else " off")]
             if r.variant else [])
    if r.overrides:
        parts.append(f"{r.controller} with {_overrides_text(r.overrides)}")
    return ", ".join(parts)


def _overrides_text(overrides: dict) -> str:
    return ", ".join(f"{k} = {v:g}" for k, v in overrides.items())


def _scaling(variant: str | None) -> tuple[str, float] | None:
    """(source, factor) of a Scenario.scaled variant, else None."""
    source, star, factor = (variant or "").partition("*")
    return (source, float(factor)) if star else None


def _finer(variant: str | None) -> int | None:
    """K of a Scenario.finer_step variant ("step/K"), else None."""
    head, slash, k = (variant or "").partition("/")
    return int(k) if head == "step" and slash else None


def _group_key(r: RunData) -> tuple[str, float]:
    """(scenario, rate) of the comparison a run belongs to: a finer-step flight belongs to the
    rate it refines."""
    return r.scenario, round(r.rate / (_finer(r.variant) or 1), 6)


def _variant_label(variant: str | None) -> str:
    if variant is None:
        return "nothing (as flown)"
    if variant == "nominal":
        return "everything (`--nominal`)"
    if _scaling(variant):
        source, factor = _scaling(variant)
        return f"{SOURCES.get(source, source)} ×{factor:g} (`{source}`)"
    if _finer(variant):
        return f"a {_finer(variant)}× finer step"
    return ", ".join(f"{SOURCES.get(k, k)} (`{k}`)" for k in
                     (v.removeprefix("-") for v in variant.split()))


def _explain(runs: list[RunData], variants: list[RunData]) -> tuple[list[str], dict]:
    """Each failed claim about FCS4 with each source of error off in turn: for the ISE, which
    source the gap comes from (or that it stays with everything off); for the IADU ordering and
    FCS4's chatter, whether they are the sensor noise through the gains or the laws' own."""
    main = {r.controller: r for r in runs}
    rows_by: dict = {None: main}
    readings = [v for v in variants if v.overrides]
    scaled = [v for v in variants if not v.overrides and _scaling(v.variant)]
    finer = [v for v in variants if not v.overrides and _finer(v.variant)]
    variants = [v for v in variants if not v.overrides and not _scaling(v.variant)
                and not _finer(v.variant)]
    for v in variants:
        rows_by.setdefault(v.variant, {})[v.controller] = v
    order = [None] + [k for k in rows_by if k not in (None, "nominal")] \
        + (["nominal"] if "nominal" in rows_by else [])
    flown = [c for c in ("fcs4", "fcs1", "fcs2", "fcs3")
             if c in main and any(v.controller == c for v in variants)]
    act = {k: {c: activity(rows_by[k][c]) for c in flown if c in rows_by[k]} for k in order}

    def lost(k):
        cell = rows_by[k]
        return ", ".join(f"{c} {cell[c].info['status']}" for c in flown
                         if c in cell and cell[c].info["status"] != "completed") or "—"

    out = ["### Why a claim is not held: each source of error switched off in turn", "",
           f"{', '.join(flown)} flown again (same seed, parameter sets and rate) with one source "
           "of error off, then with all of them off." if flown else
           "No flight with a source of error off (a --nominal comparison has none on); the "
           "flights below are FCS4's and its rivals' at other settings.", ""]
    data: dict = {}
    rivals = [c for c in _ise_gap(main) if c in flown]
    if rivals and "fcs4" in flown:
        text, data["ise"], data["ise_verdict"] = _explain_ise(main, rows_by, order,
                                                              ["fcs4"] + rivals, lost)
        out += text
        text, data["paths"] = _explain_paths(main, rows_by, ["fcs4"] + rivals)
        out += text

    def beaten_by(flights):  # who beat FCS4 on x or y and was flown again in ``flights``
        if not any(v.controller == "fcs4" for v in flights):
            return []
        return [c for c in _ise_gap(main) if any(v.controller == c for v in flights)]

    if beaten_by(scaled):
        text, data["scaled"] = _explain_scaled(main, rows_by, scaled, beaten_by(scaled))
        out += text
    if beaten_by(finer):
        text, data["finer_step"] = _explain_finer(main, finer, beaten_by(finer))
        out += text
    if rivals and readings:
        text, data["readings"] = _explain_readings(main, readings, rivals)
        out += text
    if all(c in flown for c in ("fcs2", "fcs3", "fcs4")):
        iadu_of = {k: {c: a[0] for c, a in act[k].items()} for k in order}
        held = {k: [u for u in WRENCH if len(iadu_of[k]) == len(flown)
                    and _iadu_ordered(iadu_of[k], u)] for k in order}
        if len(held[None]) < len(WRENCH):
            rows = [[_variant_label(k)]
                    + [" / ".join(_fmt(iadu_of[k].get(c, {}).get(u)) for c in
                                  ("fcs4", "fcs2", "fcs3")) for u in WRENCH]
                    + [", ".join(held[k]) or "none", lost(k)] for k in order]
            out += ["#### IADU (eq. 87), FCS4 / FCS2 / FCS3", "",
                    markdown_table(["switched off"] + list(WRENCH) + ["FCS4 < FCS2 < FCS3 on",
                                                                       "not completed"], rows),
                    ""]
            most = max((k for k in order[1:] if k != "nominal"), key=lambda k: len(held[k]),
                       default=None)
            text = f"- As flown the ordering holds on {len(held[None])} of {len(WRENCH)} inputs."
            if most is not None and len(held[most]) > len(held[None]):
                text += (f" It holds on the most, {len(held[most])}, with "
                         f"{_variant_label(most)} off.")
            if "nominal" in held:
                fails = [u for u in WRENCH if u not in held["nominal"]]
                text += (f" With every source off it holds on "
                         f"{', '.join(held['nominal']) or 'none'}" + (
                             ": as flown it is decided by the disturbances and the sensor noise "
                             "passed through each controller's gains, whose sizes the paper does "
                             "not state." if not fails else
                             f"; on {', '.join(fails)} it fails with nothing to excite the "
                             f"controllers, so there the ordering is the control laws' own."))
            out += [text, ""]
            data["iadu"] = {str(k): iadu_of[k] for k in order}
    chat = {k: act[k]["fcs4"][1] for k in order if "fcs4" in act[k]}
    amp = {k: act[k]["fcs4"][2] for k in order if "fcs4" in act[k]}
    if None in chat and any(not x < CHATTER_LIMIT for x in chat[None].values()):
        rows = [[_variant_label(k)] + [f"{_fmt(chat[k][u])} ({_fmt(amp[k][u], 2)} %)"
                                       for u in WRENCH] + [lost(k)] for k in chat]
        out += ["#### FCS4's chattering index (amplitude, % of authority)", "",
                markdown_table(["switched off"] + list(WRENCH) + ["not completed"], rows), ""]
        worst = {k: max(chat[k].values()) for k in chat}

        def at(k):
            u = max(chat[k], key=chat[k].get)
            return f"{_fmt(worst[k])} ({u}, amplitude {_fmt(amp[k][u], 2)} %)"

        singles = {k: w for k, w in worst.items() if k not in (None, "nominal")}
        text = f"- As flown the worst index is {at(None)}."
        if singles:
            k = min(singles, key=singles.get)
            text += f" It falls most with {_variant_label(k)} off: {at(k)}."
        if "nominal" in worst:
            text += (f" With every source off: {at('nominal')}, "
                     + ("free of chattering: the chatter as flown is the disturbances and "
                        "sensor noise through the gains, not the laws' sign terms."
                        if worst["nominal"] < CHATTER_LIMIT else
                        "still chattering with nothing to excite it: the laws' own in discrete "
                        "time (sign terms, the step)."))
        out += [text, ""]
        data["fcs4_chatter"] = {str(k): chat[k] for k in chat}
    return out, data


def _explain_ise(main, rows_by, order, who, lost) -> tuple[list[str], dict, dict]:
    """The ISE part of _explain: FCS4 against the best of ``who`` on x and y, row by row; and per
    axis FCS4 loses on, the verdict: the source whose removal puts FCS4 ahead (``closes_with``)
    and what the gap is (``cause``: that source, the gains, or the sources together; None
    without a flight with every source off)."""
    ratio: dict = {}
    rows = []
    for k in order:
        cell = rows_by[k]
        ise_of = {c: _ise(cell[c]) if c in cell else {} for c in who}
        r = {}
        for a in EXPLAIN_AXES:
            best = min((ise_of[c].get(a, math.inf) for c in who if c != "fcs4"), default=math.inf)
            mine = ise_of["fcs4"].get(a, math.inf)
            r[a] = mine / best if best > 0 and math.isfinite(best) else math.nan
        ratio[k] = r
        rows.append([_variant_label(k)]
                    + [_fmt(ise_of[c].get(a)) for c in who for a in EXPLAIN_AXES]
                    + [_fmt(r[a], 2) for a in EXPLAIN_AXES] + [lost(k)])
    header = (["switched off"] + [f"{c} {a}" for c in who for a in EXPLAIN_AXES]
              + [f"FCS4 / best other, {a}" for a in EXPLAIN_AXES] + ["not completed"])
    out = ["#### ISE, m² s: FCS4 is not the smallest on x or y", "",
           "A ratio below 1 is FCS4 ahead.", "", markdown_table(header, rows), ""]
    # A source switched off should make a flight easier. Where a controller does more than
    # ×3 worse without one (or is lost), that row says nothing about the gap's cause; it is
    # reported as a finding of its own.
    worse = {k: [c for c in who if c in rows_by[k] and (
        rows_by[k][c].info["status"] != "completed"
        or any(_ise(rows_by[k][c]).get(a, math.inf) > 3.0 * _ise(main[c]).get(a, math.inf)
               for a in EXPLAIN_AXES))] for k in order if k is not None}
    verdicts = {}
    for a in EXPLAIN_AXES:
        r0 = ratio[None][a]
        if not r0 >= 1.0:
            continue
        singles = {k: ratio[k][a] for k in order if k not in (None, "nominal") and not worse[k]
                   and math.isfinite(ratio[k][a])}
        text = f"- {a}: as flown FCS4 has {_fmt(r0, 2)}× the best other's ISE."
        k = min(singles, key=singles.get) if singles else None
        if k is not None:
            text += (f" The gap narrows most with {_variant_label(k)} off: "
                     f"{_fmt(singles[k], 2)}×"
                     + (" (FCS4 then smallest)." if singles[k] < 1.0 else "."))
        closes = k if k is not None and singles[k] < 1.0 else None
        verdict = verdicts[a] = {"ratio": r0, "closes_with": closes, "cause": None}
        if "nominal" in ratio:
            rn = ratio["nominal"][a]
            open_ = UNSTATED.get(closes.removeprefix("-")) if closes else None
            text += f" With every source off: {_fmt(rn, 2)}×"
            if rn >= 1.1 and closes:
                verdict["cause"] = closes
                text += (f": the other tracks closer when nothing disturbs either, but as flown "
                         f"what decides it is {_variant_label(closes)}"
                         + (f", whose size the paper does not state ({open_}; ours: the "
                            f"scenario file's)." if open_ else "."))
            elif rn >= 1.1:
                verdict["cause"] = "gains"
                text += (": the gap stays, so it is in the controllers' gains and the step, not "
                         "in the disturbances or sensor errors.")
                decay = _attitude_decay(main["fcs4"])
                if decay is not None:
                    verdict["attitude_decay_s"] = decay
                    text += f" {_decay_text(decay)}."
            else:
                verdict["cause"] = "sources"
                text += (": the gap comes from the disturbances and sensor errors." if rn <= 0.9
                         else ": about even, so the gap comes from the disturbances and sensor "
                              "errors.")
        out.append(text)
    for k, cs in worse.items():
        for c in cs:
            got = rows_by[k][c]
            out.append(f"- {c} does worse with {_variant_label(k)} off than as flown: "
                       + ("it " + got.info["status"] + f" ({got.info.get('reason', '')})"
                          if got.info["status"] != "completed" else
                          ", ".join(f"ISE {a} {_fmt(_ise(got).get(a))} against "
                                    f"{_fmt(_ise(main[c]).get(a))}" for a in EXPLAIN_AXES))
                       + ". Taking a source away made this flight harder: the row shows a "
                         "failure of its own (gains that lean on the source), not the cause of "
                         "the gap.")
    out.append("")
    return (out, {str(k): {c: _ise(rows_by[k][c]) for c in who if c in rows_by[k]}
                  for k in order}, verdicts)


def _against_best(cell: dict, rivals: list[str]) -> tuple[list[str], dict]:
    """One row of flights ({controller: run}; a run that did not complete has no ISE): the
    table cells of FCS4's and the ``rivals``' ISE and of the ratios (``_against_header``), and
    per axis FCS4's ISE over the best rival's."""
    ise_of = {c: _ise(cell[c]) if cell[c].info["status"] == "completed" else {}
              for c in ["fcs4"] + rivals if c in cell}
    ratio = {}
    for a in EXPLAIN_AXES:
        best = min((ise_of[c].get(a, math.inf) for c in rivals if c in ise_of), default=math.inf)
        ratio[a] = ise_of.get("fcs4", {}).get(a, math.inf) / best if best > 0 else math.nan
    cells = ([_fmt(ise_of.get(c, {}).get(a)) for c in ["fcs4"] + rivals for a in EXPLAIN_AXES]
             + [_fmt(ratio[a], 2) for a in EXPLAIN_AXES])
    return cells, ratio


def _against_header(rivals: list[str]) -> list[str]:
    return ([f"{c} {a}" for c in ["fcs4"] + rivals for a in EXPLAIN_AXES]
            + [f"FCS4 / best other, {a}" for a in EXPLAIN_AXES])


def explain_scalings(runs: list[RunData], on: list[str]) -> list[tuple]:
    """(source, keys, factor, controllers) to fly beside the sources-off flights where FCS4 is
    not the smallest on x or y: each SCALINGS source the scenario has on, at each factor, for
    FCS4 and whoever beat it; [] otherwise."""
    who = explain_rivals(runs)
    return [(source, keys, f, who) for source, (keys, factors) in SCALINGS.items()
            if source in on and who for f in factors]


def _explain_scaled(main, rows_by, scaled, rivals) -> tuple[list[str], dict]:
    """FCS4 against the best of ``rivals`` with the size of a source scaled (SCALINGS): as
    flown (×1), at each factor flown, and off (×0) if that flight is there."""
    out, data = [], {}
    for source in dict.fromkeys(_scaling(v.variant)[0] for v in scaled):
        cells = {1.0: main}
        for v in scaled:
            if _scaling(v.variant)[0] == source:
                cells.setdefault(_scaling(v.variant)[1], {})[v.controller] = v
        if f"-{source}" in rows_by:
            cells[0.0] = rows_by[f"-{source}"]
        rows, ratio = [], {}
        for f in sorted(cells, reverse=True):
            cell = cells[f]
            if "fcs4" not in cell:
                continue
            cells_f, ratio[f] = _against_best(cell, rivals)
            rows.append([f"×{f:g}"] + cells_f)
        keys = SCALINGS.get(source, (("size",), ()))[0]
        out += [f"#### {SOURCES.get(source, source)} at other sizes", "",
                f"FCS4 and {', '.join(rivals)} flown again with "
                + " and ".join(f"`{source}.{k}`" for k in keys)
                + " scaled (×1 is as flown, ×0 the source off); " + (
                    f"the paper does not state it ({UNSTATED[source]})." if source in UNSTATED
                    else "the paper states it."), "",
                markdown_table(["size"] + _against_header(rivals), rows), ""]
        for a in EXPLAIN_AXES:
            wins = [f for f in sorted(ratio) if ratio[f][a] < 1.0]
            if not wins:
                out.append(f"- {a}: FCS4 is not the smallest at any size flown.")
            elif len(wins) == len(ratio):
                out.append(f"- {a}: FCS4 is the smallest at every size flown.")
            elif all(f in wins for f in sorted(ratio) if f <= max(wins)):
                out.append(f"- {a}: FCS4 is the smallest at ×{max(wins):g} and below, not above"
                           f": the claim turns on the size of {SOURCES.get(source, source)}.")
            else:
                out.append(f"- {a}: FCS4 is the smallest at " + ", ".join(
                    f"×{f:g}" for f in wins) + " only.")
        out.append("")
        data[source] = {f"{f:g}": r for f, r in ratio.items()}
    return out, data


def _explain_finer(main, finer, rivals) -> tuple[list[str], dict]:
    """FCS4 against the best of ``rivals`` as flown and at a finer step (Scenario.finer_step,
    flown for explain_rivals)."""
    k = _finer(finer[0].variant)
    cells = {1: main, k: {v.controller: v for v in finer}}
    rows, ratio = [], {}
    for step, cell in cells.items():
        cells_k, ratio[step] = _against_best(cell, rivals)
        rate = next(iter(cell.values())).rate
        rows.append(["as flown" if step == 1 else f"÷{step}", f"{rate:g}"] + cells_k)
    out = [f"#### The same flights at a {k}× finer step", "",
           f"FCS4 and {', '.join(rivals)} flown again as flown at {k}× the rate, same gains, "
           f"the sensors' white noise ×√{k} per sample so that its density is as flown: only "
           f"the step changes. A threshold set on the noise per sample (FCS4's fal zones of "
           f"2 cm) then meets √{k} times more of it.", "",
           markdown_table(["step", "rate Hz"] + _against_header(rivals), rows), ""]
    for a in EXPLAIN_AXES:
        r1, rk = ratio[1][a], ratio[k][a]
        if not r1 >= 1.0:
            continue
        out.append(f"- {a}: FCS4 / best other {_fmt(r1, 2)}× as flown, {_fmt(rk, 2)}× at the finer "
                   "step: " + (
                       "FCS4 is then the smallest, so the step decides it." if rk < 1.0 else
                       "narrower but not closed: the step is part of it." if rk <= r1 / 1.5 else
                       "the step does not explain the gap."))
    out.append("")
    return out, {str(step): r for step, r in ratio.items()}


def _explain_readings(main, readings, rivals) -> tuple[list[str], dict]:
    """FCS4 flown as flown with parameters over its set (FCS4_READINGS), against the best of
    ``rivals`` on x and y."""
    best = {a: min((_ise(main[c]).get(a, math.inf), c) for c in rivals) for a in EXPLAIN_AXES}
    rows, data = [], {}
    for r in readings:
        name = _overrides_text(r.overrides)
        got = _ise(r) if r.info["status"] == "completed" else {}
        data[name] = {"controller": r.controller, "status": r.info["status"], "ise": got,
                      "what": next((w for p, w in FCS4_READINGS if p == r.overrides), "")}
        rows.append([f"{r.controller}, `{name}`", r.info["status"]]
                    + [_fmt(got.get(a)) for a in EXPLAIN_AXES]
                    + [_fmt(got.get(a, math.nan) / best[a][0], 2) for a in EXPLAIN_AXES])
    out = ["#### FCS4 with a reading the paper does not make", "",
           "Flown as flown, with parameters over FCS4's set; ratios are to the best other as "
           "flown (" + ", ".join(f"{a}: {best[a][1]} {_fmt(best[a][0])}" for a in EXPLAIN_AXES)
           + ").", "",
           markdown_table(["flight", "status"] + [f"ISE {a}" for a in EXPLAIN_AXES]
                          + [f"/ best other, {a}" for a in EXPLAIN_AXES], rows), ""]
    for name, d in data.items():
        ahead = [a for a in EXPLAIN_AXES if d["ise"].get(a, math.inf) < best[a][0]]
        out.append(f"- `{name}`: {d['what']} " + (
            "With it FCS4 is the smallest on x and y: as flown, what it gives up decides the "
            "comparison." if len(ahead) == len(EXPLAIN_AXES) else
            f"With it FCS4 is the smallest on {ahead[0]} only." if ahead else
            "With it FCS4 is still not the smallest on x or y: the gap is not this."))
    out.append("")
    return out, data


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
    if on.info["status"] != "completed" or off.info["status"] != "completed" \
            or column not in on.cols or on.rate / 2 < PATH_BANDS[-1][1]:
        return None
    n = min(on.cols["t"].size, off.cols["t"].size)
    if n < 64:
        return None
    caused = on.cols[axis][:n] - off.cols[axis][:n]
    return {"ise": ise(on.cols["t"][:n], caused),
            "bands": band_gain(on.cols[column][:n], caused, on.rate, PATH_BANDS)}


def _explain_paths(main, rows_by, who) -> tuple[list[str], dict]:
    """For each logged source switched off in turn: how FCS4 and its rivals pass it to x, y."""
    out, data = [], {}
    for source, (unit, _) in SOURCE_SIGNALS.items():
        off = rows_by.get("-" + source)
        if not off:
            continue
        paths = {c: {a: source_path(main[c], off[c], source, a) for a in EXPLAIN_AXES}
                 for c in who if c in main and c in off}
        data[source] = paths
        rows = [[c, a, _fmt(p["ise"])] + [f"{_fmt(g, 2)} ({_fmt(k, 2)})" for g, k in p["bands"]]
                for c, by_axis in paths.items() for a, p in by_axis.items() if p is not None]
        if not rows:
            continue
        out += [f"#### How {SOURCES[source]} reaches the position, per frequency band", "",
                f"The position error it causes is the flight as flown minus the same flight "
                f"with it off; the gain ({unit}) is from its logged signal to that error "
                f"(Welch H1), coherence in brackets.", "",
                markdown_table(["controller", "axis", "ISE of the error it causes, m² s"]
                               + [f"{lo:g}–{hi:g} Hz" for lo, hi in PATH_BANDS], rows), ""]
        peaks, apart = {}, {}
        for c, by_axis in paths.items():
            cells = [(g, k, a, b) for a, p in by_axis.items() if p is not None
                     for (g, k), b in zip(p["bands"], PATH_BANDS)]
            linear = [(g, a, b) for g, k, a, b in cells if k >= 0.5]
            if len(linear) * 2 >= len(cells):
                peaks[c] = max(linear)
            else:
                apart[c] = (len(linear), len(cells))
        if peaks:
            out.append("- Largest gain where the coherence is at least 0.5: " + "; ".join(
                f"{c} {_fmt(g, 2)} ({a}, {b[0]:g}–{b[1]:g} Hz)" for c, (g, a, b) in peaks.items())
                + "." + (" Above 1 the loop amplifies the sensor's own error." if unit == "m per m"
                         and max(g for g, _, _ in peaks.values()) > 1.0 else ""))
        for c, (n, m) in apart.items():
            out.append(f"- {c}: the coherence is at least 0.5 in only {n} of {m} cells, so its "
                       f"flight with this source off parts from the flight as flown: the error "
                       f"the source causes is not a linear response to it. Read its ISE, not its "
                       f"gains.")
        out.append("")
    return out, data


def _factor_notes(order, by, p_ise, p_iadu, iadu_ours, sc) -> list[str]:
    """The figures more than ×3 from the paper's, one table row each, and why: each reason told
    once, below the table, and named in its rows by a letter."""
    rows, reasons = [], {}

    def row(c, figure, ov, pv, ratio, why):
        letter = reasons.setdefault(why, string.ascii_lowercase[len(reasons)])
        rows.append([LABELS.get(c, c), figure, _fmt(ov), _fmt(pv), _fmt(ratio, 2),
                     f"({letter})"])

    for c in order:
        ours = _ise(by[c])
        for a, pv in zip(AXES, p_ise.get(c, [])):
            ov = ours.get(a)
            if ov is None or pv is None or pv <= 0 or not math.isfinite(ov):
                continue
            ratio = ov / pv
            if 1 / 3 <= ratio <= 3:
                continue
            if by[c].info["status"] != "completed":
                why = f"the run did not complete ({by[c].info['status']})."
            elif a == "z" and sc == "scenario2":
                why = ("z is dominated by the take-off from the ground to 3 m at t = 0 (eq. 88 "
                       "starts at 3 m); how the paper's vehicle left the ground is not stated.")
            elif a == "z":
                why = ("the altitude profile depends on the B-spline's time law, which the paper "
                       "does not state (ours: scenarios/scenario1.toml).")
            elif c == "fcs4" and ratio > 3:
                why = ("FCS4 is velocity-free: its FXESO differentiates the measured position, so "
                       "the position error of eq. (85), whose size the paper does not state "
                       "(ours: 2 cm), sets its floor (off, the readings set's x and y ISE in "
                       "scenario 2 fall 2-3×, docs/fcs4.md §9.2); and with section 4.2's gains "
                       "the attitude surface's slow root (-1.3 rad/s) and the FXESO's lightly "
                       "damped poles bound it (docs/fcs4.md §0b; the 25hz set retunes them).")
            elif c == "fcs4" or ratio < 1 / 3:
                why = ("the floor of the ISE is set by the measurement errors and disturbance "
                       "intensities, which the paper does not state (P_e, gyro noise, wind "
                       "intensity; ours in the scenario file), and by the B-spline's time law.")
                if c != "fcs4":
                    why += (" And it reads the GPS velocity, which the scenarios leave exact "
                            "(eqs. 84-85 err only the gyro and the position) where the paper's "
                            "premise is that measured velocities are noisy: at 0.15 m/s of "
                            "velocity error FCS2's x and y ISE in scenario 2 rise 3.5× "
                            "(docs/fcs4.md §9.1b).")
            else:
                why = ("wind intensity, k_dP and the B-spline time law are not stated by the "
                       "paper; and its PID gains for FCS1 and the comparison controllers' gains "
                       "are not printed (ours: docs/).")
            row(c, f"ISE {a}", ov, pv, ratio, why)
        for u, pv in zip(WRENCH, p_iadu.get(c, [])):
            ov = iadu_ours.get(c, {}).get(u)
            if ov is None or not pv:
                continue
            ratio = ov / pv
            if 1 / 3 <= ratio <= 3:
                continue
            row(c, f"IADU {u}", ov, pv, ratio, "IADU normalisation: the paper's values cannot "
                "be the raw integral of eq. (87) in N or N m; ours is.")
    if not rows:
        return []
    return (["### Where our figures differ from the paper's by more than ×3", "",
             markdown_table(["control strategy", "figure", "ours", "paper", "ours / paper",
                             "why"], rows), ""]
            + [f"- ({letter}) {why}" for why, letter in reasons.items()] + [""])


def glance(tables: dict) -> list[str]:
    """Every group's verdict on each claim in one table, the report's opening: the claim, and per
    group held or not at the seed of its tables (with the count over seeds where there are
    more); then in how many groups FCS4 has the smallest ISE on both x and y."""
    tags = [t for t in tables if tables[t]["claims"]]
    if not tags:
        return []

    def head(tag):
        pset = tables[tag]["param_sets"].get("fcs4")
        return (f"{tables[tag]['scenario']}, {tables[tag]['rate_hz']:g} Hz"
                + (f" (FCS4 `{pset}`)" if pset else ""))

    rows = []
    for key, text in CLAIMS.items():
        cells = []
        for tag in tags:
            held = tables[tag]["claims"].get(key)
            if held is None:
                cells.append("—")
                continue
            seeds = tables[tag]["over_seeds"]
            count = (f" (holds at {len(seeds['held_at'][key])} of {len(seeds['seeds'])} seeds)"
                     if seeds else "")
            cells.append(("held" if held else "not held") + count)
        if any(c != "—" for c in cells):
            rows.append([text] + cells)
    both = [t for t in tags if all(tables[t]["claims"].get(f"smallest_ise_{a}")
                                   for a in EXPLAIN_AXES)]
    out = ["## The paper's claims at a glance", "",
           "Each comparison's verdict at the seed of its tables (and, where it was flown at "
           "more seeds, at how many of them the claim holds); the numbers, and why a claim is "
           "not held, are in its section.", "",
           markdown_table(["claim"] + [head(t) for t in tags], rows), "",
           f"FCS4 has the smallest ISE on both x and y in {len(both)} of {len(tags)} "
           f"comparisons" + (f": {', '.join(head(t) for t in both)}." if both else "."), ""]
    why = []
    for tag in tags:
        off = tables[tag]["with_sources_off"]
        finer = off.get("finer_step", {}).get(str(FINER_STEP), {})
        said: dict = {}
        for a, v in off.get("ise_verdict", {}).items():
            said.setdefault(_verdict_text(v, finer.get(a)), []).append(a)
        parts = []
        for text, axes in said.items():
            ratios = _per_axis({a: off["ise_verdict"][a]["ratio"] for a in axes}, axes)
            step = ("; at the finer step " + _per_axis(finer, axes)
                    if all(a in finer for a in axes) else "")
            closes = (off["ise_verdict"][axes[0]]["closes_with"] or "").removeprefix("-")
            sizes = {f: r for f, r in off.get("scaled", {}).get(closes, {}).items()
                     if f not in ("0", "1") and all(a in r for a in axes)}
            smaller = ("; with it at " + " and ".join(f"×{f}" for f in sizes)
                       + " of its size, FCS4 has "
                       + " and ".join(_per_axis(r, axes) for r in sizes.values()) if sizes else "")
            parts.append(f"{' and '.join(axes)} (FCS4 {ratios} the best other's ISE{step}): "
                         f"{text}{smaller}")
        lost = [a for a in EXPLAIN_AXES
                if tables[tag]["claims"].get(f"smallest_ise_{a}") is False
                and a not in off.get("ise_verdict", {})]
        if lost:
            parts.append(f"{' and '.join(lost)}: not measured, the flights with sources off "
                         f"were not flown (`--no-explain`)")
        if parts:
            why.append(f"- {head(tag)}: " + "; ".join(parts) + ".")
    if why:
        out += ["Where FCS4 is not the smallest on x or y, what its section's flights with "
                "each source of error off say:", ""] + why + [""]
    return out


def _per_axis(ratios: dict, axes: list[str]) -> str:
    """One ratio per axis, in the order of ``axes``: "1.4× / 1.7×"."""
    return " / ".join(_fmt(ratios[a], 2) + "×" for a in axes)


def _attitude_decay(r: RunData) -> float | None:
    """The slower of roll's and pitch's sliding-motion decay of (28), from the run's settling
    bounds (``attitude_sliding_decay_*``, s); None for a run that has none."""
    b = r.info["controller"].get("settling_bounds") or {}
    got = [b[k] for k in ("attitude_sliding_decay_phi", "attitude_sliding_decay_theta") if k in b]
    return max(got) if got else None


def _decay_text(decay: float) -> str:
    from firmware_stub.fcs.fcs4 import DECAY_FROM, DECAY_TO

    return (f"FCS4's roll and pitch, on their surface (28), take {_fmt(decay, 3)} s to bring a "
            f"{DECAY_FROM:g} rad error to {DECAY_TO:g} rad (settling bound "
            f"`attitude_sliding_decay_*`, docs/fcs4.md §0b)")


def _verdict_text(v: dict, finer: float | None) -> str:
    """One phrase for _explain_ise's verdict on one axis; ``finer``, FCS4 / the best other at
    FINER_STEP times the rate, if flown."""
    cause, closes = v["cause"], v["closes_with"]
    decay = f": {_decay_text(v['attitude_decay_s'])}" if "attitude_decay_s" in v else ""
    if cause == "gains" and finer is not None and finer >= 1.0:
        return (f"the gap stays with every source off and at a {FINER_STEP}× finer step, so it "
                f"is in the gains{decay}")
    if cause == "gains":
        return f"the gap stays with every source off, so it is in the gains and the step{decay}"
    if cause == "sources":
        return ("the disturbances and sensor errors together: with every source off FCS4 is "
                "not behind")
    if closes is None:
        return "no single source off puts FCS4 ahead"
    open_ = UNSTATED.get(closes.removeprefix("-"))
    return (f"{_variant_label(closes)} decides it (FCS4 is ahead with it off)"
            + (f", and the paper does not state its size ({open_})" if open_ else ""))


def build_report(run_dirs: list[Path], out: Path, title: str = "pil-bench comparison",
                 pool=None) -> Path:
    """Write ``out/report.md``, ``out/tables.json`` and ``out/figures-*/``; return the report.
    ``pool``, an executor, reads the runs and draws each group's figures in its workers. A run's
    columns are read where they are used: a figure's worker reads the columns it draws."""
    each = map if pool is None else pool.map
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runs = list(each(load_run, run_dirs))
    groups: dict[tuple, list[RunData]] = {}
    variants: dict[tuple, list[RunData]] = {}
    for r in runs:
        (variants if r.extra else groups).setdefault(_group_key(r), []).append(r)
    for key in [k for k in variants if k not in groups]:
        groups[key] = variants.pop(key)  # only flights beside the scenario as written (pil-run
        #                                  --nominal, --param): they are the comparison
    tables, drawn = {}, []
    for (sc, rate), group in sorted(groups.items()):
        try:
            paper = load_scenario(sc).data["paper"]
        except Exception:  # a scenario of the user's own, no longer findable: no paper values
            paper = {}
        tag = f"{sc}-{rate:g}hz"
        fig_dir = out / f"figures-{tag}"
        seeds = _split_seeds(group)
        first = next(iter(seeds))
        group = seeds[first]
        beside = [v for v in variants.get((sc, rate), []) if v.seed == first]
        text, data = _group_report(group, paper, beside, seeds)
        aside = len(variants.get((sc, rate), [])) - len(beside)
        if aside:
            text += (f"\n{aside} flight(s) beside the comparison at seeds other than {first} "
                     f"are not shown: the 'why' is told at the seed of the tables.\n")
        drawn.append((text, fig_dir, [(r.label, r.cols) for r in group]))
        tables[tag] = data
    parts = ([f"# {title}", ""] + glance(tables)
             + [f"<details><summary>{len(runs)} run folders</summary>", "",
                ", ".join(f"`{r.dir.name}`" for r in runs), "", "</details>", ""])
    jobs = [figures.figure_jobs(runs_, fig_dir) for _, fig_dir, runs_ in drawn]
    made = iter(list(each(figures.draw, [job for group in jobs for job in group])))
    for (text, fig_dir, _), group in zip(drawn, jobs):
        pngs = [p for p in (next(made) for _ in group) if p is not None]
        parts += [text, "### Figures\n"] + [f"![{p.stem}]({fig_dir.name}/{p.name})\n"
                                             for p in pngs]
    report = out / "report.md"
    report.write_text("\n".join(parts) + "\n")
    write_json(out / "tables.json", tables)
    return report
