"""What every flight control system provides.

One file per flight control system, beside the paper: its state, its parameters with units (a
dict of named parameter sets), and one ``update`` that turns an estimate and a setpoint into a
wrench. ``internals`` names the signals it exposes for the log (observer estimates, sliding
variables); ``internal_values`` fills them in the same order.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import ClassVar

from ..airframe import Airframe
from ..signals import Setpoint, StateEstimate, Wrench


class FlightControlSystem:
    name: ClassVar[str] = ""
    # Named parameter sets: {set name: {parameter: value}}; "default" is used when none is chosen.
    parameter_sets: ClassVar[dict[str, dict[str, float]]] = {}
    default_set: ClassVar[str] = "default"
    internals: ClassVar[tuple[str, ...]] = ()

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
            params[key] = float(value)
        self.airframe = airframe
        self.dt = dt
        self.param_set = chosen
        self.params = params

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
