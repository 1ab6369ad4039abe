"""Reference trajectories of the scenarios, sampled once for the whole run.

One kind per file, each a class with its ``schema`` (the keys of its ``[trajectory]`` table) and
``sample(t) -> Reference`` (NED); ``KINDS`` registers it under the name ``trajectory.kind``
takes. docs/scenarios.md is generated from these schemas.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError
from ..schema import Field, validate
from . import cache
from .base import Reference
from .bspline import BSplineTrajectory
from .circle import CircleTrajectory
from .figure_eight import FigureEightTrajectory
from .helix import HelixTrajectory
from .hover import HoverTrajectory
from .setpoints import SetpointsTrajectory
from .waypoints import WaypointsTrajectory

KINDS = {
    "bspline": BSplineTrajectory,
    "figure_eight": FigureEightTrajectory,
    "hover": HoverTrajectory,
    "circle": CircleTrajectory,
    "helix": HelixTrajectory,
    "waypoints": WaypointsTrajectory,
    "setpoints": SetpointsTrajectory,
}

KIND = Field("str", doc="Which trajectory: one of the kinds below; the other keys are its own.")

__all__ = ["KINDS", "Reference", "check", "from_config", "schema"]


def schema(kind: str) -> dict:
    """The keys of a ``[trajectory]`` table of this kind."""
    return {"kind": KIND} | KINDS[kind].schema


def check(table: dict, scenario_dir: Path) -> dict:
    """The ``[trajectory]`` table validated against its kind's schema, with defaults filled in
    and file paths made absolute from the scenario file's folder. The trajectory is built once
    here, so that every refusal comes before anything flies, unless a run before built and
    sampled this very table (``cache.known``)."""
    kind = table.get("kind")
    if kind not in KINDS:
        raise ConfigError("trajectory.kind", f"must be one of {', '.join(KINDS)}; got {kind!r}")
    cfg = validate(table, schema(kind), "trajectory.")
    for key in getattr(KINDS[kind], "paths", ()):
        cfg[key] = str((scenario_dir / cfg[key]).resolve())
    if not cache.known(cfg):
        from_config(cfg)
    return cfg


def from_config(cfg: dict):
    """Build the trajectory a validated ``[trajectory]`` table describes."""
    params = {k: v for k, v in cfg.items() if k != "kind"}
    return KINDS[cfg["kind"]](**params)
