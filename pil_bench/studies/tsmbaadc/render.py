"""report.md from tables.json's data (judge.py) and nothing else: every sentence of the report is
here, every number in it is the data's."""

from __future__ import annotations

from ...metrics import CHATTER_SEGMENT, LINE_RATIO, SWITCHING_FLOOR, WRENCH
from ...report import markdown_table
from ...runs import finer, scaling, sources_off
from ...scenario import SOURCES
from . import paper, plan, theory
from .judge import AXES, EXPLAIN_AXES, PATH_BANDS

# Why our figure is more than judge.BEYOND times the paper's, by judge.beyond_paper's keys.
BEYOND_REASONS = {
    "not_completed": "the run did not complete ({status}).",
    "shortened": "the run was flown for {duration_s:g} s, less than its scenario's (--duration): "
                 "the paper's figure is of the whole flight.",
    "takeoff": "z is dominated by the take-off from the ground to 3 m at t = 0 (eq. 88 starts at "
               "3 m); how the paper's vehicle left the ground is not stated.",
    "time_law": "the altitude profile depends on the B-spline's time law, which the paper does "
                "not state (ours: the scenario file's).",
    "velocity_free": "FCS4 is velocity-free: its FXESO differentiates the measured position, so "
                     "the position error of eq. (85), whose size the paper does not state "
                     "(ours: the scenario file's), sets its floor; and with section 4.2's gains "
                     "the attitude surface's slow root and the FXESO's lightly damped poles "
                     "bound it (their figures: tables.json's settling_bounds; the 25hz set "
                     "retunes them).",
    "unstated_floor": "the floor of the ISE is set by the measurement errors and disturbance "
                      "intensities, which the paper does not state (P_e, gyro noise, wind "
                      "intensity; ours in the scenario file), and by the B-spline's time law.",
    "unprinted_gains": "wind intensity, k_dP and the B-spline time law are not stated by the "
                       "paper; and its PID gains for FCS1 and the comparison controllers' gains "
                       "are not printed (ours: docs/).",
    "iadu_normalisation": "IADU normalisation: the paper's values cannot be the raw integral of "
                          "eq. (87) in N or N m; ours is.",
}
BEYOND_REASONS["unstated_floor_gps"] = BEYOND_REASONS["unstated_floor"] + (
    " And it reads the GPS velocity, which the scenarios leave exact (eqs. 84-85 err only the "
    "gyro and the position) where the paper's premise is that measured velocities are noisy.")
# What each of plan.READINGS is, in a sentence.
READING_TEXTS = {
    "gps_velocity": "FCS4's law with the GPS velocity that FCS1–3 read, in (61), in place of its "
                    "velocity-free observer's estimate (the FXESO still estimates the "
                    "disturbance): what giving up the velocity costs on this bench.",
}


def _fmt(v, digits=3) -> str:
    if v is None or (isinstance(v, float) and v != v) or v in (float("inf"), float("-inf")):
        return "—"
    return f"{v:.{digits}g}"


def _key(k: str) -> str | None:
    """A variant as tables.json keys it ("None" for the flight as flown)."""
    return None if k == "None" else k


def _me() -> str:
    return paper.proposed()


def variant_label(variant: str | None) -> str:
    if variant is None:
        return "nothing (as flown)"
    if variant == "nominal":
        return "everything (`--nominal`)"
    if scaling(variant):
        source, factor = scaling(variant)
        return f"{SOURCES.get(source, source)} ×{factor:g} (`{source}`)"
    if finer(variant):
        return f"a {finer(variant)}× finer step"
    return ", ".join(f"{SOURCES.get(k, k)} (`{k}`)" for k in sources_off(variant))


def _overrides_text(overrides: dict) -> str:
    return ", ".join(f"{k} = {v:g}" for k, v in overrides.items())


def _beside_label(b: dict) -> str:
    v = b["variant"]
    parts = ([variant_label(v) + ("" if scaling(v) or finer(v) else " off")] if v else [])
    if b["overrides"]:
        parts.append(f"{b['controller']} with {_overrides_text(b['overrides'])}")
    return ", ".join(parts)


def report(tables: dict, title: str, folders: list[str], left_out: dict | None = None) -> str:
    """The whole of report.md: the opening over every group, then each group's section.
    ``left_out``: {run folder: its reason} of the runs that flew no step, named so that the
    report does not seem to have lost them."""
    parts = ([f"# {title}", ""] + glance(tables)
             + [f"<details><summary>{len(folders)} run folders</summary>", "",
                ", ".join(f"`{name}`" for name in folders), "", "</details>", ""])
    if left_out:
        parts += ["Left out, having flown no step: "
                  + "; ".join(f"`{name}` ({why})" if why else f"`{name}`"
                              for name, why in sorted(left_out.items())), ""]
    for tag, g in tables.items():
        parts += [group(g), flights(g), "### Figures\n"] + [
            f"![{name.rsplit('.', 1)[0]}](figures-{tag}/{name})\n" for name in g["figures"]]
    return "\n".join(parts) + "\n"


def flights(g: dict) -> str:
    """Every flight of a comparison (its seeds, the flights beside it), how each was flown."""
    rows = [[f["folder"], f["controller"], str(f["param_set"]),
             ", ".join(filter(None, [variant_label(f["variant"]) if f["variant"] else "",
                                     _overrides_text(f["overrides"])])) or "as written",
             str(f["seed"]), f["firmware"], str(f["link"]), str(f["pace"]),
             f"{f['rate_hz']:g}", f["status"]]
            for f in g.get("flights", [])]
    return "\n".join([f"<details><summary>The {len(rows)} flights of this comparison: seed, "
                      f"firmware, link, pacing and rate of each</summary>", "",
                      markdown_table(["run folder", "controller", "parameter set",
                                      "flown as", "seed", "firmware", "link", "pacing",
                                      "rate Hz", "status"], rows), "", "</details>", ""])


def sets_text(g: dict) -> str:
    """The parameter sets a comparison flies, named where they are not the controller's only
    one ("default"): "FCS1 `25hz`, FCS4 `25hz`"."""
    named = [f"{c.upper()} `{s}`" for c, s in g["param_sets"].items() if s != "default"]
    return ", ".join(named) or "every controller's default"


def heading(g: dict) -> str:
    """A comparison's name: scenario, rate, and the parameter sets it flies."""
    whose = ", the paper's own gains" if g.get("sets") == "paper" else ""
    return f"{g['scenario']} at {g['rate_hz']:g} Hz{whose} ({sets_text(g)})"


def title(g: dict) -> str:
    """A comparison's name with what sets its flights beside the scenario as written (a
    comparison of --nominal runs, say)."""
    labels = sorted({_beside_label(b) for b in g["beside"]})
    return heading(g) + (f", {'; '.join(labels)}" if labels else "")


def group(g: dict) -> str:
    """One comparison's section."""
    order = list(g["runs"])
    out = [f"## {title(g)}", ""]
    out.append(markdown_table(["run", "parameter set", "seed", "firmware", "link", "pacing",
                               "rate Hz", "status", "why it stopped"],
                              [[paper.label(c), r["param_set"], str(r["seed"]),
                                r["firmware"], r["link"], r["pace"],
                                f"{r['rate_hz']:g}", r["status"], r["reason"]]
                               for c, r in g["runs"].items()]))
    out.append("")
    printed = g["paper"]
    rows = []
    for c in order:
        cells = [(f"**{_fmt(g['ise'][c].get(a))}**" if g["best_ise"][a] == c
                  else _fmt(g["ise"][c].get(a))) for a in AXES]
        rows.append([paper.label(c)] + cells
                    + [_fmt(v) for v in printed["ise"].get(c, [None] * 3)])
    layout = f"; layout of Table {printed['ise_table']}" if printed["ise_table"] else ""
    out += [f"### ISE, m² s (eq. 86{layout})", "",
            markdown_table(["control strategy", "x", "y", "z", "paper x", "paper y", "paper z"],
                           rows),
            "", "Best of ours in bold. A run that did not complete is integrated up to where it "
            "stopped.", ""]
    table4 = paper.data()["iadu"]
    rows = []
    for c in order:
        rows.append([paper.label(c)] + [_fmt(g["iadu"][c][u]) for u in WRENCH]
                    + [_fmt(g["iadu_per_s"][c][u]) for u in WRENCH]
                    + [_fmt(v) for v in printed["iadu"].get(c, [None] * 4)])
    out += [f"### IADU (eq. 87; layout of Table {table4['table']})", "",
            markdown_table(["control strategy"] + list(WRENCH) + [f"{u} /s" for u in WRENCH]
                           + [f"paper {u}" for u in WRENCH], rows),
            "", "Ours is eq. (87) taken literally on the commanded wrench (N and N m): the total "
            "variation Σ|Δu| over the flight; '/s' divides it by the flight's duration. The "
            "paper's values are far smaller than any raw total variation of a thrust of ~20 N "
            "flying these trajectories, so they must be normalised in a way the paper does not "
            "state; compare orderings, not magnitudes.", ""]
    rows = [[paper.label(c)] + [_chatter_cell(g["chatter"][c][u]) for u in WRENCH]
            for c in order]
    out += ["### Chattering: switching and broadband activity, % of authority", "",
            markdown_table(["control strategy"] + list(WRENCH), rows), "",
            CHATTER_TEXT, ""]
    at = f" (seed {g['seed']})" if g["seeds_flown"] > 1 else ""
    rows = _claim_rows(g)
    out += [f"### The paper's claims on this bench{at}", "",
            markdown_table(["claim", "verdict", "numbers"], rows) if rows else
            "None can be judged from these flights: each needs completed (or diverged) flights "
            "of the controllers it names, FCS4's smallest ISE at least one other beside it.", ""]
    if g["over_seeds"]:
        out += over_seeds(g)
    if g["with_sources_off"]:
        out += explain(g["with_sources_off"], not all(g["claims"].values()))
    if g.get("unused"):
        names = sorted({f"{paper.label(f['controller'])} ({_beside_label(f)})"
                        for f in g["unused"]})
        out += [f"Flights beside this comparison that it does not use: {'; '.join(names)}. "
                f"Each is read beside its controller's flight as written, and "
                f"{paper.label(_me())}'s, and one of them is not among the runs. They are in "
                f"the flights list.", ""]
    out += beyond_paper(g["beyond_paper"])
    text = "\n".join(out)
    if g["aside"]:
        text += (f"\n{g['aside']} flight(s) beside the comparison at seeds other than {g['seed']}"
                 f" are not shown: the 'why' is told at the seed of the tables.\n")
    return text


CHATTER_TEXT = (
    "Each cell: the switching, then (after the slash) the broadband rest, both as the RMS "
    "amplitude in per cent of what the rotors can produce on that input (eqs. 12-13 at the "
    "rotor limits); **chattering** in bold. The switching is what repeats itself at a period "
    "of 2 to 10 samples: the lines above fs/10 of the control's Welch spectrum "
    f"({CHATTER_SEGMENT}-sample Hann segments), each less the continuum either side of it: a "
    "control that alternates ±a from sample to sample has a switching part of a, a limit cycle "
    "of a few samples its RMS. The broadband part is the rest of what a 2nd-order Butterworth "
    "low-pass at fs/20 (zero phase; 1.25 Hz at 25 Hz) removes: the gyro and position noise of "
    "eqs. (84)-(85) passed through a controller's gains, or any fast response; noise of any "
    "smooth spectrum has no line. A control chatters when a line has at least "
    f"{LINE_RATIO:g}× the continuum's power in its bin and the lines an amplitude of at least "
    f"{100 * SWITCHING_FLOOR:g} % of the authority (below what an ESC's command resolves). "
    "`pil_bench.metrics.chatter`; a sign() of white noise is broadband, not a line.")


def _pct(v) -> str:
    return _fmt(100.0 * v, 2) if isinstance(v, (int, float)) else _fmt(v)


def _chatter_cell(parts: dict) -> str:
    cell = f"{_pct(parts['switching'])} / {_pct(parts['broadband'])}"
    return f"**{cell}**" if parts["chattering"] else cell


def _claim_rows(g: dict) -> list:
    rows = []
    for key, held in g["claims"].items():
        claim, ev = paper.claims()[key], g["evidence"][key]
        verdict = "held" if held else "not held"
        if claim["kind"] == "smallest":
            nums = ", ".join(f"{c} {_fmt(v)}" for c, v in ev["values"].items())
            if "rival_iadu_ratio" in ev:
                nums += f"; {ev['best']}'s IADU is " + ", ".join(
                    f"{_fmt(r, 2)}× on {u}" for u, r in ev["rival_iadu_ratio"].items()) \
                    + f" {claim['who'].upper()}'s"
            if ev["status"] is not None:
                verdict += f" ({claim['who']} {ev['status']})"
        elif claim["kind"] == "order":
            nums = ", ".join(f"{c} {_fmt(x)}" for c, x in ev["values"].items())
        else:
            if ev["chattering_on"]:
                verdict += f" (chattering on {', '.join(ev['chattering_on'])})"
            nums = ", ".join(f"{u} {_chatter_cell(g['chatter'][claim['who']][u])} %"
                             for u in WRENCH)
        if ev.get("extension"):
            verdict += f"; {ev['extension']}"
        rows.append([claim_text(claim, g["param_sets"]), verdict, nums])
    return rows


def claim_text(claim: dict, sets: dict) -> str:
    """The claim as the paper makes it, naming the parameter set of each controller it names."""
    text = claim["text"]
    for c, s in sets.items():
        text = text.replace(c.upper(), f"{c.upper()} (`{s}`)", 1)
    return text


def over_seeds(g: dict) -> list[str]:
    d, first = g["over_seeds"], g["seed"]
    n, me = len(d["seeds"]), _me()
    left_out = ([f"- Seeds without every controller of seed {first}'s comparison, left out: "
                 f"{', '.join(map(str, d['left_out']))}.", ""] if d["left_out"] else [])
    if n < 2:  # counts and means over one seed are the tables above
        return left_out
    out = [f"### The claims over {n} seeds ({', '.join(str(s) for s in d['seeds'])})", "",
           f"The same controllers, sets, duration, --set values, firmware and rate flown at each "
           f"seed (the link of each flight is in the flights list); the tables above are seed "
           f"{first}'s. A claim counts as held at a seed when it holds there as in the table "
           f"above.", ""]
    rows = [[claim_text(paper.claims()[key], g["param_sets"])
             + (" (our extension)" if g["evidence"][key].get("extension") else ""),
             f"{len(seeds)} of {len(d['judged_at'][key])}",
             ", ".join(str(s) for s in d["judged_at"][key] if s not in seeds) or "—"]
            for key, seeds in d["held_at"].items()]
    out += [markdown_table(["claim", "held at", "not held at seeds"], rows), ""]
    rows = []
    for c in d["mean"]:
        cells = []
        for a in AXES:
            lo, hi = d["range"][c][a]
            cell = f"{_fmt(d['mean'][c][a])} ({_fmt(lo)}–{_fmt(hi)})"
            cells.append(f"**{cell}**" if d["best_mean"][a] == c else cell)
        rows.append([paper.label(c)] + cells
                    + [", ".join(map(str, d["not_completed"][c])) or "—"])
    out += [f"ISE over the {n} seeds, m² s: mean (least–most); in bold the lowest mean of "
            f"those that completed every flight.", "",
            markdown_table(["control strategy", "x", "y", "z", "not completed at seeds"], rows),
            ""]
    if me in d["not_completed"] and not d["not_completed"][me] \
            and d["best_mean"]["x"] is not None:  # another completed every seed
        best = d["best_mean"]
        won = [a for a in AXES if best[a] == me]
        text = "- On the means FCS4 has the smallest ISE on " + (", ".join(won) or "no axis")
        others = [f"{a} ({best[a]} {_fmt(d['mean'][best[a]][a])} against FCS4's "
                  f"{_fmt(d['mean'][me][a])})" for a in AXES if best[a] != me]
        out += [text + (f"; not on {', '.join(others)}." if others else "."), ""]
        for a, p in d["paired"].items():
            out += [f"- {a}, seed by seed against {p['rival']}, the lowest mean of the others: "
                    + paired_text(p), ""]
    return out + left_out


def paired_text(p: dict) -> str:
    return (f"FCS4 / {p['rival']} {_fmt(p['ratio_min'], 2)}–{_fmt(p['ratio_max'], 2)} (median "
            f"{_fmt(p['ratio_median'], 2)}), FCS4 lower at {p['fcs4_lower_at']} of "
            f"{p['seeds']}; one-sided Wilcoxon signed-rank p = {_fmt(p['p_value'], 2)} that "
            f"{p['lower']} is lower.")


def beyond_paper(rows: list[dict]) -> list[str]:
    """The figures more than judge.BEYOND times from the paper's, one table row each, and why:
    each reason told once, below the table, and named in its rows by a letter."""
    if not rows:
        return []
    table, reasons = [], {}
    for r in rows:
        why = BEYOND_REASONS[r["reason"]].format(status=r["status"],
                                                 duration_s=r.get("duration_s") or 0.0)
        letter = reasons.setdefault(why, "abcdefghijklmnopqrstuvwxyz"[len(reasons)])
        table.append([paper.label(r["controller"]), r["figure"], _fmt(r["ours"]),
                      _fmt(r["paper"]), _fmt(r["ratio"], 2), f"({letter})"])
    return (["### Where our figures differ from the paper's by more than ×3", "",
             markdown_table(["control strategy", "figure", "ours", "paper", "ours / paper",
                             "why"], table), ""]
            + [f"- ({letter}) {why}" for why, letter in reasons.items()] + [""])


# ---------------------------------------------------------------- the flights beside it
def explain(d: dict, lost_one: bool) -> list[str]:
    """The flights with sources of error off; ``lost_one``: a claim judged beside them is not
    held (with part of a comparison's runs, every claim the rest judge may hold)."""
    flown = d["flown_again"]

    def lost(k: str) -> str:
        return ", ".join(f"{c} {s}" for c, s in d["not_completed"][k].items()) or "—"

    singles = [variant_label(v) for v in d["variants"] if v not in ("None", "nominal")]
    out = ["### Why a claim is not held: each source of error switched off in turn" if lost_one
           else "### Each source of error switched off in turn", "",
           f"{', '.join(flown)} flown again (same seed, parameter sets and rate) with "
           + (f"each of {', '.join(singles)} off in turn" if singles else "no single source off")
           + ("; then with every source off." if "nominal" in d["variants"] else
              "; not with every source off.") if flown else
           "No flight with a source of error off (a --nominal comparison has none on); the "
           "flights below are FCS4's and its rivals' at other settings.", ""]
    if "ise_verdict" in d:
        out += _explain_ise(d, lost)
        out += _explain_paths(d)
    if "scaled" in d:
        out += _explain_scaled(d)
    if "finer_step" in d:
        out += _explain_finer(d)
    if "readings" in d:
        out += _explain_readings(d)
    if "iadu" in d:
        out += _explain_iadu(d, lost)
    if "fcs4_chatter" in d:
        out += _explain_chatter(d, lost)
    return out


def _explain_ise(d: dict, lost) -> list[str]:
    who = d["ise_who"]
    rows = [[variant_label(_key(k))]
            + [_fmt(d["ise"][k].get(c, {}).get(a)) for c in who for a in EXPLAIN_AXES]
            + [_fmt(d["ise_ratio"][k][a], 2) for a in EXPLAIN_AXES] + [lost(k)]
            for k in d["variants"]]
    header = (["switched off"] + [f"{c} {a}" for c in who for a in EXPLAIN_AXES]
              + [f"FCS4 / best other, {a}" for a in EXPLAIN_AXES] + ["not completed"])
    out = ["#### ISE, m² s: FCS4 is not the smallest on x or y", "",
           "A ratio below 1 is FCS4 ahead.", "", markdown_table(header, rows), ""]
    for a, v in d["ise_verdict"].items():
        text = f"- {a}: as flown FCS4 has {_fmt(v['ratio'], 2)}× the best other's ISE."
        narrow = d["ise_narrowest"].get(a)
        if narrow:
            text += (f" The gap narrows most with {variant_label(narrow['variant'])} off: "
                     f"{_fmt(narrow['ratio'], 2)}×"
                     + (" (FCS4 then smallest)." if v["closes_with"] else "."))
        if v["cause"] is not None:
            closes = v["closes_with"]
            text += f" With every source off: {_fmt(d['ise_ratio']['nominal'][a], 2)}×"
            if v["cause"] == "gains":
                text += (": the gap stays, so it is in the controllers' gains and the step, not "
                         "in the disturbances or sensor errors.")
                if "attitude_decay_s" in v:
                    text += f" {_decay_text(v['attitude_decay_s'])}."
            elif v["cause"] == "sources":
                text += (": about even, so the gap comes from the disturbances and sensor "
                         "errors." if d["ise_even_without_sources"][a] else
                         ": the gap comes from the disturbances and sensor errors.")
            else:
                open_ = paper.unstated(closes.removeprefix("-"))
                text += (f": the other tracks closer when nothing disturbs either, but as flown "
                         f"what decides it is {variant_label(closes)}"
                         + (f", whose size the paper does not state ({open_}; ours: the "
                            f"scenario file's)." if open_ else "."))
        out.append(text)
    for w in d["worse"]:
        k, c = w["variant"], w["controller"]
        got, as_flown = d["ise"][k].get(c, {}), d["ise"]["None"].get(c, {})
        out.append(f"- {c} does worse with {variant_label(k)} off than as flown: "
                   + ("it " + w["status"] + f" ({w['reason']})" if w["status"] != "completed"
                      else ", ".join(f"ISE {a} {_fmt(got.get(a))} against "
                                     f"{_fmt(as_flown.get(a))}" for a in EXPLAIN_AXES))
                   + ". Taking a source away made this flight harder: the row shows a "
                     "failure of its own (gains that lean on the source), not the cause of "
                     "the gap.")
    out.append("")
    return out


def _explain_paths(d: dict) -> list[str]:
    out = []
    for source, paths in d["paths"].items():
        summary = d["path_summary"][source]
        rows = [[c, a, _fmt(p["ise"])] + [f"{_fmt(g, 2)} ({_fmt(k, 2)})" for g, k in p["bands"]]
                for c, by_axis in paths.items() for a, p in by_axis.items() if p is not None]
        if not rows:
            continue
        out += [f"#### How {SOURCES[source]} reaches the position, per frequency band", "",
                f"The position error it causes is the flight as flown minus the same flight "
                f"with it off; the gain ({summary['unit']}) is from its logged signal to that "
                f"error (Welch H1), coherence in brackets.", "",
                markdown_table(["controller", "axis", "ISE of the error it causes, m² s"]
                               + [f"{lo:g}–{hi:g} Hz" for lo, hi in PATH_BANDS], rows), ""]
        if summary["peaks"]:
            out.append("- Largest gain where the coherence is at least 0.5: " + "; ".join(
                f"{c} {_fmt(p['gain'], 2)} ({p['axis']}, {p['band'][0]:g}–{p['band'][1]:g} Hz)"
                for c, p in summary["peaks"].items())
                + "." + (" Above 1 the loop amplifies the sensor's own error."
                         if summary["amplifies"] else ""))
        for c, n in summary["apart"].items():
            out.append(f"- {c}: the coherence is at least 0.5 in only {n['coherent']} of "
                       f"{n['cells']} cells, so its flight with this source off parts from the "
                       f"flight as flown: the error the source causes is not a linear response "
                       f"to it. Read its ISE, not its gains.")
        out.append("")
    return out


def _against(ise_of: dict, ratio: dict, rivals: list[str]) -> list[str]:
    """The cells of one row: the proposed one's and the ``rivals``' ISE, then the ratios."""
    return ([_fmt(ise_of.get(c, {}).get(a)) for c in _with_me(rivals) for a in EXPLAIN_AXES]
            + [_fmt(ratio[a], 2) for a in EXPLAIN_AXES])


def _with_me(rivals: list[str]) -> list[str]:
    """The proposed one and ``rivals``, in the one order of every table (the registry's)."""
    return sorted({_me(), *rivals})


def _against_header(rivals: list[str]) -> list[str]:
    return ([f"{c} {a}" for c in _with_me(rivals) for a in EXPLAIN_AXES]
            + [f"FCS4 / best other, {a}" for a in EXPLAIN_AXES])


def _explain_scaled(d: dict) -> list[str]:
    out, rivals = [], d["scaled_who"]
    for source, ratios in d["scaled"].items():
        rows = [[f"×{f}"] + _against(d["scaled_ise"][source][f], r, rivals)
                for f, r in ratios.items()]
        keys = plan.SCALINGS.get(source, (("size",), ()))[0]
        open_ = paper.unstated(source)
        out += [f"#### {SOURCES.get(source, source)} at other sizes", "",
                f"FCS4 and {', '.join(rivals)} flown again with "
                + " and ".join(f"`{source}.{k}`" for k in keys)
                + " scaled (×1 is as flown, ×0 the source off); " + (
                    f"the paper does not state it ({open_})." if open_
                    else "the paper states it."), "",
                markdown_table(["size"] + _against_header(rivals), rows), ""]
        for a, v in d["scaled_verdict"][source].items():
            out.append(f"- {a}: " + _scaled_text(v, source))
        out.append("")
    return out


def _scaled_text(v: dict, source: str) -> str:
    wins = v["smallest_at"]
    if v["kind"] == "none":
        return "FCS4 is not the smallest at any size flown."
    if v["kind"] == "every":
        return "FCS4 is the smallest at every size flown."
    if v["kind"] == "at_and_below":
        return (f"FCS4 is the smallest at ×{wins[-1]:g} and below, not above: the claim turns "
                f"on the size of {SOURCES.get(source, source)}.")
    return "FCS4 is the smallest at " + ", ".join(f"×{f:g}" for f in wins) + " only."


def _explain_finer(d: dict) -> list[str]:
    rivals = d["finer_who"]
    k = next(s for s in d["finer_step"] if s != "1")
    rows = [["as flown" if step == "1" else f"÷{step}", f"{d['finer_rate'][step]:g}"]
            + _against(d["finer_ise"][step], d["finer_step"][step], rivals)
            for step in d["finer_step"]]
    out = [f"#### The same flights at a {k}× finer step", "",
           f"FCS4 and {', '.join(rivals)} flown again as flown at {k}× the rate, same gains, "
           f"the sensors' white noise ×√{k} per sample so that its density is as flown: only "
           f"the step changes. A threshold set on the noise per sample (a fal zone) then meets "
           f"√{k} times more of it.", "",
           markdown_table(["step", "rate Hz"] + _against_header(rivals), rows), ""]
    for a, kind in d["finer_verdict"].items():
        out.append(f"- {a}: FCS4 / best other {_fmt(d['finer_step']['1'][a], 2)}× as flown, "
                   f"{_fmt(d['finer_step'][k][a], 2)}× at the finer step: " + {
                       "step_decides": "FCS4 is then the smallest, so the step decides it.",
                       "step_part": "narrower but not closed: the step is part of it.",
                       "not_the_step": "the step does not explain the gap."}[kind])
    out.append("")
    return out


def _explain_readings(d: dict) -> list[str]:
    best = d["readings_best"]
    rows = [[f"{r['controller']}, `{name}`", r["status"]]
            + [_fmt(r["ise"].get(a)) for a in EXPLAIN_AXES]
            + [_fmt(r["ratio"][a], 2) for a in EXPLAIN_AXES] for name, r in d["readings"].items()]
    out = ["#### FCS4 with a reading the paper does not make", "",
           "Flown as flown, with parameters over FCS4's set; ratios are to the best other as "
           "flown (" + ", ".join(f"{a}: {best[a]['controller']} {_fmt(best[a]['ise'])}"
                                 for a in EXPLAIN_AXES) + ").", "",
           markdown_table(["flight", "status"] + [f"ISE {a}" for a in EXPLAIN_AXES]
                          + [f"/ best other, {a}" for a in EXPLAIN_AXES], rows), ""]
    for name, r in d["readings"].items():
        ahead = r["ahead"]
        out.append(f"- `{name}`: {READING_TEXTS.get(r['reading'], '')} " + (
            "With it FCS4 is the smallest on x and y: as flown, what it gives up decides the "
            "comparison." if len(ahead) == len(EXPLAIN_AXES) else
            f"With it FCS4 is the smallest on {ahead[0]} only." if ahead else
            "With it FCS4 is still not the smallest on x or y: the gap is not this."))
    out.append("")
    return out


def _explain_iadu(d: dict, lost) -> list[str]:
    ranked = next(c["order"] for c in paper.claims().values() if c["kind"] == "order")
    held = d["iadu_held_on"]
    rows = [[variant_label(_key(k))]
            + [" / ".join(_fmt(d["iadu"][k].get(c, {}).get(u)) for c in ranked) for u in WRENCH]
            + [", ".join(held[k]) or "none", lost(k)] for k in d["variants"]]
    names = [c.upper() for c in ranked]
    out = [f"#### IADU (eq. 87), {' / '.join(names)}", "",
           markdown_table(["switched off"] + list(WRENCH) + [f"{' < '.join(names)} on",
                                                             "not completed"], rows), ""]
    text = f"- As flown the ordering holds on {len(held['None'])} of {len(WRENCH)} inputs."
    if d["iadu_most"] is not None:
        text += (f" It holds on the most, {len(held[d['iadu_most']])}, with "
                 f"{variant_label(d['iadu_most'])} off.")
    if "nominal" in held:
        fails = [u for u in WRENCH if u not in held["nominal"]]
        text += (f" With every source off it holds on {', '.join(held['nominal']) or 'none'}"
                 + (": as flown it is decided by the disturbances and the sensor noise passed "
                    "through each controller's gains, whose sizes the paper does not state."
                    if not fails else
                    f"; on {', '.join(fails)} it fails with nothing to excite the controllers, "
                    f"so there the ordering is the control laws' own."))
    return out + [text, ""]


def _explain_chatter(d: dict, lost) -> list[str]:
    chat, on = d["fcs4_chatter"], d["chatter_on"]
    rows = [[variant_label(_key(k))] + [_chatter_cell(chat[k][u]) for u in WRENCH]
            + [", ".join(on[k]) or "none", lost(k)] for k in chat]
    out = ["#### FCS4's chattering: switching / broadband, % of authority", "",
           markdown_table(["switched off"] + list(WRENCH) + ["chattering on", "not completed"],
                          rows), "",
           "The two parts as in the chattering table above: the switching part is the laws' "
           "own where it stays with the sources off; the broadband part is what the sources "
           "(the sensor noise above all) pass through the gains.", ""]
    text = (f"- As flown FCS4 chatters on {', '.join(on['None'])}." if on["None"] else
            "- As flown FCS4 does not chatter on any input.")
    if d["chatter_stops_with"]:
        text += (" It stops with " + " or ".join(variant_label(_key(k))
                                                 for k in d["chatter_stops_with"]) + " off.")
    if "nominal" in on:
        text += (f" With every source off it chatters on {', '.join(on['nominal'])}: the laws' "
                 f"own switching in discrete time, with nothing to excite it."
                 if on["nominal"] else " With every source off it does not chatter.")
    return out + [text, ""]


# ---------------------------------------------------------------- the opening
def _smallest_key(axis: str) -> str:
    return next(k for k, c in paper.claims().items()
                if c["kind"] == "smallest" and c["axis"] == axis)


def _rivals_named(claim: dict, evidence: dict) -> str:
    """A smallest-ISE verdict judged against fewer than Table 2's other three: whom."""
    if claim["kind"] != "smallest":
        return ""
    rivals = [c for c in evidence["values"] if c != claim["who"]]
    others = [c for c in paper.data()["labels"] if c != claim["who"]]
    return "" if set(rivals) >= set(others) else (
        f" (against {', '.join(c.upper() for c in rivals)} only)")


def glance(tables: dict) -> list[str]:
    """Every group's verdict on each claim in one table, the report's opening: the claim, and per
    group held or not at the seed of its tables (with the count over seeds where there are
    more); then in how many groups the proposed one has the smallest ISE on both x and y, and
    what the flights beside each group say where it has not."""
    tags = [t for t in tables if tables[t]["claims"]]
    if not tags:
        return []

    def head(tag):
        return title(tables[tag])

    rows = []
    for key, claim in paper.claims().items():
        cells = []
        for tag in tags:
            held = tables[tag]["claims"].get(key)
            if held is None:
                cells.append("—")
                continue
            seeds = tables[tag]["over_seeds"]
            count = (f" (holds at {len(seeds['held_at'][key])} of {len(seeds['judged_at'][key])}"
                     f" seeds)"
                     if seeds else "")
            ours = " (our extension)" if tables[tag]["evidence"][key].get("extension") else ""
            cells.append(("held" if held else "not held") + count
                         + _rivals_named(claim, tables[tag]["evidence"][key]) + ours)
        if any(c != "—" for c in cells):
            rows.append([claim["text"]] + cells)
    # counted over the comparisons that judge it: FCS4 flown with another controller
    judged = [t for t in tags if all(_smallest_key(a) in tables[t]["claims"]
                                     for a in EXPLAIN_AXES)]
    both = [t for t in judged if all(tables[t]["claims"][_smallest_key(a)]
                                     for a in EXPLAIN_AXES)]
    out = ["## The paper's claims at a glance", "",
           "Each comparison's verdict at the seed of its tables (and, where it was flown at "
           "more seeds, at how many of them the claim holds); the numbers, and why a claim is "
           "not held, are in its section. "
           + ("Each comparison names the parameter set of every controller that has more "
              "than one: at the paper's rate the paper's own gains (FCS1 PX4's defaults, FCS4 "
              "section 4.2's) are judged beside the sets the bench flies by default, the "
              "paper's literal claim beside ours. "
              if any(tables[t].get("sets") == "paper" for t in tables) else "")
           + "'(our extension)': a claim the paper makes for another flight scenario, judged "
             "here as well.", "",
           markdown_table(["claim"] + [head(t) for t in tags], rows), ""]
    if judged:
        out += [f"FCS4 has the smallest ISE on both x and y in {len(both)} of {len(judged)} "
                f"comparisons" + (f": {', '.join(head(t) for t in both)}." if both else "."),
                ""]
    why = []
    for tag in tags:
        off = tables[tag]["with_sources_off"]
        finer_ = off.get("finer_step", {}).get(str(plan.FINER_STEP), {})
        said: dict = {}
        for a, v in off.get("ise_verdict", {}).items():
            said.setdefault(verdict_text(v, off.get("finer_gap_stays", {}).get(a)),
                            []).append(a)
        parts = []
        for text, axes in said.items():
            ratios = _per_axis({a: off["ise_verdict"][a]["ratio"] for a in axes}, axes)
            step = ("; at the finer step " + _per_axis(finer_, axes)
                    if all(a in finer_ for a in axes) else "")
            closes = (off["ise_verdict"][axes[0]]["closes_with"] or "").removeprefix("-")
            sizes = {f: r for f, r in off.get("scaled", {}).get(closes, {}).items()
                     if f not in ("0", "1") and all(a in r for a in axes)}
            smaller = ("; with it at " + " and ".join(f"×{f}" for f in sizes)
                       + " of its size, FCS4 has "
                       + " and ".join(_per_axis(r, axes) for r in sizes.values()) if sizes else "")
            parts.append(f"{' and '.join(axes)} (FCS4 {ratios} the best other's ISE{step}): "
                         f"{text}{smaller}")
        lost = [a for a in EXPLAIN_AXES
                if tables[tag]["claims"].get(_smallest_key(a)) is False
                and a not in off.get("ise_verdict", {})]
        if lost and not tables[tag]["beside"]:  # (a comparison flown beside the scenario, e.g.
            #                                      --nominal, is not explained by sources off)
            why_not = ("they are flown beside the comparison of the bench's sets, not beside "
                       "the paper's own" if tables[tag].get("sets") == "paper"
                       else "none are among the runs reported (pil-compare flies them, unless "
                            "`--no-explain`)")
            parts.append(f"{' and '.join(lost)}: not measured with sources off: {why_not}")
        if parts:
            why.append(f"- {head(tag)}: " + "; ".join(parts) + ".")
    if why:
        out += ["Where FCS4 is not the smallest on x or y, what its section's flights with "
                "each source of error off say:", ""] + why + [""]
    return out


def _per_axis(ratios: dict, axes: list[str]) -> str:
    """One ratio per axis, in the order of ``axes``: "1.4× / 1.7×"."""
    return " / ".join(_fmt(ratios[a], 2) + "×" for a in axes)


def _decay_text(decay: float) -> str:
    return (f"FCS4's roll and pitch, on their surface (28), take {_fmt(decay, 3)} s to bring a "
            f"{theory.DECAY_FROM:g} rad error to {theory.DECAY_TO:g} rad (settling bound "
            f"`attitude_sliding_decay_*`)")


def verdict_text(v: dict, gap_stays: bool | None) -> str:
    """One phrase for judge's ISE verdict on one axis; ``gap_stays``, whether the proposed one
    is still behind at the finer step (None if that was not flown)."""
    cause, closes = v["cause"], v["closes_with"]
    decay = f": {_decay_text(v['attitude_decay_s'])}" if "attitude_decay_s" in v else ""
    if cause == "gains" and gap_stays:
        return (f"the gap stays with every source off and at a {plan.FINER_STEP}× finer step, "
                f"so it is in the gains{decay}")
    if cause == "gains":
        return f"the gap stays with every source off, so it is in the gains and the step{decay}"
    if cause == "sources":
        return ("the disturbances and sensor errors together: with every source off FCS4 is "
                "not behind")
    if closes is None:
        return "none of the sources flown off puts FCS4 ahead"
    open_ = paper.unstated(closes.removeprefix("-"))
    return (f"{variant_label(closes)} decides it (FCS4 is ahead with it off)"
            + (f", and the paper does not state its size ({open_})" if open_ else ""))
