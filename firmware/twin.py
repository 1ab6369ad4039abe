"""firmware_stub's controllers under float32's resolution: the yardsticks the C core is held to.

The C flies float32, the Python twin float64. Where a flight amplifies a difference of one unit
roundoff (u = 2^-24) to more than a test's tolerance, the tolerance must come from the Python
twin itself, measured under changes of float32's size:

- ``to_float32``: every float a Python block keeps rounded to float32 (what dominates in an
  integrator's running sum);
- ``perturbed_class``: the controller with each field of the estimate it is given moved by
  +-u relative at every update, the signs drawn from a seed: one draw of the population of
  flights that differ from the Python flight by one ulp of their inputs;
- ``rounded_class`` and ``blocks``: the controller with the state of one kind of block alone
  (an observer, a differentiator, a sliding surface, its own) rounded to float32 after every
  update, or (kind ``ESTIMATE``) the estimate it is given rounded to float32, as the C
  estimator hands it over: which block's rounding moves the flight.
"""

from __future__ import annotations

import random

import numpy as np

from firmware_stub.airframe import Airframe
from firmware_stub.fcs import lookup
from firmware_stub.fcs.base import FlightControlSystem

U = 2.0 ** -24  # float32's unit roundoff (half an ulp at 1): 6e-8
ESTIMATE = "estimate"  # rounded_class's kind for the controller's input, not a block it holds


def f32(x: float) -> float:
    """x rounded to the nearest float32 (beyond its range: infinite, as the C's would be)."""
    return float(np.float32(x))


def _own_names(obj) -> list[str]:
    return getattr(obj, "__slots__", None) or list(getattr(obj, "__dict__", {}))


def _is_block(x) -> bool:
    return type(x).__module__.startswith("firmware_stub") and not isinstance(x, Airframe)


def to_float32(obj, nested: bool = True, seen=None) -> None:
    """Every float ``obj`` keeps (state and gains; with ``nested`` its sub-blocks' too) rounded to
    the float32 the C stores it in. The airframe is frozen: controllers copy what they use."""
    seen = set() if seen is None else seen
    if id(obj) in seen or isinstance(obj, Airframe):
        return
    seen.add(id(obj))
    for name in _own_names(obj):
        v = getattr(obj, name, None)
        if isinstance(v, float):
            setattr(obj, name, f32(v))
        elif isinstance(v, list):
            v[:] = [f32(x) if isinstance(x, float) else x for x in v]
        elif nested:
            for x in (v if isinstance(v, tuple | list) else (v,)):
                if _is_block(x):
                    to_float32(x, nested, seen)


def blocks(fcs: FlightControlSystem) -> dict[str, list]:
    """The blocks of a controller grouped by kind (class name): the controller itself and every
    firmware_stub object it holds, at any depth, each once."""
    out: dict[str, list] = {}
    seen: set[int] = set()

    def walk(obj) -> None:
        if id(obj) in seen:
            return
        seen.add(id(obj))
        out.setdefault(type(obj).__name__, []).append(obj)
        for name in _own_names(obj):
            v = getattr(obj, name, None)
            for x in (v if isinstance(v, tuple | list) else (v,)):
                if _is_block(x):
                    walk(x)

    walk(fcs)
    return out


def perturbed_class(name: str, seed: int) -> type[FlightControlSystem]:
    """firmware_stub's controller ``name`` given its estimate moved by +-u relative per field at
    every update (signs from ``seed``): a drop-in for ``firmware_stub.fcs.lookup(name)``."""
    base = lookup(name)

    def update(self, est, sp, out):
        rng = self.__dict__.setdefault("_twin_rng", random.Random(seed))
        for f in est.__slots__:
            setattr(est, f, getattr(est, f) * (1.0 + rng.choice((-1.0, 1.0)) * U))
        return base.update(self, est, sp, out)

    return type(f"Perturbed{base.__name__}", (base,), {"update": update})


def rounded_class(name: str, kind: str) -> type[FlightControlSystem]:
    """firmware_stub's controller ``name`` with the blocks of one ``kind`` (a key of
    ``blocks``) rounded to float32 after every update, their sub-blocks left as they are; with
    ``ESTIMATE``, each field of the estimate rounded to float32 before the update."""
    base = lookup(name)

    def update(self, est, sp, out):
        if kind == ESTIMATE:
            for f in est.__slots__:
                setattr(est, f, f32(getattr(est, f)))
            return base.update(self, est, sp, out)
        base.update(self, est, sp, out)
        for block in blocks(self).get(kind, ()):
            to_float32(block, nested=False)
        return out

    return type(f"Rounded{base.__name__}", (base,), {"update": update})
