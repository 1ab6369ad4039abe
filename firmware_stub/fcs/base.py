"""What every flight control system provides.

One file per flight control system, beside the paper: its state, its parameters with units (a
dict of named parameter sets) and the range of each (``ranges``), and one ``update`` that turns
an estimate and a setpoint into a wrench. ``internals`` names the signals it exposes for the log
(observer estimates, sliding variables); ``internal_values`` fills them in the same order.

A parameter set is resolved (a named set, then the overrides: pil-fw's --param, PARAM_SET)
only with every value finite and within its range: NaN, 1e308 or a negative gain is refused
with the parameter's name and range before the controller runs; the host checks the same ranges
before anything starts (pil_bench.link.loopback.check).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import ClassVar

from ..airframe import Airframe
from ..signals import Setpoint, StateEstimate, Wrench

Range = tuple[float, float, bool]  # (lowest, highest, whole numbers only), both ends allowed


def span(lo: float, hi: float) -> Range:
    return (lo, hi, False)


def switch(highest: int) -> Range:
    """A choice among 0, 1, ... ``highest`` (a discretisation, a source)."""
    return (0.0, float(highest), True)


def range_problem(value, rng: Range) -> str | None:
    """Why ``value`` is not within ``rng``, or None."""
    lo, hi, whole = rng
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"must be a number, got {value!r}"
    try:
        v = float(value)
    except OverflowError:
        v = math.inf
    if not (math.isfinite(v) and lo <= v <= hi) or (whole and v != int(v)):
        kind = "a whole number " if whole else ""
        return f"must be {kind}from {lo:g} to {hi:g}, got {value!r}"
    return None


class FlightControlSystem:
    name: ClassVar[str] = ""
    # Named parameter sets: {set name: {parameter: value}}; "default" is used when none is chosen.
    parameter_sets: ClassVar[dict[str, dict[str, float]]] = {}
    default_set: ClassVar[str] = "default"
    internals: ClassVar[tuple[str, ...]] = ()
    # Every parameter's range (span or switch): what the controller's equations or its units
    # admit, wide enough for any vehicle the bench flies; a set's values all lie within it.
    ranges: ClassVar[dict[str, Range]] = {}

    def __init__(self, airframe: Airframe, dt: float, param_set: str | None = None,
                 overrides: Mapping[str, float] | None = None) -> None:
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"{self.name}: control period must be positive, got {dt!r}")
        chosen = param_set or self.default_set
        if chosen not in self.parameter_sets:
            raise ValueError(f"{self.name}: unknown parameter set {chosen!r}; "
                             f"known: {', '.join(sorted(self.parameter_sets))}")
        params = dict(self.parameter_sets[chosen])
        for key, value in (overrides or {}).items():
            if key not in params:
                raise ValueError(f"{self.name}: unknown parameter {key!r}; "
                                 f"known: {', '.join(sorted(params))}")
            params[key] = value
        for key, value in params.items():
            problem = self.param_problem(key, value)
            if problem:
                raise ValueError(f"{self.name}: {key} {problem}")
            params[key] = float(value)
        self.airframe = airframe
        self.dt = dt
        self.param_set = chosen
        self.params = params

    @classmethod
    def param_problem(cls, name: str, value) -> str | None:
        """Why ``value`` cannot be parameter ``name``, or None (the name must be known)."""
        return range_problem(value, cls.ranges[name])

    def reset(self) -> None:
        """Return every internal state to its power-on value."""
        raise NotImplementedError

    def update(self, est: StateEstimate, sp: Setpoint, out: Wrench) -> Wrench:
        """One control period: fill and return ``out``."""
        raise NotImplementedError

    def allocated(self, achieved: list[float]) -> None:
        """After mixing: the wrench (u_z, u_phi, u_theta, u_psi) the rotors will actually produce,
        saturation included. Observers that integrate the model with the input should use it."""

    def internal_values(self, out: list[float]) -> None:
        """Write the current values of ``internals`` into ``out`` (same order)."""
