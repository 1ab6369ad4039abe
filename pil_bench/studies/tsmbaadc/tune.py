"""Random search (log-normal steps, keep the best) over some gains of one flight control system,
on the bench itself: the search behind FCS3's `matched` set (docs/fcs2_fcs3.md). The default
FCS2/FCS3 sets were found the same way on a model of the plant, before this script existed.

    python -m pil_bench.studies.tsmbaadc.tune fcs3 --gains xy_c1,xy_k2,rp_k2 --match-iadu fcs4 \
        --with-nominal --seeds 21,22 --budget 100 --out /tmp/tune

Objective: the sum over the scenarios and tuning seeds of ISE x + ISE y (eq. 86; --axes x,y,z
adds z); a run that does not complete costs 1e3. --with-nominal and --without SOURCE add the same
flights with every source of error off, or with one off (e.g. --without uncertainty: the plant
of the controller's own model), which must fly too. With --match-iadu fcs4, a flight whose IADU
(eq. 87) exceeds FCS4's in the same flight on any input is penalised: the comparison at equal
control effort. Tune on seeds other than the ones you report (the scenario seeds, 11-15).
Every evaluation is appended to OUT/tune.jsonl (its flights' run folders are not kept), the best
set is printed as --param arguments.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

from ...bench import RunOptions, run
from ...errors import BenchError, ConfigError
from ...link import loopback
from ...scenario import load_scenario

FAILED = 1.0e3


def _fly(sc, controller, param_set, params, rate, seed, duration, out: Path):
    """One flight, its run folder deleted afterwards (only the metrics are kept)."""
    with tempfile.TemporaryDirectory(dir=out) as tmp:
        return run(sc, RunOptions(controller=controller, param_set=param_set, params=params,
                                  rate=rate, seed=seed, duration=duration, out=Path(tmp),
                                  internals=False))


def objective(scenarios, controller, param_set, params, rate, seeds, out: Path,
              caps: dict | None = None, duration: float | None = None,
              axes: tuple = ("x", "y")) -> float:
    """Sum of the ISE of ``axes``; with ``caps`` ((scenario, seed) -> IADU per input), each
    flight's ISE is multiplied by 1 + 10 * (the summed relative excess of its IADU over the caps;
    flights without a cap, the nominal ones, only have to complete)."""
    total = 0.0
    for sc in scenarios:
        for seed in seeds:
            try:
                r = _fly(sc, controller, param_set, params, rate, seed, duration, out)
            except ConfigError:  # a trial past a parameter's range: refused, never flown
                return FAILED
            if not r.ok:
                return FAILED
            ise = sum(r.metrics["ise"][a] for a in axes)
            if caps is not None and (sc.name, seed) in caps:
                cap = caps[(sc.name, seed)]
                ise *= 1.0 + 10.0 * sum(max(0.0, r.metrics["iadu"][k] / cap[k] - 1.0)
                                        for k in cap)
            total += ise
    return total


def iadu_caps(scenarios, reference: str, rate, seeds, out: Path,
              duration: float | None = None) -> dict:
    """IADU per input of the reference controller (NAME or NAME:SET) in each tuning flight."""
    name, _, pset = reference.partition(":")
    caps = {}
    for sc in scenarios:
        if sc.variant is not None:  # flights with sources off need only fly: no effort to match
            continue
        for seed in seeds:
            r = _fly(sc, name, pset or None, {}, rate, seed, duration, out)
            if not r.ok:
                raise SystemExit(f"reference {reference} did not complete {sc.name} seed {seed}")
            caps[(sc.name, seed)] = dict(r.metrics["iadu"])
    return caps


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pil_bench.studies.tsmbaadc.tune",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("controller")
    p.add_argument("--param-set", default=None)
    p.add_argument("--gains", required=True, help="comma-separated parameter names to tune")
    p.add_argument("--scenarios", default="scenario1,scenario2")
    p.add_argument("--rate", type=float, default=25.0)
    p.add_argument("--seeds", default="21,22")
    p.add_argument("--axes", default="x,y", help="ISE axes summed in the objective")
    p.add_argument("--duration", type=float, default=None, help="s per flight (default: whole)")
    p.add_argument("--budget", type=int, default=150, help="evaluations after the start point")
    p.add_argument("--start", action="append", default=[], metavar="NAME=VALUE",
                   help="start value other than the parameter set's (repeatable)")
    p.add_argument("--step", type=float, default=0.3, help="std of the log-normal step")
    p.add_argument("--rng", type=int, default=0, help="seed of the search itself")
    p.add_argument("--match-iadu", default=None, metavar="CONTROLLER[:SET]",
                   help="penalise IADU above this controller's in the same flight, per input")
    p.add_argument("--with-nominal", action="store_true",
                   help="also fly each scenario with every disturbance off (--nominal)")
    p.add_argument("--without", default="", metavar="SOURCE[,SOURCE...]",
                   help="also fly each scenario with each of these sources of error off in turn "
                        "(e.g. uncertainty: the plant of the controller's own model); those "
                        "flights must complete and their ISE counts, with no IADU cap")
    p.add_argument("--out", type=Path, default=Path("runs/tune"))
    a = p.parse_args(argv)
    try:
        sets = loopback.parameter_sets(a.controller)
    except BenchError as err:
        p.error(str(err))
    pset = a.param_set or loopback.default_set(a.controller)
    if pset not in sets:
        p.error(f"{a.controller} has no parameter set {pset!r}; known: {', '.join(sets)}")
    start = dict(sets[pset])
    given = {}
    for item in a.start:
        n, _, v = item.partition("=")
        if n not in start:
            p.error(f"{a.controller} has no parameter {n!r}")
        try:
            given[n] = start[n] = float(v)
        except ValueError:
            p.error(f"--start {item!r}: not a number")
    names = a.gains.split(",")
    fixed = {n: v for n, v in given.items() if n not in names}  # --start values held fixed
    for n in names:
        if n not in start:
            p.error(f"{a.controller} has no parameter {n!r}")
        if not start[n] > 0.0:
            p.error(f"{n} = {start[n]}: a log-normal search needs a positive start")
    try:
        scenarios = [load_scenario(s) for s in a.scenarios.split(",")]
    except BenchError as err:
        p.error(str(err))
    written = list(scenarios)
    try:
        for source in filter(None, a.without.split(",")):
            scenarios += [dataclasses.replace(s.without(source), name=f"{s.name}-{source}")
                          for s in written]
    except BenchError as err:
        p.error(f"--without: {err}")
    if a.with_nominal:  # the same flights with every disturbance off must fly too
        scenarios += [dataclasses.replace(s.nominal(), name=s.name + "-nominal")
                      for s in written]
    seeds = [int(s) for s in a.seeds.split(",")]
    axes = tuple(a.axes.split(","))
    if not set(axes) <= {"x", "y", "z"}:
        p.error(f"--axes: x, y and/or z, got {a.axes!r}")
    rng = np.random.default_rng(a.rng)
    a.out.mkdir(parents=True, exist_ok=True)
    log = (a.out / "tune.jsonl").open("a")
    caps = (iadu_caps(scenarios, a.match_iadu, a.rate, seeds, a.out, a.duration)
            if a.match_iadu else None)
    best = {n: start[n] for n in names}
    best_j = objective(scenarios, a.controller, pset, {**fixed, **best}, a.rate, seeds, a.out,
                       caps, a.duration, axes)
    log.write(json.dumps({"k": 0, "J": best_j, "params": best}) + "\n")
    print(f"start J = {best_j:.4g}", flush=True)
    for k in range(1, a.budget + 1):
        trial = {n: best[n] * math.exp(a.step * rng.standard_normal()) for n in names}
        j = objective(scenarios, a.controller, pset, {**fixed, **trial}, a.rate, seeds, a.out,
                      caps, a.duration, axes)
        log.write(json.dumps({"k": k, "J": j, "params": trial}) + "\n")
        log.flush()
        if j < best_j:
            best, best_j = trial, j
            print(f"{k}: J = {j:.4g} " + " ".join(f"{n}={v:.4g}" for n, v in best.items()),
                  flush=True)
    print("best: " + " ".join(f"--param {n}={v:.4g}" for n, v in {**fixed, **best}.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
