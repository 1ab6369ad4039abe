"""The flights of the paper's comparison, in the order they are flown.

1. Per scenario and rate, every controller at the first seed (its flights make the tables,
   figures and the 'why'), and at each further seed (the claims counted over seeds): all of
   them at once, so that every worker has work. At the paper's rate, also each controller whose
   gains the paper gives with those gains (paper.paper_sets), where the set flown is another:
   the paper's literal claim beside the bench's.
2. Per scenario and rate, once its first-seed flights are on disk, the flights beside it where a
   claim about the proposed controller is not held (``explain``): the proposed controller and
   those the claim compares it with, again with each source of error off in turn and then all
   of them; the proposed one with each of READINGS over its set; the proposed one and whoever
   beat it with each SCALINGS source at smaller sizes, and at FINER_STEP times the rate.

Run folders: the first seed's flights in the comparison's folder, those with the paper's own sets
in ``paper-sets/``, the flights beside them in ``explain/<what was switched>/`` (explain_folder),
the further seeds in ``seeds/`` (and ``seeds/paper-sets/``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ...errors import ConfigError
from ...link import loopback
from ...runs import RunData, finer, scaling, sources_off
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
    times the comparison's ``rate``, with the parameter set ``param_set`` (None: the
    controller's default), into the sub-folder ``folder``."""

    scenario: Scenario
    controller: str
    rate: float
    folder: str = ""
    seed: int | None = None
    params: dict = field(default_factory=dict)
    step: int = 1
    param_set: str | None = None


@dataclass(frozen=True)
class Group:
    """One comparison: a scenario at a rate, every controller at the first seed (``main``) and
    at the others (``more_seeds``); at the paper's rate, the controllers flown with the paper's
    own sets beside them, at the first seed (``paper_main``) and the others (``paper_more``)."""

    scenario: Scenario
    rate: float
    main: list
    more_seeds: list
    paper_main: list = field(default_factory=list)
    paper_more: list = field(default_factory=list)


def comparison(scenarios: list[Scenario], rates: list[float] | None, controllers: list[str],
               seeds: list[int | None], sets: dict | None = None,
               paper_sets: bool = True) -> list[Group]:
    """Step 1: the groups, each with its flights at every seed. ``sets``: {(controller, rate or
    None): parameter set} as --param-set gives them; ``paper_sets``: at the paper's rate, also
    fly the paper's own sets where another is flown."""
    groups = []
    for sc in scenarios:
        for rate in rates or [sc.rate]:
            chosen = {c: _set(sets or {}, c, rate) for c in controllers}
            own = {c: s for c, s in paper.paper_sets().items()
                   if paper_sets and rate == paper.rate() and c in chosen
                   and s != (chosen[c] or loopback.default_set(c))}
            groups.append(Group(
                sc, rate, [Flight(sc, c, rate, seed=seeds[0], param_set=chosen[c])
                           for c in controllers],
                [Flight(sc, c, rate, "seeds", seed=s, param_set=chosen[c])
                 for s in seeds[1:] for c in controllers],
                [Flight(sc, c, rate, "paper-sets", seeds[0], param_set=p) for c, p in own.items()],
                [Flight(sc, c, rate, "seeds/paper-sets", s, param_set=p)
                 for s in seeds[1:] for c, p in own.items()]))
    return groups


def _set(sets: dict, controller: str, rate: float) -> str | None:
    """The set --param-set gives ``controller`` at ``rate`` (at that rate, else at every rate)."""
    return sets.get((controller, rate), sets.get((controller, None)))


def explain(group: Group, flown: list[RunData], nominal: bool) -> list[Flight]:
    """Step 2: the flights beside ``group``, given its first-seed flights ``flown`` ([] for
    none); ``nominal``, a comparison with every source already off, has no sources to switch
    off."""
    if not flown:
        return []
    sc, rate, seed = group.scenario, group.rate, group.main[0].seed
    pset = {f.controller: f.param_set for f in group.main}
    again = [] if nominal else sources_off_plan(flown)
    rivals = rivals_of(flown)
    out = [(v, c, {}, 1) for v in
           ([sc.without(k) for k in sc.sources_on()] + [sc.nominal()] if again else [])
           for c in again]
    out += [(sc, paper.proposed(), params, 1) for params in (READINGS.values() if rivals else [])]
    out += [(sc.scaled(source, keys, f), c, {}, 1)
            for source, (keys, factors) in SCALINGS.items()
            if source in sc.sources_on() and rivals for f in factors for c in rivals]
    out += [(sc.finer_step(FINER_STEP), c, {}, FINER_STEP)
            for c in (rivals if _rate_ok(rate * FINER_STEP) else [])]
    return [Flight(v, c, rate, explain_folder(v.variant, params), seed, params, step,
                   pset.get(c)) for v, c, params, step in out]


def explain_folder(variant: str | None, params: dict) -> str:
    """The sub-folder of a flight beside the comparison, named by what was switched:
    explain/without-wind, explain/nominal (every source off), explain/sensors.position-x0.5,
    explain/step-x4 (at 4x the rate), explain/reading-gps_velocity (plan.READINGS)."""
    if params:
        what = "reading-" + (reading_of(params) or "-".join(
            f"{k}-{v:g}" for k, v in sorted(params.items())))
    elif variant == "nominal":
        what = "nominal"
    elif scaling(variant):
        source, factor = scaling(variant)
        what = f"{source}-x{factor:g}"
    elif finer(variant):
        what = f"step-x{finer(variant)}"
    else:
        what = "without-" + "+".join(sources_off(variant))
    return f"explain/{what}"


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
    chatters = bool(judge.chattering_on(mine[1]))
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
