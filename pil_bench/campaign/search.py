"""pil-campaign --search: Optuna's TPE sampler, seeded by the campaign's seed, over the gains of
[search], each trial the entry flown with its suggestion on every sample of the campaign (the
same draws and seeds for every trial). The best set is then flown, with the entry as given, on
held-back samples no trial saw, and written as a parameter-set file.

Trials go one after the other (their flights at once), so the sampler sees the same history and
suggests the same values whatever the number of workers; --resume replays the trials whose
flights the search's table holds (checking each suggestion against the gains recorded there)
and flies what is missing."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..errors import BenchError
from ..link import loopback
from ..recorder import write_json
from . import draws, spec, table
from .table import Table

# the held-back test's level: the best set is recommended only if it is lower at p < ALPHA
ALPHA = 0.05


def cost(row: dict, objective: list[str], lost: float) -> float:
    """One flight's share of the objective: the sum of its ``objective`` columns, ``lost`` for
    a flight that did not complete."""
    if row["status"] != "completed":
        return lost
    return float(sum(row[m] for m in objective))


def search(c: spec.Campaign, engine, folder: Path, console, quiet: bool, keep: bool) -> dict:
    """The search of the file's [search] table, into ``folder``: what pil-campaign ends with."""
    try:
        return _search(c, engine, folder, console, quiet, keep)
    except KeyboardInterrupt:  # between two trials' flights (during them fly_all takes it)
        return _stopped({"interrupted": True}, folder)


def _search(c: spec.Campaign, engine, folder: Path, console, quiet: bool, keep: bool) -> dict:
    import optuna

    from .run import fly_all

    s = spec.search(c)
    entry = next(e for e in c.entries if e.label == s["controller"])
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="minimize",
                                sampler=optuna.samplers.TPESampler(seed=c.data["seed"]))
    space = {n: optuna.distributions.FloatDistribution(g["low"], g["high"], log=g["log"])
             for n, g in s["gains"].items()}
    where = folder / "search"
    tab = Table(where)
    trials = []
    for k in range(s["trials"]):
        trial = study.ask(space)
        e = dataclasses.replace(entry, params=entry.params | trial.params,
                                label=f"{entry.label}-trial{k}")
        _same_suggestion(where, e.label, trial.params)
        got = fly_all(c, engine, where, _gains(draws.flights(c, entries=[e]), trial.params),
                      console, quiet, keep, tab, f"trial {k}")
        if got["interrupted"] or got["missing"]:
            return _stopped(got, where)
        rows = [r for r in table.read(where) if r["label"] == e.label]
        j = float(np.mean([cost(r, s["objective"], s["lost_cost"]) for r in rows]))
        study.tell(trial, j)
        trials.append({"trial": k, "params": trial.params, "objective": j,
                       "lost": sum(r["status"] != "completed" for r in rows)})
        console.print(f"trial {k}: J = {j:.4g} " + " ".join(
            f"{n}={v:.4g}" for n, v in trial.params.items()), markup=False, highlight=False)
    best = study.best_trial
    best_entry = dataclasses.replace(entry, params=entry.params | best.params,
                                     label=f"{entry.label}-best")
    held = range(c.data["samples"], c.data["samples"] + s["held_back"])
    where_held = folder / "held-back"
    plan = draws.flights(c, samples=held, entries=[entry, best_entry])
    got = fly_all(c, engine, where_held, [f if f.entry is entry else _gains([f], best.params)[0]
                                          for f in plan],
                  console, quiet, keep, Table(where_held), "held-back")
    if got["interrupted"] or got["missing"]:
        return _stopped(got, where_held)
    robust = robustness(table.read(where_held), entry.label, best_entry.label, s)
    path = folder / f"{s['set_name']}.toml"
    loopback.write_param_set_file(
        path, entry.controller, s["set_name"], entry.param_set
        or loopback.default_set(entry.controller), best_entry.params,
        f"pil-campaign --search {c.path.name}: trial {best.number} of {s['trials']}, "
        f"objective {' + '.join(s['objective'])} = {best.value:.6g} on {c.data['samples']} "
        f"samples per scenario")
    write_json(folder / "search.json", {"entry": entry.label, "objective": s["objective"],
                                        "trials": trials, "best": {
                                            "trial": best.number, "params": best.params,
                                            "objective": best.value},
                                        "held_back": robust, "set_file": str(path)})
    return {"code": 0, "message": (
        f"search: best of {s['trials']} trials J = {best.value:.4g} ("
        + " ".join(f"{n}={v:.4g}" for n, v in best.params.items())
        + f"); on {robust['samples']} held-back samples J = {robust['best']['mean']:.4g} "
        f"against {robust['given']['mean']:.4g} as given (lower in {robust['best_lower_at']} "
        f"of {robust['pairs']}, Wilcoxon p = {robust['p_value']:.2g}); the set: {path} "
        + (f"(pil-run SCENARIO --param-set {path})" if robust["beats_given"] else
           f"(not lower than the set as given on the held-back samples at p < "
           f"{robust['alpha']:g}: the search found nothing that holds)"))}


def _gains(plan: list, params: dict) -> list:
    """The flights of ``plan`` with the gains they fly among their draws: the table's
    ``d:gain:NAME`` columns say what each flight flew."""
    return [dataclasses.replace(f, draws=f.draws | {f"gain:{n}": v for n, v in params.items()})
            for f in plan]


def _same_suggestion(where: Path, label: str, params: dict) -> None:
    """A resumed search must ask what it asked before: the gains recorded for this trial."""
    for r in table.read(where):
        if r["label"] == label:
            had = {k.removeprefix("d:gain:"): v for k, v in r.items()
                   if k.startswith("d:gain:")}
            if had != params:
                raise BenchError(f"{where}: {label} was flown with {had}, the sampler now asks "
                                 f"{params}: not the search this folder holds")
            return


def robustness(rows: list[dict], given: str, best: str, s: dict) -> dict:
    """The best set against the entry as given on the held-back samples: each one's objective
    (mean, median, lost), sample by sample the one-sided Wilcoxon signed-rank p-value that the
    best set is lower, and the verdict: it beats the set as given if its mean is lower and
    p < ``ALPHA``."""
    from scipy.stats import wilcoxon

    by = {lb: {(r["scenario"], r["sample"]): cost(r, s["objective"], s["lost_cost"])
               for r in rows if r["label"] == lb} for lb in (given, best)}
    keys = sorted(set(by[given]) & set(by[best]))
    a = np.array([by[best][k] for k in keys])
    b = np.array([by[given][k] for k in keys])
    p = float(wilcoxon(a, b, alternative="less").pvalue) if np.any(a != b) else 1.0
    lost = {lb: sum(r["status"] != "completed" for r in rows if r["label"] == lb)
            for lb in (given, best)}
    return {"samples": len(keys), "pairs": len(keys), "best_lower_at": int(np.sum(a < b)),
            "p_value": p, "alpha": ALPHA, "beats_given": bool(a.mean() < b.mean() and p < ALPHA),
            "best": {"mean": float(a.mean()), "median": float(np.median(a)), "lost": lost[best]},
            "given": {"mean": float(b.mean()), "median": float(np.median(b)),
                      "lost": lost[given]}}


def _stopped(got: dict, where: Path) -> dict:
    why = "interrupted" if got["interrupted"] else f"flights not flown ({got['error']})"
    return {"code": 130 if got["interrupted"] else 1,
            "message": f"pil-campaign --search: {why}; {where} holds what was flown: --resume "
                       f"replays the trials and flies the rest"}
