"""What the step loop tells the world as it flies: the outputs that receive each step's row.

An output is a small object with three methods, called by ``bench.run``: ``start(flight)`` once
the autopilot has shaken hands and reported its parameters, ``step(row)`` after each step's row
is logged (the one hook line of the loop), ``end(status, reason)`` when the run ends however it
ends. Outputs never feed anything back into the flight: an output that fails is closed and
counted (``failures``), the flight flies on.

The outputs: the tlog's GCS position stream (``vehicle.TlogStream``, always), ground stations
(``gcs``, ``--gcs``), FlightGear (``flightgear``, ``--flightgear``), the live view in the
terminal (``live``, realtime runs). docs/outputs.md says what each sends.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass
class Flight:
    """What an output knows of the run it shows, given once before the first step."""

    columns: list[str]  # the names of a row's values, in order
    rate: float  # Hz, the control and logging rate
    steps: int  # steps the run is to fly
    pace: str  # "lockstep" or "realtime"
    home: tuple  # lat deg, lon deg, alt m AMSL of the local NED origin
    title: str  # "scenario controller link", for a human
    reference: Callable  # times (s, array) -> the trajectory's samples (.pos NED, .yaw, ...)
    reported: dict | str  # the parameters the autopilot reports it flies, or "not reported"
    tlog: Callable  # (frames, t) -> None: MAVLink frames into the run's tlog at simulated t
    info: dict = field(default_factory=dict)  # run.json as it stands

    @property
    def dt(self) -> float:
        return 1.0 / self.rate

    @property
    def duration(self) -> float:
        return self.steps / self.rate

    def index(self, *names: str) -> list[int]:
        return [self.columns.index(n) for n in names]


class Output:
    """The do-nothing output; an output overrides what it needs."""

    name = "output"

    def start(self, flight: Flight) -> None:
        pass

    def step(self, row: list) -> None:
        pass

    def end(self, status: str, reason: str) -> None:
        pass

    def summary(self) -> dict | None:
        """What run.json records of this output (None: nothing)."""
        return None


class Outputs:
    """The run's outputs behind one call each: an output that raises is ended, left out of the
    steps that follow, and its error recorded; the flight never sees it."""

    def __init__(self, outputs: list[Output]) -> None:
        self.live: list[Output] = []  # started and not failed
        self.all = list(outputs)
        self.failures: dict[str, str] = {}

    def _guard(self, out: Output, call) -> None:
        try:
            call()
        except Exception as err:  # an output's fault must not end the flight
            self.failures[out.name] = f"{type(err).__name__}: {err}"
            if out in self.live:
                self.live.remove(out)

    def start(self, flight: Flight) -> None:
        self.live = list(self.all)
        for out in self.all:
            self._guard(out, lambda o=out: o.start(flight))

    def step(self, row: list) -> None:
        for out in self.live:
            try:
                out.step(row)
            except Exception as err:
                self.failures[out.name] = f"{type(err).__name__}: {err}"
                self.live = [o for o in self.live if o is not out]
                self._guard(out, lambda o=out: o.end("failed", "its output failed"))

    def end(self, status: str, reason: str) -> None:
        for out in self.live:
            self._guard(out, lambda o=out: o.end(status, reason))
        self.live = []

    def summary(self) -> dict:
        out = {}
        for o in self.all:
            s = o.summary()
            if s is not None:
                out[o.name] = s
        if self.failures:
            out["failures"] = dict(self.failures)
        return out
