"""Stored run folders as the bench left them: run.json read, the step file read (steps.parquet,
an older folder's steps.csv, or a killed run's steps.bin), and the names of the variants
Scenario.without, .scaled and .finer_step give a flight."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from .metrics import COLUMNS as METRIC_COLUMNS
from .metrics import run_metrics_chunks
from .recorder import Steps, iter_steps


@dataclass
class RunData:
    dir: Path
    info: dict
    cols: dict

    @property
    def controller(self) -> str:
        return self.info["controller"]["name"]

    @property
    def param_set(self) -> str | None:
        """The parameter set flown, as the autopilot reported it (else as asked)."""
        return self.info["controller"]["param_set"]

    @property
    def params(self) -> dict:
        """The parameters the autopilot reported it flies; {} if it reported none."""
        reported = self.info["controller"].get("reported")
        return reported.get("params", {}) if isinstance(reported, dict) else {}

    @property
    def rate(self) -> float:
        return float(self.info["rate_hz"])

    @property
    def scenario(self) -> str:
        return self.info["scenario"]["name"]

    @property
    def seed(self) -> int | None:
        return self.info.get("seed")

    @property
    def status(self) -> str:
        return self.info["status"]

    @property
    def completed(self) -> bool:
        return self.info["status"] == "completed"

    @property
    def variant(self) -> str | None:
        """Which sources were switched off (Scenario.without), None for the scenario as written."""
        return self.info["scenario"].get("variant")

    @property
    def overrides(self) -> dict:
        """Parameters given over the controller's set (--param); {} for the set as it is."""
        return self.info["controller"].get("overrides") or {}

    @property
    def extra(self) -> bool:
        """A flight beside a comparison (a source off, or parameters over the set)."""
        return self.variant is not None or bool(self.overrides)

    @property
    def ise(self) -> dict:
        return self.info.get("metrics", {}).get("ise", {})

    @property
    def label(self) -> str:
        return f"{self.controller} ({self.param_set})"


def load_run(run_dir: Path) -> RunData:
    """A stored run. One whose process was killed outright (run.json never finished, status
    still "running") gets its metrics from the steps on disk, as the bench would have given
    them, and a reason that says so; run.json itself is left as it is."""
    run_dir = Path(run_dir)
    info = json.loads((run_dir / "run.json").read_text())
    steps = Steps(run_dir)
    if info.get("status") == "running" and "metrics" not in info:
        rows = len(steps["t"]) if "t" in steps else 0
        info = info | {"metrics": run_metrics_chunks(iter_steps(run_dir, METRIC_COLUMNS))
                       if rows else {},
                       "reason": f"run.json never finished (its process was killed, or it is "
                                 f"still flying): {rows} of {info.get('steps', '?')} steps on "
                                 f"disk"}
    return RunData(run_dir, info, steps)


def scaling(variant: str | None) -> tuple[str, float] | None:
    """(source, factor) of a Scenario.scaled variant ("SOURCE*FACTOR"), else None."""
    source, star, factor = (variant or "").partition("*")
    return (source, float(factor)) if star else None


def finer(variant: str | None) -> int | None:
    """K of a Scenario.finer_step variant ("step/K"), else None."""
    head, slash, k = (variant or "").partition("/")
    return int(k) if head == "step" and slash else None


def sources_off(variant: str | None) -> list[str]:
    """The sources a Scenario.without variant switched off ("-wind -sensors.gyro")."""
    return [v.removeprefix("-") for v in (variant or "").split()]
