"""report.md beside the table, from the table alone: per scenario and controller entry the ISE
distribution per axis (ECDF figures), the fraction of flights lost, the claims of the study the
campaign names counted sample by sample with a paired test (the study's module
``pil_bench.studies.<study>.campaign``: this generic code imports no study by name), and the
dispersion that most decides each outcome (Spearman rank correlation over the samples).
Judged into report.json; report.md is rendered from that data."""

from __future__ import annotations

import importlib
import json
import math
from pathlib import Path

import numpy as np

from ..metrics import AXES
from ..recorder import write_json
from . import table

OUTCOMES = tuple(f"ise_{a}" for a in AXES) + ("lost",)


def judge(rows: list[dict], study: str = "") -> dict:
    """The report's data: numbers and verdicts only."""
    draws = sorted({k for r in rows for k in r if k.startswith("d:")})
    data = {"flights": len(rows), "dispersions": [d[2:] for d in draws], "scenarios": {}}
    for sc in dict.fromkeys(r["scenario"] for r in rows):
        mine = [r for r in rows if r["scenario"] == sc]
        entries = {}
        for label in dict.fromkeys(r["label"] for r in mine):
            flown = sorted((r for r in mine if r["label"] == label), key=lambda r: r["sample"])
            ok = [r for r in flown if r["status"] == "completed"]
            entries[label] = {
                "controller": flown[0]["controller"], "flights": len(flown),
                "lost": len(flown) - len(ok), "lost_fraction": 1 - len(ok) / len(flown),
                "statuses": {s: sum(r["status"] == s for r in flown)
                             for s in sorted({r["status"] for r in flown})},
                "ise": {a: _spread([r[f"ise_{a}"] for r in ok]) for a in AXES},
                "decides": {o: decides(flown, draws, o) for o in OUTCOMES}}
        data["scenarios"][sc] = {"entries": entries, "claims": _claims(mine, study, draws)}
    return data


def _spread(values: list) -> dict:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], float)
    if not v.size:
        return {"n": 0}
    p10, p50, p90 = np.percentile(v, [10, 50, 90])
    return {"n": int(v.size), "mean": float(v.mean()), "p10": float(p10), "median": float(p50),
            "p90": float(p90), "min": float(v.min()), "max": float(v.max())}


def _outcome(r: dict, o: str) -> float:
    if o == "lost":
        return 0.0 if r["status"] == "completed" else 1.0
    return r[o] if r["status"] == "completed" else math.nan


def decides(rows: list[dict], draws: list[str], outcome: str, values=None) -> dict | None:
    """The dispersion whose draws rank with ``outcome`` most (largest |Spearman rho| over the
    flights where both are finite and vary), with rho and its p-value; None if none does."""
    from scipy.stats import spearmanr

    y = np.asarray(values if values is not None else [_outcome(r, outcome) for r in rows], float)
    best = None
    for d in draws:
        x = np.asarray([r.get(d, math.nan) for r in rows], float)
        ok = np.isfinite(x) & np.isfinite(y)
        if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
            continue
        rho, p = spearmanr(x[ok], y[ok])
        if best is None or abs(rho) > abs(best["rho"]):
            best = {"dispersion": d[2:], "rho": float(rho), "p_value": float(p),
                    "flights": int(ok.sum())}
    return best


def _claims(rows: list[dict], study: str, draws: list[str]) -> list:
    """The study's claims counted over this scenario's samples, each with the dispersion that
    most decides whether it holds."""
    if not study:
        return []
    judged = importlib.import_module(f"pil_bench.studies.{study}.campaign").claims(rows)
    for c in judged:
        by_sample = {r["sample"]: r for r in rows}
        samples = sorted(c["held_at"] | c["not_held_at"])
        c["decides"] = decides([by_sample[s] for s in samples], draws, "claim",
                               [1.0 if s in c["held_at"] else 0.0 for s in samples])
        c["held"], c["judged"] = len(c.pop("held_at")), len(samples)
        c.pop("not_held_at")
    return judged


def figures(rows: list[dict], out: Path) -> list[str]:
    """Per scenario, the ECDF of each entry's ISE per axis over its completed flights."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    for sc in dict.fromkeys(r["scenario"] for r in rows):
        fig, axes = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
        for ax, a in zip(axes, AXES):
            for label in dict.fromkeys(r["label"] for r in rows if r["scenario"] == sc):
                v = np.sort([r[f"ise_{a}"] for r in rows if r["scenario"] == sc
                             and r["label"] == label and r["status"] == "completed"])
                if v.size:
                    ax.step(v, np.arange(1, v.size + 1) / v.size, where="post", label=label)
            ax.set_xscale("log")
            ax.set_xlabel(f"ISE {a} (m² s, eq. 86)")
            ax.set_ylabel("fraction of flights")
            ax.grid(True, alpha=0.3)
        axes[0].legend(fontsize="small")
        fig.suptitle(f"{sc}: ISE per axis over the campaign's completed flights")
        name = f"ise-ecdf-{sc}.png"
        fig.savefig(out / name, dpi=90)
        plt.close(fig)
        names.append(name)
    return names


def build(folder: Path, title: str, study: str = "", planned: int | None = None) -> Path:
    """report.json and report.md (and the figures) of a campaign folder, from its table."""
    folder = Path(folder)
    rows = table.read(folder)
    data = judge(rows, study) | {"title": title, "planned": planned}
    data["figures"] = figures(rows, folder) if rows else []
    write_json(folder / "report.json", data)
    data = json.loads((folder / "report.json").read_text())
    (folder / "report.md").write_text(render(data))
    return folder / "report.md"


def _g(v) -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.3g}"


def render(data: dict) -> str:
    """report.md from report.json's data alone."""
    out = [f"# {data['title']}", ""]
    planned = data.get("planned")
    out.append(f"{data['flights']} flights in the table"
               + (f" of the {planned} the campaign plans" if planned else "") + "; dispersions: "
               + (", ".join(f"`{d}`" for d in data["dispersions"]) or "none") + ".")
    for sc, s in data["scenarios"].items():
        out += ["", f"## {sc}", "", "| entry | flights | lost | "
                + " | ".join(f"ISE {a} median [p10, p90]" for a in AXES) + " |",
                "|---|---|---|" + "---|" * len(AXES)]
        for label, e in s["entries"].items():
            ise = [e["ise"][a] for a in AXES]
            out.append(f"| {label} | {e['flights']} | {e['lost']} ({100 * e['lost_fraction']:.0f} "
                       f"%) | " + " | ".join(
                           f"{_g(i.get('median'))} [{_g(i.get('p10'))}, {_g(i.get('p90'))}]"
                           for i in ise) + " |")
        out += ["", "What most decides each outcome (the dispersion whose draws rank with it "
                "most, Spearman's rho over the flights, p-value):", "",
                "| entry | " + " | ".join(OUTCOMES) + " |", "|---|" + "---|" * len(OUTCOMES)]
        for label, e in s["entries"].items():
            out.append(f"| {label} | " + " | ".join(_decides(e["decides"][o]) for o in OUTCOMES)
                       + " |")
        if s["claims"]:
            out += ["", "The study's claims, sample by sample:", "",
                    "| claim | held | paired test | decided most by |", "|---|---|---|---|"]
            for c in s["claims"]:
                out.append(f"| {c['text']} | {c['held']} of {c['judged']} | {_paired(c)} | "
                           f"{_decides(c['decides'])} |")
    for name in data["figures"]:
        out += ["", f"![{name}]({name})"]
    return "\n".join(out) + "\n"


def _decides(d) -> str:
    if not d:
        return "–"
    return f"`{d['dispersion']}` ρ = {d['rho']:+.2f} (p = {d['p_value']:.2g})"


def _paired(c: dict) -> str:
    p = c.get("paired")
    if not p:
        return "–"
    return (f"{p['who']} against {p['rival']}: lower in {p['lower_at']} of {p['pairs']} pairs, "
            f"median ratio {_g(p['ratio_median'])}; one-sided Wilcoxon signed-rank p = "
            f"{p['p_value']:.2g} that {p['lower']} is lower")
