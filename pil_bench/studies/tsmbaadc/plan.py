"""The flights of the paper's comparison, in the order they are flown.

1. Per scenario and rate, every controller at the first seed (its flights make the tables,
   figures and the 'why'), and at each further seed (the claims counted over seeds): all of
   them at once, so that every worker has work.
2. Per scenario and rate, once its first-seed flights are on disk, the flights beside it where a
   claim about the proposed controller is not held (``explain``): the proposed controller and
   those the claim compares it with, again with each source of error off in turn and then all
   of them; the proposed one with each of READINGS over its set; the proposed one and whoever
   beat it with each SCALINGS source at smaller sizes, and at FINER_STEP times the rate.

Run folders: the first seed's flights in the comparison's folder, the flights beside them in
``explain/``, the further seeds in ``seeds/``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ...errors import ConfigError
from ...runs import RunData
from ...scenario import Scenario, check_rate
from . import judge, paper

# Where the proposed controller loses on x or y, it and its rival are also flown with the size of
# these sources scaled (source -> the scenario keys scaled, whichever its distribution reads; the
# factors): whether the claim turns on a constant the paper does not state is measured, not said.
SCALINGS = {"sensors.position": (("sigma", "p_e"), (0.5, 0.25))}
# ... and as flown at this many times the rate: whether the gap is the step (ERRATA's question)
# or the gains.
FINER_STEP = 4
# Readings the paper does not make, flown wherever the proposed controller is not the smallest on
# x or y: parameters over its set, by name.
READINGS = {"gps_velocity": {"velocity_source": 1.0}}


@dataclass(frozen=True)
class Flight:
    """One flight of the comparison: ``scenario`` as flown (a variant, maybe), at ``step``
    times the comparison's ``rate``, into the sub-folder ``folder``."""

    scenario: Scenario
    controller: str
    rate: float
    folder: str = ""
    seed: int | None = None
    params: dict = field(default_factory=dict)
    step: int = 1


@dataclass(frozen=True)
class Group:
    """One comparison: a scenario at a rate, every controller at the first seed (``main``) and
    at the others (``more_seeds``)."""

    scenario: Scenario
    rate: float
    main: list
    more_seeds: list


def comparison(scenarios: list[Scenario], rates: list[float] | None, controllers: list[str],
               seeds: list[int | None]) -> list[Group]:
    """Step 1: the groups, each with its flights at every seed."""
    return [Group(sc, rate, [Flight(sc, c, rate, seed=seeds[0]) for c in controllers],
                  [Flight(sc, c, rate, "seeds", seed=s) for s in seeds[1:] for c in controllers])
            for sc in scenarios for rate in rates or [sc.rate]]


def explain(group: Group, flown: list[RunData], nominal: bool) -> list[Flight]:
    """Step 2: the flights beside ``group``, given its first-seed flights ``flown`` ([] for
    none); ``nominal``, a comparison with every source already off, has no sources to switch
    off."""
    if not flown:
        return []
    sc, rate, seed = group.scenario, group.rate, group.main[0].seed
    again = [] if nominal else sources_off_plan(flown)
    rivals = rivals_of(flown)
    out = [Flight(v, c, rate, "explain", seed) for v in
           ([sc.without(k) for k in sc.sources_on()] + [sc.nominal()] if again else [])
           for c in again]
    out += [Flight(sc, paper.proposed(), rate, "explain", seed, params)
            for params in (READINGS.values() if rivals else [])]
    out += [Flight(sc.scaled(source, keys, f), c, rate, "explain", seed)
            for source, (keys, factors) in SCALINGS.items()
            if source in sc.sources_on() and rivals for f in factors for c in rivals]
    out += [Flight(sc.finer_step(FINER_STEP), c, rate, "explain", seed, step=FINER_STEP)
            for c in (rivals if _rate_ok(rate * FINER_STEP) else [])]
    return out


def sources_off_plan(runs: list[RunData]) -> list[str]:
    """Who to fly again with each source of error switched off, so that the report can show why
    a claim about the proposed controller is not held: it, whoever beat it on x or y, and the
    controllers of the IADU ordering if that fails; [] if every claim about it holds."""
    me = paper.proposed()
    by = {r.controller: r for r in runs if not r.extra}
    if me not in by:
        return []
    plan = set(judge.ise_gap(by))
    mine = judge.activity(by[me])
    ranked = judge.order_claim()
    if all(c in by for c in ranked):
        iadu_of = {c: mine[0] if c == me else judge.activity(by[c])[0] for c in ranked}
        if not all(judge.iadu_ordered(iadu_of, u, ranked) for u in mine[0]):
            plan |= set(ranked) - {me}
    chatters = any(not x < judge.CHATTER_LIMIT for x in mine[1].values())
    return [me] + sorted(plan) if plan or chatters else []


def rivals_of(runs: list[RunData]) -> list[str]:
    """The proposed controller and whoever beat it on x or y, [] if no one did: who flies the
    readings, the scaled sizes and the finer step beside the sources-off flights."""
    me = paper.proposed()
    by = {r.controller: r for r in runs if not r.extra}
    rivals = judge.ise_gap(by) if me in by else []
    return [me] + rivals if rivals else []


def reading_of(params: dict) -> str | None:
    """The name of the READINGS entry flown with ``params``, None for any other."""
    return next((name for name, p in READINGS.items() if p == params), None)


def _rate_ok(rate: float) -> bool:
    try:
        check_rate(rate)
    except ConfigError:
        return False
    return True
