"""A campaign's flights: per scenario, ``samples`` samples, each one set of draws and one run
seed, flown by every controller entry. Sample i of a scenario draws from streams keyed by
(campaign seed, scenario, i, dispersion), so its values depend on nothing else: not on the
number of workers, the order flights end in, or the other dispersions of the file."""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

from ..rng import stream
from ..scenario import Scenario
from .spec import Campaign, Dispersion, Entry

SEED_MAX = 2**63 - 1  # a scenario's seed range


@dataclass(frozen=True)
class Flight:
    key: str  # "scenario/sample/label": the flight's name in the table
    scenario: Scenario  # resolved, the draws applied: all a worker needs
    entry: Entry
    sample: int
    seed: int  # the run's seed
    draws: dict  # dispersion name -> value drawn


def draw(d: Dispersion, rng) -> float:
    """One value of ``d`` from ``rng``."""
    if d.distribution == "uniform":
        return float(rng.uniform(d.low, d.high))
    if d.distribution == "loguniform":
        return float(math.exp(rng.uniform(math.log(d.low), math.log(d.high))))
    if d.distribution == "choice":
        return float(d.values[int(rng.integers(len(d.values)))])
    from scipy.stats import truncnorm  # normal, truncated to [low, high]

    a, b = (d.low - d.mean) / d.sigma, (d.high - d.mean) / d.sigma
    return float(truncnorm.rvs(a, b, loc=d.mean, scale=d.sigma, random_state=rng))


def sample(c: Campaign, sc: Scenario, i: int) -> tuple[int, dict, Scenario]:
    """Sample ``i`` of scenario ``sc``: its run seed, its draws, the scenario with them."""
    base = f"campaign/{sc.name}/{i}"
    seed = int(stream(c.data["seed"], base + "/seed").integers(0, SEED_MAX))
    draws = {d.name: draw(d, stream(c.data["seed"], f"{base}/{d.name}"))
             for d in c.dispersions}
    data = copy.deepcopy(sc.data)
    for d in c.dispersions:
        *parents, last = d.key.split(".")
        table = data
        for part in parents:
            table = table.setdefault(part, {})
        value = int(draws[d.name]) if _is_int(table.get(last)) else draws[d.name]
        if d.index is None:
            table[last] = value
        else:
            table[last] = list(table[last])
            table[last][d.index] = value
    return seed, draws, dataclasses.replace(sc, data=data, overrides=(sc.overrides or {})
                                            | {f"campaign:{k}": v for k, v in draws.items()})


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def flights(c: Campaign, samples: range | None = None, entries=None) -> list[Flight]:
    """The campaign's flights in its order: scenario, sample, entry (default: every sample of
    the file and every entry)."""
    out = []
    for sc in c.scenarios:
        for i in samples if samples is not None else range(c.data["samples"]):
            seed, drawn, flown = sample(c, sc, i)
            for e in entries if entries is not None else c.entries:
                out.append(Flight(f"{sc.name}/{i}/{e.label}", flown, e, i, seed, drawn))
    return out


def check_first(c: Campaign) -> None:
    """Sample 0 of each scenario read again through the scenario loader with its draws as
    --set overrides: what the loader checks beyond each key's range (the cross-checks of
    pil_bench.scenario) refuses the file now, not in flight."""
    from ..scenario import load_scenario

    for sc in c.scenarios:
        _, _, flown = sample(c, sc, 0)
        over = {}
        for d in c.dispersions:
            node = flown.data
            for part in d.key.split("."):
                node = node[part]
            over[d.key] = node
        load_scenario(str(sc.path), {str(k): v for k, v in c.data["set"].items()} | over)
